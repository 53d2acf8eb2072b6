//! Every derivative against central finite differences; the motor map B against a direct virtual-work
//! computation; feet and COM against differences of positions; the stencil's chain rule.

mod common;
use acinonyx_dynamics::{contacts::feet_from_absolute, Dynamics, Stencil, TorqueModel};
use common::*;

/// Central differences of `f` at `x` (one column per entry of `x`), row-major (rows = outputs).
fn fd(f: &dyn Fn(&[f64]) -> Vec<f64>, x: &[f64], h: f64) -> Vec<f64> {
    let m = f(x).len();
    let mut out = vec![0.0; m * x.len()];
    for j in 0..x.len() {
        let (mut a, mut b) = (x.to_vec(), x.to_vec());
        a[j] += h;
        b[j] -= h;
        let (fa, fb) = (f(&a), f(&b));
        for i in 0..m {
            out[i * x.len() + j] = (fa[i] - fb[i]) / (2.0 * h);
        }
    }
    out
}

struct Case {
    dy: Dynamics,
    q: Vec<f64>,
    dq: Vec<f64>,
    ddq: Vec<f64>,
    tau: Vec<f64>,
    forces: Vec<f64>,
}

fn cases() -> Vec<(String, Case)> {
    let mut out = Vec::new();
    let mut seed = 21;
    for model in [TorqueModel::Physical, TorqueModel::PaperBodyFrame] {
        let sk = cheetah();
        let dy = Dynamics::new(&sk).unwrap().with_torque_model(model);
        let (q, dq, ddq) = cheetah_state(&sk, &mut seed);
        let tau = (0..dy.n_torques()).map(|_| 30.0 * rnd(&mut seed)).collect();
        let forces = (0..3 * dy.n_feet())
            .map(|_| 200.0 * rnd(&mut seed))
            .collect();
        out.push((
            format!("cheetah-24 {model:?}"),
            Case {
                dy,
                q,
                dq,
                ddq,
                tau,
                forces,
            },
        ));
        let sk = skeleton_from_toml(&chain_toml(&['y', 'x', 'z']));
        let dy = Dynamics::new(&sk).unwrap().with_torque_model(model);
        let p = sk.n_coords();
        let q = (0..p).map(|_| rnd(&mut seed)).collect();
        let dq = (0..p).map(|_| 2.0 * rnd(&mut seed)).collect();
        let ddq = (0..p).map(|_| 5.0 * rnd(&mut seed)).collect();
        let tau = (0..dy.n_torques()).map(|_| 3.0 * rnd(&mut seed)).collect();
        out.push((
            format!("chain {model:?}"),
            Case {
                dy,
                q,
                dq,
                ddq,
                tau,
                forces: vec![],
            },
        ));
    }
    out
}

#[test]
fn eom_residual_derivatives_match_finite_differences() {
    for (name, c) in cases() {
        let j =
            c.dy.eom_jacobian(&c.q, &c.dq, &c.ddq, &c.tau, &c.forces)
                .unwrap();
        let r =
            c.dy.eom_residual(&c.q, &c.dq, &c.ddq, &c.tau, &c.forces)
                .unwrap();
        assert_eq!(
            j.residual, r,
            "{name}: residual with and without the Jacobian"
        );
        let res = |q: &[f64], dq: &[f64], ddq: &[f64], tau: &[f64], f: &[f64]| {
            c.dy.eom_residual(q, dq, ddq, tau, f).unwrap()
        };
        let checks: [(&str, &Vec<f64>, Vec<f64>); 5] = [
            (
                "q",
                &j.d_q,
                fd(&|x| res(x, &c.dq, &c.ddq, &c.tau, &c.forces), &c.q, 1e-6),
            ),
            (
                "dq",
                &j.d_dq,
                fd(&|x| res(&c.q, x, &c.ddq, &c.tau, &c.forces), &c.dq, 1e-5),
            ),
            (
                "ddq",
                &j.d_ddq,
                fd(&|x| res(&c.q, &c.dq, x, &c.tau, &c.forces), &c.ddq, 1e-4),
            ),
            (
                "tau",
                &j.d_tau,
                fd(&|x| res(&c.q, &c.dq, &c.ddq, x, &c.forces), &c.tau, 1e-3),
            ),
            (
                "forces",
                &j.d_force,
                fd(&|x| res(&c.q, &c.dq, &c.ddq, &c.tau, x), &c.forces, 1e-3),
            ),
        ];
        for (what, got, want) in checks {
            assert_eq!(got.len(), want.len(), "{name}: ∂r/∂{what} shape");
            let e = rel_err(got, &want);
            assert!(
                e < 1e-6,
                "{name}: ∂r/∂{what} vs finite differences: rel. error {e:.2e}"
            );
        }
        // M = ∂r/∂q̈ is the mass matrix.
        assert!(
            rel_err(&j.d_ddq, &c.dy.mass_matrix(&c.q).unwrap()) < 1e-13,
            "{name}: M"
        );
    }
}

