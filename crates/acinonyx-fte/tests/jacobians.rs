//! Every residual block of the kinematic FTE against central finite differences
//! (`acinonyx_solver::check_jacobians`): measurements for both skeletons and both lens models at several
//! random poses, the constant-acceleration model for both skeletons' model maps, and the 3-D marker
//! targets. Also: a point behind a camera gives the documented constant residual, not NaN.

use acinonyx_camera::{Camera, ModelHint};
use acinonyx_fte::problem::{
    ConstantAcceleration, FrameMeasurements, GroundContact, MarkerTargets, Obs, RigidSideSlip,
    RigidTrunk, SideSlip, SparseRows, BEHIND_CAMERA_RESIDUAL,
};
use acinonyx_model::{acinoset, cheetah24, Skeleton};
use acinonyx_solver::{check_jacobians, CostFunction};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::f64::consts::PI;
use std::sync::Arc;

/// Finite-difference step (coordinates are radians and metres).
const STEP: f64 = 1e-6;
/// Largest accepted relative difference between analytic and numeric Jacobian entries.
const TOL: f64 = 1e-5;

/// World→camera rotation and translation of a camera at `c` looking at `target` (x right, y down, z forward).
fn look_at(c: [f64; 3], target: [f64; 3]) -> ([[f64; 3]; 3], [f64; 3]) {
    let f = unit([target[0] - c[0], target[1] - c[1], target[2] - c[2]]);
    let right = unit(cross(f, [0.0, 0.0, 1.0]));
    let down = cross(f, right);
    let r = [right, down, f];
    let t = [0, 1, 2].map(|i| -(r[i][0] * c[0] + r[i][1] * c[1] + r[i][2] * c[2]));
    (r, t)
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    [a[0] / n, a[1] / n, a[2] / n]
}

#[derive(Clone, Copy, Debug)]
enum Lens {
    Fisheye,
    RadTan,
}

/// A ring of four cameras 8 m from the origin, 1.2 m high, looking at the body.
fn cameras(lens: Lens) -> Vec<Camera> {
    (0..4)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / 4.0 + 0.4;
            let (r, t) = look_at([8.0 * a.cos(), 8.0 * a.sin(), 1.2], [0.0, 0.0, 0.4]);
            let k = [
                [900.0 + 40.0 * i as f64, 0.0, 960.0],
                [0.0, 905.0, 540.0],
                [0.0, 0.0, 1.0],
            ];
            let (d, hint): (Vec<f64>, _) = match lens {
                Lens::Fisheye => (vec![0.03, 0.01, -0.005, 0.001], ModelHint::Fisheye),
                Lens::RadTan => (vec![-0.12, 0.05, 0.001, -0.0015, 0.01], ModelHint::Pinhole),
            };
            Camera::from_kdrt(format!("cam{}", i + 1), [1920, 1080], k, &d, r, t, hint).unwrap()
        })
        .collect()
}

/// A random pose: root within a metre of (0, 0, 0.5), heading anywhere, every bounded coordinate inside
/// its limits; all angles additionally within ±`max_angle` (cheetah-24's reduced chart is singular near ±π/2).
fn random_pose(sk: &Skeleton, rng: &mut StdRng, max_angle: f64) -> Vec<f64> {
    let (lo, hi) = sk.bounds();
    let root: Vec<usize> = sk.root_position().iter().map(|r| r.index).collect();
    (0..sk.n_coords())
        .map(|i| {
            if let Some(k) = root.iter().position(|&r| r == i) {
                return [0.0, 0.0, 0.5][k] + rng.random_range(-1.0..1.0) * [1.0, 1.0, 0.2][k];
            }
            let (a, b) = (lo[i].max(-max_angle), hi[i].min(max_angle));
            // Stay strictly inside (10 % margin) so the finite differences never cross a bound.
            let m = 0.1 * (b - a);
            rng.random_range(a + m..b - m)
        })
        .collect()
}

