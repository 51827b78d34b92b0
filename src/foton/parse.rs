//! The reader: text → [`FilterFile`], applying the RCG's parsing rules (foton-format.md §1.2)
//! and recognising foton's layout (§1.3–1.5).
//!
//! * Lines are split on `\n`; fields on space and tab, as `strtok_r(…, " \t\n")` does.
//! * A line whose first non-blank character is `#`, or a blank line, is a comment to the RCG.
//!   Comments that are `# MODULES`, `# SAMPLING RATE`, `# DESIGN` lines or module banners
//!   are recognised; all others are kept verbatim.
//! * Every other line declares a section: 12 fields (more are ignored, as by the RCG), then
//!   exactly `nsos − 1` continuation lines of at least 4 fields, comment lines between them
//!   skipped. The checks and their RCG messages are those of §1.2; numbers must be finite.
//! * Decision: the first error stops the reader, as it stops the RCG's load.
//! * Decision: a module banner between a section's declaration and its last continuation
//!   line is an error (the RCG would read the next module's coefficient line as a
//!   continuation line and load wrong coefficients without a message).

use super::error::{FotonError, LineProblem};
use super::model::{
    DesignLine, FilterFile, Item, ModuleBlock, ModulesList, RowLayout, SamplingRate, Section,
    SectionLayout, banner, continuation_line, declaration_line, design_lines, modules_lines,
    sampling_rate_line,
};
use crate::sos::Sos;

/// The RCG's line buffer is 1024 bytes including the newline and the terminating NUL
/// (foton-format.md §1.2): lines must be shorter than this.
pub const MAX_LINE_CHARS: usize = 1023;
/// `CVL 40`: module names of at most 39 characters (foton-format.md §1.2).
pub const MAX_MODULE_NAME_CHARS: usize = 39;
/// `filtName[FILTERS][32]`: section names of at most 31 characters (foton-format.md §1.2).
pub const MAX_SECTION_NAME_CHARS: usize = 31;
/// `MAX_SO_SECTIONS 10` (foton-format.md §1.2).
pub const MAX_SOS: usize = 10;

/// Parse a foton filter file. Every element is kept so that [`super::write()`] gives the text
/// back byte for byte.
pub fn parse(text: &str) -> Result<FilterFile, FotonError> {
    let final_newline = text.ends_with('\n');
    let body = text.strip_suffix('\n').unwrap_or(text);
    let lines: Vec<&str> = if text.is_empty() {
        Vec::new()
    } else {
        body.split('\n').collect()
    };
    for (i, l) in lines.iter().enumerate() {
        if l.len() >= MAX_LINE_CHARS {
            return Err(line_error(i, LineProblem::TooLong { length: l.len() }));
        }
    }
    let mut reader = Reader {
        lines: &lines,
        i: 0,
    };
    let mut file = FilterFile {
        header: Vec::new(),
        modules: Vec::new(),
        final_newline,
    };
    while reader.i < lines.len() {
        if let Some((name, verbatim)) = reader.banner_at(reader.i) {
            file.modules.push(ModuleBlock {
                name,
                banner_verbatim: verbatim,
                items: Vec::new(),
                line: reader.i + 1,
            });
            reader.i += 3;
            continue;
        }
        let previous = match file.modules.last() {
            Some(m) => m.items.last(),
            None => file.header.last(),
        };
        let hint_section = match previous {
            Some(Item::Section(s)) => Some((s.line, s.rows.len())),
            _ => None,
        };
        let item = reader.item(hint_section)?;
        match file.modules.last_mut() {
            Some(m) => m.items.push(item),
            None => file.header.push(item),
        }
    }
    Ok(file)
}

fn line_error(index: usize, problem: LineProblem) -> FotonError {
    FotonError::Line {
        line: index + 1,
        problem,
    }
}

/// Fields as the RCG sees them: split on space and tab.
fn fields(line: &str) -> Vec<&str> {
    line.split([' ', '\t']).filter(|t| !t.is_empty()).collect()
}

/// A comment to the RCG: blank, or the first non-blank character is `#` (`info_line`).
fn is_comment(line: &str) -> bool {
    match line.trim_start_matches([' ', '\t']).chars().next() {
        None => true,
        Some(c) => c == '#' || c.is_whitespace(),
    }
}

fn is_rule(line: &str) -> bool {
    line.len() >= 3 && line.bytes().all(|b| b == b'#')
}

