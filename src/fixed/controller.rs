//! The whole fixed-point controller (the emitted code's integer model) and the sensor →
//! actuator pair step check in closed loop.

use super::*;

/// The whole real-time controller in fixed point: the banks of [`fixed_banks`] and the
/// signal formats, run in the per-sample order of `simulate::RtController`.
///
/// Signals (all `i32`, value = n·2^E): sensors y_j at `sensor_exp[j]` (clamped to
/// ±`sensor_limit[j]`, their full scale), modal estimates η̂_i at `eta_exp[i]` (full scale
/// `Σ_j ‖Ey_ij‖₁ Y_j + Σ_l ‖Eu_il‖₁ U_l`), modal forces f_i at `force_exp[i]` (full scale
/// `Σ ‖C_i‖₁ · FS(η̂_i)`), drives u_l at `actuator_exp[l]` (clamped to ±`actuator_limit[l]`,
/// their full scale: the drives saturate there, counted).
///
/// Per sample: 1. `f_i = sat(Σ round(bank output → force_exp))` over the modal controller
/// banks fed with η̂; 2. `acc_i = Σ round(bank output → eta_exp)` over the sensor banks;
/// 3. `u_l = sat(Σ_i round(D_li · f_i → actuator_exp))`, D with B-bit mantissas;
/// then the engage gain c/n on the saturated drive (`u_l = round(u_l · c / n)`, half away
/// from zero, exact in i64; skipped when c = n), c moving one step towards its target as in
/// `simulate::RtController`: this is `output`; 4. (`update(u_applied)`) the sensor banks on
/// the clamped sensors stored by `output`, `acc_i = Σ round(bank output → eta_exp)`, then
/// `acc_i += Σ round(bank output → eta_exp)` over the drive banks fed with the applied
/// drive; 5. `η̂ = sat(acc)`. Sums are in i128 (saturating, never reached); each term is
/// rounded once. The drive limit in counts is the design's `output.actuator_limits` where
/// given (at most the full scale), else the full scale.
#[derive(Clone, Debug, PartialEq)]
pub struct FixedController {
    pub coefficient_bits: u32,
    pub form: Form,
    pub sensor_count: usize,
    pub actuator_count: usize,
    pub mode_count: usize,
    /// In [`Layout`] order.
    pub banks: Vec<FixedBank>,
    /// Per bank: input index, output index, first state slot.
    pub wiring: Vec<(usize, usize, usize)>,
    /// Per bank: its output → the destination signal's exponent.
    pub to_destination: Vec<Term>,
    pub controller_banks: std::ops::Range<usize>,
    pub sensor_banks: std::ops::Range<usize>,
    pub drive_banks: std::ops::Range<usize>,
    pub sensor_exp: Vec<i32>,
    pub sensor_limit: Vec<i32>,
    pub eta_exp: Vec<i32>,
    /// Bound of each modal estimate (design units of η̂), the full scale behind `eta_exp`.
    pub eta_full_scale: Vec<f64>,
    pub force_exp: Vec<i32>,
    /// Bound of each modal force, the full scale behind `force_exp`.
    pub force_full_scale: Vec<f64>,
    pub actuator_exp: Vec<i32>,
    pub actuator_limit: Vec<i32>,
    /// Engage ramp length in samples (0: at once); the gain is c / max(ramp, 1).
    pub engage_ramp_samples: u32,
    /// `u = D f`: per actuator, per mode, the quantised entry and its term f_i → u_l.
    pub drive: Vec<Vec<(Coef, Term)>>,
    pub state_slots: usize,
}

/// The running state of a [`FixedController`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FixedState {
    pub sections: Vec<[i64; 2]>,
    pub eta: Vec<i32>,
    /// How many stores saturated since the last reset (a flag when non-zero).
    pub saturations: u64,
    /// The clamped sensor counts of this sample, stored by `output` for `update`.
    pub y: Vec<i32>,
    /// The engage counter c (gain c / n) and whether it moves towards n or 0.
    pub engage_count: u32,
    pub engaged: bool,
}

