//! The whole rig workflow on a simulated capture: `rig simulate` of a tracker scenario (the closed loop
//! turning the rotating pair while a galloping cheetah-24 runs the pass), `rig sync` of its logs into the
//! rotating trial, the true mount copied into it (as `rig calibrate` would write it), reconstruction of the
//! rotating and the static trial, and `evaluate` against the truth.

use acinonyx_rig::simulate::{run_simulate, CaptureSettings, SimulateSettings};
use acinonyx_rig::sync::{run_sync, SyncSettings};
use std::path::Path;

fn settings(scenario: &str, capture: CaptureSettings) -> SimulateSettings {
    #[derive(clap::Parser)]
    struct Cli {
        #[command(flatten)]
        model: acinonyx_tracksim::ModelArgs,
    }
    SimulateSettings {
        scenario: scenario.into(),
        controller: acinonyx_track::ControllerMode::Best,
        latency_ms: 0.0,
        miss_rate: 0.0,
        seed: 1,
        lever_arm_mm: 50.0,
        clock_jitter_ms: 1.0,
        drop_rate: 0.01,
        model: <Cli as clap::Parser>::parse_from(["x"]).model,
        capture,
    }
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// Reconstructs `trial` over the span summary.json gives for `pair` and scores it against the truth:
/// (frames compared, MPE, MPJPE) in mm.
fn score(
    dir: &Path,
    trial: &str,
    pair: &str,
    method: acinonyx::Method,
    out: &str,
) -> (usize, f64, f64) {
    score_with(dir, trial, pair, method, out, None)
}

fn score_with(
    dir: &Path,
    trial: &str,
    pair: &str,
    method: acinonyx::Method,
    out: &str,
    refine_encoder: Option<acinonyx::EncoderRefinement>,
) -> (usize, f64, f64) {
    let span = &summary(dir)["capture"][pair]["span"];
    let opts = acinonyx::ReconstructOptions {
        start: span[0].as_i64(),
        end: span[1].as_i64(),
        method,
        refine_encoder,
        ..Default::default()
    };
    let t = acinonyx::load_trial(&dir.join(trial), &opts).unwrap();
    let rec = acinonyx::reconstruct(&t, &opts, &mut |_| {}).unwrap();
    rec.write(&dir.join(out), false).unwrap();
    let rep = acinonyx_eval::evaluate(&acinonyx_eval::EvaluateArgs {
        reference: dir.join("truth"),
        estimate: dir.join(out),
        json: true,
        animal: None,
        fps: None,
        skeleton: None,
    })
    .unwrap();
    let m = rep.metrics;
    println!(
        "{trial} ({out}): {} frames, MPE {:.1} mm, MPJPE {:.1} mm",
        m.n_frames,
        m.mpe_mm.unwrap(),
        m.mpjpe_mm.unwrap()
    );
    (m.n_frames, m.mpe_mm.unwrap(), m.mpjpe_mm.unwrap())
}

fn sync_with_mount(dir: &Path, trial: &str) {
    run_sync(&dir.join("logs"), &dir.join(trial), SyncSettings::default()).unwrap();
    std::fs::copy(
        dir.join("truth/mount.json"),
        dir.join(trial).join("encoder/mount.json"),
    )
    .unwrap();
}

#[test]
fn exact_points_triangulate_to_the_truth_through_the_synced_rotation() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sim");
    let capture = CaptureSettings {
        no_noise: true,
        ..Default::default()
    };
    // Without clock jitter the synchronised angle is the true one up to the encoder's quantisation and
    // the linear interpolation between its 200 Hz samples.
    let s = SimulateSettings {
        clock_jitter_ms: 0.0,
        ..settings("cheetah-25ms-10m", capture)
    };
    run_simulate(&dir, &s).unwrap();
    for f in [
        "trial/metadata.json",
        "trial/extrinsic_calib/2_cam_scene_sba.json",
        "trial/points2d/cam1.csv",
        "trial/points2d/cam2.csv",
        "static/points2d/cam3.csv",
        "both/points2d/cam4.csv",
        "truth/positions.csv",
        "truth/states.csv",
        "truth/mount.json",
        "logs/2_timestamps-sim.txt",
    ] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    assert!(
        !dir.join("trial/encoder").exists(),
        "the angles come from rig sync"
    );
    let s = summary(&dir);
    let (rot, stat) = (
        s["capture"]["rotating"]["frames_reconstructable"]
            .as_u64()
            .unwrap(),
        s["capture"]["static"]["frames_reconstructable"]
            .as_u64()
            .unwrap(),
    );
    println!("frames reconstructable: rotating {rot}, static {stat}");
    assert!(
        rot > stat + 10,
        "the rotating pair keeps the subject longer"
    );
    // Without the encoder angles the rotating cameras are taken at encoder zero: far off.
    let (_, mpe_zero, _) = score(&dir, "trial", "rotating", acinonyx::Method::Tri, "tri-zero");
    assert!(mpe_zero > 1000.0, "MPE {mpe_zero} mm without the rotation");
    sync_with_mount(&dir, "trial");
    // Exact points through the synchronised angles and the true mount: the pairwise triangulation is
    // the truth (the mount without the lever arm is not).
    let (n, mpe, _) = score(&dir, "trial", "rotating", acinonyx::Method::Tri, "tri");
    assert!(n as u64 >= rot, "{n} frames compared");
    assert!(mpe < 5.0, "rotating pair: MPE {mpe} mm");
    std::fs::copy(
        dir.join("truth/mount-no-lever-arm.json"),
        dir.join("trial/encoder/mount.json"),
    )
    .unwrap();
    let (_, mpe_lever, _) = score(
        &dir,
        "trial",
        "rotating",
        acinonyx::Method::Tri,
        "tri-lever",
    );
    assert!(
        mpe_lever > 5.0 * mpe.max(1.0),
        "without the lever arm: MPE {mpe_lever} mm"
    );
    let (_, mpe, _) = score(
        &dir,
        "static",
        "static",
        acinonyx::Method::Tri,
        "tri-static",
    );
    assert!(mpe < 1.0, "static pair: MPE {mpe} mm");
    // The four-camera trial: encoder files for the rotating pair only, the static pair fixed.
    sync_with_mount(&dir, "both");
    assert!(!dir.join("both/encoder/cam3.csv").exists());
    let (n, mpe, _) = score(&dir, "both", "both", acinonyx::Method::Tri, "tri-both");
    assert!(n as u64 > rot, "{n} frames");
    assert!(mpe < 5.0, "both pairs: MPE {mpe} mm");
}