/// Observations of every marker in every camera: the projection of a nearby pose (so residuals are
/// non-zero), weighted 1/σ as the problem builds them.
fn observations(sk: &Skeleton, cams: &[Camera], q_obs: &[f64]) -> Vec<Obs> {
    let pos = sk.markers(q_obs);
    let mut obs = vec![];
    for (c, cam) in cams.iter().enumerate() {
        let ext = cam.extrinsics_at(0).unwrap();
        for (l, p) in pos.iter().enumerate() {
            let uv = cam.project(ext, *p).expect("marker in front of the camera");
            obs.push(Obs {
                camera: c,
                marker: l,
                uv,
                weight: 1.0 / sk.markers[l].sigma_px,
            });
        }
    }
    obs
}

fn measurements(sk: &Arc<Skeleton>, cams: &Arc<Vec<Camera>>, obs: Vec<Obs>) -> FrameMeasurements {
    let extrinsics = cams.iter().map(|c| *c.extrinsics_at(0).unwrap()).collect();
    FrameMeasurements {
        skeleton: sk.clone(),
        cameras: cams.clone(),
        extrinsics,
        obs,
    }
}

fn check_measurements(sk: Skeleton, max_angle: f64, seed: u64) {
    let sk = Arc::new(sk);
    let mut rng = StdRng::seed_from_u64(seed);
    for lens in [Lens::Fisheye, Lens::RadTan] {
        let cams = Arc::new(cameras(lens));
        for trial in 0..5 {
            let q = random_pose(&sk, &mut rng, max_angle);
            let q_obs: Vec<f64> = q
                .iter()
                .map(|v| v + rng.random_range(-0.02..0.02))
                .collect();
            let cost = measurements(&sk, &cams, observations(&sk, &cams, &q_obs));
            assert_eq!(cost.num_residuals(), 2 * 4 * sk.n_markers());
            let err = check_jacobians(&cost, &[&q], STEP);
            eprintln!(
                "{} {lens:?} pose {trial}: worst relative error {err:.1e}",
                sk.name()
            );
            assert!(
                err < TOL,
                "{} {lens:?} pose {trial}: Jacobian relative error {err:e} (q = {q:?})",
                sk.name()
            );
        }
    }
}

#[test]
fn measurements_acinoset_fisheye_and_radtan() {
    check_measurements(acinoset(), PI, 11);
}

#[test]
fn measurements_cheetah24_fisheye_and_radtan() {
    check_measurements(cheetah24("acinoset"), 0.3, 12);
    check_measurements(cheetah24("jules"), 0.3, 13);
}

#[test]
fn measurements_with_a_subset_of_observations() {
    // Sparse observations (some cameras miss some markers): rows of absent observations must not leak.
    let sk = Arc::new(acinoset());
    let cams = Arc::new(cameras(Lens::Fisheye));
    let mut rng = StdRng::seed_from_u64(5);
    let q = random_pose(&sk, &mut rng, PI);
    let obs: Vec<Obs> = observations(&sk, &cams, &q)
        .into_iter()
        .enumerate()
        .filter(|(i, _)| i % 3 != 1)
        .map(|(_, o)| o)
        .collect();
    let n = obs.len();
    let cost = measurements(&sk, &cams, obs);
    assert_eq!(cost.num_residuals(), 2 * n);
    let err = check_jacobians(&cost, &[&q], STEP);
    assert!(err < TOL, "relative error {err:e}");
}

