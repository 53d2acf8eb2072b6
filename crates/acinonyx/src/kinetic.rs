//! `acinonyx import kinetic`: a force-plate trial of the K-FTE publication (`meta.json`,
//! `meas2d_recovered.csv`, `kinematic_multiview.json`, optionally `calibration_recovered.json`;
//! docs/kinetic.md) as an ordinary trial folder: `metadata.json`, `calibration.toml` (pinhole, k1 k2 p1 p2,
//! translations in mm) and `points2d/<camera>.csv`, written all-or-nothing by [`crate::output::write_folder`].
//!
//! * **Frames.** The trial's frames are the reference clock's (the first camera's): frame = `start_frame`
//!   of kinematic_multiview.json + `fe0`. Every row's `video_frame` must equal that frame minus its
//!   camera's sync offset, so a wrong offset or a misaligned row is an error naming the line.
//! * **Cameras.** From `calibration_recovered.json` where the trial has one (unless
//!   [`KineticOptions::refit_cameras`]); otherwise each camera is fitted ([`crate::camera_fit`]) to the pairs
//!   (the published kinematic positions, the published reprojections `u_gt_reproj, v_gt_reproj`): the
//!   reprojections are exactly those positions seen through the publication's cameras, so the fit's RMS
//!   says how closely the calibration was recovered.
//! * **Image size.** The files do not give it; each camera's is twice its principal point (rounded), or
//!   the extent of its points where that is larger.

use crate::camera_fit::{fit_pinhole_camera, pixel_errors, rms_max};
use acinonyx_io::{CalibrationUnits, KineticPoint, Scene, SceneCamera};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Options of [`import_kinetic`].
#[derive(Clone, Debug, Default)]
pub struct KineticOptions {
    /// Fit every camera, even where the trial has `calibration_recovered.json` (to check the fit against
    /// it: [`CameraImport::versus_recovered_px`]).
    pub refit_cameras: bool,
}

/// Where a camera of the converted trial came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CameraSource {
    /// `calibration_recovered.json`.
    Recovered,
    /// Fitted to the published positions and reprojections.
    Fitted,
}

/// One camera of a converted trial.
#[derive(Clone, Debug, PartialEq)]
pub struct CameraImport {
    /// Camera name.
    pub name: String,
    /// Where it came from.
    pub source: CameraSource,
    /// Pairs (published position, published reprojection) it was checked or fitted on.
    pub n_points: usize,
    /// RMS pixel distance of the camera's projections of the published positions from the published
    /// reprojections, px.
    pub rms_px: f64,
    /// Largest such distance, px.
    pub max_px: f64,
    /// For a fitted camera, the DLT start's RMS (no distortion), px.
    pub dlt_rms_px: Option<f64>,
    /// For a camera fitted where `calibration_recovered.json` exists: RMS and largest pixel distance between
    /// the fitted and the recovered camera's projections of the published positions, px.
    pub versus_recovered_px: Option<(f64, f64)>,
    /// Focal lengths (fx, fy), px.
    pub focal_px: [f64; 2],
    /// Image size written, px.
    pub size: [u32; 2],
}

/// What [`import_kinetic`] wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct KineticImport {
    /// The trial folder written.
    pub out: PathBuf,
    /// The animal (link parameters of cheetah-24).
    pub animal: String,
    /// Frame rate, Hz.
    pub fps: f64,
    /// First frame.
    pub start_frame: i64,
    /// Frames.
    pub n_frames: usize,
    /// 2-D points written (non-empty rows), over all cameras.
    pub n_points: usize,
    /// The cameras.
    pub cameras: Vec<CameraImport>,
}