#[test]
fn noisy_capture_reconstructs_with_both_pairs() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sim");
    run_simulate(&dir, &settings("cheetah-25ms-10m", Default::default())).unwrap();
    sync_with_mount(&dir, "trial");
    let (n_rot, _, mpjpe_rot) = score(&dir, "trial", "rotating", acinonyx::Method::Fte, "rot");
    let (n_stat, _, mpjpe_stat) = score(&dir, "static", "static", acinonyx::Method::Fte, "stat");
    assert!(n_rot > n_stat, "{n_rot} vs {n_stat} frames");
    // The built-in noise model (σ ≈ 15 px, outliers) on a subject ~100 px across at 10–28 m: the
    // skeleton's shape is recovered to about a bone's width.
    assert!(mpjpe_rot < 200.0, "rotating pair: MPJPE {mpjpe_rot} mm");
    assert!(mpjpe_stat < 200.0, "static pair: MPJPE {mpjpe_stat} mm");
}

#[test]
fn the_human_run_uses_the_shipped_skeleton() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sim");
    let s = SimulateSettings {
        clock_jitter_ms: 0.0,
        ..settings(
            "human-5ms-6m",
            CaptureSettings {
                no_noise: true,
                ..Default::default()
            },
        )
    };
    run_simulate(&dir, &s).unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("trial/metadata.json")).unwrap())
            .unwrap();
    let skeleton = Path::new(meta["skeleton"].as_str().unwrap());
    assert!(skeleton.is_absolute() && skeleton.is_file(), "{skeleton:?}");
    let sk = acinonyx_model::Skeleton::from_file(skeleton).unwrap();
    assert_eq!((sk.name(), sk.n_markers()), ("human-14", 14));
    let c = &summary(&dir)["capture"];
    let (rot, stat) = (
        c["rotating"]["frames_reconstructable"].as_u64().unwrap(),
        c["static"]["frames_reconstructable"].as_u64().unwrap(),
    );
    assert!(rot > stat, "{rot} vs {stat}");
    sync_with_mount(&dir, "trial");
    let (_, mpe, _) = score(&dir, "trial", "rotating", acinonyx::Method::Tri, "tri");
    assert!(mpe < 5.0, "rotating pair: MPE {mpe} mm");
}

