//! `rig calibrate` recovers a known camera-on-motor mount (tilted axis, lever arm, per-frame encoder
//! errors) from the synthetic board corners of `rig simulate --scenario calibration` (0.5 px noise); bad
//! input is a clear error.

use acinonyx_camera::{Extrinsics, MotorMount};
use acinonyx_rig::calibrate::{run_calibrate, CalibSettings};
use acinonyx_rig::simulate::{
    calibration_mount, calibration_zero_pose, run_simulate, SimulateSettings,
};
use std::path::{Path, PathBuf};

fn settings() -> SimulateSettings {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        model: acinonyx_tracksim::ModelArgs,
    }
    SimulateSettings {
        scenario: "calibration".into(),
        controller: acinonyx_track::ControllerMode::Best,
        latency_ms: 0.0,
        miss_rate: 0.0,
        seed: 11,
        lever_arm_mm: 50.0,
        clock_jitter_ms: 0.0,
        drop_rate: 0.0,
        model: <Cli as clap::Parser>::parse_from(["x"]).model,
        capture: Default::default(),
    }
}

fn zero() -> Extrinsics {
    calibration_zero_pose()
}

fn true_mount() -> MotorMount {
    calibration_mount(50.0)
}

const FRAMES: usize = 18;

fn write(dir: &Path, name: &str, text: &str) {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

/// Simulates the calibration scenario into `dir` and returns the calibration folder and the true
/// per-frame encoder errors (rad).
fn make(dir: &Path) -> (PathBuf, Vec<f64>) {
    run_simulate(dir, &settings()).unwrap();
    let truth: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("truth/mount.json")).unwrap())
            .unwrap();
    let deltas = truth["cam1"]["encoder_errors_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap().to_radians())
        .collect();
    (dir.join("calibration"), deltas)
}

#[test]
fn recovers_a_known_mount() {
    let d = tempfile::tempdir().unwrap();
    let (dir, deltas) = make(d.path());
    let out = d.path().join("out/mount.json");
    let res = run_calibrate(&dir, &out, CalibSettings::default()).unwrap();
    let r = &res[0];
    let m = true_mount();
    let c_err: Vec<f64> = (0..3).map(|k| (r.c_cm_m[k] - m.c_cm[k]) * 1e3).collect();
    let (a_err, g_err) = (r.angles_deg[1] - 3.0, r.angles_deg[2] + 2.0);
    let d_err = r
        .encoder_errors
        .iter()
        .zip(&deltas)
        .map(|(e, t)| (e.delta_deg - t.to_degrees()).abs())
        .fold(0.0, f64::max);
    eprintln!(
        "alpha error {a_err:.4}° (sd {:.4}°), gamma error {g_err:.4}° (sd {:.4}°), c_CM error {c_err:.2?} mm \
         (sd {:.2?}), worst encoder error {d_err:.4}°, RMS {:.3} px, {} iterations",
        r.sd.alpha_deg, r.sd.gamma_deg, r.sd.c_cm_mm, r.rms_px, r.iterations
    );
    assert!(a_err.abs() < 0.1 && g_err.abs() < 0.1, "{a_err} {g_err}");
    assert!(c_err.iter().all(|e| e.abs() < 2.0), "{c_err:?}");
    assert!(d_err < 0.1, "{d_err}");
    assert!(r.rms_px < 1.0, "{}", r.rms_px);
    // The standard deviations are those of the errors' size: none zero, none far too small.
    assert!(r.sd.alpha_deg > 0.0 && a_err.abs() < 5.0 * r.sd.alpha_deg);
    for (e, sd) in c_err.iter().zip(&r.sd.c_cm_mm) {
        assert!(*sd > 0.0 && e.abs() < 5.0 * sd + 0.01, "{e} vs sd {sd}");
    }
    // The file is what reconstruct reads.
    let read = acinonyx_io::read_mounts(&out).unwrap();
    assert_eq!(read["cam1"].c_cm_m, r.c_cm_m);
    // The mount reproduces the true per-frame extrinsics (up to the unobservable parts).
    let e0 = zero();
    let (got, want) = (r.mount().extrinsics(&e0, 0.3), m.extrinsics(&e0, 0.3));
    for i in 0..3 {
        assert!((got.t[i] - want.t[i]).abs() < 2e-3);
    }
}

#[test]
fn bad_calibration_input_is_a_clear_error() {
    let t = tempfile::tempdir().unwrap();
    let (d, _) = make(t.path());
    let out = t.path().join("mount.json");
    let p = d.join("corners.csv");
    let orig = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, format!("{orig}3,cam1,7\n")).unwrap();
    let e = format!(
        "{:#}",
        run_calibrate(&d, &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("corners.csv") && e.contains("line"), "{e}");
    std::fs::write(&p, format!("{orig}3,cam2,7,1,1\n")).unwrap();
    let e = format!(
        "{:#}",
        run_calibrate(&d, &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("cam2"), "{e}");
    std::fs::write(&p, &orig).unwrap();
    std::fs::remove_file(d.join("encoder/cam1.csv")).unwrap();
    let e = format!(
        "{:#}",
        run_calibrate(&d, &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("cam1.csv"), "{e}");
    // All encoder angles equal: the motor did not turn.
    let mut enc = String::from("frame,angle_rad\n");
    for f in 0..FRAMES {
        enc.push_str(&format!("{f},0.1\n"));
    }
    write(&d, "encoder/cam1.csv", &enc);
    let e = format!(
        "{:#}",
        run_calibrate(&d, &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("spanning 0.00°"), "{e}");
    assert!(!out.exists(), "nothing written on failure");
}
