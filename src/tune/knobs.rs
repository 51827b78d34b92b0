//! The knobs of `modalgen tune` (field names of docs/design-file.md): per mode
//! `control.modes[i].gain`, `pole_ratio`, `pole_q` and `estimator.state_weight[i]`; R1 =
//! `estimator.measurement_weight`; R2 = `estimator.measurement_ratios[1..]` (moved
//! together: a move multiplies every ratio after the first by the same factor, so their
//! proportions are kept).
//!
//! A move multiplies one knob by a factor (the search works on a log scale), clamps it to
//! its bounds and rounds it to [`SIGNIFICANT_DIGITS`] significant digits, so that the value
//! written to the tuned design is exactly the value that was evaluated. Knobs that are not
//! moved keep the design's values bit for bit.

use crate::design::{Design, TuneBounds, TuneKnob};

/// Significant digits of a moved knob.
pub const SIGNIFICANT_DIGITS: i32 = 4;

/// The knob values of one candidate.
#[derive(Clone, Debug, PartialEq)]
pub struct Knobs {
    pub gain: Vec<f64>,
    pub pole_ratio: Vec<f64>,
    pub pole_q: Vec<f64>,
    pub state_weight: Vec<f64>,
    /// R1.
    pub measurement_weight: f64,
    /// One per sensor; entry 0 is never moved.
    pub measurement_ratios: Vec<f64>,
}

/// One scalar knob.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Param {
    PoleQ(usize),
    PoleRatio(usize),
    StateWeight(usize),
    Gain(usize),
    MeasurementWeight,
    MeasurementRatio,
}

impl Param {
    pub fn knob(self) -> TuneKnob {
        match self {
            Param::PoleQ(_) => TuneKnob::PoleQ,
            Param::PoleRatio(_) => TuneKnob::PoleRatio,
            Param::StateWeight(_) => TuneKnob::StateWeight,
            Param::Gain(_) => TuneKnob::Gain,
            Param::MeasurementWeight => TuneKnob::MeasurementWeight,
            Param::MeasurementRatio => TuneKnob::MeasurementRatio,
        }
    }

    /// `pole_q of mode 4`, `R1`, … (modes numbered from 1, as in report.md; the design
    /// file's array index is one less).
    pub fn label(self) -> String {
        match self {
            Param::PoleQ(i) => format!("pole_q of mode {}", i + 1),
            Param::PoleRatio(i) => format!("pole_ratio of mode {}", i + 1),
            Param::StateWeight(i) => format!("state_weight of mode {}", i + 1),
            Param::Gain(i) => format!("gain of mode {}", i + 1),
            Param::MeasurementWeight => "R1".into(),
            Param::MeasurementRatio => "R2".into(),
        }
    }

    /// Every scalar knob of the enabled knob kinds, in a fixed order (knob kind, then mode).
    pub fn all(knobs: &[TuneKnob], modes: usize, sensors: usize) -> Vec<Param> {
        let mut out = Vec::new();
        for k in knobs {
            match k {
                TuneKnob::PoleQ => out.extend((0..modes).map(Param::PoleQ)),
                TuneKnob::PoleRatio => out.extend((0..modes).map(Param::PoleRatio)),
                TuneKnob::StateWeight => out.extend((0..modes).map(Param::StateWeight)),
                TuneKnob::Gain => out.extend((0..modes).map(Param::Gain)),
                TuneKnob::MeasurementWeight => out.push(Param::MeasurementWeight),
                TuneKnob::MeasurementRatio if sensors > 1 => out.push(Param::MeasurementRatio),
                TuneKnob::MeasurementRatio => {}
            }
        }
        out
    }
}

/// `x` rounded to `digits` significant digits (round half away from zero on the decimal
/// mantissa; `x > 0`).
pub fn round_significant(x: f64, digits: i32) -> f64 {
    if !(x.is_finite() && x > 0.0) {
        return x;
    }
    let exponent = x.log10().floor() as i32 - (digits - 1);
    // Scale by an exact power of ten on the side that keeps the scaled value an integer.
    if exponent >= 0 {
        let p = 10f64.powi(exponent);
        (x / p).round() * p
    } else {
        let p = 10f64.powi(-exponent);
        (x * p).round() / p
    }
}

