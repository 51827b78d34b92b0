//! Analysis of a generated controller (docs/method.md#analysis-definitions, paper §5):
//! settling times.
//!
//! Submodules: `closed_loop` (the modal and classic loops as one minimal discrete state
//! space), `settling` (settling times from exact powers of the closed-loop matrix on a coarse
//! grid, checked against `settling()` here), `noise` (ASD tables, noise at the target),
//! `report` (`modalgen analyze`, JSON `modalgen/analysis/v1`, report.md headline figures),
//! `montecarlo` (robustness, paper §5.4), `sweep` (R1/R2 trade-off, paper §5.3), `plots`
//! (SVG).
//!
//! This module's own simulation:
//! The closed loop is simulated sample by sample: the plant is the ZOH modal model
//! (exact for the nominal plant), the estimator runs in its state-space predictor form
//! (equal to the sum of its banks, which the bank checks verify to ~1e-9), and the modal
//! controllers run their emitted SOS cascades. The drive u[k] is applied at kT.

pub mod closed_loop;
pub mod engage;
pub mod mismatch;
pub mod montecarlo;
pub mod noise;
pub mod plots;
pub mod report;
pub mod robustness;
pub mod settling;
pub mod shaping;
pub mod sweep;
pub mod ticks;
pub mod tolerance;
pub mod verdict;
pub mod worst_case;

use nalgebra::DVector;
use num_complex::Complex64;

use crate::pipeline::Generated;
use crate::sos::Cascade;

use crate::limits::{SETTLING_FRACTION, SETTLING_WINDOW_S};

/// A time as the reports print it (`7.52 s`), or `none` when there is none.
pub fn seconds_or(t: Option<f64>, none: &str) -> String {
    t.map_or_else(|| none.to_string(), |t| format!("{t:.2} s"))
}

/// Settling times in seconds; `None` when a response is still above 10 % of its peak at the
/// end of the window ("not settled").
#[derive(Clone, Debug, PartialEq)]
pub struct Settling {
    /// Per mode: η_i after a unit impulse through the actuator with the largest |B_m| entry.
    pub modes: Vec<Option<f64>>,
    /// Index of the actuator used for each mode.
    pub mode_actuators: Vec<usize>,
    /// The target coordinate after a unit suspension-point impulse (1 m·s).
    pub target: Option<f64>,
}

impl Settling {
    /// The slowest settling time, `None` if anything did not settle.
    pub fn worst(&self) -> Option<f64> {
        self.modes
            .iter()
            .chain(std::iter::once(&self.target))
            .try_fold(0.0f64, |m, t| t.map(|t| m.max(t)))
    }

    /// The slowest settling time over what the settling requirement covers: the target and
    /// every mode not exempted (`exempt[i]`, from `control.modes[i].settling_exempt`:
    /// [`crate::design::ControlSpec::settling_exempt`]); `None` if one of them did not
    /// settle. Equal to [`Settling::worst`] when nothing is exempted.
    pub fn worst_required(&self, exempt: &[bool]) -> Option<f64> {
        worst_required(&self.modes, self.target, exempt)
    }

    /// Whether every response the requirement covers settles within `requirement_s`.
    pub fn meets(&self, exempt: &[bool], requirement_s: f64) -> bool {
        self.worst_required(exempt)
            .is_some_and(|t| t <= requirement_s)
    }
}

/// The exempted modes of `exempt` (per mode, [`crate::design::ControlSpec::settling_exempt`])
/// numbered from 1, as the JSON outputs list them.
pub fn exempt_mode_numbers(exempt: &[bool]) -> Vec<usize> {
    (0..exempt.len())
        .filter(|&i| exempt[i])
        .map(|i| i + 1)
        .collect()
}

/// [`Settling::worst_required`] on its parts (per-mode times, the target's).
pub fn worst_required(modes: &[Option<f64>], target: Option<f64>, exempt: &[bool]) -> Option<f64> {
    modes
        .iter()
        .enumerate()
        .filter(|&(i, _)| !exempt.get(i).copied().unwrap_or(false))
        .map(|(_, t)| t)
        .chain(std::iter::once(&target))
        .try_fold(0.0f64, |m, t| t.map(|t| m.max(t)))
}

