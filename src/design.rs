//! The design file (schema v1, docs/design-file.md): serde types, validation, typed
//! `Design`.
//!
//! Validation happens once, here, at the door: [`parse`] and [`load`] turn
//! the JSON text into a [`Design`] whose numbers are finite and in range, whose names are
//! identifiers and whose references (coordinates, target, sensors, actuators) are resolved to
//! indices. Later stages trust it and never re-check.
//!
//! Every failure is a [`DesignError`] value naming the file, the JSON path of the offending
//! field, what is allowed and what was found, e.g.
//! `designs/x.json: control.modes[1].pole_q: must be > 0, found -0.3`; a JSON syntax error
//! names the line and column instead, e.g. `designs/x.json:3:17: invalid JSON: expected value`.
//! No input makes these functions panic.
//!
//! Code map: `raw` holds the serde types that mirror the file (unknown fields are errors);
//! `validate` turns them into the typed structs below.

use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

use nalgebra::{DMatrix, DVector};
use serde_path_to_error::Segment;
use sha2::{Digest, Sha256};

use crate::zpk::SZpk;

pub use families::DesignFile;
pub use robustness::{
    DEFAULT_MAX_EXTRA_DELAY_SAMPLES, MAX_EXTRA_DELAY_SAMPLES, Parameter, RobustnessSpec, Z95,
    default_trials, minimum_trials,
};

pub mod bank_names;
mod families;
mod raw;
mod robustness;
#[cfg(test)]
mod tests;
mod validate;

/// Parse and validate a design given as text. `source` names the text in error messages
/// (normally the file path). A UTF-8 byte-order mark (U+FEFF) at the start is accepted and
/// ignored, as editors on some systems write one; `Design::sha256` is the hash of the UTF-8
/// bytes of `text` without it, so a design saved with and without a BOM has the same hash
/// and generates the same outputs.
pub fn parse(text: &str, source: &str) -> Result<Design, DesignError> {
    let text = strip_bom(text);
    if let Some(families) = several_families(text) {
        return Err(DesignError::value(
            source,
            "plant.pendulum.dofs",
            format!(
                "this design file is of several families ({families}), and this reads one \
                 family's design: on the command line pick one with --family <family>"
            ),
        ));
    }
    let raw = deserialize(text, source)?;
    validate::validate(raw, source, sha256_hex(text.as_bytes()))
}

/// Parse and validate a design file of one family or of several (docs/design-file.md,
/// "Several families"): `plant.pendulum.dofs` a list, or a `families` object, makes it one of
/// several, validated per family ([`DesignFile`]); any other text is read by [`parse`].
pub fn parse_file(text: &str, source: &str) -> Result<DesignFile, DesignError> {
    let text = strip_bom(text);
    if several_families(text).is_none() {
        return parse(text, source).map(DesignFile::one);
    }
    let raw = deserialize::<raw::RawSeveral>(text, source).map_err(|mut e| {
        // A one-family field at the top of a file of several: say where it goes.
        if e.kind == DesignErrorKind::Schema && families::FAMILY_FIELDS.contains(&e.path.as_str()) {
            e.message = format!(
                "{}; in a design of several families this field belongs in each family's \
                 entry, families.<family>.{}",
                e.message, e.path
            );
        }
        e
    })?;
    families::validate(raw, source, sha256_hex(text.as_bytes()))
}

/// [`parse_file`] of the file at `path` (read as [`load`] reads it).
pub fn load_file(path: &Path) -> Result<DesignFile, DesignError> {
    let file = path.display().to_string();
    let bytes = read_capped(path, &file)?;
    let text = std::str::from_utf8(&bytes).map_err(|e| encoding_error(&file, &bytes, &e))?;
    parse_file(text, &file)
}

