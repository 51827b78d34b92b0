//! Engage, saturation and trips: the two-phase controller (`output` then `update` with the
//! drive really applied), its engage gain and limits, and the closed-loop runs of
//! `analysis::engage`.

mod common;

use std::time::Instant;

use modalgen::analysis::engage;
use modalgen::simulate::{Layout, RtController, Stimulus};

/// Today's `step`, written out independently from the layout tables in the order
/// docs/wiring.md#per-sample gives (controllers, sensor banks, drive sum, drive banks,
/// delay), with no limits and no engage gain: what the controller computed before the
/// two-phase API existed.
struct OneStep {
    layout: Layout,
    sections: Vec<[f64; 2]>,
    eta: Vec<f64>,
}

impl OneStep {
    fn new(layout: Layout) -> OneStep {
        OneStep {
            sections: vec![[0.0; 2]; layout.biquads.len()],
            eta: vec![0.0; layout.mode_count],
            layout,
        }
    }

    fn bank(&mut self, b: usize, x: f64) -> f64 {
        let bank = &self.layout.banks[b];
        let mut v = x * bank.gain;
        for k in bank.sections.clone() {
            v = self.layout.biquads[k].step(&mut self.sections[k], v);
        }
        v
    }

    fn step(&mut self, y: &[f64]) -> Vec<f64> {
        let l = self.layout.clone();
        let mut f = vec![0.0; l.mode_count];
        for b in l.controller_banks.clone() {
            let x = self.eta[l.banks[b].input];
            f[l.banks[b].output] += self.bank(b, x);
        }
        let mut next = vec![0.0; l.mode_count];
        for b in l.sensor_banks.clone() {
            next[l.banks[b].output] += self.bank(b, y[l.banks[b].input]);
        }
        let u: Vec<f64> = l
            .drive
            .iter()
            .map(|row| {
                let mut acc = 0.0;
                for (d, f_i) in row.iter().zip(&f) {
                    acc += d * f_i;
                }
                acc
            })
            .collect();
        for b in l.drive_banks.clone() {
            next[l.banks[b].output] += self.bank(b, u[l.banks[b].input]);
        }
        self.eta = next;
        u
    }
}

#[test]
fn two_phase_calls_give_exactly_the_one_step_controller_when_nothing_saturates() {
    for name in common::shipped() {
        let g = common::generate(&name);
        let mut layout = Layout::new(&g.controller);
        // Without limits: nothing clamps (a clamp is not part of the old step).
        layout.actuator_limits = None;
        let ny = layout.sensor_count;
        let nu = layout.actuator_count;
        let y = Stimulus::Random { seed: 3 }.samples(ny, 20_000);
        let mut old = OneStep::new(layout.clone());
        let mut two = RtController::from_layout(layout.clone());
        let mut stepped = RtController::from_layout(layout);
        let mut u = vec![0.0; nu];
        for (k, yk) in y.chunks_exact(ny).enumerate() {
            let want = old.step(yk);
            two.output_into(yk, &mut u);
            let applied = u.clone();
            two.update(&applied);
            let s = stepped.step(yk);
            for l in 0..nu {
                assert_eq!(
                    u[l].to_bits(),
                    want[l].to_bits(),
                    "{name} sample {k} drive {l}"
                );
                assert_eq!(s[l].to_bits(), want[l].to_bits(), "{name} step, sample {k}");
            }
        }
    }
}

#[test]
fn engage_gain_ramps_linearly_and_clamp_holds_the_limit() {
    let g = common::generate("triple_x");
    let mut layout = Layout::new(&g.controller);
    layout.engage_ramp_samples = 4;
    layout.actuator_limits = Some(vec![1e-9; layout.actuator_count]);
    let mut c = RtController::from_layout(layout.clone());
    assert_eq!(c.engage_gain(), 1.0);
    c.disengage();
    let ny = layout.sensor_count;
    let y = vec![1e-3; ny];
    let mut u = vec![0.0; layout.actuator_count];
    let mut gains = Vec::new();
    for _ in 0..6 {
        c.output_into(&y, &mut u);
        c.update(&u);
        gains.push(c.engage_gain());
    }
    assert_eq!(gains, [0.75, 0.5, 0.25, 0.0, 0.0, 0.0]);
    c.engage();
    for k in 0..6 {
        c.output_into(&y, &mut u);
        let gain = c.engage_gain();
        assert_eq!(gain, [0.25, 0.5, 0.75, 1.0, 1.0, 1.0][k]);
        for &v in &u {
            assert!(v.abs() <= 1e-9 * gain, "|u| = {v:e} above the ramped limit");
        }
        c.update(&u);
    }
}

