//! AcinoSet scene JSON (`extrinsic_calib/<n>_cam_scene_sba.json`) and the scene-file lookup rule.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::error::{IoError, Result};
use crate::limits::{
    fmt_num, IMAGE_FACTOR, MAX_DISTORTION, MAX_FOCAL_FACTOR, MAX_IMAGE_SIDE, MAX_TRANSLATION_M,
    MIN_FOCAL_FACTOR,
};

/// Tolerance on ‖RRᵀ − I‖ (max abs entry) and |det R − 1|.
pub const ROTATION_TOL: f64 = 1e-6;

/// One camera of a scene, as stored (no interpretation of the distortion model).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneCamera {
    /// Intrinsic matrix K (row-major).
    pub k: [[f64; 3]; 3],
    /// Distortion coefficients (AcinoSet: fisheye k1..k4).
    pub d: Vec<f64>,
    /// World→camera rotation matrix (row-major): X_cam = R·X_world + t.
    pub r: [[f64; 3]; 3],
    /// World→camera translation, m.
    pub t: [f64; 3],
    /// Image size `[width, height]`, px (a scene JSON's one `camera_resolution`; calibration.toml's per-camera
    /// `size`).
    pub resolution: [u32; 2],
    /// The lens model the file states: `Some(true)` fisheye, `Some(false)` pinhole (calibration.toml's
    /// `fisheye` flag or aniposelib's default), `None` = by the number of coefficients (AcinoSet: 4 = fisheye).
    pub fisheye: Option<bool>,
}

/// A multi-camera calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// File it was read from.
    pub path: PathBuf,
    /// Image size `[width, height]` in pixels (`camera_resolution`; for a calibration.toml the first camera's,
    /// each camera's own is [`SceneCamera::resolution`]).
    pub resolution: [u32; 2],
    /// Cameras; index i ↔ `cam{i+1}` (or ↔ `names[i]`).
    pub cameras: Vec<SceneCamera>,
    /// The cameras' names when the file gives them (calibration.toml's `name` entries), in camera order.
    pub names: Option<Vec<String>>,
}

/// Parses a JSON file into a value (UTF-8, with or without a byte-order mark); syntax errors report the
/// physical line and column.
pub(crate) fn read_json(path: &Path) -> Result<Value> {
    let text = acinonyx_text::read_text(path).map_err(|e| text_error(path, e))?;
    parse_json(path, &text)
}

/// A text-reading error as an [`IoError`].
pub(crate) fn text_error(path: &Path, e: acinonyx_text::TextError) -> IoError {
    match e {
        acinonyx_text::TextError::Io { source, .. } => IoError::io(path, source),
        acinonyx_text::TextError::Utf8 { line, .. } => IoError::field(
            path,
            "<document>",
            format!("line {line}: invalid UTF-8 (expected UTF-8 text)"),
        ),
        acinonyx_text::TextError::NotAFile { .. } => {
            IoError::trial(path, "is not a file (a folder?): expected a JSON file")
        }
    }
}

/// Parses JSON text (a leading byte-order mark is ignored); `path` names the file in errors.
pub(crate) fn parse_json(path: &Path, text: &str) -> Result<Value> {
    let text = text.strip_prefix(acinonyx_text::BOM).unwrap_or(text);
    serde_json::from_str(text).map_err(|e| {
        let hint = if text.contains("NaN") || text.contains("Infinity") {
            " (NaN/Infinity are not valid JSON numbers)"
        } else {
            ""
        };
        let index = acinonyx_text::LineIndex::new(text.as_bytes());
        let (line, column) = acinonyx_text::json_line(text, &index, e.line(), e.column());
        let what = e.to_string();
        let what = what.split(" at line ").next().unwrap_or(&what);
        IoError::field(
            path,
            "<document>",
            format!("invalid JSON at line {line}, column {column}: {what}{hint}"),
        )
    })
}

/// Field-path aware accessors over a JSON value.
pub(crate) struct Json<'a> {
    pub(crate) path: &'a Path,
}