/// One family of the design file at `path`: the file's design when it has one family and
/// `family` is `None` or names it; the family `family` of a file of several. An error
/// names the families there are when `family` is missing or not among them.
pub fn load_family(path: &Path, family: Option<&str>) -> Result<Design, DesignError> {
    let file = load_file(path)?;
    let listed = || {
        file.designs
            .iter()
            .filter_map(|d| d.dofs().map(Dofs::as_str))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let source = path.display().to_string();
    match family {
        None if !file.several => file.designs.into_iter().next().ok_or_else(|| {
            DesignError::value(&source, "", "the design file holds no design".to_string())
        }),
        None => Err(DesignError::value(
            &source,
            "plant.pendulum.dofs",
            format!(
                "this design file is of several families ({}): pick one with --family <family>",
                listed()
            ),
        )),
        Some(f) => {
            let message = format!(
                "--family {}: the design file has no such family; its families are {}",
                crate::limits::quote(f),
                listed()
            );
            file.designs
                .into_iter()
                .find(|d| d.dofs().is_some_and(|d| d.as_str() == f))
                .ok_or_else(|| DesignError::value(&source, "plant.pendulum.dofs", message))
        }
    }
}

/// [`load_family`], also returning the file's text without a leading byte-order mark (as
/// [`load_with_text`] does).
pub fn load_family_with_text(
    path: &Path,
    family: Option<&str>,
) -> Result<(Design, String), DesignError> {
    let design = load_family(path, family)?;
    let file = path.display().to_string();
    let bytes = read_capped(path, &file)?;
    let text = std::str::from_utf8(&bytes).map_err(|e| encoding_error(&file, &bytes, &e))?;
    Ok((design, strip_bom(text).to_string()))
}

/// The family `dofs` of the design file of several families in `text` (for tools that
/// rewrite one family's fields and read the file again).
pub fn parse_family(text: &str, source: &str, dofs: Dofs) -> Result<Design, DesignError> {
    parse_file(text, source)?
        .designs
        .into_iter()
        .find(|d| d.dofs() == Some(dofs))
        .ok_or_else(|| {
            DesignError::value(
                source,
                "families",
                format!("has no entry {}", dofs.as_str()),
            )
        })
}

/// The families of a design file of several (`plant.pendulum.dofs` a list, or a
/// `families` object), as written, joined by ", "; `None` for a one-family design or text
/// that is not a JSON object (its own parse then reports what is wrong).
fn several_families(text: &str) -> Option<String> {
    let value: serde_json::Value = serde_json::from_str(text).ok()?;
    let dofs = value.pointer("/plant/pendulum/dofs");
    let listed = dofs.and_then(|d| d.as_array()).map(|a| {
        a.iter()
            .map(|v| {
                v.as_str()
                    .map(str::to_string)
                    .unwrap_or_else(|| v.to_string())
            })
            .collect::<Vec<_>>()
            .join(", ")
    });
    match (listed, value.get("families")) {
        (Some(l), _) => Some(l),
        (None, Some(f)) => Some(
            f.as_object()
                .map(|o| o.keys().cloned().collect::<Vec<_>>().join(", "))
                .unwrap_or_default(),
        ),
        (None, None) => None,
    }
}

/// `text` without a leading UTF-8 byte-order mark.
fn strip_bom(text: &str) -> &str {
    text.strip_prefix('\u{feff}').unwrap_or(text)
}

/// Read, parse and validate a design file. `Design::sha256` is the hash of the file's bytes
/// exactly as read (less a leading byte-order mark, see [`parse`]); errors name the file as
/// `path.display()` shows it. At most [`crate::limits::MAX_DESIGN_BYTES`] + 1 bytes are read:
/// a larger file is refused before parsing. Any readable file is accepted, not only regular
/// files (`modalgen <(…)` and `/dev/stdin` work): the size cap bounds what a device or a pipe
/// can make modalgen read.
pub fn load(path: &Path) -> Result<Design, DesignError> {
    load_with_text(path).map(|(design, _)| design)
}

/// [`load`], also returning the file's text without a leading byte-order mark (for tools that
/// rewrite the file, such as `modalgen tune`, which changes only some fields and keeps the
/// rest as written).
pub fn load_with_text(path: &Path) -> Result<(Design, String), DesignError> {
    let file = path.display().to_string();
    let bytes = read_capped(path, &file)?;
    let text = std::str::from_utf8(&bytes).map_err(|e| encoding_error(&file, &bytes, &e))?;
    let text = strip_bom(text);
    Ok((parse(text, &file)?, text.to_string()))
}

/// How the outputs name the design file, whatever path was typed: relative to the root of
/// the repository that holds it (the nearest directory above it with a `.git`), else its
/// file name. Outputs then do not depend on the working directory or on where a checkout
/// lives (`/abs/repo/designs/x.json`, `../designs/x.json` from `generated/`, and
/// `designs/x.json` all give `designs/x.json`).
pub fn provenance_path(path: &Path) -> String {
    let real = std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf());
    let file_name = || {
        real.file_name()
            .map(|f| f.to_string_lossy().into_owned())
            .unwrap_or_else(|| path.to_string_lossy().into_owned())
    };
    for root in real.ancestors().skip(1) {
        if root.join(".git").exists() {
            return match real.strip_prefix(root) {
                Ok(rel) => rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect::<Vec<_>>()
                    .join("/"),
                Err(_) => file_name(),
            };
        }
    }
    file_name()
}

/// The file's bytes, at most [`crate::limits::MAX_DESIGN_BYTES`]; an I/O error for a file
/// (shown as `file`) that cannot be read or is larger.
fn read_capped(path: &Path, file: &str) -> Result<Vec<u8>, DesignError> {
    use crate::limits::MAX_DESIGN_BYTES;
    use std::io::Read;
    let io_error = |message: String| DesignError {
        file: file.to_string(),
        kind: DesignErrorKind::Io,
        path: String::new(),
        message,
        line: None,
        column: None,
    };
    let too_large = |found: String| {
        io_error(format!(
            "a design file must be at most {MAX_DESIGN_BYTES} bytes (4 MiB; the largest shipped \
             design is 6 KB), found {found}: is this the right file?"
        ))
    };
    let cannot = |e: std::io::Error| io_error(format!("cannot read the design file: {e}"));
    let file = std::fs::File::open(path).map_err(cannot)?;
    // A regular file's size is known without reading it.
    if let Ok(meta) = file.metadata()
        && meta.is_file()
        && meta.len() > MAX_DESIGN_BYTES
    {
        return Err(too_large(format!("{} bytes", meta.len())));
    }
    let mut bytes = Vec::new();
    file.take(MAX_DESIGN_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(cannot)?;
    if bytes.len() as u64 > MAX_DESIGN_BYTES {
        return Err(too_large(format!(
            "more (reading stopped after {} bytes)",
            bytes.len()
        )));
    }
    Ok(bytes)
}

/// What kind of problem a [`DesignError`] reports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DesignErrorKind {
    /// The file could not be read; `message` carries the operating-system error.
    Io,
    /// The file is not UTF-8; `line`/`column` locate the first bad byte.
    Encoding,
    /// The text is not JSON (or has trailing characters, or a number that overflows f64);
    /// `line`/`column` come from serde_json.
    Syntax,
    /// JSON, but not schema v1: an unknown, missing or duplicated field, or a wrong type.
    Schema,
    /// Schema v1, but a value is out of range, a length does not match or a name does not
    /// resolve.
    Value,
}

