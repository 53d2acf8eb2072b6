//! Anipose / aniposelib `calibration.toml`, also Pose2Sim's calibration (same schema plus a per-camera `fisheye`
//! flag), read into a [`Scene`]: the file is parsed and validated by [`acinonyx_camera::anipose`], the
//! translations are converted to metres by the stated [`CalibrationUnits`], and the values are held to the same
//! limits of physical sense as a scene JSON.

use std::path::{Path, PathBuf};

use acinonyx_camera::{anipose, Distortion, ModelHint, Pose};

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
    /// the default for an Anipose project.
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

/// Reads a `calibration.toml` (translations in `units`) into a [`Scene`] with the cameras' names.
pub fn read_calibration(path: impl AsRef<Path>, units: CalibrationUnits) -> Result<Scene> {
    let path = path.as_ref();
    let text = acinonyx_text::read_text(path).map_err(|e| text_error(path, e))?;
    parse_calibration(path, &text, units)
}

/// [`read_calibration`] of a file's text (`path` names it in errors).
pub fn parse_calibration(path: &Path, text: &str, units: CalibrationUnits) -> Result<Scene> {
    // aniposelib reads a camera without `fisheye` as a pinhole camera; so do we.
    let cams = anipose::read_calibration_toml(text, units.metres(), ModelHint::Pinhole)
        .map_err(|e| camera_error(path, e))?;
    let mut cameras = Vec::with_capacity(cams.len());
    let mut names = Vec::with_capacity(cams.len());
    for cam in &cams {
        let field = |f: &str| format!("camera `{}`.{f}", cam.name);
        if names.contains(&cam.name) {
            return Err(IoError::field(
                path,
                field("name"),
                "two cameras have this name: each camera's `name` must be unique (the detections files are matched to it)",
            ));
        }
        let [w, h] = cam.resolution;
        if w > MAX_IMAGE_SIDE || h > MAX_IMAGE_SIDE {
            return Err(IoError::field(
                path,
                field("size"),
                format!("{w} × {h} px: at most {MAX_IMAGE_SIDE} px a side"),
            ));
        }
        let k = cam.k_matrix();
        let side = w.max(h) as f64;
        let (f_lo, f_hi) = (MIN_FOCAL_FACTOR * side, MAX_FOCAL_FACTOR * side);
        if !(k[0][0] >= f_lo && k[0][0] <= f_hi && k[1][1] >= f_lo && k[1][1] <= f_hi) {
            return Err(IoError::field(
                path,
                field("matrix"),
                format!(
                    "focal lengths fx={}, fy={} px outside [{f_lo}, {f_hi}] ({MIN_FOCAL_FACTOR}–{MAX_FOCAL_FACTOR} × the image's larger side)",
                    fmt_num(k[0][0]),
                    fmt_num(k[1][1])
                ),
            ));
        }
        if k[0][2].abs() > IMAGE_FACTOR * w as f64 || k[1][2].abs() > IMAGE_FACTOR * h as f64 {
            return Err(IoError::field(
                path,
                field("matrix"),
                format!(
                    "principal point ({}, {}) lies far outside the image (at most {IMAGE_FACTOR} × the image size)",
                    fmt_num(k[0][2]),
                    fmt_num(k[1][2])
                ),
            ));
        }
        let d = cam.distortion.coefficients();
        if let Some(c) = d.iter().find(|c| c.abs() > MAX_DISTORTION) {
            return Err(IoError::field(
                path,
                field("distortions"),
                format!(
                    "distortion coefficient {} outside ±{MAX_DISTORTION}",
                    fmt_num(*c)
                ),
            ));
        }
        let Pose::Fixed(ext) = &cam.pose else {
            return Err(IoError::field(
                path,
                field("rotation"),
                "expected one fixed pose",
            ));
        };
        check_rotation(&ext.r).map_err(|m| IoError::field(path, field("rotation"), m))?;
        if let Some(c) = ext.t.iter().find(|c| c.abs() > MAX_TRANSLATION_M) {
            return Err(IoError::field(
                path,
                field("translation"),
                format!(
                    "translation component {} m (the file's values read as {}): the camera would be more than \
                     {MAX_TRANSLATION_M} m from the world origin",
                    fmt_num(*c),
                    units.name()
                ),
            ));
        }
        names.push(cam.name.clone());
        cameras.push(SceneCamera {
            k,
            d,
            r: ext.r,
            t: ext.t,
            resolution: cam.resolution,
            fisheye: Some(matches!(cam.distortion, Distortion::Fisheye(_))),
        });
    }
    Ok(Scene {
        path: path.to_path_buf(),
        resolution: cameras[0].resolution,
        cameras,
        names: Some(names),
    })
}

/// The camera crate's message as a field error: `[cam_0].matrix: …` names the table and key.
fn camera_error(path: &Path, e: acinonyx_camera::CameraError) -> IoError {
    let msg = e.to_string();
    match e {
        acinonyx_camera::CameraError::Format(m) => match m.split_once(": ") {
            Some((field, rest)) if field.starts_with('[') => IoError::field(path, field, rest),
            _ if m.starts_with("not valid TOML") => IoError::field(path, "<document>", m),
            _ => IoError::field(path, "<document>", m),
        },
        _ => IoError::field(path, "<camera>", msg),
    }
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
    }

    #[test]
    fn errors_name_file_and_field() {
        let bad = TOML.replace("[1000.0, 0.0, 960.0]", "[1000.0, 0.0]");
        let e = parse_calibration(Path::new("c.toml"), &bad, CalibrationUnits::Mm)
            .unwrap_err()
            .to_string();
        assert!(e.contains("c.toml") && e.contains("[cam_0].matrix"), "{e}");
        // 3000 m read as metres is a camera 3 km away: fine; 3e7 mm in metres is outside the limit.
        let far = TOML.replace("3000.0]", "3.0e7]");
        let e = parse_calibration(Path::new("c.toml"), &far, CalibrationUnits::M)
            .unwrap_err()
            .to_string();
        assert!(e.contains("translation"), "{e}");
        let dup = TOML.replace("name = \"cam2\"", "name = \"cam1\"");
        let e = parse_calibration(Path::new("c.toml"), &dup, CalibrationUnits::Mm)
            .unwrap_err()
            .to_string();
        assert!(e.contains("camera `cam1`.name"), "{e}");
        let e = parse_calibration(Path::new("c.toml"), "[cam_0\nname=1", CalibrationUnits::Mm)
            .unwrap_err()
            .to_string();
        assert!(e.contains("<document>") && e.contains("line"), "{e}");
    }
}