/// One cascade's run-time state, direct form II as the RCG runs it
/// (docs/conventions.md#the-stored-form-direct-form-ii).
struct CascadeState<'a> {
    cascade: &'a Cascade,
    history: Vec<[f64; 2]>,
}

impl<'a> CascadeState<'a> {
    fn new(cascade: &'a Cascade) -> Self {
        CascadeState {
            cascade,
            history: vec![[0.0; 2]; cascade.sections.len()],
        }
    }

    fn step(&mut self, x: f64) -> f64 {
        let mut out = x * self.cascade.gain;
        for (s, h) in self.cascade.sections.iter().zip(self.history.iter_mut()) {
            out -= h[0] * s.a1;
            let new = out - h[1] * s.a2;
            out = new + h[0] * s.b1;
            out += h[1] * s.b2;
            h[1] = h[0];
            h[0] = new;
        }
        out
    }
}

/// Simulate the closed loop from plant modal velocity `eta_dot0` (estimator and controllers
/// at rest) and record the outputs `observe(x_p)` at every sample for `samples` samples.
fn simulate(
    g: &Generated,
    eta_dot0: &DVector<f64>,
    samples: usize,
    mut record: impl FnMut(usize, &[f64]),
) {
    let est = &g.estimator;
    let model = &est.model;
    let n = model.state_count();
    let nm = n / 2;
    let ny = model.c.nrows();
    let nu = model.b.ncols();
    let cascades = g.controller_cascades();
    let mut ctrl: Vec<CascadeState> = cascades.iter().map(CascadeState::new).collect();
    // Dense copies in row-major Vec for a tight loop.
    let fmi: Vec<f64> = (0..n * n)
        .map(|k| est.f_minus_identity[(k / n, k % n)])
        .collect();
    let ami: Vec<[f64; 4]> = (0..nm)
        .map(|i| {
            let a = &model.a_minus_identity;
            [
                a[(2 * i, 2 * i)],
                a[(2 * i, 2 * i + 1)],
                a[(2 * i + 1, 2 * i)],
                a[(2 * i + 1, 2 * i + 1)],
            ]
        })
        .collect();
    let drive = &g.controller.drive;
    let mut x = vec![0.0; n];
    for i in 0..nm {
        x[2 * i + 1] = eta_dot0[i];
    }
    let mut q = vec![0.0; n];
    let mut y = vec![0.0; ny];
    let mut f = vec![0.0; nm];
    let mut u = vec![0.0; nu];
    let mut dq = vec![0.0; n];
    for k in 0..samples {
        for (j, yj) in y.iter_mut().enumerate() {
            *yj = (0..nm).map(|i| model.c[(j, 2 * i)] * x[2 * i]).sum();
        }
        record(k, &x);
        for i in 0..nm {
            f[i] = ctrl[i].step(q[2 * i]);
        }
        for (a, ua) in u.iter_mut().enumerate() {
            *ua = (0..nm).map(|i| drive[(a, i)] * f[i]).sum();
        }
        // q̂ ← q̂ + (F − I) q̂ + B u + L y
        for r in 0..n {
            let row = &fmi[r * n..(r + 1) * n];
            let mut acc: f64 = row.iter().zip(&q).map(|(a, b)| a * b).sum();
            for (l, ul) in u.iter().enumerate() {
                acc += model.b[(r, l)] * ul;
            }
            for (j, yj) in y.iter().enumerate() {
                acc += est.l[(r, j)] * yj;
            }
            dq[r] = acc;
        }
        for r in 0..n {
            q[r] += dq[r];
        }
        // x ← x + (A − I) x + B u, per mode block.
        for i in 0..nm {
            let (e, v) = (x[2 * i], x[2 * i + 1]);
            let bu: [f64; 2] = [
                (0..nu).map(|l| model.b[(2 * i, l)] * u[l]).sum(),
                (0..nu).map(|l| model.b[(2 * i + 1, l)] * u[l]).sum(),
            ];
            x[2 * i] = e + (ami[i][0] * e + ami[i][1] * v) + bu[0];
            x[2 * i + 1] = v + (ami[i][2] * e + ami[i][3] * v) + bu[1];
        }
    }
}

