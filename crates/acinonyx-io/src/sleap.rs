//! SLEAP analysis HDF5 files (`*.analysis.h5`, SLEAP's "Export Analysis HDF5" and sleap-io's
//! `save_analysis_h5`), ecosystem.md §1.
//!
//! Datasets: `tracks` (4-D: track, xy, node, frame in SLEAP's default "matlab" layout), `node_names`,
//! `point_scores` (3-D: track, node, frame), `track_occupancy` (2-D: frame, track). A dataset's JSON `dims`
//! attribute (sleap-io), when present, names its axes and overrides the default order. Row `i` of the frame
//! axis is video frame `i` (SLEAP writes every frame from 0); a frame is present when the track occupies it.

use std::path::Path;

use hdf5_reader::{Datatype, Hdf5File};

use crate::detections::{Assembler, Detections2d, Point2};
use crate::error::{IoError, Result};
use crate::h5::{check_declared, decoded_limit, open_limited};
use crate::limits::PixelBounds;

/// Reads track `track` (0 = the first) of a SLEAP analysis HDF5 file into [`Detections2d`] (body parts = the
/// skeleton's node names, likelihood = the point score).
pub fn read_sleap_h5(path: impl AsRef<Path>, track: usize) -> Result<Detections2d> {
    let path = path.as_ref();
    parse_sleap_h5(path, crate::csv_formats::read_bytes(path)?, None, track)
}

/// [`read_sleap_h5`] of a file's bytes (`path` names it in errors), the points held to
/// [`PixelBounds::for_image`] of `image_size`. Every declared size is checked against the file's real size
/// ([`decoded_limit`]) before anything is allocated for it.
pub fn parse_sleap_h5(
    path: &Path,
    bytes: Vec<u8>,
    image_size: Option<[u32; 2]>,
    track: usize,
) -> Result<Detections2d> {
    let n_bytes = bytes.len() as u64;
    let file = open_limited(path, bytes)?;
    parse_sleap_file(path, &file, n_bytes, image_size, track)
}

/// Whether an opened HDF5 file is a SLEAP analysis file (its root holds `tracks` and `node_names`).
pub(crate) fn is_sleap(file: &Hdf5File) -> bool {
    file.root_group()
        .and_then(|g| g.member_names())
        .is_ok_and(|(_, ds)| {
            ds.iter().any(|d| d == "tracks") && ds.iter().any(|d| d == "node_names")
        })
}

/// The axes of a dataset: for each named axis, its position in the stored shape.
struct Axes {
    names: Vec<String>,
}

impl Axes {
    fn pos(&self, name: &str) -> usize {
        self.names.iter().position(|n| n == name).unwrap_or(0)
    }
}

/// One numeric dataset read whole, as f64 in stored (row-major) order.
struct Array {
    shape: Vec<u64>,
    axes: Axes,
    values: Vec<f64>,
}

impl Array {
    /// The value at the given coordinate of each named axis.
    fn at(&self, coords: &[(&str, u64)]) -> f64 {
        let mut idx = 0u64;
        for (i, &n) in self.shape.iter().enumerate() {
            let c = coords
                .iter()
                .find(|(a, _)| self.axes.names[i] == *a)
                .map_or(0, |(_, c)| *c);
            idx = idx * n + c;
        }
        self.values[idx as usize]
    }

    fn len(&self, axis: &str) -> u64 {
        self.shape[self.axes.pos(axis)]
    }
}

