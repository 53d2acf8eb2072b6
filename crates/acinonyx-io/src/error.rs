//! The error type of every reader in this crate.

use std::fmt;
use std::path::{Path, PathBuf};

/// Result alias used throughout the crate.
pub type Result<T, E = IoError> = std::result::Result<T, E>;

/// Everything that can go wrong while reading an input. Every variant names the file (or folder) and, where it
/// applies, the line, column, field or HDF5 object, plus what was expected.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IoError {
    /// The file or folder could not be read at all.
    #[error("{}: {source}", path.display())]
    Io {
        /// File or folder.
        path: PathBuf,
        /// Underlying OS error.
        #[source]
        source: std::io::Error,
    },
    /// A CSV file is malformed (wrong header, truncated row, non-numeric cell, …).
    #[error("{}: line {line}{}: {message}", path.display(), ColumnSuffix(column))]
    Csv {
        /// File.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// 1-based column number and the column's meaning, e.g. `column 5 (l_eye/y)`.
        column: Option<String>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// A JSON file (scene, metadata) is malformed or a field has a wrong shape or value.
    #[error("{}: field `{field}`: {message}", path.display())]
    Field {
        /// File.
        path: PathBuf,
        /// Field path, e.g. `cameras[2].r` (`<document>` for syntax errors).
        field: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// An HDF5 file is unreadable or not laid out the way pandas/DeepLabCut writes it.
    #[error("{}: HDF5 object `{object}`: {message}", path.display())]
    Hdf5 {
        /// File.
        path: PathBuf,
        /// HDF5 path of the group, dataset or attribute concerned.
        object: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Markers requested by a skeleton are absent from a detections file.
    #[error("{}: missing marker(s) {} (file has: {})", path.display(), missing.join(", "), available.join(", "))]
    MissingMarkers {
        /// Detections file.
        path: PathBuf,
        /// Every requested marker that is absent, in request order.
        missing: Vec<String>,
        /// The body parts the file does have.
        available: Vec<String>,
    },
    /// A trial folder is inconsistent (missing camera file, scene too small, frame ranges disjoint, …).
    #[error("{}: {message}", path.display())]
    Trial {
        /// Trial folder (or the file concerned).
        path: PathBuf,
        /// What is wrong and what was expected.
        message: String,
    },
}

struct ColumnSuffix<'a>(&'a Option<String>);

impl fmt::Display for ColumnSuffix<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self.0 {
            Some(c) => write!(f, ", {c}"),
            None => Ok(()),
        }
    }
}

impl IoError {
    pub(crate) fn io(path: &Path, source: std::io::Error) -> Self {
        IoError::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    pub(crate) fn csv(
        path: &Path,
        line: u64,
        column: Option<String>,
        message: impl Into<String>,
    ) -> Self {
        IoError::Csv {
            path: path.to_path_buf(),
            line,
            column,
            message: message.into(),
        }
    }

    pub(crate) fn field(path: &Path, field: impl Into<String>, message: impl Into<String>) -> Self {
        IoError::Field {
            path: path.to_path_buf(),
            field: field.into(),
            message: message.into(),
        }
    }

    pub(crate) fn hdf5(path: &Path, object: impl Into<String>, message: impl Into<String>) -> Self {
        IoError::Hdf5 {
            path: path.to_path_buf(),
            object: object.into(),
            message: message.into(),
        }
    }

    pub(crate) fn trial(path: &Path, message: impl Into<String>) -> Self {
        IoError::Trial {
            path: path.to_path_buf(),
            message: message.into(),
        }
    }
}