pub(super) fn limit_counts(full_scale: f64, e: i32) -> i32 {
    let v = (full_scale * 2f64.powi(-e)).round();
    // ≤ 2^30 by the choice of e.
    v.clamp(1.0, f64::from(i32::MAX)) as i32
}

impl FixedController {
    /// # Panics
    /// If `cfg` has the wrong number of full scales.
    pub fn new(g: &Generated, cfg: &FixedConfig) -> FixedController {
        let layout = Layout::new(&g.controller);
        assert_eq!(cfg.sensor_full_scale.len(), layout.sensor_count);
        assert_eq!(cfg.actuator_full_scale.len(), layout.actuator_count);
        let (banks, eta_fs) = banks_and_eta(&layout, cfg);
        let sig = |fs: f64| exponent_for(fs, SIGNAL_MAGNITUDE_BITS, 0);
        let sensor_exp: Vec<i32> = cfg.sensor_full_scale.iter().map(|&f| sig(f)).collect();
        let actuator_exp: Vec<i32> = cfg.actuator_full_scale.iter().map(|&f| sig(f)).collect();
        let eta_exp: Vec<i32> = eta_fs.iter().map(|&f| sig(f)).collect();
        let mut force_fs = vec![0.0; layout.mode_count];
        for (lb, fb) in layout.banks[layout.controller_banks.clone()]
            .iter()
            .zip(&banks)
        {
            force_fs[lb.output] += fb.output_bound;
        }
        let force_exp: Vec<i32> = force_fs.iter().map(|&f| sig(f)).collect();
        let mut wiring = Vec::with_capacity(banks.len());
        let mut to_destination = Vec::with_capacity(banks.len());
        let mut slot = 0;
        for (k, (lb, fb)) in layout.banks.iter().zip(&banks).enumerate() {
            wiring.push((lb.input, lb.output, slot));
            slot += fb.sections.len();
            let dest = if layout.controller_banks.contains(&k) {
                force_exp[lb.output]
            } else {
                eta_exp[lb.output]
            };
            to_destination.push(Term::unit(fb.output_exp, dest));
        }
        let drive = layout
            .drive
            .iter()
            .zip(&actuator_exp)
            .map(|(row, &eu)| {
                row.iter()
                    .zip(&force_exp)
                    .map(|(&d, &ef)| {
                        let c = Coef::quantise(d, cfg.coefficient_bits);
                        (c, Term::new(c, ef, eu))
                    })
                    .collect()
            })
            .collect();
        FixedController {
            coefficient_bits: cfg.coefficient_bits,
            form: cfg.form,
            sensor_count: layout.sensor_count,
            actuator_count: layout.actuator_count,
            mode_count: layout.mode_count,
            sensor_limit: cfg
                .sensor_full_scale
                .iter()
                .zip(&sensor_exp)
                .map(|(&f, &e)| limit_counts(f, e))
                .collect(),
            actuator_limit: cfg
                .actuator_full_scale
                .iter()
                .enumerate()
                .zip(&actuator_exp)
                .map(|((l, &f), &e)| limit_counts(g.controller.drive_limit(l, f), e))
                .collect(),
            engage_ramp_samples: g.controller.engage_ramp_samples,
            banks,
            wiring,
            to_destination,
            controller_banks: layout.controller_banks.clone(),
            sensor_banks: layout.sensor_banks.clone(),
            drive_banks: layout.drive_banks.clone(),
            sensor_exp,
            eta_exp,
            eta_full_scale: eta_fs,
            force_exp,
            force_full_scale: force_fs,
            actuator_exp,
            drive,
            state_slots: slot,
        }
    }

