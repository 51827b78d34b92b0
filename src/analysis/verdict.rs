//! The verdict of a generation: each requirement a design must meet before it is installed,
//! met or not, with what to do when it is not, and the warnings a reviewer should read.
//! report.md opens with it; the CLI prints what failed on stderr (`--strict` makes any of
//! it an error).
//!
//! Requirements: the closed loop is stable; every mode and the target settle within the
//! requirement (10 s); the robustness gate passes; the fixed-point step check ran and
//! passed. Warnings: the controller is unstable on its own (loop open), a loop's modulus
//! margin is below 0.5, the robustness assessment could not perturb the plant's own
//! parameters, and parameters far outside the range of real suspensions ([`plausibility`]).

use super::Settling;
use super::engage::EngageAnalysis;
use super::report::Headline;
use super::robustness::Assessment;
use crate::design::{Design, PlantSpec};
use crate::fixed::StepCheck;
use crate::limits::SETTLING_REQUIREMENT_S;
use crate::pipeline::Generated;

/// One requirement.
#[derive(Clone, Debug, PartialEq)]
pub struct Requirement {
    pub name: String,
    pub met: bool,
    /// What was found, one phrase.
    pub finding: String,
    /// What to do when it is not met.
    pub remedy: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    pub requirements: Vec<Requirement>,
    pub warnings: Vec<String>,
}

impl Verdict {
    pub fn failed(&self) -> impl Iterator<Item = &Requirement> {
        self.requirements.iter().filter(|r| !r.met)
    }

    pub fn all_met(&self) -> bool {
        self.requirements.iter().all(|r| r.met)
    }
}

/// Parameters far outside the range of real suspensions (probably a unit slip: grams for
/// kilograms, millimetres for metres), and modes outside 0.01–100 Hz.
pub fn plausibility(design: &Design, mode_frequencies_hz: &[f64]) -> Vec<String> {
    let mut out = Vec::new();
    if let PlantSpec::Pendulum(p) = &design.plant {
        for (i, s) in p.stages.iter().enumerate() {
            // (field, value, unit, typical range, may be 0 = not modelled for an x pendulum)
            let checks = [
                ("mass_kg", s.mass_kg, "kg", (0.01, 200.0), false),
                ("wire_length_m", s.wire_length_m, "m", (0.005, 3.0), false),
                (
                    "pitch_inertia_kg_m2",
                    s.pitch_inertia_kg_m2,
                    "kg m²",
                    (1e-7, 50.0),
                    true,
                ),
                (
                    "roll_inertia_kg_m2",
                    s.roll_inertia_kg_m2,
                    "kg m²",
                    (1e-7, 50.0),
                    true,
                ),
                (
                    "yaw_inertia_kg_m2",
                    s.yaw_inertia_kg_m2,
                    "kg m²",
                    (1e-7, 50.0),
                    true,
                ),
                ("wire_radius_m", s.wire_radius_m, "m", (1e-6, 5e-3), true),
                (
                    "wire_youngs_modulus_pa",
                    s.wire_youngs_modulus_pa,
                    "Pa",
                    (1e9, 1e12),
                    true,
                ),
                (
                    "break_off_*_m",
                    s.break_off_above_m.abs().max(s.break_off_below_m.abs()),
                    "m",
                    (0.0, 0.1),
                    true,
                ),
            ];
            for (field, value, unit, (lo, hi), zero_allowed) in checks {
                if zero_allowed && value == 0.0 {
                    continue;
                }
                if value < lo || value > hi {
                    out.push(format!(
                        "plant.pendulum.stages[{i}].{field} = {value} {unit} is outside the \
                         usual range of suspensions ({lo}–{hi} {unit}): check its unit"
                    ));
                }
            }
        }
    }
    for (i, f) in mode_frequencies_hz.iter().enumerate() {
        if !(0.01..=100.0).contains(f) {
            out.push(format!(
                "mode {} at {f:.4} Hz is outside 0.01–100 Hz, the band of suspension modes: \
                 check the plant's units",
                i + 1
            ));
        }
    }
    out
}

/// The verdict of a generation. `controller_alone_radius` is
/// `checks::Checks::controller_alone_spectral_radius`.
pub fn verdict(
    g: &Generated,
    headline: &Headline,
    step: &StepCheck,
    controller_alone_radius: f64,
) -> Verdict {
    let requirements = [
        Some(stability(g)),
        Some(settling(
            &headline.modal_settling,
            &gains(g),
            &g.design.control.settling_exempt(),
            &own_ring_down(g),
        )),
        Some(robustness(&headline.robustness)),
        headline.engage.as_ref().map(engage),
        Some(fixed_point(step)),
    ];
    Verdict {
        requirements: requirements.into_iter().flatten().collect(),
        warnings: warnings(g, headline, controller_alone_radius),
    }
}

