//! The reader: text → [`FilterFile`], applying the RCG's parsing rules
//! (docs/foton-file.md#what-the-front-end-reads) and recognising foton's layout
//! (docs/foton-file.md#layout-foton-writes-and-modalgen-writes).
//!
//! * Lines are split on `\n`; fields on space and tab, as `strtok_r(…, " \t\n")` does.
//! * A line whose first non-blank character is `#`, or a blank line, is a comment to the RCG.
//!   Comments that are `# MODULES`, `# SAMPLING RATE`, `# DESIGN` lines or module banners
//!   are recognised; all others are kept verbatim.
//! * Every other line declares a section: 12 fields (more are ignored, as by the RCG), then
//!   exactly `nsos − 1` continuation lines of at least 4 fields, comment lines between them
//!   skipped. The checks and their RCG messages are those of
//!   docs/foton-file.md#what-the-front-end-reads; numbers must be finite.
//! * Decision: the first error stops the reader, as it stops the RCG's load.
//! * Decision: a module banner between a section's declaration and its last continuation
//!   line is an error (the RCG would read the next module's coefficient line as a
//!   continuation line and load wrong coefficients without a message).
//! * Decision: a NUL byte in a line that is not a comment is an error (the RCG's C strings
//!   end there, so it would parse a shorter line than the one shown).
//! * When the text fails to parse and has none of a filter file's marks (`# MODULES`,
//!   `# FILTERS FOR ONLINE SYSTEM`, `# SAMPLING RATE`, `# DESIGN`, a module banner, a line
//!   that starts like a coefficient line), the error is [`FotonError::NotAFilterFile`]
//!   instead of the first line's problem.
//!
//! Bytes → text: [`decode`] and its inverse [`encode`]. Every reader of a filter file
//! decodes with [`decode`] and every writer of a file it read encodes with [`encode`] and
//! the [`Encoding`] found, so that bytes the reader does not interpret (a Latin-1 `é` in an
//! operator's comment) survive byte for byte.

use super::error::{FotonError, LineProblem, excerpt};
use super::model::{
    DesignLine, FilterFile, Item, ModuleBlock, ModulesList, RowLayout, SamplingRate, Section,
    SectionLayout, banner, continuation_line, declaration_line, design_lines, modules_lines,
    sampling_rate_line,
};
use crate::sos::Sos;

/// The RCG's line buffer is 1024 bytes including the newline and the terminating NUL
/// (docs/foton-file.md#what-the-front-end-reads): lines must be shorter than this.
pub const MAX_LINE_CHARS: usize = 1023;
/// `CVL 40`: module names of at most 39 characters
/// (docs/foton-file.md#what-the-front-end-reads).
pub const MAX_MODULE_NAME_CHARS: usize = 39;
/// `filtName[FILTERS][32]`: section names of at most 31 characters
/// (docs/foton-file.md#what-the-front-end-reads).
pub const MAX_SECTION_NAME_CHARS: usize = 31;
/// `MAX_SO_SECTIONS 10` (docs/foton-file.md#what-the-front-end-reads).
pub const MAX_SOS: usize = 10;

/// The largest filter file [`decode`] accepts (64 MiB; foton's files are at most a few MB:
/// L1ISIHAM4.txt, 230 modules, has 402 kB).
pub const MAX_FILE_BYTES: usize = 64 << 20;

/// How a filter file's bytes map to text (see [`decode`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// The bytes are UTF-8 (every file foton writes: it writes ASCII).
    Utf8,
    /// The bytes are not UTF-8, but every byte that is not ASCII is in a comment line: each
    /// byte is the character U+0000–U+00FF of the same value (ISO 8859-1).
    Latin1,
}

/// A filter file's text and the encoding to write it back with ([`encode`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Decoded {
    pub text: String,
    pub encoding: Encoding,
}

