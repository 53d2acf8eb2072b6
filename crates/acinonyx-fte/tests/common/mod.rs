//! Synthetic trials with known truth, shared by the synthetic-trial tests and the scaling benchmark
//! (the benchmark includes this file with `#[path]`).
//!
//! The AcinoSet skeleton trots in a straight line along [`HEADING`] through the middle of a ring of
//! fisheye cameras; a DeepLabCut-like detector adds 2 px noise, 10 % dropouts, 2 % confident outliers
//! (random pixel, likelihood 0.9) and 2 % low-confidence junk (random pixel, likelihood 0.3).
#![allow(dead_code)]

use acinonyx_camera::{Camera, ModelHint};
use acinonyx_fte::Input;
use acinonyx_io::Point2;
use acinonyx_model::{acinoset, Skeleton};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal};
use std::f64::consts::PI;
use std::sync::Arc;

/// Frame rate of the synthetic trials (Hz).
pub const FPS: f64 = 120.0;
/// Video frame number of the first frame.
pub const FIRST_FRAME: i64 = 500;
/// Direction of travel in the ground plane (rad from +x).
pub const HEADING: f64 = 0.5;

/// Settings of a synthetic trial.
#[derive(Clone, Copy, Debug)]
pub struct Synth {
    /// Number of frames.
    pub frames: usize,
    /// Number of cameras on the ring.
    pub cameras: usize,
    /// Running speed (m/s); the path is centred on the ring.
    pub speed: f64,
    /// Detector noise σ (px).
    pub noise_px: f64,
    /// Seed of the detector's errors.
    pub seed: u64,
}

impl Default for Synth {
    fn default() -> Self {
        Synth {
            frames: 30,
            cameras: 4,
            speed: 7.0,
            noise_px: 2.0,
            seed: 1,
        }
    }
}

/// Root position, heading and joint angles at time t (s) for a path of duration `duration`: the root
/// bobs and weaves, every other joint angle swings at a 2.2 Hz stride with its own phase and an amplitude
/// of 40 % of its smaller limit (at most 0.7 rad).
pub fn trot(sk: &Skeleton, t: f64, speed: f64, duration: f64) -> Vec<f64> {
    let (lo, hi) = sk.bounds();
    let w = 2.0 * PI * 2.2 * t;
    let root: Vec<usize> = sk.root_position().iter().map(|r| r.index).collect();
    let yaw = sk.coord_index("psi_0").expect("acinoset has psi_0");
    let s = speed * (t - 0.5 * duration);
    let weave = 0.1 * (0.5 * w).sin();
    (0..sk.n_coords())
        .map(|i| match root.iter().position(|&r| r == i) {
            Some(0) => s * HEADING.cos() - weave * HEADING.sin(),
            Some(1) => s * HEADING.sin() + weave * HEADING.cos(),
            Some(_) => 0.52 + 0.03 * w.sin(),
            None if i == yaw => HEADING + 0.05 * (0.5 * w).cos(),
            None => {
                let amp = (0.4 * lo[i].abs().min(hi[i].abs())).min(0.7);
                amp * (w + 1.3 * i as f64).sin()
            }
        })
        .collect()
}

/// World→camera rotation and translation of a camera at `c` looking at `target` (x right, y down).
pub fn look_at(c: [f64; 3], target: [f64; 3]) -> ([[f64; 3]; 3], [f64; 3]) {
    let unit = |a: [f64; 3]| {
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        [a[0] / n, a[1] / n, a[2] / n]
    };
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let f = unit([target[0] - c[0], target[1] - c[1], target[2] - c[2]]);
    let right = unit(cross(f, [0.0, 0.0, 1.0]));
    let r = [right, cross(f, right), f];
    (
        r,
        [0, 1, 2].map(|i| -(r[i][0] * c[0] + r[i][1] * c[1] + r[i][2] * c[2])),
    )
}

/// The trial's input (detections with the detector's errors) and the true marker positions per frame.
pub fn trial(s: Synth) -> (Input, Vec<Vec<[f64; 3]>>) {
    let sk = Arc::new(acinoset());
    let (w, h) = (1920u32, 1080u32);
    let duration = s.frames as f64 / FPS;
    let radius = 8.5f64.max(0.5 * s.speed * duration + 7.0);
    let cams: Vec<Camera> = (0..s.cameras)
        .map(|i| {
            let a = 2.0 * PI * i as f64 / s.cameras as f64 + 0.25;
            let (r, t) = look_at([radius * a.cos(), radius * a.sin(), 1.3], [0.0, 0.0, 0.45]);
            let f = 880.0 + 25.0 * i as f64;
            let k = [[f, 0.0, 960.0], [0.0, f, 540.0], [0.0, 0.0, 1.0]];
            Camera::from_kdrt(
                format!("cam{}", i + 1),
                [w, h],
                k,
                &[0.02, 0.01, -0.004, 0.001],
                r,
                t,
                ModelHint::Fisheye,
            )
            .unwrap()
        })
        .collect();
    let truth: Vec<Vec<[f64; 3]>> = (0..s.frames)
        .map(|n| sk.markers(&trot(&sk, n as f64 / FPS, s.speed, duration)))
        .collect();
    let mut rng = StdRng::seed_from_u64(s.seed);
    let noise = Normal::new(0.0, s.noise_px).unwrap();
    let mut detect = |cam: &Camera, p: [f64; 3]| -> Option<Point2> {
        let uv = cam.project(cam.extrinsics_at(0).unwrap(), p)?;
        if uv[0] < 0.0 || uv[1] < 0.0 || uv[0] >= w as f64 || uv[1] >= h as f64 {
            return None;
        }
        let u: f64 = rng.random();
        let (x, y, lk) = if u < 0.10 {
            return None;
        } else if u < 0.14 {
            let lk = if u < 0.12 { 0.9 } else { 0.3 };
            (
                rng.random::<f64>() * w as f64,
                rng.random::<f64>() * h as f64,
                lk,
            )
        } else {
            (
                uv[0] + noise.sample(&mut rng),
                uv[1] + noise.sample(&mut rng),
                0.6 + 0.4 * rng.random::<f64>(),
            )
        };
        Some(Point2 {
            x,
            y,
            likelihood: Some(lk),
        })
    };
    let points = cams
        .iter()
        .map(|cam| {
            truth
                .iter()
                .map(|frame| frame.iter().map(|p| detect(cam, *p)).collect())
                .collect()
        })
        .collect();
    let frames = (0..s.frames as i64).map(|n| FIRST_FRAME + n).collect();
    (
        Input {
            skeleton: sk,
            cameras: Arc::new(cams),
            frames,
            fps: FPS,
            points,
            ground_z: 0.0,
            turning: vec![],
        },
        truth,
    )
}
