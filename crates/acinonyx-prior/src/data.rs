//! Training trajectories: `dataset_full_pose.csv` or a folder of `states.csv` reconstructions.
//!
//! * **Pose-dataset CSV** (a file): columns `segment`, `frame` and the 28 [`COORD_NAMES`]; other columns
//!   (the rates `dbase_x` …) are ignored. Consecutive rows with the same `segment` value form one segment;
//!   a segment value that reappears after another one is an error.
//! * **Reconstruction folder** (a directory): every file named `states.csv` below it (recursively, sorted
//!   by path) is one segment, with columns `frame` and the 28 coordinate names (extra columns ignored).
//!
//! In both, `frame` must increase strictly inside a segment; a jump by more than one frame splits the
//! segment (so a motion window never spans missing frames). Every value must be a finite number.

use crate::{State, COORD_NAMES, N_COORDS};
use std::path::{Path, PathBuf};

/// Errors while reading training trajectories; each names the file and, where it applies, the line and column.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file or directory could not be read.
    #[error("{path}: {source}")]
    Io {
        /// Offending path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// Malformed CSV (e.g. a row with the wrong number of fields).
    #[error("{path}: line {line}: {message}")]
    Csv {
        /// Offending file.
        path: PathBuf,
        /// 1-based line number (0 when unknown).
        line: u64,
        /// What the CSV reader reported.
        message: String,
    },
    /// A required column is missing from the header.
    #[error("{path}: missing column `{column}` in the header (expected `{expected}` and the 28 coordinates {first}…{last})", first = COORD_NAMES[0], last = COORD_NAMES[N_COORDS - 1])]
    MissingColumn {
        /// Offending file.
        path: PathBuf,
        /// The missing column.
        column: String,
        /// The leading columns this format expects.
        expected: &'static str,
    },
    /// A field is not a finite number (or, for `frame`, not an integer).
    #[error("{path}: line {line}, column `{column}`: expected {expected}, found `{value}`")]
    BadValue {
        /// Offending file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// Column name.
        column: String,
        /// The text found.
        value: String,
        /// What was expected.
        expected: &'static str,
    },
    /// Frames do not increase inside a segment.
    #[error("{path}: line {line}: frame {frame} does not increase (previous frame {previous}) in segment `{segment}`")]
    FrameOrder {
        /// Offending file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// Segment name.
        segment: String,
        /// Frame on this line.
        frame: i64,
        /// Frame on the previous line.
        previous: i64,
    },
    /// A segment's rows are not contiguous.
    #[error("{path}: line {line}: segment `{segment}` appears again after other segments (rows of a segment must be contiguous)")]
    SplitSegment {
        /// Offending file.
        path: PathBuf,
        /// 1-based line number.
        line: u64,
        /// Segment name.
        segment: String,
    },
    /// No data rows (or no `states.csv` under a folder).
    #[error("{path}: {what}")]
    Empty {
        /// Offending path.
        path: PathBuf,
        /// What is missing.
        what: &'static str,
    },
}

/// One contiguous trajectory: consecutive frames of one animal, never mixed with another inside a window.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// Name: the `segment` value of the CSV or the folder path of a `states.csv` (with `#n` for the n-th
    /// piece when a frame gap split it).
    pub name: String,
    /// Frame numbers, strictly consecutive.
    pub frames: Vec<i64>,
    /// The 28-coordinate states, one per frame.
    pub states: Vec<State>,
}

/// A set of training segments.
#[derive(Debug, Clone, PartialEq)]
pub struct Dataset {
    /// Where it was read from (for the prior file's training record).
    pub source: String,
    /// The segments in file order.
    pub segments: Vec<Segment>,
}

impl Dataset {
    /// Reads a pose-dataset CSV (a file) or a folder of `states.csv` reconstructions (a directory).
    pub fn load(path: &Path) -> Result<Self, DataError> {
        let meta = std::fs::metadata(path).map_err(|source| DataError::Io {
            path: path.to_owned(),
            source,
        })?;
        if meta.is_dir() {
            Self::from_reconstructions(path)
        } else {
            Self::from_pose_csv(path)
        }
    }

    /// Reads `dataset_full_pose.csv`-style data (columns `segment`, `frame`, the 28 coordinates, …).
    pub fn from_pose_csv(path: &Path) -> Result<Self, DataError> {
        let segments = read_states_csv(path, true, "")?;
        Ok(Dataset {
            source: path.display().to_string(),
            segments,
        })
    }

