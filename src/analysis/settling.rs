//! Settling times (docs/method.md#analysis-definitions) from exact powers of the
//! closed-loop matrix on a coarse time grid plus full-rate refinement, instead of a 16 kHz
//! simulation of the whole window.
//!
//! Definition (unchanged): the time of the last sample at which |r| ≥ 10 % of the peak |r|
//! over the 100 s window, `None` when that is the window's last sample (or r ≡ 0).
//!
//! Method. The grid step is `M = 2^m` samples with `M·f_max/fs ≤ 1/16`, `f_max` the highest
//! closed-loop pole frequency among the poles that persist over 64 samples
//! (`|λ|^64 ≥ 0.01`); the grid states are exact samples, propagated with `A^M − I` formed by
//! repeated squaring of `A − I` (`(I + E)² − I = 2E + E²`, no cancellation). Between grid
//! points a response sampled 16 times per period moves by at most ≈ π/16 of its local
//! amplitude, so
//! * the peak is found by a full-rate scan of the grid intervals next to every grid point
//!   with |r| ≥ 0.9 × the grid maximum (and of the first two intervals, for fast transients,
//!   and the last one);
//! * the last crossing lies between K₁, the last grid point with |r| ≥ 10 % of the peak (an
//!   exact sample, so a lower bound), and K + 1, K the last grid point with |r| ≥ 8 % of the
//!   peak; the intervals of that range with an end ≥ 8 % of the peak are scanned at full
//!   rate.
//! * the grid stops early once a Lyapunov bound proves that no later sample reaches 5 % of
//!   the peak (see `settling_times`).
//!
//! tests/analysis.rs checks the result against `analysis::settling` (the 16 kHz simulation)
//! on every shipped design.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::limits::{SETTLING_FRACTION, SETTLING_WINDOW_S};

/// Grid points per period of the fastest persistent closed-loop pole.
const POINTS_PER_PERIOD: f64 = 16.0;

/// Grid intervals next to grid points with |r| ≥ this × the grid maximum are scanned for
/// the peak (a sinusoid sampled 16 times per period is within cos(π/16) = 0.98 of its
/// peak at the nearest grid point).
const PEAK_RATIO: f64 = 0.9;
/// Grid intervals with an end ≥ this × the 10 % threshold are scanned for the last crossing.
const CROSSING_RATIO: f64 = 0.8;

/// Dense row-major copy of `A − I` for tight loops.
struct Stepper {
    n: usize,
    e: Vec<f64>,
    em: Vec<f64>,
    m: usize,
}

fn dense(a: &DMatrix<f64>) -> Vec<f64> {
    let n = a.nrows();
    (0..n * n).map(|k| a[(k / n, k % n)]).collect()
}

impl Stepper {
    fn step(e: &[f64], n: usize, x: &[f64], out: &mut [f64]) {
        for r in 0..n {
            let row = &e[r * n..(r + 1) * n];
            let mut acc = 0.0;
            for (a, b) in row.iter().zip(x) {
                acc += a * b;
            }
            out[r] = x[r] + acc;
        }
    }
}

/// Grid step (a power of two) for the loop `a_minus_identity` with poles `poles`.
pub fn grid_step(poles: &[Complex64], sample_rate_hz: f64) -> usize {
    let f_max = poles
        .iter()
        .filter(|p| p.norm().powi(64) >= 0.01)
        .map(|p| p.arg().abs() * sample_rate_hz / (2.0 * std::f64::consts::PI))
        .fold(0.0f64, f64::max);
    let limit = if f_max > 0.0 {
        sample_rate_hz / (POINTS_PER_PERIOD * f_max)
    } else {
        1024.0
    };
    let mut m = 1usize;
    while (2 * m) as f64 <= limit && m < 1024 {
        m *= 2;
    }
    m
}

