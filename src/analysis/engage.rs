//! Engage, saturation and trip: the emitted controller (its reference model,
//! `simulate::RtController`, bit-identical to the C and Rust) in closed loop with the ZOH
//! modal plant (`estimator::DiscreteModel`, every mode kept), through the events a front end
//! sees when its loop opens (docs/wiring.md, "The controller on its own").
//!
//! # The runs
//!
//! Plant: `x[k+1] = x[k] + (A − I) x[k] + B u_p[k]`, `y[k] = C x[k]`, target `z = c_z x`,
//! state order `[η₁, η̇₁, η₂, η̇₂, …]`, `A − I` block diagonal (one 2×2 block per mode),
//! u_p the drive that reaches the actuators. The disturbance is a suspension-point impulse
//! (the settling requirement's, `limits::SETTLING_REQUIREMENT_S`): at t = 0 the modal
//! velocities are `η̇ = a · Φᵀ B_w` (`ModalModel::ground_input`), the displacements 0, with
//! the amplitude a chosen so that the target's peak |z| over the first 10 s, loop open, is
//! `limits::ENGAGE_SWING_M` (10 µm). Per sample the controller runs its two phases:
//! `u = output(y)`, the plant gets `u_p`, then `update(u_fed)`.
//!
//! * **Engage**: `disengage()` on the controller at rest, the ramp run out with the plant at
//!   rest (y = 0, so nothing moves), then the impulse at t = 0 with the drive off while the
//!   suspension swings; `engage()` at t = `OUTPUTS_OFF_S` (10 s). u_p = u,
//!   u_fed = u. Result: the settling time after the engage (last sample with |z| ≥ 10 % of
//!   the run's peak |z|, minus the engage time; `None` if that is the window's last sample)
//!   and the peak |u_l| after the engage.
//! * **Saturation**: engaged throughout; u_p = clamp(u) at the actuator limits (the
//!   design's `output.actuator_limits`, else the fixed-point full scales, where the
//!   fixed-point drive saturates); the impulse is doubled (from the 10 µm swing) until the
//!   drive is at a limit on and off over a span of at least `SATURATION_MIN_S` (1 s, from
//!   the first to the last clamped sample; at most 30 doublings). Two variants: u_fed = u_p (the applied drive, the wiring modalgen asks
//!   for) and u_fed = u (the computed drive, unclamped, as a front end that feeds the
//!   controller's own output back, i.e. a limiter downstream tighter than the controller's
//!   own clamp). Result per variant: the recovery time, from the impulse to the last sample
//!   with |z| ≥ 10 % of the applied-drive run's peak |z| (one threshold for both); `None` if still above
//!   at the end of the 100 s window or if the run diverged (a non-finite value, or |z| above
//!   10⁶ × the clamped run's peak).
//! * **Trip**: engaged from t = 0; at `TRIP_AT_S` (2 s) a watchdog forces the drive to 0
//!   (u_p = 0, u_fed = 0) and the front end calls `disengage()`; 10 s later it calls
//!   `engage()` and the drive passes again (u_p = u_fed = u). Result: the settling time after
//!   the re-engage (as for the engage) and the growth of the estimates during the trip
//!   (largest max |η̂_i| over the trip / its value just before: bounded, no runaway). For
//!   comparison the same trip without `disengage()`/`engage()` (the drive reconnected at once
//!   after 10 s), the estimator fed the applied drive (0) or the computed drive (u_fed = u,
//!   as a front end that feeds the controller's own output back behind a DAC forced to 0):
//!   the two differ only in what the estimator is fed, and are measured against the same
//!   threshold (10 % of the applied-fed run's peak).
//!
//! Every run lasts the engage ramp and then a window W after its last event (the impulse,
//! the engage, the re-engage): W = 6 τ, τ = −1/(fs ln ρ) the time constant of the slowest
//! closed-loop pole (ρ the closed-loop spectral radius), at least `MIN_WINDOW_S` (20 s) and
//! at most `SETTLING_WINDOW_S` (100 s, the window of the settling times). This is a
//! heuristic, not a bound: 6 τ after the loop reaches full gain its slowest mode has decayed
//! by e⁻⁶ ≈ 0.25 %, but a non-normal transient or modes cancelling in z could still bring
//! |z| back above 10 % of its peak later. As a guard, a last crossing of the threshold in the
//! last quarter of the window counts as "not settled" (`None`), so a response still near the
//! threshold at the end is never reported as settled. The runs cost a fraction of the
//! settling times' 100 s window (`tests/engage.rs` prints the times).
//!
use crate::limits::{
    ENGAGE_SWING_M, OUTPUTS_OFF_S, SATURATION_MIN_S, SETTLING_FRACTION, SETTLING_WINDOW_S,
};
use crate::pipeline::Generated;
use crate::simulate::{Layout, RtController};

