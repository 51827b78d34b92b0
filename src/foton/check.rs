//! `foton check`: validate a filter file and recompute its sections from their DESIGN lines.
//!
//! 1. The reader enforces the RCG's limits (foton-format.md §1.2): a file that passes loads
//!    into a front end.
//! 2. Findings: things the RCG accepts but that are probably wrong (§1.2–1.7, §4): a missing
//!    or unexpected `# SAMPLING RATE`, `# MODULES` list and blocks that disagree, sections
//!    outside their module's block or declared twice, DESIGN lines without a section and
//!    sections without a DESIGN line (foton regenerates every section from its DESIGN when
//!    it saves, §5), zero gains, poles on or outside the unit circle.
//! 3. Every section whose DESIGN is a product of `zpk(...)`, `gain(...)` and numbers is
//!    recomputed with modalgen's model of foton's discretisation
//!    ([`crate::zpk::parse_design_factors`], [`crate::discrete::foton_cascade_factors`],
//!    §3.3), and every `sos(...)` DESIGN is read as it stands; each is compared with the
//!    file's coefficients ([`Deviation`]).

use std::collections::BTreeMap;

use super::error::FotonError;
use super::model::FilterFile;
use super::parse::{MAX_MODULE_NAME_CHARS, parse};
use crate::sos::{Cascade, Sos};

/// Options of [`check`].
#[derive(Clone, Copy, Debug)]
pub struct CheckOptions {
    /// The model's rate (Hz): a finding when the file says otherwise; used to recompute
    /// designs when the file has no `# SAMPLING RATE`.
    pub expected_sample_rate_hz: Option<f64>,
    /// A recomputed section matches when its gain and coefficients deviate by at most this
    /// (see [`Deviation`]).
    pub tolerance: f64,
}

impl Default for CheckOptions {
    fn default() -> Self {
        CheckOptions {
            expected_sample_rate_hz: None,
            tolerance: 1e-12,
        }
    }
}

/// How a DESIGN string was turned into coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DesignKind {
    /// A product of `zpk(...)`, `gain(...)` and numbers, discretised as foton does (§3.3).
    Zpk,
    /// `sos(g,[…],"o"|"s")`: the coefficients as written.
    Sos,
}

/// Why a DESIGN string gave no coefficients.
#[derive(Clone, Debug, PartialEq)]
pub enum DesignProblem {
    /// A function of foton's design language that modalgen does not model (`cheby1`,
    /// `notch`, …) or a string it cannot read.
    Unsupported(String),
    /// Read, but not discretised (e.g. an improper zpk, which modalgen refuses, §3.3 item 4).
    Failed(DesignKind, String),
}

/// The coefficients a DESIGN string stands for at `sample_rate_hz`.
pub fn evaluate_design(
    design: &str,
    sample_rate_hz: f64,
) -> Result<(DesignKind, Cascade), DesignProblem> {
    let head = design.trim_start();
    if head.len() >= 3 && head[..3].eq_ignore_ascii_case("sos") {
        return parse_sos_design(design)
            .map(|c| (DesignKind::Sos, c))
            .map_err(DesignProblem::Unsupported);
    }
    let factors = crate::zpk::parse_design_factors(design)
        .map_err(|e| DesignProblem::Unsupported(e.to_string()))?;
    crate::discrete::foton_cascade_factors(&factors, sample_rate_hz)
        .map(|c| (DesignKind::Zpk, c))
        .map_err(|e| DesignProblem::Failed(DesignKind::Zpk, e.to_string()))
}

