//! Times `markers` (positions only) and `markers_with_jacobian` (analytic) against the all-dual-number
//! reference path for cheetah-24,
//! and `markers_subset_with_jacobian` for the trunk triple (neck_base, tail_base, spine) the side-slip
//! residual needs.
//!
//! `cargo run --release -p acinonyx-model --example bench_jacobian [n_poses] [positions|ad|analytic|trunk]`

use acinonyx_model::builtin;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20000);
    let sk = builtin("cheetah-24", Some("jules")).expect("built-in skeleton");
    let (l, p) = (sk.n_markers(), sk.n_coords());
    let (lo, hi) = sk.bounds();
    let mut s = 0x2545_f491_4f6c_dd1du64;
    let poses: Vec<Vec<f64>> = (0..n)
        .map(|_| {
            (0..p)
                .map(|i| {
                    s = s
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    let u = (s >> 11) as f64 / (1u64 << 53) as f64;
                    let (a, b) = (lo[i].max(-1.0), hi[i].min(1.0));
                    a + (b - a) * u
                })
                .collect()
        })
        .collect();
    let trunk: Vec<usize> = ["neck_base", "tail_base", "spine"]
        .iter()
        .map(|m| sk.marker_index(m).expect("trunk marker"))
        .collect();
    type Path<'a> = Box<dyn Fn(&[f64], &mut [[f64; 3]], &mut [f64]) + 'a>;
    let paths: [(&str, usize, Path); 4] = [
        (
            "positions only",
            l,
            Box::new(|q, x, _| x.copy_from_slice(&sk.markers(q))),
        ),
        (
            "dual-number ad (old)",
            l,
            Box::new(|q, x, j| sk.markers_with_jacobian_ad(q, x, j)),
        ),
        (
            "analytic (new)",
            l,
            Box::new(|q, x, j| sk.markers_with_jacobian(q, x, j)),
        ),
        (
            "trunk subset (3 markers)",
            trunk.len(),
            Box::new(|q, x, j| sk.markers_subset_with_jacobian(q, &trunk, x, j)),
        ),
    ];
    let only = std::env::args().nth(2);
    for (name, m, f) in &paths {
        if only.as_deref().is_some_and(|o| !name.contains(o)) {
            continue;
        }
        let mut pos = vec![[0.0; 3]; *m];
        let mut jac = vec![0.0; 3 * m * p];
        let mut check = 0.0;
        let t = Instant::now();
        for q in &poses {
            f(q, &mut pos, &mut jac);
            check += jac[7] + pos[m - 1][1];
        }
        let dt = t.elapsed().as_secs_f64();
        println!(
            "{name:>24}: {n} poses in {:.3} s = {:.2} µs/call (checksum {check:.6})",
            dt,
            dt / n as f64 * 1e6
        );
    }
}