/// When the watchdog trips in the trip run: 2 s after the impulse.
pub const TRIP_AT_S: f64 = 2.0;
/// The saturation run's search for its impulse looks at the first 5 s.
const SEARCH_WINDOW_S: f64 = 5.0;
/// Shortest run window after the last event (module doc).
const MIN_WINDOW_S: f64 = 20.0;
/// At most this many doublings of the impulse in the saturation run.
const MAX_DOUBLINGS: usize = 30;
/// A saturation run has diverged once |z| exceeds this many times the applied-drive run's
/// peak.
const DIVERGED: f64 = 1e6;
/// One plotted point per this many samples (the traces are for the eye).
const PLOT_DECIMATION: usize = 64;

/// A recorded run, decimated for plotting: time (s), target z (m or rad), drives (design
/// units, per actuator).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trace {
    pub time_s: Vec<f64>,
    pub target: Vec<f64>,
    pub drive: Vec<Vec<f64>>,
}

/// The engage run.
#[derive(Clone, Debug, PartialEq)]
pub struct EngageRun {
    /// From the engage to settled; `None`: not settled within the window.
    pub settling_s: Option<f64>,
    /// Largest |u_l| after the engage, per actuator (design units).
    pub peak_drive: Vec<f64>,
    pub trace: Trace,
}

/// The saturation run.
#[derive(Clone, Debug, PartialEq)]
pub struct SaturationRun {
    /// The limits used (design units, per actuator) and whether they are the design's
    /// `output.actuator_limits` (else the fixed-point full scales).
    pub limits: Vec<f64>,
    pub design_limits: bool,
    /// The impulse relative to the 10 µm swing's.
    pub impulse_scale: f64,
    /// Span from the first to the last sample with a drive at its limit, applied-drive run.
    pub clamped_s: f64,
    /// Recovery (impulse to settled) with the estimator fed the applied / the computed
    /// drive; `None`: not recovered within the window (or diverged).
    pub recovery_s_applied: Option<f64>,
    pub recovery_s_computed: Option<f64>,
    /// The computed-drive run diverged (rather than merely not settling).
    pub computed_diverged: bool,
    pub applied: Trace,
    pub computed: Trace,
}

/// The trip run.
#[derive(Clone, Debug, PartialEq)]
pub struct TripRun {
    /// From the re-engage to settled; `None`: not settled within the window.
    pub settling_s: Option<f64>,
    /// Largest max |η̂_i| during the trip / its value just before the trip.
    pub estimate_growth: f64,
    /// The same trip without `disengage()`/`engage()` (the drive reconnected at once), the
    /// estimator fed the applied drive (0) or the computed drive: settling after the
    /// reconnection and the estimate's growth, each.
    pub settling_s_no_ramp: [Option<f64>; 2],
    pub estimate_growth_no_ramp: [f64; 2],
    pub trace: Trace,
    /// The no-disengage trip with the computed drive fed back.
    pub trace_computed: Trace,
}

