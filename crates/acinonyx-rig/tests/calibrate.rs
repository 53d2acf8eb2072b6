//! `rig calibrate` recovers a known camera-on-motor mount (tilted axis, lever arm, per-frame encoder
//! errors) from synthetic board corners with 0.5 px noise; bad input is a clear error.

use acinonyx_camera::{Camera, Extrinsics, ModelHint, MotorMount};
use acinonyx_rig::calibrate::{run_calibrate, CalibSettings};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::Path;

const K: [[f64; 3]; 3] = [[960.0, 0.0, 960.0], [0.0, 965.0, 560.0], [0.0, 0.0, 1.0]];
const D: [f64; 4] = [0.1, -0.05, 0.01, 0.0];
const FRAMES: usize = 18;

/// The camera at encoder zero: at (0, 0, 1) looking along world +y, image y down (world −z).
fn zero() -> Extrinsics {
    Extrinsics::new(
        [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]],
        [0.0, 1.0, 0.0],
    )
}

/// Two static 8×5 boards (0.09 m squares) at different depths and tilts.
fn board() -> Vec<(usize, [f64; 3])> {
    let mut v = vec![];
    for (b, (y0, tilt, x0)) in [(1.6, 0.6f64, -0.2), (2.6, -0.4f64, 0.1)]
        .iter()
        .enumerate()
    {
        for i in 0..8 {
            for j in 0..5 {
                let (u, w) = (i as f64 * 0.09 - 0.315, j as f64 * 0.09 - 0.18);
                v.push((
                    100 * b + 8 * j + i,
                    [x0 + u * tilt.cos(), y0 + u * tilt.sin(), 1.0 + w],
                ));
            }
        }
    }
    v
}

fn write(dir: &Path, name: &str, text: &str) {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

fn true_mount() -> MotorMount {
    // α = 3°, γ = −2°; the axis 30 mm right of and 50 mm behind the optical centre.
    let (a, g) = (3f64.to_radians(), -2f64.to_radians());
    let m = MotorMount::from_angles(0.0, a, g, [0.0; 3]);
    let u = [0.03, 0.0, -0.05];
    let c = std::array::from_fn(|i| (0..3).map(|k| m.r_cm[k][i] * u[k]).sum());
    MotorMount { c_cm: c, ..m }
}

/// Writes a calibration folder; returns the true per-frame encoder errors (rad).
fn make(dir: &Path) -> Vec<f64> {
    let e0 = zero();
    let mat = |r: &[[f64; 3]; 3]| format!("{:?}", r.map(|row| row.to_vec()).to_vec());
    write(
        dir,
        "scene.json",
        &format!(
            r#"{{"camera_resolution": [1920, 1080], "cameras": [{{"k": {}, "d": {:?}, "r": {}, "t": {:?}}}]}}"#,
            mat(&K),
            D.to_vec(),
            mat(&e0.r),
            e0.t.to_vec()
        ),
    );
    let corners = board();
    let mut b = String::from("corner,x,y,z\n");
    for (id, p) in &corners {
        b.push_str(&format!("{id},{},{},{}\n", p[0], p[1], p[2]));
    }
    write(dir, "board.csv", &b);
    let cam = Camera::from_kdrt("cam1", [1920, 1080], K, &D, e0.r, e0.t, ModelHint::Auto).unwrap();
    let m = true_mount();
    let mut rng = StdRng::seed_from_u64(11);
    let px = Normal::new(0.0, 0.5).unwrap();
    let enc_err = Normal::new(0.0, 0.3f64.to_radians()).unwrap();
    let mut enc = String::from("frame,angle_rad\n");
    let mut obs = String::from("frame,camera,corner,x,y\n");
    let mut deltas = vec![];
    for f in 0..FRAMES {
        let true_theta = -0.35 + 0.7 * f as f64 / (FRAMES - 1) as f64;
        let delta = enc_err.sample(&mut rng);
        deltas.push(delta);
        // The encoder reads the true angle minus δ: true = encoder + δ.
        enc.push_str(&format!("{f},{}\n", true_theta - delta));
        let e = m.extrinsics(&e0, true_theta);
        for (id, p) in &corners {
            let uv = cam.project(&e, *p).unwrap();
            assert!(uv[0] > 0.0 && uv[0] < 1920.0 && uv[1] > 0.0 && uv[1] < 1080.0);
            obs.push_str(&format!(
                "{f},cam1,{id},{:.4},{:.4}\n",
                uv[0] + px.sample(&mut rng),
                uv[1] + px.sample(&mut rng)
            ));
        }
    }
    write(dir, "encoder/cam1.csv", &enc);
    write(dir, "corners.csv", &obs);
    deltas
}

#[test]
fn recovers_a_known_mount() {
    let d = tempfile::tempdir().unwrap();
    let deltas = make(d.path());
    let out = d.path().join("out/mount.json");
    let res = run_calibrate(d.path(), &out, CalibSettings::default()).unwrap();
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
    for k in 0..3 {
        assert!(r.sd.c_cm_mm[k] > 0.0 && c_err[k].abs() < 5.0 * r.sd.c_cm_mm[k] + 0.01);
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
    let d = tempfile::tempdir().unwrap();
    make(d.path());
    let out = d.path().join("mount.json");
    let p = d.path().join("corners.csv");
    let orig = std::fs::read_to_string(&p).unwrap();
    std::fs::write(&p, format!("{orig}3,cam1,7\n")).unwrap();
    let e = format!(
        "{:#}",
        run_calibrate(d.path(), &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("corners.csv") && e.contains("line"), "{e}");
    std::fs::write(&p, format!("{orig}3,cam2,7,1,1\n")).unwrap();
    let e = format!(
        "{:#}",
        run_calibrate(d.path(), &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("cam2"), "{e}");
    std::fs::write(&p, &orig).unwrap();
    std::fs::remove_file(d.path().join("encoder/cam1.csv")).unwrap();
    let e = format!(
        "{:#}",
        run_calibrate(d.path(), &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("cam1.csv"), "{e}");
    // All encoder angles equal: the motor did not turn.
    let mut enc = String::from("frame,angle_rad\n");
    for f in 0..FRAMES {
        enc.push_str(&format!("{f},0.1\n"));
    }
    write(d.path(), "encoder/cam1.csv", &enc);
    let e = format!(
        "{:#}",
        run_calibrate(d.path(), &out, CalibSettings::default()).unwrap_err()
    );
    assert!(e.contains("spanning 0.00°"), "{e}");
    assert!(!out.exists(), "nothing written on failure");
}