/// A design file that cannot be used, as a value (never a panic).
///
/// Display:
/// * `Syntax`: `<file>:<line>:<column>: invalid JSON: <message>`;
/// * `Encoding`: `<file>:<line>:<column>: invalid UTF-8: <message>`;
/// * `Schema`, `Value`: `<file>: <path>: <message>` (`path` is `(top level)` when empty);
/// * `Io`: `<file>: <message>`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("{}", Rendered(self))]
pub struct DesignError {
    /// The file name as given to [`load`] (`path.display()`) or the `source` of [`parse`].
    pub file: String,
    pub kind: DesignErrorKind,
    /// JSON path of the offending field, e.g. `control.modes[1].pole_q`, `noise.sensors.M1_X`;
    /// empty for the document itself and for I/O and encoding errors.
    pub path: String,
    /// What is allowed and what was found, e.g. `must be > 0, found -0.3`.
    pub message: String,
    /// 1-based line, when known (always for `Syntax` and `Encoding`; serde errors of kind
    /// `Schema` carry it too).
    pub line: Option<usize>,
    /// 1-based column in bytes, when known (as `line`).
    pub column: Option<usize>,
}

struct Rendered<'a>(&'a DesignError);

impl fmt::Display for Rendered<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let e = self.0;
        let what = match e.kind {
            DesignErrorKind::Syntax => Some("invalid JSON"),
            DesignErrorKind::Encoding => Some("invalid UTF-8"),
            _ => None,
        };
        match (e.kind, what, e.line, e.column) {
            (DesignErrorKind::Io, _, _, _) => write!(f, "{}: {}", e.file, e.message),
            (_, Some(what), Some(line), Some(column)) => {
                write!(f, "{}:{line}:{column}: {what}: {}", e.file, e.message)
            }
            (_, Some(what), _, _) => write!(f, "{}: {what}: {}", e.file, e.message),
            (_, None, _, _) => {
                let path = if e.path.is_empty() {
                    "(top level)"
                } else {
                    e.path.as_str()
                };
                write!(f, "{}: {path}: {}", e.file, e.message)
            }
        }
    }
}

impl DesignError {
    /// A `Value` error (no line/column: validation works on the parsed values).
    pub(crate) fn value(file: &str, path: impl Into<String>, message: impl Into<String>) -> Self {
        DesignError {
            file: file.to_string(),
            kind: DesignErrorKind::Value,
            path: path.into(),
            message: message.into(),
            line: None,
            column: None,
        }
    }
}

/// Lower-case hex SHA-256.
fn sha256_hex(bytes: &[u8]) -> String {
    Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// JSON text → raw serde types, with the JSON path of any failure.
fn deserialize<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, DesignError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let raw: T = serde_path_to_error::deserialize(&mut de)
        .map_err(|e| serde_error(text, file, path_string(e.path()), e.inner()))?;
    de.end()
        .map_err(|e| serde_error(text, file, String::new(), &e))?;
    Ok(raw)
}

/// Format a serde path as `control.modes[1].pole_q` (empty for the document itself).
fn path_string(path: &serde_path_to_error::Path) -> String {
    let mut out = String::new();
    for segment in path.iter() {
        match segment {
            Segment::Seq { index } => out.push_str(&format!("[{index}]")),
            Segment::Map { key } | Segment::Enum { variant: key } => {
                if !out.is_empty() {
                    out.push('.');
                }
                // A key is the user's text (an unknown field, a noise table's sensor).
                out.push_str(&crate::limits::echo(key));
            }
            Segment::Unknown => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push('?');
            }
        }
    }
    out
}

fn join(path: &str, field: &str) -> String {
    if path.is_empty() {
        field.to_string()
    } else {
        format!("{path}.{field}")
    }
}

/// A serde_json error → `DesignError`: syntax errors keep line/column, data errors get a
/// path that points at the field and a message in the schema's words.
fn serde_error(text: &str, file: &str, path: String, e: &serde_json::Error) -> DesignError {
    let full = e.to_string();
    let location = format!(" at line {} column {}", e.line(), e.column());
    let bare = full.strip_suffix(&location).unwrap_or(&full);
    let (line, column) = if e.line() == 0 {
        (None, None)
    } else {
        (Some(e.line()), Some(e.column()))
    };
    let at = if path.is_empty() {
        String::new()
    } else {
        format!(" at {path}")
    };
    match e.classify() {
        serde_json::error::Category::Data => {
            let (path, message) = schema_message(path, bare);
            DesignError {
                file: file.to_string(),
                kind: DesignErrorKind::Schema,
                path,
                message,
                line,
                column,
            }
        }
        _ => {
            let message = if bare == "number out of range" {
                format!(
                    "number out of range{at}: every number must be a finite 64-bit float \
                     (magnitude below 1.8e308)"
                )
            } else if (bare == "expected value" || bare == "invalid number")
                && non_finite_literal_at(text, e.line(), e.column())
            {
                format!("NaN or Infinity{at}: not a JSON number; every number must be finite")
            } else {
                bare.to_string()
            };
            DesignError {
                file: file.to_string(),
                kind: DesignErrorKind::Syntax,
                path,
                message,
                line,
                column,
            }
        }
    }
}

