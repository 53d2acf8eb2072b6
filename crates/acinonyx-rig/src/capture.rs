//! The 3-D part of a simulated capture: the rig's four cameras (a rotating pair on the motor, a static
//! pair beside it), the subject's markers projected through each camera's per-frame extrinsics, the
//! detection noise model of `acinonyx-synth`, and the trial folders and truth they make.
//!
//! **Cameras.** The calibrations of the 2022 human pilot rig (tracker-reference.md §10): cameras 1, 2 the
//! rotating pair, 3, 4 the static pair, fisheye 1920×1080, f ≈ 960 px. [`default_rig`] holds the
//! `sportCentreNaoya_Ex1` scenes' numbers (from `data/rotating/cameras.json`, so that a simulation needs no
//! downloaded data); [`read_rig`] reads any recording's `<name>__4_cam_scene_rotating_sba` and
//! `<name>__4_cam_scene_static_sba` from that file. Each scene has its own world frame with its first
//! camera 0.5 m above the origin looking along +y, z up: the rotating scene's world is the simulation's
//! (track-sim's: the rig at the origin, home direction +y, +x image right); the static pair's world is
//! placed [`STATIC_OFFSET_M`] from it (beside the rig, on its left).
//!
//! **Motor.** One motor turns both rotating cameras (one rigid platform): its axis is camera 1's y axis
//! (image down, ≈ vertical), `lever_arm` metres behind camera 1's optical centre. As mounts
//! (docs/rig-format.md) camera 1 has R_CM = I, c_CM = (0, 0, −lever arm); camera 2, whose extrinsics at
//! zero are T_rel·T_WC1 (T_rel = [R_rel | t_rel], camera 1 → camera 2), has R_CM = R_relᵀ and
//! c_CM = t_rel + R_rel·c_CM1: the same axis in its own coordinates (0.49 m to its left). So the published
//! model (R_CM = I, c_CM = 0 for each camera) is right for neither: it ignores the lever arm, and for
//! camera 2 also its baseline from the axis.
//!
//! **Points.** A marker is in view when it is in front of the camera, within
//! [`acinonyx_synth::trial::MAX_OFF_AXIS_DEG`] of the optical axis and inside the image; in-view points go
//! through the noise model (Gaussian core, outlier and missing episodes, per camera and marker stream of
//! the seed), and a point the noise throws outside the image is missing. `points2d/<camera>.csv` lists the
//! present points only (`frame,marker,x,y`).

use crate::gait::PathSample;
use acinonyx_camera::{Camera, Extrinsics, MotorMount};
use acinonyx_model::Skeleton;
use acinonyx_synth::noise::{corrupt_track, stream_rng, NoiseModel};
use acinonyx_synth::trial::{view, SynthCamera};
use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use std::fmt::Write as _;
use std::path::Path;

/// The recording of `cameras.json` whose scenes [`default_rig`] holds.
pub const DEFAULT_RECORDING: &str = "sportCentreNaoya_Ex1";

/// Where the static pair's scene origin sits in the simulation's world (m): 1 m to the rig's left.
pub const STATIC_OFFSET_M: [f64; 3] = [-1.0, 0.0, 0.0];

/// The fraction of a skeleton's markers a camera must see for the subject to count as in its view.
pub const MIN_IN_VIEW: f64 = 0.5;

/// Camera names of the simulated capture: the rotating pair, then the static pair.
pub const CAMERA_NAMES: [&str; 4] = ["cam1", "cam2", "cam3", "cam4"];

/// The rig's cameras (extrinsics of the rotating pair at encoder zero, of the static pair as placed).
#[derive(Clone, Debug)]
pub struct Rig {
    /// cam1, cam2 (on the motor), cam3, cam4 (static).
    pub cameras: [SynthCamera; 4],
    /// Where the calibrations came from.
    pub source: String,
}

fn camera(name: &str, k: [[f64; 3]; 3], d: [f64; 4], r: [[f64; 3]; 3], t: [f64; 3]) -> SynthCamera {
    SynthCamera {
        name: name.into(),
        resolution: [1920, 1080],
        k,
        d: d.to_vec(),
        r,
        t,
    }
}

