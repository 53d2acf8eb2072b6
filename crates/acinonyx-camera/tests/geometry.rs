//! Triangulation, rotating-camera extrinsics, construction/validation and Rodrigues vectors.

#![allow(clippy::needless_range_loop)] // matrix-index loops read like the formulas

use acinonyx_camera::rodrigues::{matrix_to_rvec, rvec_to_matrix};
use acinonyx_camera::{
    ry_passive, triangulate_dlt, triangulate_pairwise, Camera, CameraError, Distortion, Extrinsics,
    ModelHint, Pose,
};
use proptest::prelude::*;

const FISHEYE_K: [[f64; 3]; 3] = [
    [1239.734301643185, 0.0, 1345.6656873020534],
    [0.0, 1238.6767415364864, 772.857231264526],
    [0.0, 0.0, 1.0],
];
const FISHEYE_D: [f64; 4] = [
    0.03743898455870094,
    0.04784376818211986,
    -0.03758546926131943,
    0.010781487471488252,
];
const RADTAN_K: [[f64; 3]; 3] = [[1901.2, 0.0, 585.8], [0.0, 1923.3, 438.5], [0.0, 0.0, 1.0]];
const RADTAN_D: [f64; 5] = [-0.54, 0.39, 1.2e-3, -8.0e-4, -0.15];

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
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
    a.map(|x| x / n)
}
fn dist(a: [f64; 3], b: [f64; 3]) -> f64 {
    let d = sub(a, b);
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// World→camera extrinsics of a camera at `c` looking at `target`, image y pointing down (world z up).
fn look_at(c: [f64; 3], target: [f64; 3]) -> Extrinsics {
    let z = unit(sub(target, c));
    let x = unit(cross(z, [0.0, 0.0, 1.0]));
    let y = cross(z, x);
    let r = [x, y, z];
    let t: [f64; 3] = std::array::from_fn(|i| -(r[i][0] * c[0] + r[i][1] * c[1] + r[i][2] * c[2]));
    Extrinsics::new(r, t)
}

/// Six cameras on a 6 m ring at 1–1.5 m height looking at the origin; even ones fisheye, odd ones rad-tan.
fn ring() -> Vec<Camera> {
    (0..6)
        .map(|i| {
            let a = i as f64 * std::f64::consts::PI / 3.0 + 0.2;
            let ext = look_at(
                [6.0 * a.cos(), 6.0 * a.sin(), 1.0 + 0.1 * i as f64],
                [0.0, 0.0, 0.3],
            );
            let (k, d): (_, &[f64]) = if i % 2 == 0 {
                (FISHEYE_K, &FISHEYE_D)
            } else {
                (RADTAN_K, &RADTAN_D)
            };
            Camera::from_kdrt(
                format!("cam{i}"),
                [2704, 1520],
                k,
                d,
                ext.r,
                ext.t,
                ModelHint::Auto,
            )
            .unwrap()
        })
        .collect()
}

fn ext_of(cam: &Camera) -> &Extrinsics {
    cam.extrinsics_at(0).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn dlt_recovers_exact_point(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -0.5f64..1.5, nv in 2usize..7) {
        let cams = ring();
        let p = [x, y, z];
        let views: Vec<_> = cams.iter().take(nv)
            .map(|c| (c, ext_of(c), c.project(ext_of(c), p).unwrap()))
            .collect();
        let q = triangulate_dlt(&views).unwrap();
        prop_assert!(dist(p, q) < 1e-9, "DLT {q:?} vs {p:?}: {:e} m", dist(p, q));
    }

    #[test]
    fn pairwise_recovers_exact_point(x in -1.0f64..1.0, y in -1.0f64..1.0, z in -0.5f64..1.5, mask in 0u32..64) {
        let cams = ring();
        let p = [x, y, z];
        let pairs: Vec<_> = cams.iter().map(|c| (c, ext_of(c))).collect();
        let obs: Vec<_> = cams.iter().enumerate()
            .map(|(i, c)| (mask >> i & 1 == 1).then(|| c.project(ext_of(c), p).unwrap()))
            .collect();
        let any_pair = (0..6).any(|i| obs[i].is_some() && obs[(i + 1) % 6].is_some());
        match triangulate_pairwise(&pairs, &obs) {
            Some(q) => {
                prop_assert!(any_pair);
                prop_assert!(dist(p, q) < 1e-9, "TRI {q:?} vs {p:?}");
            }
            None => prop_assert!(!any_pair, "a pair saw the point but TRI gave None"),
        }
    }

    #[test]
    fn rotation_keeps_centre(rv in prop::array::uniform3(-2.0f64..2.0), t in prop::array::uniform3(-10.0f64..10.0), theta in -3.2f64..3.2) {
        let e0 = Extrinsics::from_rodrigues(rv, t);
        let e = e0.rotated_about_camera_y(theta);
        e.validate("rot", "r").unwrap();
        prop_assert!(dist(e.centre(), e0.centre()) < 1e-12);
        // X_c(θ) = Ry(θ)ᵀ·X_c0 (tracker-reference.md §9)
        let xw = [1.0, -2.0, 3.0];
        let (xc0, xc) = (e0.to_camera(xw), e.to_camera(xw));
        let ry = ry_passive(theta);
        let want: [f64; 3] = std::array::from_fn(|i| (0..3).map(|k| ry[k][i] * xc0[k]).sum());
        prop_assert!(dist(xc, want) < 1e-12);
        // generic version (angle as a dual number): same value, derivative dX_c/dθ by finite differences
        let th = num_dual::Dual64::from(theta).derivative();
        let g = e0.to_camera_rotated_generic(th, xw.map(num_dual::Dual64::from));
        let h = 1e-6;
        let (xp, xm) = (e0.rotated_about_camera_y(theta + h).to_camera(xw), e0.rotated_about_camera_y(theta - h).to_camera(xw));
        for k in 0..3 {
            prop_assert!((g[k].re - xc[k]).abs() < 1e-12);
            prop_assert!((g[k].eps - (xp[k] - xm[k]) / (2.0 * h)).abs() < 1e-6 * (1.0 + g[k].eps.abs()));
        }
    }

    #[test]
    fn rodrigues_round_trip(axis in prop::array::uniform3(-1.0f64..1.0), angle in 0.0f64..std::f64::consts::PI) {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        prop_assume!(n > 1e-3);
        let rv = axis.map(|a| a / n * angle);
        let r = rvec_to_matrix(rv);
        let back = matrix_to_rvec(&r);
        let r2 = rvec_to_matrix(back);
        for i in 0..3 { for j in 0..3 { prop_assert!((r[i][j] - r2[i][j]).abs() < 1e-12); } }
        if angle < std::f64::consts::PI - 1e-6 {
            prop_assert!(dist(rv, back) < 1e-9, "{rv:?} -> {back:?}");
        }
    }
}

#[test]
fn dlt_degenerate_inputs() {
    let cams = ring();
    let c = &cams[0];
    let e = ext_of(c);
    let uv = c.project(e, [0.1, 0.2, 0.3]).unwrap();
    assert!(triangulate_dlt(&[(c, e, uv)]).is_none(), "one view");
    assert!(
        triangulate_dlt(&[(c, e, uv), (c, e, uv)]).is_none(),
        "same view twice: ray, not a point"
    );
    assert!(
        triangulate_dlt(&[(c, e, uv), (&cams[1], ext_of(&cams[1]), [f64::NAN, 1.0])]).is_none()
    );
    let pairs: Vec<_> = cams.iter().map(|c| (c, ext_of(c))).collect();
    assert!(triangulate_pairwise(&pairs, &[None; 6]).is_none());
    assert!(
        triangulate_pairwise(&pairs, &[Some(uv); 5]).is_none(),
        "length mismatch"
    );
    assert!(
        triangulate_pairwise(&pairs[..1], &[Some(uv)]).is_none(),
        "one camera"
    );
}

#[test]
fn pairwise_is_mean_over_pairs() {
    // Noisy observations: TRI must equal the mean of the two-view DLTs of the adjacent pairs.
    let cams = ring();
    let p = [0.2, -0.3, 0.5];
    let obs: Vec<Option<[f64; 2]>> = cams
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let uv = c.project(ext_of(c), p).unwrap();
            (i != 3).then_some([uv[0] + 0.7 * i as f64, uv[1] - 0.4])
        })
        .collect();
    let pairs: Vec<_> = cams.iter().map(|c| (c, ext_of(c))).collect();
    let got = triangulate_pairwise(&pairs, &obs).unwrap();
    let mut sum = [0.0; 3];
    let valid = [(0, 1), (1, 2), (4, 5), (5, 0)];
    for (i, j) in valid {
        let q = triangulate_dlt(&[
            (&cams[i], ext_of(&cams[i]), obs[i].unwrap()),
            (&cams[j], ext_of(&cams[j]), obs[j].unwrap()),
        ])
        .unwrap();
        for k in 0..3 {
            sum[k] += q[k] / valid.len() as f64;
        }
    }
    assert!(dist(got, sum) < 1e-12, "{got:?} vs {sum:?}");
    assert!(
        dist(got, p) > 1e-6 && dist(got, p) < 0.05,
        "noise moved the point {got:?}"
    );
}

