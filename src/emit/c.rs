//! C99 emitter (in progress, helper E).