/// The static pair's camera moved into the simulation's world: X_c = R·(X_w − offset) + t.
fn placed(mut c: SynthCamera, offset: [f64; 3]) -> SynthCamera {
    for i in 0..3 {
        c.t[i] -= (0..3).map(|j| c.r[i][j] * offset[j]).sum::<f64>();
    }
    c
}

/// The rig of [`DEFAULT_RECORDING`] (module documentation): `cameras.json`'s K, fisheye k1..k4, R, t of
/// its rotating and static scenes, to 10 decimals.
pub fn default_rig() -> Rig {
    let cams = [
        camera(
            "cam1",
            [
                [960.4869959767, 0.0, 945.8354930857],
                [0.0, 968.4271879913, 584.4604356196],
                [0.0, 0.0, 1.0],
            ],
            [0.1290252478, -0.0480996088, -0.0121954376, 0.013336375],
            [
                [0.9992336193, -0.0379599127, -0.0095508659],
                [-0.0095495781, 0.000215244, -0.9999543786],
                [0.0379602367, 0.9992792396, -0.0001474221],
            ],
            [0.0047770035, 0.4999771726, 0.0001009612],
        ),
        camera(
            "cam2",
            [
                [948.6890782957, 0.0, 962.0725286535],
                [0.0, 959.4482907515, 539.0572440942],
                [0.0, 0.0, 1.0],
            ],
            [0.1370360731, -0.108237739, 0.1140859567, -0.0641163141],
            [
                [0.9974418592, -0.0512535136, -0.0498278527],
                [-0.0477459781, 0.0410721834, -0.998014728],
                [0.0531983001, 0.9978407454, 0.0385199658],
            ],
            [-0.4684754435, 0.5225906499, -0.0456048154],
        ),
        camera(
            "cam3",
            [
                [957.0183847467, 0.0, 959.7921954188],
                [0.0, 966.0965125096, 564.8334309865],
                [0.0, 0.0, 1.0],
            ],
            [0.1406096765, -0.1066536129, 0.0754410917, -0.0194013799],
            [
                [0.999999997, 4.74225e-05, -6.0505e-05],
                [-6.049e-05, -0.0003159822, -0.9999999482],
                [-4.74416e-05, 0.999999949, -0.0003159793],
            ],
            [0.0, 0.5, 2.7042e-06],
        ),
        camera(
            "cam4",
            [
                [952.9011142603, 0.0, 956.6859954167],
                [0.0, 961.7706460399, 549.0242069618],
                [0.0, 0.0, 1.0],
            ],
            [0.1136989666, -0.0125478026, -0.0420806857, 0.0270628284],
            [
                [0.9988370126, -0.0184659097, -0.0445379893],
                [-0.0449317976, -0.0214898572, -0.9987588896],
                [0.0174858765, 0.9995985175, -0.0222945713],
            ],
            [-0.3692542782, 0.5119998146, -0.0115450848],
        ),
    ];
    let [c1, c2, c3, c4] = cams;
    Rig {
        cameras: [
            c1,
            c2,
            placed(c3, STATIC_OFFSET_M),
            placed(c4, STATIC_OFFSET_M),
        ],
        source: format!("built-in: cameras.json's {DEFAULT_RECORDING} scenes"),
    }
}

