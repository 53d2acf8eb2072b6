//! A small synthetic multi-view trial with known truth (see `common`: 30 frames at 120 Hz, 4 fisheye
//! cameras, 2 px noise, dropouts, confident outliers, low-confidence junk), reconstructed end to end
//! through `acinonyx_fte::reconstruct`: accuracy against the truth (MPE, MPJPE as the evaluator codes
//! them), FTE better than the TRI baseline, bit-identical repeated runs, and a monocular variant.

mod common;

use acinonyx_eval::{metrics, Metrics, Trajectory};
use acinonyx_fte::{reconstruct, triangulate, Input, Options, Solution};
use acinonyx_model::acinoset;
use common::{trial, trot, Synth, FPS, HEADING};
use std::sync::Arc;

fn score(input: &Input, truth: &[Vec<[f64; 3]>], est: Vec<Vec<[f64; 3]>>) -> Metrics {
    let names: Vec<String> = input
        .skeleton
        .marker_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let reference = Trajectory::new(input.frames.clone(), names.clone(), truth.to_vec());
    metrics(
        &reference,
        &Trajectory::new(input.frames.clone(), names, est),
    )
    .unwrap()
}

fn solve(input: &Input) -> Solution {
    reconstruct(input, &Options::default(), |_| {}).expect("reconstruction succeeds")
}

#[test]
fn fixture_runs_nose_first_within_limits() {
    // The initialisation takes the heading from the motion: the synthetic animal must run nose first.
    let sk = acinoset();
    let s = Synth::default();
    let duration = s.frames as f64 / FPS;
    let (lo, hi) = sk.bounds();
    for n in 0..s.frames {
        let q = trot(&sk, n as f64 / FPS, s.speed, duration);
        assert!(
            q.iter()
                .zip(lo.iter().zip(&hi))
                .all(|(v, (l, h))| v >= l && v <= h),
            "truth outside the joint limits"
        );
        let m = sk.markers(&q);
        let (nose, tail) = (
            sk.marker_index("nose").unwrap(),
            sk.marker_index("tail_base").unwrap(),
        );
        let dir = (m[nose][1] - m[tail][1]).atan2(m[nose][0] - m[tail][0]);
        assert!(
            (dir - HEADING).abs() < 0.35,
            "frame {n}: tail→nose direction {dir} vs heading {HEADING}"
        );
    }
}

#[test]
fn multiview_fte_recovers_truth_and_beats_tri() {
    let (input, truth) = trial(Synth::default());
    let sol = solve(&input);
    let fte = score(&input, &truth, sol.positions.clone());
    let tri = triangulate(&input, 0.5).unwrap();
    let tri = score(
        &input,
        &truth,
        tri.into_iter()
            .map(|r| r.into_iter().map(|p| p.unwrap_or([f64::NAN; 3])).collect())
            .collect(),
    );
    let (mpe, mpjpe) = (fte.mpe_mm.unwrap(), fte.mpjpe_mm.unwrap());
    let (tri_mpe, tri_mpjpe) = (tri.mpe_mm.unwrap(), tri.mpjpe_mm.unwrap());
    eprintln!("FTE: MPE {mpe:.1} mm, MPJPE {mpjpe:.1} mm, {} iterations; TRI: MPE {tri_mpe:.1} mm, MPJPE {tri_mpjpe:.1} mm", sol.summary.iterations);
    // Bounds: 2× the values measured when this test was written (MPE 4.4 mm, MPJPE 4.2 mm; TRI 336 / 504 mm).
    assert!(mpe < 9.0, "MPE {mpe} mm");
    assert!(mpjpe < 9.0, "MPJPE {mpjpe} mm");
    // TRI has no skeleton and no temporal model: the confident outliers drag its pairwise means.
    assert!(
        tri_mpe > mpe,
        "TRI MPE {tri_mpe} should be worse than FTE {mpe}"
    );
    assert!(
        tri_mpjpe > mpjpe,
        "TRI MPJPE {tri_mpjpe} should be worse than FTE {mpjpe}"
    );
    assert!(
        sol.dropped_observations > 0,
        "the low-confidence junk must be left out by the threshold"
    );
}