#[test]
fn constant_acceleration_both_skeletons() {
    for sk in [acinoset(), cheetah24("acinoset")] {
        let (rows, sigma) = sk.model_map().unwrap();
        assert!(sigma.iter().all(|s| *s > 0.0));
        let n_rows = rows.len();
        let cost = ConstantAcceleration {
            fps2: 120.0 * 120.0,
            rows: Arc::new(SparseRows::from_dense(&rows)),
            sigma: Arc::new(sigma),
        };
        assert_eq!(cost.num_residuals(), n_rows);
        let mut rng = StdRng::seed_from_u64(21);
        for trial in 0..3 {
            let q: Vec<Vec<f64>> = (0..4).map(|_| random_pose(&sk, &mut rng, 0.3)).collect();
            let refs: Vec<&[f64]> = q.iter().map(|v| v.as_slice()).collect();
            let err = check_jacobians(&cost, &refs, STEP);
            assert!(
                err < TOL,
                "{} window {trial}: relative error {err:e}",
                sk.name()
            );
        }
        // A trajectory with constant acceleration in every coordinate has zero slack.
        let base = random_pose(&sk, &mut rng, 0.3);
        let q: Vec<Vec<f64>> = (0..4)
            .map(|n| {
                base.iter()
                    .enumerate()
                    .map(|(i, b)| b + 0.01 * (i as f64 + 1.0) * (n * n) as f64)
                    .collect()
            })
            .collect();
        let refs: Vec<&[f64]> = q.iter().map(|v| v.as_slice()).collect();
        let mut r = vec![0.0; n_rows];
        assert!(cost.evaluate(&refs, &mut r, None));
        assert!(
            r.iter().all(|v| v.abs() < 1e-6),
            "{}: non-zero slack {r:?}",
            sk.name()
        );
    }
}

/// The no-side-slip term on the trunk triple (neck_base, tail_base, spine) at 90 fps, σ = 1 m/s.
fn trunk_side_slip(sk: &Arc<Skeleton>) -> SideSlip {
    let idx = |n: &str| sk.marker_index(n).expect("marker");
    SideSlip {
        skeleton: sk.clone(),
        front: idx("neck_base"),
        back: idx("tail_base"),
        mid: idx("spine"),
        fps: 90.0,
        sigma: 1.0,
    }
}

#[test]
fn side_slip_both_skeletons() {
    for (sk, max_angle) in [(acinoset(), PI), (cheetah24("jules"), 0.3)] {
        let sk = Arc::new(sk);
        let mut rng = StdRng::seed_from_u64(41);
        for trial in 0..4 {
            let qs: Vec<Vec<f64>> = (0..3)
                .map(|_| random_pose(&sk, &mut rng, max_angle))
                .collect();
            let cost = trunk_side_slip(&sk);
            let refs: Vec<&[f64]> = qs.iter().map(|q| q.as_slice()).collect();
            let mut r = [0.0];
            assert!(cost.evaluate(&refs, &mut r, None));
            assert!(
                r[0].abs() > 1e-3,
                "trial {trial}: a random pose slips sideways"
            );
            let err = check_jacobians(&cost, &refs, STEP);
            assert!(
                err < TOL,
                "{} side slip {trial}: relative error {err:e}",
                sk.name()
            );
        }
    }
}

#[test]
fn rigid_trunk_and_rigid_side_slip() {
    let mut rng = StdRng::seed_from_u64(43);
    let offsets: Arc<Vec<[f64; 3]>> = Arc::new(
        (0..7)
            .map(|_| [0, 1, 2].map(|_| rng.random_range(-0.4..0.4)))
            .collect(),
    );
    for lens in [Lens::Fisheye, Lens::RadTan] {
        let cams = cameras(lens);
        for trial in 0..3 {
            let x = [
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(0.3..0.7),
                rng.random_range(-PI..PI),
            ];
            let cam = cams[trial % cams.len()].clone();
            let ext = *cam.extrinsics_at(0).unwrap();
            let obs: Vec<Obs> = (0..7)
                .map(|l| {
                    let v = offsets[l];
                    let w = [x[0] + v[0] + 0.02, x[1] + v[1], x[2] + v[2] - 0.01];
                    Obs {
                        camera: 0,
                        marker: l,
                        uv: cam.project(&ext, w).unwrap(),
                        weight: 0.5,
                    }
                })
                .collect();
            let cost = RigidTrunk {
                cameras: Arc::new(vec![cam]),
                camera: 0,
                extrinsics: ext,
                offsets: offsets.clone(),
                obs,
            };
            let err = check_jacobians(&cost, &[&x], STEP);
            assert!(
                err < TOL,
                "rigid trunk {lens:?} {trial}: relative error {err:e}"
            );
        }
    }
    for trial in 0..4 {
        let xs: Vec<Vec<f64>> = (0..3)
            .map(|_| (0..4).map(|_| rng.random_range(-2.0..2.0)).collect())
            .collect();
        let refs: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
        let cost = RigidSideSlip {
            fps: 90.0,
            sigma: 0.7,
        };
        let err = check_jacobians(&cost, &refs, STEP);
        assert!(err < TOL, "rigid side slip {trial}: relative error {err:e}");
    }
}