/// Max |state| over each tenth of a run of `samples` samples of sensor noise (no plant: the
/// loop is open), feeding `update` with `fed(u)`.
fn open_loop_growth(
    c: &mut RtController,
    samples: usize,
    fed: &dyn Fn(&[f64]) -> Vec<f64>,
) -> Vec<f64> {
    let ny = c.layout().sensor_count;
    let y = Stimulus::Random { seed: 11 }.samples(ny, samples);
    let mut u = vec![0.0; c.layout().actuator_count];
    let mut tenths = vec![0.0f64; 10];
    for (k, yk) in y.chunks_exact(ny).enumerate() {
        // Sensor noise of 1e-9 (m or rad).
        let yk: Vec<f64> = yk.iter().map(|v| 1e-9 * v).collect();
        c.output_into(&yk, &mut u);
        c.update(&fed(&u));
        let t = k * 10 / samples;
        tenths[t] = tenths[t].max(c.state_magnitude());
        if !c.state_magnitude().is_finite() {
            break;
        }
    }
    tenths
}

#[test]
fn with_outputs_off_the_controller_stays_bounded_where_the_computed_drive_runs_away() {
    // The noise-optimal example triple: its controller fed its own computed drive is
    // unstable (report.md: spectral radius 1.000032, e every 1.9 s).
    let g = common::generate("triple_xp");
    let layout = Layout::new(&g.controller);
    let samples = 1_000_000;
    let zero = vec![0.0; layout.actuator_count];

    // Outputs off (disengaged: the drive is 0 and so is what the estimator is fed).
    let mut off = RtController::from_layout(layout.clone());
    off.disengage();
    let bounded = open_loop_growth(&mut off, samples, &|u| u.to_vec());
    // Engaged but the drive does not reach the actuators (a watchdog trip): fed 0.
    let mut tripped = RtController::from_layout(layout.clone());
    let tripped_growth = open_loop_growth(&mut tripped, samples, &|_| zero.clone());
    // Today's wiring: the computed drive fed back although it is not applied.
    let mut computed = RtController::from_layout(layout);
    let runaway = open_loop_growth(&mut computed, samples, &|u| u.to_vec());
    let e = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:.2e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    println!(
        "outputs off: max |state| per tenth of 10^6 samples: {}",
        e(&bounded)
    );
    println!("tripped, fed 0: {}", e(&tripped_growth));
    println!("fed the computed drive: {}", e(&runaway));
    for t in [&bounded, &tripped_growth] {
        // Stationary: the last tenth is no larger than twice the second (after the
        // estimator's transient), and finite.
        assert!(t[9].is_finite() && t[9] <= 2.0 * t[1], "{t:?}");
    }
    // 10⁶ samples at 16384 Hz are 61 s, 32 growth times of 1.9 s: the computed-drive
    // controller grows by many orders of magnitude (or overflows).
    assert!(
        !runaway[9].is_finite() || runaway[9] > 1e6 * runaway[1],
        "{runaway:?}"
    );
}

fn analyse(name: &str) -> engage::EngageAnalysis {
    let g = common::generate(name);
    let t0 = Instant::now();
    let a = engage::analyse(&g);
    let s = &a.saturation;
    println!(
        "{name}: engage settles {:?} s after the engage (ramp {} s), peak drive {:.3?}; \
         saturation: impulse ×{:.1}, clamped {:.2} s, recovery applied {:?} s, computed {:?} \
         s (diverged: {}); trip: settles {:?} s after the re-engage, estimate growth {:.3}; \
         no disengage, applied / computed fed: {:?} s, growth {:.3?}; window {:.1} s; {:.2} s",
        a.engage.settling_s,
        a.ramp_s,
        a.engage.peak_drive,
        s.impulse_scale,
        s.clamped_s,
        s.recovery_s_applied,
        s.recovery_s_computed,
        s.computed_diverged,
        a.trip.settling_s,
        a.trip.estimate_growth,
        a.trip.settling_s_no_ramp,
        a.trip.estimate_growth_no_ramp,
        a.window_s,
        t0.elapsed().as_secs_f64()
    );
    a
}

