//! A trial assembled from arrays in memory (2-D points per camera, frame and marker; camera matrices)
//! instead of a trial folder: what the Python package's `reconstruct_arrays` calls. The arrays become the
//! same [`acinonyx_io::Trial`] a folder gives, validated as the files are (the scene's limits, the points'
//! pixel bounds, likelihoods in [0, 1]), and then follow [`crate::prepare_trial`], so the same numbers give
//! the same reconstruction whichever way they arrive.

use crate::options::ReconstructOptions;
use crate::trial::{prepare_trial, LoadedTrial};
use acinonyx_camera::{Extrinsics, Pose};
use acinonyx_io::{Detections2d, PixelBounds, Point2, Trial, TrialMetadata};
use anyhow::{bail, Context, Result};
use serde_json::json;
use std::path::PathBuf;
use std::sync::Arc;

/// A 3 × 3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// The lens model of a camera's distortion coefficients.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DistortionModel {
    /// As a scene file: 4 coefficients are fisheye k1..k4, 5 are rad-tan (k1, k2, p1, p2, k3), none is a
    /// pinhole without distortion.
    #[default]
    Auto,
    /// Fisheye (equidistant) k1..k4.
    Fisheye,
    /// Radial-tangential (OpenCV's pinhole) k1, k2, p1, p2 and optionally k3.
    RadTan,
    /// No distortion (no coefficients).
    None,
}

impl DistortionModel {
    /// The model named `fisheye`, `radtan` (also `pinhole`, `opencv`), `none` or `auto`.
    pub fn from_name(name: &str) -> Result<Self> {
        Ok(match name.to_ascii_lowercase().as_str() {
            "auto" => DistortionModel::Auto,
            "fisheye" | "equidistant" => DistortionModel::Fisheye,
            "radtan" | "rad-tan" | "pinhole" | "opencv" => DistortionModel::RadTan,
            "none" => DistortionModel::None,
            other => {
                bail!("unknown distortion model `{other}` (expected fisheye, radtan, none or auto)")
            }
        })
    }
}

/// A camera's pose: world → camera, `X_cam = R·X_world + t`.
#[derive(Clone, Debug)]
pub enum ArrayPose {
    /// A static camera.
    Fixed {
        /// Rotation.
        r: Mat3,
        /// Translation (m).
        t: [f64; 3],
    },
    /// A moving camera: one rotation and translation per frame of the arrays.
    PerFrame {
        /// Rotations, one per frame.
        r: Vec<Mat3>,
        /// Translations (m), one per frame.
        t: Vec<[f64; 3]>,
    },
}

/// One camera of an [`ArrayTrial`].
#[derive(Clone, Debug)]
pub struct ArrayCamera {
    /// Name (default `cam<k>`).
    pub name: Option<String>,
    /// Intrinsic matrix `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`.
    pub k: Mat3,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// How to read `d`.
    pub model: DistortionModel,
    /// Extrinsics.
    pub pose: ArrayPose,
}

/// 2-D points and cameras held in memory.
#[derive(Clone, Debug)]
pub struct ArrayTrial {
    /// Cameras, in the order of the points' first axis.
    pub cameras: Vec<ArrayCamera>,
    /// Marker names of the points' third axis (matched to the skeleton's markers by name).
    pub markers: Vec<String>,
    /// Number of frames (the points' second axis).
    pub n_frames: usize,
    /// Video frame number of the first frame.
    pub first_frame: i64,
    /// `[x, y]` per camera × frame × marker, row-major (C order); NaN = missing.
    pub points: Vec<f64>,
    /// Likelihood per camera × frame × marker (NaN = unknown); `None`: no likelihoods (every point used).
    pub likelihood: Option<Vec<f64>>,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Image size `[width, height]` (px) of every camera.
    pub image_size: [u32; 2],
    /// Height of the ground plane (m); default 0.
    pub ground_plane_height: Option<f64>,
}

/// What the trial's messages name as its source.
const SOURCE: &str = "<arrays>";