/// Bytes of a filter file → text for [`parse()`].
///
/// * UTF-8 is read as it is ([`Encoding::Utf8`]).
/// * A file that is not UTF-8 only inside comment lines (blank, or first non-blank byte `#`:
///   the lines the RCG skips) is read as Latin-1 ([`Encoding::Latin1`]): every byte becomes
///   one character, so `encode(&decode(b)?.text, Latin1) == b` for every such file, and the
///   coefficient lines, which must then be ASCII, read the same in both encodings.
/// * Errors, naming the line and the byte: a byte that is not UTF-8 in any other line
///   ([`LineProblem::InvalidUtf8`]), a non-ASCII character in a non-comment line of a file
///   that needs Latin-1 ([`LineProblem::NonAsciiInLatin1`]), a UTF-8 byte-order mark (the RCG
///   would read it as part of line 1, [`LineProblem::ByteOrderMark`]); a file larger than
///   [`MAX_FILE_BYTES`] or one that is not text and has no mark of a filter file is
///   [`FotonError::NotAFilterFile`].
pub fn decode(bytes: &[u8]) -> Result<Decoded, FotonError> {
    if bytes.len() > MAX_FILE_BYTES {
        return Err(FotonError::NotAFilterFile {
            reason: format!(
                "it has more than {MAX_FILE_BYTES} bytes, and foton's files have a few MB at most"
            ),
        });
    }
    if bytes.starts_with(b"\xEF\xBB\xBF") {
        return Err(line_error(0, LineProblem::ByteOrderMark));
    }
    if let Ok(text) = std::str::from_utf8(bytes) {
        return Ok(Decoded {
            text: text.to_string(),
            encoding: Encoding::Utf8,
        });
    }
    let mut bad_comment: Option<usize> = None;
    let mut non_ascii: Option<(usize, usize, u8)> = None;
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let comment = is_comment_bytes(line);
        match std::str::from_utf8(line) {
            Err(e) if !comment => {
                let column = e.valid_up_to();
                if !looks_like_filter_file(&String::from_utf8_lossy(bytes)) {
                    return Err(FotonError::NotAFilterFile {
                        reason: format!(
                            "it is not text (line {}, byte {}: 0x{:02X} is not UTF-8) and has \
                             no `# MODULES` line, module banner or coefficient line",
                            i + 1,
                            column + 1,
                            line[column]
                        ),
                    });
                }
                return Err(line_error(
                    i,
                    LineProblem::InvalidUtf8 {
                        column: column + 1,
                        byte: line[column],
                    },
                ));
            }
            Err(_) => {
                bad_comment.get_or_insert(i);
            }
            Ok(_) if !comment => {
                if let Some(c) = line.iter().position(|b| !b.is_ascii()) {
                    non_ascii.get_or_insert((i, c, line[c]));
                }
            }
            Ok(_) => {}
        }
    }
    if let (Some((i, c, byte)), Some(comment)) = (non_ascii, bad_comment) {
        return Err(line_error(
            i,
            LineProblem::NonAsciiInLatin1 {
                column: c + 1,
                byte,
                comment_line: comment + 1,
            },
        ));
    }
    Ok(Decoded {
        text: bytes.iter().map(|&b| char::from(b)).collect(),
        encoding: Encoding::Latin1,
    })
}

/// Text → bytes in `encoding`, the inverse of [`decode`]: UTF-8 as it is; Latin-1 one byte
/// per character, an error naming the line and column for a character above U+00FF (which
/// can only come from text added to a decoded file, never from the file itself).
pub fn encode(text: &str, encoding: Encoding) -> Result<Vec<u8>, FotonError> {
    match encoding {
        Encoding::Utf8 => Ok(text.as_bytes().to_vec()),
        Encoding::Latin1 => {
            let mut out = Vec::with_capacity(text.len());
            let (mut line, mut column) = (0, 0);
            for ch in text.chars() {
                column += 1;
                match u8::try_from(u32::from(ch)) {
                    Ok(b) => out.push(b),
                    Err(_) => return Err(line_error(line, LineProblem::NotLatin1 { column, ch })),
                }
                if ch == '\n' {
                    line += 1;
                    column = 0;
                }
            }
            Ok(out)
        }
    }
}

/// [`is_comment`] on bytes, for ASCII: blank, or the first byte after spaces and tabs is
/// `#` or other ASCII white space. A line starting with a non-ASCII byte is not a comment.
fn is_comment_bytes(line: &[u8]) -> bool {
    match line.iter().find(|b| !matches!(b, b' ' | b'\t')) {
        None => true,
        Some(&b) => b == b'#' || b.is_ascii_whitespace() || b == 0x0b,
    }
}

/// Whether `text` has any mark of a foton filter file: a `# MODULES`, `# FILTERS FOR ONLINE
/// SYSTEM`, `# SAMPLING RATE` or `# DESIGN` line, a module banner, or a line that is not a
/// comment and starts like a coefficient line (at least 4 fields, the 2nd to 4th integers).
/// A text whose first non-blank character is `{` or `[` (JSON) has none.
fn looks_like_filter_file(text: &str) -> bool {
    if matches!(text.trim_start().chars().next(), Some('{' | '[')) {
        return false;
    }
    let lines: Vec<&str> = text.split('\n').collect();
    let integer = |f: &str| f.parse::<i64>().is_ok();
    lines.iter().enumerate().any(|(i, line)| {
        let f = fields(line);
        let marked = match f.as_slice() {
            ["#", "MODULES", ..] | ["#", "SAMPLING", "RATE", ..] | ["#", "DESIGN", ..] => true,
            ["#", "FILTERS", "FOR", "ONLINE", "SYSTEM", ..] => true,
            [_, b, c, d, ..] if !is_comment(line) => integer(b) && integer(c) && integer(d),
            _ => false,
        };
        marked
            || (Reader {
                lines: &lines,
                i: 0,
            })
            .banner_at(i)
            .is_some()
    })
}

