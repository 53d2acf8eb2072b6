//! The crate's error type: every variant names the file (or trajectory) and, where there is one, the line
//! or field that is wrong.

use std::path::PathBuf;
use thiserror::Error;

/// Errors of the readers and of the metrics.
#[derive(Debug, Error)]
pub enum EvalError {
    /// A file or directory could not be read.
    #[error("{}: {err}{hint}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating-system error (shown in the message, so not repeated as a source).
        err: std::io::Error,
        /// Extra explanation (empty or starting with a separator).
        hint: String,
    },
    /// A file is malformed as a whole (missing column, no data, inconsistent shape).
    #[error("{}: {msg}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong and what was expected.
        msg: String,
    },
    /// A line of a text file is malformed.
    #[error("{}: line {line}: {msg}", path.display())]
    Line {
        /// The file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// What is wrong and what was expected.
        msg: String,
    },
    /// A field of a JSON file is missing or malformed.
    #[error("{}: field `{field}`: {msg}", path.display())]
    Field {
        /// The file.
        path: PathBuf,
        /// The field, e.g. `positions[3][5]`.
        field: String,
        /// What is wrong and what was expected.
        msg: String,
    },
    /// An in-memory trajectory is inconsistent (lengths, frame order, duplicate names, fps).
    #[error("{what}: {msg}")]
    Invalid {
        /// The trajectory (its source) or the option.
        what: String,
        /// What is wrong.
        msg: String,
    },
    /// Reference and estimate share no video frame.
    #[error(
        "no video frames in common: the reference {reference} has frames {reference_frames}, the estimate \
         {estimate} has frames {estimate_frames}"
    )]
    NoOverlap {
        /// Source of the reference.
        reference: String,
        /// Source of the estimate.
        estimate: String,
        /// Frame range of the reference, e.g. `53..=82`.
        reference_frames: String,
        /// Frame range of the estimate.
        estimate_frames: String,
    },
    /// The estimate lacks markers the reference has (so the metrics would not be comparable).
    #[error("the estimate {estimate} lacks {} marker(s) of the reference {reference}: {} (the estimate has: {})",
        missing.len(), missing.join(", "), present.join(", "))]
    MissingMarkers {
        /// Source of the reference.
        reference: String,
        /// Source of the estimate.
        estimate: String,
        /// Reference markers absent from the estimate.
        missing: Vec<String>,
        /// The estimate's markers.
        present: Vec<String>,
    },
}

/// Result with [`EvalError`].
pub type Result<T, E = EvalError> = std::result::Result<T, E>;
