//! Synthetic trials end to end: written as trial folders, reconstructed by the ordinary path, scored
//! against their truth.

use acinonyx_synth::coverage::{coverage, mahalanobis_values};
use acinonyx_synth::geometry::{Direction, Geometry};
use acinonyx_synth::trial::{synthesise, SynthCamera, SynthOptions};
use acinonyx_synth::{bench, NoiseModel};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

/// The AcinoSet skeleton galloping along +x at 9 m/s, every joint oscillating at the 2.5 Hz stride
/// frequency within the joint limits (the trajectory of `acinonyx demo`).
fn gallop(t: f64) -> Vec<f64> {
    use std::f64::consts::PI;
    let w = 2.0 * PI * 2.5 * t;
    let s = |amp: f64, phase: f64| amp * (w + phase).sin();
    vec![
        -4.0 + 9.0 * t,
        0.3 * (0.4 * w).sin(),
        0.55 + s(0.04, 0.0),
        s(0.05, 0.3),
        s(0.10, 1.0),
        0.05 * (0.4 * w).cos(),
        s(0.05, 0.5),
        s(0.15, 0.2),
        s(0.10, 1.2),
        s(0.25, 0.0),
        s(0.05, 2.0),
        s(0.30, 0.4),
        s(0.10, 0.9),
        -0.3 + s(0.4, 1.5),
        s(0.3, 0.7),
        s(0.5, 2.1),
        s(0.4, 1.1),
        s(0.9, 0.0),
        -0.9 + s(0.6, 1.0),
        s(0.9, 0.5),
        -0.9 + s(0.6, 1.5),
        s(0.9, PI),
        0.9 + s(0.6, PI + 1.0),
        s(0.9, PI + 0.5),
        0.9 + s(0.6, PI + 1.5),
    ]
}

fn skeleton() -> acinonyx_model::Skeleton {
    acinonyx_model::acinoset()
}

fn run_states(n: usize) -> (Vec<i64>, Vec<Vec<f64>>) {
    let frames: Vec<i64> = (0..n as i64).map(|k| 100 + k).collect();
    let states = (0..n).map(|k| gallop(k as f64 / 120.0)).collect();
    (frames, states)
}

fn intrinsics() -> SynthCamera {
    SynthCamera {
        name: "cam1".into(),
        resolution: [2704, 1520],
        k: [[1240.0, 0.0, 1352.0], [0.0, 1240.0, 760.0], [0.0, 0.0, 1.0]],
        d: vec![0.03, 0.04, -0.03, 0.007],
        r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        t: [0.0; 3],
    }
}

fn cameras(states: &[Vec<f64>], geometries: &[Geometry]) -> Vec<SynthCamera> {
    let sk = skeleton();
    let truth: Vec<Vec<[f64; 3]>> = states.iter().map(|q| sk.markers(q)).collect();
    let c = acinonyx_synth::trial::centroids(&truth);
    geometries
        .iter()
        .enumerate()
        .map(|(i, g)| {
            bench::geometry_camera(&format!("cam{}", i + 1), &intrinsics(), g, &c, 0.0).unwrap()
        })
        .collect()
}

fn geometry(direction: Direction, d: f64, h: f64) -> Geometry {
    Geometry {
        direction,
        distance_m: d,
        height_m: h,
    }
}

fn options(noise: NoiseModel, seed: u64) -> SynthOptions {
    SynthOptions {
        noise,
        seed,
        fps: 120.0,
        skeleton_name: "acinoset".into(),
        animal: None,
        trial_name: "test".into(),
        ground: 0.0,
        min_in_view: 0.75,
        crop: true,
        description: serde_json::json!({}),
    }
}

fn reconstruct(
    trial: &Path,
    out: &Path,
    opts: &acinonyx::ReconstructOptions,
) -> acinonyx::Reconstruction {
    let t = acinonyx::load_trial(trial, opts).unwrap();
    let rec = acinonyx::reconstruct(&t, opts, &mut |_| {}).unwrap();
    rec.write(out, false).unwrap();
    rec
}

