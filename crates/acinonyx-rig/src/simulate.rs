//! `rig simulate`: synthetic rig recordings for the rig's own workflows.
//!
//! * A tracker scenario of `track-sim` (`cheetah-25ms-10m`, …): the closed loop of `acinonyx-tracksim`
//!   (controller `best` by default, detector latency and misses as in track-sim) is run with its rig-format
//!   logs, which are then given the quirks of a real recording (tracker-reference.md §10): clock jitter on
//!   every frame stamp and encoder receive stamp, and dropped frames (a `skipping` line in the terminal log,
//!   the frame missing from the video). Written: `DIR/logs/` (`1_timestamps-sim.txt`,
//!   `1_encoder_vals-sim.txt`, `1_terminal_logs-sim.txt`, `kf_vals-sim.txt`, `yolo_cmds-sim.txt`),
//!   `DIR/trial/metadata.json` (the rotating camera `cam1`, for `rig sync DIR/logs --trial DIR/trial`),
//!   `DIR/truth/encoder/cam1.csv` (the true published angle at each video frame's capture time) and
//!   `DIR/summary.json` (the track-sim metrics).
//! * `calibration`: a static checkerboard (two boards at different depths) seen by a camera on a motor
//!   turning over ±20°, with a known mount (tilted axis, `--lever-arm-mm` offset of the axis behind the
//!   optical centre), 0.5 px corner noise and per-frame encoder errors (σ 0.3°). Written:
//!   `DIR/calibration/` (`rig calibrate`'s input) and `DIR/truth/mount.json`.
//!
//! The cameras of the calibration scenario are synthetic (1920×1080 fisheye, f = 960 px).

use std::path::Path;

use acinonyx_camera::{Camera, Extrinsics, ModelHint, MotorMount};
use acinonyx_track::ControllerMode;
use acinonyx_tracksim::logs::{parse_encoder, parse_timestamps};
use acinonyx_tracksim::metrics::summarise;
use acinonyx_tracksim::sim::simulate;
use anyhow::{bail, Result};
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
}

fn stamp(ns: i64) -> String {
    format!(
        "{}.{:09}",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

/// The files of a tracker scenario (module documentation), names relative to DIR.
pub fn tracker_files(s: &SimulateSettings) -> Result<Vec<(String, Vec<u8>)>> {
    if !(s.clock_jitter_ms.is_finite() && (0.0..=5.0).contains(&s.clock_jitter_ms)) {
        bail!(
            "clock jitter {} ms: expected 0..=5 ms (the frames are 10 ms apart at most 100 fps)",
            s.clock_jitter_ms
        );
    }
    if !(s.drop_rate.is_finite() && (0.0..0.5).contains(&s.drop_rate)) {
        bail!("drop rate {}: expected 0 <= p < 0.5", s.drop_rate);
    }
    let cfg = acinonyx_tracksim::build_config(
        &s.scenario,
        s.controller,
        s.latency_ms,
        s.miss_rate,
        s.seed,
        &s.model,
        true,
    )?;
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
    // Frame stamps: jitter, unpadded nanoseconds, dropped frames.
    let frames = parse_timestamps(&logs.timestamps.join("\n"), "sim")?;
    let mut ts = String::new();
    let mut term = String::from("[gstreamer] opening video source\n");
    let mut truth = String::from("frame,angle_rad\n");
    let mut video = 0i64;
    let mut last = i64::MIN;
    for (k, f) in frames.iter().enumerate() {
        let ns = (f.t_ns + jitter(&mut rng)).max(last);
        last = ns;
        ts.push_str(&format!(
            "{}-{}{}\n",
            f.count,
            ns.div_euclid(1_000_000_000),
            ns.rem_euclid(1_000_000_000)
        ));
        if rng.random::<f64>() < s.drop_rate {
            term.push_str("[gstreamer] gstDecoder -- skipping frame\n");
            term.push_str(&format!("[gstreamer] dropped frame {}\n", f.count));
            continue;
        }
        // The simulator's angle is the firmware's (tracker) convention; published = −firmware.
        truth.push_str(&format!("{video},{:.12}\n", -out.frames[k].theta));
        video += 1;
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
    let meta = serde_json::json!({ "fps": cfg.fps, "cameras": ["cam1"] });
    Ok(vec![
        ("logs/1_timestamps-sim.txt".into(), ts.into_bytes()),
        ("logs/1_encoder_vals-sim.txt".into(), encoder.into_bytes()),
        ("logs/1_terminal_logs-sim.txt".into(), term.into_bytes()),
        (
            "logs/kf_vals-sim.txt".into(),
            (logs.kf.join("\n") + "\n").into_bytes(),
        ),
        (
            "logs/yolo_cmds-sim.txt".into(),
            (logs.yolo.join("\n") + "\n").into_bytes(),
        ),
        (
            "trial/metadata.json".into(),
            (serde_json::to_string_pretty(&meta)? + "\n").into_bytes(),
        ),
        ("truth/encoder/cam1.csv".into(), truth.into_bytes()),
        (
            "summary.json".into(),
            (serde_json::to_string_pretty(&summary)? + "\n").into_bytes(),
        ),
    ])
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
    if !(s.lever_arm_mm.is_finite() && s.lever_arm_mm.abs() <= 100.0) {
        bail!(
            "--lever-arm-mm {}: expected within ±100 mm (the calibration's bound)",
            s.lever_arm_mm
        );
    }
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
        tracker_files(s)?
    };
    acinonyx::output::write_folder(dir, &files)
}