/// Pins the sign of the rotating-camera formula (tracker-reference.md §9).
#[test]
fn rotation_sign() {
    let cam = Camera::from_kdrt(
        "rot",
        [2704, 1520],
        FISHEYE_K,
        &FISHEYE_D,
        ry_passive(0.0),
        [0.0; 3],
        ModelHint::Auto,
    )
    .unwrap();
    let e0 = look_at([0.0, 0.0, 0.0], [0.0, 5.0, 0.0]); // optical axis along world +y
    let xw = [0.0, 5.0, 0.0]; // on the optical axis: image at the principal point
    let u0 = cam.project(&e0, xw).unwrap()[0];
    assert!((u0 - cam.intrinsics.cx).abs() < 1e-9);

    // Physical rotation of the camera body by +φ about its own y axis (right-handed, y down): the camera's
    // axes in world coordinates become R0ᵀ·A(φ), A the active rotation, so R = A(φ)ᵀ·R0, t = A(φ)ᵀ·t0.
    // Its optical axis swings towards its own +x, so a fixed point must move towards image −x.
    let phi = 0.1;
    let a_t = ry_passive(phi); // A(φ)ᵀ = passive Ry(φ)
    let mul = |m: &[[f64; 3]; 3], r: &[[f64; 3]; 3]| -> [[f64; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| m[i][k] * r[k][j]).sum()))
    };
    let mv = |m: &[[f64; 3]; 3], v: [f64; 3]| -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|k| m[i][k] * v[k]).sum())
    };
    let physical = |phi: f64, e: &Extrinsics| {
        let m = ry_passive(phi);
        Extrinsics::new(mul(&m, &e.r), mv(&m, e.t))
    };
    let e_phys = physical(phi, &e0);
    assert_eq!(e_phys.r, mul(&a_t, &e0.r));
    let u_phys = cam.project(&e_phys, xw).unwrap()[0];
    assert!(
        u_phys < u0 - 100.0,
        "camera turned by +φ about y: image must move to −x ({u_phys} vs {u0})"
    );

    // The formula R = Ry(θ)ᵀ·R0 with θ > 0 is the physical rotation by −θ: the point moves to +x.
    let theta = 0.1;
    let e_formula = e0.rotated_about_camera_y(theta);
    let u_formula = cam.project(&e_formula, xw).unwrap()[0];
    assert!(
        u_formula > u0 + 100.0,
        "rotated_about_camera_y(+θ) moves the image to +x ({u_formula} vs {u0})"
    );
    let e_minus = physical(-theta, &e0);
    for i in 0..3 {
        for j in 0..3 {
            assert!((e_formula.r[i][j] - e_minus.r[i][j]).abs() < 1e-15);
        }
    }
    // Angle check: the on-axis point is now θ off axis towards +x.
    let xc = e_formula.to_camera(xw);
    assert!((xc[0].atan2(xc[2]) - theta).abs() < 1e-12);
}

