//! In-memory 2D detections: one camera, frames × body parts.

use std::path::PathBuf;

use crate::error::{IoError, Result};

/// One 2D detection in pixels (origin top-left, x right, y down, raw distorted image).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point2 {
    /// Column coordinate, px.
    pub x: f64,
    /// Row coordinate, px.
    pub y: f64,
    /// Detector confidence in [0, 1]; `None` = unknown (file without a likelihood column, or an empty/NaN cell).
    pub likelihood: Option<f64>,
}

/// 2D detections of one camera: rows are video frames (sorted ascending, unique), columns are body parts.
#[derive(Debug, Clone, PartialEq)]
pub struct Detections2d {
    /// File the detections were read from.
    pub source: PathBuf,
    /// Body-part names in file order (unique).
    pub bodyparts: Vec<String>,
    /// Video frame numbers, strictly ascending.
    pub frames: Vec<i64>,
    /// `points[frame_idx][bodypart_idx]`; `None` = missing (empty cell, NaN, or no row for that frame).
    pub points: Vec<Vec<Option<Point2>>>,
}

/// Detections of selected markers, columns in the order they were requested (the skeleton's marker order).
#[derive(Debug, Clone, PartialEq)]
pub struct MarkerTrack {
    /// File the detections were read from.
    pub source: PathBuf,
    /// Marker names, in the requested order.
    pub markers: Vec<String>,
    /// Video frame numbers, strictly ascending (same as the [`Detections2d`] they came from).
    pub frames: Vec<i64>,
    /// `points[frame_idx][marker_idx]`; `None` = missing.
    pub points: Vec<Vec<Option<Point2>>>,
}

impl Detections2d {
    /// Index of a body part by name.
    pub fn bodypart_index(&self, name: &str) -> Option<usize> {
        self.bodyparts.iter().position(|b| b == name)
    }

    /// Row index of a video frame.
    pub fn frame_index(&self, frame: i64) -> Option<usize> {
        self.frames.binary_search(&frame).ok()
    }

    /// The detection of `bodypart` at video `frame` (`None` if the frame, body part or point is absent).
    pub fn get(&self, frame: i64, bodypart: &str) -> Option<Point2> {
        let r = self.frame_index(frame)?;
        let c = self.bodypart_index(bodypart)?;
        self.points[r][c]
    }

    /// First and last frame, inclusive.
    pub fn frame_range(&self) -> Option<(i64, i64)> {
        Some((*self.frames.first()?, *self.frames.last()?))
    }

    /// Number of present (non-missing) points.
    pub fn n_present(&self) -> usize {
        self.points.iter().flatten().filter(|p| p.is_some()).count()
    }

    /// Selects markers by name, in the given order. Body parts not asked for (e.g. `lure`, paws) are ignored;
    /// if any requested marker is absent, one [`IoError::MissingMarkers`] names all of them and the file.
    pub fn select_markers(&self, markers: &[&str]) -> Result<MarkerTrack> {
        let mut cols = Vec::with_capacity(markers.len());
        let mut missing = Vec::new();
        for m in markers {
            match self.bodypart_index(m) {
                Some(c) => cols.push(c),
                None => missing.push(m.to_string()),
            }
        }
        if !missing.is_empty() {
            return Err(IoError::MissingMarkers {
                path: self.source.clone(),
                missing,
                available: self.bodyparts.clone(),
            });
        }
        Ok(MarkerTrack {
            source: self.source.clone(),
            markers: markers.iter().map(|m| m.to_string()).collect(),
            frames: self.frames.clone(),
            points: self
                .points
                .iter()
                .map(|row| cols.iter().map(|&c| row[c]).collect())
                .collect(),
        })
    }

    /// Keeps the frames in `[start, end]` (inclusive); the result may have no frames.
    pub fn cut(&self, start: i64, end: i64) -> Detections2d {
        let lo = self.frames.partition_point(|&f| f < start);
        let hi = self.frames.partition_point(|&f| f <= end).max(lo);
        Detections2d {
            source: self.source.clone(),
            bodyparts: self.bodyparts.clone(),
            frames: self.frames[lo..hi].to_vec(),
            points: self.points[lo..hi].to_vec(),
        }
    }
}

