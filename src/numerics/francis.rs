//! Eigenvalues of a small upper Hessenberg matrix by the Francis implicit double-shift QR
//! iteration, eigenvalues only, with a caller's stop test on every eigenvalue as it
//! deflates (`numerics::eigenvalues_until` runs the balancing of `numerics/balance.rs`,
//! faer's Householder–Hessenberg reduction, Golub & Van Loan *Matrix Computations* 4th ed.
//! Algorithm 7.4.2, then the iteration here).
//!
//! The iteration (G&VL Algorithm 7.5.1, §7.5.5) as LAPACK's `dlahqr` implements it for
//! `WANTT = WANTZ = false`: only the active window `H[l..=i, l..=i]` is updated, which is
//! all the eigenvalues need; the shifts are the eigenvalues of the trailing 2 × 2 block; the
//! step starts where two consecutive subdiagonal entries are small (`dlahqr`'s test); a
//! subdiagonal entry is set to zero by the Ahues–Tisseur criterion (`dlahqr`, LAPACK 3.1+);
//! exceptional shifts every 10 iterations without a deflation; at most `30 max(10, n)`
//! iterations per eigenvalue (then an error, never an endless loop). A deflated 1 × 1 block
//! is a real eigenvalue; a 2 × 2 block's eigenvalues come from its standardised Schur form
//! (LAPACK's `dlanv2`), which keeps a complex pair conjugate and computes nearly equal real
//! eigenvalues without cancellation.
//!
//! Why it is correct: each QR step is an orthogonal similarity of the window (3 × 3 and
//! 2 × 2 Householder reflectors), and deflation sets to zero an entry below the
//! Ahues–Tisseur bound, a backward error of order ε ‖H‖; so the eigenvalues returned are
//! exactly those of a matrix within a small multiple of ε ‖A‖ of `A` (backward stability,
//! G&VL §7.5.6). faer's `eigenvalues` computes through the same three stages (its `lahqr`
//! for small matrices) with the same guarantee, so both agree to within the eigenvalues'
//! condition numbers times that backward error, not bit for bit: callers that need faer's
//! values call [`super::eigenvalues`]. Tests: known spectra here; faer's eigenvalues of
//! thousands of Monte-Carlo loops in tests/montecarlo_decision.rs.

use num_complex::Complex64;

/// What [`hessenberg_eigenvalues`] returns: every eigenvalue, or the first one (in deflation order)
/// that the caller's stop test accepted.
#[derive(Clone, Debug, PartialEq)]
pub enum Deflation {
    All(Vec<Complex64>),
    Stopped(Complex64),
}

/// The QR iteration did not converge within its iteration limit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NoConvergence;

/// Column-major `n × n` storage: entry `(i, j)` at `i + j n`.
struct Square {
    n: usize,
    a: Vec<f64>,
}

impl Square {
    #[inline]
    fn at(&self, i: usize, j: usize) -> f64 {
        self.a[i + j * self.n]
    }
    #[inline]
    fn set(&mut self, i: usize, j: usize, x: f64) {
        self.a[i + j * self.n] = x;
    }
}

/// Eigenvalues of the `n × n` upper Hessenberg matrix `h`, column-major (`h[i + j n]`;
/// entries below the subdiagonal are ignored and overwritten), calling `stop` on each
/// eigenvalue as it deflates (the two of a 2 × 2 block in turn); the first one for which
/// `stop` returns true is returned as [`Deflation::Stopped`] at once.
pub fn hessenberg_eigenvalues(
    n: usize,
    h: Vec<f64>,
    stop: &mut dyn FnMut(Complex64) -> bool,
) -> Result<Deflation, NoConvergence> {
    if h.len() != n * n || h.iter().any(|x| !x.is_finite()) {
        return Err(NoConvergence);
    }
    let mut h = Square { n, a: h };
    for j in 0..n {
        for i in j + 2..n {
            h.set(i, j, 0.0);
        }
    }
    francis(&mut h, stop)
}

/// `dlarfg`: the reflector `P = I − τ v vᵀ`, `v = (1, x')`, with `P (α, x) = (β, 0)`;
/// overwrites `x` with `x'` and returns `(β, τ)`. `τ = 0` (P = I) when `x = 0`.
fn reflector(alpha: f64, x: &mut [f64]) -> (f64, f64) {
    // Plain sum of squares: `numerics::eigenvalues_until` scales the balanced matrix by a
    // power of two to max |h_ij| in [0.5, 1), and the Hessenberg reduction and the QR
    // steps keep ‖H‖ (orthogonal similarities), so no square overflows; one that underflows
    // is below 1e-154 of ‖H‖, and treating it as 0 is a backward error below 1e-308 ‖H‖.
    let xnorm = x.iter().map(|v| v * v).sum::<f64>().sqrt();
    if xnorm == 0.0 {
        return (alpha, 0.0);
    }
    let beta = -(alpha * alpha + xnorm * xnorm).sqrt().copysign(alpha);
    let tau = (beta - alpha) / beta;
    let scale = 1.0 / (alpha - beta);
    for v in x.iter_mut() {
        *v *= scale;
    }
    (beta, tau)
}

