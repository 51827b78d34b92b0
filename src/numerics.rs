//! The one adapter between nalgebra (the matrix vocabulary of modalgen) and faer (its eigen
//! and QZ engine). Every eigenvalue computation goes through here: nalgebra's own
//! non-symmetric eigen/Schur routines can loop forever (clippy.toml bans them).

use faer::{Mat, Side};
use nalgebra::DMatrix;
use num_complex::Complex64;

mod balance;
mod francis;
pub use francis::Deflation;

/// A numerical routine that did not converge or got invalid input.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{0}")]
pub struct NumericsError(pub String);

fn to_faer(m: &DMatrix<f64>) -> Mat<f64> {
    Mat::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// Eigen-decomposition of a real symmetric matrix: eigenvalues ascending, orthonormal
/// eigenvectors as columns. Only the lower triangle is read.
pub fn symmetric_eigen(a: &DMatrix<f64>) -> Result<(Vec<f64>, DMatrix<f64>), NumericsError> {
    let evd = to_faer(a)
        .self_adjoint_eigen(Side::Lower)
        .map_err(|e| NumericsError(format!("symmetric eigensolver failed: {e:?}")))?;
    let s = evd.S().column_vector();
    let u = evd.U();
    let values = (0..a.nrows()).map(|i| s[i]).collect();
    let vectors = DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| u[(i, j)]);
    Ok((values, vectors))
}

/// Eigenvalues of a general real matrix. The matrix is balanced first (Parlett–Reinsch,
/// power-of-two scaling, exact): neither crate balances, and F = A − L C or a user's M, K
/// need not be well scaled.
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>, NumericsError> {
    let (balanced, unscale) = scaled_balanced(a)?;
    Ok(to_faer(&balanced)
        .eigenvalues()
        .map_err(|e| NumericsError(format!("eigenvalue solver did not converge: {e:?}")))?
        .into_iter()
        .map(|v: Complex64| v * unscale)
        .collect())
}

/// The power of two `e` with `max |x| / 2^e` in [0.5, 1) (0 for a zero matrix), clamped so
/// that `2^±e` is a finite normal number (a matrix of subnormals is scaled up by at most
/// 2^1020, a huge one down by at most that).
fn unit_exponent<'a>(entries: impl Iterator<Item = &'a f64>) -> i32 {
    let max = entries.fold(0.0f64, |m, x| m.max(x.abs()));
    if max > 0.0 && max.is_finite() {
        (max.log2().floor() as i32 + 1).clamp(-1020, 1020)
    } else {
        0
    }
}

/// `a` scaled by a power of two and balanced (both exact similarities up to the power of
/// two), and the factor that undoes the scaling of its eigenvalues.
fn scaled_balanced(a: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), NumericsError> {
    if a.iter().any(|x| !x.is_finite()) {
        return Err(NumericsError("matrix has non-finite entries".into()));
    }
    // Scale by a power of two so that max |a_ij| lies in [0.5, 1) first: nalgebra's balancing
    // squares row and column norms, and for entries above ~1e154 those overflow to infinity,
    // after which its scaling loop never ends. The scaling is exact and scales every
    // eigenvalue by the same power of two, undone below.
    let exponent = unit_exponent(a.iter());
    let mut balanced = a * 2f64.powi(-exponent);
    nalgebra::linalg::balancing::balance_parlett_reinsch(&mut balanced);
    Ok((balanced, 2f64.powi(exponent)))
}

