//! `modalgen analyze`: the closed-loop analysis of a generated design (`analysis::report`),
//! Monte-Carlo runs at extra spreads, the robustness assessment and the engage, saturation
//! and trip runs, put together as one value with its JSON and its text.

use serde_json::Value;

use crate::Error;
use crate::analysis::engage::{self, EngageAnalysis};
use crate::analysis::montecarlo::{self, Summary};
use crate::analysis::report::{self, Analysis, AnalyzeOptions};
use crate::analysis::robustness::{self, Assessment};
use crate::emit;
use crate::limits::SETTLING_REQUIREMENT_S;
use crate::pipeline::Generated;

/// What `analyze` computes.
pub struct Analyzed<'a> {
    generated: &'a Generated,
    analysis: Analysis,
    montecarlo: Vec<Summary>,
    robustness: Assessment,
    /// `None` for an unstable loop.
    engage: Option<EngageAnalysis>,
}

/// The analysis at the extra `frequencies_hz`, with `trials` Monte-Carlo trials (from `seed`)
/// at each of `spreads`; `progress(spread index)` gives each run its progress callback.
pub fn analyze<'a>(
    g: &'a Generated,
    frequencies_hz: &[f64],
    spreads: &[f64],
    trials: usize,
    seed: u64,
    progress: &dyn Fn(usize) -> Box<dyn Fn(usize) + Sync>,
) -> Result<Analyzed<'a>, Error> {
    let mut options = AnalyzeOptions::default();
    options.frequencies_hz.extend_from_slice(frequencies_hz);
    let analysis = report::analyze(g, &options)?;
    let mut runs = Vec::with_capacity(spreads.len());
    for (k, &p) in spreads.iter().enumerate() {
        let on_progress = progress(k);
        let (s, _) = montecarlo::run_with_progress(
            g,
            &montecarlo::Options::for_design(&g.design, trials, p, seed).summary_only(),
            None,
            &*on_progress,
        )?;
        runs.push(s);
    }
    Ok(Analyzed {
        generated: g,
        analysis,
        montecarlo: runs,
        robustness: robustness::assess(g)?,
        engage: (g.closed_loop_spectral_radius() < 1.0).then(|| engage::analyse(g)),
    })
}

impl Analyzed<'_> {
    /// `analyze --json`: the analysis and Monte-Carlo runs, then `robustness`, `tolerances`,
    /// `worst_case` and the engage runs' keys.
    pub fn to_json(&self) -> Value {
        let mut v = report::to_json(&self.analysis, &self.montecarlo);
        v["robustness"] = robustness::gate_json(&self.robustness);
        v["tolerances"] = robustness::tolerances_json(&self.robustness);
        v["worst_case"] = robustness::worst_case_json(&self.robustness);
        for (key, value) in self.engage.iter().flat_map(|e| e.json()) {
            v[key] = value;
        }
        v
    }

    /// `analyze`'s text: the analysis, the robustness paragraphs and the engage section as
    /// report.md writes them (drives in design units).
    pub fn to_text(&self) -> Result<String, Error> {
        let g = self.generated;
        let engage = match &self.engage {
            Some(e) => {
                let names: Vec<&str> = g.design.actuators.iter().map(|a| a.name.as_str()).collect();
                let units = vec!["(design units)"; names.len()];
                format!(
                    "\nEngage, saturation and trips:\n\n{}",
                    emit::report::engage::markdown(e, SETTLING_REQUIREMENT_S, &names, &units)?
                )
            }
            None => String::new(),
        };
        Ok(format!(
            "{}{}{}",
            report::to_text(&self.analysis, &self.montecarlo),
            emit::report::robustness::markdown(g, &self.robustness)?,
            engage
        ))
    }
}
