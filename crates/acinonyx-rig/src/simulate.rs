//! `rig simulate`: synthetic rig recordings for the rig's own workflows.
//!
//! * A tracker scenario of `track-sim` (`cheetah-25ms-10m`, …, `human-5ms-6m`): the closed loop of
//!   `acinonyx-tracksim` (controller `best` by default, detector latency and misses as in track-sim) turns
//!   the rotating pair, and its rig-format logs are given the quirks of a real recording
//!   (tracker-reference.md §10): clock jitter on every frame stamp and encoder receive stamp, and dropped
//!   frames (a `skipping` line in the terminal log, the frame missing from every camera's video). The
//!   subject's skeleton runs the scenario's path ([`crate::gait`]) and is filmed by the rig's four cameras
//!   ([`crate::capture`]). Written: `DIR/logs/` (`1_timestamps-sim.txt`, `2_timestamps-sim.txt`, the shared
//!   `encoder_vals-sim.txt` and `terminal_logs-sim.txt`, `kf_vals-sim.txt`, `yolo_cmds-sim.txt`), the trials
//!   `DIR/trial/` (rotating pair, no encoder angles: `rig sync DIR/logs --trial DIR/trial`), `DIR/static/`
//!   and `DIR/both/`, the truth `DIR/truth/` (output-folder format, the true angles `encoder/<camera>.csv`,
//!   `mount.json`) and `DIR/summary.json` (the track-sim metrics, the capture's under `capture`).
//! * `calibration`: a static checkerboard (two boards at different depths) seen by a camera on a motor
//!   turning over ±20°, with a known mount (tilted axis, `--lever-arm-mm` offset of the axis behind the
//!   optical centre), 0.5 px corner noise and per-frame encoder errors (σ 0.3°). Written:
//!   `DIR/calibration/` (`rig calibrate`'s input) and `DIR/truth/mount.json`.
//!
//! The cameras of the calibration scenario are synthetic (1920×1080 fisheye, f = 960 px).

use std::path::{Path, PathBuf};

use crate::capture::{self, capture, default_rig, mount_json, mounts, read_rig, CaptureSpec};
use crate::gait::{human14, path_states, Gait, PathSample, HUMAN14_TOML};
use acinonyx_camera::{Camera, Extrinsics, ModelHint, MotorMount};
use acinonyx_model::Skeleton;
use acinonyx_synth::NoiseModel;
use acinonyx_track::ControllerMode;
use acinonyx_tracksim::logs::{parse_encoder, parse_timestamps};
use acinonyx_tracksim::metrics::summarise;
use acinonyx_tracksim::scenario::{Scenario, Subject};
use acinonyx_tracksim::sim::simulate;
use acinonyx_tracksim::sim::TICK_HZ;
use anyhow::{bail, Context, Result};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};

/// Settings of a simulated recording.
#[derive(Clone, Debug)]
pub struct SimulateSettings {
    /// Scenario: `calibration` or a track-sim scenario.
    pub scenario: String,
    /// Controller of a tracker scenario.
    pub controller: ControllerMode,
    /// Mean detector latency (ms).
    pub latency_ms: f64,
    /// Detector miss probability.
    pub miss_rate: f64,
    /// Seed.
    pub seed: u64,
    /// Offset of the motor axis behind the optical centre in the calibration scenario (mm).
    pub lever_arm_mm: f64,
    /// Full width of the uniform clock jitter on every stamp (ms).
    pub clock_jitter_ms: f64,
    /// Probability that a frame is dropped.
    pub drop_rate: f64,
    /// track-sim's model options.
    pub model: acinonyx_tracksim::ModelArgs,
    /// Tracker scenarios: the 3-D capture's subject, rig and noise.
    pub capture: CaptureSettings,
}