/// Why `text` is not a filter file, for [`FotonError::NotAFilterFile`].
fn not_a_filter_file(text: &str) -> FotonError {
    // The first line the RCG would parse, else the first that is not blank.
    let lines = || text.split('\n').enumerate();
    let first = lines()
        .find(|(_, l)| !is_comment(l))
        .or_else(|| lines().find(|(_, l)| !l.trim().is_empty()));
    let reason = match first {
        None => "the file is empty".to_string(),
        Some((_, l)) if l.trim_start().starts_with(['{', '[']) => {
            "it starts with `{` or `[`: a JSON file (a design? `modalgen DESIGN.json` reads \
             designs)"
                .to_string()
        }
        Some((i, l)) => format!(
            "it has no `# MODULES` line, module banner or coefficient line (line {}: `{}`)",
            i + 1,
            excerpt(l)
        ),
    };
    FotonError::NotAFilterFile { reason }
}

/// Parse a foton filter file. Every element is kept so that [`super::write()`] gives the text
/// back byte for byte. Bytes read from disk go through [`decode`] first.
pub fn parse(text: &str) -> Result<FilterFile, FotonError> {
    parse_lines(text).map_err(|e| {
        if looks_like_filter_file(text) {
            e
        } else {
            not_a_filter_file(text)
        }
    })
}

/// The text is a filter file: it parses and has a `# MODULES` line, a module block or a
/// coefficient line. [`FotonError::NotAFilterFile`] otherwise.
pub fn parse_filter_file(text: &str) -> Result<FilterFile, FotonError> {
    let file = parse(text)?;
    if file.listed_modules().is_empty()
        && file.modules.is_empty()
        && file.sections().next().is_none()
    {
        return Err(not_a_filter_file(text));
    }
    Ok(file)
}

