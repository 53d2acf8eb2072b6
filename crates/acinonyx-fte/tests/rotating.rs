//! A trial with cameras on a motor (docs/rig-format.md): a rotating pair on one pedestal, each camera with
//! its own mount (lever arm and tilt) and per-frame encoder angles in `encoder/<camera>.csv`, and a static
//! camera. The loader must give each frame the chain's extrinsics, and the reconstruction (triangulation,
//! initialisation, FTE) must use them: it recovers the truth, while ignoring the encoder angles or the
//! lever arm costs accuracy.

mod common;

use acinonyx_camera::{Camera, Extrinsics, ModelHint, MotorMount};
use acinonyx_eval::{metrics, Trajectory};
use acinonyx_fte::{reconstruct, Input, Options};
use acinonyx_model::acinoset;
use common::{look_at, trot};
use rand::rngs::StdRng;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::path::{Path, PathBuf};
use std::sync::Arc;

const FPS: f64 = 120.0;
const N: usize = 36;
const K: [[f64; 3]; 3] = [[900.0, 0.0, 960.0], [0.0, 900.0, 540.0], [0.0, 0.0, 1.0]];
const D: [f64; 4] = [0.02, 0.01, -0.004, 0.001];

fn mounts() -> [MotorMount; 2] {
    [
        MotorMount::from_angles(0.03, -0.04, 0.02, [0.25, 0.02, -0.2]),
        MotorMount::from_angles(-0.02, 0.03, -0.01, [-0.25, -0.01, -0.2]),
    ]
}

/// Published encoder angle at frame n: the pedestal pans with the subject.
fn theta(n: usize) -> f64 {
    -0.35 + 0.7 * n as f64 / (N - 1) as f64 + 0.03 * (n as f64 * 0.7).sin()
}

fn zero_poses() -> Vec<Extrinsics> {
    let target = [0.0, 0.0, 0.45];
    [[-0.25, -9.0, 0.9], [0.25, -9.0, 0.9], [7.0, -6.0, 1.2]]
        .iter()
        .map(|&c| {
            let (r, t) = look_at(c, target);
            Extrinsics::new(r, t)
        })
        .collect()
}