    /// Reads every `states.csv` below `dir` (columns `frame` + the 28 coordinates), one segment per file.
    pub fn from_reconstructions(dir: &Path) -> Result<Self, DataError> {
        let mut files = Vec::new();
        collect_states_files(dir, &mut files)?;
        files.sort();
        if files.is_empty() {
            return Err(DataError::Empty {
                path: dir.to_owned(),
                what: "no `states.csv` file found in this folder or below it",
            });
        }
        let mut segments = Vec::new();
        for f in &files {
            let name = f
                .parent()
                .and_then(|p| p.strip_prefix(dir).ok())
                .map(|p| p.display().to_string())
                .filter(|s| !s.is_empty())
                .unwrap_or_else(|| ".".to_owned());
            segments.extend(read_states_csv(f, false, &name)?);
        }
        Ok(Dataset {
            source: dir.display().to_string(),
            segments,
        })
    }

    /// Total number of frames.
    pub fn n_frames(&self) -> usize {
        self.segments.iter().map(|s| s.states.len()).sum()
    }

    /// The pose coordinates `x[6..28]` of every frame, in order.
    pub fn poses(&self) -> Vec<[f64; crate::POSE_DIM]> {
        self.segments
            .iter()
            .flat_map(|s| s.states.iter().map(crate::pose_of))
            .collect()
    }

    /// A dataset made of the segments whose index satisfies `keep` (used for k-fold splits).
    pub fn subset(&self, mut keep: impl FnMut(usize) -> bool) -> Dataset {
        Dataset {
            source: self.source.clone(),
            segments: self
                .segments
                .iter()
                .enumerate()
                .filter(|(i, _)| keep(*i))
                .map(|(_, s)| s.clone())
                .collect(),
        }
    }
}

fn collect_states_files(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), DataError> {
    let io = |source| DataError::Io {
        path: dir.to_owned(),
        source,
    };
    for entry in std::fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.is_dir() {
            collect_states_files(&path, out)?;
        } else if path.file_name().is_some_and(|n| n == "states.csv") {
            out.push(path);
        }
    }
    Ok(())
}

/// Largest magnitude of a training value (m, rad): beyond it a value is broken and would overflow the
/// covariances.
pub const MAX_VALUE: f64 = 1e6;