/// The rig of recording `recording` in a `cameras.json` (tracker-reference.md §10's flattened
/// calibrations): its `<recording>__4_cam_scene_rotating_sba` (cam1, cam2) and
/// `<recording>__4_cam_scene_static_sba` (cam3, cam4) scenes.
pub fn read_rig(path: &Path, recording: &str) -> Result<Rig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read the rig's calibrations", path.display()))?;
    let v: Value =
        serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    let mut out = vec![];
    for (kind, offset) in [("rotating", [0.0; 3]), ("static", STATIC_OFFSET_M)] {
        let key = format!("{recording}__4_cam_scene_{kind}_sba");
        let scene = v.get(&key).with_context(|| {
            let names: Vec<&str> = v
                .as_object()
                .map(|o| {
                    o.keys()
                        .filter_map(|k| k.strip_suffix("__4_cam_scene_rotating_sba"))
                        .collect()
                })
                .unwrap_or_default();
            format!(
                "{}: no scene `{key}` (recordings with a rotating scene: {})",
                path.display(),
                names.join(", ")
            )
        })?;
        let cams = scene["cameras"]
            .as_array()
            .filter(|a| a.len() == 2)
            .with_context(|| {
                format!("{}: `{key}.cameras`: expected two cameras", path.display())
            })?;
        for (i, c) in cams.iter().enumerate() {
            let name = CAMERA_NAMES[out.len()];
            let field = |f: &str| format!("{}: `{key}.cameras[{i}].{f}`", path.display());
            let mat = |f: &str| -> Result<[[f64; 3]; 3]> {
                serde_json::from_value(c[f].clone())
                    .with_context(|| format!("{}: expected a 3×3 matrix", field(f)))
            };
            let vec3 = |f: &str| -> Result<[f64; 3]> {
                serde_json::from_value(c[f].clone())
                    .with_context(|| format!("{}: expected 3 numbers", field(f)))
            };
            let d: [f64; 4] = serde_json::from_value(c["dist_fisheye_k1_k4"].clone())
                .with_context(|| format!("{}: expected 4 numbers", field("dist_fisheye_k1_k4")))?;
            let res: [u32; 2] = serde_json::from_value(c["resolution_wh"].clone())
                .with_context(|| format!("{}: expected [width, height]", field("resolution_wh")))?;
            let mut cam = camera(
                name,
                mat("K")?,
                d,
                mat("R_world_to_cam")?,
                vec3("t_world_to_cam_m")?,
            );
            cam.resolution = res;
            cam.model()
                .with_context(|| format!("{}: `{key}.cameras[{i}]`", path.display()))?;
            out.push(placed(cam, offset));
        }
    }
    let cameras: [SynthCamera; 4] = out.try_into().expect("two scenes of two cameras");
    if cameras
        .iter()
        .any(|c| c.resolution != cameras[0].resolution)
    {
        bail!(
            "{}: the cameras of {recording} have different image sizes",
            path.display()
        );
    }
    Ok(Rig {
        cameras,
        source: format!("{}: {recording}", path.display()),
    })
}

fn extrinsics(c: &SynthCamera) -> Extrinsics {
    Extrinsics::new(c.r, c.t)
}

/// The true mounts of the rotating pair (module documentation): the motor axis camera 1's y axis,
/// `lever_arm_m` behind its optical centre.
pub fn mounts(rig: &Rig, lever_arm_m: f64) -> [MotorMount; 2] {
    let (e1, e2) = (extrinsics(&rig.cameras[0]), extrinsics(&rig.cameras[1]));
    let m1 = MotorMount {
        c_cm: [0.0, 0.0, -lever_arm_m],
        ..MotorMount::no_lever_arm()
    };
    // T_rel = T_WC2·T_WC1⁻¹: R_rel = R2·R1ᵀ, t_rel = t2 − R_rel·t1.
    let r_rel: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| e2.r[i][k] * e1.r[j][k]).sum())
    });
    let mv = |m: &[[f64; 3]; 3], v: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|k| m[i][k] * v[k]).sum())
    };
    let rt1 = mv(&r_rel, e1.t);
    let rc1 = mv(&r_rel, m1.c_cm);
    let m2 = MotorMount {
        r_cm: std::array::from_fn(|i| std::array::from_fn(|j| r_rel[j][i])),
        c_cm: std::array::from_fn(|i| e2.t[i] - rt1[i] + rc1[i]),
    };
    [m1, m2]
}

/// The mount file (docs/rig-format.md's `encoder/mount.json`) of the rotating pair's mounts.
pub fn mount_json(m: &[MotorMount; 2], note: &str) -> Value {
    let mut o = serde_json::Map::new();
    for (name, m) in CAMERA_NAMES.iter().zip(m) {
        o.insert(
            name.to_string(),
            json!({"r_cm": m.r_cm, "c_cm_m": m.c_cm, "note": note}),
        );
    }
    Value::Object(o)
}

/// What the capture needs besides the rig.
#[derive(Clone, Debug)]
pub struct CaptureSpec<'a> {
    /// The subject's skeleton.
    pub skeleton: &'a Skeleton,
    /// The skeleton as metadata.json names it (built-in name or absolute file path).
    pub skeleton_ref: String,
    /// Animal (cheetah-24's link parameters), if any.
    pub animal: Option<String>,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Video frame numbers (consecutive from 0).
    pub frames: &'a [i64],
    /// The subject's path at each video frame's capture time.
    pub path: &'a [PathSample],
    /// The subject's state at each video frame.
    pub states: &'a [Vec<f64>],
    /// The true published encoder angle at each video frame (rad).
    pub theta: &'a [f64],
    /// The rotating pair's true mounts.
    pub mounts: [MotorMount; 2],
    /// Detection noise.
    pub noise: &'a NoiseModel,
    /// Seed of the noise.
    pub seed: u64,
    /// What metadata.json's `synthetic` says.
    pub description: Value,
}