#[test]
fn side_slip_is_zero_when_moving_straight_ahead() {
    // The zero pose translated along its own heading: no lateral velocity.
    let sk = Arc::new(cheetah24("jules"));
    let idx = |n: &str| sk.marker_index(n).expect("marker");
    let q0 = vec![0.0; sk.n_coords()];
    let m = sk.markers(&q0);
    let h = [
        m[idx("neck_base")][0] - m[idx("tail_base")][0],
        m[idx("neck_base")][1] - m[idx("tail_base")][1],
    ];
    let root = sk.root_position();
    let shifted = |s: f64| {
        let mut q = q0.clone();
        for k in 0..2 {
            q[root[k].index] += root[k].sign * s * h[k];
        }
        q
    };
    let (a, b, c) = (shifted(-0.1), q0.clone(), shifted(0.1));
    let cost = trunk_side_slip(&sk);
    let mut r = [1.0];
    assert!(cost.evaluate(&[&a, &b, &c], &mut r, None));
    assert!(r[0].abs() < 1e-12, "residual {}", r[0]);
    // Moving sideways at 1 m/s gives a residual of 1 (σ = 1 m/s).
    let n = (h[0] * h[0] + h[1] * h[1]).sqrt();
    let side = [-h[1] / n, h[0] / n];
    let step = 1.0 / 90.0;
    let mv = |s: f64| {
        let mut q = q0.clone();
        for k in 0..2 {
            q[root[k].index] += root[k].sign * s * side[k];
        }
        q
    };
    let (a, c) = (mv(-step), mv(step));
    assert!(cost.evaluate(&[&a, &b, &c], &mut r, None));
    assert!((r[0].abs() - 1.0).abs() < 1e-9, "residual {}", r[0]);
}

#[test]
fn marker_targets_both_skeletons() {
    for (sk, max_angle) in [(acinoset(), PI), (cheetah24("acinoset"), 0.3)] {
        let sk = Arc::new(sk);
        let mut rng = StdRng::seed_from_u64(31);
        for trial in 0..3 {
            let q = random_pose(&sk, &mut rng, max_angle);
            let target_pose = random_pose(&sk, &mut rng, max_angle);
            let targets: Vec<(usize, [f64; 3])> = sk
                .markers(&target_pose)
                .into_iter()
                .enumerate()
                .filter(|(l, _)| l % 4 != 2)
                .collect();
            let cost = MarkerTargets {
                skeleton: sk.clone(),
                targets,
                scale: 0.05,
            };
            let err = check_jacobians(&cost, &[&q], STEP);
            assert!(
                err < TOL,
                "{} targets {trial}: relative error {err:e}",
                sk.name()
            );
        }
    }
}