/// The three runs of a design.
#[derive(Clone, Debug, PartialEq)]
pub struct EngageAnalysis {
    /// Samples of the engage ramp (0: at once) and the ramp in seconds.
    pub ramp_samples: u32,
    pub ramp_s: f64,
    /// The window W after each run's last event (module doc), seconds.
    pub window_s: f64,
    pub engage: EngageRun,
    pub saturation: SaturationRun,
    pub trip: TripRun,
}

impl EngageAnalysis {
    /// What each verdict compares against: the settling requirement after the ramp.
    pub fn settling_allowance_s(&self, requirement_s: f64) -> f64 {
        requirement_s + self.ramp_s
    }
}

/// The ZOH modal plant as a tight loop over its 2×2 blocks.
struct Plant {
    /// Per mode: `A − I` block (row-major) and the B rows of η and η̇.
    blocks: Vec<[f64; 4]>,
    b: Vec<Vec<f64>>,
    c: Vec<Vec<f64>>,
    c_target: Vec<f64>,
    x: Vec<f64>,
    y: Vec<f64>,
    /// `Φᵀ B_w` per mode.
    ground: Vec<f64>,
}

impl Plant {
    /// At rest, or kicked by `impulse` when `impulse` ≠ 0 (see [`Plant::kick`]).
    fn new(g: &Generated, impulse: f64) -> Plant {
        let m = &g.estimator.model;
        let nm = m.state_count() / 2;
        let blocks = (0..nm)
            .map(|i| {
                let e = &m.a_minus_identity;
                [
                    e[(2 * i, 2 * i)],
                    e[(2 * i, 2 * i + 1)],
                    e[(2 * i + 1, 2 * i)],
                    e[(2 * i + 1, 2 * i + 1)],
                ]
            })
            .collect();
        let mut plant = Plant {
            blocks,
            b: m.b
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
            c: m.c
                .row_iter()
                .map(|r| r.iter().copied().collect())
                .collect(),
            c_target: m.c_target.iter().copied().collect(),
            y: vec![0.0; m.c.nrows()],
            x: vec![0.0; 2 * nm],
            ground: g.modal.ground_input.iter().copied().collect(),
        };
        plant.kick(impulse);
        plant
    }

    /// A suspension-point impulse of amplitude a: `η̇ += a · Φᵀ B_w`.
    fn kick(&mut self, impulse: f64) {
        for (i, &w) in self.ground.iter().enumerate() {
            self.x[2 * i + 1] += impulse * w;
        }
    }

    fn sense(&mut self) -> f64 {
        for (y, row) in self.y.iter_mut().zip(&self.c) {
            *y = row.iter().zip(&self.x).map(|(c, x)| c * x).sum();
        }
        self.c_target.iter().zip(&self.x).map(|(c, x)| c * x).sum()
    }

    fn advance(&mut self, u: &[f64]) {
        for (i, e) in self.blocks.iter().enumerate() {
            let (p, v) = (self.x[2 * i], self.x[2 * i + 1]);
            let mut dp = e[0] * p + e[1] * v;
            let mut dv = e[2] * p + e[3] * v;
            for (l, &u_l) in u.iter().enumerate() {
                dp += self.b[2 * i][l] * u_l;
                dv += self.b[2 * i + 1][l] * u_l;
            }
            self.x[2 * i] = p + dp;
            self.x[2 * i + 1] = v + dv;
        }
    }
}

/// What the front end does at a sample: whether the drive reaches the plant, what the
/// estimator is fed, and calls to `engage`/`disengage` before the sample.
#[derive(Clone, Copy, PartialEq)]
enum Feed {
    /// u_p = clamp(u) (no clamp without limits), u_fed = u_p.
    Applied,
    /// u_p = clamp(u), u_fed = u.
    Computed,
    /// u_p = 0, u_fed = 0 (watchdog trip).
    Tripped,
    /// u_p = 0, u_fed = u (watchdog trip, the computed drive fed back).
    TrippedComputed,
}