/// The capture: files relative to DIR and its statistics (summary.json's `capture`).
#[derive(Clone, Debug)]
pub struct Capture {
    /// `trial/`, `static/`, `both/` (without metadata.json's rig logs) and `truth/` files.
    pub files: Vec<(String, Vec<u8>)>,
    /// Statistics.
    pub stats: Value,
}

/// One camera's exact and noisy tracks, `[marker][frame]`.
struct Views {
    exact: Vec<Vec<Option<[f64; 2]>>>,
    noisy: Vec<Vec<Option<[f64; 2]>>>,
}

/// The frames in which at least `min_cameras` of `cams` each see [`MIN_IN_VIEW`] of the markers.
fn frames_seen(views: &[&Views], n_frames: usize, min_cameras: usize) -> Vec<usize> {
    (0..n_frames)
        .filter(|&k| {
            views
                .iter()
                .filter(|v| {
                    let n = v.exact.iter().filter(|t| t[k].is_some()).count();
                    n as f64 >= MIN_IN_VIEW * v.exact.len() as f64
                })
                .count()
                >= min_cameras
        })
        .collect()
}

/// tracker-reference.md §8's 2-D measures of the detections against the true projections: NRMSE (per
/// camera-frame the RMS pixel error of the present keypoints over √(h·w) of the true keypoints' box, then
/// the mean) and PCK@α (the fraction of in-view keypoints detected within α·√(h·w); a missing one is not
/// correct). Camera-frames with fewer than [`MIN_IN_VIEW`] of the markers in view are not counted.
fn keypoint_accuracy(views: &[&Views], n_frames: usize) -> Value {
    let (mut nrmse, mut n_box) = (0.0, 0usize);
    let alphas = [0.1, 0.2];
    let mut correct = [0usize; 2];
    let mut labelled = 0usize;
    for v in views {
        for k in 0..n_frames {
            let truth: Vec<[f64; 2]> = v.exact.iter().filter_map(|t| t[k]).collect();
            if (truth.len() as f64) < MIN_IN_VIEW * v.exact.len() as f64 || truth.len() < 2 {
                continue;
            }
            let span = |a: usize| {
                let (lo, hi) = truth
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                        (lo.min(p[a]), hi.max(p[a]))
                    });
                hi - lo
            };
            let size = (span(0) * span(1)).sqrt();
            if size.is_nan() || size <= 0.0 {
                continue;
            }
            let errs: Vec<Option<f64>> = v
                .exact
                .iter()
                .zip(&v.noisy)
                .filter_map(|(t, n)| {
                    let t = t[k]?;
                    Some(n[k].map(|n| ((n[0] - t[0]).powi(2) + (n[1] - t[1]).powi(2)).sqrt()))
                })
                .collect();
            labelled += errs.len();
            for (c, a) in correct.iter_mut().zip(alphas) {
                *c += errs
                    .iter()
                    .filter(|e| e.is_some_and(|e| e < a * size))
                    .count();
            }
            let present: Vec<f64> = errs.iter().flatten().copied().collect();
            if !present.is_empty() {
                let rmse =
                    (present.iter().map(|e| e * e).sum::<f64>() / present.len() as f64).sqrt();
                nrmse += rmse / size;
                n_box += 1;
            }
        }
    }
    let ratio = |a: f64, b: usize| (b > 0).then(|| a / b as f64);
    json!({
        "camera_frames": n_box,
        "nrmse": ratio(nrmse, n_box),
        "pck_0.1": ratio(correct[0] as f64, labelled),
        "pck_0.2": ratio(correct[1] as f64, labelled),
        "keypoints_in_view": labelled,
    })
}

