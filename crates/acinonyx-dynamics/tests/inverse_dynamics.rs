//! Inverse dynamics against the Lagrangian (M, C, G from the kinetic and potential energy by finite
//! differences), the closed-form two-link pendulum, and energy conservation of a forward-simulated chain.

mod common;
use acinonyx_dynamics::{Dynamics, DynamicsError};
use common::*;

fn check_against_lagrangian(sk: &acinonyx_model::Skeleton, q: &[f64], dq: &[f64], ddq: &[f64]) {
    let dy = Dynamics::new(sk).unwrap();
    let p = q.len();
    let (m, c, g) = lagrangian_mcg(sk, q, dq);
    let id = dy.inverse_dynamics(q, dq, ddq).unwrap();
    let lag: Vec<f64> = (0..p)
        .map(|i| (0..p).map(|j| m[i * p + j] * ddq[j]).sum::<f64>() + c[i] + g[i])
        .collect();
    let e = rel_err(&id, &lag);
    assert!(
        e < 1e-6,
        "inverse dynamics vs Lagrangian: rel. error {e:.2e}\n{id:?}\n{lag:?}"
    );
    let e = rel_err(&dy.mass_matrix(q).unwrap(), &m);
    assert!(e < 1e-9, "M vs ∂²E_k/∂q̇²: {e:.2e}");
    let e = rel_err(&dy.bias(q, dq).unwrap(), &c);
    assert!(e < 1e-6, "C vs Ṁq̇ − ∂E_k/∂q: {e:.2e}");
    let e = rel_err(&dy.gravity_forces(q).unwrap(), &g);
    assert!(e < 1e-7, "G vs ∂E_p/∂q: {e:.2e}");
}

#[test]
fn cheetah24_inverse_dynamics_matches_the_lagrangian_on_random_states() {
    let sk = cheetah();
    let mut seed = 7;
    for _ in 0..4 {
        let (q, dq, ddq) = cheetah_state(&sk, &mut seed);
        check_against_lagrangian(&sk, &q, &dq, &ddq);
    }
}

#[test]
fn spatial_chain_inverse_dynamics_matches_the_lagrangian() {
    let sk = skeleton_from_toml(&chain_toml(&['y', 'x', 'z', 'y']));
    let mut seed = 3;
    for _ in 0..3 {
        let p = sk.n_coords();
        let q: Vec<f64> = (0..p).map(|_| rnd(&mut seed)).collect();
        let dq: Vec<f64> = (0..p).map(|_| 2.0 * rnd(&mut seed)).collect();
        let ddq: Vec<f64> = (0..p).map(|_| 5.0 * rnd(&mut seed)).collect();
        check_against_lagrangian(&sk, &q, &dq, &ddq);
    }
}

#[test]
fn two_link_pendulum_matches_its_closed_form() {
    let (m1, m2, l1, c1, c2, i1, i2) = (1.3, 0.7, 0.5, 0.22, 0.3, 0.04, 0.02);
    let sk = skeleton_from_toml(&pendulum_toml(m1, m2, l1, c1, c2, i1, i2));
    let dy = Dynamics::new(&sk).unwrap();
    let mut seed = 11;
    for _ in 0..5 {
        let (t1, t2) = (2.0 * rnd(&mut seed), 2.0 * rnd(&mut seed));
        let (w1, w2) = (3.0 * rnd(&mut seed), 3.0 * rnd(&mut seed));
        let (a1, a2) = (5.0 * rnd(&mut seed), 5.0 * rnd(&mut seed));
        // The anchor is at rest: the hinge rows are the fixed-base pendulum's equations.
        let q = [0.1, -0.2, 0.3, t1, t2];
        let dq = [0.0, 0.0, 0.0, w1, w2];
        let ddq = [0.0, 0.0, 0.0, a1, a2];
        let (s2, co2) = t2.sin_cos();
        let m11 = i1 + i2 + m1 * c1 * c1 + m2 * (l1 * l1 + c2 * c2 + 2.0 * l1 * c2 * co2);
        let m12 = i2 + m2 * (c2 * c2 + l1 * c2 * co2);
        let m22 = i2 + m2 * c2 * c2;
        let h = m2 * l1 * c2 * s2;
        let cc = [-h * (2.0 * w1 * w2 + w2 * w2), h * w1 * w1];
        let gg = [
            G * (m1 * c1 + m2 * l1) * t1.sin() + m2 * G * c2 * (t1 + t2).sin(),
            m2 * G * c2 * (t1 + t2).sin(),
        ];
        let want = [
            m11 * a1 + m12 * a2 + cc[0] + gg[0],
            m12 * a1 + m22 * a2 + cc[1] + gg[1],
        ];
        let id = dy.inverse_dynamics(&q, &dq, &ddq).unwrap();
        let e = rel_err(&id[3..], &want);
        assert!(
            e < 1e-12,
            "pendulum: {:?} vs closed form {want:?} ({e:.1e})",
            &id[3..]
        );
        let m = dy.mass_matrix(&q).unwrap();
        let e = rel_err(
            &[m[3 * 5 + 3], m[3 * 5 + 4], m[4 * 5 + 4]],
            &[m11, m12, m22],
        );
        assert!(e < 1e-12, "pendulum M: {e:.1e}");
        check_against_lagrangian(&sk, &q, &dq, &ddq);
    }
}

