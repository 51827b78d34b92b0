//! report.md's opening "Verdict" section, rendered from `templates/report/verdict.md`: every
//! requirement met or not (with what to do when not), then the warnings.

use askama::Template;

use crate::Error;
use crate::analysis::verdict::{Requirement, Verdict};

/// The section.
pub(crate) fn markdown(v: &Verdict) -> Result<String, Error> {
    let section = VerdictSection {
        all_met: v.all_met(),
        requirements: &v.requirements,
        warnings: &v.warnings,
    };
    super::section(&section, "verdict")
}

#[derive(Template)]
#[template(path = "report/verdict.md")]
struct VerdictSection<'a> {
    all_met: bool,
    requirements: &'a [Requirement],
    warnings: &'a [String],
}