/// Eigenvalues of a general real (square) matrix, preprocessed as in [`eigenvalues`]
/// (power-of-two scaling, balancing), by this crate's own Householder–Hessenberg reduction
/// and Francis double-shift QR iteration (`numerics/francis.rs`: Golub & Van Loan
/// Algorithms 7.4.2 and 7.5.1 as LAPACK's `dlahqr` runs them for eigenvalues only), calling
/// `stop` on each eigenvalue as it deflates and returning the first one it accepts.
///
/// Meant for small matrices (tens of states) whose eigenvalues are wanted many times and
/// perhaps not all of them (the Monte-Carlo's stability decision). Both this routine and
/// faer's are backward stable, so their eigenvalues agree to within the eigenvalues'
/// condition numbers times a small multiple of ε ‖A‖, not bit for bit: a caller that needs
/// [`eigenvalues`]'s exact values, or a decision that is not clear by a margin, calls it.
pub fn eigenvalues_until(
    a: &DMatrix<f64>,
    stop: &mut dyn FnMut(Complex64) -> bool,
) -> Result<Deflation, NumericsError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::evd::hessenberg;
    if !a.is_square() {
        return Err(NumericsError("matrix is not square".into()));
    }
    if a.iter().any(|x| !x.is_finite()) {
        return Err(NumericsError("matrix has non-finite entries".into()));
    }
    let n = a.nrows();
    if n == 0 {
        return Ok(Deflation::All(Vec::new()));
    }
    // The power-of-two scaling of `scaled_balanced`, then the same balancing loop on flat
    // storage (`balance.rs`; nalgebra's generic row views cost more than the QR).
    let exponent = unit_exponent(a.iter());
    let down = 2f64.powi(-exponent);
    let mut data: Vec<f64> = a.as_slice().iter().map(|x| x * down).collect();
    balance::balance(n, &mut data);
    // Balancing can shrink the matrix by many orders of magnitude: back to max |b_ij| in
    // [0.5, 1), so that `francis`'s plain sums of squares neither overflow nor underflow.
    let rebalanced = unit_exponent(data.iter());
    let again = 2f64.powi(-rebalanced);
    for x in &mut data {
        *x *= again;
    }
    // faer's Householder reduction to Hessenberg form (G&VL Algorithm 7.4.2), as its own
    // `eigenvalues` runs it; the reflectors left below the subdiagonal are ignored.
    let mut h = Mat::from_fn(n, n, |i, j| data[i + j * n]);
    if n > 1 {
        let bs = faer::linalg::qr::no_pivoting::factor::recommended_block_size::<f64>(n - 1, n - 1);
        let mut householder = Mat::<f64>::zeros(bs, n - 1);
        let req = hessenberg::hessenberg_in_place_scratch::<f64>(
            n,
            bs,
            faer::Par::Seq,
            Default::default(),
        );
        let mut buffer = MemBuffer::new(req);
        hessenberg::hessenberg_in_place(
            h.as_mut(),
            householder.as_mut(),
            faer::Par::Seq,
            MemStack::new(&mut buffer),
            Default::default(),
        );
    }
    for j in 0..n {
        for i in 0..n {
            data[i + j * n] = h[(i, j)];
        }
    }
    // The two scalings undone one after the other (each factor is a finite power of two).
    let (first, second) = (2f64.powi(exponent), 2f64.powi(rebalanced));
    let unscale = |v: Complex64| v * second * first;
    let r = francis::hessenberg_eigenvalues(n, data, &mut |v| stop(unscale(v)))
        .map_err(|_| NumericsError("Francis QR iteration did not converge".into()))?;
    Ok(match r {
        Deflation::All(v) => Deflation::All(v.into_iter().map(unscale).collect()),
        Deflation::Stopped(v) => Deflation::Stopped(unscale(v)),
    })
}

/// Moore–Penrose pseudo-inverse `A⁺ = V Σ⁺ Uᵀ` from faer's thin SVD, singular values below
/// `relative_tolerance · σ_max` treated as zero. faer's SVD reports non-convergence as an
/// error; nalgebra's iterates without bound (clippy.toml bans it).
pub fn pseudo_inverse(
    a: &DMatrix<f64>,
    relative_tolerance: f64,
) -> Result<DMatrix<f64>, NumericsError> {
    if a.iter().any(|x| !x.is_finite()) {
        return Err(NumericsError("matrix has non-finite entries".into()));
    }
    let svd = to_faer(a)
        .thin_svd()
        .map_err(|e| NumericsError(format!("SVD did not converge: {e:?}")))?;
    let (u, s, v) = (svd.U(), svd.S().column_vector(), svd.V());
    let rank_count = s.nrows();
    let sigma_max = (0..rank_count).fold(0.0f64, |m, k| m.max(s[k]));
    let cut = relative_tolerance * sigma_max;
    Ok(DMatrix::from_fn(a.ncols(), a.nrows(), |i, j| {
        (0..rank_count)
            .filter(|&k| s[k] > cut)
            .map(|k| v[(i, k)] * u[(j, k)] / s[k])
            .sum()
    }))
}