impl Json<'_> {
    pub(crate) fn err(&self, field: &str, msg: impl Into<String>) -> IoError {
        IoError::field(self.path, field, msg)
    }

    pub(crate) fn number(&self, v: &Value, field: &str) -> Result<f64> {
        match v.as_f64() {
            Some(x) if x.is_finite() => Ok(x),
            Some(_) => Err(self.err(field, "non-finite number")),
            None => Err(self.err(field, format!("expected a number, found {}", kind(v)))),
        }
    }

    pub(crate) fn array<'v>(&self, v: &'v Value, field: &str) -> Result<&'v [Value]> {
        v.as_array()
            .map(Vec::as_slice)
            .ok_or_else(|| self.err(field, format!("expected an array, found {}", kind(v))))
    }

    /// A vector of numbers, flat `[a, b, …]` or nested column `[[a], [b], …]`.
    pub(crate) fn vector(&self, v: &Value, field: &str) -> Result<Vec<f64>> {
        self.array(v, field)?
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let f = format!("{field}[{i}]");
                match e {
                    Value::Array(inner) if inner.len() == 1 => {
                        self.number(&inner[0], &format!("{f}[0]"))
                    }
                    Value::Array(inner) => Err(self.err(
                        &f,
                        format!(
                            "expected a number or a 1-element array, found {} elements",
                            inner.len()
                        ),
                    )),
                    other => self.number(other, &f),
                }
            })
            .collect()
    }

    pub(crate) fn matrix3(&self, v: &Value, field: &str) -> Result<[[f64; 3]; 3]> {
        let rows = self.array(v, field)?;
        if rows.len() != 3 {
            return Err(self.err(field, format!("expected 3×3, found {} rows", rows.len())));
        }
        let mut m = [[0.0; 3]; 3];
        for (i, row) in rows.iter().enumerate() {
            let f = format!("{field}[{i}]");
            let cells = self.array(row, &f)?;
            if cells.len() != 3 {
                return Err(self.err(&f, format!("expected 3 columns, found {}", cells.len())));
            }
            for (j, c) in cells.iter().enumerate() {
                m[i][j] = self.number(c, &format!("{f}[{j}]"))?;
            }
        }
        Ok(m)
    }

    pub(crate) fn positive_u32(&self, v: &Value, field: &str) -> Result<u32> {
        match v.as_u64() {
            Some(n) if n > 0 && n <= MAX_IMAGE_SIDE as u64 => Ok(n as u32),
            _ => Err(self.err(
                field,
                format!("expected a positive integer of at most {MAX_IMAGE_SIDE} px, found {v}"),
            )),
        }
    }

    pub(crate) fn size2(&self, v: &Value, field: &str) -> Result<[u32; 2]> {
        let a = self.array(v, field)?;
        if a.len() != 2 {
            return Err(self.err(
                field,
                format!("expected [width, height], found {} elements", a.len()),
            ));
        }
        Ok([
            self.positive_u32(&a[0], &format!("{field}[0]"))?,
            self.positive_u32(&a[1], &format!("{field}[1]"))?,
        ])
    }
}

pub(crate) fn kind(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    }
}

/// Reads and validates an AcinoSet scene JSON: `camera_resolution [w, h]`, `cameras[i].{k 3×3, d (4×1 nested
/// or flat; 4 or 5 coefficients), r 3×3 orthonormal with det +1 (within [`ROTATION_TOL`]), t (3×1 nested or
/// flat)}`. `timestamp` / `created_timestamp` and other keys are ignored.
pub fn read_scene(path: impl AsRef<Path>) -> Result<Scene> {
    let path = path.as_ref();
    let doc = read_json(path)?;
    scene_from_json(path, doc)
}

/// [`read_scene`] of a file's text (`path` names it in errors).
pub fn parse_scene(path: &Path, text: &str) -> Result<Scene> {
    scene_from_json(path, parse_json(path, text)?)
}