/// Read `sos(g, [c1; c2; …], "o")` (foton-format.md §2.1: "o" order a1, a2, b1, b2 per
/// SOS; "s" order b1, b2, a1, a2), spaces allowed between tokens, empty elements and a
/// trailing `;` skipped. The format argument is required (foton's default is not documented).
pub fn parse_sos_design(design: &str) -> Result<Cascade, String> {
    let mut p = Cursor {
        s: design.as_bytes(),
        i: 0,
    };
    p.word("sos")?;
    p.expect(b'(')?;
    let gain = p.number()?;
    p.expect(b',')?;
    p.expect(b'[')?;
    let mut values = Vec::new();
    loop {
        p.skip_space();
        match p.peek() {
            Some(b']') => {
                p.i += 1;
                break;
            }
            Some(b';') => p.i += 1,
            Some(_) => values.push(p.number()?),
            None => return Err("unterminated coefficient vector: `]` missing".to_string()),
        }
    }
    p.expect(b',')?;
    p.skip_space();
    let format = match p.s.get(p.i..p.i + 3) {
        Some(b"\"o\"") => 'o',
        Some(b"\"s\"") => 's',
        _ => return Err(format!("at character {}: expected \"o\" or \"s\"", p.i)),
    };
    p.i += 3;
    p.expect(b')')?;
    p.skip_space();
    if p.i != p.s.len() {
        return Err(format!(
            "at character {}: unexpected text after sos(...) (products with sos are not \
             supported)",
            p.i
        ));
    }
    if values.is_empty() || values.len() % 4 != 0 {
        return Err(format!(
            "sos(...) needs 4 coefficients per SOS, found {}",
            values.len()
        ));
    }
    let sections = values
        .chunks(4)
        .map(|c| match format {
            'o' => Sos {
                a1: c[0],
                a2: c[1],
                b1: c[2],
                b2: c[3],
            },
            _ => Sos {
                b1: c[0],
                b2: c[1],
                a1: c[2],
                a2: c[3],
            },
        })
        .collect();
    Ok(Cascade { gain, sections })
}

struct Cursor<'a> {
    s: &'a [u8],
    i: usize,
}

impl Cursor<'_> {
    fn skip_space(&mut self) {
        while matches!(self.s.get(self.i), Some(b' ' | b'\t')) {
            self.i += 1;
        }
    }
    fn peek(&self) -> Option<u8> {
        self.s.get(self.i).copied()
    }
    fn word(&mut self, w: &str) -> Result<(), String> {
        self.skip_space();
        match self.s.get(self.i..self.i + w.len()) {
            Some(t) if t.eq_ignore_ascii_case(w.as_bytes()) => {
                self.i += w.len();
                Ok(())
            }
            _ => Err(format!("at character {}: expected `{w}`", self.i)),
        }
    }
    fn expect(&mut self, c: u8) -> Result<(), String> {
        self.skip_space();
        if self.peek() == Some(c) {
            self.i += 1;
            Ok(())
        } else {
            Err(format!(
                "at character {}: expected `{}`",
                self.i,
                char::from(c)
            ))
        }
    }
    fn number(&mut self) -> Result<f64, String> {
        self.skip_space();
        let start = self.i;
        while matches!(
            self.peek(),
            Some(b'0'..=b'9' | b'.' | b'e' | b'E' | b'+' | b'-')
        ) {
            self.i += 1;
        }
        let text = std::str::from_utf8(&self.s[start..self.i]).unwrap_or("");
        text.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite())
            .ok_or_else(|| format!("at character {start}: expected a finite number"))
    }
}

/// Deviation of recomputed coefficients from the file's. Coefficients are compared as
/// `|Δ| / max(|file value|, 1)`: relative for |c| ≥ 1, absolute below (SOS coefficients are
/// O(1) and the file's `%.16f` has a resolution of 5e-17 absolute, §1.4); the gain as
/// `|Δg| / |g_file|`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Deviation {
    pub gain: f64,
    /// Row k against row k; `None` when the numbers of rows differ.
    pub rows_in_order: Option<f64>,
    /// Numerator factors `(b1, b2)` matched to numerator factors and denominator factors
    /// `(a1, a2)` to denominator factors, each file factor to its nearest unused computed
    /// one: independent of row order and of how zeros are paired with poles, which do not
    /// change the transfer function (§3.3 item 5). `None` when the numbers differ.
    pub factors: Option<f64>,
    /// The expanded numerator and denominator polynomials in z⁻¹ (products of the rows),
    /// `max |Δcoefficient| / max |file coefficient|`, the larger of the two: independent of
    /// row order, of zero–pole pairing and of how real roots are grouped into rows.
    pub polynomials: f64,
    /// Largest `|H_computed − H_file| / |H_file|` on 200 log-spaced frequencies from
    /// 0.01 Hz to 0.45 fs (large near deep notches, where `|H_file|` is tiny).
    pub response: f64,
}

