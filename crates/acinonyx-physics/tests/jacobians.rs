//! Every physics residual block's Jacobian against central finite differences
//! (`acinonyx_solver::check_jacobians`), on random states of cheetah-24: the equations of motion with
//! stance feet, the torque term, marker smoothness, the foot-height band and no-slip (both inside and
//! outside their feasible sets) and the vertical-force limit; and that the slack form of the stance
//! inequalities, at the slack's best value in its box, is the one-sided penalty.

use acinonyx_dynamics::{Dynamics, Stencil};
use acinonyx_physics::{
    slack_start, ComPoints, EomBlock, FootBandBlock, GrfLimitBlock, NewtonBlock, NoSlipBlock,
    SmoothnessBlock, TorqueBlock,
};
use acinonyx_solver::{check_jacobians, CostFunction};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use std::sync::Arc;

/// Finite-difference step (radians, metres, body weights).
const STEP: f64 = 1e-6;
/// Largest accepted difference, relative to max(1, |analytic|).
const TOL: f64 = 1e-5;

fn dynamics() -> Arc<Dynamics> {
    Arc::new(Dynamics::new(&acinonyx_model::cheetah24("jules")).unwrap())
}

/// Three consecutive frames of a random pose moving at a random rate, 90 fps.
fn window(rng: &mut StdRng, p: usize) -> [Vec<f64>; 3] {
    let q: Vec<f64> = (0..p)
        .map(|i| match i {
            0..=2 => rng.random_range(-1.0..1.0),
            5 => 3.0 + rng.random_range(-0.3..0.3),
            _ => rng.random_range(-0.4..0.4),
        })
        .collect();
    let v: Vec<f64> = (0..p).map(|_| rng.random_range(-0.03..0.03)).collect();
    let a: Vec<f64> = (0..p).map(|_| rng.random_range(-0.003..0.003)).collect();
    [-1.0, 0.0, 1.0].map(|t: f64| {
        (0..p)
            .map(|i| q[i] + v[i] * t + 0.5 * a[i] * t * t)
            .collect()
    })
}

fn check(name: &str, cost: &dyn CostFunction, params: &[Vec<f64>]) {
    let refs: Vec<&[f64]> = params.iter().map(|v| v.as_slice()).collect();
    let worst = check_jacobians(cost, &refs, STEP);
    assert!(
        worst < TOL,
        "{name}: Jacobian differs from finite differences by {worst:e}"
    );
}

#[test]
fn eom_block_matches_finite_differences_in_flight_and_in_stance() {
    let dy = dynamics();
    let mut rng = StdRng::seed_from_u64(11);
    let (p, k) = (dy.n_coords(), dy.n_torques());
    for stance in [vec![], vec![0], vec![1, 2], vec![0, 1, 2, 3]] {
        for stencil in [Stencil::Central, Stencil::Backward] {
            let w = window(&mut rng, p);
            let tau: Vec<f64> = (0..k).map(|_| rng.random_range(-0.2..0.2)).collect();
            let mut params = vec![w[0].clone(), w[1].clone(), w[2].clone(), tau];
            for _ in &stance {
                params.push((0..4).map(|_| rng.random_range(0.0..0.5)).collect());
            }
            let block = EomBlock {
                dynamics: dy.clone(),
                stencil,
                fps: 90.0,
                weight: 100.0,
                mu: 0.8,
                stance_feet: stance.clone(),
            };
            assert_eq!(block.num_residuals(), p);
            check(&format!("EOM {stance:?} {stencil:?}"), &block, &params);
        }
    }
}

#[test]
fn torque_and_limit_blocks_match_finite_differences() {
    let mut rng = StdRng::seed_from_u64(12);
    let tau: Vec<f64> = (0..22).map(|_| rng.random_range(-1.0..1.0)).collect();
    check(
        "torque",
        &TorqueBlock {
            n: 22,
            sqrt_weight: 1.0,
        },
        &[tau],
    );
    for lam in [[0.1, 0.2, 0.0, 0.3], [2.0, 1.5, 1.0, 1.0]] {
        // Below and above the limit of 5 body weights (the second has Σλ = 5.5).
        let block = GrfLimitBlock { weight: 100.0 };
        let fz: f64 = lam.iter().sum();
        let slack = slack_start(fz, 0.0, 5.0);
        check("grf limit", &block, &[lam.to_vec(), vec![slack]]);
        let mut r = [0.0];
        assert!(block.evaluate(&[&lam, &[slack]], &mut r, None));
        assert!(
            (r[0] - 100.0 * (fz - 5.0).max(0.0)).abs() < 1e-12,
            "{r:?} at Σλ = {fz}"
        );
    }
}