/// `dlanv2`'s eigenvalues of the real 2 × 2 block `[a b; c d]`: `(λ₁, λ₂)`, a complex pair
/// conjugate (λ₂ = conj λ₁). The block is rotated to standardised Schur form (equal diagonal
/// for a complex pair, zero `c` for real eigenvalues) first.
fn block_eigenvalues(mut a: f64, mut b: f64, mut c: f64, mut d: f64) -> (Complex64, Complex64) {
    const MULTPL: f64 = 4.0;
    let eps = f64::EPSILON;
    let sign = |x: f64, y: f64| x.abs().copysign(y);
    if c == 0.0 {
    } else if b == 0.0 {
        std::mem::swap(&mut a, &mut d);
        b = -c;
        c = 0.0;
    } else if a - d == 0.0 && b.is_sign_negative() != c.is_sign_negative() {
    } else {
        let temp = a - d;
        let mut p = 0.5 * temp;
        let bcmax = b.abs().max(c.abs());
        let bcmis = b.abs().min(c.abs()) * sign(1.0, b) * sign(1.0, c);
        let scale = p.abs().max(bcmax);
        let mut z = p / scale * p + bcmax / scale * bcmis;
        if z >= MULTPL * eps {
            // Real eigenvalues.
            z = p + sign(scale.sqrt() * z.sqrt(), p);
            a = d + z;
            d -= bcmax / z * bcmis;
            b -= c;
            c = 0.0;
        } else {
            // Complex or nearly equal real eigenvalues: equalise the diagonal.
            let sigma = b + c;
            let tau = sigma.hypot(temp);
            let cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
            let sn = -(p / (tau * cs)) * sign(1.0, sigma);
            let aa = a * cs + b * sn;
            let bb = -a * sn + b * cs;
            let cc = c * cs + d * sn;
            let dd = -c * sn + d * cs;
            b = bb * cs + dd * sn;
            c = -aa * sn + cc * cs;
            let mid = 0.5 * ((aa * cs + cc * sn) + (-bb * sn + dd * cs));
            a = mid;
            d = mid;
            if c != 0.0 {
                if b != 0.0 {
                    if b.is_sign_negative() == c.is_sign_negative() {
                        // Real eigenvalues after all.
                        let sab = b.abs().sqrt();
                        let sac = c.abs().sqrt();
                        p = sign(sab * sac, c);
                        a = mid + p;
                        d = mid - p;
                        b -= c;
                        c = 0.0;
                    }
                } else {
                    b = -c;
                    c = 0.0;
                }
            }
        }
    }
    if c == 0.0 {
        (Complex64::new(a, 0.0), Complex64::new(d, 0.0))
    } else {
        let im = b.abs().sqrt() * c.abs().sqrt();
        (Complex64::new(a, im), Complex64::new(d, -im))
    }
}

/// The Francis double-shift QR iteration on the Hessenberg matrix `h` (`dlahqr`, eigenvalues
/// only; module docs).
fn francis(
    h: &mut Square,
    stop: &mut dyn FnMut(Complex64) -> bool,
) -> Result<Deflation, NoConvergence> {
    let n = h.n;
    let mut out = Vec::with_capacity(n);
    if n == 0 {
        return Ok(Deflation::All(out));
    }
    let ulp = f64::EPSILON;
    let smlnum = f64::MIN_POSITIVE * (n as f64 / ulp);
    let itmax = 30 * n.max(10);
    let mut kdefl = 0usize;
    // `i` is one past the last row of the active block (0 when done).
    let mut end = n;
    while end > 0 {
        let i = end - 1;
        let mut l = 0usize;
        let mut converged = false;
        for _ in 0..=itmax {
            // A small subdiagonal entry (Ahues–Tisseur).
            let k = small_subdiagonal(h, l, i, smlnum);
            l = k;
            if l > 0 {
                h.set(l, l - 1, 0.0);
            }
            if l + 1 >= i {
                converged = true;
                break;
            }
            kdefl += 1;
            // Shifts: the trailing 2 × 2 block's eigenvalues, or exceptional ones.
            let shifts = shifts(h, l, i, kdefl);
            // Two consecutive small subdiagonal entries: start the bulge at m.
            let (m, v) = bulge_start(h, l, i, shifts);
            // The double-shift step: chase the bulge from m to the bottom of the window.
            chase_bulge(h, l, i, m, v);
        }
        if !converged {
            return Err(NoConvergence);
        }
        let found: &[Complex64] = if l == i {
            &[Complex64::new(h.at(i, i), 0.0)]
        } else {
            let (a, b) = block_eigenvalues(
                h.at(i - 1, i - 1),
                h.at(i - 1, i),
                h.at(i, i - 1),
                h.at(i, i),
            );
            &[a, b]
        };
        for &e in found {
            if stop(e) {
                return Ok(Deflation::Stopped(e));
            }
            out.push(e);
        }
        kdefl = 0;
        end = l;
    }
    Ok(Deflation::All(out))
}

