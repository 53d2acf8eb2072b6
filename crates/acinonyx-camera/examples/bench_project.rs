//! Micro benchmark of the projection hot path (no criterion):
//! `cargo run --release -p acinonyx-camera --example bench_project`.

use acinonyx_camera::{Camera, Extrinsics, ModelHint};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let k = [
        [1239.73, 0.0, 1345.67],
        [0.0, 1238.68, 772.86],
        [0.0, 0.0, 1.0],
    ];
    let ext = Extrinsics::from_rodrigues([0.3, -1.2, 0.4], [-9.0, -0.1, 4.1]);
    let cams = [
        (
            "fisheye",
            Camera::from_kdrt(
                "f",
                [2704, 1520],
                k,
                &[0.037, 0.048, -0.038, 0.011],
                ext.r,
                ext.t,
                ModelHint::Auto,
            ),
        ),
        (
            "radtan",
            Camera::from_kdrt(
                "r",
                [2704, 1520],
                k,
                &[-0.2, 0.05, 1e-3, -8e-4, -0.01],
                ext.r,
                ext.t,
                ModelHint::Auto,
            ),
        ),
    ];
    // points in front of the camera: X_w = Rᵀ(X_c − t) for X_c on a grid
    let pts: Vec<[f64; 3]> = (0..1024)
        .map(|i| {
            let xc = [
                ((i % 32) as f64 - 16.0) * 0.1,
                ((i / 32) as f64 - 16.0) * 0.06,
                5.0 + (i % 7) as f64,
            ];
            let d = [xc[0] - ext.t[0], xc[1] - ext.t[1], xc[2] - ext.t[2]];
            std::array::from_fn(|c| (0..3).map(|r| ext.r[r][c] * d[r]).sum())
        })
        .collect();
    for (label, cam) in &cams {
        let cam = cam.as_ref().unwrap();
        let jac = |p: [f64; 3]| {
            let (uv, j) = cam.project_with_jacobian(black_box(&ext), p).unwrap();
            uv[0] + j[1][2]
        };
        let plain = |p: [f64; 3]| cam.project(black_box(&ext), p).unwrap()[0];
        // twice each, interleaved, to expose warm-up effects
        for _ in 0..2 {
            report(label, "project", &pts, plain);
            report(label, "project_with_jacobian", &pts, jac);
        }
    }
}

#[inline(never)]
fn report(label: &str, what: &str, pts: &[[f64; 3]], f: impl Fn([f64; 3]) -> f64) {
    let reps = 5000;
    // results are stored (as residuals would be), no loop-carried dependency between calls
    let mut out = vec![0.0; pts.len()];
    let (t0, c0) = (Instant::now(), cpu_ns());
    for _ in 0..reps {
        // opaque input slice each repetition (black-boxing each point instead causes store-forwarding
        // stalls in the harness that dominate the measurement)
        for (o, p) in out.iter_mut().zip(black_box(pts)) {
            *o = f(*p);
        }
        black_box(&mut out);
    }
    let acc: f64 = out.iter().sum();
    let n = (reps * pts.len()) as f64;
    let wall = t0.elapsed().as_nanos() as f64 / n;
    let cpu = cpu_ns().map(|c1| format!("{:6.1}", (c1 - c0.unwrap_or(c1)) as f64 / n));
    println!(
        "{label:8} {what:22} {wall:6.1} ns/call wall, {} ns/call on-CPU  (checksum {acc:.3e})",
        cpu.unwrap_or_else(|| "n/a".into())
    );
}

/// Time this thread has spent on a CPU (Linux /proc/thread-self/schedstat), so that a loaded machine
/// does not inflate the figure.
fn cpu_ns() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    s.split_whitespace().next()?.parse().ok()
}