#[test]
fn smoothness_block_matches_finite_differences() {
    let dy = dynamics();
    let sk = Arc::new(dy.skeleton().clone());
    let mut rng = StdRng::seed_from_u64(13);
    let w = window(&mut rng, sk.n_coords());
    check(
        "smoothness",
        &SmoothnessBlock {
            skeleton: sk,
            fps: 90.0,
            weight: 0.1 / (90.0 * 90.0),
        },
        &w,
    );
}

#[test]
fn foot_band_and_no_slip_match_finite_differences_inside_and_outside_their_bands() {
    let dy = dynamics();
    let mut rng = StdRng::seed_from_u64(14);
    let p = dy.n_coords();
    let mut outside = [0, 0];
    for _ in 0..6 {
        let w = window(&mut rng, p);
        let feet = dy.feet(&w[1], &vec![0.0; p]).unwrap();
        for (foot, state) in feet.iter().enumerate() {
            // Ground at the foot ± 5 cm or 30 cm: inside and outside the ±10 cm band.
            let off = if foot % 2 == 0 { 0.05 } else { 0.3 };
            let band = FootBandBlock {
                dynamics: dy.clone(),
                foot,
                ground: state.position[2] - off,
                weight: 1e3,
            };
            let h = band.height(&w[1]).unwrap();
            let s = slack_start(h, -0.10, 0.10);
            let mut r = [0.0];
            assert!(band.evaluate(&[&w[1], &[s]], &mut r, None));
            // At the slack's best value the residual is the one-sided penalty weight·max(0, |h| − band).
            let penalty = 1e3 * (h.abs() - 0.10).max(0.0);
            assert!(
                (r[0].abs() - penalty).abs() < 1e-9,
                "{r:?} against {penalty}"
            );
            outside[0] += usize::from(penalty > 0.0);
            check("foot band", &band, &[w[1].clone(), vec![s]]);
            for max_speed in [0.05, 100.0] {
                let slip = NoSlipBlock {
                    dynamics: dy.clone(),
                    foot,
                    fps: 90.0,
                    weight: 100.0,
                };
                let v = slip.velocity([&w[0], &w[1], &w[2]]).unwrap();
                let s = v.map(|x| slack_start(x, -max_speed, max_speed));
                let mut params: Vec<Vec<f64>> = w.to_vec();
                params.push(s.to_vec());
                let refs: Vec<&[f64]> = params.iter().map(|v| v.as_slice()).collect();
                let mut r = [0.0; 2];
                assert!(slip.evaluate(&refs, &mut r, None));
                for a in 0..2 {
                    let penalty = 100.0 * (v[a].abs() - max_speed).max(0.0);
                    assert!(
                        (r[a].abs() - penalty).abs() < 1e-9,
                        "{r:?} against {penalty}"
                    );
                    outside[1] += usize::from(penalty > 0.0);
                }
                check("no slip", &slip, &params);
            }
        }
    }
    assert!(
        outside[0] > 0 && outside[1] > 0,
        "no state was outside a band: {outside:?}"
    );
}

#[test]
fn newton_block_matches_finite_differences_and_its_com_is_the_dynamics_com() {
    let dy = dynamics();
    let com = Arc::new(ComPoints::new(&dy).unwrap());
    let mut rng = StdRng::seed_from_u64(15);
    let p = dy.n_coords();
    for n_stance in [0, 1, 3] {
        let w = window(&mut rng, p);
        let c = com.com(&w[1], None);
        let d = dy.centre_of_mass(&w[1]).unwrap();
        assert!(
            (0..3).all(|k| (c[k] - d[k]).abs() < 1e-12),
            "{c:?} vs {d:?}"
        );
        let mut params = w.to_vec();
        for _ in 0..n_stance {
            params.push((0..4).map(|_| rng.random_range(0.0..0.5)).collect());
        }
        let block = NewtonBlock {
            com: com.clone(),
            gravity: dy.gravity(),
            fps: 90.0,
            weight: 100.0,
            mu: 0.8,
            n_stance,
        };
        check(&format!("Newton, {n_stance} stance feet"), &block, &params);
    }
}