/// Whether a `NaN`/`Infinity` literal starts at (or just before) the 1-based byte column.
fn non_finite_literal_at(text: &str, line: usize, column: usize) -> bool {
    let Some(line_text) = text.split('\n').nth(line.saturating_sub(1)) else {
        return false;
    };
    let bytes = line_text.as_bytes();
    (column.saturating_sub(2)..column).any(|start| {
        let rest = bytes.get(start..).unwrap_or_default();
        ["NaN", "-NaN", "nan", "Infinity", "-Infinity", "inf", "-inf"]
            .iter()
            .any(|lit| rest.starts_with(lit.as_bytes()))
    })
}

/// Rewrite serde's data-error text in the schema's words; missing and duplicated fields get
/// the field appended to the path.
fn schema_message(path: String, bare: &str) -> (String, String) {
    let field = |prefix: &str| {
        bare.strip_prefix(prefix)
            .and_then(|rest| rest.strip_suffix('`'))
            .filter(|f| !f.contains('`'))
            .map(str::to_string)
    };
    if let Some(f) = field("missing field `") {
        return (join(&path, &f), "required field is missing".to_string());
    }
    if let Some(f) = field("duplicate field `") {
        return (join(&path, &f), "field is given more than once".to_string());
    }
    let mut message = echo_serde_text(bare);
    for (from, to) in [
        ("expected f64", "expected a number"),
        ("expected u64", "expected a non-negative integer"),
        ("expected a sequence", "expected an array"),
        ("invalid type: sequence", "invalid type: array"),
        ("invalid type: map", "invalid type: object"),
        ("invalid type: unit value", "invalid type: null"),
    ] {
        message = message.replace(from, to);
    }
    (path, message)
}

/// serde's data-error text with the user's text in it (an unknown field or variant, a string
/// where a number belongs) as `limits::echo` shows it: capped and with control characters
/// escaped. The rest of the message (what the schema expects) is kept whole.
fn echo_serde_text(bare: &str) -> String {
    use crate::limits::{echo, escape};
    for prefix in ["unknown field `", "unknown variant `"] {
        if let Some(rest) = bare.strip_prefix(prefix) {
            // The schema's part never contains these separators; the user's text may.
            let split = ["`, expected ", "`, there are no "]
                .iter()
                .filter_map(|sep| rest.rfind(sep))
                .max();
            if let Some(i) = split {
                return format!("{prefix}{}{}", echo(&rest[..i]), escape(&rest[i..]));
            }
        }
    }
    // serde shows a string value Debug-quoted: `invalid type: string "…", expected …`.
    for prefix in ["invalid type: string \"", "invalid value: string \""] {
        if let Some(rest) = bare.strip_prefix(prefix)
            && let Some(i) = rest.rfind("\", expected ")
        {
            return format!("{prefix}{}{}", echo(&rest[..i]), escape(&rest[i..]));
        }
    }
    escape(bare)
}

/// A UTF-8 decoding failure, located by line and 1-based byte column.
fn encoding_error(file: &str, bytes: &[u8], e: &std::str::Utf8Error) -> DesignError {
    let offset = e.valid_up_to();
    let before = &bytes[..offset];
    let line = 1 + before.iter().filter(|&&b| b == b'\n').count();
    let line_start = before
        .iter()
        .rposition(|&b| b == b'\n')
        .map_or(0, |p| p + 1);
    let message = match (e.error_len(), bytes.get(offset)) {
        (Some(_), Some(b)) => {
            format!("byte 0x{b:02X} is not part of a UTF-8 character; design files must be UTF-8")
        }
        _ => "the file ends inside a UTF-8 character; design files must be UTF-8".to_string(),
    };
    DesignError {
        file: file.to_string(),
        kind: DesignErrorKind::Encoding,
        path: String::new(),
        message,
        line: Some(line),
        column: Some(offset - line_start + 1),
    }
}

/// A validated design: every number finite and in range, every name a valid identifier,
/// every reference (sensor/actuator coordinate, target, classic sensor/actuator, noise
/// sensor) resolved, every vector of the right length. Later stages trust it.
#[derive(Clone, Debug)]
pub struct Design {
    /// `name`: identifier `[A-Za-z][A-Za-z0-9_]*`; also the C prefix and Rust module name.
    pub name: String,
    /// `description`: free text, optional.
    pub description: Option<String>,
    /// Lower-case hex SHA-256 of the design file's bytes exactly as read.
    pub sha256: String,
    /// `sample_rate_hz`: front-end sample rate fs (Hz), > 0.
    pub sample_rate_hz: f64,
    /// `plant.modal_damping_ratio` ζ, 0 ≤ ζ < 1.
    pub modal_damping_ratio: f64,
    pub plant: PlantSpec,
    /// Plant coordinate names in state order (pendulum: `M1.x, M1.pitch, M2.x, …` for
    /// `x_pitch`, `M1.x, M2.x, …` for `x`; matrices: as given).
    pub coordinates: Vec<String>,
    /// At least one; names unique identifiers; each reads one coordinate (inertially).
    pub sensors: Vec<Channel>,
    /// At least one; names unique identifiers; each drives one coordinate (N or N·m).
    pub actuators: Vec<Channel>,
    /// Index into `coordinates` of the target coordinate.
    pub target: usize,
    pub control: ControlSpec,
    pub estimator: EstimatorSpec,
    /// `noise`, optional.
    pub noise: Option<NoiseSpec>,
    /// `classic`, empty when omitted.
    pub classic: Vec<ClassicSpec>,
    /// `output`, with its defaults applied when omitted.
    pub output: OutputSpec,
    /// `tune`, optional: the problem `modalgen tune` solves (defaults applied when given).
    pub tune: Option<TuneSpec>,
    /// `robustness`, with its defaults applied when omitted: the Monte-Carlo gate of every
    /// generation.
    pub robustness: RobustnessSpec,
    /// For a family of a design file of several ([`DesignFile`]): the path of its entry in
    /// the file, `families.<family>`, where its loops' fields are; `None` for a one-family
    /// design.
    pub family_entry: Option<String>,
}