#[test]
fn saturation_recovers_with_the_applied_drive_on_every_shipped_design() {
    for name in common::shipped() {
        let a = analyse(&name);
        let s = &a.saturation;
        assert!(s.clamped_s >= 1.0, "{name}: clamped {} s", s.clamped_s);
        assert!(
            s.recovery_s_applied.is_some(),
            "{name}: did not recover with the applied drive"
        );
        assert!(a.trip.estimate_growth.is_finite() && a.trip.estimate_growth < 10.0);
        let allowance = a.settling_allowance_s(10.0);
        for (what, t) in [("engage", a.engage.settling_s), ("trip", a.trip.settling_s)] {
            let t = t.unwrap_or_else(|| panic!("{name}: not settled after the {what}"));
            assert!(t <= allowance, "{name}: {what} settles in {t} s");
        }
    }
}

#[test]
fn the_computed_drive_fed_back_does_worse_where_the_controller_is_unstable_alone() {
    // triple_xp (example): fed its own computed drive the controller is unstable alone, so
    // while the drive is clamped its estimate runs away from the plant.
    let a = analyse("triple_xp");
    let s = &a.saturation;
    let applied = s
        .recovery_s_applied
        .expect("recovers with the applied drive");
    match s.recovery_s_computed {
        None => {}
        Some(computed) => assert!(computed > applied, "{computed} vs {applied}"),
    }
    // Tripped for 10 s (5 growth times of 1.9 s) without a disengage: fed the computed drive,
    // the estimates run away from the plant; fed the applied drive (0), they follow it.
    let [applied_growth, computed_growth] = a.trip.estimate_growth_no_ramp;
    assert!(applied_growth < 3.0, "{applied_growth}");
    assert!(
        computed_growth > 10.0 * applied_growth,
        "{computed_growth} vs {applied_growth}"
    );
    let [applied_settle, computed_settle] = a.trip.settling_s_no_ramp;
    let applied_settle = applied_settle.expect("settles after the trip, applied drive fed");
    if let Some(c) = computed_settle {
        assert!(c > applied_settle, "{c} vs {applied_settle}");
    }
}

#[test]
fn controller_sections_switch_with_the_engage_ramp_and_parse_back() {
    use modalgen::banks::Role;
    use modalgen::foton::Item;
    for name in common::shipped() {
        let g = common::generate(&name);
        let text = modalgen::emit::foton::render(&g, &format!("designs/{name}.json")).unwrap();
        let file = modalgen::foton::parse(&text).unwrap();
        let ramp = (g.design.output.engage_ramp_s * g.design.sample_rate_hz).round() as u32;
        let mut seen = 0;
        for block in &file.modules {
            let bank = g
                .controller
                .banks
                .iter()
                .find(|b| b.name == block.name)
                .unwrap();
            for item in &block.items {
                if let Item::Section(s) = item {
                    seen += 1;
                    let want = if bank.role == Role::ModalController && ramp > 0 {
                        (22, ramp)
                    } else {
                        (21, 0)
                    };
                    assert_eq!((s.switching, s.ramp), want, "{name} {}", block.name);
                }
            }
        }
        assert!(seen >= g.controller.banks.len(), "{name}: {seen} sections");
        println!("{name}: {seen} sections, controller ramp {ramp} samples");
    }
}

#[test]
fn analyze_json_reports_the_engage_saturation_and_trip_runs() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_modalgen"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "analyze",
            "designs/triple_x.json",
            "--json",
            "--trials",
            "10",
        ])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let a = engage::analyse(&common::generate("triple_x"));
    let num = |x: &serde_json::Value| x.as_f64();
    assert_eq!(num(&v["engage"]["settling_s"]), a.engage.settling_s);
    assert_eq!(
        num(&v["engage"]["peak_drive"]),
        a.engage.peak_drive.iter().copied().reduce(f64::max)
    );
    assert_eq!(
        num(&v["saturation"]["recovery_s_applied"]),
        a.saturation.recovery_s_applied
    );
    assert_eq!(
        num(&v["saturation"]["recovery_s_computed"]),
        a.saturation.recovery_s_computed
    );
    assert_eq!(num(&v["trip"]["settling_s"]), a.trip.settling_s);
    assert!(a.engage.settling_s.is_some() && a.trip.settling_s.is_some());
}