#[test]
fn repeated_runs_are_bit_identical() {
    let (input, _) = trial(Synth {
        seed: 2,
        ..Default::default()
    });
    let (a, b) = (solve(&input), solve(&input));
    let bits = |s: &Solution| {
        s.q.iter()
            .flatten()
            .map(|v| v.to_bits())
            .collect::<Vec<u64>>()
    };
    assert_eq!(bits(&a), bits(&b));
    assert_eq!(a.summary.iterations, b.summary.iterations);
    assert_eq!(
        a.summary.final_cost.to_bits(),
        b.summary.final_cost.to_bits()
    );
}

/// The fixture seen by its second camera alone, and the truth.
fn monocular_trial() -> (Input, Vec<Vec<[f64; 3]>>) {
    let (mut input, truth) = trial(Synth {
        seed: 3,
        ..Default::default()
    });
    let cam = 1;
    input.cameras = Arc::new(vec![input.cameras[cam].clone()]);
    input.points = vec![input.points.swap_remove(cam)];
    (input, truth)
}

#[test]
fn monocular_fte_is_bounded() {
    let (input, truth) = monocular_trial();
    let sol = solve(&input);
    let m = score(&input, &truth, sol.positions.clone());
    let (mpe, mpjpe) = (m.mpe_mm.unwrap(), m.mpjpe_mm.unwrap());
    eprintln!(
        "monocular FTE: MPE {mpe:.1} mm, MPJPE {mpjpe:.1} mm, {} iterations",
        sol.summary.iterations
    );
    // Bounds: 2× the values measured when this test was written (MPE 99.8 mm, MPJPE 19.8 mm;
    // 127.5 and 23.5 after a later initialisation change; 158.1 and 27.0 in this version, 1.3× and
    // 1.5× below the bounds). One camera
    // cannot see depth well: the error is mostly a translation along the viewing ray, so MPE ≫ MPJPE.
    assert!(mpe < 200.0, "MPE {mpe} mm");
    assert!(mpjpe < 40.0, "MPJPE {mpjpe} mm");
}

#[test]
fn monocular_candidates_start_with_the_initialisation_and_spread_in_depth() {
    let (input, _) = monocular_trial();
    let plain = Options::default();
    // Without the switch: one start, the initialisation's own.
    let one = acinonyx_fte::initial_candidates(&input, &plain).unwrap();
    let (q0, _) = acinonyx_fte::initialise(&input, &plain).unwrap();
    assert_eq!(one, vec![q0.clone()]);
    // With it: the initialisation's start first (the switch does not change the initialisation), and
    // paths at the depths the trunk's foreshortening gives for headings around the line of sight: the
    // middle frame's trunk marker at distances from the camera that differ by more than 20 %.
    let opts = Options {
        monocular_headings: true,
        ..Default::default()
    };
    let many = acinonyx_fte::initial_candidates(&input, &opts).unwrap();
    assert!(many.len() >= 6, "{} starts", many.len());
    assert_eq!(many[0], q0, "the initialisation's start first");
    assert_eq!(acinonyx_fte::initialise(&input, &opts).unwrap().0, q0);
    let sk = &input.skeleton;
    let trunk = sk.marker_index("spine").unwrap();
    let mid = input.frames.len() / 2;
    let centre = input.extrinsics(mid).unwrap()[0].centre();
    let depths: Vec<f64> = many
        .iter()
        .map(|q| {
            let m = sk.markers(&q[mid])[trunk];
            ((m[0] - centre[0]).powi(2) + (m[1] - centre[1]).powi(2) + (m[2] - centre[2]).powi(2))
                .sqrt()
        })
        .collect();
    let (lo, hi) = depths
        .iter()
        .fold((f64::INFINITY, 0.0f64), |(l, h), d| (l.min(*d), h.max(*d)));
    assert!(hi > 1.2 * lo, "depths {depths:?} differ by less than 20 %");
}
