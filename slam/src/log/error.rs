//! Errors of the CARMEN log reader: every one names the file and, where it applies, the line.

use std::path::PathBuf;

/// A failure to read a log. Malformed lines carry the file, the 1-based line number and a
/// [`Malformed`] reason; I/O failures carry the file and the line being read.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LogError {
    /// The file could not be opened.
    #[error("cannot open log {}", path.display())]
    Open {
        /// The log file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// Reading (or decompressing) failed partway.
    #[error("{}:{line}: read error", path.display())]
    Read {
        /// The log file (or the name given to [`super::LogReader::new`]).
        path: PathBuf,
        /// The line that was being read, 1-based.
        line: usize,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// A line that does not follow the format.
    #[error("{}:{line}: {kind}", path.display())]
    Malformed {
        /// The log file (or the name given to [`super::LogReader::new`]).
        path: PathBuf,
        /// The offending line, 1-based.
        line: usize,
        /// What is wrong with it.
        kind: Malformed,
    },
}

impl LogError {
    /// The line number the error refers to, if any (1-based).
    #[must_use]
    pub fn line(&self) -> Option<usize> {
        match self {
            LogError::Open { .. } => None,
            LogError::Read { line, .. } | LogError::Malformed { line, .. } => Some(*line),
        }
    }

    /// The reason a line is malformed, `None` for I/O errors.
    #[must_use]
    pub fn malformed(&self) -> Option<&Malformed> {
        match self {
            LogError::Malformed { kind, .. } => Some(kind),
            _ => None,
        }
    }
}

/// Why a line of a log is malformed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Malformed {
    /// The message has the wrong number of space-separated tokens (keyword included).
    #[error("{message} line has {found} tokens, expected {expected}")]
    TokenCount {
        /// The message keyword (`FLASER`, `ODOM`, ...).
        message: &'static str,
        /// Tokens the message needs, keyword included.
        expected: usize,
        /// Tokens on the line.
        found: usize,
    },
    /// The message has fewer tokens than its minimum.
    #[error("{message} line has {found} tokens, expected at least {at_least}")]
    TooFewTokens {
        /// The message keyword.
        message: &'static str,
        /// Fewest tokens the message can have, keyword included.
        at_least: usize,
        /// Tokens on the line.
        found: usize,
    },
    /// A numeric field does not parse as a number.
    #[error("{message} field {field} is not a number: {token:?}")]
    NotANumber {
        /// The message keyword.
        message: &'static str,
        /// The field, e.g. `range[17]` or `odom_theta`.
        field: String,
        /// The token as written (cut to 40 characters).
        token: String,
    },
    /// A numeric field is NaN or infinite.
    #[error("{message} field {field} is not finite: {token:?}")]
    NotFinite {
        /// The message keyword.
        message: &'static str,
        /// The field.
        field: String,
        /// The token as written (cut to 40 characters).
        token: String,
    },
    /// The last line of the file has no newline and does not parse: the file was cut off.
    #[error("truncated last line (no newline at end of file): {0}")]
    TruncatedLastLine(Box<Malformed>),
    /// The line is not valid UTF-8.
    #[error("line is not valid UTF-8")]
    InvalidUtf8,
    /// The lines of a recorded smartrob frame are out of order or incomplete.
    #[error("recorded frame: {0}")]
    Frame(String),
}

/// A token cut to 40 characters for an error message.
pub(super) fn shown(token: &str) -> String {
    token.chars().take(40).collect()
}
