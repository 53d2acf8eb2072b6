//! Anipose / aniposelib `calibration.toml`, also Pose2Sim's calibration (same schema plus a per-camera `fisheye`
//! flag), ecosystem.md §1, read into a [`Scene`] and written from one.
//!
//! One table per camera (`[cam_0]`, `[cam_1]`, …; every table except `[metadata]` is a camera, ordered by
//! table name with numeric parts compared as numbers) with `name`, `size = [w, h]`, `matrix` (3×3 K),
//! `distortions`, `rotation` (Rodrigues vector, world→camera), `translation`, and optionally
//! `fisheye = true|false`. The translation unit is whatever the calibration board used (mm in Anipose's
//! examples, m in Pose2Sim), so the caller states it ([`CalibrationUnits`]); a [`Scene`] carries metres. The
//! values are held to the same limits of physical sense as a scene JSON.

use std::path::{Path, PathBuf};

use acinonyx_camera::rodrigues::{matrix_to_rvec, rvec_to_matrix};
use toml::{Table, Value};

use crate::error::{IoError, Result};
use crate::limits::{
    fmt_num, IMAGE_FACTOR, MAX_DISTORTION, MAX_FOCAL_FACTOR, MAX_IMAGE_SIDE, MAX_TRANSLATION_M,
    MIN_FOCAL_FACTOR,
};
use crate::scene::{check_rotation, text_error, Scene, SceneCamera};

/// The length unit of a calibration.toml's translations: the unit of the calibration board's square size.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum CalibrationUnits {
    /// Millimetres: Anipose's convention (its documentation and example projects give the board in mm), so
    /// the default.
    #[default]
    Mm,
    /// Metres: what Pose2Sim writes.
    M,
}

impl CalibrationUnits {
    /// Metres per unit.
    pub fn metres(self) -> f64 {
        match self {
            CalibrationUnits::Mm => 1e-3,
            CalibrationUnits::M => 1.0,
        }
    }

    /// `mm` or `m`.
    pub fn name(self) -> &'static str {
        match self {
            CalibrationUnits::Mm => "mm",
            CalibrationUnits::M => "m",
        }
    }
}

/// Largest magnitude of any number in a calibration file (pixels, or translations in the file's unit, e.g.
/// 1e7 mm = 10 km): beyond it a value is broken, not physical.
pub const MAX_CALIBRATION_VALUE: f64 = 1e7;

/// Reads a `calibration.toml` (translations in `units`) into a [`Scene`] with the cameras' names.
pub fn read_calibration(path: impl AsRef<Path>, units: CalibrationUnits) -> Result<Scene> {
    let path = path.as_ref();
    let text = acinonyx_text::read_text(path).map_err(|e| text_error(path, e))?;
    parse_calibration(path, &text, units)
}

/// A field error of table `key`.
struct Cam<'a> {
    path: &'a Path,
    key: &'a str,
}

impl Cam<'_> {
    fn err(&self, field: &str, msg: impl Into<String>) -> IoError {
        IoError::field(self.path, format!("[{}].{field}", self.key), msg)
    }

    fn num(&self, v: &Value, field: &str) -> Result<f64> {
        let x = match v {
            Value::Float(f) => *f,
            Value::Integer(i) => *i as f64,
            other => {
                return Err(self.err(
                    field,
                    format!("expected a number, found {}", other.type_str()),
                ))
            }
        };
        if !x.is_finite() || x.abs() > MAX_CALIBRATION_VALUE {
            return Err(self.err(
                field,
                format!(
                    "{} is not a finite number within ±{MAX_CALIBRATION_VALUE:e}",
                    fmt_num(x)
                ),
            ));
        }
        Ok(x)
    }

    fn nums(&self, v: Option<&Value>, field: &str) -> Result<Vec<f64>> {
        match v {
            Some(Value::Array(a)) => a
                .iter()
                .enumerate()
                .map(|(i, x)| self.num(x, &format!("{field}[{i}]")))
                .collect(),
            Some(other) => Err(self.err(
                field,
                format!("expected an array, found {}", other.type_str()),
            )),
            None => Err(self.err(field, "missing")),
        }
    }

    fn fixed<const N: usize>(&self, v: Option<&Value>, field: &str) -> Result<[f64; N]> {
        let x = self.nums(v, field)?;
        x.try_into().map_err(|x: Vec<f64>| {
            self.err(field, format!("expected {N} numbers, found {}", x.len()))
        })
    }

    fn matrix3(&self, v: Option<&Value>, field: &str) -> Result<[[f64; 3]; 3]> {
        let rows = match v {
            Some(Value::Array(rows)) if rows.len() == 3 => rows,
            None => return Err(self.err(field, "missing")),
            _ => return Err(self.err(field, "expected a 3×3 array of arrays")),
        };
        let mut k = [[0.0; 3]; 3];
        for (i, row) in rows.iter().enumerate() {
            k[i] = self.fixed(Some(row), &format!("{field}[{i}]"))?;
        }
        Ok(k)
    }
}