pub(crate) fn parse_sleap_file(
    path: &Path,
    file: &Hdf5File,
    n_bytes: u64,
    image_size: Option<[u32; 2]>,
    track: usize,
) -> Result<Detections2d> {
    let bounds = PixelBounds::for_image(image_size);
    let limit = decoded_limit(n_bytes);
    let h5err = |object: &str, e: hdf5_reader::error::Error| {
        IoError::hdf5(path, format!("/{object}"), e.to_string())
    };
    let root = file.root_group().map_err(|e| h5err("", e))?;
    let (_, datasets) = root.member_names().map_err(|e| h5err("", e))?;
    let has = |name: &str| datasets.iter().any(|d| d == name);
    for need in ["tracks", "node_names"] {
        if !has(need) {
            return Err(IoError::hdf5(
                path,
                format!("/{need}"),
                "missing dataset: expected a SLEAP analysis file (tracks, node_names, point_scores, track_occupancy)",
            ));
        }
    }
    let open = |name: &str| -> Result<hdf5_reader::Dataset> {
        let ds = file
            .dataset(&format!("/{name}"))
            .map_err(|e| h5err(name, e))?;
        let n = ds.num_elements().unwrap_or(u64::MAX);
        let size = ds.raw_element_size().map_or(u64::MAX, |s| s as u64);
        check_declared(path, &format!("/{name}"), n, size, limit, n_bytes)?;
        Ok(ds)
    };

    // Node names: unique, non-empty.
    let nodes_ds = open("node_names")?;
    let nodes = nodes_ds
        .read_strings()
        .map_err(|e| h5err("node_names", e))?;
    if nodes.is_empty() {
        return Err(IoError::hdf5(path, "/node_names", "no nodes"));
    }
    for (i, n) in nodes.iter().enumerate() {
        if n.trim().is_empty() {
            return Err(IoError::hdf5(
                path,
                "/node_names",
                format!("node {i} has an empty name"),
            ));
        }
        if nodes[..i].contains(n) {
            return Err(IoError::hdf5(
                path,
                "/node_names",
                format!("node `{n}` appears twice"),
            ));
        }
    }

    let tracks = read_array(
        path,
        &open("tracks")?,
        "tracks",
        &["track", "xy", "node", "frame"],
    )?;
    let (n_tracks, n_nodes, n_frames) =
        (tracks.len("track"), tracks.len("node"), tracks.len("frame"));
    if tracks.len("xy") != 2 {
        return Err(IoError::hdf5(
            path,
            "/tracks",
            format!(
                "the xy axis has length {}, expected 2 (axes {:?}, shape {:?})",
                tracks.len("xy"),
                tracks.axes.names,
                tracks.shape
            ),
        ));
    }
    if n_nodes != nodes.len() as u64 {
        return Err(IoError::hdf5(
            path,
            "/tracks",
            format!(
                "{n_nodes} nodes along the node axis, but /node_names has {} (axes {:?}, shape {:?})",
                nodes.len(),
                tracks.axes.names,
                tracks.shape
            ),
        ));
    }
    if n_tracks == 0 || n_frames == 0 {
        return Err(IoError::hdf5(
            path,
            "/tracks",
            format!("no tracks or no frames (shape {:?})", tracks.shape),
        ));
    }
    if track as u64 >= n_tracks {
        return Err(IoError::hdf5(
            path,
            "/tracks",
            format!(
                "track {track} requested, but the file has {n_tracks} track(s) (numbered from 0)"
            ),
        ));
    }
    let t = track as u64;

    let expect = |name: &str, a: &Array, want: &[(&str, u64)]| -> Result<()> {
        for (axis, n) in want {
            if a.len(axis) != *n {
                return Err(IoError::hdf5(
                    path,
                    format!("/{name}"),
                    format!(
                        "shape {:?} (axes {:?}) does not match /tracks: expected {n} along `{axis}`",
                        a.shape, a.axes.names
                    ),
                ));
            }
        }
        Ok(())
    };
    let scores = if has("point_scores") {
        let a = read_array(
            path,
            &open("point_scores")?,
            "point_scores",
            &["track", "node", "frame"],
        )?;
        expect(
            "point_scores",
            &a,
            &[("track", n_tracks), ("node", n_nodes), ("frame", n_frames)],
        )?;
        Some(a)
    } else {
        None
    };
    let occupancy = if has("track_occupancy") {
        let a = read_array(
            path,
            &open("track_occupancy")?,
            "track_occupancy",
            &["frame", "track"],
        )?;
        expect(
            "track_occupancy",
            &a,
            &[("frame", n_frames), ("track", n_tracks)],
        )?;
        Some(a)
    } else {
        None
    };

    let mut asm = Assembler::new(nodes.len());
    for f in 0..n_frames {
        let frame = f as i64;
        let occupied = match &occupancy {
            Some(o) => o.at(&[("frame", f), ("track", t)]) != 0.0,
            None => (0..n_nodes).any(|n| {
                !tracks
                    .at(&[("track", t), ("xy", 0), ("node", n), ("frame", f)])
                    .is_nan()
            }),
        };
        if !occupied {
            continue;
        }
        let mut cells = Vec::with_capacity(nodes.len());
        for (n, name) in nodes.iter().enumerate() {
            let n = n as u64;
            let at = |what: &str| format!("frame {frame}, track {track}, node `{name}`: {what}");
            let x = tracks.at(&[("track", t), ("xy", 0), ("node", n), ("frame", f)]);
            let y = tracks.at(&[("track", t), ("xy", 1), ("node", n), ("frame", f)]);
            let score = scores
                .as_ref()
                .map(|s| s.at(&[("track", t), ("node", n), ("frame", f)]));
            for (v, what, obj) in [
                (x, "x", "/tracks"),
                (y, "y", "/tracks"),
                (score.unwrap_or(0.0), "score", "/point_scores"),
            ] {
                if v.is_infinite() {
                    return Err(IoError::hdf5(
                        path,
                        obj,
                        at(&format!("non-finite {what} {v}")),
                    ));
                }
            }
            cells.push(match (x.is_nan(), y.is_nan()) {
                (true, true) => None,
                (false, false) => {
                    if let Some(m) = bounds.check(x, y) {
                        return Err(IoError::hdf5(path, "/tracks", at(&m)));
                    }
                    Some(Point2 {
                        x,
                        y,
                        // Confidence-map peaks: may stray slightly outside [0, 1].
                        likelihood: score.filter(|s| !s.is_nan()).map(|s| s.clamp(0.0, 1.0)),
                    })
                }
                _ => {
                    return Err(IoError::hdf5(
                        path,
                        "/tracks",
                        at("only one of x, y is NaN"),
                    ))
                }
            });
        }
        asm.push_row(frame, f, cells);
    }
    let det = asm.finish(path.to_path_buf(), nodes, |f, r1, r2| {
        IoError::hdf5(
            path,
            "/tracks",
            format!("frame {f} appears twice (rows {r1} and {r2})"),
        )
    })?;
    if det.frames.is_empty() {
        return Err(IoError::hdf5(
            path,
            "/track_occupancy",
            format!("track {track} occupies no frame"),
        ));
    }
    Ok(det)
}