#[test]
fn per_frame_pose_lookup_and_validation() {
    let e0 = look_at([1.0, -3.0, 1.0], [0.0, 0.0, 0.5]);
    let frames = vec![10, 11, 13];
    let extrinsics: Vec<_> = [0.0, 0.01, 0.03]
        .iter()
        .map(|&a| e0.rotated_about_camera_y(a))
        .collect();
    let mut cam = Camera::from_kdrt(
        "rig",
        [1920, 1080],
        RADTAN_K,
        &RADTAN_D[..4],
        e0.r,
        e0.t,
        ModelHint::Pinhole,
    )
    .unwrap();
    assert_eq!(
        cam.distortion,
        Distortion::RadTan {
            k1: -0.54,
            k2: 0.39,
            p1: 1.2e-3,
            p2: -8.0e-4,
            k3: 0.0
        }
    );
    assert_eq!(
        cam.extrinsics_at(-7),
        Some(&e0),
        "fixed pose holds at every frame"
    );
    cam.pose = Pose::PerFrame {
        frames: frames.clone(),
        extrinsics: extrinsics.clone(),
    };
    cam.validate().unwrap();
    assert_eq!(cam.extrinsics_at(11), Some(&extrinsics[1]));
    assert_eq!(cam.extrinsics_at(13), Some(&extrinsics[2]));
    assert_eq!(cam.extrinsics_at(12), None);
    assert_eq!(cam.extrinsics_at(9), None);

    cam.pose = Pose::PerFrame {
        frames: vec![10, 13, 11],
        extrinsics: extrinsics.clone(),
    };
    let msg = cam.validate().unwrap_err().to_string();
    assert!(
        msg.contains("rig") && msg.contains("strictly increasing"),
        "{msg}"
    );
    cam.pose = Pose::PerFrame {
        frames: vec![10, 11],
        extrinsics: extrinsics.clone(),
    };
    assert!(matches!(
        cam.validate(),
        Err(CameraError::BadPerFrame { .. })
    ));
    let mut bad = extrinsics;
    bad[2].r[0][0] += 1e-3;
    cam.pose = Pose::PerFrame {
        frames,
        extrinsics: bad,
    };
    let msg = cam.validate().unwrap_err().to_string();
    assert!(
        msg.contains("rig") && msg.contains("frame 13") && msg.contains("orthonormal"),
        "{msg}"
    );
}

