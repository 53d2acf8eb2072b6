//! Cameras on a motor: the per-frame extrinsics of tracker-reference.md §9's chain, against a direct
//! composition of the 4×4 transforms and the published no-lever-arm formula, and the sign of the angle.
#![allow(clippy::needless_range_loop)] // index loops mirror the matrix formulas

use acinonyx_camera::{
    published_angle, r_cm_from_angles, ry_passive, turn_camera_point, Camera, Extrinsics,
    ModelHint, MotorMount,
};

type M4 = [[f64; 4]; 4];

fn m4(r: &[[f64; 3]; 3], t: [f64; 3]) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for i in 0..3 {
        m[i][..3].copy_from_slice(&r[i]);
        m[i][3] = t[i];
    }
    m[3][3] = 1.0;
    m
}

fn mul4(a: &M4, b: &M4) -> M4 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..4).map(|k| a[i][k] * b[k][j]).sum()))
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

fn mv(a: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

fn mm(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

/// A few zero poses, mounts and angles.
fn cases() -> Vec<(Extrinsics, MotorMount, f64)> {
    let mut v = Vec::new();
    for (k, theta) in [-0.9, -0.2, 0.0, 0.31, 1.05].into_iter().enumerate() {
        let kf = k as f64;
        let e0 = Extrinsics::from_rodrigues(
            [0.3 - 0.1 * kf, 1.2 + 0.2 * kf, -0.4],
            [1.5 - kf, 0.2 * kf, 6.0 + kf],
        );
        let mount = MotorMount::from_angles(
            0.1 - 0.05 * kf,
            -0.2 + 0.07 * kf,
            0.15,
            [0.05 - 0.02 * kf, -0.03, 0.08 + 0.01 * kf],
        );
        v.push((e0, mount, theta));
    }
    v
}

#[test]
fn chain_matches_a_direct_composition() {
    for (e0, mount, theta) in cases() {
        // T_MC · T_MM(θ) · T_CM · T_WC0 with T_CM = [R_CM | −R_CM c_CM], T_MC = T_CM⁻¹, T_MM = [Ry(θ)ᵀ | 0].
        let r = mount.r_cm;
        let rc = mv(&r, mount.c_cm);
        let t_cm = m4(&r, [-rc[0], -rc[1], -rc[2]]);
        let t_mc = m4(&transpose(&r), mount.c_cm);
        let t_mm = m4(&transpose(&ry_passive(theta)), [0.0; 3]);
        let t_wc0 = m4(&e0.r, e0.t);
        let want = mul4(&mul4(&mul4(&t_mc, &t_mm), &t_cm), &t_wc0);
        // T_MC really is the inverse of T_CM.
        let id = mul4(&t_mc, &t_cm);
        for (i, row) in id.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                assert!((v - f64::from(u8::from(i == j))).abs() < 1e-12);
            }
        }
        let got = mount.extrinsics(&e0, theta);
        got.validate("c", "r").unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((got.r[i][j] - want[i][j]).abs() < 1e-12, "R[{i}][{j}]");
            }
            assert!((got.t[i] - want[i][3]).abs() < 1e-12, "t[{i}]");
        }
        // The generic point map agrees.
        let xw = [0.7, -1.1, 9.0];
        let p = turn_camera_point(&mount.r_cm, mount.c_cm, theta, e0.to_camera(xw));
        let q = got.to_camera(xw);
        for k in 0..3 {
            assert!((p[k] - q[k]).abs() < 1e-12);
        }
        // With a lever arm the camera centre moves, but keeps its distance from the motor axis and its
        // height along it: axis through c_CM (camera coordinates at zero) along R_CMᵀ·e_y.
        let axis_w = mv(&transpose(&e0.r), mv(&transpose(&r), [0.0, 1.0, 0.0]));
        let on_axis_w = {
            let d = [
                mount.c_cm[0] - e0.t[0],
                mount.c_cm[1] - e0.t[1],
                mount.c_cm[2] - e0.t[2],
            ];
            mv(&transpose(&e0.r), d)
        };
        let radial = |c: [f64; 3]| {
            let d = [
                c[0] - on_axis_w[0],
                c[1] - on_axis_w[1],
                c[2] - on_axis_w[2],
            ];
            let along: f64 = (0..3).map(|k| d[k] * axis_w[k]).sum();
            let r2: f64 = (0..3).map(|k| d[k] * d[k]).sum::<f64>() - along * along;
            (along, r2.max(0.0).sqrt())
        };
        let (a0, r0) = radial(e0.centre());
        let (a1, r1) = radial(got.centre());
        assert!((a0 - a1).abs() < 1e-12 && (r0 - r1).abs() < 1e-12);
        if theta != 0.0 {
            let c0 = e0.centre();
            let c1 = got.centre();
            let moved: f64 = (0..3).map(|k| (c0[k] - c1[k]).powi(2)).sum::<f64>().sqrt();
            assert!(moved > 1e-3, "a lever arm moves the centre");
        }
    }
}

