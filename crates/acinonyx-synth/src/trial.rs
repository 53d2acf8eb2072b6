//! A state trajectory of any skeleton seen through cameras, written as an ordinary trial folder:
//! `metadata.json`, `extrinsic_calib/<n>_cam_scene_sba.json`, `points2d/<camera>.csv` (the true
//! reprojections through the noise model) and the truth in the output-folder format
//! (`reference/truth/positions.csv`, `states.csv`, `summary.json`), which `acinonyx evaluate
//! --reference TRIAL/reference/truth` reads like any reconstruction.
//!
//! The trial is cut to the longest run of consecutive frames in which at least one camera sees
//! [`SynthOptions::min_in_view`] of the markers (a camera close to a long run sees only part of it);
//! points outside the image or more than [`MAX_OFF_AXIS_DEG`] off the optical axis are missing, and so
//! is a point the noise throws outside the image.

use crate::noise::{corrupt_track, stream_rng, NoiseModel};
use acinonyx_camera::{Camera, ModelHint};
use acinonyx_model::Skeleton;
use anyhow::{bail, Context, Result};
use serde_json::json;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Points farther than this from a camera's optical axis (degrees) are not in view (a fisheye model
/// is not meant to project beyond its field of view).
pub const MAX_OFF_AXIS_DEG: f64 = 75.0;

/// A camera of a synthetic trial: intrinsics, distortion and pose as the scene file holds them.
#[derive(Clone, Debug, PartialEq)]
pub struct SynthCamera {
    /// Name (`points2d/<name>.csv`, metadata.json's `cameras`).
    pub name: String,
    /// Image size [width, height] (px).
    pub resolution: [u32; 2],
    /// Intrinsic matrix.
    pub k: [[f64; 3]; 3],
    /// Distortion coefficients (4: fisheye, 5: rad-tan).
    pub d: Vec<f64>,
    /// World → camera rotation.
    pub r: [[f64; 3]; 3],
    /// World → camera translation.
    pub t: [f64; 3],
}

impl SynthCamera {
    /// The camera model.
    pub fn model(&self) -> Result<Camera> {
        Camera::from_kdrt(
            self.name.clone(),
            self.resolution,
            self.k,
            &self.d,
            self.r,
            self.t,
            ModelHint::Auto,
        )
        .with_context(|| format!("camera {}", self.name))
    }

    /// Camera centre in world coordinates (−Rᵀt).
    pub fn centre(&self) -> [f64; 3] {
        let (r, t) = (&self.r, &self.t);
        [0, 1, 2].map(|j| -(0..3).map(|i| r[i][j] * t[i]).sum::<f64>())
    }

    /// Optical axis in world coordinates (third row of R).
    pub fn axis(&self) -> [f64; 3] {
        self.r[2]
    }
}

/// What [`synthesise`] needs besides the trajectory and the cameras.
#[derive(Clone, Debug)]
pub struct SynthOptions {
    /// Noise of the 2-D points.
    pub noise: NoiseModel,
    /// Random seed of the noise.
    pub seed: u64,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Skeleton name as metadata.json and the truth's summary.json give it (a built-in name, or a
    /// skeleton file's absolute path).
    pub skeleton_name: String,
    /// Animal (link parameters), if the skeleton takes one.
    pub animal: Option<String>,
    /// Trial name (metadata.json's `trial`).
    pub trial_name: String,
    /// Height of the ground plane (m).
    pub ground: f64,
    /// A frame is in view when some camera sees at least this fraction of the markers.
    pub min_in_view: f64,
    /// Cut the trial to the longest run of frames in view (otherwise keep every frame; frames no
    /// camera sees then have no points).
    pub crop: bool,
    /// Free-form description of how the trial was made (metadata.json's `synthetic`).
    pub description: serde_json::Value,
}

/// A synthesised trial: the files of its folder and what went into them.
#[derive(Clone, Debug)]
pub struct SynthTrial {
    /// Files (path relative to the trial folder, contents).
    pub files: Vec<(String, Vec<u8>)>,
    /// Video frames kept.
    pub frames: Vec<i64>,
    /// True marker positions of the kept frames.
    pub truth: Vec<Vec<[f64; 3]>>,
    /// Generalised coordinates of the kept frames.
    pub states: Vec<Vec<f64>>,
    /// Marker-views in view (true point inside the image).
    pub n_in_view: usize,
    /// Of those, missing after the noise model.
    pub n_missing: usize,
}