struct Reader<'a> {
    lines: &'a [&'a str],
    i: usize,
}

impl<'a> Reader<'a> {
    /// A module banner at line `i`: a line of `#`, a line `### NAME ###`, a line of `#`.
    /// Returns the name and the lines when they are not foton's 80-column form.
    fn banner_at(&self, i: usize) -> Option<(String, Option<[String; 3]>)> {
        let [a, b, c] = [
            *self.lines.get(i)?,
            *self.lines.get(i + 1)?,
            *self.lines.get(i + 2)?,
        ];
        if !(is_rule(a) && is_rule(c)) {
            return None;
        }
        let f = fields(b);
        if f.len() != 3 || f[0] != "###" || f[2] != "###" {
            return None;
        }
        let name = f[1].to_string();
        let raw = [a.to_string(), b.to_string(), c.to_string()];
        let verbatim = (raw != banner(&name)).then_some(raw);
        Some((name, verbatim))
    }

    fn item(&mut self, previous_section: Option<(usize, usize)>) -> Result<Item, FotonError> {
        let line = self.lines[self.i];
        if is_comment(line) {
            return Ok(self.comment_item());
        }
        self.section(previous_section).map(Item::Section)
    }

    fn comment_item(&mut self) -> Item {
        let line = self.lines[self.i];
        let f = fields(line);
        if f.len() >= 2 && f[0] == "#" && f[1] == "MODULES" {
            return Item::Modules(self.modules_run());
        }
        if f.len() == 4
            && f[0] == "#"
            && f[1] == "SAMPLING"
            && f[2] == "RATE"
            && let Some(rate) = f[3]
                .parse::<f64>()
                .ok()
                .filter(|r| r.is_finite() && *r > 0.0)
        {
            self.i += 1;
            return Item::SamplingRate(SamplingRate {
                rate_hz: rate,
                verbatim: (sampling_rate_line(rate) != line).then(|| line.to_string()),
                line: self.i,
            });
        }
        if f.len() >= 4
            && f[0] == "#"
            && f[1] == "DESIGN"
            && let Some(d) = self.design()
        {
            return Item::Design(d);
        }
        self.i += 1;
        Item::Comment(line.to_string())
    }

    fn modules_run(&mut self) -> ModulesList {
        let start = self.i;
        let mut names = Vec::new();
        while let Some(line) = self.lines.get(self.i) {
            let f = fields(line);
            if !(f.len() >= 2 && f[0] == "#" && f[1] == "MODULES") {
                break;
            }
            names.extend(f[2..].iter().map(|s| s.to_string()));
            self.i += 1;
        }
        let raw: Vec<String> = self.lines[start..self.i]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let verbatim = (modules_lines(&names) != raw).then_some(raw);
        ModulesList {
            names,
            verbatim,
            line: start + 1,
        }
    }

    /// A `# DESIGN <module> <index> <text>` line and its continuation lines; `None` (the
    /// line is then a plain comment) when field 4 is not a section index 0–9.
    fn design(&mut self) -> Option<DesignLine> {
        let start = self.i;
        let line = self.lines[start];
        // Byte spans of the first four fields.
        let mut spans = Vec::new();
        let mut pos = 0;
        while spans.len() < 4 && pos < line.len() {
            let rest = &line[pos..];
            let skip = rest.len() - rest.trim_start_matches([' ', '\t']).len();
            let begin = pos + skip;
            let len = line[begin..]
                .find([' ', '\t'])
                .unwrap_or(line.len() - begin);
            if len == 0 {
                break;
            }
            spans.push((begin, begin + len));
            pos = begin + len;
        }
        let (mb, me) = *spans.get(2)?;
        let (ib, ie) = *spans.get(3)?;
        let module = &line[mb..me];
        let index = parse_index(&line[ib..ie])?;
        // The design text starts after the one separator character following the index.
        let text_start = (ie + 1).min(line.len());
        let prefix = format!("# DESIGN   {module} {index} ");
        let mut canonical_layout = line.get(..text_start) == Some(prefix.as_str());
        let indent = text_start;
        let mut chunks = Vec::new();
        let (chunk, mut continued) = strip_continuation(&line[text_start..], &mut canonical_layout);
        chunks.push(chunk.to_string());
        self.i += 1;
        while continued {
            let Some(next) = self.lines.get(self.i) else {
                break;
            };
            let eligible = next.starts_with('#')
                && !is_rule(next)
                && !next.starts_with("# DESIGN")
                && self.banner_at(self.i).is_none();
            if !eligible {
                canonical_layout = false;
                break;
            }
            let body = match next.get(1..indent) {
                Some(pad) if pad.bytes().all(|b| b == b' ') => &next[indent..],
                _ => {
                    canonical_layout = false;
                    next[1..].trim_start_matches([' ', '\t'])
                }
            };
            let (chunk, more) = strip_continuation(body, &mut canonical_layout);
            chunks.push(chunk.to_string());
            continued = more;
            self.i += 1;
        }
        let raw: Vec<String> = self.lines[start..self.i]
            .iter()
            .map(|s| s.to_string())
            .collect();
        let verbatim =
            (!canonical_layout || design_lines(module, index, &chunks) != raw).then_some(raw);
        Some(DesignLine {
            module: module.to_string(),
            index,
            chunks,
            verbatim,
            line: start + 1,
        })
    }