fn stability(g: &Generated) -> Requirement {
    let radius = g.closed_loop_spectral_radius();
    Requirement {
        name: "closed loop stable".into(),
        met: radius < 1.0,
        finding: format!("spectral radius {radius:.12}"),
        remedy: Some(
            "written only because of --allow-unstable: lower the gains or raise the \
             estimator's measurement weight until the loop is stable"
                .into(),
        ),
    }
}

/// Slack on an exempted mode's settling over its own ring-down: the 10 % crossing of a
/// mode left alone comes a little before its envelope's (the peak is not at t = 0), and
/// the other loops may load it slightly (quad_all: 29.22 s against 29.40 s, 41.69 s
/// against 41.83 s).
pub const EXEMPT_SLACK: f64 = 1.1;

/// Per mode, the time its envelope e^(−ζωt) takes to fall to 10 % with the plant's own
/// damping alone, ln 10 / (ζ ω_i) (`plant.modal_damping_ratio`); `None` when ζ = 0.
fn own_ring_down(g: &Generated) -> Vec<Option<f64>> {
    let zeta = g.design.modal_damping_ratio;
    g.modes
        .frequencies_rad_s
        .iter()
        .map(|&w| (zeta > 0.0 && w > 0.0).then(|| std::f64::consts::LN_10 / (zeta * w)))
        .collect()
}

/// The modal gains, in mode order.
fn gains(g: &Generated) -> Vec<f64> {
    g.design.control.modes.iter().map(|m| m.gain).collect()
}

/// Every mode not exempted (`exempt`, `control.modes[i].settling_exempt`) and the target
/// within the requirement; the finding names the slow ones, and the exempted modes with
/// their times. When every slow mode is uncontrolled (gain 0 in `gains`) the remedy says
/// so: raising "the gains" would not reach it, and a mode left at 0 is often one the
/// sensors barely see.
///
/// An exempted mode is held to what the plant's own damping alone gives it
/// (`own_ring_down[i]`, [`own_ring_down`]; `None`: undamped, no bound), with
/// [`EXEMPT_SLACK`]: the loops leave it alone, but they must not drive it (the force map
/// couples the modes), or the exemption would hide a mode the controller makes worse.
fn settling(
    s: &Settling,
    gains: &[f64],
    exempt: &[bool],
    own_ring_down: &[Option<f64>],
) -> Requirement {
    let req = SETTLING_REQUIREMENT_S;
    let is_exempt = |i: usize| exempt.get(i).copied().unwrap_or(false);
    let driven = driven_exempt(s, exempt, own_ring_down);
    let slow: Vec<String> = s
        .modes
        .iter()
        .enumerate()
        .filter(|&(i, t)| !is_exempt(i) && !t.is_some_and(|t| t <= req))
        .map(|(i, t)| mode_time(i, *t))
        .chain(driven.iter().cloned())
        .chain(match s.target {
            Some(t) if t <= req => None,
            Some(t) => Some(format!("target {t:.2} s")),
            None => Some("target not settled in 100 s".to_string()),
        })
        .collect();
    let slow_modes: Vec<usize> = (0..s.modes.len())
        .filter(|&i| !is_exempt(i) && !s.modes[i].is_some_and(|t| t <= req))
        .collect();
    let exempted = exempted_text(s, exempt);
    let target_slow = !s.target.is_some_and(|t| t <= req);
    let uncontrolled = !slow_modes.is_empty()
        && !target_slow
        && slow_modes.iter().all(|&i| gains.get(i) == Some(&0.0));
    let remedy = if !driven.is_empty() {
        "an exempted mode rings longer than the plant's own damping alone makes it: the \
         other loops drive it through the drive matrix; change control.force_map or the gains \
         of the modes that share its actuators, or damp it (give it a gain and drop its \
         settling_exempt)"
            .to_string()
    } else if uncontrolled {
        let list: Vec<String> = slow_modes.iter().map(|i| (i + 1).to_string()).collect();
        format!(
            "mode {} has gain 0 (control.modes[i].gain) and rings with the plant's own \
             damping (plant.modal_damping_ratio): give it a gain, or, if the sensors barely \
             see it (raising its gain then changes nothing), sense and actuate nearer the \
             mass it moves, or leave it out of the requirement with the reason \
             (control.modes[i].settling_exempt)",
            list.join(", ")
        )
    } else {
        "raise the gains of the slow modes (control.modes[i].gain) or lower \
         estimator.measurement_weight, or let `modalgen tune` choose them"
            .to_string()
    };
    Requirement {
        name: format!("settling within {req} s"),
        met: slow.is_empty(),
        finding: match s.worst_required(exempt) {
            Some(w) if slow.is_empty() => format!("worst {w:.2} s{exempted}"),
            _ => format!("too slow: {}{exempted}", slow.join(", ")),
        },
        remedy: Some(remedy),
    }
}