#[test]
fn point_behind_a_camera_gives_the_constant_residual() {
    let sk = Arc::new(acinoset());
    // Camera 0 looks away from the body (at a point 10 m behind itself), the others at it.
    let mut cams = cameras(Lens::Fisheye);
    let (r, t) = look_at([5.0, 0.0, 1.0], [15.0, 0.0, 1.0]);
    cams[0] = Camera::from_kdrt(
        "away",
        [1920, 1080],
        cams[0].k_matrix(),
        &[0.03, 0.01, -0.005, 0.001],
        r,
        t,
        ModelHint::Fisheye,
    )
    .unwrap();
    let mut rng = StdRng::seed_from_u64(41);
    let q = random_pose(&sk, &mut rng, PI);
    let mut obs = vec![Obs {
        camera: 0,
        marker: 3,
        uv: [900.0, 500.0],
        weight: 0.2,
    }];
    obs.extend(observations(&sk, &cams[1..], &q).into_iter().map(|o| Obs {
        camera: o.camera + 1,
        ..o
    }));
    assert!(
        cams[0]
            .project(cams[0].extrinsics_at(0).unwrap(), sk.markers(&q)[3])
            .is_none(),
        "marker must be behind camera 0"
    );
    let cams = Arc::new(cams);
    let cost = measurements(&sk, &cams, obs);
    let m = cost.num_residuals();
    for with_jacobian in [false, true] {
        let mut r = vec![f64::NAN; m];
        let mut jac = vec![vec![f64::NAN; m * sk.n_coords()]];
        let ok = cost.evaluate(&[&q], &mut r, with_jacobian.then_some(jac.as_mut_slice()));
        assert!(ok, "evaluation must succeed with a point behind a camera");
        assert_eq!(r[0], BEHIND_CAMERA_RESIDUAL);
        assert_eq!(r[1], BEHIND_CAMERA_RESIDUAL);
        assert!(
            r.iter().all(|v| v.is_finite()),
            "residuals must be finite: {r:?}"
        );
        if with_jacobian {
            assert!(jac[0].iter().all(|v| v.is_finite()));
            // The constant residual has zero derivative.
            assert!(jac[0][..2 * sk.n_coords()].iter().all(|v| *v == 0.0));
        }
    }
    // And the whole block still differentiates correctly (the constant rows included).
    let err = check_jacobians(&cost, &[&q], STEP);
    assert!(err < TOL, "relative error {err:e}");
}

#[test]
fn ground_contact_below_and_above_the_plane() {
    let sk = Arc::new(cheetah24("jules"));
    let feet: Vec<usize> = ["l_front_paw", "r_front_paw", "l_back_paw", "r_back_paw"]
        .iter()
        .map(|m| sk.marker_index(m).unwrap())
        .collect();
    let mut rng = StdRng::seed_from_u64(31);
    let mut seen = [false; 2];
    for (trial, ground_z) in [-0.6, -0.3, 0.0, 0.3, 0.6].into_iter().enumerate() {
        let q = random_pose(&sk, &mut rng, 0.4);
        let cost = GroundContact {
            skeleton: sk.clone(),
            feet: feet.clone(),
            ground_z,
            sigma_below: 0.03,
            sigma_above: 0.15,
        };
        let mut r = [0.0];
        assert!(cost.evaluate(&[&q], &mut r, None));
        let low = feet
            .iter()
            .map(|&m| sk.markers(&q)[m][2])
            .fold(f64::INFINITY, f64::min);
        let s = if low < ground_z { 0.03 } else { 0.15 };
        assert!((r[0] - (low - ground_z) / s).abs() < 1e-12, "trial {trial}");
        let err = check_jacobians(&cost, &[&q], STEP);
        assert!(err < TOL, "trial {trial}: relative error {err:e}");
        // As a floor (no σ above): the same below the plane, zero with a zero Jacobian above it.
        let floor = GroundContact {
            sigma_above: f64::INFINITY,
            ..cost
        };
        let mut jac = vec![vec![f64::NAN; sk.n_coords()]];
        assert!(floor.evaluate(&[&q], &mut r, Some(&mut jac)));
        seen[usize::from(low < ground_z)] = true;
        if low < ground_z {
            assert!(
                (r[0] - (low - ground_z) / 0.03).abs() < 1e-12,
                "trial {trial}"
            );
            let err = check_jacobians(&floor, &[&q], STEP);
            assert!(err < TOL, "trial {trial}: floor, relative error {err:e}");
        } else {
            assert_eq!(r[0], 0.0, "trial {trial}");
            assert!(jac[0].iter().all(|v| *v == 0.0), "trial {trial}");
        }
    }
    assert_eq!(seen, [true, true], "feet above and below the plane");
}