/// Settling times of the responses `outputs · x[k]` (one per row) from the initial state
/// `x0`, for the loop `x[k+1] = (I + E) x[k]`, `E = a_minus_identity`; `grid` from
/// [`grid_step`]. Window: `SETTLING_WINDOW_S` at `sample_rate_hz`.
pub fn settling_times(
    a_minus_identity: &DMatrix<f64>,
    x0: &DVector<f64>,
    outputs: &DMatrix<f64>,
    sample_rate_hz: f64,
    grid: usize,
) -> Vec<Option<f64>> {
    let n = a_minus_identity.nrows();
    let samples = (SETTLING_WINDOW_S * sample_rate_hz).round() as usize + 1;
    let last = samples - 1;
    // A^M − I by squaring.
    let mut em = a_minus_identity.clone();
    let mut m = 1;
    while m < grid {
        em = &em * 2.0 + &em * &em;
        m *= 2;
    }
    let st = Stepper {
        n,
        e: dense(a_minus_identity),
        em: dense(&em),
        m,
    };
    let out_rows: Vec<Vec<f64>> = (0..outputs.nrows())
        .map(|r| (0..n).map(|j| outputs[(r, j)]).collect())
        .collect();
    // Early stop (a rigorous bound, not an approximation): with the Lyapunov matrix
    // P = Σ_k (Aᵀ)^k A^k, V(x) = xᵀ P x never increases along the loop and
    // |c x|² ≤ (c P⁻¹ cᵀ) V(x). Once that bound is below (2.5 % of the peak so far)² for
    // every output, no later sample reaches 5 % of the peak, so no later grid point matters.
    let bounds: Option<(DMatrix<f64>, Vec<f64>)> = lyapunov(a_minus_identity).and_then(|p| {
        let chol = p.clone().cholesky()?;
        let w: Vec<f64> = (0..outputs.nrows())
            .map(|r| {
                let c = outputs.row(r).transpose();
                c.dot(&chol.solve(&c))
            })
            .collect();
        Some((p, w))
    });
    // Grid states at k·M, k = 0..=G, G·M ≤ last.
    let mut g_count = last / st.m + 1;
    let mut states = vec![0.0; g_count * n];
    states[..n].copy_from_slice(x0.as_slice());
    let mut peaks = vec![0.0f64; out_rows.len()];
    for k in 1..g_count {
        let (prev, cur) = states.split_at_mut(k * n);
        Stepper::step(&st.em, n, &prev[(k - 1) * n..], &mut cur[..n]);
        let x = &cur[..n];
        for (p, c) in peaks.iter_mut().zip(&out_rows) {
            *p = p.max(dot(c, x).abs());
        }
        if let Some((p, w)) = &bounds
            && k % 64 == 0
        {
            let xv = DVector::from_column_slice(x);
            let v = xv.dot(&(p * &xv));
            if w.iter()
                .zip(&peaks)
                .all(|(w, pk)| w * v < (0.025 * pk) * (0.025 * pk))
            {
                g_count = k + 1;
                break;
            }
        }
    }
    states.truncate(g_count * n);
    let full = g_count == last / st.m + 1;
    responses(&st, &states, g_count, last, full, &out_rows, sample_rate_hz)
}

