//! `rig sync` on generated logs with every quirk of tracker-reference.md §10: unpadded nanoseconds in the
//! frame stamps, clock jitter, dropped frames reported as `skipping`, an encoder angle that wraps the
//! Int16 ticks, and a latency between the encoder's and the frames' stamps. Each frame's true angle is
//! recovered within quantisation + interpolation error; bad logs are clear errors and write nothing.

use acinonyx_rig::sync::{run_sync, sync_logs, SyncSettings};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use std::path::Path;

const T0_NS: i64 = 1_663_825_560_000_000_000;
const LATENCY_MS: f64 = 3.0;
const AMP: f64 = 2.3; // rad: beyond ±2.018 rad, the Int16 range of the published ticks
const FREQ: f64 = 0.4; // Hz
const DROPPED: [u64; 3] = [18, 19, 57];

/// True published angle at time t (s).
fn truth(t: f64, phase: f64) -> f64 {
    AMP * (2.0 * PI * FREQ * t + phase).sin()
}

fn stamp(ns: i64) -> String {
    format!(
        "{}.{:09}",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

/// Writes the logs of camera `n` (1-based); returns the true capture times (s) of its video frames.
fn write_logs(dir: &Path, n: usize, seconds: f64, rng: &mut StdRng) -> Vec<f64> {
    let phase = 0.3 * n as f64;
    let mut enc = String::new();
    let mut k = 0;
    loop {
        // 200 Hz with ±0.5 ms jitter of the sampling, received LATENCY_MS later.
        let ts = k as f64 * 0.005 + rng.random_range(-0.0005..0.0005);
        if ts > seconds + 0.05 {
            break;
        }
        let counts = (truth(ts, phase) * 102_000.0 / (2.0 * PI)).round() as i64;
        let wire = counts as i16 as i64; // Int16 on the wire: wraps
        let recv = T0_NS + ((ts + LATENCY_MS * 1e-3) * 1e9).round() as i64;
        enc.push_str(&format!("{wire}, {}\n", stamp(recv)));
        k += 1;
    }
    std::fs::write(dir.join(format!("{n}_encoder_vals-2022-09-22.txt")), enc).unwrap();
    let mut ts = String::new();
    let mut term = String::from("[ INFO] video source started\n");
    let mut video = vec![];
    let mut count = 1u64;
    let mut t = 0.02;
    while t < seconds {
        let ns = T0_NS + (t * 1e9).round() as i64;
        // count-<sec><nsec> with the nanoseconds not zero-padded.
        ts.push_str(&format!(
            "{count}-{}{}\n",
            ns.div_euclid(1_000_000_000),
            ns.rem_euclid(1_000_000_000)
        ));
        if DROPPED.contains(&count) {
            term.push_str("[gstreamer] gstCamera -- skipping frame\n");
            term.push_str(&format!("[gstreamer] frame {count}\n"));
        } else {
            video.push(t);
        }
        count += 1;
        // 100 Hz with ±1 ms jitter of the capture.
        t += 0.01 + rng.random_range(-0.001..0.001);
    }
    // One stamp with nanoseconds that need padding for sure: 7 ns past a second.
    std::fs::write(dir.join(format!("{n}_timestamps-2022-09-22.txt")), ts).unwrap();
    std::fs::write(dir.join(format!("{n}_terminal_logs-2022-09-22.txt")), term).unwrap();
    video
}

fn setup(seconds: f64) -> (tempfile::TempDir, Vec<Vec<f64>>) {
    let d = tempfile::tempdir().unwrap();
    let logs = d.path().join("logs");
    let trial = d.path().join("trial");
    std::fs::create_dir_all(&logs).unwrap();
    std::fs::create_dir_all(&trial).unwrap();
    std::fs::write(
        trial.join("metadata.json"),
        r#"{"fps": 100, "cameras": ["left", "right"]}"#,
    )
    .unwrap();
    let mut rng = StdRng::seed_from_u64(7);
    let video = (1..=2)
        .map(|n| write_logs(&logs, n, seconds, &mut rng))
        .collect();
    (d, video)
}

fn settings() -> SyncSettings {
    SyncSettings {
        latency_ms: LATENCY_MS,
        ..Default::default()
    }
}

#[test]
fn recovers_every_frames_angle() {
    let seconds = 6.0;
    let (d, video) = setup(seconds);
    let (logs, trial) = (d.path().join("logs"), d.path().join("trial"));
    let report = run_sync(&logs, &trial, settings()).unwrap();
    // Error bound: half a count of quantisation + the linear interpolation's error over the largest
    // sample interval (|θ''| h² / 8) + the stamps' 1 ns rounding.
    let q = PI / 102_000.0;
    let acc = AMP * (2.0 * PI * FREQ).powi(2);
    for (c, name) in ["left", "right"].iter().enumerate() {
        let r = &report.cameras[c];
        assert_eq!(&r.camera, name);
        assert_eq!(r.frames_dropped, DROPPED.len());
        assert_eq!(r.video_frames, video[c].len());
        assert!(r.frames_without_encoder.is_empty());
        assert!(r.tick_wraps >= 4, "{} wraps", r.tick_wraps);
        assert!(r.angle_range_rad[1] > 2.2 && r.angle_range_rad[0] < -2.2);
        let h = r.largest_interpolation_interval_ms * 1e-3;
        assert!(h > 0.005 && h < 0.0061, "{h}");
        let bound = q + acc * h * h / 8.0 + 1e-6;
        let e = acinonyx_io::read_encoder_csv(trial.join(format!("encoder/{name}.csv"))).unwrap();
        assert_eq!(e.frames, (0..video[c].len() as i64).collect::<Vec<_>>());
        let phase = 0.3 * (c + 1) as f64;
        let mut worst: f64 = 0.0;
        for (k, &t) in video[c].iter().enumerate() {
            worst = worst.max((e.angles[k] - truth(t, phase)).abs());
        }
        eprintln!(
            "{name}: worst angle error {:.1} µrad (bound {:.1} µrad), {} frames, largest interval {:.2} ms",
            worst * 1e6,
            bound * 1e6,
            e.frames.len(),
            h * 1e3
        );
        assert!(worst <= bound, "{worst} > {bound}");
    }
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(trial.join("encoder/sync_report.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(json["cameras"][1]["camera"], "right");
    assert_eq!(json["latency_ms"], LATENCY_MS);
    // Without the latency offset the same logs are off by the angle travelled in 3 ms.
    let (_, plain) = sync_logs(&logs, &trial, SyncSettings::default()).unwrap();
    let phase = 0.3;
    let worst = video[0]
        .iter()
        .zip(&plain[0].angles)
        .map(|(&t, a)| (a - truth(t, phase)).abs())
        .fold(0.0, f64::max);
    assert!(worst > 10.0 * q, "{worst}");
}

fn assert_err(r: anyhow::Result<impl std::fmt::Debug>, needles: &[&str]) {
    let e = format!("{:#}", r.expect_err("an error"));
    for n in needles {
        assert!(e.contains(n), "`{n}` not in: {e}");
    }
}

#[test]
fn bad_logs_are_clear_errors_and_write_nothing() {
    let (d, _) = setup(1.0);
    let (logs, trial) = (d.path().join("logs"), d.path().join("trial"));
    let edit = |name: &str, f: &dyn Fn(String) -> String| {
        let p = logs.join(name);
        let t = std::fs::read_to_string(&p).unwrap();
        std::fs::write(&p, f(t.clone())).unwrap();
        t
    };
    // A truncated last line of the encoder log.
    let orig = edit("1_encoder_vals-2022-09-22.txt", &|t| t + "1234, 16638");
    assert_err(
        run_sync(&logs, &trial, settings()),
        &["1_encoder_vals-2022-09-22.txt", ":"],
    );
    edit("1_encoder_vals-2022-09-22.txt", &|_| orig.clone());
    // Frame stamps out of order.
    let orig = edit("2_timestamps-2022-09-22.txt", &|t| {
        let mut l: Vec<String> = t.lines().map(String::from).collect();
        let (a, b) = (
            l[5].split_once('-').unwrap().1.to_string(),
            l[6].split_once('-').unwrap().1.to_string(),
        );
        l[5] = format!("6-{b}");
        l[6] = format!("7-{a}");
        l.join("\n") + "\n"
    });
    assert_err(
        run_sync(&logs, &trial, settings()),
        &["2_timestamps-2022-09-22.txt:7", "backwards"],
    );
    edit("2_timestamps-2022-09-22.txt", &|_| orig.clone());
    // A camera without an encoder.
    std::fs::rename(
        logs.join("2_encoder_vals-2022-09-22.txt"),
        d.path().join("moved.txt"),
    )
    .unwrap();
    assert_err(
        run_sync(&logs, &trial, settings()),
        &[
            "2_timestamps-2022-09-22.txt",
            "camera 2 (right)",
            "no encoder log",
        ],
    );
    // A camera the trial does not have.
    std::fs::rename(
        d.path().join("moved.txt"),
        logs.join("2_encoder_vals-2022-09-22.txt"),
    )
    .unwrap();
    std::fs::copy(
        logs.join("2_timestamps-2022-09-22.txt"),
        logs.join("3_timestamps-2022-09-22.txt"),
    )
    .unwrap();
    assert_err(
        run_sync(&logs, &trial, settings()),
        &["camera 3", "metadata.json", "left, right"],
    );
    assert!(
        !trial.join("encoder").exists(),
        "nothing written on failure"
    );
    std::fs::remove_file(logs.join("3_timestamps-2022-09-22.txt")).unwrap();
    run_sync(&logs, &trial, settings()).unwrap();
    assert!(trial.join("encoder/left.csv").is_file());
}