/// The exempted modes (`exempt`) that ring longer than [`EXEMPT_SLACK`] × their own
/// ring-down (`own_ring_down`), each as the verdict names it.
fn driven_exempt(s: &Settling, exempt: &[bool], own_ring_down: &[Option<f64>]) -> Vec<String> {
    let is_exempt = |i: usize| exempt.get(i).copied().unwrap_or(false);
    (0..s.modes.len())
        .filter(|&i| is_exempt(i))
        .filter_map(|i| {
            let own = own_ring_down.get(i).copied().flatten()?;
            let limit = EXEMPT_SLACK * own;
            match s.modes[i] {
                Some(t) if t <= limit => None,
                None if limit > crate::limits::SETTLING_WINDOW_S => None,
                t => Some(format!(
                    "{}, exempt but slower than the plant's own damping gives it ({own:.2} s): \
                     the loops drive it",
                    mode_time(i, t)
                )),
            }
        })
        .collect()
}

/// Mode `i` (0-based) and its settling time as the finding names it: "mode 8 29.22 s", or
/// "mode 8 not settled in 100 s".
fn mode_time(i: usize, t: Option<f64>) -> String {
    match t {
        Some(t) => format!("mode {} {t:.2} s", i + 1),
        None => format!("mode {} not settled in 100 s", i + 1),
    }
}

/// "; exempted (…): mode 8 29.22 s" for the exempted modes, empty when there are none.
fn exempted_text(s: &Settling, exempt: &[bool]) -> String {
    let is_exempt = |i: usize| exempt.get(i).copied().unwrap_or(false);
    let exempted: Vec<String> = (0..s.modes.len())
        .filter(|&i| is_exempt(i))
        .map(|i| mode_time(i, s.modes[i]))
        .collect();
    if exempted.is_empty() {
        String::new()
    } else {
        format!(
            "; exempted (control.modes[i].settling_exempt): {}",
            exempted.join(", ")
        )
    }
}

fn robustness(a: &Assessment) -> Requirement {
    Requirement {
        name: format!("robust at ±{} %", super::robustness::percent(a.gate.spread)),
        met: a.passes(),
        finding: format!(
            "{}/{} mismatched plants unstable (95 % Wilson upper bound {:.2} %, must be below \
             {} %){}",
            a.gate.unstable,
            a.gate.trials,
            100.0 * a.gate.wilson95.1,
            super::robustness::percent(a.threshold),
            a.worst_case.as_ref().map_or(
                "; no destabilising mismatch found up to ±50 %".to_string(),
                |w| format!(
                    "; smallest destabilising mismatch found ±{:.2} %",
                    100.0 * w.spread
                )
            )
        ),
        remedy: Some(
            "written only because of --allow-fragile: run `modalgen tune` on the design, or \
             measure the parameters at the top of the tolerance table better"
                .into(),
        ),
    }
}

fn engage(e: &EngageAnalysis) -> Requirement {
    Requirement {
        name: "engage, saturation and trip".into(),
        met: e.met(SETTLING_REQUIREMENT_S),
        finding: e.finding(),
        remedy: Some(
            "see report.md \"Engage, saturation and trips\": shorten output.engage_ramp_s, \
             raise output.actuator_limits (without them: output.fixed_point.\
             actuator_full_scale), or raise the gains of the slow modes"
                .into(),
        ),
    }
}

fn fixed_point(step: &StepCheck) -> Requirement {
    let (met, finding) = match step {
        StepCheck::Done(report) => (
            report.check().is_ok(),
            format!(
                "{}-bit offset biquads, every bank and sensor → actuator pair within the step \
                 tolerance {}",
                report.config.coefficient_bits, report.config.step_tolerance
            ),
        ),
        StepCheck::Skipped(..) => (false, "not run (--skip-step-check)".to_string()),
    };
    Requirement {
        name: "fixed-point step check".into(),
        met,
        finding,
        remedy: Some("run the generation without --skip-step-check".into()),
    }
}

