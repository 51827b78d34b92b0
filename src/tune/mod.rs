//! `modalgen tune`: robustness-constrained co-design of the modal controllers and the
//! estimator weights (paper §5.2–5.4 done jointly instead of by hand).
//!
//! Given a design and its `tune` block (`design::TuneSpec`, defaults when absent), find the
//! knob values (per mode `pole_q`, `pole_ratio`, `state_weight`, gain; R1, R2) that minimise
//! the sensor noise at the target at the tune frequency subject to a stable nominal loop,
//! settling within the requirement, and a Monte-Carlo unstable fraction whose 95 % Wilson
//! upper bound is below the threshold on paired trials.
//!
//! Submodules: `knobs` (the knob vector, moves, rounding), `evaluate` (one candidate's
//! figures on a light re-generation), `search` (the staged search), `report` (before/after
//! figures, Pareto front, per-mode diagnostic, JSON/SVG, the tuned design file's text),
//! `markdown` (the report as Markdown, from `templates/tune_report.md`).

pub mod evaluate;
pub mod knobs;
pub mod markdown;
pub mod report;
pub mod search;

pub use search::{Options, Outcome, run};