/// Converts the kinetic trial folder `src` into a trial folder `out` (see the module documentation).
pub fn import_kinetic(src: &Path, out: &Path, opts: &KineticOptions) -> Result<KineticImport> {
    if !src.is_dir() {
        bail!("{}: not a folder (expected a kinetic trial with meta.json, meas2d_recovered.csv, kinematic_multiview.json)", src.display());
    }
    let meta = acinonyx_io::read_kinetic_meta(src.join("meta.json"))?;
    let kin_path = src.join("kinematic_multiview.json");
    let kin = acinonyx_eval::read_paper_json(
        &kin_path,
        &acinonyx_eval::ReadOptions {
            animal: Some(meta.animal.clone()),
            ..Default::default()
        },
    )?;
    if kin
        .fps
        .is_some_and(|f| (f - meta.fps).abs() > 1e-9 * meta.fps)
    {
        bail!(
            "{}: fps {} but {} says {}",
            kin_path.display(),
            kin.fps.unwrap_or(f64::NAN),
            meta.path.display(),
            meta.fps
        );
    }
    let start = kin.frames[0];
    let n_frames = kin.frames.len();
    let csv_path = src.join("meas2d_recovered.csv");
    let points = acinonyx_io::read_kinetic_points(&csv_path, &meta.cameras)?;
    let marker_index: BTreeMap<&str, usize> = kin
        .marker_names
        .iter()
        .enumerate()
        .map(|(i, m)| (m.as_str(), i))
        .collect();
    // (camera, frame index, marker) → point, checked.
    let mut grid: BTreeMap<(usize, usize, usize), &KineticPoint> = BTreeMap::new();
    for p in &points {
        let at = |m: String| anyhow::anyhow!("{}: line {}: {m}", csv_path.display(), p.line);
        let Some(&m) = marker_index.get(p.marker.as_str()) else {
            return Err(at(format!(
                "marker `{}` is not a cheetah-24 marker ({})",
                p.marker,
                kin.marker_names.join(", ")
            )));
        };
        if p.index >= n_frames {
            return Err(at(format!(
                "fe0 {} but {} has {n_frames} frames",
                p.index,
                kin_path.display()
            )));
        }
        let cam = &meta.cameras[p.camera];
        let expect = start + p.index as i64 - meta.sync_offsets[p.camera];
        if p.video_frame != expect {
            return Err(at(format!(
                "video_frame {} of {cam}, but start_frame {start} + fe0 {} − sync offset {} = {expect}",
                p.video_frame, p.index, meta.sync_offsets[p.camera]
            )));
        }
        if grid.insert((p.camera, p.index, m), p).is_some() {
            return Err(at(format!(
                "a second row for {cam}, fe0 {}, {}",
                p.index, p.marker
            )));
        }
    }
    let recovered_path = src.join("calibration_recovered.json");
    let recovered = if recovered_path.exists() {
        Some(acinonyx_io::read_recovered_calibration(
            &recovered_path,
            &meta.cameras,
        )?)
    } else {
        None
    };
    let mut cameras = Vec::new();
    let mut scene_cams = Vec::new();
    for (c, name) in meta.cameras.iter().enumerate() {
        let pairs: Vec<([f64; 3], [f64; 2])> = grid
            .range((c, 0, 0)..(c + 1, 0, 0))
            .filter_map(|(&(_, f, m), p)| {
                let x = kin.positions[f][m];
                let uv = p.reprojected?;
                x.iter().all(|v| v.is_finite()).then_some((x, uv))
            })
            .collect();
        let rec = recovered.as_ref().map(|r| &r[c]);
        let (k, d, r, t, source, dlt, versus) = match rec {
            Some(rc) if !opts.refit_cameras => {
                (rc.k, rc.d, rc.r, rc.t, CameraSource::Recovered, None, None)
            }
            _ => {
                let fit =
                    fit_pinhole_camera(name, &pairs).with_context(|| src.display().to_string())?;
                let versus = rec.map(|rc| {
                    let proj = |k: &[[f64; 3]; 3], d, r, t| {
                        pairs
                            .iter()
                            .map(|(x, _)| project(k, d, r, t, *x))
                            .collect::<Vec<_>>()
                    };
                    let a = proj(&rc.k, &rc.d, &rc.r, &rc.t);
                    let b = proj(&fit.k, &fit.d, &fit.r, &fit.t);
                    let e: Vec<f64> = a
                        .iter()
                        .zip(&b)
                        .map(|(p, q)| (p[0] - q[0]).hypot(p[1] - q[1]))
                        .collect();
                    rms_max(&e)
                });
                (
                    fit.k,
                    fit.d,
                    fit.r,
                    fit.t,
                    CameraSource::Fitted,
                    Some(fit.dlt_rms_px),
                    versus,
                )
            }
        };
        let (rms_px, max_px) = rms_max(&pixel_errors(&k, &d, &r, &t, &pairs));
        let extent = |axis: usize| {
            grid.range((c, 0, 0)..(c + 1, 0, 0))
                .filter_map(|(_, p)| p.measured.map(|m| m[axis]))
                .fold(0.0f64, f64::max)
        };
        let size = [0, 1].map(|a| {
            let s = (2.0 * k[a][2]).round().max(extent(a).ceil());
            s.clamp(1.0, acinonyx_io::MAX_IMAGE_SIDE as f64) as u32
        });
        cameras.push(CameraImport {
            name: name.clone(),
            source,
            n_points: pairs.len(),
            rms_px,
            max_px,
            dlt_rms_px: dlt,
            versus_recovered_px: versus,
            focal_px: [k[0][0], k[1][1]],
            size,
        });
        scene_cams.push(SceneCamera {
            k,
            d: d.to_vec(),
            r,
            t,
            resolution: size,
            fisheye: Some(false),
        });
    }
    let scene = Scene {
        path: out.join("calibration.toml"),
        resolution: scene_cams[0].resolution,
        cameras: scene_cams,
        names: Some(meta.cameras.clone()),
    };
    let mut files: Vec<(String, Vec<u8>)> = Vec::new();
    let metadata = serde_json::json!({
        "trial": meta.trial.clone().unwrap_or_else(|| src.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default()),
        "kind": "force-plate run",
        "animal": meta.animal,
        "fps": meta.fps,
        "start_frame": start,
        "n_frames": n_frames,
        "skeleton": "cheetah-24",
        "cameras": meta.cameras,
        "converted_from": src.display().to_string(),
        "calibration": cameras.iter().map(|c| (c.name.clone(), match c.source {
            CameraSource::Recovered => "calibration_recovered.json".to_string(),
            CameraSource::Fitted => format!("fitted to the published reprojections, RMS {:.2e} px", c.rms_px),
        })).collect::<BTreeMap<_, _>>(),
    });
    files.push((
        "metadata.json".into(),
        format!("{}\n", serde_json::to_string_pretty(&metadata)?).into_bytes(),
    ));
    files.push((
        "calibration.toml".into(),
        acinonyx_io::write_calibration(&scene, CalibrationUnits::Mm).into_bytes(),
    ));
    let mut n_points = 0;
    for (c, name) in meta.cameras.iter().enumerate() {
        let mut text = String::from("frame,marker,x,y\n");
        for (&(_, f, m), p) in grid.range((c, 0, 0)..(c + 1, 0, 0)) {
            let frame = start + f as i64;
            match p.measured {
                Some([u, v]) => {
                    n_points += 1;
                    writeln!(text, "{frame},{},{u},{v}", kin.marker_names[m])?
                }
                None => writeln!(text, "{frame},{},,", kin.marker_names[m])?,
            }
        }
        files.push((format!("points2d/{name}.csv"), text.into_bytes()));
    }
    crate::output::write_folder(out, &files)?;
    Ok(KineticImport {
        out: out.to_path_buf(),
        animal: meta.animal,
        fps: meta.fps,
        start_frame: start,
        n_frames,
        n_points,
        cameras,
    })
}

