//! report.md's "Engage, saturation and trips" section (without its heading), rendered from
//! `templates/report/engage.md`: the engage, saturation and trip runs of
//! `analysis::engage` with a verdict each, and the front-end wiring they call for.

use askama::Template;

use crate::Error;
use crate::analysis::engage::{EngageAnalysis, TRIP_AT_S};
use crate::analysis::seconds_or;

/// The section; `names` and `units` per actuator, `requirement_s` the settling requirement
/// (each verdict allows it plus the engage ramp).
pub fn markdown(
    e: &EngageAnalysis,
    requirement_s: f64,
    names: &[&str],
    units: &[&str],
) -> Result<String, Error> {
    crate::emit::c::render(
        &EngageSection::new(e, requirement_s, names, units),
        "report.md engage",
    )
}

#[derive(Template)]
#[template(path = "report/engage.md")]
struct EngageSection {
    ramp_s: String,
    ramp_samples: u32,
    window_s: String,
    engage_settling: String,
    peak_drive: String,
    engage_verdict: String,
    impulse_scale: String,
    limits: String,
    limits_source: &'static str,
    clamped_s: String,
    recovery_applied: String,
    recovery_computed: String,
    saturation_verdict: &'static str,
    trip_at_s: f64,
    trip_settling: String,
    trip_growth: String,
    trip_verdict: String,
    no_disengage_applied: String,
    no_disengage_applied_growth: String,
    no_disengage_computed: String,
    no_disengage_computed_growth: String,
}

const NEVER: &str = "not within the window";
const NO_RECOVERY: &str = "does not recover within the window";

impl EngageSection {
    fn new(e: &EngageAnalysis, requirement_s: f64, names: &[&str], units: &[&str]) -> Self {
        let allowance = e.settling_allowance_s(requirement_s);
        let verdict = |t: Option<f64>| match t {
            Some(t) if t <= allowance => "met".to_string(),
            _ => format!("**NOT MET** (must settle within {allowance:.2} s)"),
        };
        let per_actuator = |values: &[f64]| {
            values
                .iter()
                .zip(names.iter().zip(units))
                .map(|(v, (n, u))| format!("{n} {v:.3e} {u}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let s = &e.saturation;
        let t = &e.trip;
        EngageSection {
            ramp_s: format!("{:.3}", e.ramp_s),
            ramp_samples: e.ramp_samples,
            window_s: format!("{:.1}", e.window_s),
            engage_settling: seconds_or(e.engage.settling_s, NEVER),
            peak_drive: per_actuator(&e.engage.peak_drive),
            engage_verdict: verdict(e.engage.settling_s),
            impulse_scale: format!("{:.0}", s.impulse_scale),
            limits: per_actuator(&s.limits),
            limits_source: if s.design_limits {
                "output.actuator_limits"
            } else {
                "no output.actuator_limits: the fixed-point full scales"
            },
            clamped_s: format!("{:.2}", s.clamped_s),
            recovery_applied: seconds_or(s.recovery_s_applied, NO_RECOVERY),
            recovery_computed: if s.computed_diverged {
                "diverges".to_string()
            } else {
                seconds_or(s.recovery_s_computed, NO_RECOVERY)
            },
            saturation_verdict: if s.recovery_s_applied.is_some() {
                "met"
            } else {
                "**NOT MET**"
            },
            trip_at_s: TRIP_AT_S,
            trip_settling: seconds_or(t.settling_s, NEVER),
            trip_growth: format!("{:.2}", t.estimate_growth),
            trip_verdict: verdict(t.settling_s),
            no_disengage_applied: seconds_or(t.settling_s_no_ramp[0], NEVER),
            no_disengage_applied_growth: format!("{:.2}", t.estimate_growth_no_ramp[0]),
            no_disengage_computed: seconds_or(t.settling_s_no_ramp[1], NEVER),
            no_disengage_computed_growth: format!("{:.2}", t.estimate_growth_no_ramp[1]),
        }
    }
}