impl Design {
    /// The pendulum's family of coordinates (`None` for a plant given as matrices).
    pub fn dofs(&self) -> Option<Dofs> {
        self.plant.pendulum().map(|p| p.dofs)
    }
}

/// `plant`: exactly one of `pendulum` and `matrices`.
#[derive(Clone, Debug)]
pub enum PlantSpec {
    Pendulum(PendulumSpec),
    Matrices(MatrixSpec),
}

impl PlantSpec {
    /// The pendulum (`None` for a plant given as matrices).
    pub fn pendulum(&self) -> Option<&PendulumSpec> {
        match self {
            PlantSpec::Pendulum(p) => Some(p),
            PlantSpec::Matrices(_) => None,
        }
    }
}

/// `plant.pendulum.dofs`: the family of coordinates the pendulum is modelled in
/// (docs/pendulum-model.md). A symmetric suspension decouples into four families at linear
/// order; a design models one of them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dofs {
    /// Longitudinal only, point masses: coordinates `<stage>.x`.
    X,
    /// Longitudinal and pitch: coordinates `<stage>.x, <stage>.pitch` per stage.
    XPitch,
    /// Transverse and roll: coordinates `<stage>.y, <stage>.roll` per stage.
    YRoll,
    /// Yaw (torsion about the vertical): coordinate `<stage>.yaw` per stage.
    Yaw,
    /// Vertical (bounce): coordinate `<stage>.z` per stage.
    Z,
}

impl Dofs {
    /// Every family, in the order of docs/pendulum-model.md.
    pub const ALL: [Dofs; 5] = [Dofs::X, Dofs::XPitch, Dofs::YRoll, Dofs::Yaw, Dofs::Z];

    /// The value in the design file (`"x_pitch"`, …).
    pub fn as_str(self) -> &'static str {
        match self {
            Dofs::X => "x",
            Dofs::XPitch => "x_pitch",
            Dofs::YRoll => "y_roll",
            Dofs::Yaw => "yaw",
            Dofs::Z => "z",
        }
    }

    /// The coordinate kinds of one stage, in state order (`<stage>.<kind>`).
    pub fn kinds(self) -> &'static [&'static str] {
        match self {
            Dofs::X => &["x"],
            Dofs::XPitch => &["x", "pitch"],
            Dofs::YRoll => &["y", "roll"],
            Dofs::Yaw => &["yaw"],
            Dofs::Z => &["z"],
        }
    }

    /// Whether the pendulum coordinate `<stage>.<kind>` is a rotation (pitch, roll, yaw:
    /// rad, driven in N·m) rather than a translation (x, y, z: m, driven in N).
    pub fn is_rotation(coordinate: &str) -> bool {
        coordinate
            .rsplit_once('.')
            .is_some_and(|(_, kind)| matches!(kind, "pitch" | "roll" | "yaw"))
    }

    /// The family a coordinate kind belongs to (the first one listing it).
    pub fn of_kind(kind: &str) -> Option<Dofs> {
        Dofs::ALL.into_iter().find(|d| d.kinds().contains(&kind))
    }
}

/// `plant.pendulum` (docs/pendulum-model.md).
#[derive(Clone, Debug)]
pub struct PendulumSpec {
    pub dofs: Dofs,
    /// g (m/s²), > 0.
    pub gravity_m_s2: f64,
    /// d_s (m): depth of the top break-off below the suspension-point pitch axis (negative =
    /// above), any finite value. Required for `x_pitch`; 0 when omitted for `x`.
    pub suspension_break_off_m: f64,
    /// Top to bottom, at least one; names unique identifiers.
    pub stages: Vec<StageSpec>,
}