impl SynthTrial {
    /// Writes the folder all-or-nothing.
    pub fn write(&self, dir: &Path) -> Result<()> {
        acinonyx::output::write_folder(dir, &self.files)
    }
}

/// The per-frame centroid of the markers.
pub fn centroids(truth: &[Vec<[f64; 3]>]) -> Vec<[f64; 3]> {
    truth
        .iter()
        .map(|row| {
            let n = row.len().max(1) as f64;
            [0, 1, 2].map(|a| row.iter().map(|p| p[a]).sum::<f64>() / n)
        })
        .collect()
}

/// The height of the lowest marker over all frames: a trajectory's ground plane when nothing else
/// says where it is (the lowest foot of a run touches the ground).
pub fn lowest_marker(truth: &[Vec<[f64; 3]>]) -> f64 {
    truth
        .iter()
        .flatten()
        .map(|p| p[2])
        .fold(f64::INFINITY, f64::min)
}

/// The true pixel of `x` in `cam`, if in view (in front, within [`MAX_OFF_AXIS_DEG`] of the axis,
/// inside the image).
pub fn view(cam: &Camera, ext: &acinonyx_camera::Extrinsics, x: [f64; 3]) -> Option<[f64; 2]> {
    let xc = ext.to_camera(x);
    let n = (xc[0] * xc[0] + xc[1] * xc[1] + xc[2] * xc[2]).sqrt();
    if !(xc[2] > 0.0 && xc[2] / n >= MAX_OFF_AXIS_DEG.to_radians().cos()) {
        return None;
    }
    let uv = cam.project_cam(xc)?;
    let [w, h] = cam.resolution;
    (uv[0] >= 0.0 && uv[1] >= 0.0 && uv[0] < w as f64 && uv[1] < h as f64).then_some(uv)
}

