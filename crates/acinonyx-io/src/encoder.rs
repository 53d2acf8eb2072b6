//! Rotating cameras: per-frame encoder angles (`encoder/<camera>.csv`) and camera-on-motor mounts
//! (`encoder/mount.json`). Format: docs/rig-format.md.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::csv_formats::read_bytes;
use crate::error::{IoError, Result};
use crate::scene::{kind, parse_json, read_json, Json, ROTATION_TOL};

/// Largest |encoder angle|, rad: the published Int16 ticks span ±32767 counts = ±2.018 rad; anything
/// beyond half a turn is a broken value (the rig's travel is ±60°).
pub const MAX_ENCODER_ANGLE_RAD: f64 = std::f64::consts::PI;

/// Largest |c_CM| component of a mount, m (the calibration bounds it to ±0.1 m).
pub const MAX_LEVER_ARM_M: f64 = 1.0;

/// One camera's per-frame encoder angles (the published convention, rad), frames strictly increasing.
#[derive(Debug, Clone, PartialEq)]
pub struct EncoderAngles {
    /// File it was read from.
    pub path: PathBuf,
    /// Video frame numbers, strictly increasing.
    pub frames: Vec<i64>,
    /// Published encoder angle (ticks · 2π/102000, ticks = −1 × the firmware count) at each frame, rad.
    pub angles: Vec<f64>,
}

impl EncoderAngles {
    /// The angle at a video frame, if listed.
    pub fn at(&self, frame: i64) -> Option<f64> {
        self.frames
            .binary_search(&frame)
            .ok()
            .map(|i| self.angles[i])
    }
}

/// Reads `frame,angle_rad` (docs/rig-format.md).
pub fn read_encoder_csv(path: impl AsRef<Path>) -> Result<EncoderAngles> {
    let path = path.as_ref();
    parse_encoder_csv(path, &read_bytes(path)?)
}

/// [`read_encoder_csv`] of a file's bytes (`path` names it in errors): header with columns `frame` and
/// `angle_rad` (any order, other columns ignored), one row per frame, frames non-negative integers strictly
/// increasing, angles finite with |θ| ≤ [`MAX_ENCODER_ANGLE_RAD`]. Errors give the physical line.
pub fn parse_encoder_csv(path: &Path, bytes: &[u8]) -> Result<EncoderAngles> {
    let mut recs = acinonyx_text::CsvRecords::new(bytes);
    let header = match recs.next() {
        None => {
            return Err(IoError::csv(
                path,
                1,
                None,
                "empty file: expected a header `frame,angle_rad`",
            ))
        }
        Some(r) => r.map_err(|e| IoError::csv(path, e.line, None, e.message))?,
    };
    let find = |name: &str| {
        header
            .fields
            .iter()
            .position(|h| h.trim().eq_ignore_ascii_case(name))
    };
    let (Some(fc), Some(ac)) = (find("frame"), find("angle_rad")) else {
        return Err(IoError::csv(
            path,
            header.line,
            None,
            format!(
                "wrong header `{}`: expected columns frame, angle_rad",
                header.fields.join(",")
            ),
        ));
    };
    let n_cols = header.fields.len();
    let mut out = EncoderAngles {
        path: path.to_path_buf(),
        frames: Vec::new(),
        angles: Vec::new(),
    };
    let mut prev_line = header.line;
    for r in recs {
        let r = r.map_err(|e| IoError::csv(path, e.line, None, e.message))?;
        let line = r.line;
        if r.fields.len() != n_cols {
            return Err(IoError::csv(
                path,
                line,
                None,
                format!(
                    "row has {} fields, the header has {n_cols} (truncated file?)",
                    r.fields.len()
                ),
            ));
        }
        let col = |c: usize, what: &str| Some(format!("column {} ({what})", c + 1));
        let cell = r.fields[fc].trim();
        let frame: i64 = cell.parse().map_err(|_| {
            IoError::csv(
                path,
                line,
                col(fc, "frame"),
                format!("expected an integer video frame number, found `{cell}`"),
            )
        })?;
        if frame < 0 {
            return Err(IoError::csv(
                path,
                line,
                col(fc, "frame"),
                format!("negative frame number {frame} (video frames count from 0)"),
            ));
        }
        if let Some(&last) = out.frames.last() {
            if frame <= last {
                return Err(IoError::csv(
                    path,
                    line,
                    col(fc, "frame"),
                    format!(
                        "frame {frame} after frame {last} (line {prev_line}): frames must be strictly increasing"
                    ),
                ));
            }
        }
        let cell = r.fields[ac].trim();
        let angle = match cell.parse::<f64>() {
            Ok(v) if v.is_finite() && v.abs() <= MAX_ENCODER_ANGLE_RAD => v,
            Ok(v) if v.is_finite() => {
                return Err(IoError::csv(
                    path,
                    line,
                    col(ac, "angle_rad"),
                    format!(
                        "angle {v} rad beyond ±π (expected the published encoder angle in radians)"
                    ),
                ))
            }
            _ => {
                return Err(IoError::csv(
                    path,
                    line,
                    col(ac, "angle_rad"),
                    format!("expected a finite angle in radians, found `{cell}`"),
                ))
            }
        };
        out.frames.push(frame);
        out.angles.push(angle);
        prev_line = line;
    }
    if out.frames.is_empty() {
        return Err(IoError::csv(
            path,
            header.line + 1,
            None,
            "no data rows after the header (truncated file?)",
        ));
    }
    Ok(out)
}