/// `--refine-encoder` on the four-camera trial synchronised with a 10 ms latency offset (the angles lag by
/// θ̇ × 10 ms): the refined angles are closer to the true ones, the MPE is lower than with the logged
/// angles, and encoder_refined.csv and summary.json's `encoder_refinement` are written.
#[test]
fn refining_the_encoder_angles_undoes_a_latency_offset() {
    let d = tempfile::tempdir().unwrap();
    let dir = d.path().join("sim");
    let capture = CaptureSettings {
        no_noise: true,
        ..Default::default()
    };
    run_simulate(&dir, &settings("cheetah-25ms-10m", capture)).unwrap();
    let sync = SyncSettings {
        latency_ms: 10.0,
        ..Default::default()
    };
    run_sync(&dir.join("logs"), &dir.join("both"), sync).unwrap();
    std::fs::copy(
        dir.join("truth/mount.json"),
        dir.join("both/encoder/mount.json"),
    )
    .unwrap();
    let (_, mpe_fixed, _) = score(&dir, "both", "both", acinonyx::Method::Fte, "fixed");
    let (_, mpe_refined, _) = score_with(
        &dir,
        "both",
        "both",
        acinonyx::Method::Fte,
        "refined",
        Some(Default::default()),
    );
    assert!(mpe_refined < mpe_fixed, "{mpe_refined} vs {mpe_fixed}");
    let s = summary(&dir.join("refined"));
    assert!(
        s["encoder_refinement"]["cameras"]["cam1"]["rms_change_mrad"]
            .as_f64()
            .unwrap()
            > 0.0
    );
    assert!(
        s["encoder_refinement"]["cameras"]["cam3"].is_null(),
        "cam3 is static"
    );
    // The refined angles against the true ones, per rotating camera.
    let text = std::fs::read_to_string(dir.join("refined/encoder_refined.csv")).unwrap();
    for cam in ["cam1", "cam2"] {
        let truth: std::collections::HashMap<i64, f64> =
            std::fs::read_to_string(dir.join(format!("truth/encoder/{cam}.csv")))
                .unwrap()
                .lines()
                .skip(1)
                .map(|l| {
                    let v: Vec<&str> = l.split(',').collect();
                    (v[0].parse().unwrap(), v[1].parse().unwrap())
                })
                .collect();
        let (mut logged, mut refined, mut n) = (0.0, 0.0, 0);
        for l in text
            .lines()
            .skip(1)
            .filter(|l| l.starts_with(&format!("{cam},")))
        {
            let v: Vec<&str> = l.split(',').collect();
            let t = truth[&v[1].parse::<i64>().unwrap()];
            refined += (v[2].parse::<f64>().unwrap() - t).powi(2);
            logged += (v[3].parse::<f64>().unwrap() - t).powi(2);
            n += 1;
        }
        assert!(n > 50, "{cam}: {n} rows");
        println!(
            "{cam}: angle error RMS {:.2} → {:.2} mrad",
            (logged / n as f64).sqrt() * 1e3,
            (refined / n as f64).sqrt() * 1e3
        );
        assert!(refined < logged, "{cam}: {refined} vs {logged}");
    }
}