/// Synthesise a trial: the states' markers seen by `cameras` through the noise model.
pub fn synthesise(
    skeleton: &Skeleton,
    frames: &[i64],
    states: &[Vec<f64>],
    cameras: &[SynthCamera],
    opts: &SynthOptions,
) -> Result<SynthTrial> {
    if frames.len() != states.len() || frames.is_empty() {
        bail!(
            "{} frames but {} states: need one state per frame, at least one",
            frames.len(),
            states.len()
        );
    }
    if frames.windows(2).any(|w| w[1] != w[0] + 1) {
        bail!("the states' frames must be consecutive (the motion model needs every frame)");
    }
    if cameras.is_empty() {
        bail!("no cameras to synthesise the trial for");
    }
    if !(opts.fps.is_finite() && opts.fps > 0.0) {
        bail!("fps must be positive, got {}", opts.fps);
    }
    let nc = skeleton.n_coords();
    for (f, q) in frames.iter().zip(states) {
        if q.len() != nc || q.iter().any(|v| !v.is_finite()) {
            bail!(
                "frame {f}: expected {nc} finite coordinates of skeleton '{}'",
                skeleton.name()
            );
        }
    }
    let models: Vec<Camera> = cameras.iter().map(|c| c.model()).collect::<Result<_>>()?;
    let ext: Vec<_> = models
        .iter()
        .map(|m| *m.extrinsics_at(0).expect("fixed pose"))
        .collect();
    let names = skeleton.marker_names();
    let nm = names.len();
    let all_truth: Vec<Vec<[f64; 3]>> = states.iter().map(|q| skeleton.markers(q)).collect();
    // Which frames are in view.
    let in_view: Vec<bool> = all_truth
        .iter()
        .map(|row| {
            models.iter().zip(&ext).any(|(m, e)| {
                let seen = row.iter().filter(|x| view(m, e, **x).is_some()).count();
                seen as f64 >= opts.min_in_view * nm as f64
            })
        })
        .collect();
    let (a, b) = if opts.crop {
        longest_run(&in_view).with_context(|| {
            format!(
                "no frame in which a camera sees {:.0} % of the markers",
                100.0 * opts.min_in_view
            )
        })?
    } else {
        (0, frames.len())
    };
    if b - a < 8 {
        bail!(
            "only {} consecutive frames in view (frames {}..={}): too few for a trial (need 8)",
            b - a,
            frames[a],
            frames[b - 1]
        );
    }
    let frames = frames[a..b].to_vec();
    let truth = all_truth[a..b].to_vec();
    let states = states[a..b].to_vec();

    let mut files: Vec<(String, Vec<u8>)> = vec![];
    let (mut n_in_view, mut n_missing) = (0, 0);
    for (c, (cam, (m, e))) in cameras.iter().zip(models.iter().zip(&ext)).enumerate() {
        let mut tracks = vec![];
        for (l, name) in names.iter().enumerate() {
            let exact: Vec<Option<[f64; 2]>> = truth.iter().map(|row| view(m, e, row[l])).collect();
            let mut rng = stream_rng(opts.seed, &[c as u64, l as u64]);
            // A point the noise throws outside the image is missing (no detector reports it).
            let [w, h] = cam.resolution;
            let inside =
                |p: &[f64; 2]| p[0] >= 0.0 && p[1] >= 0.0 && p[0] < w as f64 && p[1] < h as f64;
            let noisy: Vec<Option<[f64; 2]>> =
                corrupt_track(opts.noise.marker(name), &exact, &mut rng)
                    .into_iter()
                    .map(|p| p.filter(inside))
                    .collect();
            n_in_view += exact.iter().filter(|p| p.is_some()).count();
            n_missing += exact
                .iter()
                .zip(&noisy)
                .filter(|(t, n)| t.is_some() && n.is_none())
                .count();
            tracks.push(noisy);
        }
        let mut s = String::from("frame,marker,x,y\n");
        for (k, f) in frames.iter().enumerate() {
            for (l, name) in names.iter().enumerate() {
                match tracks[l][k] {
                    Some(p) => writeln!(s, "{f},{name},{:.3},{:.3}", p[0], p[1]).unwrap(),
                    None => writeln!(s, "{f},{name},,").unwrap(),
                }
            }
        }
        files.push((format!("points2d/{}.csv", cam.name), s.into_bytes()));
    }
    let res = cameras[0].resolution;
    if cameras.iter().any(|c| c.resolution != res) {
        bail!("the cameras have different image sizes: a scene file has one `camera_resolution`");
    }
    let scene = json!({
        "camera_resolution": res,
        "cameras": cameras.iter().map(|c| json!({"k": c.k, "d": c.d.iter().map(|v| [*v]).collect::<Vec<_>>(), "r": c.r, "t": c.t.map(|v| [v])})).collect::<Vec<_>>(),
    });
    files.push((
        format!("extrinsic_calib/{}_cam_scene_sba.json", cameras.len()),
        (serde_json::to_string_pretty(&scene)? + "\n").into_bytes(),
    ));
    let cam_names: Vec<&str> = cameras.iter().map(|c| c.name.as_str()).collect();
    let mut meta = json!({
        "trial": opts.trial_name,
        "kind": "synthetic",
        "fps": opts.fps,
        "start_frame": frames[0],
        "n_frames": frames.len(),
        "skeleton": opts.skeleton_name,
        "cameras": cam_names,
        "monocular_camera": cam_names[0],
        "image_size": res,
        "ground_plane_height": opts.ground,
        "synthetic": opts.description,
    });
    if let Some(a) = &opts.animal {
        meta["animal"] = json!(a);
    }
    files.push((
        "metadata.json".into(),
        (serde_json::to_string_pretty(&meta)? + "\n").into_bytes(),
    ));
    let marker_names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    let truth_opt: Vec<Vec<Option<[f64; 3]>>> = truth
        .iter()
        .map(|r| r.iter().map(|p| Some(*p)).collect())
        .collect();
    let coord_names: Vec<String> = skeleton
        .coord_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    files.push((
        "reference/truth/positions.csv".into(),
        acinonyx::output::positions_csv(&frames, &marker_names, &truth_opt).into_bytes(),
    ));
    files.push((
        "reference/truth/states.csv".into(),
        acinonyx::output::states_csv(&frames, &coord_names, &states)?.into_bytes(),
    ));
    let mut summary = json!({"method": "truth", "skeleton": opts.skeleton_name, "fps": opts.fps,
        "frames": {"start": frames[0], "end": frames[frames.len() - 1], "count": frames.len()},
        "note": "the true trajectory of a synthetic trial (acinonyx synth)"});
    if let Some(a) = &opts.animal {
        summary["animal"] = json!(a);
    }
    files.push((
        "reference/truth/summary.json".into(),
        (serde_json::to_string_pretty(&summary)? + "\n").into_bytes(),
    ));
    Ok(SynthTrial {
        files,
        frames,
        truth,
        states,
        n_in_view,
        n_missing,
    })
}