#[test]
fn no_lever_arm_is_the_published_formula() {
    for (e0, _, theta) in cases() {
        let got = MotorMount::no_lever_arm().extrinsics(&e0, theta);
        // §9: R = Ry(θ)ᵀ·R0, t = Ry(θ)ᵀ·t0.
        let ryt = transpose(&ry_passive(theta));
        let (r, t) = (mm(&ryt, &e0.r), mv(&ryt, e0.t));
        let other = e0.rotated_about_camera_y(theta);
        for i in 0..3 {
            for j in 0..3 {
                assert!((got.r[i][j] - r[i][j]).abs() < 1e-14);
                assert!((other.r[i][j] - r[i][j]).abs() < 1e-14);
            }
            assert!((got.t[i] - t[i]).abs() < 1e-14 && (other.t[i] - t[i]).abs() < 1e-14);
        }
        let (c0, c1) = (e0.centre(), got.centre());
        for k in 0..3 {
            assert!(
                (c0[k] - c1[k]).abs() < 1e-12,
                "no lever arm: the centre stays"
            );
        }
    }
    // A mount whose c_CM lies on the camera's own y axis is still no lever arm.
    let (e0, _, theta) = cases()[1];
    let m = MotorMount {
        c_cm: [0.0, 0.25, 0.0],
        ..MotorMount::no_lever_arm()
    };
    let a = m.extrinsics(&e0, theta);
    let b = e0.rotated_about_camera_y(theta);
    for i in 0..3 {
        assert!((a.t[i] - b.t[i]).abs() < 1e-12);
    }
}

#[test]
fn angles_give_a_rotation_and_the_generic_form_agrees() {
    let r = r_cm_from_angles(0.2, -0.1, 0.3);
    Extrinsics::new(r, [0.0; 3]).validate("m", "r").unwrap();
    // Ry(β)·Rx(α)·Rz(γ): with α = γ = 0 a rotation about y by β (active: x → (cos β, 0, −sin β)).
    let ry = r_cm_from_angles(0.4, 0.0, 0.0);
    let x = mv(&ry, [1.0, 0.0, 0.0]);
    assert!((x[0] - 0.4f64.cos()).abs() < 1e-15 && (x[2] + 0.4f64.sin()).abs() < 1e-15);
    let rx = r_cm_from_angles(0.0, 0.4, 0.0);
    let y = mv(&rx, [0.0, 1.0, 0.0]);
    assert!((y[1] - 0.4f64.cos()).abs() < 1e-15 && (y[2] - 0.4f64.sin()).abs() < 1e-15);
    let rz = r_cm_from_angles(0.0, 0.0, 0.4);
    let x = mv(&rz, [1.0, 0.0, 0.0]);
    assert!((x[0] - 0.4f64.cos()).abs() < 1e-15 && (x[1] - 0.4f64.sin()).abs() < 1e-15);
    let composed = mm(&mm(&ry, &rx), &rz);
    let all = r_cm_from_angles(0.4, 0.4, 0.4);
    for i in 0..3 {
        for j in 0..3 {
            assert!((composed[i][j] - all[i][j]).abs() < 1e-15);
        }
    }
    // Derivative of a turned point with respect to θ by dual numbers vs finite differences.
    let (e0, mount, theta) = cases()[3];
    let xc0 = e0.to_camera([0.5, 0.2, 8.0]);
    let d = turn_camera_point(
        &mount.r_cm.map(|r| r.map(num_dual::Dual64::from)),
        mount.c_cm.map(num_dual::Dual64::from),
        num_dual::Dual64::from(theta).derivative(),
        xc0.map(num_dual::Dual64::from),
    );
    let h = 1e-6;
    let p = turn_camera_point(&mount.r_cm, mount.c_cm, theta + h, xc0);
    let m = turn_camera_point(&mount.r_cm, mount.c_cm, theta - h, xc0);
    for k in 0..3 {
        assert!((d[k].eps - (p[k] - m[k]) / (2.0 * h)).abs() < 1e-8);
    }
}

/// The sign convention with the rig's numbers: a subject at azimuth φ (firmware convention, §4: angles
/// increase towards image +x) is centred when the firmware count says the camera points at φ, and the
/// reconstruction must be fed the published ticks (−1 × the firmware count): the firmware count itself
/// mirrors the rotation.
#[test]
fn published_ticks_are_the_negated_firmware_count() {
    let cam = Camera::from_kdrt(
        "rot",
        [1280, 720],
        [[948.8, 0.0, 640.0], [0.0, 948.8, 360.0], [0.0, 0.0, 1.0]],
        &[],
        [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        [0.0; 3],
        ModelHint::Auto,
    )
    .unwrap();
    let e0 = Extrinsics::identity(); // camera at the origin, optical axis world +z, image x = world +x
    for phi in [0.35f64, -0.2] {
        let d = 10.0;
        let xw = [d * phi.sin(), 0.0, d * phi.cos()];
        let u_zero = cam.project(&e0, xw).unwrap()[0];
        // At encoder zero the subject is right of centre for φ > 0 (§4's convention).
        assert_eq!(u_zero > 640.0, phi > 0.0);
        let firmware_count = (phi / (2.0 * std::f64::consts::PI) * 102_000.0).round();
        let published = -firmware_count;
        for mount in [
            MotorMount::no_lever_arm(),
            MotorMount::from_angles(0.0, 0.0, 0.0, [0.0; 3]),
        ] {
            let e = mount.extrinsics(&e0, published_angle(published));
            let u = cam.project(&e, xw).unwrap()[0];
            // Quantisation 61.6 µrad at f = 948.8 px: < 0.06 px.
            assert!((u - 640.0).abs() < 0.06, "φ = {phi}: u = {u}");
            let mirrored = mount.extrinsics(&e0, published_angle(firmware_count));
            let u_wrong = cam.project(&mirrored, xw).unwrap()[0];
            assert!(
                (u_wrong - 640.0).abs() > (u_zero - 640.0).abs() + 100.0,
                "the firmware count turns the wrong way: {u_wrong}"
            );
        }
    }
}
