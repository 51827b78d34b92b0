//! no_std Rust emitter (in progress, helper E).