/// Natural order of table names: digit runs compare as numbers ("cam_2" < "cam_10").
fn natural_key(s: &str) -> Vec<(String, u64)> {
    let mut out = Vec::new();
    let mut text = String::new();
    let mut chars = s.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_ascii_digit() {
            let mut n = 0u64;
            while let Some(d) = chars.peek().and_then(|c| c.to_digit(10)) {
                n = n.saturating_mul(10).saturating_add(d as u64);
                chars.next();
            }
            out.push((std::mem::take(&mut text), n));
        } else {
            text.push(c);
            chars.next();
        }
    }
    out.push((text, u64::MAX));
    out
}

/// [`read_calibration`] of a file's text (`path` names it in errors). A camera without `fisheye` is a pinhole
/// camera, as aniposelib reads it; 4 pinhole coefficients (k1, k2, p1, p2) get k3 = 0.
pub fn parse_calibration(path: &Path, text: &str, units: CalibrationUnits) -> Result<Scene> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let table: Table = text.parse().map_err(|e: toml::de::Error| {
        let index = acinonyx_text::LineIndex::new(text.as_bytes());
        let line = e.span().map_or(1, |s| index.line(s.start));
        IoError::field(
            path,
            "<document>",
            format!("line {line}: not valid TOML: {}", e.message()),
        )
    })?;
    let mut keys: Vec<&String> = table
        .iter()
        .filter(|(k, v)| k.as_str() != "metadata" && v.is_table())
        .map(|(k, _)| k)
        .collect();
    keys.sort_by_cached_key(|k| natural_key(k));
    if keys.is_empty() {
        return Err(IoError::field(
            path,
            "<document>",
            "no camera tables (expected [cam_0], [cam_1], … with name, size, matrix, distortions, rotation, translation)",
        ));
    }
    let mut cameras = Vec::with_capacity(keys.len());
    let mut names: Vec<String> = Vec::with_capacity(keys.len());
    for key in keys {
        let Some(c) = table[key].as_table() else {
            continue;
        };
        let cam = Cam { path, key };
        let name = match c.get("name") {
            Some(Value::String(s)) if !s.trim().is_empty() => s.clone(),
            Some(Value::String(_)) => return Err(cam.err("name", "empty name")),
            Some(v) => {
                return Err(cam.err("name", format!("expected a string, found {}", v.type_str())))
            }
            None => key.clone(),
        };
        if names.contains(&name) {
            return Err(cam.err(
                "name",
                format!("`{name}` names two cameras: each camera's `name` must be unique (the detections files are matched to it)"),
            ));
        }
        let size: [f64; 2] = cam.fixed(c.get("size"), "size")?;
        let [w, h] = size.map(|s| {
            if s.fract() == 0.0 && s >= 1.0 && s <= MAX_IMAGE_SIDE as f64 {
                s as u32
            } else {
                0
            }
        });
        if w == 0 || h == 0 {
            return Err(cam.err(
                "size",
                format!(
                    "expected [width, height] in whole pixels from 1 to {MAX_IMAGE_SIDE}, found [{}, {}]",
                    fmt_num(size[0]),
                    fmt_num(size[1])
                ),
            ));
        }
        let k = cam.matrix3(c.get("matrix"), "matrix")?;
        let side = w.max(h) as f64;
        let (f_lo, f_hi) = (MIN_FOCAL_FACTOR * side, MAX_FOCAL_FACTOR * side);
        if !(k[0][0] >= f_lo && k[0][0] <= f_hi && k[1][1] >= f_lo && k[1][1] <= f_hi) {
            return Err(cam.err(
                "matrix",
                format!(
                    "focal lengths fx={}, fy={} px outside [{f_lo}, {f_hi}] ({MIN_FOCAL_FACTOR}–{MAX_FOCAL_FACTOR} × the image's larger side)",
                    fmt_num(k[0][0]),
                    fmt_num(k[1][1])
                ),
            ));
        }
        if k[0][2].abs() > IMAGE_FACTOR * w as f64 || k[1][2].abs() > IMAGE_FACTOR * h as f64 {
            return Err(cam.err(
                "matrix",
                format!(
                    "principal point ({}, {}) lies far outside the image (at most {IMAGE_FACTOR} × the image size)",
                    fmt_num(k[0][2]),
                    fmt_num(k[1][2])
                ),
            ));
        }
        let fisheye = match c.get("fisheye") {
            Some(Value::Boolean(b)) => *b,
            Some(v) => {
                return Err(cam.err(
                    "fisheye",
                    format!("expected true or false, found {}", v.type_str()),
                ))
            }
            None => false,
        };
        let mut d = cam.nums(c.get("distortions"), "distortions")?;
        match (fisheye, d.len()) {
            (true, 4) | (false, 5) => {}
            (false, 4) => d.push(0.0),
            (false, 0) => d = vec![0.0; 5],
            (true, n) => {
                return Err(cam.err(
                    "distortions",
                    format!("{n} coefficients: a fisheye camera has 4 (k1, k2, k3, k4)"),
                ))
            }
            (false, n) => {
                return Err(cam.err(
                    "distortions",
                    format!("{n} coefficients: a pinhole camera has 4 or 5 (k1, k2, p1, p2[, k3]); set `fisheye = true` for 4 fisheye coefficients"),
                ))
            }
        }
        if let Some(x) = d.iter().find(|x| x.abs() > MAX_DISTORTION) {
            return Err(cam.err(
                "distortions",
                format!(
                    "distortion coefficient {} outside ±{MAX_DISTORTION}",
                    fmt_num(*x)
                ),
            ));
        }
        let rvec: [f64; 3] = cam.fixed(c.get("rotation"), "rotation")?;
        let r = rvec_to_matrix(rvec);
        check_rotation(&r).map_err(|m| cam.err("rotation", m))?;
        let t_file: [f64; 3] = cam.fixed(c.get("translation"), "translation")?;
        let t = t_file.map(|x| x * units.metres());
        if let Some(x) = t.iter().find(|x| x.abs() > MAX_TRANSLATION_M) {
            return Err(cam.err(
                "translation",
                format!(
                    "component {} m (the file's values read as {}; see the calibration units option): the camera would \
                     be more than {MAX_TRANSLATION_M} m from the world origin",
                    fmt_num(*x),
                    units.name()
                ),
            ));
        }
        names.push(name);
        cameras.push(SceneCamera {
            k,
            d,
            r,
            t,
            resolution: [w, h],
            fisheye: Some(fisheye),
        });
    }
    Ok(Scene {
        path: path.to_path_buf(),
        resolution: cameras[0].resolution,
        cameras,
        names: Some(names),
    })
}

