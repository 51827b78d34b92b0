//! What generation does with the step check: assess, the verdict, and the opt-out.

use super::*;

/// Everything generation measures about the fixed-point realisation: the emitted
/// controller, the step check of every bank in the chosen form, the same banks in direct
/// form II with the same word length (the comparison behind the choice of form), and the
/// closed-loop step check of the whole controller.
#[derive(Clone, Debug)]
pub struct FixedPointReport {
    pub config: FixedConfig,
    /// The emitted controller (`cfg.form`, the offset biquad form).
    pub controller: FixedController,
    pub banks: StepReport,
    /// [`Form::Direct`] with the same word length, full scales and step.
    pub direct: StepReport,
    /// Every sensor → actuator pair ([`controller_step`]); None when the closed loop is not
    /// stable (an unstable loop has no steady reference to compare with).
    pub pairs: Option<Vec<PairStep>>,
}

impl FixedPointReport {
    /// The whole check against `config.step_tolerance`: Ok, or the error naming every
    /// failing bank and pair and what to change.
    pub fn check(&self) -> Result<(), Error> {
        verdict(&self.banks, self.pairs.as_deref(), &self.config)
    }
}

/// Run every fixed-point measurement generation reports ([`FixedPointReport`]); no
/// tolerance applied. The bank checks of both forms and the whole-controller check run in
/// parallel (rayon); each result is the same whatever the thread count.
pub fn assess(g: &Generated, cfg: &FixedConfig) -> Result<FixedPointReport, Error> {
    g.require_complete("fixed point")?;
    finite_coefficients(g)?;
    let layout = Layout::new(&g.controller);
    let controller = FixedController::new(g, cfg);
    let direct_cfg = cfg.with(cfg.coefficient_bits, Form::Direct);
    let stable = g.closed_loop_spectral_radius() < 1.0;
    let ((banks, direct), pairs) = rayon::join(
        || {
            rayon::join(
                || step_report_of(&layout, &controller.banks, cfg),
                || step_report(g, &direct_cfg),
            )
        },
        || stable.then(|| controller_step_with(g, &controller, cfg)),
    );
    Ok(FixedPointReport {
        config: cfg.clone(),
        controller,
        banks,
        direct,
        pairs,
    })
}

/// The pass/fail part of [`assess`] alone: every bank in `cfg.form` and every sensor →
/// actuator pair in closed loop against `cfg.step_tolerance`, without the direct-form
/// comparison (which only explains the choice of form). `modalgen tune` runs it on the
/// candidates it confirms, so that the design it writes passes generation's check.
pub fn check(g: &Generated, cfg: &FixedConfig) -> Result<(), Error> {
    g.require_complete("fixed point")?;
    finite_coefficients(g)?;
    let layout = Layout::new(&g.controller);
    let controller = FixedController::new(g, cfg);
    let stable = g.closed_loop_spectral_radius() < 1.0;
    let (banks, pairs) = rayon::join(
        || step_report_of(&layout, &controller.banks, cfg),
        || stable.then(|| controller_step_with(g, &controller, cfg)),
    );
    verdict(&banks, pairs.as_deref(), cfg)
}

/// The step check's verdict on measured banks and pairs (`None`: the loop is not stable, so
/// no pairs): Ok, or the error naming every failure and what to change.
pub(super) fn verdict(
    banks: &StepReport,
    pairs: Option<&[PairStep]>,
    cfg: &FixedConfig,
) -> Result<(), Error> {
    match failure_message(banks, pairs.unwrap_or(&[]), cfg) {
        None => Ok(()),
        Some(message) => Err(Error::Invalid {
            path: "output.fixed_point",
            message,
        }),
    }
}

/// The quantiser ([`Coef::quantise`]) needs finite coefficients: an error naming the first
/// bank (or the drive matrix) with a non-finite one.
pub(super) fn finite_coefficients(g: &Generated) -> Result<(), Error> {
    let layout = Layout::new(&g.controller);
    let bad = |what: String| Error::Stage {
        stage: "fixed point",
        message: format!("{what} has a coefficient that is not finite: no fixed-point form"),
    };
    for b in &layout.banks {
        let finite = b.gain.is_finite()
            && b.sos
                .iter()
                .all(|s| [s.a1, s.a2, s.b1, s.b2].iter().all(|c| c.is_finite()));
        if !finite {
            return Err(bad(format!("bank {}", b.name)));
        }
    }
    if layout.drive.iter().flatten().any(|d| !d.is_finite()) {
        return Err(bad("the drive matrix".into()));
    }
    Ok(())
}

/// What generation did about the fixed-point step check (`report.md`, coefficients.json).
#[derive(Clone, Debug)]
pub enum StepCheck {
    /// Measured (and, in the CLI, passed).
    Done(Box<FixedPointReport>),
    /// Not run: the user opted out (`--skip-step-check`); the emitted controller only.
    Skipped(Box<FixedController>, FixedConfig),
}

impl StepCheck {
    /// The opt-out: build the controller, measure nothing.
    pub fn skipped(g: &Generated, cfg: &FixedConfig) -> Result<StepCheck, Error> {
        finite_coefficients(g)?;
        Ok(StepCheck::Skipped(
            Box::new(FixedController::new(g, cfg)),
            cfg.clone(),
        ))
    }

    pub fn config(&self) -> &FixedConfig {
        match self {
            StepCheck::Done(r) => &r.config,
            StepCheck::Skipped(_, c) => c,
        }
    }

    /// The controller the emitters print.
    pub fn controller(&self) -> &FixedController {
        match self {
            StepCheck::Done(r) => &r.controller,
            StepCheck::Skipped(c, _) => c,
        }
    }
}