/// `P = Σ_{k≥0} (Aᵀ)^k A^k` by doubling, `P ← P + (A^{2^j})ᵀ P A^{2^j}` with `A^{2^j} − I`
/// formed by squaring; `None` if it does not converge in 40 doublings (an unstable loop).
fn lyapunov(a_minus_identity: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a_minus_identity.nrows();
    let id = DMatrix::<f64>::identity(n, n);
    let mut p = id.clone();
    let mut e = a_minus_identity.clone();
    for _ in 0..40 {
        let a = &id + &e;
        let add = a.transpose() * &p * &a;
        p += &add;
        if add.norm() <= 1e-15 * p.norm() {
            return p.iter().all(|v| v.is_finite()).then_some(p);
        }
        e = &e * 2.0 + &e * &e;
    }
    None
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Full-rate states from grid point `from` to sample index `to` (inclusive); calls
/// `visit(sample_index, state)`.
fn scan(
    st: &Stepper,
    states: &[f64],
    from: usize,
    to: usize,
    mut visit: impl FnMut(usize, &[f64]),
) {
    let n = st.n;
    let mut x = states[from * n..(from + 1) * n].to_vec();
    let mut next = vec![0.0; n];
    let mut k = from * st.m;
    loop {
        visit(k, &x);
        if k >= to {
            break;
        }
        Stepper::step(&st.e, n, &x, &mut next);
        std::mem::swap(&mut x, &mut next);
        k += 1;
    }
}

/// Settling times of several outputs of the same run: each grid interval that any output
/// needs is scanned once at full rate for all of them.
fn responses(
    st: &Stepper,
    states: &[f64],
    g_count: usize,
    last: usize,
    full: bool,
    outputs: &[Vec<f64>],
    fs: f64,
) -> Vec<Option<f64>> {
    let n = st.n;
    let grid: Vec<Vec<f64>> = outputs
        .iter()
        .map(|c| {
            (0..g_count)
                .map(|k| dot(c, &states[k * n..(k + 1) * n]).abs())
                .collect()
        })
        .collect();
    // The last grid interval runs to the end of the window only when the grid was not
    // stopped early.
    let end_of = |k: usize| {
        if k + 1 == g_count && !full {
            k * st.m
        } else {
            ((k + 1) * st.m).min(last)
        }
    };
    let mut done = vec![false; g_count];
    let scan_set = |wanted: &[bool], done: &mut [bool], visit: &mut dyn FnMut(usize, &[f64])| {
        for k in 0..g_count {
            if wanted[k] && !done[k] {
                done[k] = true;
                scan(st, states, k, end_of(k), |i, x| visit(i, x));
            }
        }
    };
    // Peak: the first two intervals, the last one, and those next to near-maximal grid points.
    let mut peaks: Vec<f64> = grid
        .iter()
        .map(|g| g.iter().fold(0.0f64, |a, &b| a.max(b)))
        .collect();
    let wanted = peak_intervals(&grid, &peaks, g_count);
    let mut samples_seen: Vec<(usize, Vec<f64>)> = Vec::new();
    {
        let peaks = &mut peaks;
        scan_set(&wanted, &mut done, &mut |i, x| {
            let vals: Vec<f64> = outputs.iter().map(|c| dot(c, x).abs()).collect();
            for (p, v) in peaks.iter_mut().zip(&vals) {
                *p = p.max(*v);
            }
            samples_seen.push((i, vals));
        });
    }
    // Last crossing of output o: between K1 (last grid point ≥ 10 % of the peak) and K + 1
    // (K: last grid point ≥ 5 %).
    let wanted = crossing_intervals(&grid, &peaks, g_count);
    scan_set(&wanted, &mut done, &mut |i, x| {
        samples_seen.push((i, outputs.iter().map(|c| dot(c, x).abs()).collect()));
    });
    (0..outputs.len())
        .map(|o| {
            let pk = peaks[o];
            if pk == 0.0 {
                return None;
            }
            let th = SETTLING_FRACTION * pk;
            // Every scanned sample and every grid point is an exact sample of the response.
            let from_scan = samples_seen
                .iter()
                .filter(|(_, v)| v[o] >= th)
                .map(|(i, _)| *i)
                .max();
            let from_grid = grid[o].iter().rposition(|&v| v >= th).map(|k| k * st.m);
            let i = from_scan.max(from_grid)?;
            if i >= last { None } else { Some(i as f64 / fs) }
        })
        .collect()
}

/// The grid intervals [`responses`] scans for the peaks: the first two, the last one, and
/// those next to grid points within `PEAK_RATIO` of an output's grid maximum (`peaks`), of
/// the `g_count` intervals.
fn peak_intervals(grid: &[Vec<f64>], peaks: &[f64], g_count: usize) -> Vec<bool> {
    let mut wanted = vec![false; g_count];
    for w in wanted.iter_mut().take(2) {
        *w = true;
    }
    wanted[g_count - 1] = true;
    for (g, &gmax) in grid.iter().zip(peaks) {
        for k in 0..g_count {
            if g[k] >= PEAK_RATIO * gmax {
                wanted[k] = true;
                if k > 0 {
                    wanted[k - 1] = true;
                }
            }
        }
    }
    wanted
}

/// The grid intervals [`responses`] scans for the last crossing of each output: between
/// K1 (the last grid point ≥ 10 % of its peak) and K + 1 (K: the last grid point ≥ 5 %), of
/// the `g_count` intervals.
fn crossing_intervals(grid: &[Vec<f64>], peaks: &[f64], g_count: usize) -> Vec<bool> {
    let mut wanted = vec![false; g_count];
    for (g, &pk) in grid.iter().zip(peaks) {
        if pk == 0.0 {
            continue;
        }
        let th = SETTLING_FRACTION * pk;
        let k1 = g.iter().rposition(|&v| v >= th).unwrap_or(0);
        let low = CROSSING_RATIO * th;
        let k = g.iter().rposition(|&v| v >= low).unwrap_or(0).max(k1);
        for j in k1..=k {
            if g[j] >= low || g.get(j + 1).is_some_and(|&v| v >= low) {
                wanted[j] = true;
            }
        }
    }
    wanted
}

/// Settling times of a closed loop per docs/method.md#analysis-definitions: per mode, the
/// plant's own modal coordinate after a unit impulse through the actuator with the largest
/// |B_m| entry (η̇(0+) = B_m[:, l], estimator and controllers at rest); the target after a
/// unit suspension-point impulse (η̇(0+) = Φᵀ B_w). `modal` is the plant's modal model (the
/// perturbed one in a Monte-Carlo trial), `poles` the loop's poles (for the grid step).
pub fn loop_settling(
    sys: &super::closed_loop::LoopSystem,
    modal: &crate::estimator::ModalModel,
    poles: &[Complex64],
) -> super::Settling {
    let fs = sys.sample_rate_hz;
    let grid = grid_step(poles, fs);
    let n = sys.state_count();
    let nm = modal.mode_count();
    let bm = &modal.input;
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
    let initial = |eta_dot: &DVector<f64>| {
        let mut x = DVector::zeros(n);
        for i in 0..nm {
            x[2 * i + 1] = eta_dot[i];
        }
        x
    };
    // The eigen-coordinates method when its decomposition checks out, else exact powers.
    let eig = EigenLoop::new(&sys.a_minus_identity);
    let times = |x0: &DVector<f64>, rows: &DMatrix<f64>| -> Vec<Option<f64>> {
        eig.as_ref()
            .and_then(|e| modal_settling_times(e, &sys.a_minus_identity, x0, rows, fs, grid))
            .unwrap_or_else(|| settling_times(&sys.a_minus_identity, x0, rows, fs, grid))
    };
    let mut modes = vec![None; nm];
    let mut actuators = mode_actuators.clone();
    actuators.sort_unstable();
    actuators.dedup();
    for &l in &actuators {
        let wanted: Vec<usize> = (0..nm).filter(|&i| mode_actuators[i] == l).collect();
        let rows = DMatrix::from_fn(wanted.len(), n, |r, j| sys.c_modes[(wanted[r], j)]);
        let x0 = initial(&bm.column(l).into_owned());
        let t = times(&x0, &rows);
        for (&i, t) in wanted.iter().zip(t) {
            modes[i] = t;
        }
    }
    let x0 = initial(&modal.ground_input);
    let rows = DMatrix::from_fn(1, n, |_, j| sys.c_target[j]);
    let target = times(&x0, &rows)[0];
    super::Settling {
        modes,
        mode_actuators,
        target,
    }
}

/// The loop in its eigen-coordinates, `A = V Λ V⁻¹` (`numerics::eigen` of `A − I`), for
/// [`modal_settling_times`]: a response is `r(k) = Re Σ_i a_i λ_i^k` with
/// `a_i = (c V)_i (V⁻¹ x₀)_i`, so a step costs O(n) instead of the O(n²) of `A x`.
pub struct EigenLoop {
    /// λ_i − 1 (the offsets keep |λ| near 1 exact).
    mu: Vec<Complex64>,
    vectors: DMatrix<Complex64>,
    lu: nalgebra::LU<Complex64, nalgebra::Dyn, nalgebra::Dyn>,
}

impl EigenLoop {
    /// `None` if the eigen-solver fails or the eigenvectors are numerically singular.
    pub fn new(a_minus_identity: &DMatrix<f64>) -> Option<EigenLoop> {
        let (mu, vectors) = crate::numerics::eigen(a_minus_identity).ok()?;
        let lu = vectors.clone().lu();
        lu.is_invertible().then_some(EigenLoop { mu, vectors, lu })
    }
}

/// `λ^p` for `λ = 1 + μ`, via `exp(p · ln(1 + μ))` with `ln|1 + μ| = ½ ln1p(2 Re μ + |μ|²)`
/// (no cancellation near z = 1).
fn power(mu: Complex64, p: f64) -> Complex64 {
    let l = 0.5 * (2.0 * mu.re + mu.norm_sqr()).ln_1p();
    let arg = Complex64::new(1.0 + mu.re, mu.im).arg();
    Complex64::from_polar((p * l).exp(), p * arg)
}

/// [`settling_times`] by the eigen-decomposition, same definition and the same grid
/// argument (grid step `grid` from [`grid_step`], full-rate scans of the grid intervals
/// next to near-peak points and around the last 10 % crossing), with two differences:
/// the grid and the scans step `y ← Λ y` (O(n)), and the grid stops as soon as the envelope
/// `E(k) = Σ_i |a_i| |λ_i|^k ≥ |r(k')|` for all k' ≥ k (exact, and far tighter than the
/// Lyapunov bound) is below 5 % of the peak so far. The decomposition is checked first:
/// every output at the first 256 grid points against exact powers of `A − I`; `None`
/// (callers fall back to [`settling_times`]) if they differ by more than 1e-8 of the
/// output's largest value there (plus a rounding floor).
pub fn modal_settling_times(
    eig: &EigenLoop,
    a_minus_identity: &DMatrix<f64>,
    x0: &DVector<f64>,
    outputs: &DMatrix<f64>,
    sample_rate_hz: f64,
    grid: usize,
) -> Option<Vec<Option<f64>>> {
    let samples = (SETTLING_WINDOW_S * sample_rate_hz).round() as usize + 1;
    let last = samples - 1;
    let y0 = eig.lu.solve(&x0.map(Complex64::from))?;
    let (em, m) = grid_step_matrix(a_minus_identity, grid);
    let lam_m: Vec<Complex64> = eig.mu.iter().map(|&u| power(u, m as f64)).collect();
    let modal = ModalGrid {
        lam: eig.mu.iter().map(|&u| u + 1.0).collect(),
        abs_m: lam_m.iter().map(|l| l.norm()).collect(),
        lam_m,
        m,
        last,
    };
    let bs = output_coefficients(eig, outputs);
    let checks = (last / m + 1).min(256);
    if !decomposition_agrees(x0, &y0, &em, &modal.lam_m, &bs, outputs, checks) {
        return None;
    }
    let out = bs
        .iter()
        .map(|b| {
            let a: Vec<Complex64> = b.iter().zip(y0.iter()).map(|(b, y)| b * y).collect();
            modal.settling_time(&a, sample_rate_hz)
        })
        .collect();
    Some(out)
}

/// `(A − I)` raised to the grid step: `E_m = (I + (A − I))^m − I` by repeated doubling
/// (`E_2m = 2 E_m + E_m²`, no cancellation near z = 1), with `m` the first power of two ≥
/// `grid`.
fn grid_step_matrix(a_minus_identity: &DMatrix<f64>, grid: usize) -> (DMatrix<f64>, usize) {
    let mut em = a_minus_identity.clone();
    let mut m = 1;
    while m < grid {
        em = &em * 2.0 + &em * &em;
        m *= 2;
    }
    (em, m)
}

/// Each output row in eigen-coordinates: `b_o[i] = Σ_j V[j, i] c_o[j]`.
fn output_coefficients(eig: &EigenLoop, outputs: &DMatrix<f64>) -> Vec<Vec<Complex64>> {
    let n = eig.vectors.nrows();
    (0..outputs.nrows())
        .map(|o| {
            (0..n)
                .map(|i| (0..n).map(|j| eig.vectors[(j, i)] * outputs[(o, j)]).sum())
                .collect()
        })
        .collect()
}

/// The check of [`modal_settling_times`]: every output at the first `checks` grid points
/// (256, ≥ 1 s) by the eigen-coordinates against exact powers (`x ← x + E_m x`). Allowed:
/// 1e-8 of the output's largest value there, plus 1e-12 of |c|·|x| (1e4 × the rounding floor
/// of the exact method's own dot products).
fn decomposition_agrees(
    x0: &DVector<f64>,
    y0: &DVector<Complex64>,
    em: &DMatrix<f64>,
    lam_m: &[Complex64],
    bs: &[Vec<Complex64>],
    outputs: &DMatrix<f64>,
    checks: usize,
) -> bool {
    let mut x = x0.clone();
    let mut y = y0.clone();
    let mut worst = vec![0.0f64; outputs.nrows()];
    let mut scale = vec![0.0f64; outputs.nrows()];
    let mut floor = vec![0.0f64; outputs.nrows()];
    for _ in 0..checks {
        let xn = x.norm();
        for (o, b) in bs.iter().enumerate() {
            let exact = outputs.row(o).transpose().dot(&x);
            let modal: f64 = b.iter().zip(y.iter()).map(|(b, y)| (b * y).re).sum();
            worst[o] = worst[o].max((exact - modal).abs());
            scale[o] = scale[o].max(exact.abs());
            floor[o] = floor[o].max(outputs.row(o).norm() * xn);
        }
        x += em * &x;
        for (v, l) in y.iter_mut().zip(lam_m) {
            *v *= l;
        }
    }
    (0..outputs.nrows()).all(|o| {
        let tol = 1e-8 * scale[o] + 1e-12 * floor[o];
        !(worst[o].is_nan() || worst[o] > tol)
    })
}

/// The eigenvalues of the closed loop and the grid [`modal_settling_times`] steps on.
struct ModalGrid {
    /// `λ_i`: one full-rate step.
    lam: Vec<Complex64>,
    /// `λ_i^m`: one grid step.
    lam_m: Vec<Complex64>,
    /// `|λ_i^m|`: one grid step of the envelope.
    abs_m: Vec<f64>,
    /// The grid step in samples.
    m: usize,
    /// The last sample of the settling window.
    last: usize,
}

impl ModalGrid {
    /// The settling time of the output `r(k) = Re Σ_i a_i λ_i^k`: the grid with the envelope
    /// stop, full-rate scans of the intervals near the peak, then around the last 10 %
    /// crossing.
    fn settling_time(&self, a: &[Complex64], sample_rate_hz: f64) -> Option<f64> {
        let m = self.m;
        let (grid_vals, grid_states, stopped) = self.envelope_grid(a);
        let g_count = grid_vals.len();
        let end_of = |k: usize| {
            if k + 1 == g_count && stopped {
                k * m
            } else {
                ((k + 1) * m).min(self.last)
            }
        };
        let mut seen: Vec<(usize, f64)> = Vec::new();
        let mut done = vec![false; g_count];
        let scan = |k: usize, done: &mut Vec<bool>, seen: &mut Vec<(usize, f64)>| {
            if done[k] {
                return;
            }
            done[k] = true;
            let mut y = grid_states[k].clone();
            let mut i = k * m;
            let to = end_of(k);
            loop {
                let r: f64 = y.iter().map(|v| v.re).sum();
                seen.push((i, r.abs()));
                if i >= to {
                    break;
                }
                for (v, l) in y.iter_mut().zip(&self.lam) {
                    *v *= l;
                }
                i += 1;
            }
        };
        let gmax = grid_vals.iter().fold(0.0f64, |x, &y| x.max(y));
        let wanted = peak_intervals(std::slice::from_ref(&grid_vals), &[gmax], g_count);
        for (k, _) in wanted.iter().enumerate().filter(|(_, w)| **w) {
            scan(k, &mut done, &mut seen);
        }
        let pk = seen.iter().fold(gmax, |x, s| x.max(s.1));
        if pk == 0.0 {
            return None;
        }
        let th = SETTLING_FRACTION * pk;
        let low = CROSSING_RATIO * th;
        let k1 = grid_vals.iter().rposition(|&v| v >= th).unwrap_or(0);
        let kk = grid_vals
            .iter()
            .rposition(|&v| v >= low)
            .unwrap_or(0)
            .max(k1);
        for j in k1..=kk {
            if grid_vals[j] >= low || grid_vals.get(j + 1).is_some_and(|&v| v >= low) {
                scan(j, &mut done, &mut seen);
            }
        }
        let from_scan = seen.iter().filter(|s| s.1 >= th).map(|s| s.0).max();
        let from_grid = grid_vals.iter().rposition(|&v| v >= th).map(|k| k * m);
        match from_scan.max(from_grid) {
            Some(i) if i < self.last => Some(i as f64 / sample_rate_hz),
            _ => None,
        }
    }

    /// `|r|` and the eigen-state on the grid, stopped (`true`) after the first grid point
    /// past the start where the envelope `Σ_i |a_i| |λ_i|^k` is below 5 % of the peak so far.
    fn envelope_grid(&self, a: &[Complex64]) -> (Vec<f64>, Vec<Vec<Complex64>>, bool) {
        let g_total = self.last / self.m + 1;
        let mut grid_vals: Vec<f64> = Vec::new();
        let mut grid_states: Vec<Vec<Complex64>> = Vec::new();
        let mut y = a.to_vec();
        let mut env: Vec<f64> = a.iter().map(|v| v.norm()).collect();
        let mut peak = 0.0f64;
        for k in 0..g_total {
            let r: f64 = y.iter().map(|v| v.re).sum();
            peak = peak.max(r.abs());
            grid_vals.push(r.abs());
            grid_states.push(y.clone());
            if k > 0 && env.iter().sum::<f64>() < 0.05 * peak {
                return (grid_vals, grid_states, true);
            }
            for ((v, l), (e, al)) in y
                .iter_mut()
                .zip(&self.lam_m)
                .zip(env.iter_mut().zip(&self.abs_m))
            {
                *v *= l;
                *e *= al;
            }
        }
        (grid_vals, grid_states, false)
    }
}