/// A scene as `calibration.toml` text: tables `cam_0`, `cam_1`, … in camera order (zero-padded from 11 cameras
/// on, so that aniposelib's lexicographic order is the same), named by `names` (else `cam<k>`), translations in
/// `units`, `fisheye = true|false` on every camera (a camera whose model the scene leaves open is fisheye with 4
/// coefficients, as AcinoSet's scenes are).
pub fn write_calibration(scene: &Scene, units: CalibrationUnits) -> String {
    let arr = |x: &[f64]| Value::Array(x.iter().map(|&v| Value::Float(v)).collect());
    let mut root = Table::new();
    let width = scene.cameras.len().saturating_sub(1).to_string().len();
    for (i, cam) in scene.cameras.iter().enumerate() {
        let name = scene
            .names
            .as_ref()
            .and_then(|n| n.get(i).cloned())
            .unwrap_or_else(|| format!("cam{}", i + 1));
        let mut t = Table::new();
        t.insert("name".into(), Value::String(name));
        t.insert(
            "size".into(),
            Value::Array(
                cam.resolution
                    .iter()
                    .map(|&s| Value::Integer(s.into()))
                    .collect(),
            ),
        );
        t.insert(
            "matrix".into(),
            Value::Array(cam.k.iter().map(|r| arr(r)).collect()),
        );
        t.insert("distortions".into(), arr(&cam.d));
        t.insert("rotation".into(), arr(&matrix_to_rvec(&cam.r)));
        t.insert(
            "translation".into(),
            arr(&cam.t.map(|x| x / units.metres())),
        );
        let fisheye = cam.fisheye.unwrap_or(cam.d.len() == 4);
        t.insert("fisheye".into(), Value::Boolean(fisheye));
        root.insert(format!("cam_{i:0width$}"), Value::Table(t));
    }
    let mut meta = Table::new();
    meta.insert("written_by".into(), Value::String("acinonyx".into()));
    root.insert("metadata".into(), Value::Table(meta));
    toml::to_string(&root).unwrap_or_default()
}