/// One camera's mount as stored in `mount.json` (see docs/rig-format.md).
#[derive(Debug, Clone, PartialEq)]
pub struct MountSpec {
    /// R_CM, camera (at encoder zero) → motor frame, row-major, orthonormal.
    pub r_cm: [[f64; 3]; 3],
    /// c_CM: the motor frame's origin (on the axis) in camera coordinates, m.
    pub c_cm_m: [f64; 3],
}

/// Reads `mount.json`: `{ "<camera>": { "r_cm": 3×3, "c_cm_m": [x, y, z], "sd": … }, … }` (`sd` and other
/// keys are ignored).
pub fn read_mounts(path: impl AsRef<Path>) -> Result<BTreeMap<String, MountSpec>> {
    let path = path.as_ref();
    mounts_from_value(path, &read_json(path)?)
}

/// [`read_mounts`] of a file's text.
pub fn parse_mounts(path: &Path, text: &str) -> Result<BTreeMap<String, MountSpec>> {
    mounts_from_value(path, &parse_json(path, text)?)
}

fn mounts_from_value(path: &Path, v: &Value) -> Result<BTreeMap<String, MountSpec>> {
    let j = Json { path };
    let obj = v.as_object().ok_or_else(|| {
        j.err(
            "<document>",
            format!("expected an object {{camera: mount}}, found {}", kind(v)),
        )
    })?;
    let mut out = BTreeMap::new();
    for (name, m) in obj {
        let f = |s: &str| format!("{name}.{s}");
        let Some(mo) = m.as_object() else {
            return Err(j.err(name, format!("expected an object, found {}", kind(m))));
        };
        let r = mo.get("r_cm").ok_or_else(|| j.err(&f("r_cm"), "missing"))?;
        let r_cm = j.matrix3(r, &f("r_cm"))?;
        let rtr: [[f64; 3]; 3] = std::array::from_fn(|a| {
            std::array::from_fn(|b| (0..3).map(|k| r_cm[k][a] * r_cm[k][b]).sum())
        });
        let err = (0..9)
            .map(|k| (rtr[k / 3][k % 3] - f64::from(u8::from(k / 3 == k % 3))).abs())
            .fold(0.0, f64::max);
        let det = r_cm[0][0] * (r_cm[1][1] * r_cm[2][2] - r_cm[1][2] * r_cm[2][1])
            - r_cm[0][1] * (r_cm[1][0] * r_cm[2][2] - r_cm[1][2] * r_cm[2][0])
            + r_cm[0][2] * (r_cm[1][0] * r_cm[2][1] - r_cm[1][1] * r_cm[2][0]);
        if err > ROTATION_TOL || (det - 1.0).abs() > ROTATION_TOL {
            return Err(j.err(
                &f("r_cm"),
                format!("not a rotation matrix (max|RᵀR − I| = {err:.2e}, det = {det:.6})"),
            ));
        }
        let c = mo
            .get("c_cm_m")
            .ok_or_else(|| j.err(&f("c_cm_m"), "missing"))?;
        let c = j.vector(c, &f("c_cm_m"))?;
        if c.len() != 3 {
            return Err(j.err(
                &f("c_cm_m"),
                format!("expected [x, y, z], found {} elements", c.len()),
            ));
        }
        if let Some(v) = c.iter().find(|v| v.abs() > MAX_LEVER_ARM_M) {
            return Err(j.err(
                &f("c_cm_m"),
                format!("offset {v} m beyond ±{MAX_LEVER_ARM_M} m (expected metres)"),
            ));
        }
        out.insert(
            name.clone(),
            MountSpec {
                r_cm,
                c_cm_m: [c[0], c[1], c[2]],
            },
        );
    }
    Ok(out)
}