/// Eigenvalues and right eigenvectors (columns, complex) of a general real matrix, `A V = V Λ`.
/// Not balanced (the vectors would need the scaling undone); callers that use the vectors
/// check the decomposition against the matrix itself (`analysis::settling`).
pub fn eigen(a: &DMatrix<f64>) -> Result<(Vec<Complex64>, DMatrix<Complex64>), NumericsError> {
    if a.iter().any(|x| !x.is_finite()) {
        return Err(NumericsError("matrix has non-finite entries".into()));
    }
    let evd = to_faer(a)
        .eigen()
        .map_err(|e| NumericsError(format!("eigen-decomposition did not converge: {e:?}")))?;
    let s = evd.S().column_vector();
    let u = evd.U();
    let n = a.nrows();
    let values = (0..n).map(|i| s[i]).collect();
    let vectors = DMatrix::from_fn(n, n, |i, j| u[(i, j)]);
    Ok((values, vectors))
}

/// Generalised eigenvalues of the pencil `A − λ B` by QZ, as `(α, β)` pairs with `λ = α/β`;
/// `β ≈ 0` is an infinite eigenvalue (use [`finite_pencil_eigenvalues`]).
pub fn pencil_eigenvalues(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<Vec<(Complex64, Complex64)>, NumericsError> {
    if a.iter().chain(b.iter()).any(|x| !x.is_finite()) {
        return Err(NumericsError("pencil has non-finite entries".into()));
    }
    let gevd = to_faer(a)
        .generalized_eigen(to_faer(b))
        .map_err(|e| NumericsError(format!("QZ did not converge: {e:?}")))?;
    let sa = gevd.S_a().column_vector();
    let sb = gevd.S_b().column_vector();
    Ok((0..a.nrows()).map(|i| (sa[i], sb[i])).collect())
}

/// Finite generalised eigenvalues of `A − λ B`: those with `|β| > 1e-9 · max(|α|, max|A|)`
/// as `λ = α/β`.
pub fn finite_pencil_eigenvalues(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
) -> Result<Vec<Complex64>, NumericsError> {
    let scale = a.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    Ok(pencil_eigenvalues(a, b)?
        .into_iter()
        .filter(|(alpha, beta)| beta.norm() > 1e-9 * alpha.norm().max(scale))
        .map(|(alpha, beta)| alpha / beta)
        .collect())
}

/// Cholesky factor `L` (lower) of a symmetric positive-definite matrix, `A = L Lᵀ`.
pub fn cholesky_lower(a: &DMatrix<f64>) -> Result<DMatrix<f64>, NumericsError> {
    nalgebra::linalg::Cholesky::new(a.clone())
        .map(|c| c.l())
        .ok_or_else(|| NumericsError("matrix is not positive definite".into()))
}

/// Spectral radius `max |λ|` of a list of eigenvalues (0 for an empty list).
pub fn spectral_radius(values: &[Complex64]) -> f64 {
    values.iter().fold(0.0, |m, v| m.max(v.norm()))
}

/// Sort complex values deterministically: by real part, then imaginary part (total order).
pub fn sort_complex(values: &mut [Complex64]) {
    values.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigenvalues_of_a_badly_scaled_companion_matrix() {
        // Poles 1e-3 and 1e3: characteristic polynomial λ² − 1000.001 λ + 1, scaled similarity.
        let s = 1e6;
        let a = DMatrix::from_row_slice(2, 2, &[1000.001, -s, 1.0 / s, 0.0]);
        let mut ev = eigenvalues(&a).unwrap();
        sort_complex(&mut ev);
        assert!((ev[0].re - 1e-3).abs() < 1e-15, "{ev:?}");
        assert!((ev[1].re - 1e3).abs() < 1e-9, "{ev:?}");
    }

    #[test]
    fn eigenvalues_of_a_matrix_with_huge_entries() {
        // Without the power-of-two pre-scaling, balancing squares 1e200 and never ends.
        let a = DMatrix::from_row_slice(2, 2, &[1e200, 1e180, 0.0, -3e199]);
        let mut ev = eigenvalues(&a).unwrap();
        sort_complex(&mut ev);
        assert_eq!((ev[0].re, ev[1].re), (-3e199, 1e200), "{ev:?}");
        assert_eq!(eigenvalues(&DMatrix::zeros(3, 3)).unwrap().len(), 3);
    }

    #[test]
    fn eigenvalues_until_of_tiny_cyclic_and_extreme_matrices() {
        // A cyclic matrix whose eigenvalues are the cube roots of 1e-300 (|λ| = 1e-100):
        // balanced as nalgebra does, the eigenvalues come out right (with the earlier
        // balancing, its norms kept up to date, a review measured 0, 0, 0 here).
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 0.0, 1e-150, 1.0, 0.0, 0.0, 0.0, 1e-150, 0.0]);
        let Ok(Deflation::All(ev)) = eigenvalues_until(&a, &mut |_| false) else {
            panic!("no eigenvalues");
        };
        assert_eq!(ev.len(), 3);
        for v in &ev {
            assert!((v.norm() / 1e-100 - 1.0).abs() < 1e-12, "{ev:?}");
            assert!(((v * 1e100).powi(3) - 1.0).norm() < 1e-12, "{ev:?}");
        }
        // Subnormal and huge entries: finite scalings, the right eigenvalues.
        for x in [5e-324, 1e-310, f64::MAX / 4.0] {
            let a = DMatrix::from_row_slice(1, 1, &[x]);
            let Ok(Deflation::All(ev)) = eigenvalues_until(&a, &mut |_| false) else {
                panic!("no eigenvalue of [{x:e}]");
            };
            assert_eq!(ev, vec![Complex64::new(x, 0.0)], "{x:e}");
        }
    }

    #[test]
    fn pseudo_inverse_satisfies_the_penrose_conditions() {
        // Rank 2, 3 × 4: A A⁺ A = A, A⁺ A A⁺ = A⁺, A A⁺ and A⁺ A symmetric.
        let a = DMatrix::from_row_slice(
            3,
            4,
            &[1.0, 2.0, 0.0, -1.0, 0.5, 1.0, 3.0, 0.0, 1.5, 3.0, 3.0, -1.0],
        );
        let p = pseudo_inverse(&a, 1e-12).unwrap();
        assert_eq!(p.shape(), (4, 3));
        let tol = 1e-13;
        assert!((&a * &p * &a - &a).amax() < tol);
        assert!((&p * &a * &p - &p).amax() < tol);
        let ap = &a * &p;
        let pa = &p * &a;
        assert!((&ap - ap.transpose()).amax() < tol);
        assert!((&pa - pa.transpose()).amax() < tol);
        let bad = DMatrix::from_row_slice(1, 1, &[f64::NAN]);
        assert!(pseudo_inverse(&bad, 1e-12).is_err());
    }

    #[test]
    fn pencil_with_singular_b_has_one_infinite_eigenvalue() {
        // det([[2 − λ, 1], [1, 3]]) = 3(2 − λ) − 1 = 0 → λ = 5/3.
        let a = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 3.0]);
        let b = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.0]);
        let z = finite_pencil_eigenvalues(&a, &b).unwrap();
        assert_eq!(z.len(), 1);
        assert!((z[0].re - 5.0 / 3.0).abs() < 1e-14 && z[0].im.abs() < 1e-14);
    }
}
