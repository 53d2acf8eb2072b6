//! The files of a force-plate (kinetic) trial as the K-FTE publication's data come (docs/kinetic.md):
//! `meta.json` (animal, frame rate, camera order, sync offsets), `meas2d_recovered.csv` (one row per
//! camera, frame and marker: the 2-D point and the published reconstruction's reprojection) and, for some
//! trials, `calibration_recovered.json` (OpenCV pinhole K, k1 k2 p1 p2, R, t per camera). The K-FTE result
//! files (`kinematic_multiview.json`, …) have the monocular paper's result layout and are read by
//! `acinonyx-eval`.

use crate::error::{IoError, Result};
use crate::limits::{fmt_num, MAX_DISTORTION, MAX_FPS, MAX_PIXEL, MAX_TRANSLATION_M};
use crate::scene::{check_rotation, kind, read_json, Json};
use serde_json::Value;
use std::path::{Path, PathBuf};

/// `meta.json` of a kinetic trial.
#[derive(Clone, Debug, PartialEq)]
pub struct KineticMeta {
    /// The file.
    pub path: PathBuf,
    /// The trial's name in the publication (`trial`), if given.
    pub trial: Option<String>,
    /// The animal (`cheetah`), which selects the link parameters.
    pub animal: String,
    /// Frame rate (`fps`), Hz.
    pub fps: f64,
    /// The cameras in order (`camera_files_in_order`).
    pub cameras: Vec<String>,
    /// Per camera (same order), the sync offset in frames (`sync_offsets`): the camera's video frame of
    /// reference frame f is f − offset.
    pub sync_offsets: Vec<i64>,
}

/// One row of `meas2d_recovered.csv`.
#[derive(Clone, Debug, PartialEq)]
pub struct KineticPoint {
    /// Physical line of the row.
    pub line: u64,
    /// Index of the row's camera in [`KineticMeta::cameras`].
    pub camera: usize,
    /// The camera's own video frame (`video_frame`).
    pub video_frame: i64,
    /// Frame index within the published reconstruction, from 0 (`fe0`).
    pub index: usize,
    /// Marker name.
    pub marker: String,
    /// The 2-D point (`u_meas`, `v_meas`), px; `None` where both are empty.
    pub measured: Option<[f64; 2]>,
    /// The published reconstruction's reprojection (`u_gt_reproj`, `v_gt_reproj`), px; `None` where empty.
    pub reprojected: Option<[f64; 2]>,
}

/// One camera of `calibration_recovered.json`: OpenCV pinhole with (k1, k2, p1, p2).
#[derive(Clone, Debug, PartialEq)]
pub struct RecoveredCamera {
    /// Intrinsic matrix.
    pub k: [[f64; 3]; 3],
    /// k1, k2, p1, p2.
    pub d: [f64; 4],
    /// World → camera rotation.
    pub r: [[f64; 3]; 3],
    /// World → camera translation, m.
    pub t: [f64; 3],
}

/// Reads a kinetic trial's `meta.json`.
pub fn read_kinetic_meta(path: impl AsRef<Path>) -> Result<KineticMeta> {
    let path = path.as_ref();
    let doc = read_json(path)?;
    let j = Json { path };
    let get = |k: &str| {
        doc.get(k)
            .ok_or_else(|| j.err(k, "missing (expected a kinetic trial's meta.json)"))
    };
    let string = |v: &Value, f: &str| -> Result<String> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| j.err(f, format!("expected a string, found {}", kind(v))))
    };
    let animal = string(get("cheetah")?, "cheetah")?;
    let fps = j.number(get("fps")?, "fps")?;
    if !(fps > 0.0 && fps <= MAX_FPS) {
        return Err(j.err(
            "fps",
            format!("expected 0 < fps ≤ {MAX_FPS}, found {}", fmt_num(fps)),
        ));
    }
    let trial = match doc.get("trial") {
        None | Some(Value::Null) => None,
        Some(v) => Some(string(v, "trial")?),
    };
    let list = j.array(get("camera_files_in_order")?, "camera_files_in_order")?;
    let mut cameras = Vec::with_capacity(list.len());
    for (i, v) in list.iter().enumerate() {
        let f = format!("camera_files_in_order[{i}]");
        let name = string(v, &f)?;
        if name.is_empty() || cameras.contains(&name) {
            return Err(j.err(&f, format!("camera name `{name}` is empty or repeated")));
        }
        cameras.push(name);
    }
    if cameras.is_empty() {
        return Err(j.err("camera_files_in_order", "no cameras"));
    }
    let offsets = get("sync_offsets")?;
    let sync_offsets = cameras
        .iter()
        .map(|c| {
            let f = format!("sync_offsets.{c}");
            let v = offsets
                .get(c)
                .ok_or_else(|| j.err(&f, "missing (every camera needs its offset in frames)"))?;
            match v.as_i64() {
                Some(n) if n.abs() <= 1_000_000 => Ok(n),
                _ => Err(j.err(
                    &f,
                    format!("expected an integer number of frames, found {v}"),
                )),
            }
        })
        .collect::<Result<Vec<_>>>()?;
    Ok(KineticMeta {
        path: path.to_path_buf(),
        trial,
        animal,
        fps,
        cameras,
        sync_offsets,
    })
}