    fn section(&mut self, previous_section: Option<(usize, usize)>) -> Result<Section, FotonError> {
        let start = self.i;
        let line = self.lines[start];
        let err = |problem| line_error(start, problem);
        if line.ends_with('\r') {
            return Err(err(LineProblem::CarriageReturn));
        }
        let f = fields(line);
        if f.len() < 12 {
            let hint = match previous_section {
                Some((declared_on, nsos)) if f.len() >= 4 => format!(
                    "; if this is meant as a continuation line, the section declared on line \
                     {declared_on} has nsos = {nsos}, so it takes only {} continuation line(s)",
                    nsos - 1
                ),
                _ => String::new(),
            };
            return Err(err(LineProblem::FieldCount {
                found: f.len(),
                hint,
            }));
        }
        let module = f[0];
        if module.len() > MAX_MODULE_NAME_CHARS {
            return Err(err(LineProblem::ModuleNameTooLong {
                name: module.to_string(),
                length: module.len(),
            }));
        }
        let index = parse_index(f[1]).ok_or_else(|| {
            err(LineProblem::Index {
                found: f[1].to_string(),
            })
        })?;
        let switching = f[2]
            .parse::<i64>()
            .ok()
            .filter(|t| matches!(t, 11..=14 | 21..=24))
            .ok_or_else(|| {
                err(LineProblem::SwitchingType {
                    found: f[2].to_string(),
                })
            })? as u8;
        let nsos = f[3]
            .parse::<i64>()
            .ok()
            .filter(|n| (1..=MAX_SOS as i64).contains(n))
            .ok_or_else(|| {
                err(LineProblem::SosCount {
                    found: f[3].to_string(),
                })
            })? as usize;
        let integer = |k: usize, what: &'static str| {
            f[k].parse::<i64>()
                .ok()
                .and_then(|v| u32::try_from(v).ok())
                .filter(|&v| v <= i32::MAX as u32)
                .ok_or_else(|| {
                    err(LineProblem::NotAnInteger {
                        field: k + 1,
                        what,
                        found: f[k].to_string(),
                    })
                })
        };
        let ramp = integer(4, "ramp")?;
        let timeout = integer(5, "timeout")?;
        let name = f[6];
        if name.len() > MAX_SECTION_NAME_CHARS {
            return Err(err(LineProblem::SectionNameTooLong {
                name: name.to_string(),
                length: name.len(),
            }));
        }
        let number = |k: usize, what: &str| {
            parse_number(f[k]).ok_or_else(|| {
                err(LineProblem::NotANumber {
                    field: k + 1,
                    what: what.to_string(),
                    found: f[k].to_string(),
                })
            })
        };
        let gain = number(7, "gain")?;
        let first = Sos {
            a1: number(8, "a1")?,
            a2: number(9, "a2")?,
            b1: number(10, "b1")?,
            b2: number(11, "b2")?,
        };
        self.i += 1;
        let mut rows = vec![first];
        let mut row_layouts = Vec::new();
        while rows.len() < nsos {
            let mut comments = Vec::new();
            let reached = loop {
                match self.lines.get(self.i) {
                    None => break Some("the end of the file"),
                    Some(_) if self.banner_at(self.i).is_some() => break Some("a module banner"),
                    Some(l) if is_comment(l) => {
                        comments.push(l.to_string());
                        self.i += 1;
                    }
                    Some(_) => break None,
                }
            };
            if let Some(reached) = reached {
                return Err(line_error(
                    self.i.min(self.lines.len().saturating_sub(1)),
                    LineProblem::MissingContinuation {
                        module: module.to_string(),
                        index,
                        declared_on: start + 1,
                        nsos,
                        expected: nsos - 1,
                        found: rows.len() - 1,
                        reached,
                    },
                ));
            }
            let at = self.i;
            let l = self.lines[at];
            let cf = fields(l);
            let row = rows.len() + 1;
            if cf.len() < 4 {
                return Err(line_error(
                    at,
                    LineProblem::ContinuationFieldCount {
                        module: module.to_string(),
                        index,
                        declared_on: start + 1,
                        row,
                        found: cf.len(),
                    },
                ));
            }
            if cf.len() == 4 && l.ends_with('\r') {
                return Err(line_error(at, LineProblem::CarriageReturn));
            }
            let value = |k: usize, what: &str| {
                parse_number(cf[k]).ok_or_else(|| {
                    line_error(
                        at,
                        LineProblem::NotANumber {
                            field: k + 1,
                            what: format!("{what} of SOS {row}"),
                            found: cf[k].to_string(),
                        },
                    )
                })
            };
            let sos = Sos {
                a1: value(0, "a1")?,
                a2: value(1, "a2")?,
                b1: value(2, "b1")?,
                b2: value(3, "b2")?,
            };
            row_layouts.push(RowLayout {
                comments_before: comments,
                verbatim: (continuation_line(&sos) != l).then(|| l.to_string()),
            });
            rows.push(sos);
            self.i += 1;
        }
        let mut section = Section {
            module: module.to_string(),
            index,
            switching,
            ramp,
            timeout,
            name: name.to_string(),
            gain,
            rows,
            layout: SectionLayout::default(),
            line: start + 1,
        };
        if declaration_line(&section) != line {
            section.layout.declaration = Some(line.to_string());
        }
        if row_layouts.iter().any(|r| *r != RowLayout::default()) {
            section.layout.rows = row_layouts;
        }
        Ok(section)
    }
}