/// The row `k` (`l ≤ k ≤ i`) of the active window where a subdiagonal entry `H[k, k−1]` is
/// negligible (`dlahqr`'s Ahues–Tisseur test), or `l` if none is.
fn small_subdiagonal(h: &Square, l: usize, i: usize, smlnum: f64) -> usize {
    let n = h.n;
    let ulp = f64::EPSILON;
    let mut k = i;
    while k > l {
        let sub = h.at(k, k - 1).abs();
        if sub <= smlnum {
            break;
        }
        let mut tst = h.at(k - 1, k - 1).abs() + h.at(k, k).abs();
        if tst == 0.0 {
            if k >= 2 {
                tst += h.at(k - 1, k - 2).abs();
            }
            if k < n - 1 {
                tst += h.at(k + 1, k).abs();
            }
        }
        if sub <= ulp * tst {
            let up = h.at(k - 1, k).abs();
            let ab = sub.max(up);
            let ba = sub.min(up);
            let diff = (h.at(k - 1, k - 1) - h.at(k, k)).abs();
            let hkk = h.at(k, k).abs();
            let aa = hkk.max(diff);
            let bb = hkk.min(diff);
            let s = aa + ab;
            if ba * (ab / s) <= smlnum.max(ulp * (bb * (aa / s))) {
                break;
            }
        }
        k -= 1;
    }
    k
}

/// The shifts of one step, (re₁, im₁, re₂, im₂): the eigenvalues of the window's trailing
/// 2 × 2 block, or `dlahqr`'s exceptional shifts every `KEXSH` iterations without a
/// deflation. Real shifts: the one closer to `H[i, i]`, twice.
fn shifts(h: &Square, l: usize, i: usize, kdefl: usize) -> (f64, f64, f64, f64) {
    const KEXSH: usize = 10;
    const DAT1: f64 = 0.75;
    const DAT2: f64 = -0.4375;
    let (h11, h21, h12, h22);
    if kdefl.is_multiple_of(2 * KEXSH) {
        let s = h.at(i, i - 1).abs() + h.at(i - 1, i - 2).abs();
        h11 = DAT1 * s + h.at(i, i);
        h12 = DAT2 * s;
        h21 = s;
        h22 = h11;
    } else if kdefl.is_multiple_of(KEXSH) {
        let s = h.at(l + 1, l).abs() + h.at(l + 2, l + 1).abs();
        h11 = DAT1 * s + h.at(l, l);
        h12 = DAT2 * s;
        h21 = s;
        h22 = h11;
    } else {
        h11 = h.at(i - 1, i - 1);
        h21 = h.at(i, i - 1);
        h12 = h.at(i - 1, i);
        h22 = h.at(i, i);
    }
    let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
    let (rt1r, rt1i, rt2r, rt2i);
    if s == 0.0 {
        (rt1r, rt1i, rt2r, rt2i) = (0.0, 0.0, 0.0, 0.0);
    } else {
        let (h11, h21, h12, h22) = (h11 / s, h21 / s, h12 / s, h22 / s);
        let tr = (h11 + h22) / 2.0;
        let det = (h11 - tr) * (h22 - tr) - h12 * h21;
        let rtdisc = det.abs().sqrt();
        if det >= 0.0 {
            rt1r = tr * s;
            rt2r = rt1r;
            rt1i = rtdisc * s;
            rt2i = -rt1i;
        } else {
            // Real shifts: use the one closer to h22 twice.
            let a = tr + rtdisc;
            let b = tr - rtdisc;
            let r = if (a - h22).abs() <= (b - h22).abs() {
                a * s
            } else {
                b * s
            };
            (rt1r, rt2r, rt1i, rt2i) = (r, r, 0.0, 0.0);
        }
    }
    (rt1r, rt1i, rt2r, rt2i)
}