fn parse_lines(text: &str) -> Result<FilterFile, FotonError> {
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
        if let Some(column) = l.find('\0').filter(|_| !is_comment(l)) {
            return Err(line_error(i, LineProblem::Nul { column: column + 1 }));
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

    /// The section declared on the current line and its continuation lines (the comments
    /// between them kept); afterwards the reader is on the line after its last row.
    /// `previous_section` (declared on, nsos) explains a line that looks like a continuation
    /// line of the section before.
    fn section(&mut self, previous_section: Option<(usize, usize)>) -> Result<Section, FotonError> {
        let start = self.i;
        let line = self.lines[start];
        let d = declaration(start, line, previous_section)?;
        self.i += 1;
        let mut rows = vec![d.first];
        let mut row_layouts = Vec::new();
        while rows.len() < d.nsos {
            let comments_before = self.comments_before_row(&d, start, rows.len() - 1)?;
            let (sos, verbatim) = self.continuation_row(&d, start, rows.len() + 1)?;
            row_layouts.push(RowLayout {
                comments_before,
                verbatim,
            });
            rows.push(sos);
            self.i += 1;
        }
        let mut section = Section {
            module: d.module.to_string(),
            index: d.index,
            switching: d.switching,
            ramp: d.ramp,
            timeout: d.timeout,
            name: d.name.to_string(),
            gain: d.gain,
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

    /// The comment lines before the next continuation line of `d` (declared on line index
    /// `start`, `found` continuation lines read so far); the reader stops on that line. An
    /// error when the file or the module ends first.
    fn comments_before_row(
        &mut self,
        d: &Declaration,
        start: usize,
        found: usize,
    ) -> Result<Vec<String>, FotonError> {
        let mut comments = Vec::new();
        let reached = loop {
            match self.lines.get(self.i) {
                None => break "the end of the file",
                Some(_) if self.banner_at(self.i).is_some() => break "a module banner",
                Some(l) if is_comment(l) => {
                    comments.push(l.to_string());
                    self.i += 1;
                }
                Some(_) => return Ok(comments),
            }
        };
        Err(line_error(
            self.i.min(self.lines.len().saturating_sub(1)),
            LineProblem::MissingContinuation {
                module: d.module.to_string(),
                index: d.index,
                declared_on: start + 1,
                nsos: d.nsos,
                expected: d.nsos - 1,
                found,
                reached,
            },
        ))
    }

    /// SOS number `row` of `d` from the current line, a continuation line (a1 a2 b1 b2),
    /// and the line itself when our writer would print the row differently.
    fn continuation_row(
        &self,
        d: &Declaration,
        start: usize,
        row: usize,
    ) -> Result<(Sos, Option<String>), FotonError> {
        let at = self.i;
        let l = self.lines[at];
        let cf = fields(l);
        if cf.len() < 4 {
            return Err(line_error(
                at,
                LineProblem::ContinuationFieldCount {
                    module: d.module.to_string(),
                    index: d.index,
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
        let verbatim = (continuation_line(&sos) != l).then(|| l.to_string());
        Ok((sos, verbatim))
    }
}

/// A section's declaration line, field by field: module, index, switching type, SOS count,
/// ramp, timeout, name, gain and the first SOS.
struct Declaration<'a> {
    module: &'a str,
    index: u8,
    switching: u8,
    nsos: usize,
    ramp: u32,
    timeout: u32,
    name: &'a str,
    gain: f64,
    first: Sos,
}

/// The declaration `line` (line index `start`), each field checked as the RCG reads it; a
/// table of field checks in file order, kept as one function for that reason (each check's
/// error names the field). `previous_section` (declared on, nsos) adds a hint when a short
/// line looks like one continuation line too many.
fn declaration(
    start: usize,
    line: &str,
    previous_section: Option<(usize, usize)>,
) -> Result<Declaration<'_>, FotonError> {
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
    Ok(Declaration {
        module,
        index,
        switching,
        nsos,
        ramp,
        timeout,
        name,
        gain,
        first,
    })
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

    const HEADER: &[u8] = b"# FILTERS FOR ONLINE SYSTEM\n# MODULES M\n";
    const DECL: &[u8] = b"M 0 21 1 0 0 S 1.0 0.5 0 0 0\n";

    fn bytes(parts: &[&[u8]]) -> Vec<u8> {
        parts.concat()
    }

    #[test]
    fn valid_utf8_is_decoded_unchanged() {
        let b = bytes(&[HEADER, "# caf\u{e9} \u{2192} \u{1F600}\n".as_bytes(), DECL]);
        let d = decode(&b).expect("decode");
        assert_eq!(d.encoding, Encoding::Utf8);
        assert_eq!(d.text.as_bytes(), b.as_slice());
        assert_eq!(encode(&d.text, d.encoding).expect("encode"), b);
        assert_eq!(decode(b"").expect("empty").encoding, Encoding::Utf8);
    }

    #[test]
    fn latin1_bytes_in_comments_round_trip_byte_for_byte() {
        // A Latin-1 é in a comment, a stray 0xFF in a DESIGN line, 0x80 on a blank-looking
        // indented comment, and valid UTF-8 (é as C3 A9) in another comment.
        let b = bytes(&[
            HEADER,
            b"# op\xE9rateur: notch\n",
            b"# DESIGN   M 0 zpk([],[],1,\"n\")\xFF\n",
            b"  \t# \x80\n",
            "# d\u{e9}j\u{e0}\n".as_bytes(),
            DECL,
            b"\n",
        ]);
        let d = decode(&b).expect("decode");
        assert_eq!(d.encoding, Encoding::Latin1);
        assert!(d.text.contains("op\u{e9}rateur"));
        let file = parse(&d.text).expect("parse");
        assert_eq!(file.section("M", 0).expect("M 0").gain, 1.0);
        let written = crate::foton::write(&file);
        assert_eq!(encode(&written, d.encoding).expect("encode"), b);
        // Every byte value survives.
        let all: Vec<u8> = (0..=255u8).filter(|&c| c != b'\n').collect();
        let b = bytes(&[HEADER, b"#", &all, b"\n", DECL]);
        let d = decode(&b).expect("decode");
        assert_eq!(d.encoding, Encoding::Latin1);
        assert_eq!(encode(&d.text, d.encoding).expect("encode"), b);
    }

    #[test]
    fn invalid_utf8_outside_comments_names_the_line_and_byte() {
        let b = bytes(&[HEADER, b"# ok\n", b"M 0 21 1 0 0 S\xE9 1.0 0.5 0 0 0\n"]);
        assert_eq!(
            decode(&b),
            Err(FotonError::Line {
                line: 4,
                problem: LineProblem::InvalidUtf8 {
                    column: 15,
                    byte: 0xE9
                }
            })
        );
        let message = decode(&b).expect_err("error").to_string();
        assert!(message.starts_with("line 4: byte 15 "), "{message}");
        assert!(message.contains("0xE9"), "{message}");
        // A continuation line is not a comment either.
        let b = bytes(&[HEADER, b"M 0 21 2 0 0 S 1.0 0.5 0 0 0\n", b"  0 0 0 \xC3\n"]);
        assert!(matches!(
            decode(&b),
            Err(FotonError::Line {
                line: 4,
                problem: LineProblem::InvalidUtf8 { column: 9, .. }
            })
        ));
        // Latin-1 is only exact when the other lines are ASCII.
        let b = bytes(&[
            HEADER,
            b"# \xE9\n",
            "M 0 21 1 0 0 \u{e9} 1 0 0 0 0\n".as_bytes(),
        ]);
        assert_eq!(
            decode(&b),
            Err(FotonError::Line {
                line: 4,
                problem: LineProblem::NonAsciiInLatin1 {
                    column: 14,
                    byte: 0xC3,
                    comment_line: 3
                }
            })
        );
        // A byte-order mark makes line 1 a coefficient line to the RCG.
        let b = bytes(&[b"\xEF\xBB\xBF", HEADER, DECL]);
        assert_eq!(
            decode(&b),
            Err(FotonError::Line {
                line: 1,
                problem: LineProblem::ByteOrderMark
            })
        );
        // Binary data is not a filter file.
        let b: Vec<u8> = (0..2000u32).map(|i| (i * 7919 % 251) as u8).collect();
        assert!(matches!(decode(&b), Err(FotonError::NotAFilterFile { .. })));
        let big = vec![b'#'; MAX_FILE_BYTES + 1];
        assert!(matches!(
            decode(&big),
            Err(FotonError::NotAFilterFile { .. })
        ));
    }

    #[test]
    fn latin1_encoding_refuses_characters_above_u_ff() {
        assert_eq!(
            encode("# ok\n# \u{e9}\u{2192}\n", Encoding::Latin1),
            Err(FotonError::Line {
                line: 2,
                problem: LineProblem::NotLatin1 {
                    column: 4,
                    ch: '\u{2192}'
                }
            })
        );
        assert_eq!(
            encode("# \u{e9}\n", Encoding::Latin1).expect("latin-1"),
            b"# \xE9\n"
        );
    }

    #[test]
    fn nul_bytes_outside_comments_are_errors_and_never_printed_raw() {
        let text = "# FILTERS FOR ONLINE SYSTEM\n# a \0 comment\nM 0 21 1 0 0 S\0x 1.0 0.5 0 0 0\n";
        let e = parse(text).expect_err("NUL");
        assert_eq!(
            e,
            FotonError::Line {
                line: 3,
                problem: LineProblem::Nul { column: 15 }
            }
        );
        assert!(!e.to_string().contains('\0'));
        assert!(parse("# a \0 comment\n").is_ok());
    }

    #[test]
    fn texts_that_are_not_filter_files_say_so() {
        for (text, says) in [
            (
                "{\n  \"schema\": \"modalgen/design/v1\",\n  \"name\": \"x\"\n}\n",
                "JSON",
            ),
            (
                "# Title\n\nSome prose here, with words.\n",
                "line 3: `Some prose here, with words.`",
            ),
        ] {
            match parse(text) {
                Err(e @ FotonError::NotAFilterFile { .. }) => {
                    let m = e.to_string();
                    assert!(m.starts_with("not a foton filter file: "), "{m}");
                    assert!(m.contains(says), "{m}");
                }
                other => panic!("{other:?}"),
            }
        }
        // A minified design: one line longer than the RCG's limit, still not a filter file.
        let long = format!("{{\"name\": \"{}\"}}", "x".repeat(2000));
        let m = parse(&long).expect_err("long").to_string();
        assert!(m.starts_with("not a foton filter file"), "{m}");
        assert!(m.len() < 400, "{m}");
        // Texts that parse but hold nothing of a filter file.
        for text in ["", "\n\n", "# just a comment\n"] {
            assert!(parse(text).is_ok());
            assert!(matches!(
                parse_filter_file(text),
                Err(FotonError::NotAFilterFile { .. })
            ));
        }
        // A broken filter file keeps its line error.
        let text = "# MODULES M\nM 0 21 1 0 0 S 1.0 0.5 0 0\n";
        assert!(matches!(parse(text), Err(FotonError::Line { line: 2, .. })));
        let text = "M 0 21 1 0 0 S 1.0 0.5 0 0\n";
        assert!(matches!(parse(text), Err(FotonError::Line { line: 1, .. })));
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
