//! The number format: quantised coefficients `m · 2^(−s)`, rounding and saturation.

/// A quantised coefficient `m · 2^(−s)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Coef {
    pub m: i32,
    pub s: i32,
}

impl Coef {
    /// Round `c` to a `bits`-bit mantissa with its own exponent (module doc); 0 is `0·2^0`.
    /// Generation time only (floats allowed here).
    ///
    /// # Panics
    /// If `bits` is outside 2–32 or `c` is not finite.
    pub fn quantise(c: f64, bits: u32) -> Coef {
        assert!(
            (2..=32).contains(&bits) && c.is_finite(),
            "{c}, {bits} bits"
        );
        if c == 0.0 {
            return Coef { m: 0, s: 0 };
        }
        let top = f64::from(1u32 << (bits - 1)); // 2^(B−1), exact
        let bits_i = i32::try_from(bits).unwrap_or(32);
        let mut s = bits_i - 2 - (c.abs().log2().floor() as i32); // log2 of a finite f64 fits
        loop {
            let scaled = (c * 2f64.powi(s)).round();
            if scaled.abs() >= top {
                s -= 1;
            } else if scaled.abs() < top / 2.0 {
                s += 1;
            } else {
                // |scaled| < 2^31: the conversion is exact.
                return Coef {
                    m: scaled as i32,
                    s,
                };
            }
        }
    }

    /// The value it stands for.
    pub fn value(self) -> f64 {
        f64::from(self.m) * 2f64.powi(-self.s)
    }
}

/// `round(x · 2^(−r))`, half away from zero. `r ≤ 0` is an exact left shift by `−r`,
/// saturating symmetrically at ±`i128::MAX` (no bounded node comes near it); `r ≥ 127`
/// gives 0. Requires `|x| < 2^126` (products are below 2^95).
#[inline]
pub fn round_shift(x: i128, r: i32) -> i128 {
    if r <= 0 {
        let k = r.unsigned_abs();
        if k >= 127 {
            return x.signum() * i128::MAX;
        }
        let lim = i128::MAX >> k;
        return if x > lim {
            i128::MAX
        } else if x < -lim {
            -i128::MAX
        } else {
            x * (1i128 << k)
        };
    }
    if r >= 127 {
        return 0;
    }
    let k = r.unsigned_abs();
    let half = 1i128 << (k - 1);
    if x >= 0 {
        (x + half) >> k
    } else {
        -((half - x) >> k)
    }
}

/// Count one saturation (the counter itself saturates).
#[inline]
pub(super) fn count(sat: &mut u64) {
    *sat = sat.saturating_add(1);
}

/// Saturate to i64, counting.
#[inline]
pub(super) fn sat64(x: i128, sat: &mut u64) -> i64 {
    match i64::try_from(x) {
        Ok(v) => v,
        Err(_) => {
            count(sat);
            if x > 0 { i64::MAX } else { i64::MIN }
        }
    }
}

/// Saturate to ±`limit` (an i32 range), counting.
#[inline]
pub(super) fn sat_to(x: i128, limit: i32, sat: &mut u64) -> i32 {
    let l = i128::from(limit);
    if x > l {
        count(sat);
        limit
    } else if x < -l {
        count(sat);
        -limit
    } else {
        // |x| ≤ limit ≤ i32::MAX: exact.
        x as i32
    }
}

/// `round(x / 2^e)` saturated to i32 (generation/test side: floats allowed).
pub fn to_counts(x: f64, e: i32) -> i32 {
    let v = (x * 2f64.powi(-e)).round();
    // Clamped into the i32 range first: the conversion is exact.
    v.clamp(f64::from(i32::MIN), f64::from(i32::MAX)) as i32
}