/// A scene from a JSON value in the scene file's layout (`camera_resolution`, `cameras[i].{k, d, r, t}`),
/// validated as [`parse_scene`] validates a file; errors name `path` and the field. For calibrations that
/// come from memory (the Python package's camera dictionaries) rather than from a file.
pub fn scene_from_json(path: &Path, doc: Value) -> Result<Scene> {
    let j = Json { path };
    let obj = doc.as_object().ok_or_else(|| {
        j.err(
            "<document>",
            format!("expected an object, found {}", kind(&doc)),
        )
    })?;
    let get = |key: &str| obj.get(key).ok_or_else(|| j.err(key, "missing"));
    let resolution = j.size2(get("camera_resolution")?, "camera_resolution")?;
    let cams = j.array(get("cameras")?, "cameras")?;
    if cams.is_empty() {
        return Err(j.err("cameras", "no cameras"));
    }
    let mut cameras = Vec::with_capacity(cams.len());
    for (i, c) in cams.iter().enumerate() {
        let base = format!("cameras[{i}]");
        let co = c
            .as_object()
            .ok_or_else(|| j.err(&base, format!("expected an object, found {}", kind(c))))?;
        let field = |key: &str| {
            let f = format!("{base}.{key}");
            co.get(key)
                .map(|v| (v, f.clone()))
                .ok_or_else(|| j.err(&f, "missing"))
        };
        let (v, f) = field("k")?;
        let k = j.matrix3(v, &f)?;
        if !(k[0][0] > 0.0 && k[1][1] > 0.0) {
            return Err(j.err(
                &f,
                format!(
                    "focal lengths must be positive, found fx={}, fy={}",
                    k[0][0], k[1][1]
                ),
            ));
        }
        let side = resolution[0].max(resolution[1]) as f64;
        let (f_lo, f_hi) = (MIN_FOCAL_FACTOR * side, MAX_FOCAL_FACTOR * side);
        if !(k[0][0] >= f_lo && k[0][0] <= f_hi && k[1][1] >= f_lo && k[1][1] <= f_hi) {
            return Err(j.err(
                &f,
                format!(
                    "focal lengths fx={}, fy={} px outside [{f_lo}, {f_hi}] ({MIN_FOCAL_FACTOR}–{MAX_FOCAL_FACTOR} × the image's larger side)",
                    fmt_num(k[0][0]),
                    fmt_num(k[1][1])
                ),
            ));
        }
        let [w, h] = resolution.map(|v| v as f64);
        if k[0][2].abs() > IMAGE_FACTOR * w
            || k[1][2].abs() > IMAGE_FACTOR * h
            || k[0][1].abs() > IMAGE_FACTOR * side
        {
            return Err(j.err(
                &f,
                format!(
                    "principal point ({}, {}) or skew {} lies far outside the image (at most {IMAGE_FACTOR} × the image size)",
                    fmt_num(k[0][2]),
                    fmt_num(k[1][2]),
                    fmt_num(k[0][1])
                ),
            ));
        }
        let off = [k[1][0], k[2][0], k[2][1], k[2][2] - 1.0];
        if off.iter().any(|v| v.abs() > 1e-9) {
            return Err(j.err(
                &f,
                "expected an intrinsic matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]]",
            ));
        }
        let (v, f) = field("d")?;
        let d = j.vector(v, &f)?;
        if !(d.len() == 4 || d.len() == 5) {
            return Err(j.err(
                &f,
                format!(
                    "expected 4 (fisheye k1..k4) or 5 coefficients, found {}",
                    d.len()
                ),
            ));
        }
        if let Some(c) = d.iter().find(|c| c.abs() > MAX_DISTORTION) {
            return Err(j.err(
                &f,
                format!(
                    "distortion coefficient {} outside ±{MAX_DISTORTION}",
                    fmt_num(*c)
                ),
            ));
        }
        let (v, f) = field("r")?;
        let r = j.matrix3(v, &f)?;
        check_rotation(&r).map_err(|m| j.err(&f, m))?;
        let (v, f) = field("t")?;
        let t = j.vector(v, &f)?;
        let t: [f64; 3] = t
            .try_into()
            .map_err(|t: Vec<f64>| j.err(&f, format!("expected 3 elements, found {}", t.len())))?;
        if let Some(c) = t.iter().find(|c| c.abs() > MAX_TRANSLATION_M) {
            return Err(j.err(
                &f,
                format!(
                    "translation component {} m: the camera would be more than {MAX_TRANSLATION_M} m from the world origin",
                    fmt_num(*c)
                ),
            ));
        }
        cameras.push(SceneCamera {
            k,
            d,
            r,
            t,
            resolution,
            fisheye: None,
        });
    }
    Ok(Scene {
        path: path.to_path_buf(),
        resolution,
        cameras,
        names: None,
    })
}

pub(crate) fn check_rotation(r: &[[f64; 3]; 3]) -> std::result::Result<(), String> {
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for k in 0..3 {
            let dot: f64 = (0..3).map(|j| r[i][j] * r[k][j]).sum();
            let target = if i == k { 1.0 } else { 0.0 };
            worst = worst.max((dot - target).abs());
        }
    }
    let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
        - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
        + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
    if worst > ROTATION_TOL {
        return Err(format!(
            "not orthonormal: max |R·Rᵀ − I| = {worst:.3e} > {ROTATION_TOL:e}"
        ));
    }
    if (det - 1.0).abs() > ROTATION_TOL {
        return Err(format!("not a rotation: det R = {det:.9} (expected +1)"));
    }
    Ok(())
}