#[test]
fn motor_map_equals_direct_virtual_work() {
    for (name, c) in cases() {
        let sk = c.dy.skeleton();
        let p = sk.n_coords();
        let b = c.dy.motor_map(&c.q).unwrap();
        let k = c.dy.n_torques();
        // Power of the motors for rates dq, from the model's kinematics alone:
        // Σ τ (R_P e)·(ω_P − ω_C), or with the paper's body-frame angular velocities.
        let power = |dq: &[f64]| -> f64 {
            let lv = link_velocities(sk, &c.q, dq);
            let mut dof = 0;
            let mut pw = 0.0;
            for m in &sk.motors {
                for a in &m.axes {
                    let e = match a {
                        acinonyx_model::spec::Axis::X => [1.0, 0.0, 0.0],
                        acinonyx_model::spec::Axis::Y => [0.0, 1.0, 0.0],
                        acinonyx_model::spec::Axis::Z => [0.0, 0.0, 1.0],
                    };
                    let (rp, rc) = (lv[m.parent].2, lv[m.child].2);
                    let u: Vec<f64> = (0..3)
                        .map(|i| (0..3).map(|j| rp[i][j] * e[j]).sum())
                        .collect();
                    let (wp, wc) = (lv[m.parent].1, lv[m.child].1);
                    let (wp, wc) = match c.dy.torque_model() {
                        TorqueModel::Physical => (wp, wc),
                        TorqueModel::PaperBodyFrame => {
                            let body = |r: [[f64; 3]; 3], w: [f64; 3]| {
                                std::array::from_fn(|i| (0..3).map(|j| r[j][i] * w[j]).sum())
                            };
                            (body(rp, wp), body(rc, wc))
                        }
                    };
                    pw += c.tau[dof] * (0..3).map(|i| u[i] * (wp[i] - wc[i])).sum::<f64>();
                    dof += 1;
                }
            }
            pw
        };
        for i in 0..p {
            let mut e = vec![0.0; p];
            e[i] = 1.0;
            let want = power(&e);
            let got: f64 = (0..k).map(|d| b[i * k + d] * c.tau[d]).sum();
            assert!(
                (got - want).abs() < 1e-10 * (1.0 + want.abs()),
                "{name}: (Bτ)[{i}] = {got} but the virtual work gives {want}"
            );
        }
    }
}

#[test]
fn cheetah24_has_the_papers_22_motor_dofs_and_4_feet() {
    let sk = cheetah();
    let dy = Dynamics::new(&sk).unwrap();
    assert_eq!(dy.n_torques(), 22);
    assert_eq!(dy.n_feet(), 4);
    let names = sk.motor_dof_names();
    assert_eq!(
        names[..3],
        [
            "neck_bodyF_torque_x",
            "neck_bodyF_torque_y",
            "neck_bodyF_torque_z"
        ]
    );
    assert_eq!(names[21], "LBR_HBR_torque_y");
    let feet: Vec<&str> = sk.feet.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(feet, ["HFL_foot", "HFR_foot", "HBL_foot", "HBR_foot"]);
    // Feet are the paw markers (hock bottoms).
    let q = cheetah_state(&sk, &mut 5).0;
    let m = sk.markers(&q);
    let fs = dy.feet(&q, &vec![0.0; 28]).unwrap();
    for (f, marker) in fs
        .iter()
        .zip(["l_front_paw", "r_front_paw", "l_back_paw", "r_back_paw"])
    {
        let mp = m[sk.marker_index(marker).unwrap()];
        assert!(
            (0..3).all(|k| (f.position[k] - mp[k]).abs() < 1e-12),
            "{marker}"
        );
    }
    // A skeleton without feet is an error.
    let e = Dynamics::new(&skeleton_from_toml(&chain_toml(&['y'])))
        .unwrap()
        .feet(&[0.0; 4], &[0.0; 4]);
    assert!(e.unwrap_err().to_string().contains("no feet"));
}