/// Where the bulge starts (`m`, `l ≤ m ≤ i − 2`: two consecutive subdiagonal entries small
/// enough) and the first column of the double-shift polynomial there, scaled.
fn bulge_start(h: &Square, l: usize, i: usize, shifts: (f64, f64, f64, f64)) -> (usize, [f64; 3]) {
    let ulp = f64::EPSILON;
    let (rt1r, rt1i, rt2r, rt2i) = shifts;
    let mut v = [0.0f64; 3];
    let mut m = i - 2;
    loop {
        let h21s = h.at(m + 1, m);
        let s = (h.at(m, m) - rt2r).abs() + rt2i.abs() + h21s.abs();
        let h21s = h21s / s;
        v[0] = h21s * h.at(m, m + 1) + (h.at(m, m) - rt1r) * ((h.at(m, m) - rt2r) / s)
            - rt1i * (rt2i / s);
        v[1] = h21s * (h.at(m, m) + h.at(m + 1, m + 1) - rt1r - rt2r);
        v[2] = h21s * h.at(m + 2, m + 1);
        let s = v[0].abs() + v[1].abs() + v[2].abs();
        v[0] /= s;
        v[1] /= s;
        v[2] /= s;
        if m == l {
            break;
        }
        let h00 = h.at(m, m - 1).abs() * (v[1].abs() + v[2].abs());
        let h01 =
            v[0].abs() * (h.at(m - 1, m - 1).abs() + h.at(m, m).abs() + h.at(m + 1, m + 1).abs());
        if h00 <= ulp * h01 {
            break;
        }
        m -= 1;
    }
    (m, v)
}