/// The recorded outcome of one run.
struct Run {
    /// |z| per sample.
    target_abs: Vec<f64>,
    /// Per sample, whether some drive was at its limit.
    clamped: Vec<bool>,
    /// Largest |u_l| per actuator from `peak_from` on.
    peak_drive: Vec<f64>,
    diverged: bool,
    trace: Trace,
    /// Largest max |η̂_i| over the trip and its value just before the trip.
    trip_state: (f64, f64),
}

/// One closed-loop run: the controller of `layout`, the impulse amplitude, the limits the
/// plant-side clamp applies (`None`: none), the run's length, the sample from which the
/// peak drive counts, the schedule (`schedule(k)`: the feed at sample k and the call before
/// it, `Some(true)` engage, `Some(false)` disengage) and the |z| beyond which the run has
/// diverged.
struct RunSpec<'a> {
    /// Samples run at rest before the impulse (not recorded; the schedule's sample 0 is the
    /// first of them).
    prelude: usize,
    layout: &'a Layout,
    impulse: f64,
    limits: Option<&'a [f64]>,
    samples: usize,
    peak_from: usize,
    schedule: &'a (dyn Fn(usize) -> (Feed, Option<bool>) + Sync),
    diverge_at: f64,
}

/// The drive the plant receives (`up`) from the computed one (`u`): 0 while tripped, else
/// clamped to `limits`. True when a drive was clamped.
fn apply_drive(feed: Feed, limits: Option<&[f64]>, u: &[f64], up: &mut [f64]) -> bool {
    let mut any = false;
    for (l, (p, &v)) in up.iter_mut().zip(u).enumerate() {
        *p = match (feed, limits) {
            (Feed::Tripped | Feed::TrippedComputed, _) => 0.0,
            (_, Some(lim)) if v > lim[l] => {
                any = true;
                lim[l]
            }
            (_, Some(lim)) if v < -lim[l] => {
                any = true;
                -lim[l]
            }
            _ => v,
        };
    }
    any
}

/// One closed-loop run of the emitted controller's reference model against the ZOH plant,
/// both phases every sample, as `spec` schedules the feed and the engage calls. Long: the
/// sample loop reads in the order the front end runs (sense, output, clamp, update,
/// advance, record).
fn run(g: &Generated, spec: &RunSpec) -> Run {
    let RunSpec {
        prelude,
        layout,
        impulse,
        limits,
        samples,
        peak_from,
        schedule,
        diverge_at,
    } = *spec;
    let fs = g.design.sample_rate_hz;
    let nu = layout.actuator_count;
    let mut plant = Plant::new(g, if prelude == 0 { impulse } else { 0.0 });
    let mut rt = RtController::from_layout(layout.clone());
    let mut u = vec![0.0; nu];
    let mut up = vec![0.0; nu];
    let mut target_abs = Vec::with_capacity(samples);
    let mut clamped = Vec::with_capacity(samples);
    let mut trace = Trace {
        drive: vec![Vec::new(); nu],
        ..Trace::default()
    };
    let mut peak_drive = vec![0.0f64; nu];
    let mut diverged = false;
    let mut trip_state = (0.0f64, f64::NAN);
    for k in 0..prelude + samples {
        if k == prelude && prelude > 0 {
            plant.kick(impulse);
        }
        let (feed, call) = schedule(k);
        match call {
            Some(true) => rt.engage(),
            Some(false) => rt.disengage(),
            None => {}
        }
        if matches!(feed, Feed::Tripped | Feed::TrippedComputed) {
            let m = rt.estimate_magnitude();
            if trip_state.1.is_nan() {
                trip_state.1 = m;
            }
            trip_state.0 = trip_state.0.max(m);
        }
        let z = plant.sense();
        rt.output_into(&plant.y, &mut u);
        let any = apply_drive(feed, limits, &u, &mut up);
        match feed {
            Feed::Computed | Feed::TrippedComputed => rt.update(&u),
            Feed::Applied | Feed::Tripped => rt.update(&up),
        }
        plant.advance(&up);
        if k < prelude {
            continue;
        }
        let k = k - prelude;
        if k >= peak_from {
            for (p, v) in peak_drive.iter_mut().zip(&up) {
                *p = p.max(v.abs());
            }
        }
        target_abs.push(z.abs());
        clamped.push(any);
        if k % PLOT_DECIMATION == 0 {
            trace.time_s.push(k as f64 / fs);
            trace.target.push(z);
            for (d, &v) in trace.drive.iter_mut().zip(&up) {
                d.push(v);
            }
        }
        if !z.is_finite() || z.abs() > diverge_at {
            diverged = true;
            break;
        }
    }
    Run {
        target_abs,
        clamped,
        peak_drive,
        diverged,
        trace,
        trip_state,
    }
}

