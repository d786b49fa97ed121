//! Typed errors of the library. The binary adds context with `anyhow` at the edge.

use thiserror::Error;

/// A rig file that cannot be used.
#[derive(Debug, Error)]
pub enum RigError {
    #[error("cannot read rig file {path}")]
    Io {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// A value that cannot be used, at its 1-based line and column in the file (when it
    /// is in the file) and with its dotted key (when known); or TOML that does not parse.
    #[error(
        "rig file {origin}{}: {}{message}",
        at.map(|(l, c)| format!(":{l}:{c}")).unwrap_or_default(),
        key.as_ref().map(|k| format!("{k}: ")).unwrap_or_default()
    )]
    Invalid {
        origin: String,
        at: Option<(usize, usize)>,
        key: Option<String>,
        message: String,
    },
}

/// A count log (or another input CSV) that cannot be read. Every variant names the file;
/// those about a field name its line and column (both 1-based) and what was expected.
#[derive(Debug, Error)]
pub enum InputError {
    #[error("{file}: cannot read")]
    Io { file: String, source: std::io::Error },
    #[error("{file}: the file is empty; expected a header line with the columns {expected}")]
    Empty { file: String, expected: String },
    #[error("{file}:{line}: missing required column{}: {}{hint}", if columns.len() == 1 { "" } else { "s" }, columns.join(", "))]
    MissingColumns {
        file: String,
        /// The header's line.
        line: u64,
        columns: Vec<String>,
        /// Empty, or what the header suggests (another delimiter).
        hint: String,
    },
    #[error("{file}:{line}: column {name:?} appears twice (columns {first} and {second})")]
    DuplicateColumn {
        file: String,
        line: u64,
        name: String,
        first: usize,
        second: usize,
    },
    #[error("{file}:{line}:{column}: row has {found} fields, expected {expected} (column {column} is {name:?})")]
    ShortRow {
        file: String,
        line: u64,
        column: usize,
        name: String,
        found: usize,
        expected: usize,
    },
    #[error("{file}:{line}:{column}: row has {found} fields, expected at most {expected}")]
    LongRow {
        file: String,
        line: u64,
        column: usize,
        found: usize,
        expected: usize,
    },
    #[error("{file}:{line}:{column}: a quoted field is not closed; expected a closing '\"'")]
    UnclosedQuote { file: String, line: u64, column: usize },
    #[error("{file}:{line}: the line is longer than {limit} bytes; this is not a table")]
    LineTooLong { file: String, line: u64, limit: u64 },
    #[error("{file}:{line}: a quoted field opened here runs past {limit} bytes; a closing '\"' is missing")]
    QuotedFieldTooLong { file: String, line: u64, limit: u64 },
    #[error("{file}:{line}:{column}: column {name:?}: expected {expected}, found {found:?}")]
    Field {
        file: String,
        line: u64,
        column: usize,
        name: String,
        expected: &'static str,
        found: String,
    },
}

/// A picture that cannot be made from its tables (`ulmd plot`).
#[derive(Debug, Error)]
pub enum PlotError {
    #[error(transparent)]
    Input(#[from] InputError),
    #[error(
        "{file}:{line}: no plottable columns; expected a trajectory table (time_s, wrist_x_m … tool_z_m, theta1_deg … theta6_deg, as `ulmd run` writes) or a count log ({expected})"
    )]
    NothingToPlot { file: String, line: u64, expected: String },
    #[error("{first} is a {first_kind} but {second} is a {second_kind}; only tables of one kind can be overlaid")]
    Mixed {
        first: String,
        first_kind: &'static str,
        second: String,
        second_kind: &'static str,
    },
    #[error("{file}: no rows after the header; nothing to plot")]
    NoRows { file: String },
    #[error("no tables to plot")]
    NoTables,
    #[error("cannot draw the picture: {0}")]
    Draw(String),
}