/// Settling time of a sampled response: time of the last sample with |r| ≥ 10 % of the
/// peak; `None` if that is the last sample of the window (or the response is all zero).
pub fn settling_time(response: &[f64], sample_rate_hz: f64) -> Option<f64> {
    let peak = response.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if peak == 0.0 {
        return None;
    }
    let last = response
        .iter()
        .rposition(|v| v.abs() >= SETTLING_FRACTION * peak)?;
    if last + 1 >= response.len() {
        None
    } else {
        Some(last as f64 / sample_rate_hz)
    }
}

/// Settling times of every mode and of the target (docs/method.md#analysis-definitions).
pub fn settling(g: &Generated) -> Settling {
    let fs = g.design.sample_rate_hz;
    let samples = (SETTLING_WINDOW_S * fs).round() as usize + 1;
    let nm = g.modes.len();
    let bm = &g.modal.input;
    let mode_actuators: Vec<usize> = (0..nm)
        .map(|i| {
            (0..bm.ncols()).fold(0, |best, l| {
                if bm[(i, l)].abs() > bm[(i, best)].abs() {
                    l
                } else {
                    best
                }
            })
        })
        .collect();
    let mut modes = vec![None; nm];
    let mut actuators: Vec<usize> = mode_actuators.clone();
    actuators.sort_unstable();
    actuators.dedup();
    for &l in &actuators {
        // Unit impulse (1 N·s or 1 N·m·s) through actuator l: η̇(0+) = Φᵀ b_l = B_m[:, l].
        let eta_dot0 = bm.column(l).into_owned();
        let wanted: Vec<usize> = (0..nm).filter(|&i| mode_actuators[i] == l).collect();
        let mut traces = vec![Vec::with_capacity(samples); wanted.len()];
        simulate(g, &eta_dot0, samples, |_, x| {
            for (t, &i) in traces.iter_mut().zip(&wanted) {
                t.push(x[2 * i]);
            }
        });
        for (t, &i) in traces.iter().zip(&wanted) {
            modes[i] = settling_time(t, fs);
        }
    }
    // Unit suspension-point impulse (1 m·s): η̇(0+) = Φᵀ B_w.
    let mut target_trace = Vec::with_capacity(samples);
    let ct = &g.estimator.model.c_target;
    simulate(g, &g.modal.ground_input, samples, |_, x| {
        target_trace.push((0..nm).map(|i| ct[2 * i] * x[2 * i]).sum());
    });
    Settling {
        modes,
        mode_actuators,
        target: settling_time(&target_trace, fs),
    }
}

/// Closed-loop sensor-noise transmission to the target at `frequency_hz`
/// (docs/method.md#analysis-definitions, paper Eq. 5.1): |TF from each sensor's noise v_j
/// to z|. With the discrete plant `P_y = C R B`, `P_z = c_z R B`, `R = (zI − A)⁻¹`, and the
/// controller `K` (y → u): `y = P_y u + v`, `u = K y` ⇒ `z = P_z (I − K P_y)⁻¹ K v`.
/// `controller` gives K at a frequency (the assembled banks or the direct state space).
pub fn sensor_noise_transmission(
    g: &Generated,
    frequency_hz: f64,
    controller: impl Fn(f64) -> Option<nalgebra::DMatrix<Complex64>>,
) -> Option<Vec<f64>> {
    let model = &g.estimator.model;
    let fs = model.sample_rate_hz;
    let n = model.state_count();
    let dz = crate::sos::z_minus_one_at(frequency_hz, fs);
    let c = |v: f64| Complex64::new(v, 0.0);
    let zi_minus_a = nalgebra::DMatrix::from_fn(n, n, |i, j| {
        (if i == j { dz } else { c(0.0) }) - c(model.a_minus_identity[(i, j)])
    });
    let rb = zi_minus_a.lu().solve(&model.b.map(c))?;
    let py = model.c.map(c) * &rb;
    let pz = model.c_target.map(c) * &rb;
    let k = controller(frequency_hz)?;
    let nu = k.nrows();
    let sens = nalgebra::DMatrix::<Complex64>::identity(nu, nu) - &k * &py;
    let t = pz * sens.lu().solve(&k)?;
    Some(t.iter().map(|v| v.norm()).collect())
}