impl Knobs {
    pub fn of(design: &Design) -> Knobs {
        let m = &design.control.modes;
        Knobs {
            gain: m.iter().map(|c| c.gain).collect(),
            pole_ratio: m.iter().map(|c| c.pole_ratio).collect(),
            pole_q: m.iter().map(|c| c.pole_q).collect(),
            state_weight: design.estimator.state_weights.clone(),
            measurement_weight: design.estimator.measurement_weight,
            measurement_ratios: design.estimator.measurement_ratios.clone(),
        }
    }

    /// The design with these knob values.
    pub fn apply(&self, design: &Design) -> Design {
        let mut d = design.clone();
        for (i, c) in d.control.modes.iter_mut().enumerate() {
            c.gain = self.gain[i];
            c.pole_ratio = self.pole_ratio[i];
            c.pole_q = self.pole_q[i];
        }
        d.estimator.state_weights = self.state_weight.clone();
        d.estimator.measurement_weight = self.measurement_weight;
        d.estimator.measurement_ratios = self.measurement_ratios.clone();
        d
    }

    pub fn get(&self, p: Param) -> f64 {
        match p {
            Param::PoleQ(i) => self.pole_q[i],
            Param::PoleRatio(i) => self.pole_ratio[i],
            Param::StateWeight(i) => self.state_weight[i],
            Param::Gain(i) => self.gain[i],
            Param::MeasurementWeight => self.measurement_weight,
            Param::MeasurementRatio => self.measurement_ratios.get(1).copied().unwrap_or(1.0),
        }
    }

    /// Multiply knob `p` by `factor`, clamp to the bounds (`base` gives the design's gains
    /// for `gain_factor`), round; `None` when the knob does not change (at a bound).
    pub fn moved(&self, p: Param, factor: f64, bounds: &TuneBounds, base: &Knobs) -> Option<Knobs> {
        let clamp = |x: f64, (lo, hi): (f64, f64)| x.clamp(lo, hi);
        let old = self.get(p);
        let mut k = self.clone();
        let new =
            |x: f64, b: (f64, f64)| round_significant(clamp(x * factor, b), SIGNIFICANT_DIGITS);
        match p {
            Param::PoleQ(i) => k.pole_q[i] = new(old, bounds.pole_q),
            Param::PoleRatio(i) => k.pole_ratio[i] = new(old, bounds.pole_ratio),
            Param::StateWeight(i) => k.state_weight[i] = new(old, bounds.state_weight),
            Param::Gain(i) => {
                let g0 = base.gain[i];
                if g0 == 0.0 {
                    return None;
                }
                let (lo, hi) = bounds.gain_factor;
                k.gain[i] = new(old, (lo * g0, hi * g0));
            }
            Param::MeasurementWeight => {
                k.measurement_weight = new(old, bounds.measurement_weight);
            }
            Param::MeasurementRatio => {
                // Every ratio after the first by the same (clamped) factor.
                let r1 = self.measurement_ratios.get(1).copied()?;
                let target = new(r1, bounds.measurement_ratio);
                let f = target / r1;
                for r in k.measurement_ratios.iter_mut().skip(1) {
                    *r = round_significant(
                        clamp(*r * f, bounds.measurement_ratio),
                        SIGNIFICANT_DIGITS,
                    );
                }
            }
        }
        (k != *self).then_some(k)
    }

    /// [`Knobs::moved`] for a `pole_q`/`pole_ratio` move, with mode i's gain rescaled so
    /// that the controller's velocity-damping coefficient at the mode frequency is kept:
    /// `C_i(jω_i)/(jω_i) = g / (1 − 1/ρ² + j/(Qρ))`, whose real part
    /// `D(ρ, Q) = g (1 − 1/ρ²) / ((1 − 1/ρ²)² + 1/(Qρ)²)` is the damping the mode sees, so
    /// `g' = g · D(ρ, Q)/D(ρ', Q')` (gain clamped to its bounds). `None` for other knobs, for
    /// ρ' ≤ 1 (no damping) or when nothing changes.
    pub fn moved_keeping_damping(
        &self,
        p: Param,
        factor: f64,
        bounds: &TuneBounds,
        base: &Knobs,
    ) -> Option<Knobs> {
        let i = match p {
            Param::PoleQ(i) | Param::PoleRatio(i) => i,
            _ => return None,
        };
        let mut k = self.moved(p, factor, bounds, base)?;
        let d = |rho: f64, q: f64| {
            let re = 1.0 - 1.0 / (rho * rho);
            let im = 1.0 / (q * rho);
            re / (re * re + im * im)
        };
        let (d0, d1) = (
            d(self.pole_ratio[i], self.pole_q[i]),
            d(k.pole_ratio[i], k.pole_q[i]),
        );
        let g0 = base.gain[i];
        if !(d0 > 0.0 && d1 > 0.0 && g0 > 0.0) {
            return None;
        }
        let (lo, hi) = bounds.gain_factor;
        k.gain[i] = round_significant(
            (self.gain[i] * d0 / d1).clamp(lo * g0, hi * g0),
            SIGNIFICANT_DIGITS,
        );
        (k != *self).then_some(k)
    }