    /// A state at rest, engaged at gain 1 (the emitted `init_fixed` / `reset`).
    pub fn new_state(&self) -> FixedState {
        FixedState {
            sections: vec![[0; 2]; self.state_slots],
            eta: vec![0; self.mode_count],
            saturations: 0,
            y: vec![0; self.sensor_count],
            engage_count: self.engage_steps(),
            engaged: true,
        }
    }

    /// The engage counter's full value n = max(ramp samples, 1).
    pub fn engage_steps(&self) -> u32 {
        self.engage_ramp_samples.max(1)
    }

    pub(super) fn run_bank(&self, k: usize, st: &mut FixedState, x: i32) -> i128 {
        let (_, _, first) = self.wiring[k];
        let bank = &self.banks[k];
        let slots = &mut st.sections[first..first + bank.sections.len()];
        let y = bank.step(slots, x, &mut st.saturations);
        self.to_destination[k].apply(i64::from(y))
    }

    /// One sample: sensor counts `y` → drive counts `u`: [`FixedController::output_into`]
    /// then [`FixedController::update`] with the same drive. Integer only, no allocation.
    ///
    /// # Panics
    /// If `y` or `u` has the wrong length, or the controller has more than 64 modes.
    pub fn step_into(&self, st: &mut FixedState, y: &[i32], u: &mut [i32]) {
        self.output_into(st, y, u);
        self.update(st, u);
    }

    /// First phase: sensors clamped and stored, modal forces from the delayed estimates,
    /// drives saturated at their limit and scaled by the engage gain.
    ///
    /// # Panics
    /// If `y` or `u` has the wrong length, or the controller has more than 64 modes.
    pub fn output_into(&self, st: &mut FixedState, y: &[i32], u: &mut [i32]) {
        assert_eq!(y.len(), self.sensor_count);
        assert_eq!(u.len(), self.actuator_count);
        assert!(
            self.mode_count <= MAX_MODES && self.sensor_count <= MAX_MODES,
            "at most {MAX_MODES} modes and sensors"
        );
        for (j, &y_j) in y.iter().enumerate() {
            st.y[j] = sat_to(i128::from(y_j), self.sensor_limit[j], &mut st.saturations);
        }
        let mut acc = [0i128; MAX_MODES];
        // Indices come from the layout (checked by `Layout::new`).
        for k in self.controller_banks.clone() {
            let (input, output, _) = self.wiring[k];
            let x = st.eta[input];
            acc[output] = acc[output].saturating_add(self.run_bank(k, st, x));
        }
        let mut f = [0i32; MAX_MODES];
        for (f_i, &a) in f.iter_mut().zip(&acc).take(self.mode_count) {
            *f_i = sat_to(a, i32::MAX, &mut st.saturations);
        }
        for (l, (u_l, row)) in u.iter_mut().zip(&self.drive).enumerate() {
            let mut sum = 0i128;
            for ((_, t), &f_i) in row.iter().zip(&f) {
                sum = sum.saturating_add(t.apply(i64::from(f_i)));
            }
            *u_l = sat_to(sum, self.actuator_limit[l], &mut st.saturations);
        }
        let n = self.engage_steps();
        st.engage_count = crate::simulate::next_engage_count(st.engage_count, st.engaged, n);
        for u_l in u.iter_mut() {
            *u_l = engage_scaled(*u_l, st.engage_count, n);
        }
    }

    /// Second phase: the sensor banks on the stored sensors, the drive banks on the drive
    /// really applied, then the one-sample delay.
    ///
    /// # Panics
    /// If `u_applied` has the wrong length.
    pub fn update(&self, st: &mut FixedState, u_applied: &[i32]) {
        assert_eq!(u_applied.len(), self.actuator_count);
        let mut next = [0i128; MAX_MODES];
        for k in self.sensor_banks.clone() {
            let (input, output, _) = self.wiring[k];
            let x = st.y[input];
            next[output] = next[output].saturating_add(self.run_bank(k, st, x));
        }
        for k in self.drive_banks.clone() {
            let (input, output, _) = self.wiring[k];
            next[output] = next[output].saturating_add(self.run_bank(k, st, u_applied[input]));
        }
        for (e, &n) in st.eta.iter_mut().zip(&next) {
            *e = sat_to(n, i32::MAX, &mut st.saturations);
        }
    }
}

