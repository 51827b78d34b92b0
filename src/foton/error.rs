//! Errors of the foton reader, installer and checker: values naming the line and the rule.

/// What is wrong with a filter file, or why an install was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum FotonError {
    /// A line the RCG would reject (its first error aborts the whole coefficient load,
    /// foton-format.md §1.2), or that the reader cannot represent.
    #[error("line {line}: {problem}")]
    Line { line: usize, problem: LineProblem },

    /// An error in one of two files (`which` names it: "the filter file", "the generated file").
    #[error("{which}: {source}")]
    In {
        which: &'static str,
        source: Box<FotonError>,
    },

    #[error(
        "{which} has no `# SAMPLING RATE` line, so its rate cannot be compared with the \
         design's; add `# SAMPLING RATE <Hz>` after the `# MODULES` lines"
    )]
    NoSampleRate { which: &'static str },

    #[error(
        "sampling rates differ: the filter file is for {existing_hz} Hz, the generated modules \
         for {ours_hz} Hz; the RCG does not check the rate (foton-format.md §1.2), so installing \
         would load filters designed for the wrong rate. Nothing was changed: regenerate the \
         design with sample_rate_hz = {existing_hz} or install into the file of the model \
         that runs at {ours_hz} Hz"
    )]
    SampleRateMismatch { existing_hz: f64, ours_hz: f64 },

    #[error(
        "the filter file has no `# MODULES` line; foton and other tools need the module list, \
         so modules cannot be added (open and save the file with foton once)"
    )]
    NoModulesList,

    #[error(
        "the filter file has {count} separate groups of `# MODULES` lines (first at line \
         {first_line}); install adds names to a single sorted list only"
    )]
    SeveralModulesLists { count: usize, first_line: usize },

    #[error(
        "module {module} has {count} blocks (banners at lines {lines:?}); install cannot tell \
         which one to replace: merge them by hand first"
    )]
    DuplicateBlock {
        module: String,
        count: usize,
        lines: Vec<usize>,
    },

    #[error(
        "line {line}: {what} for module {module} is outside its own block ({place}); install \
         replaces whole blocks and would leave it behind, where the RCG or foton would still \
         apply it: move it into the block of {module} or delete it first"
    )]
    StrayModuleLine {
        module: String,
        what: &'static str,
        line: usize,
        place: String,
    },

    #[error(
        "module {module}: section FM{fm} `{name}` (line {line}) was not written by modalgen, \
         but the design now needs that slot (it writes {slots}); move the section to a free \
         slot or delete it, then install again; nothing was changed"
    )]
    ForeignSectionInSlot {
        module: String,
        fm: u8,
        name: String,
        line: usize,
        slots: String,
    },
}

/// The rule a line breaks. RCG messages (`fmReadCoeff.c`) are quoted where there is one.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum LineProblem {
    #[error(
        "the line has {length} characters; the RCG reads lines with fgets(…, 1024) and parses \
         the rest of a longer line as a new line, so every line must be shorter than 1023 \
         characters"
    )]
    TooLong { length: usize },

    #[error(
        "the line ends with a carriage return (CRLF line endings); the RCG splits fields on \
         space, tab and newline only, so the last field would not parse: convert the file to LF"
    )]
    CarriageReturn,

    #[error(
        "a coefficient line needs 12 fields (module index type nsos ramp timeout name gain a1 a2 \
         b1 b2), found {found}{hint} (RCG: \"Invalid line\")"
    )]
    FieldCount { found: usize, hint: String },

    #[error("module name `{name}` has {length} characters; the RCG allows at most 39")]
    ModuleNameTooLong { name: String, length: usize },

    #[error(
        "field 2 (section index) must be an integer 0-9, found `{found}` (RCG: \"Filter number \
         (field 2) out of range\")"
    )]
    Index { found: String },

    #[error(
        "field 3 (switching type, 10*input + output) must be 11-14 or 21-24, found `{found}` \
         (RCG: \"Switching type wrong\")"
    )]
    SwitchingType { found: String },

    #[error(
        "field 4 (number of SOS) must be an integer 1-10, found `{found}` (RCG: \"Invalid \
         number of SOS\")"
    )]
    SosCount { found: String },

    #[error(
        "field {field} ({what}) must be an integer >= 0 written without a decimal point, found \
         `{found}` (RCG: \"Wrong field {field}\")"
    )]
    NotAnInteger {
        field: usize,
        what: &'static str,
        found: String,
    },

    #[error(
        "section name `{name}` has {length} characters; the RCG allows at most 31 (RCG: \
         \"Filter name too long\")"
    )]
    SectionNameTooLong { name: String, length: usize },

    #[error("field {field} ({what}) must be a finite number, found `{found}`")]
    NotANumber {
        field: usize,
        what: String,
        found: String,
    },

    #[error(
        "continuation line {row} of section {module} {index} (declared on line {declared_on}) \
         needs 4 fields a1 a2 b1 b2, found {found}"
    )]
    ContinuationFieldCount {
        module: String,
        index: u8,
        declared_on: usize,
        row: usize,
        found: usize,
    },

    #[error(
        "section {module} {index} declared on line {declared_on} has nsos = {nsos} and needs \
         {expected} continuation line(s) (a1 a2 b1 b2), but {reached} comes after {found}"
    )]
    MissingContinuation {
        module: String,
        index: u8,
        declared_on: usize,
        nsos: usize,
        expected: usize,
        found: usize,
        reached: &'static str,
    },
}