/// The controller unstable on its own, margins below 0.5, a robustness assessment limited
/// to the calibrations, and implausible parameters.
fn warnings(g: &Generated, headline: &Headline, controller_alone_radius: f64) -> Vec<String> {
    let mut warnings = Vec::new();
    if controller_alone_radius >= 1.0 {
        warnings.push(format!(
            "the controller fed its own computed drive is unstable on its own (loop open, \
             spectral radius {controller_alone_radius:.9}): feed its estimator the drive \
             really applied (update(u_applied), wired after the limiter and the watchdog), \
             which keeps it stable while the loop is open \
             (docs/wiring.md#engage-saturation-and-trips)"
        ));
    }
    for (name, ms) in [
        ("modal", &headline.modal_margins),
        ("classic", &headline.classic_margins),
    ] {
        for ((m, f), act) in ms.iter().flatten().zip(&g.design.actuators) {
            if *m < 0.5 {
                warnings.push(format!(
                    "the {name} loop's modulus margin at actuator {} is {m:.3} at {f:.3} Hz, \
                     below 0.5 (6 dB, 29°)",
                    act.name
                ));
            }
        }
    }
    if let Some(why) = headline.robustness.limited_to_calibration {
        warnings.push(format!(
            "robustness of the plant's own parameters not assessed: {why}"
        ));
    }
    let frequencies: Vec<f64> = (0..g.modes.len())
        .map(|i| g.modes.frequency_hz(i))
        .collect();
    warnings.extend(plausibility(&g.design, &frequencies));
    warnings
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settled(modes: &[Option<f64>], target: Option<f64>) -> Settling {
        Settling {
            modes: modes.to_vec(),
            mode_actuators: vec![0; modes.len()],
            target,
        }
    }

    #[test]
    fn an_uncontrolled_slow_mode_is_named_as_such() {
        let s = settled(&[Some(5.0), Some(29.2)], Some(9.4));
        let r = settling(&s, &[5.0, 0.0], &[], &[]);
        assert!(!r.met);
        assert_eq!(r.finding, "too slow: mode 2 29.20 s");
        let remedy = r.remedy.unwrap();
        assert!(remedy.starts_with("mode 2 has gain 0"), "{remedy}");
        // A slow mode with a gain, or a slow target, keeps the general advice.
        for (s, gains) in [
            (settled(&[Some(12.0), Some(29.2)], Some(9.4)), [5.0, 0.0]),
            (settled(&[Some(5.0), Some(29.2)], Some(11.0)), [5.0, 0.0]),
        ] {
            let remedy = settling(&s, &gains, &[false; 2], &[]).remedy.unwrap();
            assert!(remedy.starts_with("raise the gains"), "{remedy}");
        }
        assert!(settling(&settled(&[Some(5.0)], Some(4.0)), &[0.0], &[], &[]).met);
    }

    #[test]
    fn an_exempted_mode_is_left_out_of_the_requirement_and_still_reported() {
        let s = settled(&[Some(5.0), Some(29.2)], Some(9.4));
        let r = settling(&s, &[5.0, 0.0], &[false, true], &[None, Some(29.4)]);
        assert!(r.met);
        assert_eq!(
            r.finding,
            "worst 9.40 s; exempted (control.modes[i].settling_exempt): mode 2 29.20 s"
        );
        // The exemption covers that mode only: another slow mode, or the target, still fails.
        let s = settled(&[Some(12.0), Some(29.2)], Some(9.4));
        let r = settling(&s, &[5.0, 0.0], &[false, true], &[None, Some(29.4)]);
        assert!(!r.met);
        assert_eq!(
            r.finding,
            "too slow: mode 1 12.00 s; exempted (control.modes[i].settling_exempt): mode 2 \
             29.20 s"
        );
        let s = settled(&[Some(5.0), None], Some(10.5));
        let r = settling(&s, &[5.0, 0.0], &[false, true], &[None, None]);
        assert!(!r.met);
        assert_eq!(
            r.finding,
            "too slow: target 10.50 s; exempted (control.modes[i].settling_exempt): mode 2 not \
             settled in 100 s"
        );
    }

    /// An exempted mode the loops make ring longer than its own damping does fails the
    /// requirement (the exemption does not cover a mode the controller drives).
    #[test]
    fn an_exempted_mode_driven_by_the_loops_fails() {
        let own = [None, Some(29.4)];
        // Within the slack: met.
        let s = settled(&[Some(5.0), Some(32.0)], Some(9.4));
        assert!(settling(&s, &[5.0, 0.0], &[false, true], &own).met);
        // Beyond it, or not settled where its own damping would settle it: not met.
        for t in [Some(33.0), None] {
            let s = settled(&[Some(5.0), t], Some(9.4));
            let r = settling(&s, &[5.0, 0.0], &[false, true], &own);
            assert!(!r.met, "{t:?}");
            assert!(
                r.finding.contains(
                    "exempt but slower than the plant's own damping gives it \
                     (29.40 s): the loops drive it"
                ),
                "{}",
                r.finding
            );
            assert!(
                r.remedy
                    .unwrap()
                    .starts_with("an exempted mode rings longer")
            );
        }
        // Its own damping settles it only after the window: "not settled" is what it does.
        let s = settled(&[Some(5.0), None], Some(9.4));
        assert!(settling(&s, &[5.0, 0.0], &[false, true], &[None, Some(95.0)]).met);
    }
}