/// One pendulum stage (docs/pendulum-model.md#3-parameters).
///
/// For `dofs = "x"` only `name`, `mass_kg` and `wire_length_m` are required; the pitch-only
/// fields (inertia, break-offs, separation, wire count, radius, modulus) are checked by the
/// same rules when given and are 0 when omitted. For `x_pitch` every field is required except
/// the last stage's `break_off_below_m`.
#[derive(Clone, Debug)]
pub struct StageSpec {
    /// Identifier `[A-Za-z][A-Za-z0-9_]*`; coordinates are `<name>.x` and `<name>.pitch`.
    pub name: String,
    /// m_i (kg), > 0.
    pub mass_kg: f64,
    /// I_i (kg·m²) about the c.o.m. (y axis), > 0.
    pub pitch_inertia_kg_m2: f64,
    /// l_i (m): length of the wires above this mass, > 0.
    pub wire_length_m: f64,
    /// dt_i (m): height of the upper break-off above the c.o.m.; any finite value (negative
    /// destabilises pitch).
    pub break_off_above_m: f64,
    /// db_i (m): depth of the lower break-off below the c.o.m.; any finite value. 0 for the
    /// last stage when omitted (nothing hangs below it).
    pub break_off_below_m: f64,
    /// s_i (m): half-separation in x of a front/back wire pair, >= 0 (0 = one wire plane).
    pub wire_half_separation_m: f64,
    /// n_w: number of wires in the stage, >= 1 (0 only when omitted for `x`).
    pub wire_count: u32,
    /// r (m): wire radius, > 0.
    pub wire_radius_m: f64,
    /// E (Pa): wire Young's modulus, > 0.
    pub wire_youngs_modulus_pa: f64,
    /// c: cosine of the wire angle to the vertical in the transverse plane, in (0, 1];
    /// 1 = vertical; a missing value reads as 1 (or as the value the transverse
    /// half-separations imply, when both are given: [`StageSpec::splay`]).
    pub wire_splay_cosine: f64,
    /// I_roll (kg·m²) about the x axis through the c.o.m., > 0; required for `y_roll`, 0 when
    /// omitted otherwise.
    pub roll_inertia_kg_m2: f64,
    /// I_yaw (kg·m²) about the vertical through the c.o.m., > 0; required for `yaw`, 0 when
    /// omitted otherwise.
    pub yaw_inertia_kg_m2: f64,
    /// u_t (m): half the y-distance between the left and right wires of this stage at their
    /// upper end (on the body above, or the suspension point), >= 0; required for `y_roll`
    /// and `yaw`.
    pub wire_half_separation_y_top_m: Option<f64>,
    /// u_b (m): the same at the wires' lower end (on this stage's body), >= 0; required for
    /// `y_roll` and `yaw`.
    pub wire_half_separation_y_bottom_m: Option<f64>,
    /// f_b (Hz): the uncoupled vertical frequency of the cantilever blade springs at the top
    /// of this stage's wires, `k_b = (W_i/g)(2π f_b)²` (docs/pendulum-model.md, vertical);
    /// `None`: no blade (the wires hang from a rigid clamp). Used by `z` only.
    pub blade_frequency_hz: Option<f64>,
    /// ν: the wires' Poisson ratio, in [0, 0.5); the shear modulus `G = E/(2(1 + ν))` sets
    /// the wires' own torsion stiffness (`yaw`). 0.3 when omitted.
    pub wire_poisson_ratio: f64,
}

impl StageSpec {
    /// `(c, σ)`: cosine and signed sine of the wires' angle to the vertical in the
    /// transverse plane. With both transverse half-separations given,
    /// `σ = (u_t − u_b)/l` (positive: the wires lean outwards going up) and `c = √(1 − σ²)`;
    /// otherwise `c = wire_splay_cosine` and `σ = +√(1 − c²)`.
    pub fn splay(&self) -> (f64, f64) {
        match (
            self.wire_half_separation_y_top_m,
            self.wire_half_separation_y_bottom_m,
        ) {
            (Some(top), Some(bottom)) => {
                let sigma = (top - bottom) / self.wire_length_m;
                ((1.0 - sigma * sigma).max(0.0).sqrt(), sigma)
            }
            _ => {
                let c = self.wire_splay_cosine;
                (c, (1.0 - c * c).max(0.0).sqrt())
            }
        }
    }
}

/// `plant.matrices`: M (symmetric positive definite), K (symmetric), ground input vector,
/// all n×n / n for the n coordinates, entries in SI units of the coordinates (kg, kg·m²,
/// N/m, N·m/rad). Symmetry is checked to 1e-12 of the largest |entry| and then made exact,
/// (A + Aᵀ)/2.
#[derive(Clone, Debug)]
pub struct MatrixSpec {
    /// M, symmetric positive definite (Cholesky succeeds).
    pub mass: DMatrix<f64>,
    /// K, symmetric.
    pub stiffness: DMatrix<f64>,
    /// Generalised force per unit suspension-point displacement.
    pub ground_input: DVector<f64>,
}

/// A sensor or actuator: its name and the index of its plant coordinate.
#[derive(Clone, Debug)]
pub struct Channel {
    /// Identifier `[A-Za-z][A-Za-z0-9_]*`, unique within its list (a sensor and an actuator
    /// may share a name).
    pub name: String,
    /// Index into `Design::coordinates`.
    pub coordinate: usize,
}

/// `control.force_map`: `"transpose"` (default) or `"pseudo_inverse"`; drives `u = −T f`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ForceMap {
    /// `T = B_mᵀ` (default).
    Transpose,
    /// `T = pinv(B_m)`.
    PseudoInverse,
}

/// `control`: the modal controllers `C_i(s) = g_i s / (s²/ω_p² + s/(Q_p ω_p) + 1)`,
/// `ω_p = ρ_i ω_i` (docs/conventions.md#modal-controller-and-drive-matrix).
#[derive(Clone, Debug)]
pub struct ControlSpec {
    pub force_map: ForceMap,
    /// One per mode, ascending frequency; `modes.len() == coordinates.len()`.
    pub modes: Vec<ModeControl>,
}

impl ControlSpec {
    /// Per mode, whether it is exempted from the settling requirement
    /// (`control.modes[i].settling_exempt`).
    pub fn settling_exempt(&self) -> Vec<bool> {
        self.modes
            .iter()
            .map(|m| m.settling_exempt.is_some())
            .collect()
    }
}

/// `control.modes[i]`.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeControl {
    /// g_i (finite, may be 0 to leave a mode uncontrolled; never negative).
    pub gain: f64,
    /// ρ_i > 0, default 2.
    pub pole_ratio: f64,
    /// Q_p > 0, default exactly 1/√2.
    pub pole_q: f64,
    /// `extra`: shaping multiplied into C_i(s), e.g. a notch at a mode the model leaves out.
    pub extra: Option<Shaping>,
    /// `settling_exempt`: why this mode (gain 0) is left out of the settling requirement;
    /// its settling time is still computed and reported.
    pub settling_exempt: Option<String>,
}