/// Reads `meas2d_recovered.csv` (header row naming at least `camera`, `video_frame`, `fe0`, `marker`,
/// `u_meas`, `v_meas`, `u_gt_reproj`, `v_gt_reproj`, in any order; other columns ignored). Cameras must be
/// among `cameras`; u and v are both present or both empty.
pub fn read_kinetic_points(
    path: impl AsRef<Path>,
    cameras: &[String],
) -> Result<Vec<KineticPoint>> {
    let path = path.as_ref();
    let bytes = crate::csv_formats::read_bytes(path)?;
    parse_kinetic_points(path, &bytes, cameras)
}

/// [`read_kinetic_points`] of a file's bytes (`path` names it in errors).
pub fn parse_kinetic_points(
    path: &Path,
    bytes: &[u8],
    cameras: &[String],
) -> Result<Vec<KineticPoint>> {
    const COLUMNS: [&str; 8] = [
        "camera",
        "video_frame",
        "fe0",
        "marker",
        "u_meas",
        "v_meas",
        "u_gt_reproj",
        "v_gt_reproj",
    ];
    let mut records = acinonyx_text::CsvRecords::new(bytes);
    let header = match records.next() {
        None => {
            return Err(IoError::csv(
                path,
                1,
                None,
                "empty file (expected a header row)",
            ))
        }
        Some(Err(p)) => return Err(IoError::csv(path, p.line, None, p.message)),
        Some(Ok(h)) => h,
    };
    let col: Vec<usize> = COLUMNS
        .iter()
        .map(|name| {
            header.fields.iter().position(|f| f == name).ok_or_else(|| {
                IoError::csv(
                    path,
                    header.line,
                    None,
                    format!("no column `{name}` (expected {})", COLUMNS.join(",")),
                )
            })
        })
        .collect::<Result<_>>()?;
    let mut out = Vec::new();
    for rec in records {
        let rec = rec.map_err(|p| IoError::csv(path, p.line, None, p.message))?;
        let line = rec.line;
        let cell = |k: usize| -> Result<&str> {
            rec.fields.get(col[k]).map(String::as_str).ok_or_else(|| {
                IoError::csv(
                    path,
                    line,
                    Some(format!("column {} ({})", col[k] + 1, COLUMNS[k])),
                    format!(
                        "row has {} fields, the header {}",
                        rec.fields.len(),
                        header.fields.len()
                    ),
                )
            })
        };
        let bad = |k: usize, msg: String| {
            IoError::csv(
                path,
                line,
                Some(format!("column {} ({})", col[k] + 1, COLUMNS[k])),
                msg,
            )
        };
        let int = |k: usize| -> Result<i64> {
            let s = cell(k)?;
            s.parse::<i64>()
                .ok()
                .filter(|v| v.abs() <= 100_000_000)
                .ok_or_else(|| bad(k, format!("expected a frame number, found `{s}`")))
        };
        let num = |k: usize| -> Result<Option<f64>> {
            let s = cell(k)?;
            if s.is_empty() {
                return Ok(None);
            }
            match s.parse::<f64>() {
                Ok(v) if v.is_finite() && v.abs() <= MAX_PIXEL => Ok(Some(v)),
                _ => Err(bad(
                    k,
                    format!("expected a pixel coordinate or an empty cell, found `{s}`"),
                )),
            }
        };
        let pair = |ku: usize| -> Result<Option<[f64; 2]>> {
            match (num(ku)?, num(ku + 1)?) {
                (Some(u), Some(v)) => Ok(Some([u, v])),
                (None, None) => Ok(None),
                _ => Err(bad(
                    ku,
                    format!(
                        "{} and {} must be both given or both empty",
                        COLUMNS[ku],
                        COLUMNS[ku + 1]
                    ),
                )),
            }
        };
        let name = cell(0)?;
        let camera = cameras.iter().position(|c| c == name).ok_or_else(|| {
            bad(
                0,
                format!(
                    "camera `{name}` is not in meta.json's camera_files_in_order ({})",
                    cameras.join(", ")
                ),
            )
        })?;
        let index = int(2)?;
        if index < 0 {
            return Err(bad(2, format!("expected a frame index ≥ 0, found {index}")));
        }
        let marker = cell(3)?.to_string();
        if marker.is_empty() {
            return Err(bad(3, "empty marker name".into()));
        }
        out.push(KineticPoint {
            line,
            camera,
            video_frame: int(1)?,
            index: index as usize,
            marker,
            measured: pair(4)?,
            reprojected: pair(6)?,
        });
    }
    if out.is_empty() {
        return Err(IoError::csv(
            path,
            header.line,
            None,
            "no rows after the header",
        ));
    }
    Ok(out)
}

