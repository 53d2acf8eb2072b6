//! `rig simulate` of a tracker scenario, then `rig sync` of its logs: the closed loop's recording with
//! clock jitter and dropped frames synchronises back to each video frame's true encoder angle, within the
//! error the jitter allows (|θ̇| × half the jitter width) plus quantisation and interpolation.

use acinonyx_rig::simulate::{run_simulate, SimulateSettings};
use acinonyx_rig::sync::{run_sync, SyncSettings};

fn settings(scenario: &str) -> SimulateSettings {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        model: acinonyx_tracksim::ModelArgs,
    }
    SimulateSettings {
        scenario: scenario.into(),
        controller: acinonyx_track::ControllerMode::Best,
        latency_ms: 100.0,
        miss_rate: 0.3,
        seed: 2,
        lever_arm_mm: 50.0,
        clock_jitter_ms: 1.0,
        drop_rate: 0.03,
        model: <Cli as clap::Parser>::parse_from(["x"]).model,
        capture: Default::default(),
    }
}

#[test]
fn simulated_logs_sync_back_to_the_true_angles() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sim");
    run_simulate(&dir, &settings("cheetah-25ms-10m")).unwrap();
    for f in [
        "logs/1_timestamps-sim.txt",
        "logs/2_timestamps-sim.txt",
        "logs/encoder_vals-sim.txt",
        "logs/terminal_logs-sim.txt",
        "summary.json",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert!(summary["central20_fraction_in_travel"].is_number());
    let report = run_sync(
        &dir.join("logs"),
        &dir.join("trial"),
        SyncSettings::default(),
    )
    .unwrap();
    // Both rotating cameras (one motor, one shared encoder log, their own frame stamps).
    assert_eq!(report.cameras.len(), 2);
    for (c, cam) in ["cam1", "cam2"].iter().enumerate() {
        let r = &report.cameras[c];
        assert!(r.frames_dropped > 0, "some frames dropped");
        let truth =
            acinonyx_io::read_encoder_csv(dir.join(format!("truth/encoder/{cam}.csv"))).unwrap();
        let got =
            acinonyx_io::read_encoder_csv(dir.join(format!("trial/encoder/{cam}.csv"))).unwrap();
        assert_eq!(got.frames, truth.frames, "the same video frames");
        // The motor's largest rate from the true angles (60 fps), and the error bound.
        let fps = summary["fps"].as_f64().unwrap();
        let rate = truth
            .angles
            .windows(2)
            .map(|w| (w[1] - w[0]).abs() * fps)
            .fold(0.0, f64::max);
        let bound = rate * 1.0e-3 + 2.0 * std::f64::consts::PI / 102_000.0 + 1e-4;
        let worst = got
            .angles
            .iter()
            .zip(&truth.angles)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{} video frames ({} dropped): worst angle error {:.3} mrad, bound {:.3} mrad (max rate {rate:.2} rad/s)",
            got.frames.len(),
            r.frames_dropped,
            worst * 1e3,
            bound * 1e3
        );
        assert!(worst <= bound, "{worst} > {bound}");
    }
}

#[test]
fn unknown_scenario_is_an_error_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sim");
    let e = format!("{:#}", run_simulate(&dir, &settings("zebra")).unwrap_err());
    assert!(e.contains("zebra") && e.contains("cheetah-25ms-10m"), "{e}");
    let mut s = settings("calibration");
    s.lever_arm_mm = 500.0;
    assert!(run_simulate(&dir, &s).is_err());
    assert!(!dir.exists());
}