#[test]
fn zero_noise_round_trip_recovers_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (frames, states) = run_states(40);
    let sk = skeleton();
    let cams = cameras(
        &states,
        &[
            geometry(Direction::Across, 8.0, 1.5),
            geometry(Direction::Oblique, 8.0, 1.0),
            geometry(Direction::Towards, 8.0, 2.0),
        ],
    );
    let s = synthesise(
        &sk,
        &frames,
        &states,
        &cams,
        &options(NoiseModel::zero(), 1),
    )
    .unwrap();
    assert_eq!(s.n_missing, 0);
    assert_eq!(s.frames.len(), 40, "all frames in view");
    let trial = dir.path().join("trial");
    s.write(&trial).unwrap();
    for f in [
        "metadata.json",
        "extrinsic_calib/3_cam_scene_sba.json",
        "points2d/cam1.csv",
        "points2d/cam3.csv",
        "reference/truth/positions.csv",
        "reference/truth/states.csv",
        "reference/truth/summary.json",
    ] {
        assert!(trial.join(f).is_file(), "{f}");
    }
    let out = dir.path().join("rec");
    let rec = reconstruct(&trial, &out, &Default::default());
    let worst = rec
        .positions
        .iter()
        .zip(&s.truth)
        .flat_map(|(e, t)| e.iter().zip(t))
        .map(|(e, t)| {
            let e = e.unwrap();
            ((e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2) + (e[2] - t[2]).powi(2)).sqrt()
        })
        .fold(0.0, f64::max);
    // Exact points, three views: the solution is the truth up to the motion model's pull.
    println!("worst marker error {worst} m");
    assert!(worst < 0.015, "worst marker error {worst} m");
    // The noise-free points are the exact reprojections.
    assert!(rec.summary["reprojection_px"]["median"].as_f64().unwrap() < 1.0);
    let rep = acinonyx_eval::evaluate(&acinonyx_eval::EvaluateArgs {
        reference: trial.join("reference/truth"),
        estimate: out,
        json: true,
        animal: None,
        fps: None,
        skeleton: None,
    })
    .unwrap();
    // Read back through `acinonyx evaluate`: the truth folder is an ordinary output folder. What is
    // left is the constant-acceleration model's pull on a 2.5 Hz gallop (≈ 3 mm).
    println!("{:?}", rep.metrics);
    assert_eq!((rep.metrics.n_frames, rep.metrics.n_markers), (40, 20));
    assert!(
        rep.metrics.mpe_mm.unwrap() < 5.0,
        "{:?}",
        rep.metrics.mpe_mm
    );
}

#[test]
fn noise_is_reproducible_and_follows_the_model() {
    let (frames, states) = run_states(60);
    let sk = skeleton();
    let cams = cameras(&states, &[geometry(Direction::Across, 9.0, 1.5)]);
    let noise = NoiseModel::builtin();
    let a = synthesise(&sk, &frames, &states, &cams, &options(noise.clone(), 5)).unwrap();
    let b = synthesise(&sk, &frames, &states, &cams, &options(noise.clone(), 5)).unwrap();
    let c = synthesise(&sk, &frames, &states, &cams, &options(noise.clone(), 6)).unwrap();
    assert_eq!(a.files, b.files, "same seed, same trial");
    assert_ne!(a.files, c.files, "another seed, other draws");
    let rate = a.n_missing as f64 / a.n_in_view as f64;
    let expect = noise.default.missing_rate;
    assert!(
        (rate - expect).abs() < 0.05 + 2.0 * expect,
        "missing {rate} vs model {expect}"
    );
}