/// Most modes and sensors the allocation-free fixed-point step handles.
const MAX_MODES: usize = 64;

/// `round(u · c / n)`, half away from zero, exact: `(2|u|c + n) div 2n` with the sign of u,
/// in 128 bits (|u| ≤ 2³¹, c < n < 2³²: no overflow); `u` itself when c ≥ n.
pub(crate) fn engage_scaled(u: i32, c: u32, n: u32) -> i32 {
    if c >= n {
        return u;
    }
    let num = 2 * u128::from(u.unsigned_abs()) * u128::from(c) + u128::from(n);
    let q = num / (2 * u128::from(n));
    // q ≤ |u| < 2³¹ + 1 because c < n.
    let q = i64::try_from(q).unwrap_or(0);
    let v = if u < 0 { -q } else { q };
    i32::try_from(v).unwrap_or(0)
}

/// One sensor → actuator pair of the whole-controller check.
#[derive(Clone, Debug, PartialEq)]
pub struct PairStep {
    pub sensor: String,
    pub actuator: String,
    /// The sensor step applied (design units): `step_fraction` of the sensor's full scale,
    /// reduced where needed so that no drive and no sensor signal of the f64 loop exceeds
    /// `step_fraction` of its full scale (of its limit, for a drive with one) (the fixed-point signals saturate at full scale;
    /// the f64 design does not).
    pub step: f64,
    /// max |u_fixed − u_f64| / max |u_f64|.
    pub max_error: f64,
    /// |u_fixed − u_f64| at the last sample / max |u_f64|.
    pub final_error: f64,
    pub peak: f64,
    pub samples: usize,
    /// Saturations of the fixed-point controller during this run (all pairs of the sensor).
    pub saturations: u64,
}

impl PairStep {
    pub fn passes(&self, tolerance: f64) -> bool {
        self.max_error <= tolerance && self.final_error <= tolerance && self.saturations == 0
    }
}

/// The whole-controller step check, in closed loop. The assembled controller is not stable
/// on its own for triple_xp and quad_xp (report.md "controller on its own": spectral radius
/// above 1), so an open-loop step grows without bound in both arithmetics and their difference
/// says nothing. Instead each controller runs in its own loop with the ZOH plant
/// (f64, `estimator.model`): a step of `step_fraction` × full scale is added to sensor j (a
/// sensor offset; reduced to keep drives and sensors within that fraction, see
/// [`PairStep::step`]), the fixed-point loop sees the plant's output through an ideal ADC (rounded to
/// the sensor's counts) and drives it through an ideal DAC; every drive u_l is compared
/// with the f64 loop's (`simulate::RtController`) over 5 time constants of the slowest
/// closed-loop pole.
pub fn controller_step(g: &Generated, cfg: &FixedConfig) -> Vec<PairStep> {
    controller_step_with(g, &FixedController::new(g, cfg), cfg)
}