fn points_csv(frames: &[i64], names: &[&str], v: &Views) -> String {
    let mut s = String::from("frame,marker,x,y\n");
    for (k, f) in frames.iter().enumerate() {
        for (l, name) in names.iter().enumerate() {
            if let Some(p) = v.noisy[l][k] {
                writeln!(s, "{f},{name},{:.3},{:.3}", p[0], p[1]).expect("string");
            }
        }
    }
    s
}

/// Scene file, points and metadata.json of a trial over cameras `idx` of the rig, under `prefix/`.
fn trial_files(
    prefix: &str,
    idx: &[usize],
    rig: &Rig,
    views: &[Views],
    spec: &CaptureSpec,
    note: &str,
) -> Result<Vec<(String, Vec<u8>)>> {
    let names = spec.skeleton.marker_names();
    let cams: Vec<&SynthCamera> = idx.iter().map(|&i| &rig.cameras[i]).collect();
    let mut files = vec![];
    for &i in idx {
        files.push((
            format!("{prefix}/points2d/{}.csv", CAMERA_NAMES[i]),
            points_csv(spec.frames, &names, &views[i]).into_bytes(),
        ));
    }
    let scene = json!({
        "camera_resolution": cams[0].resolution,
        "cameras": cams.iter().map(|c| json!({"k": c.k, "d": c.d.iter().map(|v| [*v]).collect::<Vec<_>>(), "r": c.r, "t": c.t.map(|v| [v])})).collect::<Vec<_>>(),
    });
    files.push((
        format!("{prefix}/extrinsic_calib/{}_cam_scene_sba.json", cams.len()),
        (serde_json::to_string_pretty(&scene)? + "\n").into_bytes(),
    ));
    let cam_names: Vec<&str> = idx.iter().map(|&i| CAMERA_NAMES[i]).collect();
    let mut meta = json!({
        "trial": format!("rig simulate: {note}"),
        "kind": "synthetic",
        "fps": spec.fps,
        "skeleton": spec.skeleton_ref,
        "cameras": cam_names,
        "image_size": cams[0].resolution,
        "ground_plane_height": 0.0,
        "synthetic": spec.description,
    });
    if let Some(a) = &spec.animal {
        meta["animal"] = json!(a);
    }
    files.push((
        format!("{prefix}/metadata.json"),
        (serde_json::to_string_pretty(&meta)? + "\n").into_bytes(),
    ));
    Ok(files)
}