/// Whether a path names a calibration.toml-style file (`.toml`).
pub fn is_calibration_toml(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
}

/// Anipose's lookup of a trial's calibration: `calibration.toml` in the folder or its `calibration/`
/// subfolder, then the same in each parent folder (the nearest wins). `None` when there is none.
pub fn find_calibration(trial_dir: impl AsRef<Path>) -> Option<PathBuf> {
    let trial_dir = trial_dir.as_ref();
    let start = std::path::absolute(trial_dir).unwrap_or_else(|_| trial_dir.to_path_buf());
    for dir in start.ancestors() {
        for p in [
            dir.join("calibration.toml"),
            dir.join("calibration").join("calibration.toml"),
        ] {
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const TOML: &str = r#"
[cam_0]
name = "cam1"
size = [1920, 1080]
matrix = [[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]
distortions = [0.01, -0.02, 0.0, 0.0, 0.0]
rotation = [0.1, -0.2, 0.3]
translation = [100.0, -250.0, 3000.0]

[cam_1]
name = "cam2"
size = [1280, 720]
matrix = [[800.0, 0.0, 640.0], [0.0, 800.0, 360.0], [0.0, 0.0, 1.0]]
distortions = [0.01, -0.02, 0.001, 0.002]
rotation = [0.0, 0.5, 0.0]
translation = [-1.0, 0.0, 2.5]
fisheye = false

[metadata]
adjusted = false
"#;

    #[test]
    fn units_names_sizes_and_models() {
        let s = parse_calibration(Path::new("c.toml"), TOML, CalibrationUnits::Mm).unwrap();
        assert_eq!(s.names.as_deref().unwrap(), ["cam1", "cam2"]);
        assert_eq!(s.cameras[0].t, [0.1, -0.25, 3.0]);
        assert_eq!(s.cameras[1].resolution, [1280, 720]);
        assert_eq!(s.cameras[1].fisheye, Some(false));
        assert_eq!(s.cameras[1].d.len(), 5, "4 pinhole coefficients get k3 = 0");
        let m = parse_calibration(Path::new("c.toml"), TOML, CalibrationUnits::M).unwrap();
        assert_eq!(m.cameras[1].t, [-1.0, 0.0, 2.5]);
        let fish = TOML.replace("fisheye = false", "fisheye = true");
        let f = parse_calibration(Path::new("c.toml"), &fish, CalibrationUnits::M).unwrap();
        assert_eq!(
            (f.cameras[1].fisheye, f.cameras[1].d.len()),
            (Some(true), 4)
        );
    }

    #[test]
    fn table_order_is_natural() {
        let mut text = String::new();
        for i in [10, 2, 0, 1] {
            text += &format!(
                "[cam_{i}]\nname = \"C{i}\"\nsize = [ 1920, 1080,]\nmatrix = [ [ 1500.0, 0.0, 960], [ 0.0, 1500.0, 540.0,], [ 0, 0, 1],]\n\
                 distortions = [ -0.1, 0.01, 0.0, 0.0, 0.0,]\nrotation = [ 0.0, {}, 0.0,]\ntranslation = [ 100.0, 0, 2000.0,]\n\n",
                0.1 * i as f64
            );
        }
        text += "[metadata]\nadjusted = true\nerror = 0.42\n";
        let s = parse_calibration(Path::new("c.toml"), &text, CalibrationUnits::Mm).unwrap();
        assert_eq!(s.names.unwrap(), ["C0", "C1", "C2", "C10"]);
        assert_eq!(s.cameras[0].t, [0.1, 0.0, 2.0]);
    }

    #[test]
    fn write_read_round_trip() {
        let s = parse_calibration(Path::new("c.toml"), TOML, CalibrationUnits::Mm).unwrap();
        for units in [CalibrationUnits::Mm, CalibrationUnits::M] {
            let text = write_calibration(&s, units);
            let back = parse_calibration(Path::new("w.toml"), &text, units).unwrap();
            assert_eq!(back.names, s.names);
            for (a, b) in s.cameras.iter().zip(&back.cameras) {
                assert_eq!(
                    (a.k, &a.d, a.resolution, a.fisheye),
                    (b.k, &b.d, b.resolution, b.fisheye)
                );
                for i in 0..3 {
                    assert!((a.t[i] - b.t[i]).abs() < 1e-12);
                    for j in 0..3 {
                        assert!((a.r[i][j] - b.r[i][j]).abs() < 1e-12);
                    }
                }
            }
        }
    }

    #[test]
    fn errors_name_file_and_field() {
        let e = |text: &str, units| {
            parse_calibration(Path::new("c.toml"), text, units)
                .unwrap_err()
                .to_string()
        };
        let bad = TOML.replace("[1000.0, 0.0, 960.0]", "[1000.0, 0.0]");
        let m = e(&bad, CalibrationUnits::Mm);
        assert!(
            m.contains("c.toml") && m.contains("[cam_0].matrix[0]"),
            "{m}"
        );
        let far = TOML.replace("3000.0]", "3.0e6]");
        let m = e(&far, CalibrationUnits::M);
        assert!(m.contains("[cam_0].translation"), "{m}");
        assert!(parse_calibration(Path::new("c.toml"), &far, CalibrationUnits::Mm).is_ok());
        let dup = TOML.replace("name = \"cam2\"", "name = \"cam1\"");
        assert!(e(&dup, CalibrationUnits::Mm).contains("[cam_1].name"));
        let m = e(
            "[cam_0]\nname = \"a\"\n[cam_1\nname=1",
            CalibrationUnits::Mm,
        );
        assert!(m.contains("<document>") && m.contains("line 3"), "{m}");
        let m = e(
            &TOML.replace("translation = [-1.0, 0.0, 2.5]\n", ""),
            CalibrationUnits::Mm,
        );
        assert!(
            m.contains("[cam_1].translation") && m.contains("missing"),
            "{m}"
        );
        let m = e(
            &TOML.replace("fisheye = false", "fisheye = 1"),
            CalibrationUnits::Mm,
        );
        assert!(m.contains("[cam_1].fisheye"), "{m}");
        let m = e(
            &TOML
                .replace("fisheye = false", "fisheye = true")
                .replace("0.001, 0.002]", "0.001, 0.002, 0.0]"),
            CalibrationUnits::Mm,
        );
        assert!(m.contains("[cam_1].distortions"), "{m}");
        assert!(e("[metadata]\nx = 1\n", CalibrationUnits::M).contains("no camera tables"));
        let m = e(
            &TOML.replace("[1920, 1080]", "[1920.5, 1080]"),
            CalibrationUnits::Mm,
        );
        assert!(m.contains("[cam_0].size"), "{m}");
    }
}
