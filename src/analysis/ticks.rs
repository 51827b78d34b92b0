//! Tick positions for logarithmic plot axes. plotters labels only whole decades, and on a
//! range of a decade or less that leaves an axis without a single label; on a range of many
//! decades it thins them to a few. These ticks label every axis at least three times and
//! every decade when there are few enough of them.

/// Most whole-decade labels on a long log axis: 24 labels on the 500-pixel axes of the plots
/// are 21 pixels apart, twice the labels' height.
const MAX_DECADE_LABELS: usize = 24;

/// Largest fraction of a short log axis (≤ 3 decades) left without a label, at either end
/// or between two labels.
const MAX_UNLABELLED: f64 = 0.35;

/// Labelled ticks for a log axis on `[lo, hi]` (0 < lo < hi): the 1, 2, 5 sequence of each
/// decade when the range spans at most three decades (denser 1–2–3–5, 1–1.5–2–3–5–7 and 1–9
/// when that gives fewer than three or leaves more than [`MAX_UNLABELLED`] of the axis
/// unlabelled, evenly spaced steps when even 1–9 does), every decade up to
/// [`MAX_DECADE_LABELS`] decades (a noise budget spans ~17, and a reader wants to read any
/// decade off it), every k-th decade beyond (k the smallest that gives at most that many).
/// Sorted, all within `[lo, hi]`; empty for an invalid range.
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && hi.is_finite()) {
        return Vec::new();
    }
    let first = lo.log10().floor() as i32;
    let last = hi.log10().ceil() as i32;
    let decades = (hi / lo).log10();
    let within = |v: &f64| *v >= lo * (1.0 - 1e-12) && *v <= hi * (1.0 + 1e-12);
    let mantissas = |m: &[f64]| -> Vec<f64> {
        (first..=last)
            .flat_map(|e| m.iter().map(move |k| k * 10f64.powi(e)))
            .filter(within)
            .collect()
    };
    if decades <= 3.0 + 1e-9 {
        // The sparsest set that labels the axis at least three times and leaves no stretch
        // of more than MAX_UNLABELLED of its (logarithmic) length unlabelled.
        let spread = |t: &[f64]| spread_out(t, lo, hi);
        for m in [
            &[1.0, 2.0, 5.0][..],
            &[1.0, 2.0, 3.0, 5.0],
            &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0],
            &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0],
        ] {
            let t = mantissas(m);
            if spread(&t) {
                return t;
            }
        }
        return linear_ticks(lo, hi);
    }
    let whole: Vec<i32> = (first..=last).filter(|e| within(&10f64.powi(*e))).collect();
    let step = whole.len().div_ceil(MAX_DECADE_LABELS).max(1);
    whole
        .iter()
        .filter(|e| ((*e - whole[0]) as usize).is_multiple_of(step))
        .map(|e| 10f64.powi(*e))
        .collect()
}

/// Whether ticks `t` label `[lo, hi]` (a log axis) at least three times with no stretch of
/// more than [`MAX_UNLABELLED`] of its length, at either end or between two, unlabelled.
fn spread_out(t: &[f64], lo: f64, hi: f64) -> bool {
    let mut at: Vec<f64> = vec![lo.log10()];
    at.extend(t.iter().map(|v| v.log10()));
    at.push(hi.log10());
    let widest = at.windows(2).map(|w| w[1] - w[0]).fold(0.0f64, f64::max);
    t.len() >= 3 && widest <= MAX_UNLABELLED * (hi / lo).log10()
}

/// Evenly spaced ticks at multiples of the largest step 1, 2 or 5 × 10^k that spreads them
/// over the axis ([`spread_out`]; for ranges narrower than a factor of about 3); the finest
/// step tried when none does.
fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let top = (hi - lo).log10().floor() as i32;
    let mut finest = vec![lo, hi];
    for e in (top - 3..=top).rev() {
        for m in [5.0, 2.0, 1.0] {
            let step = m * 10f64.powi(e);
            let first = (lo / step).ceil() as i64;
            let last = (hi / step).floor() as i64;
            if last - first >= 2 && last - first <= 40 {
                let t: Vec<f64> = (first..=last).map(|k| k as f64 * step).collect();
                if spread_out(&t, lo, hi) {
                    return t;
                }
                finest = t;
            }
        }
    }
    finest
}