/// The run's peak |z|.
fn peak(r: &Run) -> f64 {
    r.target_abs.iter().fold(0.0f64, |m, &v| m.max(v))
}

/// Seconds from sample `from` to the last sample with |z| ≥ 10 % of `reference_peak`;
/// `None` if the run diverged or that sample lies in the last quarter of the window after
/// `from` (too close to the end to call the response settled: module doc).
fn settled_after(r: &Run, from: usize, fs: f64, reference_peak: f64) -> Option<f64> {
    let threshold = SETTLING_FRACTION * reference_peak;
    let Some(last) = r.target_abs.iter().rposition(|&v| v >= threshold) else {
        return (!r.diverged).then_some(0.0);
    };
    let len = r.target_abs.len();
    if r.diverged || 4 * (len - last) < len.saturating_sub(from) {
        return None;
    }
    Some(last.saturating_sub(from) as f64 / fs)
}

/// The impulse amplitude whose loop-open target swing peaks at [`ENGAGE_SWING_M`] over the
/// first `OUTPUTS_OFF_S`.
fn swing_impulse(g: &Generated) -> f64 {
    let samples = (OUTPUTS_OFF_S * g.design.sample_rate_hz) as usize;
    let mut plant = Plant::new(g, 1.0);
    let zero = vec![0.0; g.design.actuators.len()];
    let mut peak = 0.0f64;
    for _ in 0..samples {
        peak = peak.max(plant.sense().abs());
        plant.advance(&zero);
    }
    if peak > 0.0 {
        ENGAGE_SWING_M / peak
    } else {
        1.0
    }
}

/// The window W after a run's last event, in samples (module doc).
fn window_samples(g: &Generated) -> usize {
    let fs = g.design.sample_rate_hz;
    let rho = g.closed_loop_spectral_radius();
    let tau = if rho < 1.0 && rho > 0.0 {
        -1.0 / (fs * rho.ln())
    } else {
        f64::INFINITY
    };
    let w = (6.0 * tau).clamp(MIN_WINDOW_S, SETTLING_WINDOW_S);
    (w * fs).round() as usize
}

/// The three runs (module doc) for a complete, stable generation; the engage and trip runs
/// on one thread, the saturation runs on another.
pub fn analyse(g: &Generated) -> EngageAnalysis {
    let fs = g.design.sample_rate_hz;
    let window = window_samples(g);
    let layout = Layout::new(&g.controller);
    let impulse = swing_impulse(g);
    let ((engage, trip), saturation) = rayon::join(
        || {
            rayon::join(
                || engage_run(g, &layout, impulse, window),
                || trip_run(g, &layout, impulse, window),
            )
        },
        || saturation_run(g, &layout, impulse, window),
    );
    EngageAnalysis {
        ramp_samples: g.controller.engage_ramp_samples,
        ramp_s: f64::from(g.controller.engage_ramp_samples) / fs,
        window_s: window as f64 / fs,
        engage,
        saturation,
        trip,
    }
}