#[test]
fn feet_and_com_kinematics_match_finite_differences() {
    let sk = cheetah();
    let dy = Dynamics::new(&sk).unwrap();
    let mut seed = 9;
    let (q, dq, _) = cheetah_state(&sk, &mut seed);
    let p = q.len();
    let fs = dy.feet(&q, &dq).unwrap();
    let pos = |x: &[f64]| -> Vec<f64> {
        dy.feet(x, &dq)
            .unwrap()
            .iter()
            .flat_map(|f| f.position)
            .collect()
    };
    let vel = |x: &[f64]| -> Vec<f64> {
        dy.feet(x, &dq)
            .unwrap()
            .iter()
            .flat_map(|f| f.velocity)
            .collect()
    };
    let jp = fd(&pos, &q, 1e-6);
    let jv = fd(&vel, &q, 1e-6);
    for (f, s) in fs.iter().enumerate() {
        let rows = |m: &[f64]| m[3 * f * p..3 * (f + 1) * p].to_vec();
        assert!(rel_err(&s.jacobian, &rows(&jp)) < 1e-7, "foot {f} Jacobian");
        assert!(
            rel_err(&s.dvelocity_dq, &rows(&jv)) < 1e-6,
            "foot {f} ∂v/∂q"
        );
        let v: Vec<f64> = (0..3)
            .map(|k| (0..p).map(|j| s.jacobian[k * p + j] * dq[j]).sum())
            .collect();
        assert!(rel_err(&s.velocity, &v) < 1e-12, "foot {f} velocity = J q̇");
    }
    // Feet from the paper's absolute coordinates and rates agree with the reduced ones.
    let abs = |x: &[f64]| -> Vec<f64> {
        let mut v = x[..3].to_vec();
        v.extend(sk.absolute_euler(x).into_iter().flatten());
        v
    };
    let h = 1e-6;
    let plus: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + h * b).collect();
    let minus: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a - h * b).collect();
    let dabs: Vec<f64> = abs(&plus)
        .iter()
        .zip(abs(&minus))
        .map(|(a, b)| (a - b) / (2.0 * h))
        .collect();
    let fa = feet_from_absolute(&sk, &abs(&q), &dabs).unwrap();
    for (s, (pa, va)) in fs.iter().zip(&fa) {
        assert!(rel_err(pa, &s.position) < 1e-12);
        assert!(
            rel_err(va, &s.velocity) < 1e-7,
            "{va:?} vs {:?}",
            s.velocity
        );
    }
    // COM velocity = d/dt COM.
    let c = |x: &[f64]| dy.centre_of_mass(x).unwrap();
    let (cp, cm) = (c(&plus), c(&minus));
    let want: Vec<f64> = (0..3).map(|k| (cp[k] - cm[k]) / (2.0 * h)).collect();
    assert!(rel_err(&dy.com_velocity(&q, &dq).unwrap(), &want) < 1e-7);
    // The model's COM.
    assert!(rel_err(&c(&q), &sk.centre_of_mass(&q).unwrap()) < 1e-14);
    // Trajectory: forward differences, none for the last frame.
    let t = dy
        .com_trajectory(&[q.clone(), plus.clone()], 1.0 / h)
        .unwrap();
    assert_eq!(t.velocity[1], None);
    let v0 = t.velocity[0].unwrap();
    assert!(rel_err(&v0, &dy.com_velocity(&q, &dq).unwrap()) < 1e-5);
    // 21 + 14 + 0.4 + 0.4 + 0.2 + 2·(0.2052 + 0.0816 + 0.02) + 2·(0.252 + 0.12 + 0.072) (the reference rounds it to 37.502).
    assert!((dy.total_mass() - 37.5016).abs() < 1e-12);
}

