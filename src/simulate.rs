//! Reference simulation of the real-time controller (in progress, helper E).