fn engage_run(g: &Generated, layout: &Layout, impulse: f64, window: usize) -> EngageRun {
    let fs = g.design.sample_rate_hz;
    let off = (OUTPUTS_OFF_S * fs).round() as usize;
    // Disengaged at rest first, for the whole ramp, so that the outputs are off (gain 0)
    // when the impulse comes.
    let prelude = layout.engage_steps() as usize;
    let schedule = move |k: usize| {
        let call = if k == 0 {
            Some(false)
        } else if k == prelude + off {
            Some(true)
        } else {
            None
        };
        (Feed::Applied, call)
    };
    let r = run(
        g,
        &RunSpec {
            prelude,
            layout,
            impulse,
            limits: None,
            samples: off + layout.engage_ramp_samples as usize + window,
            peak_from: off,
            schedule: &schedule,
            diverge_at: f64::INFINITY,
        },
    );
    EngageRun {
        settling_s: settled_after(&r, off, fs, peak(&r)),
        peak_drive: r.peak_drive,
        trace: r.trace,
    }
}

fn trip_run(g: &Generated, layout: &Layout, impulse: f64, window: usize) -> TripRun {
    let fs = g.design.sample_rate_hz;
    let trip_at = (TRIP_AT_S * fs).round() as usize;
    let back = trip_at + (OUTPUTS_OFF_S * fs).round() as usize;
    // feed during the trip; `ramped`: disengage() at the trip and engage() at its end.
    let once = |tripped: Feed, ramped: bool| {
        let schedule = move |k: usize| {
            if (trip_at..back).contains(&k) {
                (tripped, (ramped && k == trip_at).then_some(false))
            } else {
                (Feed::Applied, (ramped && k == back).then_some(true))
            }
        };
        let ramp = if ramped {
            layout.engage_ramp_samples as usize
        } else {
            0
        };
        run(
            g,
            &RunSpec {
                prelude: 0,
                layout,
                impulse,
                limits: None,
                samples: back + ramp + window,
                peak_from: back,
                schedule: &schedule,
                diverge_at: f64::INFINITY,
            },
        )
    };
    let growth = |r: &Run| {
        if r.trip_state.1 > 0.0 {
            r.trip_state.0 / r.trip_state.1
        } else {
            1.0
        }
    };
    let recommended = once(Feed::Tripped, true);
    let applied = once(Feed::Tripped, false);
    let computed = once(Feed::TrippedComputed, false);
    let reference = peak(&applied);
    TripRun {
        settling_s: settled_after(&recommended, back, fs, peak(&recommended)),
        estimate_growth: growth(&recommended),
        settling_s_no_ramp: [
            settled_after(&applied, back, fs, reference),
            settled_after(&computed, back, fs, reference),
        ],
        estimate_growth_no_ramp: [growth(&applied), growth(&computed)],
        trace: recommended.trace,
        trace_computed: computed.trace,
    }
}

fn saturation_run(g: &Generated, layout: &Layout, impulse: f64, window: usize) -> SaturationRun {
    let fs = g.design.sample_rate_hz;
    // The plant-side clamp is applied by the run itself; the controller's own clamp (the
    // same operation on the same values) is left out so that the computed-drive variant can
    // feed the unclamped drive back.
    let mut unclamped = layout.clone();
    unclamped.actuator_limits = None;
    let (limits, design_limits) = match &g.controller.actuator_limits {
        Some(l) => (l.clone(), true),
        None => (
            g.design.output.fixed_point.actuator_full_scale.clone(),
            false,
        ),
    };
    let clamp_span = |r: &Run| {
        let first = r.clamped.iter().position(|&c| c);
        let last = r.clamped.iter().rposition(|&c| c);
        match (first, last) {
            (Some(a), Some(b)) => (b - a + 1) as f64 / fs,
            _ => 0.0,
        }
    };
    let applied_feed = |_: usize| (Feed::Applied, None);
    let computed_feed = |_: usize| (Feed::Computed, None);
    let spec = |scale: f64, samples: usize| RunSpec {
        prelude: 0,
        layout: &unclamped,
        impulse: impulse * scale,
        limits: Some(&limits),
        samples,
        peak_from: 0,
        schedule: &applied_feed,
        diverge_at: f64::INFINITY,
    };
    // The search runs over a shorter window: an impulse's largest drives come in its first
    // seconds. A first run without clamping gives the scale at which a drive would reach its
    // limit (the loop is linear until then); from twice that the impulse doubles.
    let search = ((SEARCH_WINDOW_S * fs).round() as usize).min(window);
    let mut scale = 1.0;
    let first = run(g, &spec(scale, search));
    if clamp_span(&first) < SATURATION_MIN_S {
        let min_limit = limits.iter().copied().fold(f64::INFINITY, f64::min);
        let first_peak = first.peak_drive.iter().copied().fold(0.0f64, f64::max);
        if first_peak > 0.0 && first_peak < min_limit {
            scale = 2.0 * min_limit / first_peak;
        }
        for _ in 0..MAX_DOUBLINGS {
            if clamp_span(&run(g, &spec(scale, search))) >= SATURATION_MIN_S {
                break;
            }
            scale *= 2.0;
        }
    }
    let applied = run(g, &spec(scale, window));
    let peak = peak(&applied);
    let computed = run(
        g,
        &RunSpec {
            schedule: &computed_feed,
            diverge_at: DIVERGED * peak,
            ..spec(scale, window)
        },
    );
    SaturationRun {
        clamped_s: clamp_span(&applied),
        limits: limits.clone(),
        design_limits,
        impulse_scale: scale,
        recovery_s_applied: settled_after(&applied, 0, fs, peak),
        recovery_s_computed: settled_after(&computed, 0, fs, peak),
        computed_diverged: computed.diverged,
        applied: applied.trace,
        computed: computed.trace,
    }
}