/// The longest run of `true` as a half-open range.
fn longest_run(v: &[bool]) -> Option<(usize, usize)> {
    let mut best: Option<(usize, usize)> = None;
    let mut start = None;
    for (i, &x) in v.iter().chain(std::iter::once(&false)).enumerate() {
        match (x, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                if best.is_none_or(|(a, b)| i - s > b - a) {
                    best = Some((s, i));
                }
                start = None;
            }
            _ => {}
        }
    }
    best
}

/// The cameras of an existing trial (by metadata.json's names; `names` selects some), with their
/// scene's intrinsics and poses, and the trial's metadata.
pub fn trial_cameras(
    dir: &Path,
    names: Option<&[String]>,
) -> Result<(Vec<SynthCamera>, acinonyx_io::TrialMetadata)> {
    let opts = acinonyx_io::TrialOptions {
        cameras: names.map(|n| n.to_vec()),
        ..Default::default()
    };
    let trial = acinonyx_io::load_trial(dir, &opts)?;
    let cams = (0..trial.cameras.len())
        .map(|i| {
            let c = trial.scene_camera(i);
            SynthCamera {
                name: trial.cameras[i].clone(),
                resolution: trial.scene.resolution,
                k: c.k,
                d: c.d.clone(),
                r: c.r,
                t: c.t,
            }
        })
        .collect();
    Ok((cams, trial.metadata))
}

/// The point nearest (least squares) to the cameras' optical axes; with one camera (or parallel axes)
/// the point where the first axis meets the horizontal plane at height `z`, else `None`.
pub fn look_point(cameras: &[SynthCamera], z: f64) -> Option<[f64; 3]> {
    let mut a = [[0.0; 3]; 3];
    let mut b = [0.0; 3];
    for c in cameras {
        let (f, o) = (c.axis(), c.centre());
        for i in 0..3 {
            for j in 0..3 {
                let p = (i == j) as u8 as f64 - f[i] * f[j];
                a[i][j] += p;
                b[i] += p * o[j];
            }
        }
    }
    if cameras.len() >= 2 {
        if let Some(x) = solve3(a, b) {
            return Some(x);
        }
    }
    let c = cameras.first()?;
    let (f, o) = (c.axis(), c.centre());
    if f[2].abs() < 1e-6 {
        return None;
    }
    let s = (z - o[2]) / f[2];
    (s > 0.0).then(|| [o[0] + s * f[0], o[1] + s * f[1], z])
}

fn solve3(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(&a);
    let tr = a[0][0] + a[1][1] + a[2][2];
    if d.is_nan() || d.abs() <= 1e-6 * tr.powi(3) {
        return None;
    }
    Some(std::array::from_fn(|k| {
        let mut m = a;
        for i in 0..3 {
            m[i][k] = b[i];
        }
        det(&m) / d
    }))
}

/// Reads a states.csv (`frame` + the skeleton's coordinate columns) into consecutive frames and states.
pub fn read_states(path: &Path, skeleton: &Skeleton) -> Result<(Vec<i64>, Vec<Vec<f64>>)> {
    let map = acinonyx_eval::read_states_csv(path, skeleton)?;
    let frames: Vec<i64> = map.keys().copied().collect();
    if let Some(w) = frames.windows(2).find(|w| w[1] != w[0] + 1) {
        bail!(
            "{}: frames {} and {} are not consecutive (a synthetic trial needs every frame)",
            path.display(),
            w[0],
            w[1]
        );
    }
    Ok((frames, map.into_values().collect()))
}

/// Where a skeleton named on the command line goes into metadata.json: a built-in's name, a file's
/// absolute path.
pub fn skeleton_reference(name: &str) -> Result<String> {
    if acinonyx_model::BUILTIN_NAMES.contains(&name) || name == "cheetah24" {
        return Ok(name.to_string());
    }
    let p = PathBuf::from(name);
    std::path::absolute(&p)
        .map(|p| p.display().to_string())
        .with_context(|| format!("{name}: cannot resolve the skeleton file's path"))
}