/// Coverage of the 95 % ellipsoids on synthetic trials drawn with the built-in noise model.
fn coverage_of(
    cams: &[SynthCamera],
    seeds: std::ops::Range<u64>,
    opts: &acinonyx::ReconstructOptions,
) -> acinonyx_synth::coverage::Coverage {
    let (frames, states) = run_states(60);
    let sk = skeleton();
    let mut m2 = vec![];
    for seed in seeds {
        let dir = tempfile::tempdir().unwrap();
        let s = synthesise(
            &sk,
            &frames,
            &states,
            cams,
            &options(NoiseModel::builtin(), seed),
        )
        .unwrap();
        let trial = dir.path().join("trial");
        s.write(&trial).unwrap();
        let rec = reconstruct(&trial, &dir.path().join("rec"), opts);
        m2.extend(mahalanobis_values(
            &s.frames,
            &s.truth,
            &rec.frames,
            &rec.positions,
            &rec.uncertainty,
        ));
    }
    coverage(m2)
}

#[test]
fn multiview_uncertainty_is_calibrated() {
    let (_, states) = run_states(60);
    let cams = cameras(
        &states,
        &[
            geometry(Direction::Across, 9.0, 1.5),
            geometry(Direction::Oblique, 9.0, 1.5),
            geometry(Direction::Towards, 9.0, 1.5),
        ],
    );
    let c = coverage_of(&cams, 0..3, &Default::default());
    println!("multi-view coverage {c:?}");
    assert!((0.90..=0.98).contains(&c.fraction), "{c:?}");
}

#[test]
fn monocular_uncertainty_is_calibrated() {
    let (_, states) = run_states(60);
    let cams = cameras(&states, &[geometry(Direction::Across, 9.0, 1.5)]);
    // The covariance is the Laplace approximation at the minimum the solve ends in. From the
    // initialisation's own start that minimum is the truth's (coverage 0.88, 0.98, 0.99 on the three
    // seeds). The default races several starts and keeps the lowest objective, which on seed 1 is
    // another, biased minimum (coverage 0.82 there): a flat valley of the monocular problem, not a
    // noise-scale error, so the calibration is checked on the single start and the default is held to
    // a looser bound.
    let single = acinonyx::ReconstructOptions {
        mono_headings: Some(false),
        max_iterations: Some(300),
        ..Default::default()
    };
    let c = coverage_of(&cams, 0..3, &single);
    println!("monocular coverage, one start {c:?}");
    let d = coverage_of(&cams, 0..3, &Default::default());
    println!("monocular coverage, default (raced starts) {d:?}");
    assert!((0.90..=0.98).contains(&c.fraction), "{c:?}");
    assert!(d.fraction >= 0.85, "{d:?}");
}

#[test]
#[ignore = "real data: ACINONYX_DATA"]
fn noise_fit_on_the_dev_trials_is_sane() {
    let trials = acinonyx_eval::testset_trials(&data_dir().join("testset")).unwrap();
    let m =
        acinonyx_synth::fit::fit_trials(&trials, Path::new("reference/gt_multiview.json")).unwrap();
    print!("{}", acinonyx_synth::fit::markdown_table(&m));
    assert_eq!(m.markers.len(), 24);
    let d = &m.default;
    // The dataset's README: the truth reprojects with a median of 12–17 px and 4–9 % beyond 50 px.
    assert!((3.0..20.0).contains(&d.sigma_px), "{d:?}");
    assert!((0.01..0.2).contains(&d.outlier_rate), "{d:?}");
    assert!(d.outlier_sigma_px > 3.0 * d.sigma_px, "{d:?}");
    assert!(d.missing_rate < 0.05, "{d:?}");
    // The shipped default is this fit.
    let shipped = NoiseModel::builtin();
    assert_eq!(
        shipped.default, m.default,
        "regenerate noise-default.json with synth fit-noise"
    );
}

#[test]
#[ignore = "real data: ACINONYX_DATA"]
fn segment_states_come_from_the_dataset() {
    let data =
        acinonyx_prior::Dataset::load(&data_dir().join("priors/dataset_full_pose.csv")).unwrap();
    let (frames, states) = bench::segment_states(&data, "9").unwrap();
    assert_eq!(frames.len(), 54);
    assert_eq!(states.len(), 54);
    assert!(bench::segment_states(&data, "15").is_err());
}