/// Finds the scene file of a trial the AcinoSet way: look in `<dir>/extrinsic_calib/`, then in
/// `extrinsic_calib/` of each parent folder; the nearest folder with a match wins. Within one folder the
/// preference is `<n>_cam_scene_sba.json`, then `<n>_cam_scene*.json`, then any `[1-9]_cam_scene*.json`
/// (for several matches of a tier: names containing `_sba` first, then by name). With `n_cameras = None`
/// only the last tier applies. The error lists every folder searched.
pub fn find_scene(trial_dir: impl AsRef<Path>, n_cameras: Option<usize>) -> Result<PathBuf> {
    let trial_dir = trial_dir.as_ref();
    let start = std::path::absolute(trial_dir).unwrap_or_else(|_| trial_dir.to_path_buf());
    let mut searched = Vec::new();
    for dir in start.ancestors() {
        let calib = dir.join("extrinsic_calib");
        searched.push(calib.display().to_string());
        let Ok(entries) = std::fs::read_dir(&calib) else {
            continue;
        };
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter(|e| e.path().is_file())
            .filter_map(|e| e.file_name().into_string().ok())
            .collect();
        names.sort();
        if let Some(best) = pick_scene(&names, n_cameras) {
            return Ok(calib.join(best));
        }
    }
    let want = match n_cameras {
        Some(n) => format!("{n}_cam_scene*.json or [1-9]_cam_scene*.json"),
        None => "[1-9]_cam_scene*.json".into(),
    };
    Err(IoError::trial(
        trial_dir,
        format!(
            "no scene file ({want}) found; searched: {}",
            searched.join(", ")
        ),
    ))
}

fn pick_scene(sorted_names: &[String], n: Option<usize>) -> Option<String> {
    let is_scene = |name: &str, prefix: &str| name.starts_with(prefix) && name.ends_with(".json");
    let mut tiers: Vec<Vec<&String>> = Vec::new();
    if let Some(n) = n {
        let exact = format!("{n}_cam_scene_sba.json");
        tiers.push(sorted_names.iter().filter(|s| **s == exact).collect());
        let prefix = format!("{n}_cam_scene");
        tiers.push(
            sorted_names
                .iter()
                .filter(|s| is_scene(s, &prefix))
                .collect(),
        );
    }
    tiers.push(
        sorted_names
            .iter()
            .filter(|s| {
                let b = s.as_bytes();
                b.len() > 1 && (b'1'..=b'9').contains(&b[0]) && is_scene(&s[1..], "_cam_scene")
            })
            .collect(),
    );
    tiers.into_iter().find(|t| !t.is_empty()).map(|mut t| {
        t.sort_by_key(|s| (!s.contains("_sba"), s.as_str()));
        t[0].clone()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pick_scene_tiers() {
        let names = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        let all = names(&[
            "3_cam_scene.json",
            "6_cam_scene.json",
            "6_cam_scene_sba.json",
            "notes.txt",
        ]);
        assert_eq!(pick_scene(&all, Some(6)).unwrap(), "6_cam_scene_sba.json");
        assert_eq!(pick_scene(&all, Some(3)).unwrap(), "3_cam_scene.json");
        assert_eq!(pick_scene(&all, None).unwrap(), "6_cam_scene_sba.json");
        assert_eq!(pick_scene(&all, Some(4)).unwrap(), "6_cam_scene_sba.json");
        assert_eq!(
            pick_scene(&names(&["10_cam_scene.json", "x.json"]), None),
            None
        );
        assert_eq!(
            pick_scene(
                &names(&["6_cam_scene_v2.json", "6_cam_scene.json"]),
                Some(6)
            )
            .unwrap(),
            "6_cam_scene.json"
        );
    }

    #[test]
    fn rotation_check() {
        let id = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(check_rotation(&id).is_ok());
        let refl = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, -1.0]];
        assert!(check_rotation(&refl).unwrap_err().contains("det"));
        let skew = [[1.0, 1e-3, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        assert!(check_rotation(&skew).unwrap_err().contains("orthonormal"));
    }
}