/// A section index as the RCG reads it: the whole field an integer (`strtol`), 0–9.
fn parse_index(field: &str) -> Option<u8> {
    field
        .parse::<i64>()
        .ok()
        .filter(|i| (0..=9).contains(i))
        .map(|i| i as u8)
}

/// A finite number, the whole field (`strtod` must use the whole token). Rust's parser
/// accepts the decimal forms `strtod` does; hexadecimal floats, which `strtod` would also
/// accept, are rejected (foton never writes them).
fn parse_number(field: &str) -> Option<f64> {
    field.parse::<f64>().ok().filter(|v| v.is_finite())
}

/// Remove a trailing continuation mark: `" \"` (foton's), or a bare `\` (not canonical).
/// Returns the chunk and whether a continuation line follows.
fn strip_continuation<'t>(text: &'t str, canonical: &mut bool) -> (&'t str, bool) {
    if let Some(t) = text.strip_suffix(" \\") {
        (t, true)
    } else if let Some(t) = text.strip_suffix('\\') {
        *canonical = false;
        (t, true)
    } else {
        (text, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::foton::write;

    #[test]
    fn fields_and_comments_follow_the_rcg() {
        assert_eq!(fields(" a\tb  c "), ["a", "b", "c"]);
        assert!(is_comment(""));
        assert!(is_comment(" \t"));
        assert!(is_comment("   # x"));
        assert!(!is_comment("M 0"));
        assert_eq!(parse_index("9"), Some(9));
        assert_eq!(parse_index("+3"), Some(3));
        assert_eq!(parse_index("10"), None);
        assert_eq!(parse_index("0x1"), None);
        assert_eq!(parse_number("inf"), None);
        assert_eq!(parse_number("1e-3"), Some(1e-3));
    }

    #[test]
    fn design_continuations_are_joined() {
        let text = "# DESIGN   M 0 zpk([1;2], \\\n#              [3],1,\"n\")\n";
        let file = parse(text).expect("parse");
        assert_eq!(
            file.design("M", 0).as_deref(),
            Some("zpk([1;2],[3],1,\"n\")")
        );
        assert_eq!(file.verbatim_count(), 0);
        assert_eq!(write(&file), text);
        // A DESIGN line with a non-numeric index is a plain comment.
        let file = parse("# DESIGN   M x zpk([],[],1)\n").expect("parse");
        assert!(matches!(file.header[0], Item::Comment(_)));
    }
}