fn write(dir: &Path, name: &str, text: &str) {
    let p = dir.join(name);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

fn mat(r: &[[f64; 3]; 3]) -> String {
    format!("{:?}", r.map(|row| row.to_vec()).to_vec())
}

/// Writes the trial; returns its folder and the true marker positions per frame.
fn make_trial(root: &Path) -> (PathBuf, Vec<Vec<[f64; 3]>>) {
    let sk = acinoset();
    let dir = root.join("run");
    let zero = zero_poses();
    let cams: Vec<String> = zero
        .iter()
        .map(|e| {
            format!(
                r#"{{"k": {}, "d": {:?}, "r": {}, "t": {:?}}}"#,
                mat(&K),
                D.to_vec(),
                mat(&e.r),
                e.t.to_vec()
            )
        })
        .collect();
    write(
        &dir,
        "extrinsic_calib/3_cam_scene_sba.json",
        &format!(
            r#"{{"camera_resolution": [1920, 1080], "cameras": [{}]}}"#,
            cams.join(", ")
        ),
    );
    write(&dir, "metadata.json", r#"{"fps": 120.0}"#);
    let m = mounts();
    let mut mount_json = vec![];
    for (i, mount) in m.iter().enumerate() {
        let mut csv = String::from("frame,angle_rad\n");
        for n in 0..N {
            csv.push_str(&format!("{n},{:.15}\n", theta(n)));
        }
        write(&dir, &format!("encoder/cam{}.csv", i + 1), &csv);
        mount_json.push(format!(
            r#""cam{}": {{"r_cm": {}, "c_cm_m": {:?}, "sd": {{}}}}"#,
            i + 1,
            mat(&mount.r_cm),
            mount.c_cm.to_vec()
        ));
    }
    write(
        &dir,
        "encoder/mount.json",
        &format!("{{{}}}", mount_json.join(", ")),
    );
    let duration = N as f64 / FPS;
    let truth: Vec<Vec<[f64; 3]>> = (0..N)
        .map(|n| sk.markers(&trot(&sk, n as f64 / FPS, 7.0, duration)))
        .collect();
    let mut rng = StdRng::seed_from_u64(3);
    let noise = Normal::new(0.0, 0.5).unwrap();
    let names = sk.marker_names();
    for (c, e0) in zero.iter().enumerate() {
        let cam = Camera::from_kdrt("c", [1920, 1080], K, &D, e0.r, e0.t, ModelHint::Auto).unwrap();
        let mut csv = String::from("frame,marker,x,y,likelihood\n");
        for (n, frame) in truth.iter().enumerate() {
            let e = if c < 2 {
                m[c].extrinsics(e0, theta(n))
            } else {
                *e0
            };
            for (j, p) in frame.iter().enumerate() {
                let uv = cam.project(&e, *p).expect("in front of the camera");
                assert!(uv[0] > 0.0 && uv[0] < 1920.0 && uv[1] > 0.0 && uv[1] < 1080.0);
                csv.push_str(&format!(
                    "{n},{},{:.4},{:.4},0.95\n",
                    names[j],
                    uv[0] + noise.sample(&mut rng),
                    uv[1] + noise.sample(&mut rng)
                ));
            }
        }
        write(&dir, &format!("points2d/cam{}.csv", c + 1), &csv);
    }
    (dir, truth)
}

fn load(dir: &Path) -> Result<Input, String> {
    let trial = acinonyx_io::load_trial(dir, &Default::default()).map_err(|e| e.to_string())?;
    let (s, e) = trial.frame_range();
    Input::from_trial(&trial, Arc::new(acinoset()), s, e, FPS).map_err(|e| e.to_string())
}

fn mpe(input: &Input, truth: &[Vec<[f64; 3]>]) -> f64 {
    let sol = reconstruct(input, &Options::default(), |_| {}).unwrap();
    let names: Vec<String> = input
        .skeleton
        .marker_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let r = Trajectory::new(input.frames.clone(), names.clone(), truth.to_vec());
    metrics(
        &r,
        &Trajectory::new(input.frames.clone(), names, sol.positions),
    )
    .unwrap()
    .mpe_mm
    .unwrap()
}

#[test]
fn the_loader_gives_each_frame_the_chains_extrinsics() {
    let d = tempfile::tempdir().unwrap();
    let (dir, _) = make_trial(d.path());
    let input = load(&dir).unwrap();
    let zero = zero_poses();
    let m = mounts();
    for (c, cam) in input.cameras.iter().enumerate() {
        for (n, &f) in input.frames.iter().enumerate() {
            let got = cam.extrinsics_at(f).unwrap();
            let want = if c < 2 {
                m[c].extrinsics(&zero[c], theta(n))
            } else {
                zero[c]
            };
            for i in 0..3 {
                for j in 0..3 {
                    assert!(
                        (got.r[i][j] - want.r[i][j]).abs() < 1e-9,
                        "cam {c} frame {f}"
                    );
                }
                assert!((got.t[i] - want.t[i]).abs() < 1e-9, "cam {c} frame {f}");
            }
        }
    }
    // A rotating camera's centre moves (the lever arm); the static one's does not.
    let c0 = input.cameras[0].extrinsics_at(0).unwrap().centre();
    let c1 = input.cameras[0]
        .extrinsics_at(N as i64 - 1)
        .unwrap()
        .centre();
    let moved = (0..3).map(|k| (c0[k] - c1[k]).powi(2)).sum::<f64>().sqrt();
    assert!(moved > 0.05, "centre moved {moved} m");
}

#[test]
fn reconstruction_uses_each_frames_extrinsics() {
    let d = tempfile::tempdir().unwrap();
    let (dir, truth) = make_trial(d.path());
    let with = mpe(&load(&dir).unwrap(), &truth);
    // The published no-lever-arm model (no mount.json) on the same angles.
    std::fs::rename(dir.join("encoder/mount.json"), d.path().join("mount.json")).unwrap();
    let no_lever = mpe(&load(&dir).unwrap(), &truth);
    // No encoder angles at all: the rotating cameras are taken as static at encoder zero.
    std::fs::rename(dir.join("encoder"), d.path().join("encoder")).unwrap();
    let static_ = mpe(&load(&dir).unwrap(), &truth);
    eprintln!(
        "MPE (absolute positions): chain {with:.1} mm, without the lever arm {no_lever:.1} mm, without the angles {static_:.1} mm"
    );
    assert!(with < 10.0, "MPE {with} mm");
    assert!(no_lever > 1.5 * with, "{no_lever} vs {with}");
    assert!(static_ > 3.0 * with, "{static_} vs {with}");
}

#[test]
fn a_frame_with_points_needs_an_angle() {
    let d = tempfile::tempdir().unwrap();
    let (dir, _) = make_trial(d.path());
    let p = dir.join("encoder/cam2.csv");
    let text = std::fs::read_to_string(&p).unwrap();
    let kept: Vec<&str> = text.lines().filter(|l| !l.starts_with("7,")).collect();
    std::fs::write(&p, kept.join("\n")).unwrap();
    let e = load(&dir).err().expect("an error");
    assert!(e.contains("cam2.csv") && e.contains("frame 7"), "{e}");
    // A mount for a camera without angles, and angles for no camera, are errors naming the file.
    std::fs::remove_file(&p).unwrap();
    let e = load(&dir).err().expect("an error");
    assert!(e.contains("mount.json") && e.contains("cam2"), "{e}");
    std::fs::write(dir.join("encoder/cam9.csv"), "frame,angle_rad\n0,0\n").unwrap();
    let e = load(&dir).err().expect("an error");
    assert!(e.contains("cam9"), "{e}");
}

/// `--refine-encoder`: the logged angles carry a sync error (each frame's stamp off by N(0, 3 ms), so the
/// angle is off by θ̇ × that); with the angles as parameter blocks, the refined angles are closer to the
/// truth and the markers' MPE is lower than with the logged angles held fixed.
#[test]
fn refining_the_encoder_angles_undoes_a_sync_error() {
    use acinonyx_fte::encoder::{reconstruct_refining_encoders, EncoderRefinement};
    let d = tempfile::tempdir().unwrap();
    let (dir, truth) = make_trial(d.path());
    let mut rng = StdRng::seed_from_u64(5);
    let sync = Normal::new(0.0, 3e-3).unwrap();
    let h = 1e-6;
    let mut logged = vec![vec![0.0; N]; 2];
    for (c, l) in logged.iter_mut().enumerate() {
        let mut csv = String::from("frame,angle_rad\n");
        for (n, ln) in l.iter_mut().enumerate() {
            // θ̇ (rad per frame) × the stamp's error (frames).
            let rate = (theta_at(n as f64 + h) - theta_at(n as f64 - h)) / (2.0 * h);
            *ln = theta(n) + rate * sync.sample(&mut rng) * FPS;
            csv.push_str(&format!("{n},{:.15}\n", *ln));
        }
        write(&dir, &format!("encoder/cam{}.csv", c + 1), &csv);
    }
    let input = load(&dir).unwrap();
    let fixed = mpe(&input, &truth);
    let refine = EncoderRefinement {
        sd_rad: 5e-3,
        accel_sd: 300.0,
    };
    let (sol, angles) =
        reconstruct_refining_encoders(&input, &Options::default(), &refine).unwrap();
    assert!(angles[2].is_none(), "the static camera has no angles");
    let rms =
        |a: &[f64]| ((0..N).map(|n| (a[n] - theta(n)).powi(2)).sum::<f64>() / N as f64).sqrt();
    let names: Vec<String> = input
        .skeleton
        .marker_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let refined_mpe = metrics(
        &Trajectory::new(input.frames.clone(), names.clone(), truth.to_vec()),
        &Trajectory::new(input.frames.clone(), names, sol.positions),
    )
    .unwrap()
    .mpe_mm
    .unwrap();
    for c in 0..2 {
        let (before, after) = (rms(&logged[c]), rms(angles[c].as_ref().unwrap()));
        eprintln!(
            "cam{}: angle error RMS {:.2} → {:.2} mrad",
            c + 1,
            before * 1e3,
            after * 1e3
        );
        assert!(after < 0.7 * before, "cam{}: {after} vs {before}", c + 1);
    }
    eprintln!("MPE: logged angles {fixed:.1} mm, refined {refined_mpe:.1} mm");
    assert!(refined_mpe < fixed, "{refined_mpe} vs {fixed}");
}

fn theta_at(n: f64) -> f64 {
    -0.35 + 0.7 * n / (N - 1) as f64 + 0.03 * (n * 0.7).sin()
}