impl Deviation {
    /// Gain and polynomials within `tolerance`: the same transfer function to that accuracy.
    pub fn matches(&self, tolerance: f64) -> bool {
        self.gain <= tolerance && self.polynomials <= tolerance
    }
}

/// Compare a recomputed cascade with the file's.
pub fn deviation(computed: &Cascade, file: &Cascade, sample_rate_hz: f64) -> Deviation {
    let gain = if file.gain == computed.gain {
        0.0
    } else {
        (computed.gain - file.gain).abs() / file.gain.abs()
    };
    let scaled = |c: f64, f: f64| (c - f).abs() / f.abs().max(1.0);
    let row_dev = |c: &Sos, f: &Sos| {
        scaled(c.a1, f.a1)
            .max(scaled(c.a2, f.a2))
            .max(scaled(c.b1, f.b1))
            .max(scaled(c.b2, f.b2))
    };
    let same_len = computed.sections.len() == file.sections.len();
    let rows_in_order = same_len.then(|| {
        computed
            .sections
            .iter()
            .zip(&file.sections)
            .map(|(c, f)| row_dev(c, f))
            .fold(0.0, f64::max)
    });
    let factors = same_len.then(|| {
        let num = |s: &Sos| (s.b1, s.b2);
        let den = |s: &Sos| (s.a1, s.a2);
        let matched = |pick: &dyn Fn(&Sos) -> (f64, f64)| {
            let mut used = vec![false; computed.sections.len()];
            let mut worst: f64 = 0.0;
            for f in &file.sections {
                let (f1, f2) = pick(f);
                let best = computed
                    .sections
                    .iter()
                    .enumerate()
                    .filter(|(k, _)| !used[*k])
                    .map(|(k, c)| {
                        let (c1, c2) = pick(c);
                        (k, scaled(c1, f1).max(scaled(c2, f2)))
                    })
                    .min_by(|a, b| a.1.total_cmp(&b.1));
                if let Some((k, d)) = best {
                    used[k] = true;
                    worst = worst.max(d);
                }
            }
            worst
        };
        matched(&num).max(matched(&den))
    });
    let polynomial = |c: &Cascade, pick: &dyn Fn(&Sos) -> (f64, f64)| {
        c.sections.iter().fold(vec![1.0], |p, s| {
            let (c1, c2) = pick(s);
            let mut q = vec![0.0; p.len() + 2];
            for (k, v) in p.iter().enumerate() {
                q[k] += v;
                q[k + 1] += v * c1;
                q[k + 2] += v * c2;
            }
            q
        })
    };
    let poly_dev = |pick: &dyn Fn(&Sos) -> (f64, f64)| {
        let (pc, pf) = (polynomial(computed, pick), polynomial(file, pick));
        let scale = pf.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
        let diff = (0..pc.len().max(pf.len()))
            .map(|k| (pc.get(k).unwrap_or(&0.0) - pf.get(k).unwrap_or(&0.0)).abs())
            .fold(0.0, f64::max);
        if diff == 0.0 { 0.0 } else { diff / scale }
    };
    let polynomials = poly_dev(&|s| (s.b1, s.b2)).max(poly_dev(&|s| (s.a1, s.a2)));
    let response = (0..200)
        .map(|k| {
            let f = 0.01 * (0.45 * sample_rate_hz / 0.01).powf(k as f64 / 199.0);
            let hf = file.response(f, sample_rate_hz);
            let hc = computed.response(f, sample_rate_hz);
            let diff = (hc - hf).norm();
            if diff == 0.0 { 0.0 } else { diff / hf.norm() }
        })
        .fold(0.0, f64::max);
    Deviation {
        gain,
        rows_in_order,
        factors,
        polynomials,
        response,
    }
}

