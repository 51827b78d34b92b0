//! modalgen: independent modal control + LQ modal estimator → real-time filter banks.
//!
//! Modules follow the data flow (DESIGN.md §1):
//! design → plant → modes → estimator / control → discrete → sos → banks → realise → emit.

pub mod design;
pub mod discrete;
pub mod sos;
pub mod zpk;