impl MarkerTrack {
    /// The row of video `frame` (`None` if the file has no row for it).
    pub fn at(&self, frame: i64) -> Option<&[Option<Point2>]> {
        let r = self.frames.binary_search(&frame).ok()?;
        Some(&self.points[r])
    }
}

/// Accumulates (frame, body part, point) cells from a reader and assembles a [`Detections2d`]: frames are sorted,
/// duplicates rejected (with the two lines that clash).
pub(crate) struct Assembler {
    /// (frame, line it came from, cells).
    rows: Vec<(i64, u64, Vec<Option<Point2>>)>,
    n_cols: usize,
}

impl Assembler {
    pub(crate) fn new(n_cols: usize) -> Self {
        Assembler {
            rows: Vec::new(),
            n_cols,
        }
    }

    pub(crate) fn push_row(&mut self, frame: i64, line: u64, cells: Vec<Option<Point2>>) {
        debug_assert_eq!(cells.len(), self.n_cols);
        self.rows.push((frame, line, cells));
    }

    /// `dup` builds the error for a frame seen on two lines.
    pub(crate) fn finish(
        mut self,
        source: PathBuf,
        bodyparts: Vec<String>,
        dup: impl Fn(i64, u64, u64) -> IoError,
    ) -> Result<Detections2d> {
        self.rows.sort_by_key(|r| (r.0, r.1));
        for w in self.rows.windows(2) {
            if w[0].0 == w[1].0 {
                return Err(dup(w[0].0, w[0].1, w[1].1));
            }
        }
        let (frames, points) = self.rows.into_iter().map(|(f, _, p)| (f, p)).unzip();
        Ok(Detections2d {
            source,
            bodyparts,
            frames,
            points,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn det() -> Detections2d {
        let p = |x: f64| {
            Some(Point2 {
                x,
                y: x + 0.5,
                likelihood: Some(0.9),
            })
        };
        Detections2d {
            source: PathBuf::from("cam1.csv"),
            bodyparts: vec!["nose".into(), "lure".into(), "tail1".into()],
            frames: vec![3, 4, 7],
            points: vec![
                vec![p(1.0), p(2.0), None],
                vec![p(3.0), None, p(4.0)],
                vec![None, p(5.0), p(6.0)],
            ],
        }
    }

    #[test]
    fn select_markers_reorders_and_ignores_extras() {
        let t = det().select_markers(&["tail1", "nose"]).unwrap();
        assert_eq!(t.markers, vec!["tail1", "nose"]);
        assert_eq!(t.frames, vec![3, 4, 7]);
        assert_eq!(t.points[0][0], None);
        assert_eq!(t.points[0][1].unwrap().x, 1.0);
        assert_eq!(t.points[1][0].unwrap().x, 4.0);
        assert_eq!(t.at(7).unwrap()[0].unwrap().x, 6.0);
        assert!(t.at(5).is_none());
    }

    #[test]
    fn select_markers_names_every_missing_marker_and_the_file() {
        let e = det()
            .select_markers(&["nose", "r_eye", "spine"])
            .unwrap_err();
        let msg = e.to_string();
        assert!(msg.contains("cam1.csv"), "{msg}");
        assert!(msg.contains("r_eye, spine"), "{msg}");
        match e {
            IoError::MissingMarkers { missing, .. } => assert_eq!(missing, vec!["r_eye", "spine"]),
            other => panic!("wrong error {other:?}"),
        }
    }

    #[test]
    fn cut_is_inclusive() {
        let d = det();
        assert_eq!(d.cut(4, 7).frames, vec![4, 7]);
        assert_eq!(d.cut(4, 6).frames, vec![4]);
        assert!(d.cut(5, 6).frames.is_empty());
        assert!(d.cut(9, 2).frames.is_empty());
        assert_eq!(d.get(4, "tail1").unwrap().x, 4.0);
        assert_eq!(d.get(4, "lure"), None);
        assert_eq!(d.n_present(), 6);
    }
}