/// What [`check`] found for one section.
#[derive(Clone, Debug, PartialEq)]
pub enum SectionOutcome {
    /// No DESIGN line for this section.
    NoDesign,
    /// The design uses functions modalgen does not model.
    Unsupported(String),
    /// Read but not recomputed (e.g. improper zpk, no sampling rate).
    NotRecomputed(DesignKind, String),
    /// Recomputed and compared.
    Compared(DesignKind, Deviation),
}

/// One coefficient section and its outcome.
#[derive(Clone, Debug, PartialEq)]
pub struct SectionCheck {
    pub module: String,
    pub index: u8,
    /// Line of the declaration.
    pub line: usize,
    pub design: Option<String>,
    pub outcome: SectionOutcome,
}

/// Something the RCG accepts but that is probably wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub line: Option<usize>,
    pub message: String,
}

/// The result of [`check`].
#[derive(Clone, Debug, PartialEq)]
pub struct CheckReport {
    pub sample_rate_hz: Option<f64>,
    pub module_count: usize,
    pub tolerance: f64,
    pub sections: Vec<SectionCheck>,
    pub findings: Vec<Finding>,
}

impl CheckReport {
    /// Sections recomputed from a design of `kind`.
    pub fn compared(&self, kind: DesignKind) -> impl Iterator<Item = (&SectionCheck, &Deviation)> {
        self.sections.iter().filter_map(move |s| match &s.outcome {
            SectionOutcome::Compared(k, d) if *k == kind => Some((s, d)),
            _ => None,
        })
    }

    /// Sections of `kind` whose gain and factors match to the tolerance.
    pub fn matching(&self, kind: DesignKind) -> usize {
        self.compared(kind)
            .filter(|(_, d)| d.matches(self.tolerance))
            .count()
    }

    /// A readable summary: counts, then every section that does not match, then findings.
    pub fn summary(&self) -> String {
        let mut out = String::new();
        let rate = self
            .sample_rate_hz
            .map_or("unknown".to_string(), |r| format!("{r} Hz"));
        out.push_str(&format!(
            "{} modules, {} sections, sampling rate {rate}\n",
            self.module_count,
            self.sections.len()
        ));
        let count = |f: &dyn Fn(&SectionOutcome) -> bool| {
            self.sections.iter().filter(|s| f(&s.outcome)).count()
        };
        for (kind, label) in [(DesignKind::Zpk, "zpk/gain"), (DesignKind::Sos, "sos")] {
            let compared: Vec<&Deviation> = self.compared(kind).map(|(_, d)| d).collect();
            let in_order = compared
                .iter()
                .filter(|d| d.matches(self.tolerance))
                .filter(|d| d.rows_in_order.is_some_and(|r| r <= self.tolerance))
                .count();
            let not = count(&|o| matches!(o, SectionOutcome::NotRecomputed(k, _) if *k == kind));
            out.push_str(&format!(
                "{label} designs: {} recomputed, {} match to {:e} (gain and polynomials), \
                 {in_order} of them row for row; {not} not recomputed\n",
                compared.len(),
                self.matching(kind),
                self.tolerance
            ));
        }
        out.push_str(&format!(
            "other designs (not modelled): {}; sections without DESIGN: {}\n",
            count(&|o| matches!(o, SectionOutcome::Unsupported(_))),
            count(&|o| matches!(o, SectionOutcome::NoDesign))
        ));
        for s in &self.sections {
            let what = match &s.outcome {
                SectionOutcome::Compared(k, d) if !d.matches(self.tolerance) => format!(
                    "{k:?} design deviates: gain {:.1e}, polynomials {:.1e}, factors {}, rows {}, \
                     response {:.1e}",
                    d.gain,
                    d.polynomials,
                    d.factors
                        .map_or("(counts differ)".to_string(), |f| format!("{f:.1e}")),
                    d.rows_in_order
                        .map_or("(counts differ)".to_string(), |f| format!("{f:.1e}")),
                    d.response
                ),
                SectionOutcome::NotRecomputed(k, why) => {
                    format!("{k:?} design not recomputed: {why}")
                }
                _ => continue,
            };
            out.push_str(&format!(
                "  line {}: {} section {}: {what}\n",
                s.line, s.module, s.index
            ));
        }
        for f in &self.findings {
            match f.line {
                Some(l) => out.push_str(&format!("  line {l}: {}\n", f.message)),
                None => out.push_str(&format!("  {}\n", f.message)),
            }
        }
        out
    }
}