#[test]
fn stencil_window_jacobians_match_finite_differences() {
    let sk = cheetah();
    let dy = Dynamics::new(&sk).unwrap();
    let mut seed = 33;
    let w: Vec<Vec<f64>> = (0..3).map(|_| cheetah_state(&sk, &mut seed).0).collect();
    let w: Vec<Vec<f64>> = w
        .iter()
        .map(|r| {
            r.iter()
                .zip(&w[0])
                .map(|(a, b)| b + 0.01 * (a - b))
                .collect()
        })
        .collect();
    let tau = vec![5.0; 22];
    let forces = vec![50.0; 12];
    let fps = 90.0;
    // The weights are the documented differences: exact for q(t) = a + b t + c t².
    let (a, b, c) = (0.3, -1.2, 4.0);
    let at = |k: f64| vec![a + b * k / fps + c * (k / fps).powi(2)];
    let (q0, q1, q2) = (at(0.0), at(1.0), at(2.0));
    let [q, dq, ddq] = Stencil::Central.states([&q0, &q1, &q2], fps);
    assert!((q[0] - q1[0]).abs() < 1e-15 && (dq[0] - (b + 2.0 * c / fps)).abs() < 1e-12);
    assert!((ddq[0] - 2.0 * c).abs() < 1e-9);
    let [q, dq, ddq] = Stencil::Backward.states([&q0, &q1, &q2], fps);
    assert!((q[0] - q2[0]).abs() < 1e-15 && (dq[0] - (q2[0] - q1[0]) * fps).abs() < 1e-12);
    assert!((ddq[0] - 2.0 * c).abs() < 1e-9);
    for st in [Stencil::Backward, Stencil::Central] {
        let [q, dq, ddq] = st.states([&w[0], &w[1], &w[2]], fps);
        let j = dy.eom_jacobian(&q, &dq, &ddq, &tau, &forces).unwrap();
        let jw = st.window_jacobians(&j, fps);
        for k in 0..3 {
            let f = |x: &[f64]| {
                let mut win = w.clone();
                win[k] = x.to_vec();
                let [q, dq, ddq] = st.states([&win[0], &win[1], &win[2]], fps);
                dy.eom_residual(&q, &dq, &ddq, &tau, &forces).unwrap()
            };
            let e = rel_err(&jw[k], &fd(&f, &w[k], 1e-7));
            assert!(e < 1e-5, "{st:?} frame {k}: {e:.2e}");
        }
    }
}

#[test]
fn analytic_and_dual_number_kinematics_agree_on_cheetah24() {
    use acinonyx_dynamics::Derivatives;
    let sk = cheetah();
    let an = Dynamics::new(&sk).unwrap();
    assert_eq!(an.derivatives(), Derivatives::Analytic);
    let du = Dynamics::new(&sk)
        .unwrap()
        .with_derivatives(Derivatives::DualNumbers);
    let mut seed = 77;
    for _ in 0..3 {
        let (q, dq, ddq) = cheetah_state(&sk, &mut seed);
        let tau: Vec<f64> = (0..22).map(|_| 30.0 * rnd(&mut seed)).collect();
        let f: Vec<f64> = (0..12).map(|_| 200.0 * rnd(&mut seed)).collect();
        let (a, b) = (
            an.eom_jacobian(&q, &dq, &ddq, &tau, &f).unwrap(),
            du.eom_jacobian(&q, &dq, &ddq, &tau, &f).unwrap(),
        );
        for (what, x, y) in [
            ("r", &a.residual, &b.residual),
            ("q", &a.d_q, &b.d_q),
            ("dq", &a.d_dq, &b.d_dq),
            ("ddq", &a.d_ddq, &b.d_ddq),
            ("tau", &a.d_tau, &b.d_tau),
            ("F", &a.d_force, &b.d_force),
        ] {
            let e = rel_err(x, y);
            assert!(e < 1e-11, "analytic vs dual numbers, {what}: {e:.1e}");
        }
        for (x, y) in an
            .feet(&q, &dq)
            .unwrap()
            .iter()
            .zip(du.feet(&q, &dq).unwrap())
        {
            assert!(rel_err(&x.position, &y.position) < 1e-13);
            assert!(rel_err(&x.velocity, &y.velocity) < 1e-12);
            assert!(rel_err(&x.jacobian, &y.jacobian) < 1e-12);
            assert!(rel_err(&x.dvelocity_dq, &y.dvelocity_dq) < 1e-12);
        }
    }
}