/// Reads one CSV. With `has_segment`, the `segment` column names segments; otherwise the whole file is
/// segment `name`. Frame gaps split segments.
fn read_states_csv(path: &Path, has_segment: bool, name: &str) -> Result<Vec<Segment>, DataError> {
    let expected = if has_segment {
        "segment, frame"
    } else {
        "frame"
    };
    if path.is_dir() {
        return Err(DataError::Csv {
            path: path.to_owned(),
            line: 0,
            message: "is a folder, expected a CSV file".into(),
        });
    }
    let bytes = std::fs::read(path).map_err(|source| DataError::Io {
        path: path.to_owned(),
        source,
    })?;
    let mut records = acinonyx_text::CsvRecords::new(&bytes);
    let csv_problem = |e: acinonyx_text::CsvProblem| DataError::Csv {
        path: path.to_owned(),
        line: e.line,
        message: e.message,
    };
    let headers = match records.next() {
        Some(r) => r.map_err(csv_problem)?.fields,
        None => Vec::new(),
    };
    let find = |column: &str| {
        headers
            .iter()
            .position(|h| h == column)
            .ok_or_else(|| DataError::MissingColumn {
                path: path.to_owned(),
                column: column.to_owned(),
                expected,
            })
    };
    let seg_col = if has_segment {
        Some(find("segment")?)
    } else {
        None
    };
    let frame_col = find("frame")?;
    let mut coord_cols = [0usize; N_COORDS];
    for (c, n) in coord_cols.iter_mut().zip(COORD_NAMES) {
        *c = find(n)?;
    }

    let mut segments: Vec<Segment> = Vec::new();
    let mut seen: Vec<String> = Vec::new(); // segment values already closed
    let mut current: Option<String> = None;
    let mut pieces = 0usize;
    for record in records {
        let record = record.map_err(csv_problem)?;
        let line = record.line;
        if record.fields.len() != headers.len() {
            return Err(DataError::Csv {
                path: path.to_owned(),
                line,
                message: format!(
                    "row has {} fields, the header has {}",
                    record.fields.len(),
                    headers.len()
                ),
            });
        }
        let field = |i: usize| record.fields.get(i).map_or("", String::as_str);
        let seg = seg_col.map_or(name.to_owned(), |c| field(c).to_owned());
        let frame_txt = field(frame_col);
        let frame: i64 = frame_txt.parse().map_err(|_| DataError::BadValue {
            path: path.to_owned(),
            line,
            column: "frame".to_owned(),
            value: frame_txt.to_owned(),
            expected: "an integer frame number",
        })?;
        let mut x = [0.0; N_COORDS];
        for (k, &c) in coord_cols.iter().enumerate() {
            let txt = field(c);
            x[k] = txt
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && v.abs() <= MAX_VALUE)
                .ok_or_else(|| DataError::BadValue {
                    path: path.to_owned(),
                    line,
                    column: COORD_NAMES[k].to_owned(),
                    value: txt.to_owned(),
                    expected: "a finite number within ±1e6 (m, rad)",
                })?;
        }
        let same_segment = current.as_deref() == Some(seg.as_str());
        if !same_segment {
            if seen.contains(&seg) {
                return Err(DataError::SplitSegment {
                    path: path.to_owned(),
                    line,
                    segment: seg,
                });
            }
            if let Some(prev) = current.take() {
                seen.push(prev);
            }
            current = Some(seg.clone());
            pieces = 0;
        }
        let gap = match segments.last() {
            Some(last) if same_segment => {
                let previous = *last.frames.last().expect("segments are never empty");
                if frame <= previous {
                    return Err(DataError::FrameOrder {
                        path: path.to_owned(),
                        line,
                        segment: seg,
                        frame,
                        previous,
                    });
                }
                frame != previous + 1
            }
            _ => true,
        };
        if gap {
            pieces += 1;
            let name = if pieces == 1 {
                seg.clone()
            } else {
                format!("{seg}#{pieces}")
            };
            segments.push(Segment {
                name,
                frames: Vec::new(),
                states: Vec::new(),
            });
        }
        let s = segments.last_mut().expect("just pushed");
        s.frames.push(frame);
        s.states.push(x);
    }
    if segments.is_empty() {
        return Err(DataError::Empty {
            path: path.to_owned(),
            what: "no data rows",
        });
    }
    Ok(segments)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(seg: bool) -> String {
        let mut h = if seg { "segment,frame" } else { "frame" }.to_owned();
        for n in COORD_NAMES {
            h.push(',');
            h.push_str(n);
        }
        h + ",dbase_x\n"
    }

    fn row(seg: Option<&str>, frame: i64, v: f64) -> String {
        let mut r = seg.map_or(String::new(), |s| format!("{s},"));
        r.push_str(&frame.to_string());
        for k in 0..N_COORDS {
            r.push_str(&format!(",{}", v + k as f64));
        }
        r + ",9\n"
    }

    #[test]
    fn reads_segments_and_splits_gaps() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.csv");
        let mut s = header(true);
        for f in 0..3 {
            s += &row(Some("0"), f, f as f64);
        }
        s += &row(Some("0"), 5, 5.0); // gap -> new piece
        s += &row(Some("1"), 0, 1.0);
        std::fs::write(&p, s).unwrap();
        let d = Dataset::load(&p).unwrap();
        let names: Vec<_> = d.segments.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["0", "0#2", "1"]);
        assert_eq!(d.segments[0].states.len(), 3);
        assert_eq!(d.segments[0].states[2][3], 5.0);
        assert_eq!(d.n_frames(), 5);
        assert_eq!(d.poses()[0][0], 6.0);
    }

    #[test]
    fn errors_name_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("d.csv");
        let mut s = header(true) + &row(Some("0"), 0, 0.0);
        s += &row(Some("0"), 1, 0.0).replacen(",3,", ",nan,", 1);
        std::fs::write(&p, s).unwrap();
        let e = Dataset::load(&p).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("base_phi"), "{e}");

        std::fs::write(&p, header(true).replace(",neck_psi", ",neck_yaw")).unwrap();
        let e = Dataset::load(&p).unwrap_err().to_string();
        assert!(e.contains("missing column `neck_psi`"), "{e}");

        let s = header(true) + &row(Some("0"), 1, 0.0) + &row(Some("0"), 1, 0.0);
        std::fs::write(&p, s).unwrap();
        let e = Dataset::load(&p).unwrap_err().to_string();
        assert!(e.contains("does not increase"), "{e}");

        let s = header(true) + &row(Some("a"), 0, 0.0) + &row(Some("b"), 0, 0.0);
        std::fs::write(&p, s + &row(Some("a"), 1, 0.0)).unwrap();
        let e = Dataset::load(&p).unwrap_err().to_string();
        assert!(e.contains("line 4") && e.contains("appears again"), "{e}");

        std::fs::write(&p, header(true)).unwrap();
        assert!(matches!(Dataset::load(&p), Err(DataError::Empty { .. })));
    }

    #[test]
    fn reads_reconstruction_folder() {
        let dir = tempfile::tempdir().unwrap();
        for (i, t) in ["trial_b", "trial_a/run"].iter().enumerate() {
            let d = dir.path().join(t);
            std::fs::create_dir_all(&d).unwrap();
            let s = header(false) + &row(None, 10, i as f64) + &row(None, 11, i as f64);
            std::fs::write(d.join("states.csv"), s).unwrap();
        }
        let d = Dataset::load(dir.path()).unwrap();
        let names: Vec<_> = d.segments.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(names, ["trial_a/run", "trial_b"]);
        assert_eq!(d.segments[0].states[0][0], 1.0);
        let empty = tempfile::tempdir().unwrap();
        assert!(Dataset::load(empty.path()).is_err());
    }
}