/// One implicit double-shift step on the window `l..=i`: 3 × 3 (last: 2 × 2) Householder
/// reflectors chase the bulge from row `m` to the bottom, each applied to the rows and the
/// columns of the window only (eigenvalues only).
fn chase_bulge(h: &mut Square, l: usize, i: usize, m: usize, mut v: [f64; 3]) {
    let n = h.n;
    for k in m..i {
        let nr = 3.min(i - k + 1);
        if k > m {
            for (r, vr) in v.iter_mut().enumerate().take(nr) {
                *vr = h.at(k + r, k - 1);
            }
        }
        let (beta, t1) = reflector(v[0], &mut v[1..nr]);
        v[0] = beta;
        if k > m {
            h.set(k, k - 1, beta);
            h.set(k + 1, k - 1, 0.0);
            if k < i - 1 {
                h.set(k + 2, k - 1, 0.0);
            }
        } else if m > l {
            // dlahqr: H(k, k−1) (1 − τ) instead of −H(k, k−1), against underflow
            // of v₂, v₃.
            let x = h.at(k, k - 1) * (1.0 - t1);
            h.set(k, k - 1, x);
        }
        let v2 = v[1];
        let t2 = t1 * v2;
        // Rows k.. of columns k..=i (contiguous in each column), then columns
        // k, k+1 (, k+2) over rows l..=min(k+3, i).
        let hi = (k + 3).min(i);
        if nr == 3 {
            let v3 = v[2];
            let t3 = t1 * v3;
            for j in k..=i {
                let c = &mut h.a[j * n + k..j * n + k + 3];
                let sum = c[0] + v2 * c[1] + v3 * c[2];
                c[0] -= sum * t1;
                c[1] -= sum * t2;
                c[2] -= sum * t3;
            }
            let block = &mut h.a[k * n..(k + 3) * n];
            let (c0, rest) = block.split_at_mut(n);
            let (c1, c2) = rest.split_at_mut(n);
            for ((x, y), z) in c0[l..=hi]
                .iter_mut()
                .zip(&mut c1[l..=hi])
                .zip(&mut c2[l..=hi])
            {
                let sum = *x + v2 * *y + v3 * *z;
                *x -= sum * t1;
                *y -= sum * t2;
                *z -= sum * t3;
            }
        } else {
            for j in k..=i {
                let c = &mut h.a[j * n + k..j * n + k + 2];
                let sum = c[0] + v2 * c[1];
                c[0] -= sum * t1;
                c[1] -= sum * t2;
            }
            let block = &mut h.a[k * n..(k + 2) * n];
            let (c0, c1) = block.split_at_mut(n);
            for (x, y) in c0[l..=i].iter_mut().zip(&mut c1[l..=i]) {
                let sum = *x + v2 * *y;
                *x -= sum * t1;
                *y -= sum * t2;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Eigenvalues of a general matrix: balanced, reduced by faer, then the QR here.
    fn hqr_eigenvalues(
        n: usize,
        a: Vec<f64>,
        stop: &mut dyn FnMut(Complex64) -> bool,
    ) -> Result<Deflation, NoConvergence> {
        let m = nalgebra::DMatrix::from_vec(n, n, a);
        super::super::eigenvalues_until(&m, stop).map_err(|_| NoConvergence)
    }

    fn all(n: usize, a: Vec<f64>) -> Vec<Complex64> {
        match hqr_eigenvalues(n, a, &mut |_| false).unwrap() {
            Deflation::All(v) => v,
            Deflation::Stopped(_) => unreachable!(),
        }
    }

    #[test]
    fn companion_matrix_of_known_roots() {
        // Roots 1, 2, 3 and ±2i: p(z) = (z − 1)(z − 2)(z − 3)(z² + 4)
        // = z⁵ − 6z⁴ + 15z³ − 30z² + 44z − 24; companion (column-major).
        let c = [-24.0, 44.0, -30.0, 15.0, -6.0];
        let n = 5;
        let mut a = vec![0.0; n * n];
        for i in 1..n {
            a[i + (i - 1) * n] = 1.0;
        }
        for (i, ci) in c.iter().enumerate() {
            a[i + (n - 1) * n] = -ci;
        }
        let mut ev = all(n, a);
        super::super::sort_complex(&mut ev);
        let want = [
            Complex64::new(0.0, -2.0),
            Complex64::new(0.0, 2.0),
            Complex64::new(1.0, 0.0),
            Complex64::new(2.0, 0.0),
            Complex64::new(3.0, 0.0),
        ];
        for (e, w) in ev.iter().zip(&want) {
            assert!((e - w).norm() < 1e-12, "{ev:?}");
        }
    }

    #[test]
    fn stop_returns_the_first_accepted_eigenvalue() {
        // Upper triangular: eigenvalues are the diagonal, deflated from the bottom.
        let n = 3;
        let a = vec![0.5, 0.0, 0.0, 1.0, 2.0, 0.0, 1.0, 1.0, 0.25];
        let mut seen = Vec::new();
        let r = hqr_eigenvalues(n, a, &mut |e| {
            seen.push(e.re);
            e.norm() > 1.0
        })
        .unwrap();
        assert_eq!(r, Deflation::Stopped(Complex64::new(2.0, 0.0)));
        assert_eq!(seen, vec![0.25, 2.0]);
        assert_eq!(
            hqr_eigenvalues(2, vec![f64::NAN, 0.0, 0.0, 1.0], &mut |_| false),
            Err(NoConvergence)
        );
    }

    #[test]
    fn rotation_blocks_give_conjugate_pairs() {
        // Block diagonal of two rotations scaled by 0.9 and 1.1, mixed by a similarity
        // with a dense, well-conditioned matrix (S = I + 0.1·ones, S⁻¹ = I − ones/14).
        let n = 4;
        let (c1, s1) = (0.9 * 0.3f64.cos(), 0.9 * 0.3f64.sin());
        let (c2, s2) = (1.1 * 1.2f64.cos(), 1.1 * 1.2f64.sin());
        let mut d = [[0.0f64; 4]; 4];
        d[0][0] = c1;
        d[0][1] = -s1;
        d[1][0] = s1;
        d[1][1] = c1;
        d[2][2] = c2;
        d[2][3] = -s2;
        d[3][2] = s2;
        d[3][3] = c2;
        let s = |i: usize, j: usize| if i == j { 1.1 } else { 0.1 };
        let si = |i: usize, j: usize| {
            if i == j {
                1.0 - 1.0 / 14.0
            } else {
                -1.0 / 14.0
            }
        };
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..n {
                let mut x = 0.0;
                for (p, row) in d.iter().enumerate() {
                    for (q, dpq) in row.iter().enumerate() {
                        x += s(i, p) * dpq * si(q, j);
                    }
                }
                a[i + j * n] = x;
            }
        }
        let ev = all(n, a);
        let mut r: Vec<f64> = ev.iter().map(|e| e.norm()).collect();
        r.sort_by(f64::total_cmp);
        for (x, w) in r.iter().zip([0.9, 0.9, 1.1, 1.1]) {
            assert!((x - w).abs() < 1e-13, "{ev:?}");
        }
        let sum_im: f64 = ev.iter().map(|e| e.im).sum();
        assert!(sum_im.abs() < 1e-14);
    }
}