/// Pixel of world point `x` (K without skew, k1 k2 p1 p2).
fn project(
    k: &[[f64; 3]; 3],
    d: &[f64; 4],
    r: &[[f64; 3]; 3],
    t: &[f64; 3],
    x: [f64; 3],
) -> [f64; 2] {
    let xc: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| r[i][j] * x[j]).sum::<f64>() + t[i]);
    let (a, b) = (xc[0] / xc[2], xc[1] / xc[2]);
    let r2 = a * a + b * b;
    let radial = 1.0 + d[0] * r2 + d[1] * r2 * r2;
    let xd = a * radial + 2.0 * d[2] * a * b + d[3] * (r2 + 2.0 * a * a);
    let yd = b * radial + d[2] * (r2 + 2.0 * b * b) + 2.0 * d[3] * a * b;
    [k[0][0] * xd + k[0][2], k[1][1] * yd + k[1][2]]
}

/// The conversion as lines for a terminal.
pub fn describe(imp: &KineticImport) -> String {
    let mut s = format!(
        "{}: {} ({}), {} frames from {} at {} fps, {} 2-D points\n",
        imp.out.display(),
        "cheetah-24",
        imp.animal,
        imp.n_frames,
        imp.start_frame,
        imp.fps,
        imp.n_points
    );
    for c in &imp.cameras {
        let src = match c.source {
            CameraSource::Recovered => "calibration_recovered.json".to_string(),
            CameraSource::Fitted => format!(
                "fitted (DLT start {:.2} px)",
                c.dlt_rms_px.unwrap_or(f64::NAN)
            ),
        };
        let _ = write!(
            s,
            "  {}: {src}; f = ({:.2}, {:.2}) px, size {}×{}; {} pairs, RMS {:.2e} px, max {:.2e} px",
            c.name, c.focal_px[0], c.focal_px[1], c.size[0], c.size[1], c.n_points, c.rms_px, c.max_px
        );
        if let Some((rms, max)) = c.versus_recovered_px {
            let _ = write!(
                s,
                "; against calibration_recovered.json RMS {rms:.2e} px, max {max:.2e} px"
            );
        }
        s.push('\n');
    }
    s
}