    /// The knobs that differ from `other`, as `(label, before, after)`.
    /// Every knob that differs from `other`: `(label, before, after)`, labelled by mode (or
    /// sensor) numbered from 1 as in report.md (`gain of mode 1`); a change that is only the
    /// rounding to [`SIGNIFICANT_DIGITS`] of the value before (a knob the search moved and
    /// moved back) says so.
    pub fn changes(&self, other: &Knobs) -> Vec<(String, f64, f64)> {
        let mut out = Vec::new();
        let mut per_item = |name: &str, what: &str, a: &[f64], b: &[f64]| {
            for (i, (x, y)) in a.iter().zip(b).enumerate() {
                if x != y {
                    let rounding = round_significant(*x, SIGNIFICANT_DIGITS) == *y;
                    out.push((
                        format!(
                            "{name} of {what} {}{}",
                            i + 1,
                            if rounding { " (rounding only)" } else { "" }
                        ),
                        *x,
                        *y,
                    ));
                }
            }
        };
        per_item("gain", "mode", &other.gain, &self.gain);
        per_item("pole_ratio", "mode", &other.pole_ratio, &self.pole_ratio);
        per_item("pole_q", "mode", &other.pole_q, &self.pole_q);
        per_item(
            "state_weight",
            "mode",
            &other.state_weight,
            &self.state_weight,
        );
        per_item(
            "measurement_ratios",
            "sensor",
            &other.measurement_ratios,
            &self.measurement_ratios,
        );
        if other.measurement_weight != self.measurement_weight {
            out.push((
                "measurement_weight".into(),
                other.measurement_weight,
                self.measurement_weight,
            ));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The damping-keeping move keeps Re[C_i(jω_i)/(jω_i)], evaluated on the controller's
    /// own zpk (`control::modal_controller`), to the 4-digit rounding of the gain.
    #[test]
    fn damping_keeping_move_keeps_the_damping_coefficient_at_the_mode() {
        use num_complex::Complex64;
        let w = 2.0 * std::f64::consts::PI * 4.1;
        let k = Knobs {
            gain: vec![0.0084506],
            pole_ratio: vec![2.0],
            pole_q: vec![std::f64::consts::FRAC_1_SQRT_2],
            state_weight: vec![1.0],
            measurement_weight: 0.04,
            measurement_ratios: vec![1.0],
        };
        let damping = |k: &Knobs| {
            let c = crate::control::modal_controller(
                w,
                &crate::design::ModeControl {
                    gain: k.gain[0],
                    pole_ratio: k.pole_ratio[0],
                    pole_q: k.pole_q[0],
                    extra: None,
                    settling_exempt: None,
                },
            );
            let s = Complex64::new(0.0, w);
            let h = c.gain * (s - c.zeros[0]) / ((s - c.poles[0]) * (s - c.poles[1]));
            (h / s).re
        };
        let b = TuneBounds::default();
        for (p, f) in [(Param::PoleQ(0), 2.0), (Param::PoleRatio(0), 0.5f64.sqrt())] {
            let m = k.moved_keeping_damping(p, f, &b, &k).unwrap();
            assert_ne!(m.gain[0], k.gain[0]);
            let (d0, d1) = (damping(&k), damping(&m));
            assert!((d1 - d0).abs() < 1e-3 * d0, "{p:?}: {d0} → {d1}");
        }
        // Other knobs have no damping-keeping variant.
        assert!(
            k.moved_keeping_damping(Param::Gain(0), 2.0, &b, &k)
                .is_none()
        );
    }

    #[test]
    fn rounding_keeps_four_significant_digits() {
        assert_eq!(round_significant(123.456, 4), 123.5);
        assert_eq!(round_significant(0.00123456, 4), 0.001235);
        assert_eq!(round_significant(98765.0, 4), 98770.0);
        assert_eq!(round_significant(1.0, 4), 1.0);
        // Idempotent: a rounded value stays as it is.
        for x in [0.7072, 3.143, 1234.0, 0.04, 5.0e-4] {
            assert_eq!(round_significant(x, 4), x);
        }
    }
}