/// Reads a numeric dataset whole (floats of 4 or 8 bytes, integers or booleans of any width), with its axes from
/// the `dims` attribute (a JSON list of axis names) or `default` (SLEAP's layout).
fn read_array(
    path: &Path,
    ds: &hdf5_reader::Dataset,
    name: &str,
    default: &[&str],
) -> Result<Array> {
    let obj = format!("/{name}");
    let shape = ds.shape().to_vec();
    let axes = match ds.attribute("dims") {
        Ok(a) => {
            let text = a.read_string().map_err(|e| {
                IoError::hdf5(path, format!("{obj}@dims"), format!("not a string: {e}"))
            })?;
            let names: Vec<String> = serde_json::from_str(&text).map_err(|e| {
                IoError::hdf5(
                    path,
                    format!("{obj}@dims"),
                    format!("expected a JSON list of axis names, found `{text}`: {e}"),
                )
            })?;
            let mut sorted = names.clone();
            sorted.sort();
            let mut want: Vec<String> = default.iter().map(|s| s.to_string()).collect();
            want.sort();
            if sorted != want {
                return Err(IoError::hdf5(
                    path,
                    format!("{obj}@dims"),
                    format!("axes {names:?}, expected the axes {default:?} in some order"),
                ));
            }
            names
        }
        Err(_) => default.iter().map(|s| s.to_string()).collect(),
    };
    if shape.len() != axes.len() {
        return Err(IoError::hdf5(
            path,
            &obj,
            format!(
                "{}-D (shape {shape:?}), expected {}-D with axes {axes:?}",
                shape.len(),
                axes.len()
            ),
        ));
    }
    let count = shape.iter().try_fold(1u64, |a, &n| a.checked_mul(n));
    let Some(count) = count else {
        return Err(IoError::hdf5(
            path,
            &obj,
            format!("shape {shape:?} overflows"),
        ));
    };
    let (size, float, signed) = match ds.dtype() {
        Datatype::FloatingPoint { size, .. } if matches!(size, 4 | 8) => {
            (*size as usize, true, true)
        }
        Datatype::FixedPoint { size, signed, .. } if matches!(size, 1 | 2 | 4 | 8) => {
            (*size as usize, false, *signed)
        }
        Datatype::Enum { base, .. } => match **base {
            Datatype::FixedPoint { size, signed, .. } if matches!(size, 1 | 2 | 4 | 8) => {
                (size as usize, false, signed)
            }
            _ => {
                return Err(IoError::hdf5(
                    path,
                    &obj,
                    "unsupported enumeration base type",
                ));
            }
        },
        other => {
            return Err(IoError::hdf5(
                path,
                &obj,
                format!("expected numbers, found datatype {other:?}"),
            ))
        }
    };
    let bytes = ds
        .read_native_bytes()
        .map_err(|e| IoError::hdf5(path, &obj, e.to_string()))?;
    if bytes.len() as u64 != count.saturating_mul(size as u64) {
        return Err(IoError::hdf5(
            path,
            &obj,
            format!(
                "holds {} bytes, expected {count} elements of {size} bytes (shape {shape:?})",
                bytes.len()
            ),
        ));
    }
    // Native-endian after `read_native_bytes`.
    let values = bytes
        .chunks_exact(size)
        .map(|b| match (float, signed, size) {
            (true, _, 4) => f32::from_ne_bytes([b[0], b[1], b[2], b[3]]) as f64,
            (true, _, _) => f64::from_ne_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]),
            (false, true, 1) => b[0] as i8 as f64,
            (false, false, 1) => b[0] as f64,
            (false, true, 2) => i16::from_ne_bytes([b[0], b[1]]) as f64,
            (false, false, 2) => u16::from_ne_bytes([b[0], b[1]]) as f64,
            (false, true, 4) => i32::from_ne_bytes([b[0], b[1], b[2], b[3]]) as f64,
            (false, false, 4) => u32::from_ne_bytes([b[0], b[1], b[2], b[3]]) as f64,
            (false, true, _) => {
                i64::from_ne_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64
            }
            (false, false, _) => {
                u64::from_ne_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]) as f64
            }
        })
        .collect();
    Ok(Array {
        shape,
        axes: Axes { names: axes },
        values,
    })
}