/// `--refine-encoder`'s blocks: the reprojections of a frame with two cameras on motors (lever arm and
/// tilt) whose angles are parameter blocks, the logged-angle measurement and the angles'
/// constant-acceleration model; and the turning block's residuals are the fixed block's at the chain's
/// extrinsics of the same angles.
#[test]
fn encoder_refinement_blocks() {
    use acinonyx_camera::MotorMount;
    use acinonyx_fte::encoder::{
        EncoderMeasurement, EncoderMotion, TurningCamera, TurningFrameMeasurements,
    };
    let mut rng = StdRng::seed_from_u64(11);
    for sk in [acinoset(), cheetah24("acinoset")] {
        let sk = Arc::new(sk);
        for lens in [Lens::Fisheye, Lens::RadTan] {
            let cams = Arc::new(cameras(lens));
            let mounts = [
                MotorMount::from_angles(0.03, -0.04, 0.02, [0.25, 0.02, -0.2]),
                MotorMount::from_angles(-0.02, 0.03, -0.01, [-0.05, -0.01, -0.3]),
            ];
            let turning: Vec<TurningCamera> = [0usize, 2]
                .iter()
                .zip(mounts)
                .map(|(&c, mount)| TurningCamera {
                    camera: c,
                    zero: *cams[c].extrinsics_at(0).unwrap(),
                    mount,
                })
                .collect();
            for trial in 0..4 {
                let q = random_pose(&sk, &mut rng, 0.3);
                let q_obs: Vec<f64> = q
                    .iter()
                    .map(|v| v + rng.random_range(-0.02..0.02))
                    .collect();
                let th = [rng.random_range(-0.1..0.1), rng.random_range(-0.1..0.1)];
                let obs = observations(&sk, &cams, &q_obs);
                let cost = TurningFrameMeasurements {
                    skeleton: sk.clone(),
                    cameras: cams.clone(),
                    extrinsics: cams.iter().map(|c| *c.extrinsics_at(0).unwrap()).collect(),
                    turning: turning.clone(),
                    obs: obs.clone(),
                };
                let err = check_jacobians(&cost, &[&q, &[th[0]], &[th[1]]], STEP);
                eprintln!(
                    "turning {} {lens:?} pose {trial}: worst relative error {err:.1e}",
                    sk.name()
                );
                assert!(
                    err < TOL,
                    "turning {} {lens:?} pose {trial}: {err:e}",
                    sk.name()
                );
                // The same residuals as the fixed block at the chain's extrinsics.
                let mut fixed = measurements(&sk, &cams, obs);
                for (t, &a) in turning.iter().zip(&th) {
                    fixed.extrinsics[t.camera] = t.mount.extrinsics(&t.zero, a);
                }
                let m = cost.num_residuals();
                let (mut r1, mut r2) = (vec![0.0; m], vec![0.0; m]);
                assert!(cost.evaluate(&[&q, &[th[0]], &[th[1]]], &mut r1, None));
                assert!(fixed.evaluate(&[&q], &mut r2, None));
                for (a, b) in r1.iter().zip(&r2) {
                    assert!((a - b).abs() < 1e-9, "{a} vs {b}");
                }
                // Turning the camera moves its pixels: the angle's column is not zero.
                let mut jac: Vec<Vec<f64>> =
                    vec![vec![0.0; m * q.len()], vec![0.0; m], vec![0.0; m]];
                assert!(cost.evaluate(&[&q, &[th[0]], &[th[1]]], &mut r1, Some(&mut jac)));
                assert!(jac[1].iter().map(|v| v.abs()).sum::<f64>() > 1.0);
            }
        }
    }
    let meas = EncoderMeasurement {
        logged: 0.3,
        sd: 2e-3,
    };
    assert!(check_jacobians(&meas, &[&[0.31]], STEP) < TOL);
    let motion = EncoderMotion {
        fps2: 90.0 * 90.0,
        sd: 10.0,
    };
    let err = check_jacobians(&motion, &[&[0.1], &[0.12], &[0.15], &[0.2]], STEP);
    assert!(err < TOL, "{err:e}");
}