fn finite(values: impl IntoIterator<Item = f64>, what: impl FnOnce() -> String) -> Result<()> {
    if values.into_iter().all(f64::is_finite) {
        Ok(())
    } else {
        bail!("{}: not finite (NaN or infinity)", what())
    }
}

/// Assemble and validate a trial from arrays, then prepare it as [`crate::load_trial`] prepares a folder
/// (`opts.start`/`end`, skeleton, animal; `opts.cameras` must be unset: select cameras in the arrays).
pub fn trial_from_arrays(a: ArrayTrial, opts: &ReconstructOptions) -> Result<LoadedTrial> {
    let t0 = std::time::Instant::now();
    opts.validate()?;
    if opts.cameras.is_some() {
        bail!("cameras are selected by the arrays themselves (pass only the cameras to use)");
    }
    let (nc, nf, nm) = (a.cameras.len(), a.n_frames, a.markers.len());
    if nc == 0 {
        bail!("cameras: at least one camera is needed");
    }
    if nf == 0 || nm == 0 {
        bail!("points: no frames or no markers (shape {nc} × {nf} × {nm} × 2)");
    }
    if a.points.len() != nc * nf * nm * 2 {
        bail!(
            "points: {} values, expected cameras × frames × markers × 2 = {nc} × {nf} × {nm} × 2",
            a.points.len()
        );
    }
    if let Some(l) = &a.likelihood {
        if l.len() != nc * nf * nm {
            bail!(
                "likelihood: {} values, expected cameras × frames × markers = {nc} × {nf} × {nm}",
                l.len()
            );
        }
    }
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 100_000.0) {
        bail!("fps must be a frame rate in (0, 100000] Hz, got {}", a.fps);
    }
    if a.first_frame < 0 {
        bail!(
            "first_frame: negative frame number {} (video frames count from 0)",
            a.first_frame
        );
    }
    if let Some(h) = a.ground_plane_height {
        finite([h], || "ground_plane_height".into())?;
    }
    for (i, m) in a.markers.iter().enumerate() {
        if a.markers[..i].contains(m) {
            bail!("markers: `{m}` is listed twice");
        }
    }
    let names: Vec<String> = a
        .cameras
        .iter()
        .enumerate()
        .map(|(i, c)| c.name.clone().unwrap_or_else(|| format!("cam{}", i + 1)))
        .collect();
    for (i, n) in names.iter().enumerate() {
        if n.trim().is_empty() || names[..i].contains(n) {
            bail!("cameras[{i}]: name `{n}` is empty or used twice");
        }
    }

    // The calibration, validated as a scene file is (the same limits and messages).
    let mut scene_cams = vec![];
    for (i, c) in a.cameras.iter().enumerate() {
        finite(c.k.iter().flatten().copied(), || format!("cameras[{i}].K"))?;
        finite(c.d.iter().copied(), || format!("cameras[{i}].distortion"))?;
        let d = match (c.model, c.d.len()) {
            (DistortionModel::Auto, 0) | (DistortionModel::None, 0) => vec![0.0; 5],
            (DistortionModel::Auto, _) => c.d.clone(),
            (DistortionModel::Fisheye, 4) => c.d.clone(),
            (DistortionModel::RadTan, 4) => [&c.d[..], &[0.0]].concat(),
            (DistortionModel::RadTan, 5) => c.d.clone(),
            (model, n) => bail!(
                "cameras[{i}].distortion: {n} coefficients do not fit the {} model (fisheye: 4, radtan: 4 or 5, none: 0)",
                format!("{model:?}").to_lowercase()
            ),
        };
        let (r, t) = match &c.pose {
            ArrayPose::Fixed { r, t } => (*r, *t),
            ArrayPose::PerFrame { r, t } => {
                if r.len() != nf || t.len() != nf {
                    bail!(
                        "cameras[{i}]: per-frame R and t need one entry per frame ({nf}), got {} and {}",
                        r.len(),
                        t.len()
                    );
                }
                finite(r.iter().flatten().flatten().copied(), || {
                    format!("cameras[{i}].R")
                })?;
                finite(t.iter().flatten().copied(), || format!("cameras[{i}].t"))?;
                (r[0], t[0])
            }
        };
        finite(r.iter().flatten().copied(), || format!("cameras[{i}].R"))?;
        finite(t, || format!("cameras[{i}].t"))?;
        scene_cams.push(json!({"k": c.k, "d": d, "r": r, "t": t}));
    }
    let scene = acinonyx_io::scene_from_json(
        &PathBuf::from("cameras"),
        json!({"camera_resolution": a.image_size, "cameras": scene_cams}),
    )?;

    // The points, validated as a points file is.
    let bounds = PixelBounds::for_image(Some(a.image_size));
    let frames: Vec<i64> = (0..nf as i64).map(|n| a.first_frame + n).collect();
    let mut detections = Vec::with_capacity(nc);
    for (c, name) in names.iter().enumerate() {
        let mut rows = Vec::with_capacity(nf);
        for (f, frame) in frames.iter().enumerate() {
            let mut row = Vec::with_capacity(nm);
            for (m, marker) in a.markers.iter().enumerate() {
                let at = (c * nf + f) * nm + m;
                let (x, y) = (a.points[2 * at], a.points[2 * at + 1]);
                let here = || {
                    format!("points[{c}, {f}, {m}] (camera {name}, frame {frame}, marker {marker})")
                };
                let p = match (x.is_nan(), y.is_nan()) {
                    (true, true) => None,
                    (false, false) => {
                        finite([x, y], here)?;
                        if let Some(why) = bounds.check(x, y) {
                            bail!("{}: {why}", here());
                        }
                        let likelihood = match a.likelihood.as_ref().map(|l| l[at]) {
                            Some(l) if l.is_nan() => None,
                            Some(l) if (-1e-6..=1.0 + 1e-6).contains(&l) => Some(l.clamp(0.0, 1.0)),
                            Some(l) => bail!("likelihood[{c}, {f}, {m}]: {l} outside [0, 1]"),
                            None => None,
                        };
                        Some(Point2 { x, y, likelihood })
                    }
                    _ => bail!("{}: x and y must be both present or both NaN", here()),
                };
                row.push(p);
            }
            rows.push(row);
        }
        detections.push(Detections2d {
            source: PathBuf::from(format!("points[{c}]")),
            bodyparts: a.markers.clone(),
            frames: frames.clone(),
            points: rows,
        });
    }
    let trial = Trial {
        dir: PathBuf::from(SOURCE),
        metadata: TrialMetadata {
            fps: Some(a.fps),
            cameras: Some(names.clone()),
            image_size: Some(a.image_size),
            ground_plane_height: a.ground_plane_height,
            ..Default::default()
        },
        scene,
        cameras: names,
        scene_index: (0..nc).collect(),
        encoders: vec![None; nc],
        mounts: Default::default(),
        detections,
    };
    let mut loaded = prepare_trial(trial, opts, t0)?;

    // Moving cameras: the per-frame extrinsics replace the first frame's.
    if a.cameras
        .iter()
        .any(|c| matches!(c.pose, ArrayPose::PerFrame { .. }))
    {
        let mut cams = (*loaded.input.cameras).clone();
        for (cam, ac) in cams.iter_mut().zip(&a.cameras) {
            if let ArrayPose::PerFrame { r, t } = &ac.pose {
                cam.pose = Pose::PerFrame {
                    frames: frames.clone(),
                    extrinsics: r
                        .iter()
                        .zip(t)
                        .map(|(r, t)| Extrinsics::new(*r, *t))
                        .collect(),
                };
                cam.validate()
                    .with_context(|| format!("cameras: camera {}", cam.name))?;
            }
        }
        loaded.input.cameras = Arc::new(cams);
    }
    Ok(loaded)
}
