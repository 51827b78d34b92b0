//! Parlett–Reinsch balancing on flat column-major storage, for
//! `numerics::eigenvalues_until`.

/// Parlett–Reinsch balancing with 2-norms and radix 2, the loop of nalgebra's
/// `balance_parlett_reinsch` (which `numerics::eigenvalues` runs; James, Langou & Lowery,
/// arXiv:1401.5766) on column-major `n × n` storage (`a[i + j n]`): for each index i in
/// turn, row and column i are rescaled by the power of two `f` that brings `‖col i‖` and
/// `‖row i‖` within a factor of 2 of each other, when that lowers
/// `‖row i‖² + ‖col i‖²` below 0.95 of its value; sweeps repeat until none rescales. Both
/// norms are recomputed for each index from the current entries, as nalgebra does (kept up
/// to date instead, they cancel when the largest entry of a row is rescaled), so the result
/// is the same `D⁻¹ A D` (`D` a diagonal of powers of two: an exact similarity). Unlike
/// nalgebra: at most 100 sweeps (stopping early only balances less), and an index whose
/// norms are not finite is skipped (nalgebra's loop never ends there).
pub fn balance(n: usize, a: &mut [f64]) {
    const RADIX: f64 = 2.0;
    if a.len() != n * n {
        return;
    }
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let c2: f64 = a[i * n..(i + 1) * n].iter().map(|x| x * x).sum();
            let r2: f64 = (0..n).map(|k| a[i + k * n] * a[i + k * n]).sum();
            let s = c2 + r2;
            let (mut nc, mut nr) = (c2.sqrt(), r2.sqrt());
            if nc == 0.0 || nr == 0.0 || !s.is_finite() {
                continue;
            }
            let mut f = 1.0;
            while nc < nr / RADIX {
                nc *= RADIX;
                nr /= RADIX;
                f *= RADIX;
            }
            while nc >= nr * RADIX {
                nc /= RADIX;
                nr *= RADIX;
                f /= RADIX;
            }
            if nc * nc + nr * nr < 0.95 * s {
                converged = false;
                // Column i × f, row i ÷ f (the diagonal entry both: unchanged).
                for x in &mut a[i * n..(i + 1) * n] {
                    *x *= f;
                }
                for k in 0..n {
                    a[i + k * n] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::balance;

    /// The flat loop gives nalgebra's balanced matrix bit for bit, on a badly scaled matrix
    /// (entries from 1e-12 to 1e12) where keeping the norms up to date went astray.
    #[test]
    fn balances_as_nalgebra_does() {
        let n = 7;
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        for _ in 0..200 {
            let m = nalgebra::DMatrix::from_fn(n, n, |_, _| {
                let x = next() - 0.5;
                x * 10f64.powf(24.0 * next() - 12.0)
            });
            let max = m.iter().fold(0.0f64, |a, x| a.max(x.abs()));
            let m = &m / 2f64.powi(max.log2().floor() as i32 + 1);
            let mut ours: Vec<f64> = m.as_slice().to_vec();
            balance(n, &mut ours);
            let mut theirs = m.clone();
            nalgebra::linalg::balancing::balance_parlett_reinsch(&mut theirs);
            assert_eq!(ours.as_slice(), theirs.as_slice());
        }
    }
}