fn stamp(ns: i64) -> String {
    format!(
        "{}.{:09}",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

/// The subject and detection noise of a tracker scenario's 3-D capture.
#[derive(Clone, Debug, Default)]
pub struct CaptureSettings {
    /// A `cameras.json` to read the rig's calibrations from (default: the built-in rig).
    pub rig: Option<PathBuf>,
    /// The recording of `rig` whose scenes to use (default [`capture::DEFAULT_RECORDING`]).
    pub recording: Option<String>,
    /// Skeleton (built-in name or file; default cheetah-24, human-14 for `human-…` scenarios).
    pub skeleton: Option<String>,
    /// A states file of the skeleton whose poses run the path (default: the skeleton's gait).
    pub trajectory: Option<PathBuf>,
    /// A noise model file (default: acinonyx-synth's built-in model).
    pub noise: Option<PathBuf>,
    /// No detection noise.
    pub no_noise: bool,
    /// Scale of the noise model's pixel standard deviations (core and outliers; rates unchanged),
    /// default 1.
    pub noise_scale: Option<f64>,
}

/// The simulated subject.
struct SubjectSpec {
    /// Its skeleton.
    skeleton: Skeleton,
    /// How metadata.json names it.
    reference: String,
    /// The skeleton file to ship with the capture (name relative to DIR, contents), if any.
    shipped: Option<(String, Vec<u8>)>,
    /// How it moves.
    gait: Gait,
}

/// The subject of a tracker scenario's capture.
fn subject(dir: &Path, s: &SimulateSettings) -> Result<SubjectSpec> {
    let c = &s.capture;
    let default = if s.scenario.starts_with("human") {
        "human-14"
    } else {
        "cheetah-24"
    };
    let name = c.skeleton.clone().unwrap_or_else(|| default.into());
    let (sk, reference, shipped) = if name == "human-14" {
        let abs = std::path::absolute(dir)
            .with_context(|| format!("{}: cannot resolve the folder's path", dir.display()))?;
        (
            human14(),
            abs.join("human-14.toml").display().to_string(),
            Some((
                "human-14.toml".to_string(),
                HUMAN14_TOML.as_bytes().to_vec(),
            )),
        )
    } else {
        (
            acinonyx_model::skeleton_named(&name, None)?,
            acinonyx_synth::trial::skeleton_reference(&name)?,
            None,
        )
    };
    let gait = match (&c.trajectory, sk.name()) {
        (Some(p), _) => Gait::States(acinonyx_synth::trial::read_states(p, &sk)?.1),
        (None, "cheetah-24") => Gait::Gallop,
        (None, "human-14") => Gait::Run,
        (None, other) => bail!(
            "skeleton {other}: no built-in gait (cheetah-24 gallops, human-14 runs); give its poses with --trajectory STATES.csv"
        ),
    };
    Ok(SubjectSpec {
        skeleton: sk,
        reference,
        shipped,
        gait,
    })
}

/// The subject's path at each time, as track-sim integrates it (1200 Hz ticks, linear between ticks).
pub fn scenario_path(sc: &Scenario, times: &[f64]) -> Vec<PathSample> {
    let dt = 1.0 / TICK_HZ as f64;
    let mut sub = Subject::start(sc);
    let mut k = 0u64;
    times
        .iter()
        .map(|&tf| {
            while (k + 1) as f64 * dt <= tf {
                sub.advance(sc, dt);
                k += 1;
            }
            let mut next = sub;
            next.advance(sc, dt);
            let a = ((tf - k as f64 * dt) / dt).clamp(0.0, 1.0);
            PathSample {
                t: tf,
                x: sub.x + a * (next.x - sub.x),
                y: sub.y + a * (next.y - sub.y),
                heading: sub.heading + a * (next.heading - sub.heading),
            }
        })
        .collect()
}

/// The files of a tracker scenario (module documentation), names relative to `dir`.
pub fn tracker_files(dir: &Path, s: &SimulateSettings) -> Result<Vec<(String, Vec<u8>)>> {
    if !(s.clock_jitter_ms.is_finite() && (0.0..=5.0).contains(&s.clock_jitter_ms)) {
        bail!(
            "clock jitter {} ms: expected 0..=5 ms (the frames are 10 ms apart at most 100 fps)",
            s.clock_jitter_ms
        );
    }
    if !(s.drop_rate.is_finite() && (0.0..0.5).contains(&s.drop_rate)) {
        bail!("drop rate {}: expected 0 <= p < 0.5", s.drop_rate);
    }
    check_lever_arm(s.lever_arm_mm)?;
    let cfg = acinonyx_tracksim::build_config(
        &s.scenario,
        s.controller,
        s.latency_ms,
        s.miss_rate,
        s.seed,
        &s.model,
        true,
    )?;
    let SubjectSpec {
        skeleton,
        reference: skeleton_ref,
        shipped,
        gait,
    } = subject(dir, s)?;
    let rig = match &s.capture.rig {
        Some(p) => read_rig(
            p,
            s.capture
                .recording
                .as_deref()
                .unwrap_or(capture::DEFAULT_RECORDING),
        )?,
        None => {
            if let Some(r) = &s.capture.recording {
                bail!(
                    "--rig-recording {r}: needs --rig CAMERAS.json (the built-in rig is {})",
                    capture::DEFAULT_RECORDING
                );
            }
            default_rig()
        }
    };
    let mut noise = match (&s.capture.noise, s.capture.no_noise) {
        (_, true) => NoiseModel::zero(),
        (Some(p), false) => NoiseModel::read(p)?,
        (None, false) => NoiseModel::builtin(),
    };
    if let Some(f) = s.capture.noise_scale {
        if !(f.is_finite() && (0.0..=10.0).contains(&f)) {
            bail!("--noise-scale {f}: expected a factor in [0, 10]");
        }
        for m in std::iter::once(&mut noise.default).chain(noise.markers.values_mut()) {
            m.sigma_px *= f;
            m.outlier_sigma_px *= f;
        }
        noise.source = format!("{} (pixel σ × {f})", noise.source);
    }
    let out = simulate(&cfg);
    let summary = summarise(&cfg, &out);
    let logs = out.logs.as_ref().expect("logs recorded");
    let mut rng = StdRng::seed_from_u64(s.seed ^ 0x5eed_1095);
    let half = s.clock_jitter_ms * 0.5e6;
    let jitter = |rng: &mut StdRng| -> i64 {
        if half > 0.0 {
            rng.random_range(-half..half).round() as i64
        } else {
            0
        }
    };
    // Frame stamps of both rotating cameras (one capture pipeline: a dropped frame is missing from every
    // camera's video): jitter per camera, unpadded nanoseconds.
    let frames = parse_timestamps(&logs.timestamps.join("\n"), "sim")?;
    let mut ts = [String::new(), String::new()];
    let mut term = String::from("[gstreamer] opening video source\n");
    let mut truth = String::from("frame,angle_rad\n");
    let mut last = [i64::MIN; 2];
    let mut kept = vec![];
    for (k, f) in frames.iter().enumerate() {
        for (c, ts) in ts.iter_mut().enumerate() {
            let ns = (f.t_ns + jitter(&mut rng)).max(last[c]);
            last[c] = ns;
            ts.push_str(&format!(
                "{}-{}{}\n",
                f.count,
                ns.div_euclid(1_000_000_000),
                ns.rem_euclid(1_000_000_000)
            ));
        }
        if rng.random::<f64>() < s.drop_rate {
            term.push_str("[gstreamer] gstDecoder -- skipping frame\n");
            term.push_str(&format!("[gstreamer] dropped frame {}\n", f.count));
            continue;
        }
        // The simulator's angle is the firmware's (tracker) convention; published = −firmware.
        truth.push_str(&format!("{},{:.12}\n", kept.len(), -out.frames[k].theta));
        kept.push(k);
    }
    // Encoder receive stamps: jitter, kept in order.
    let enc = parse_encoder(&logs.encoder.join("\n"), "sim")?;
    let mut encoder = String::new();
    let mut last = i64::MIN;
    for e in &enc {
        let ns = (e.t_ns + jitter(&mut rng)).max(last);
        last = ns;
        encoder.push_str(&format!("{}, {}\n", e.ticks as i16, stamp(ns)));
    }
    // The 3-D capture at each video frame's capture time.
    let video: Vec<i64> = (0..kept.len() as i64).collect();
    let times: Vec<f64> = kept.iter().map(|&k| out.frames[k].t).collect();
    let theta: Vec<f64> = kept.iter().map(|&k| -out.frames[k].theta).collect();
    let path = scenario_path(&cfg.scenario, &times);
    let states = path_states(&skeleton, &gait, &path)?;
    let lever = s.lever_arm_mm * 1e-3;
    let spec = CaptureSpec {
        skeleton: &skeleton,
        skeleton_ref,
        animal: None,
        fps: cfg.fps,
        frames: &video,
        path: &path,
        states: &states,
        theta: &theta,
        mounts: mounts(&rig, lever),
        noise: &noise,
        seed: s.seed,
        description: serde_json::json!({
            "scenario": s.scenario, "controller": cfg.mode.name(), "latency_ms": s.latency_ms,
            "miss_rate": s.miss_rate, "seed": s.seed, "lever_arm_mm": s.lever_arm_mm,
            "rig": rig.source, "noise": noise.source,
        }),
    };
    let cap = capture(&rig, &spec)?;
    let mut summary = serde_json::to_value(&summary)?;
    summary["capture"] = cap.stats;
    let mut files = vec![
        ("logs/1_timestamps-sim.txt".into(), ts[0].clone().into_bytes()),
        ("logs/2_timestamps-sim.txt".into(), ts[1].clone().into_bytes()),
        ("logs/encoder_vals-sim.txt".into(), encoder.into_bytes()),
        ("logs/terminal_logs-sim.txt".into(), term.into_bytes()),
        (
            "logs/kf_vals-sim.txt".into(),
            (logs.kf.join("\n") + "\n").into_bytes(),
        ),
        (
            "logs/yolo_cmds-sim.txt".into(),
            (logs.yolo.join("\n") + "\n").into_bytes(),
        ),
        ("truth/encoder/cam1.csv".into(), truth.clone().into_bytes()),
        ("truth/encoder/cam2.csv".into(), truth.into_bytes()),
        (
            "truth/mount.json".into(),
            (serde_json::to_string_pretty(&mount_json(
                &spec.mounts,
                &format!("true mount: the motor axis cam1's y axis, {} mm behind its optical centre", s.lever_arm_mm),
            ))? + "\n")
                .into_bytes(),
        ),
        (
            "truth/mount-no-lever-arm.json".into(),
            (serde_json::to_string_pretty(&mount_json(
                &mounts(&rig, 0.0),
                "the rig's geometry without the lever arm: the motor axis through cam1's optical centre",
            ))? + "\n")
                .into_bytes(),
        ),
        (
            "summary.json".into(),
            (serde_json::to_string_pretty(&summary)? + "\n").into_bytes(),
        ),
    ];
    files.extend(cap.files);
    files.extend(shipped);
    Ok(files)
}

fn check_lever_arm(mm: f64) -> Result<()> {
    if !(mm.is_finite() && mm.abs() <= 100.0) {
        bail!("--lever-arm-mm {mm}: expected within ±100 mm (the calibration's bound)");
    }
    Ok(())
}

const K: [[f64; 3]; 3] = [[960.0, 0.0, 960.0], [0.0, 965.0, 560.0], [0.0, 0.0, 1.0]];
const D: [f64; 4] = [0.1, -0.05, 0.01, 0.0];
const CALIB_FRAMES: usize = 18;

/// The calibration scenario's camera at encoder zero: at (0, 0, 1) m looking along world +y.
pub fn calibration_zero_pose() -> Extrinsics {
    Extrinsics::new(
        [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
        [0.0, 1.0, 0.0],
    )
}

/// The calibration scenario's true mount: α = 3°, γ = −2°, the axis 30 mm to the right of and
/// `lever_arm_mm` behind the optical centre (c_CM is the axis point nearest the centre).
pub fn calibration_mount(lever_arm_mm: f64) -> MotorMount {
    let m = MotorMount::from_angles(0.0, 3f64.to_radians(), -2f64.to_radians(), [0.0; 3]);
    let u = [0.03, 0.0, -lever_arm_mm * 1e-3];
    let c = std::array::from_fn(|i| (0..3).map(|k| m.r_cm[k][i] * u[k]).sum());
    MotorMount { c_cm: c, ..m }
}

/// The files of the calibration scenario (module documentation), names relative to DIR.
pub fn calibration_files(s: &SimulateSettings) -> Result<Vec<(String, Vec<u8>)>> {
    check_lever_arm(s.lever_arm_mm)?;
    let e0 = calibration_zero_pose();
    let mat = |r: &[[f64; 3]; 3]| format!("{:?}", r.map(|row| row.to_vec()).to_vec());
    let scene = format!(
        r#"{{"camera_resolution": [1920, 1080], "cameras": [{{"k": {}, "d": {:?}, "r": {}, "t": {:?}}}]}}"#,
        mat(&K),
        D.to_vec(),
        mat(&e0.r),
        e0.t.to_vec()
    ) + "\n";
    let mut corners = vec![];
    for (b, (y0, tilt, x0)) in [(1.6, 0.6f64, -0.2), (2.6, -0.4f64, 0.1)]
        .iter()
        .enumerate()
    {
        for i in 0..8 {
            for j in 0..5 {
                let (u, w) = (i as f64 * 0.09 - 0.315, j as f64 * 0.09 - 0.18);
                corners.push((
                    100 * b + 8 * j + i,
                    [x0 + u * tilt.cos(), y0 + u * tilt.sin(), 1.0 + w],
                ));
            }
        }
    }
    let mut board = String::from("corner,x,y,z\n");
    for (id, p) in &corners {
        board.push_str(&format!("{id},{},{},{}\n", p[0], p[1], p[2]));
    }
    let cam = Camera::from_kdrt("cam1", [1920, 1080], K, &D, e0.r, e0.t, ModelHint::Auto)?;
    let m = calibration_mount(s.lever_arm_mm);
    let mut rng = StdRng::seed_from_u64(s.seed);
    let px = Normal::new(0.0, 0.5)?;
    let enc_err = Normal::new(0.0, 0.3f64.to_radians())?;
    let mut enc = String::from("frame,angle_rad\n");
    let mut obs = String::from("frame,camera,corner,x,y\n");
    let mut deltas = vec![];
    for f in 0..CALIB_FRAMES {
        let true_theta = -0.35 + 0.7 * f as f64 / (CALIB_FRAMES - 1) as f64;
        let delta: f64 = enc_err.sample(&mut rng);
        deltas.push(delta.to_degrees());
        enc.push_str(&format!("{f},{:.12}\n", true_theta - delta));
        let e = m.extrinsics(&e0, true_theta);
        for (id, p) in &corners {
            let Some(uv) = cam.project(&e, *p) else {
                continue;
            };
            obs.push_str(&format!(
                "{f},cam1,{id},{:.4},{:.4}\n",
                uv[0] + px.sample(&mut rng),
                uv[1] + px.sample(&mut rng)
            ));
        }
    }
    let truth = serde_json::json!({
        "cam1": {
            "r_cm": m.r_cm,
            "c_cm_m": m.c_cm,
            "angles_deg": [0.0, 3.0, -2.0],
            "encoder_errors_deg": deltas,
        }
    });
    Ok(vec![
        ("calibration/scene.json".into(), scene.into_bytes()),
        ("calibration/board.csv".into(), board.into_bytes()),
        ("calibration/corners.csv".into(), obs.into_bytes()),
        ("calibration/encoder/cam1.csv".into(), enc.into_bytes()),
        (
            "truth/mount.json".into(),
            (serde_json::to_string_pretty(&truth)? + "\n").into_bytes(),
        ),
    ])
}

/// Simulate and write DIR (all or nothing).
pub fn run_simulate(dir: &Path, s: &SimulateSettings) -> Result<()> {
    let files = if s.scenario == "calibration" {
        calibration_files(s)?
    } else {
        tracker_files(dir, s)?
    };
    acinonyx::output::write_folder(dir, &files)
}