/// A foton design string multiplied into a filter (`control.modes[i].extra`): its text, as
/// written into the DESIGN line, and its factors as parsed (s-plane, rad/s), each stable
/// and proper, in the order written.
#[derive(Clone, Debug, PartialEq)]
pub struct Shaping {
    pub design: String,
    pub factors: Vec<SZpk>,
}

/// `estimator`: continuous-time LQ weights (docs/method.md#the-estimator-weights: `Q1c`,
/// `Q2c = R1 · diag(r)`).
#[derive(Clone, Debug)]
pub struct EstimatorSpec {
    /// One per mode (a single number in the file is repeated), each > 0; default 1.
    pub state_weights: Vec<f64>,
    /// R1 > 0.
    pub measurement_weight: f64,
    /// One per sensor, each > 0; default all ones.
    pub measurement_ratios: Vec<f64>,
}

impl EstimatorSpec {
    /// R2, the one number the (R1, R2) sweep and `tune` move: the second sensor's measurement
    /// ratio (`measurement_ratios[1]`; 1 with a single sensor).
    pub fn r2(&self) -> f64 {
        self.measurement_ratios.get(1).copied().unwrap_or(1.0)
    }

    /// The ratios with R2 set to `r2`: every ratio after the first is multiplied by
    /// `r2 / R2`, so the other sensors keep their weights relative to the second one and the
    /// first sensor's is unchanged. With a single sensor there is no R2: unchanged.
    pub fn with_r2(&self, r2: f64) -> Vec<f64> {
        let factor = r2 / self.r2();
        let mut ratios = self.measurement_ratios.clone();
        for r in ratios.iter_mut().skip(1) {
            *r *= factor;
        }
        if let Some(second) = ratios.get_mut(1) {
            // Exactly r2 (no rounding of R2 · r2 / R2).
            *second = r2;
        }
        ratios
    }
}

/// `noise`: ASD tables for the analysis (docs/method.md#analysis-definitions).
#[derive(Clone, Debug)]
pub struct NoiseSpec {
    /// Keyed by sensor name (every key a declared sensor, each at most once); the ASD is in
    /// the sensor's unit per √Hz (m/√Hz or rad/√Hz).
    pub sensors: BTreeMap<String, AsdTable>,
    /// Suspension-point displacement ASD (m/√Hz), optional.
    pub ground: Option<AsdTable>,
}

/// An amplitude spectral density table: frequencies strictly increasing and > 0, ASD ≥ 0.
#[derive(Clone, Debug)]
pub struct AsdTable {
    /// At least one entry, each > 0 (Hz), strictly increasing.
    pub frequency_hz: Vec<f64>,
    /// One entry per frequency, each >= 0.
    pub asd: Vec<f64>,
}

/// `classic[i]`: one collocated SISO filter of the classic baseline, `u_a += H y_s`.
#[derive(Clone, Debug)]
pub struct ClassicSpec {
    /// Index into `Design::sensors`.
    pub sensor: usize,
    /// Index into `Design::actuators`.
    pub actuator: usize,
    /// The design string as written.
    pub design: String,
    /// The parsed continuous-time filter (`crate::foton::parse_design`).
    pub filter: SZpk,
    /// The design declares poles at s = 0 (z = 1) on purpose (`classic[i].integrator`,
    /// default false). Without it every pole must have a negative real part.
    pub integrator: bool,
}

/// `output`, defaults applied.
#[derive(Clone, Debug)]
pub struct OutputSpec {
    /// Starts every foton module name: identifier `[A-Za-z][A-Za-z0-9_]*` of at most 20
    /// characters (room for suffixes under the RCG 39-character limit). Default: the
    /// upper-cased design name (which must then fit the same limit).
    pub module_prefix: String,
    /// Default 10 (foton's limit); 1 ≤ n ≤ 10.
    pub sections_per_bank: usize,
    /// `output.actuator_limits`: per actuator (design order, N or N·m), the largest |u| the
    /// emitted controller outputs (it clamps there, and its estimator sees the clamped
    /// drive when the caller passes it back); > 0, finite, at most the actuator's fixed-point
    /// full scale. `None`: no clamp (the fixed-point drives still saturate at full scale).
    pub actuator_limits: Option<Vec<f64>>,
    /// `output.engage_ramp_s`: the engage gain ramps linearly 0 → 1 over this time after
    /// `engage()` (1 → 0 after `disengage()`), and the foton modal-controller sections
    /// switch with this ramp; 0 ≤ t ≤ 100 s, default 0 (at once).
    pub engage_ramp_s: f64,
    /// `output.fixed_point`, defaults applied (the object and each of its fields are
    /// optional).
    pub fixed_point: FixedPointSpec,
}

impl OutputSpec {
    /// The engage ramp in samples at `sample_rate_hz`: `round(engage_ramp_s · fs)` (at most
    /// 100 s × 10⁶ Hz = 10⁸, so it fits foton's ramp field and a `u32`).
    pub fn engage_ramp_samples(&self, sample_rate_hz: f64) -> u32 {
        let n = (self.engage_ramp_s * sample_rate_hz).round();
        // In range by validation (ENGAGE_RAMP_S × MAX_SAMPLE_RATE_HZ).
        n.clamp(0.0, f64::from(u32::MAX)) as u32
    }
}