/// A log-axis tick label: the mantissa with as many decimals as the tick needs (the 1.5 of
/// a 1–1.5–2–3–5–7 axis must not print as 2), the exponent in e-notation: `1e-8`,
/// `1.5e-20`.
pub fn label(v: f64) -> String {
    if !(v.is_finite() && v != 0.0) {
        return format!("{v}");
    }
    let e = v.abs().log10().floor() as i32;
    let m = v / 10f64.powi(e);
    // A mantissa that rounds to 10 belongs to the next decade.
    let (m, e) = if (m.abs() - 10.0).abs() < 1e-9 {
        (m / 10.0, e + 1)
    } else {
        (m, e)
    };
    for decimals in 0..4 {
        let scale = 10f64.powi(decimals);
        if ((m * scale).round() - m * scale).abs() < 1e-6 {
            return format!("{m:.*}e{e}", decimals as usize);
        }
    }
    format!("{m:.3}e{e}")
}

/// A linear-axis tick label in fixed notation with the decimals the tick needs, at least
/// one (`10.0`, `0.5`, `0.02`, `0.0025`; at most 6): a fixed one decimal printed every tick
/// of a ±0.04 axis as `0.0`.
pub fn decimal_label(v: f64) -> String {
    for decimals in 1..=6 {
        let scaled = v * 10f64.powi(decimals);
        if (scaled.round() - scaled).abs() < 1e-6 {
            return format!("{v:.*}", decimals as usize);
        }
    }
    format!("{v:.6}")
}

#[cfg(test)]
mod tests {
    use super::{MAX_DECADE_LABELS, decimal_label, log_ticks};

    #[test]
    fn decimal_labels_carry_the_digits_a_tick_needs() {
        let labels: Vec<String> = [-0.04, -0.02, 0.02, 0.04, 0.5, 10.0, -8.0, 0.0025, 0.015]
            .iter()
            .map(|&v| decimal_label(v))
            .collect();
        assert_eq!(
            labels,
            [
                "-0.04", "-0.02", "0.02", "0.04", "0.5", "10.0", "-8.0", "0.0025", "0.015"
            ]
        );
        // Ticks computed as k · step carry float error; they still print as typed.
        assert_eq!(decimal_label(3.0 * 0.1), "0.3");
        assert_eq!(decimal_label(7.0 * 0.002), "0.014");
    }

    #[test]
    fn every_range_gets_at_least_three_ticks_inside_it() {
        for (lo, hi) in [
            (3.9e-20, 1.4e-19),
            (1.0, 10.0),
            (2.5, 3.5),
            (0.1, 100.0),
            (1e-28, 1e-14),
            (1e-40, 1e-2),
            (0.05, 100.0),
            (1.7e-20, 3.1e-19),
            (0.6, 9.0),
            (4.1e-3, 2.2e-2),
            (1.0, 2.512),
            (1.175, 5.01),
            (1e-20, 5e-20),
        ] {
            let t = log_ticks(lo, hi);
            assert!(
                t.len() >= 3 && t.len() <= MAX_DECADE_LABELS + 1,
                "{lo}..{hi}: {t:?}"
            );
            assert!(
                t.iter().all(|v| *v >= lo * 0.999 && *v <= hi * 1.001),
                "{t:?}"
            );
            assert!(t.windows(2).all(|w| w[0] < w[1]), "{t:?}");
            // No stretch of more than 40 % of the (log) axis without a label.
            let mut at = vec![lo.log10()];
            at.extend(t.iter().map(|v| v.log10()));
            at.push(hi.log10());
            let widest = at.windows(2).map(|w| w[1] - w[0]).fold(0.0f64, f64::max);
            assert!(widest <= 0.4 * (hi / lo).log10(), "{lo}..{hi}: {t:?}");
            // Labels tell the ticks apart.
            let labels: Vec<String> = t.iter().map(|v| super::label(*v)).collect();
            let mut unique = labels.clone();
            unique.dedup();
            assert_eq!(unique, labels, "{lo}..{hi}");
        }
        // Every decade of 1e-28..1e-14 (14 decades, 15 powers); of 1e-40..1e-2 (39 decades)
        // every 2nd.
        assert_eq!(log_ticks(1e-28, 1e-14).len(), 15);
        assert_eq!(log_ticks(1e-40, 1e-2).len(), 20);
        assert_eq!(log_ticks(0.01, 100.0), vec![0.01, 0.1, 1.0, 10.0, 100.0]);
        assert_eq!(log_ticks(0.1, 100.0).len(), 10);
        assert_eq!(super::label(1e-8), "1e-8");
        assert_eq!(super::label(1.5e-20), "1.5e-20");
        assert_eq!(super::label(2.0e3), "2e3");
        assert_eq!(super::label(0.1), "1e-1");
        assert_eq!(super::label(7e-20), "7e-20");
        // 1, 2, 5, 10 would leave 0.4 decades between 2 and 5.
        assert_eq!(log_ticks(1.0, 10.0), vec![1.0, 2.0, 3.0, 5.0, 10.0]);
        assert!(log_ticks(0.0, 1.0).is_empty() && log_ticks(2.0, 1.0).is_empty());
    }
}