/// Solves the dense system a x = b (Gaussian elimination with partial pivoting).
fn solve(mut a: Vec<f64>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let p = (k..n)
            .max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs()))
            .unwrap();
        for j in 0..n {
            a.swap(k * n + j, p * n + j);
        }
        b.swap(k, p);
        for i in k + 1..n {
            let f = a[i * n + k] / a[k * n + k];
            for j in k..n {
                a[i * n + j] -= f * a[k * n + j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for k in (0..n).rev() {
        let s: f64 = (k + 1..n).map(|j| a[k * n + j] * x[j]).sum();
        x[k] = (b[k] - s) / a[k * n + k];
    }
    x
}

#[test]
fn swinging_chain_conserves_energy_under_rk4() {
    let sk = skeleton_from_toml(&chain_toml(&['y', 'x', 'y']));
    let dy = Dynamics::new(&sk).unwrap();
    let p = sk.n_coords();
    let joints: Vec<usize> = (3..p).collect();
    // Hinge accelerations with the anchor held: M_jj q̈_j = −(C + G)_j.
    let accel = |q: &[f64], dq: &[f64]| -> Vec<f64> {
        let z = vec![0.0; p];
        let cg = dy.inverse_dynamics(q, dq, &z).unwrap();
        let m = dy.mass_matrix(q).unwrap();
        let mjj: Vec<f64> = joints
            .iter()
            .flat_map(|&i| joints.iter().map(move |&j| (i, j)))
            .map(|(i, j)| m[i * p + j])
            .collect();
        let rhs: Vec<f64> = joints.iter().map(|&i| -cg[i]).collect();
        let a = solve(mjj, rhs);
        let mut full = vec![0.0; p];
        for (k, &i) in joints.iter().enumerate() {
            full[i] = a[k];
        }
        full
    };
    let energy = |q: &[f64], dq: &[f64]| kinetic(&sk, q, dq) + potential(&sk, q);
    let mut q = vec![0.0, 0.0, 0.0, 1.1, -0.6, 0.8];
    let mut dq = vec![0.0, 0.0, 0.0, 0.5, 2.0, -1.0];
    let e0 = energy(&q, &dq);
    let scale = kinetic(&sk, &q, &dq).abs() + 10.0;
    let h = 1e-3;
    let mut max_drift: f64 = 0.0;
    let mut moved: f64 = 0.0;
    for _ in 0..3000 {
        let add = |a: &[f64], b: &[f64], s: f64| -> Vec<f64> {
            a.iter().zip(b).map(|(x, y)| x + s * y).collect()
        };
        let k1v = accel(&q, &dq);
        let k1x = dq.clone();
        let k2v = accel(&add(&q, &k1x, h / 2.0), &add(&dq, &k1v, h / 2.0));
        let k2x = add(&dq, &k1v, h / 2.0);
        let k3v = accel(&add(&q, &k2x, h / 2.0), &add(&dq, &k2v, h / 2.0));
        let k3x = add(&dq, &k2v, h / 2.0);
        let k4v = accel(&add(&q, &k3x, h), &add(&dq, &k3v, h));
        let k4x = add(&dq, &k3v, h);
        for i in 0..p {
            q[i] += h / 6.0 * (k1x[i] + 2.0 * k2x[i] + 2.0 * k3x[i] + k4x[i]);
            dq[i] += h / 6.0 * (k1v[i] + 2.0 * k2v[i] + 2.0 * k3v[i] + k4v[i]);
        }
        max_drift = max_drift.max((energy(&q, &dq) - e0).abs() / scale);
        moved = moved.max((q[3] - 1.1).abs());
    }
    assert!(moved > 0.5, "the chain should swing (moved {moved})");
    assert!(
        max_drift < 1e-7,
        "energy drift {max_drift:.2e} of the energy scale over 3 s"
    );
}

#[test]
fn skeletons_without_inertial_parameters_are_named_errors() {
    let e = Dynamics::new(&acinonyx_model::acinoset()).unwrap_err();
    assert!(
        matches!(&e, DynamicsError::MissingInertial { link, field: "mass", index: 0, .. } if link == "head"),
        "{e}"
    );
    let text = pendulum_toml(1.0, 1.0, 0.5, 0.2, 0.2, 0.01, 0.01)
        .replace("inertia = [0.03, 0.02, 0.01]\n", "");
    let text = text.replace("inertia = [0.03, 0.01, 0.01]\n", "");
    let sk = skeleton_from_toml(&text.replace(&format!("inertia = [0.03, {}, 0.01]\n", 0.01), ""));
    let e = Dynamics::new(&sk).unwrap_err();
    assert!(e.to_string().contains("'lower' has no `inertia`"), "{e}");
    let dy = Dynamics::new(&cheetah()).unwrap();
    let e = dy
        .inverse_dynamics(&[0.0; 3], &[0.0; 28], &[0.0; 28])
        .unwrap_err();
    assert_eq!(e.to_string(), "q: expected 28 values, got 3");
    let mut q = vec![0.0; 28];
    q[4] = f64::NAN;
    let e = dy.mass_matrix(&q).unwrap_err();
    assert!(e.to_string().starts_with("q[4] is not finite"), "{e}");
}