#[test]
fn from_kdrt_validation() {
    let r = ry_passive(0.3);
    let t = [0.1, 0.2, 3.0];
    let ok = |k, d: &[f64], hint| Camera::from_kdrt("camX", [100, 100], k, d, r, t, hint);
    assert!(matches!(
        ok(FISHEYE_K, &FISHEYE_D, ModelHint::Auto)
            .unwrap()
            .distortion,
        Distortion::Fisheye(_)
    ));
    assert!(matches!(
        ok(RADTAN_K, &RADTAN_D, ModelHint::Auto).unwrap().distortion,
        Distortion::RadTan { .. }
    ));
    assert_eq!(
        ok(RADTAN_K, &[], ModelHint::Auto).unwrap().distortion,
        Distortion::None
    );
    assert!(matches!(
        ok(RADTAN_K, &RADTAN_D, ModelHint::Fisheye),
        Err(CameraError::BadDistortion { len: 5, .. })
    ));
    assert!(matches!(
        ok(RADTAN_K, &[0.1; 3], ModelHint::Auto),
        Err(CameraError::BadDistortion { len: 3, .. })
    ));
    assert!(matches!(
        ok(RADTAN_K, &[0.1; 8], ModelHint::Pinhole),
        Err(CameraError::BadDistortion { len: 8, .. })
    ));

    let mut k = RADTAN_K;
    k[1][1] = 0.0;
    assert!(matches!(
        ok(k, &RADTAN_D, ModelHint::Auto),
        Err(CameraError::BadFocal { .. })
    ));
    k = RADTAN_K;
    k[0][0] = -5.0;
    assert!(matches!(
        ok(k, &RADTAN_D, ModelHint::Auto),
        Err(CameraError::BadFocal { .. })
    ));
    k = RADTAN_K;
    k[0][2] = f64::NAN;
    assert!(matches!(
        ok(k, &RADTAN_D, ModelHint::Auto),
        Err(CameraError::NonFinite { .. })
    ));
    assert!(matches!(
        ok(RADTAN_K, &[0.1, f64::INFINITY, 0.0, 0.0], ModelHint::Auto),
        Err(CameraError::NonFinite { .. })
    ));
    k = RADTAN_K;
    k[2] = [0.0, 0.0, 2.0];
    assert!(matches!(
        ok(k, &RADTAN_D, ModelHint::Auto),
        Err(CameraError::BadIntrinsicMatrix { .. })
    ));
    k = RADTAN_K;
    k[0][1] = 0.5; // skew is ignored
    assert!(ok(k, &RADTAN_D, ModelHint::Auto).is_ok());

    let mut rs = r;
    rs[1][2] += 1e-4;
    let err = Camera::from_kdrt(
        "cam_left",
        [100, 100],
        RADTAN_K,
        &RADTAN_D,
        rs,
        t,
        ModelHint::Auto,
    )
    .unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(err, CameraError::NotOrthonormal { .. }) && msg.contains("cam_left"),
        "{msg}"
    );
    let mirror = [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    assert!(matches!(
        Camera::from_kdrt(
            "m",
            [100, 100],
            RADTAN_K,
            &RADTAN_D,
            mirror,
            t,
            ModelHint::Auto
        ),
        Err(CameraError::NotOrthonormal { .. })
    ));
    assert!(matches!(
        Camera::from_kdrt("m", [0, 100], RADTAN_K, &RADTAN_D, r, t, ModelHint::Auto),
        Err(CameraError::BadResolution { .. })
    ));
    let mut tn = t;
    tn[2] = f64::NAN;
    assert!(matches!(
        Camera::from_kdrt("m", [10, 100], RADTAN_K, &RADTAN_D, r, tn, ModelHint::Auto),
        Err(CameraError::NonFinite { .. })
    ));
}