/// Parse `text` (RCG limits: a violation is the error), list findings, and recompute every
/// section from its DESIGN line.
pub fn check(text: &str, options: &CheckOptions) -> Result<CheckReport, FotonError> {
    Ok(check_file(&parse(text)?, options))
}

/// [`check`] on a parsed file.
pub fn check_file(file: &FilterFile, options: &CheckOptions) -> CheckReport {
    let mut findings = Vec::new();
    let mut find = |line: Option<usize>, message: String| findings.push(Finding { line, message });

    let rate = file.sample_rate_hz();
    match (rate, options.expected_sample_rate_hz) {
        (None, _) => find(
            None,
            "no `# SAMPLING RATE` line: foton needs it, and the RCG cannot detect a file \
             designed for the wrong rate"
                .to_string(),
        ),
        (Some(r), Some(e)) if r != e => find(
            None,
            format!("the file is for {r} Hz, the model runs at {e} Hz"),
        ),
        _ => {}
    }
    let fs = rate.or(options.expected_sample_rate_hz);

    // Module list against blocks.
    let listed = file.listed_modules();
    let modules_line = file.items().find_map(|(_, i)| match i {
        super::model::Item::Modules(m) => Some(m.line),
        _ => None,
    });
    if listed.is_empty() {
        find(None, "no `# MODULES` list".to_string());
    }
    if listed
        .windows(2)
        .any(|w| w[0].as_bytes() >= w[1].as_bytes())
    {
        find(
            modules_line,
            "the `# MODULES` list is not sorted or has duplicates (foton writes it sorted)"
                .to_string(),
        );
    }
    let mut blocks: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for m in &file.modules {
        blocks.entry(m.name.as_str()).or_default().push(m.line);
        if m.name.len() > MAX_MODULE_NAME_CHARS {
            find(
                Some(m.line),
                format!(
                    "module {} has {} characters; RCG module names have at most 39",
                    m.name,
                    m.name.len()
                ),
            );
        }
    }
    for (name, lines) in &blocks {
        if lines.len() > 1 {
            find(
                Some(lines[1]),
                format!("module {name} has {} blocks (lines {lines:?})", lines.len()),
            );
        }
        if !listed.contains(name) {
            find(
                lines.first().copied(),
                format!("module {name} has a block but is not in the `# MODULES` list"),
            );
        }
    }
    for name in &listed {
        if !blocks.contains_key(name) {
            find(
                modules_line,
                format!("module {name} is listed in `# MODULES` but has no block"),
            );
        }
    }

    // DESIGN lines by (module, index): the first one counts.
    let mut designs: BTreeMap<(&str, u8), (usize, String)> = BTreeMap::new();
    for (_, d) in file.designs() {
        match designs.entry((d.module.as_str(), d.index)) {
            std::collections::btree_map::Entry::Occupied(_) => find(
                Some(d.line),
                format!("second DESIGN line for {} section {}", d.module, d.index),
            ),
            std::collections::btree_map::Entry::Vacant(v) => {
                v.insert((d.line, d.text()));
            }
        }
    }

    let mut seen: BTreeMap<(&str, u8), usize> = BTreeMap::new();
    let mut sections = Vec::new();
    for (block, s) in file.sections() {
        let key = (s.module.as_str(), s.index);
        if let Some(first) = seen.insert(key, s.line) {
            find(
                Some(s.line),
                format!(
                    "{} section {} is declared again (first on line {first})",
                    s.module, s.index
                ),
            );
        }
        match block {
            Some(b) if b == s.module => {}
            Some(b) => find(
                Some(s.line),
                format!("section of module {} inside the block of {b}", s.module),
            ),
            None => find(
                Some(s.line),
                format!(
                    "section of module {} before the first module block",
                    s.module
                ),
            ),
        }
        if s.gain == 0.0 {
            find(
                Some(s.line),
                format!(
                    "{} section {} has gain 0: it outputs nothing",
                    s.module, s.index
                ),
            );
        }
        let radius = s.rows.iter().map(pole_radius).fold(0.0, f64::max);
        if radius > 1.0 + 1e-12 {
            find(
                Some(s.line),
                format!(
                    "{} section {} is unstable: a pole at |z| = {radius}",
                    s.module, s.index
                ),
            );
        } else if radius >= 1.0 - 1e-12 {
            find(
                Some(s.line),
                format!(
                    "{} section {} has a pole on the unit circle (integrator or undamped \
                     resonance)",
                    s.module, s.index
                ),
            );
        }
        let design = designs.get(&key).map(|(_, t)| t.clone());
        let outcome = match &design {
            None => SectionOutcome::NoDesign,
            Some(text) => match fs {
                None => SectionOutcome::NotRecomputed(
                    if text.trim_start().to_ascii_lowercase().starts_with("sos") {
                        DesignKind::Sos
                    } else {
                        DesignKind::Zpk
                    },
                    "no sampling rate (no `# SAMPLING RATE` line and none expected)".to_string(),
                ),
                Some(fs) => match evaluate_design(text, fs) {
                    Ok((kind, computed)) => {
                        SectionOutcome::Compared(kind, deviation(&computed, &s.cascade(), fs))
                    }
                    Err(DesignProblem::Unsupported(why)) => SectionOutcome::Unsupported(why),
                    Err(DesignProblem::Failed(kind, why)) => {
                        SectionOutcome::NotRecomputed(kind, why)
                    }
                },
            },
        };
        sections.push(SectionCheck {
            module: s.module.clone(),
            index: s.index,
            line: s.line,
            design,
            outcome,
        });
    }
    for ((module, index), (line, _)) in &designs {
        if !seen.contains_key(&(*module, *index)) {
            find(
                Some(*line),
                format!("DESIGN for {module} section {index} but no coefficient line"),
            );
        }
    }
    for s in &sections {
        if s.outcome == SectionOutcome::NoDesign {
            find(
                Some(s.line),
                format!(
                    "{} section {} has no DESIGN line (foton warns, and autoquack notes it)",
                    s.module, s.index
                ),
            );
        }
    }
    findings.sort_by_key(|f| f.line.unwrap_or(0));
    CheckReport {
        sample_rate_hz: rate,
        module_count: file.modules.len(),
        tolerance: options.tolerance,
        sections,
        findings,
    }
}

/// Largest pole magnitude of `1 + a1 z⁻¹ + a2 z⁻²`, i.e. of the roots of `z² + a1 z + a2`.
fn pole_radius(s: &Sos) -> f64 {
    let disc = s.a1 * s.a1 - 4.0 * s.a2;
    if disc >= 0.0 {
        let root = disc.sqrt();
        ((-s.a1 + root) / 2.0)
            .abs()
            .max(((-s.a1 - root) / 2.0).abs())
    } else {
        s.a2.abs().sqrt()
    }
}