/// `output.fixed_point`: the fixed-point realisation and its step check (`crate::fixed`).
#[derive(Clone, Debug, PartialEq)]
pub struct FixedPointSpec {
    /// Coefficient word length in bits, 16 ≤ n ≤ 32 (default 32).
    pub coefficient_bits: u32,
    /// Tolerance of the step check on max |y_fixed − y_f64| / max |y_f64| and on the
    /// final-value error, > 0 (default 1e-3).
    pub step_tolerance: f64,
    /// Step amplitude of the step check as a fraction of the input's full scale, in (0, 1]
    /// (default 0.5).
    pub step_fraction: f64,
    /// Full scale of each sensor signal (design order, the sensor's coordinate units: m or
    /// rad), > 0 and finite (default 1 each). A single JSON number applies to every sensor.
    pub sensor_full_scale: Vec<f64>,
    /// Full scale of each actuator drive (design order, N or N·m), > 0 and finite (default:
    /// the actuator's `output.actuator_limits` entry where given, else 1); the fixed-point
    /// drives saturate there.
    pub actuator_full_scale: Vec<f64>,
}

/// `tune`: the co-design problem of `modalgen tune` (`crate::tune`). Objective: the sensor
/// noise at the target at `frequency_hz`; constraints: nominal closed loop stable, every
/// mode and the target settle within `settling_s`, and the Monte-Carlo unstable fraction at
/// ±`spread` has its 95 % Wilson upper bound below `threshold` on `confirm_trials` paired
/// trials drawn from `seed`.
#[derive(Clone, Debug, PartialEq)]
pub struct TuneSpec {
    /// Hz, > 0; default 20 (the paper's headline frequency).
    pub frequency_hz: f64,
    /// s, in (0, 100] (the settling window); default 10.
    pub settling_s: f64,
    /// p of U[1 − p, 1 + p], in (0, 1); default 0.05.
    pub spread: f64,
    /// Upper limit of the 95 % Wilson upper bound of the unstable fraction, in (0, 1);
    /// default 0.01.
    pub threshold: f64,
    /// Trials of the screening stage, ≥ 1; default 200 (the first trials of the confirm set).
    pub screen_trials: usize,
    /// Trials of the confirmation stage, ≥ `screen_trials` and enough for 0 unstable trials to
    /// prove the threshold; default 2000.
    pub confirm_trials: usize,
    /// Monte-Carlo seed; default 1.
    pub seed: u64,
    /// The knobs the search may change; default all of them, in [`TuneKnob::ALL`] order.
    pub knobs: Vec<TuneKnob>,
    pub bounds: TuneBounds,
}

/// A knob of `tune.knobs`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum TuneKnob {
    /// `control.modes[i].pole_q`, per mode.
    PoleQ,
    /// `control.modes[i].pole_ratio`, per mode.
    PoleRatio,
    /// `estimator.state_weight[i]`, per mode.
    StateWeight,
    /// `control.modes[i].gain`, per mode (raised only where settling exceeds the requirement,
    /// lowered only when that lowers the noise).
    Gain,
    /// `estimator.measurement_weight` (R1).
    MeasurementWeight,
    /// `estimator.measurement_ratios[1..]` (R2, one value for every sensor after the first).
    MeasurementRatio,
}

impl TuneKnob {
    pub const ALL: [TuneKnob; 6] = [
        TuneKnob::PoleQ,
        TuneKnob::PoleRatio,
        TuneKnob::StateWeight,
        TuneKnob::Gain,
        TuneKnob::MeasurementWeight,
        TuneKnob::MeasurementRatio,
    ];

    /// The name in `tune.knobs`.
    pub fn as_str(self) -> &'static str {
        match self {
            TuneKnob::PoleQ => "pole_q",
            TuneKnob::PoleRatio => "pole_ratio",
            TuneKnob::StateWeight => "state_weight",
            TuneKnob::Gain => "gain",
            TuneKnob::MeasurementWeight => "measurement_weight",
            TuneKnob::MeasurementRatio => "measurement_ratio",
        }
    }
}

/// `tune.bounds`: `(min, max)` per knob, 0 < min ≤ max. `gain_factor` is relative to the
/// design's gain of each mode; the others are absolute.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TuneBounds {
    /// Default (0.5, 4).
    pub pole_q: (f64, f64),
    /// Default (1.2, 8).
    pub pole_ratio: (f64, f64),
    /// Default (1e-3, 1e6).
    pub state_weight: (f64, f64),
    /// Default (0.25, 4).
    pub gain_factor: (f64, f64),
    /// Default (1e-4, 10).
    pub measurement_weight: (f64, f64),
    /// Default (1, 1e5).
    pub measurement_ratio: (f64, f64),
}

impl Default for TuneBounds {
    fn default() -> Self {
        TuneBounds {
            pole_q: (0.5, 4.0),
            pole_ratio: (1.2, 8.0),
            state_weight: (1e-3, 1e6),
            gain_factor: (0.25, 4.0),
            measurement_weight: (1e-4, 10.0),
            measurement_ratio: (1.0, 1e5),
        }
    }
}

impl Default for TuneSpec {
    fn default() -> Self {
        TuneSpec {
            frequency_hz: crate::limits::HEADLINE_FREQUENCY_HZ,
            settling_s: crate::limits::SETTLING_REQUIREMENT_S,
            spread: crate::limits::DEFAULT_SPREAD,
            threshold: 0.01,
            screen_trials: 200,
            confirm_trials: 2000,
            seed: 1,
            knobs: TuneKnob::ALL.to_vec(),
            bounds: TuneBounds::default(),
        }
    }
}