#[test]
fn rodrigues_at_pi() {
    for axis in [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.6, 0.0, 0.8],
        [-0.48, 0.6, 0.64],
    ] {
        let rv = axis.map(|a: f64| a * std::f64::consts::PI);
        let back = matrix_to_rvec(&rvec_to_matrix(rv));
        // ±π·axis are the same rotation
        let d = dist(rv, back).min(dist(rv, back.map(|x| -x)));
        assert!(d < 1e-7, "{rv:?} -> {back:?}");
    }
    assert_eq!(matrix_to_rvec(&ry_passive(0.0)), [0.0; 3]);
}

#[test]
fn camera_serde_round_trip() {
    let mut cams = ring();
    let e = *ext_of(&cams[1]);
    cams[1].pose = Pose::PerFrame {
        frames: vec![3, 4],
        extrinsics: vec![e, e.rotated_about_camera_y(0.2)],
    };
    let json = serde_json::to_string(&cams).unwrap();
    let back: Vec<Camera> = serde_json::from_str(&json).unwrap();
    // serde_json's default float parsing may differ in the last bit: compare structure and projections.
    assert_eq!(back.len(), cams.len());
    for (a, b) in cams.iter().zip(&back) {
        assert_eq!((&a.name, a.resolution), (&b.name, b.resolution));
        assert_eq!(
            std::mem::discriminant(&a.distortion),
            std::mem::discriminant(&b.distortion)
        );
        for f in [0, 3, 4] {
            assert_eq!(a.extrinsics_at(f).is_some(), b.extrinsics_at(f).is_some());
            if let (Some(ea), Some(eb)) = (a.extrinsics_at(f), b.extrinsics_at(f)) {
                let (pa, pb) = (
                    a.project(ea, [0.1, 0.2, 0.3]).unwrap(),
                    b.project(eb, [0.1, 0.2, 0.3]).unwrap(),
                );
                assert!((pa[0] - pb[0]).abs() < 1e-9 && (pa[1] - pb[1]).abs() < 1e-9);
            }
        }
    }
    assert!(
        json.contains("\"per_frame\"")
            && json.contains("\"fisheye\"")
            && json.contains("\"rad_tan\""),
        "{json}"
    );
}