/// Reads `calibration_recovered.json`: `cameras.<name>` = {K 3×3, D (k1, k2, p1, p2), R 3×3, t (m)} for
/// each of `cameras`, in that order.
pub fn read_recovered_calibration(
    path: impl AsRef<Path>,
    cameras: &[String],
) -> Result<Vec<RecoveredCamera>> {
    let path = path.as_ref();
    let doc = read_json(path)?;
    let j = Json { path };
    let all = doc.get("cameras").ok_or_else(|| {
        j.err(
            "cameras",
            "missing (expected {\"cameras\": {\"cam1\": {K, D, R, t}, …}})",
        )
    })?;
    cameras
        .iter()
        .map(|c| {
            let f = |k: &str| format!("cameras.{c}.{k}");
            let cam = all.get(c).ok_or_else(|| j.err(&format!("cameras.{c}"), "missing"))?;
            let get = |k: &str| cam.get(k).ok_or_else(|| j.err(&f(k), "missing"));
            let k = j.matrix3(get("K")?, &f("K"))?;
            if k[1][0] != 0.0 || k[2] != [0.0, 0.0, 1.0] || !(k[0][0] > 0.0 && k[1][1] > 0.0) {
                return Err(j.err(&f("K"), "expected an upper-triangular K with positive focal lengths and last row [0, 0, 1]"));
            }
            let d = j.vector(get("D")?, &f("D"))?;
            let d: [f64; 4] = d.as_slice().try_into().map_err(|_| {
                j.err(&f("D"), format!("expected 4 coefficients (k1, k2, p1, p2), found {}", d.len()))
            })?;
            if d.iter().any(|x| x.abs() > MAX_DISTORTION) {
                return Err(j.err(&f("D"), format!("a coefficient beyond ±{MAX_DISTORTION}")));
            }
            let r = j.matrix3(get("R")?, &f("R"))?;
            check_rotation(&r).map_err(|m| j.err(&f("R"), m))?;
            let t = j.vector(get("t")?, &f("t"))?;
            let t: [f64; 3] = t
                .as_slice()
                .try_into()
                .map_err(|_| j.err(&f("t"), format!("expected 3 components, found {}", t.len())))?;
            if t.iter().any(|x| x.abs() > MAX_TRANSLATION_M) {
                return Err(j.err(&f("t"), format!("a component beyond ±{MAX_TRANSLATION_M} m")));
            }
            Ok(RecoveredCamera { k, d, r, t })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cams() -> Vec<String> {
        vec!["cam1".into(), "cam2".into()]
    }

    const HEADER: &str =
        "camera,cam_index0,video_frame,fe0,marker,u_meas,v_meas,u_gt_reproj,v_gt_reproj,du_slack\n";

    #[test]
    fn rows_with_and_without_points() {
        let text = format!(
            "{HEADER}cam2,1,72,0,nose,4.5,251.5,2.0,241.0,0\ncam1,0,67,3,r_eye,,,,,-1288\n"
        );
        let p = parse_kinetic_points(Path::new("m.csv"), text.as_bytes(), &cams()).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(
            (p[0].camera, p[0].video_frame, p[0].index, p[0].line),
            (1, 72, 0, 2)
        );
        assert_eq!(p[0].measured, Some([4.5, 251.5]));
        assert_eq!(p[0].reprojected, Some([2.0, 241.0]));
        assert_eq!(
            (p[1].measured, p[1].reprojected, p[1].line),
            (None, None, 3)
        );
    }

    #[test]
    fn bad_rows_name_file_line_and_column() {
        let e = |row: &str| {
            let text = format!("{HEADER}cam1,0,67,0,nose,1,2,1,2,0\n{row}\n");
            parse_kinetic_points(Path::new("m.csv"), text.as_bytes(), &cams())
                .unwrap_err()
                .to_string()
        };
        let m = e("cam9,0,67,0,nose,1,2,1,2,0");
        assert!(
            m.contains("m.csv: line 3, column 1 (camera)") && m.contains("cam9"),
            "{m}"
        );
        let m = e("cam1,0,67,0,nose,1,,1,2,0");
        assert!(
            m.contains("line 3, column 6 (u_meas)") && m.contains("both"),
            "{m}"
        );
        let m = e("cam1,0,x,0,nose,1,2,1,2,0");
        assert!(m.contains("line 3, column 3 (video_frame)"), "{m}");
        let m = e("cam1,0,67,0,nose,1,2,NaN,2,0");
        assert!(m.contains("column 8 (u_gt_reproj)"), "{m}");
        let m = e("cam1,0,67");
        assert!(m.contains("line 3") && m.contains("fields"), "{m}");
        let m = parse_kinetic_points(Path::new("m.csv"), b"camera,fe0\ncam1,0\n", &cams())
            .unwrap_err()
            .to_string();
        assert!(
            m.contains("line 1") && m.contains("no column `video_frame`"),
            "{m}"
        );
    }
}