/// Project, corrupt and write (module documentation).
pub fn capture(rig: &Rig, spec: &CaptureSpec) -> Result<Capture> {
    let n = spec.frames.len();
    if spec.states.len() != n || spec.theta.len() != n || spec.path.len() != n || n == 0 {
        bail!(
            "capture: {n} frames, {} states, {} angles, {} path samples",
            spec.states.len(),
            spec.theta.len(),
            spec.path.len()
        );
    }
    let sk = spec.skeleton;
    let names = sk.marker_names();
    let truth: Vec<Vec<[f64; 3]>> = spec.states.iter().map(|q| sk.markers(q)).collect();
    let models: Vec<Camera> = rig
        .cameras
        .iter()
        .map(|c| c.model())
        .collect::<Result<_>>()?;
    let mut views = vec![];
    for (c, (cam, model)) in rig.cameras.iter().zip(&models).enumerate() {
        let e0 = extrinsics(cam);
        let ext: Vec<Extrinsics> = (0..n)
            .map(|k| match c {
                0 | 1 => spec.mounts[c].extrinsics(&e0, spec.theta[k]),
                _ => e0,
            })
            .collect();
        let [w, h] = cam.resolution;
        let inside =
            |p: &[f64; 2]| p[0] >= 0.0 && p[1] >= 0.0 && p[0] < w as f64 && p[1] < h as f64;
        let mut exact = vec![];
        let mut noisy = vec![];
        for (l, name) in names.iter().enumerate() {
            let e: Vec<Option<[f64; 2]>> =
                (0..n).map(|k| view(model, &ext[k], truth[k][l])).collect();
            let mut rng = stream_rng(spec.seed, &[c as u64, l as u64]);
            noisy.push(
                corrupt_track(spec.noise.marker(name), &e, &mut rng)
                    .into_iter()
                    .map(|p| p.filter(inside))
                    .collect(),
            );
            exact.push(e);
        }
        views.push(Views { exact, noisy });
    }
    let mut files = vec![];
    files.extend(trial_files(
        "trial",
        &[0, 1],
        rig,
        &views,
        spec,
        "the rotating pair",
    )?);
    files.extend(trial_files(
        "static",
        &[2, 3],
        rig,
        &views,
        spec,
        "the static pair",
    )?);
    files.extend(trial_files(
        "both",
        &[0, 1, 2, 3],
        rig,
        &views,
        spec,
        "the rotating and the static pair",
    )?);
    // The truth, in the output-folder format.
    let marker_names: Vec<String> = names.iter().map(|s| s.to_string()).collect();
    let pos: Vec<Vec<Option<[f64; 3]>>> = truth
        .iter()
        .map(|r| r.iter().map(|p| Some(*p)).collect())
        .collect();
    let coord_names: Vec<String> = sk.coord_names().iter().map(|s| s.to_string()).collect();
    files.push((
        "truth/positions.csv".into(),
        acinonyx::output::positions_csv(spec.frames, &marker_names, &pos).into_bytes(),
    ));
    files.push((
        "truth/states.csv".into(),
        acinonyx::output::states_csv(spec.frames, &coord_names, spec.states)?.into_bytes(),
    ));
    let mut summary = json!({"method": "truth", "skeleton": spec.skeleton_ref, "fps": spec.fps,
        "frames": {"start": spec.frames[0], "end": spec.frames[n - 1], "count": n},
        "note": "the true trajectory of a simulated rig capture (acinonyx rig simulate)"});
    if let Some(a) = &spec.animal {
        summary["animal"] = json!(a);
    }
    files.push((
        "truth/summary.json".into(),
        (serde_json::to_string_pretty(&summary)? + "\n").into_bytes(),
    ));
    let mut path_csv = String::from("frame,t,x,y,heading\n");
    for (f, p) in spec.frames.iter().zip(spec.path) {
        writeln!(
            path_csv,
            "{f},{:.6},{:.6},{:.6},{:.6}",
            p.t, p.x, p.y, p.heading
        )
        .expect("string");
    }
    files.push(("truth/path.csv".into(), path_csv.into_bytes()));
    // Statistics per trial.
    let pair = |idx: &[usize]| -> Value {
        let v: Vec<&Views> = idx.iter().map(|&i| &views[i]).collect();
        let seen = frames_seen(&v, n, 2);
        let any = frames_seen(&v, n, 1);
        let per_camera: Vec<Value> = idx
            .iter()
            .map(|&i| {
                let vi = &views[i];
                let in_view: usize = vi.exact.iter().flatten().filter(|p| p.is_some()).count();
                let present: usize = vi.noisy.iter().flatten().filter(|p| p.is_some()).count();
                json!({"camera": CAMERA_NAMES[i], "frames_in_view": frames_seen(&[vi], n, 1).len(),
                    "marker_views_in_view": in_view, "points_written": present})
            })
            .collect();
        json!({
            "cameras": idx.iter().map(|&i| CAMERA_NAMES[i]).collect::<Vec<_>>(),
            "frames_reconstructable": seen.len(),
            "frames_in_view": any.len(),
            "span": (!seen.is_empty()).then(|| [spec.frames[seen[0]], spec.frames[*seen.last().expect("non-empty")]]),
            "keypoints_2d": keypoint_accuracy(&v, n),
            "per_camera": per_camera,
        })
    };
    let stats = json!({
        "video_frames": n,
        "markers": names.len(),
        "min_in_view": MIN_IN_VIEW,
        "rig": rig.source,
        "static_offset_m": STATIC_OFFSET_M,
        "rotating": pair(&[0, 1]),
        "static": pair(&[2, 3]),
        "both": pair(&[0, 1, 2, 3]),
    });
    Ok(Capture { files, stats })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data_dir() -> std::path::PathBuf {
        std::env::var_os("ACINONYX_DATA")
            .map(std::path::PathBuf::from)
            .unwrap_or_else(|| {
                std::path::PathBuf::from(concat!(
                    env!("CARGO_MANIFEST_DIR"),
                    "/../../../shared/data"
                ))
            })
    }

    #[test]
    fn the_pair_turns_as_one_platform_about_cam1s_axis() {
        let rig = default_rig();
        let [m1, m2] = mounts(&rig, 0.05);
        let (e1, e2) = (extrinsics(&rig.cameras[0]), extrinsics(&rig.cameras[1]));
        // A world point's camera-2 coordinates follow from its camera-1 coordinates by the fixed
        // T_rel = T_WC2·T_WC1⁻¹ at every angle (one rigid platform), and the axis point (c_CM) is the
        // same world point for both cameras.
        let x = [3.0, 9.0, 0.4];
        let r_rel: [[f64; 3]; 3] = std::array::from_fn(|i| {
            std::array::from_fn(|j| (0..3).map(|k| e2.r[i][k] * e1.r[j][k]).sum())
        });
        let rel = |p: [f64; 3]| -> [f64; 3] {
            let q = e1.to_camera([0.0; 3]);
            let o = e2.to_camera([0.0; 3]);
            // T_rel(p) = R_rel·(p − t1) + t2.
            std::array::from_fn(|i| (0..3).map(|k| r_rel[i][k] * (p[k] - q[k])).sum::<f64>() + o[i])
        };
        for theta in [-0.8, -0.1, 0.3, 1.0] {
            let (t1, t2) = (m1.extrinsics(&e1, theta), m2.extrinsics(&e2, theta));
            let (b1, b2) = (t1.to_camera(x), t2.to_camera(x));
            let want = rel(b1);
            assert!(
                (0..3).all(|i| (b2[i] - want[i]).abs() < 1e-9),
                "θ = {theta}: {b2:?} vs {want:?}"
            );
            // The camera centres keep their distance to the axis point.
            let axis_w = |e: &Extrinsics, c: [f64; 3]| {
                let p: [f64; 3] = std::array::from_fn(|i| c[i] - e.t[i]);
                std::array::from_fn::<f64, 3, _>(|j| (0..3).map(|i| e.r[i][j] * p[i]).sum())
            };
            let p1 = axis_w(&e1, m1.c_cm);
            let p2 = axis_w(&e2, m2.c_cm);
            assert!(
                (0..3).all(|i| (p1[i] - p2[i]).abs() < 1e-9),
                "{p1:?} {p2:?}"
            );
            let r1 = (0..3)
                .map(|i| (t1.centre()[i] - p1[i]).powi(2))
                .sum::<f64>();
            let r2 = (0..3)
                .map(|i| (t2.centre()[i] - p1[i]).powi(2))
                .sum::<f64>();
            let r10 = (0..3)
                .map(|i| (e1.centre()[i] - p1[i]).powi(2))
                .sum::<f64>();
            let r20 = (0..3)
                .map(|i| (e2.centre()[i] - p1[i]).powi(2))
                .sum::<f64>();
            assert!((r1 - r10).abs() < 1e-9 && (r2 - r20).abs() < 1e-9);
        }
        // Camera 1's centre 50 mm from the axis, camera 2's about its baseline.
        assert!((m1.c_cm[2] + 0.05).abs() < 1e-12);
        let b = m2.c_cm.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!((0.45..0.55).contains(&b), "camera 2 is {b} m from the axis");
        m2.validate("cam2").unwrap();
    }

    #[test]
    #[ignore = "real data: ACINONYX_DATA/rotating/cameras.json"]
    fn the_built_in_rig_is_cameras_json_s() {
        let path = data_dir().join("rotating/cameras.json");
        let read = read_rig(&path, DEFAULT_RECORDING).unwrap();
        let built = default_rig();
        for (a, b) in read.cameras.iter().zip(&built.cameras) {
            let close = |x: f64, y: f64| (x - y).abs() < 1e-9 * (1.0 + x.abs());
            assert!(a
                .k
                .iter()
                .flatten()
                .zip(b.k.iter().flatten())
                .all(|(x, y)| close(*x, *y)));
            assert!(a.d.iter().zip(&b.d).all(|(x, y)| close(*x, *y)));
            assert!(a
                .r
                .iter()
                .flatten()
                .zip(b.r.iter().flatten())
                .all(|(x, y)| (x - y).abs() < 1e-9));
            assert!(
                a.t.iter().zip(&b.t).all(|(x, y)| (x - y).abs() < 1e-9),
                "{}",
                a.name
            );
        }
        let e = read_rig(&path, "nowhere").unwrap_err().to_string();
        assert!(e.contains("sunday_amelia"), "{e}");
    }
}