/// [`controller_step`] of a controller already built from `cfg`: per sensor j, in parallel,
/// 1. the f64 loop with a step of step_fraction × full scale, drives stored;
/// 2. the step actually applied, kept within step_fraction of every full scale;
/// 3. the fixed-point loop with that step, its drives compared with the f64 loop's scaled.
pub fn controller_step_with(
    g: &Generated,
    fc: &FixedController,
    cfg: &FixedConfig,
) -> Vec<PairStep> {
    let plant = ZohPlant::new(g, fc);
    let rho = g.closed_loop_spectral_radius();
    let tau = if rho < 1.0 {
        -1.0 / rho.ln()
    } else {
        f64::INFINITY
    };
    let samples = samples_for(tau, 5.0);
    let d = &g.design;
    // A drive never exceeds its limit where the design has one (both controllers clamp
    // there): the step is kept within step_fraction of it, so the check compares the linear
    // loops and no clamp or saturation acts.
    let drive_range: Vec<f64> = cfg
        .actuator_full_scale
        .iter()
        .enumerate()
        .map(|(l, &f)| g.controller.drive_limit(l, f))
        .collect();
    (0..fc.sensor_count)
        .into_par_iter()
        .flat_map_iter(|j| {
            let a0 = cfg.step_fraction * cfg.sensor_full_scale[j];
            let reference = plant.f64_run(g, j, a0, samples);
            let step = applied_step(&reference, &drive_range, cfg, fc.sensor_exp[j], a0);
            let ratio = step / a0;
            let fixed = plant.fixed_run(fc, j, step, ratio, &reference.drives, samples);
            (0..plant.nu)
                .map(|l| {
                    let pk = ratio * reference.peak[l];
                    let norm = |v: f64| if pk > 0.0 { v / pk } else { v };
                    PairStep {
                        sensor: d.sensors[j].name.clone(),
                        actuator: d.actuators[l].name.clone(),
                        step,
                        max_error: norm(fixed.max_diff[l]),
                        final_error: norm(fixed.last[l]),
                        peak: pk,
                        samples,
                        saturations: fixed.saturations,
                    }
                })
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The ZOH plant of the step check (`estimator.model`, f64), row-major copies of its
/// matrices.
struct ZohPlant {
    am: Vec<f64>,
    bm: Vec<f64>,
    cm: Vec<f64>,
    /// States, sensors, actuators.
    n: usize,
    ny: usize,
    nu: usize,
}

/// Step 1 of [`controller_step_with`]: the f64 loop's drives (`samples × nu`, row by row),
/// each drive's peak and each sensor signal's peak.
struct Reference {
    drives: Vec<f64>,
    peak: Vec<f64>,
    y_peak: Vec<f64>,
}

/// Step 3 of [`controller_step_with`]: per drive, the largest and the last |u_fixed − ratio ·
/// u_f64|, and the fixed-point controller's saturations.
struct FixedRun {
    max_diff: Vec<f64>,
    last: Vec<f64>,
    saturations: u64,
}

impl ZohPlant {
    /// The plant of `g`, with the controller's sensor and actuator counts.
    fn new(g: &Generated, fc: &FixedController) -> ZohPlant {
        let model = &g.estimator.model;
        ZohPlant {
            am: model.a_minus_identity.transpose().iter().copied().collect(),
            bm: model.b.transpose().iter().copied().collect(),
            cm: model.c.transpose().iter().copied().collect(),
            n: model.state_count(),
            ny: fc.sensor_count,
            nu: fc.actuator_count,
        }
    }

    /// x' = x + (A − I) x + B u, through `next` (no allocation per sample).
    fn advance(&self, x: &mut [f64], next: &mut [f64], u: &[f64]) {
        let (n, nu) = (self.n, self.nu);
        for (i, out) in next.iter_mut().enumerate() {
            let mut s = x[i];
            for (j, &x_j) in x.iter().enumerate() {
                s += self.am[i * n + j] * x_j;
            }
            for (l, &u_l) in u.iter().enumerate() {
                s += self.bm[i * nu + l] * u_l;
            }
            *out = s;
        }
        x.copy_from_slice(next);
    }

    /// y = C x.
    fn output(&self, x: &[f64], y: &mut [f64]) {
        let n = self.n;
        for (j, y_j) in y.iter_mut().enumerate() {
            *y_j = (0..n).map(|i| self.cm[j * n + i] * x[i]).sum();
        }
    }

    /// Step 1: the f64 loop (`simulate::RtController`, unclamped: the drives of this pass
    /// scale the step, a linear loop, so no clamp may act in it) with `a0` added to sensor j.
    fn f64_run(&self, g: &Generated, j: usize, a0: f64, samples: usize) -> Reference {
        let (n, ny, nu) = (self.n, self.ny, self.nu);
        let mut layout = crate::simulate::Layout::new(&g.controller);
        layout.actuator_limits = None;
        let mut rt = crate::simulate::RtController::from_layout(layout);
        let mut xa = vec![0.0; n];
        let mut scratch = vec![0.0; n];
        let mut ya = vec![0.0; ny];
        let mut ua = vec![0.0; samples * nu];
        let mut y_peak = vec![0.0f64; ny];
        for k in 0..samples {
            self.output(&xa, &mut ya);
            ya[j] += a0;
            for (p, v) in y_peak.iter_mut().zip(&ya) {
                *p = p.max(v.abs());
            }
            let uk = &mut ua[k * nu..(k + 1) * nu];
            rt.step_into(&ya, uk);
            self.advance(&mut xa, &mut scratch, uk);
        }
        let mut peak = vec![0.0f64; nu];
        for uk in ua.chunks_exact(nu) {
            for (p, v) in peak.iter_mut().zip(uk) {
                *p = p.max(v.abs());
            }
        }
        Reference {
            drives: ua,
            peak,
            y_peak,
        }
    }

    /// Step 3: the fixed-point loop with `step` added to sensor j, the plant's output through
    /// an ideal ADC (rounded to the sensor's counts) and the drives through an ideal DAC,
    /// compared with the f64 drives `ua` scaled by `ratio`.
    fn fixed_run(
        &self,
        fc: &FixedController,
        j: usize,
        step: f64,
        ratio: f64,
        ua: &[f64],
        samples: usize,
    ) -> FixedRun {
        let (n, ny, nu) = (self.n, self.ny, self.nu);
        let mut st = fc.new_state();
        let mut xb = vec![0.0; n];
        let mut scratch = vec![0.0; n];
        let mut yb = vec![0.0; ny];
        let mut yb_counts = vec![0i32; ny];
        let mut ub_counts = vec![0i32; nu];
        let mut ub = vec![0.0; nu];
        let mut max_diff = vec![0.0f64; nu];
        let mut last = vec![0.0f64; nu];
        for k in 0..samples {
            self.output(&xb, &mut yb);
            yb[j] += step;
            for ((c, &v), &e) in yb_counts.iter_mut().zip(&yb).zip(&fc.sensor_exp) {
                *c = to_counts(v, e);
            }
            fc.step_into(&mut st, &yb_counts, &mut ub_counts);
            for ((v, &c), &e) in ub.iter_mut().zip(&ub_counts).zip(&fc.actuator_exp) {
                *v = f64::from(c) * 2f64.powi(e);
            }
            for l in 0..nu {
                let dl = (ub[l] - ratio * ua[k * nu + l]).abs();
                max_diff[l] = max_diff[l].max(dl);
                last[l] = dl;
            }
            self.advance(&mut xb, &mut scratch, &ub);
        }
        FixedRun {
            max_diff,
            last,
            saturations: st.saturations,
        }
    }
}

/// Step 2 of [`controller_step_with`]: the step actually applied, at most step_fraction ×
/// full scale on every drive (`drive_range`) and every sensor, on the sensor's count grid
/// (exponent `e_y`); the f64 drives scale with it (a linear loop).
fn applied_step(
    reference: &Reference,
    drive_range: &[f64],
    cfg: &FixedConfig,
    e_y: i32,
    a0: f64,
) -> f64 {
    let mut factor = 1.0f64;
    for (p, &fs) in reference
        .peak
        .iter()
        .zip(drive_range)
        .chain(reference.y_peak.iter().zip(&cfg.sensor_full_scale))
    {
        if *p > 0.0 {
            factor = factor.min(cfg.step_fraction * fs / p);
        }
    }
    f64::from(to_counts(a0 * factor, e_y)) * 2f64.powi(e_y)
}