/// `Some(t)` as "t s", `None` as `none`.
impl EngageAnalysis {
    /// Whether the runs meet the requirement: the engage and the re-engage after the trip
    /// settle within the settling requirement plus the ramp, and the saturation run recovers
    /// with the applied drive within the window.
    pub fn met(&self, requirement_s: f64) -> bool {
        let allowance = self.settling_allowance_s(requirement_s);
        let within = |t: Option<f64>| t.is_some_and(|t| t <= allowance);
        within(self.engage.settling_s)
            && within(self.trip.settling_s)
            && self.saturation.recovery_s_applied.is_some()
    }

    /// One line for the verdict.
    pub fn finding(&self) -> String {
        format!(
            "settles {} after the engage and {} after a 10 s trip; recovers {} after a \
             saturating impulse",
            super::seconds_or(self.engage.settling_s, "never"),
            super::seconds_or(self.trip.settling_s, "never"),
            super::seconds_or(self.saturation.recovery_s_applied, "never"),
        )
    }

    /// `analyze --json`'s `engage`, `saturation` and `trip` objects (times in s, `null`: not
    /// settled or recovered within the window).
    pub fn json(&self) -> [(&'static str, serde_json::Value); 3] {
        use serde_json::json;
        let s = &self.saturation;
        let t = &self.trip;
        [
            (
                "engage",
                json!({
                    "settling_s": self.engage.settling_s,
                    "peak_drive": self.engage.peak_drive.iter().copied().fold(0.0f64, f64::max),
                    "peak_drive_per_actuator": self.engage.peak_drive,
                    "ramp_s": self.ramp_s,
                    "window_s": self.window_s,
                }),
            ),
            (
                "saturation",
                json!({
                    "recovery_s_applied": s.recovery_s_applied,
                    "recovery_s_computed": s.recovery_s_computed,
                    "computed_diverged": s.computed_diverged,
                    "clamped_span_s": s.clamped_s,
                    "impulse_scale": s.impulse_scale,
                    "limits": s.limits,
                    "design_limits": s.design_limits,
                }),
            ),
            (
                "trip",
                json!({
                    "settling_s": t.settling_s,
                    "estimate_growth": t.estimate_growth,
                    "no_ramp": {
                        "settling_s_applied": t.settling_s_no_ramp[0],
                        "settling_s_computed": t.settling_s_no_ramp[1],
                        "estimate_growth_applied": t.estimate_growth_no_ramp[0],
                        "estimate_growth_computed": t.estimate_growth_no_ramp[1],
                    },
                }),
            ),
        ]
    }
}
