//! Per-marker uncertainty of a solution: the 3×3 covariance of every marker position in every frame.
//!
//! From the solver's Gauss–Newton covariance of each frame's coordinates ([`Problem::covariance_blocks`]:
//! the diagonal blocks of the inverse normal matrix, robust weights as at the solution) mapped through
//! the marker Jacobians, `C = J Σ_q Jᵀ`, as the Laplace approximation of the posterior whose negative
//! log-density is the sum of the terms' negative log-likelihoods:
//!
//! * measurement: residuals weighted by `1/σ_marker`, which is the detector's noise only up to a common
//!   factor `s`, estimated from the residuals themselves (1.4826 × the median absolute whitened
//!   residual, robust to the outliers the loss rejects), times the degrees-of-freedom correction
//!   `√(n/(n − p))` for the unknowns fitted to those residuals; the loss is quadratic near zero with curvature
//!   weight `w₀` (AcinoSet's: ρ ≈ r²/2, `w₀` ≈ ½), so the term enters scaled by `1/(w₀ s²)`;
//! * the motion model, the motion prior and the side-slip term are sums of squared whitened residuals
//!   (twice their negative log-likelihood): as they are;
//! * the pose prior's residuals square to its negative log-likelihood itself: scaled by 2.
//!
//! [`Problem::covariance_blocks`]: acinonyx_solver::Problem::covariance_blocks

use crate::{FteError, FteProblem, Input, Options};
use acinonyx_solver::{CovarianceOptions, LossFunction};

/// Covariances of the markers and how they were scaled.
#[derive(Clone, Debug)]
pub struct MarkerUncertainty {
    /// Per frame, per marker: `[cxx, cxy, cxz, cyy, cyz, czz]` (m²).
    pub covariance: Vec<Vec<[f64; 6]>>,
    /// The measurement noise factor `s` (whitened residuals' robust standard deviation, corrected for
    /// the unknowns fitted to them).
    pub measurement_scale: f64,
}

impl MarkerUncertainty {
    /// `xᵀ C⁻¹ x` for marker `l` of frame `f` (∞ when C is singular).
    pub fn mahalanobis2(&self, f: usize, l: usize, x: [f64; 3]) -> f64 {
        let c = self.covariance[f][l];
        let m = [[c[0], c[1], c[2]], [c[1], c[3], c[4]], [c[2], c[4], c[5]]];
        match inverse3(&m) {
            Some(inv) => (0..3)
                .map(|i| (0..3).map(|j| x[i] * inv[i][j] * x[j]).sum::<f64>())
                .sum(),
            None => f64::INFINITY,
        }
    }

    /// σ (m) along the unit direction `d` for marker `l` of frame `f`: `√(dᵀ C d)`.
    pub fn sigma_along(&self, f: usize, l: usize, d: [f64; 3]) -> f64 {
        let c = self.covariance[f][l];
        let m = [[c[0], c[1], c[2]], [c[1], c[3], c[4]], [c[2], c[4], c[5]]];
        (0..3)
            .map(|i| (0..3).map(|j| d[i] * m[i][j] * d[j]).sum::<f64>())
            .sum::<f64>()
            .max(0.0)
            .sqrt()
    }
}

fn inverse3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    if !(det.is_finite() && det > 0.0) {
        return None;
    }
    let c = |i: usize, j: usize| {
        let r: Vec<usize> = (0..3).filter(|&k| k != i).collect();
        let s: Vec<usize> = (0..3).filter(|&k| k != j).collect();
        let minor = m[r[0]][s[0]] * m[r[1]][s[1]] - m[r[0]][s[1]] * m[r[1]][s[0]];
        if (i + j) % 2 == 0 {
            minor
        } else {
            -minor
        }
    };
    Some(std::array::from_fn(|i| {
        std::array::from_fn(|j| c(j, i) / det)
    }))
}

/// Robust scale of the whitened measurement residuals `w·(π(FK(q)) − uv)` (per pixel coordinate) of the
/// observations that pass the likelihood threshold.
pub fn measurement_scale(input: &Input, q: &[Vec<f64>], threshold: f64) -> Result<f64, FteError> {
    let sk = &input.skeleton;
    let mut r = vec![];
    for (f, qf) in q.iter().enumerate() {
        let pos = sk.markers(qf);
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in input.points[c][f].iter().enumerate() {
                let Some(uv) = Input::usable(pt, threshold) else {
                    continue;
                };
                if let Some(p) = cam.project(&ext[c], pos[l]) {
                    let w = 1.0 / sk.markers[l].sigma_px;
                    r.push((w * (p[0] - uv[0])).abs());
                    r.push((w * (p[1] - uv[1])).abs());
                }
            }
        }
    }
    let m = crate::robust::median(&mut r).ok_or_else(|| {
        FteError::Input("no observation reprojects: cannot estimate the measurement noise".into())
    })?;
    Ok((1.4826 * m).max(1e-6))
}

/// The correction of the residuals' variance for the unknowns fitted to them: residuals at the
/// solution are smaller than the noise by `E[r²] = σ²(1 − p/n)` (p unknowns, n residuals), so the
/// noise variance is the residuals' times `n / (n − p)`. `n` counts the inlying residuals (within 3
/// robust σ: the outliers the loss rejects carry no information), `p` every coordinate of every frame
/// (the motion model and priors tie them together, so this is an upper bound on the effective number;
/// measured on synthetic trials it calibrates the 95 % ellipsoids, BENCHMARKS.md). With one camera,
/// 2 residuals per marker for 20–24 markers against 25–28 coordinates per frame, the factor is ≈ 2.4–2.7;
/// with three cameras ≈ 1.25. Capped at 10 where the residuals barely outnumber the unknowns.
fn residual_dof_factor(input: &Input, q: &[Vec<f64>], threshold: f64, s: f64) -> f64 {
    let sk = &input.skeleton;
    let mut n = 0usize;
    for (f, qf) in q.iter().enumerate() {
        let pos = sk.markers(qf);
        let Ok(ext) = input.extrinsics(f) else {
            continue;
        };
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in input.points[c][f].iter().enumerate() {
                let Some(uv) = Input::usable(pt, threshold) else {
                    continue;
                };
                if let Some(p) = cam.project(&ext[c], pos[l]) {
                    let w = 1.0 / sk.markers[l].sigma_px;
                    for k in 0..2 {
                        n += ((w * (p[k] - uv[k])).abs() <= 3.0 * s) as usize;
                    }
                }
            }
        }
    }
    let p = (q.len() * sk.n_coords()) as f64;
    let n = n as f64;
    if n <= 1.1 * p {
        10.0
    } else {
        (n / (n - p)).min(10.0)
    }
}

/// The per-marker covariances of a solved problem (its parameter blocks hold the solution) built from
/// `input` (the input the problem was built from).
pub fn marker_uncertainty(
    fp: &FteProblem,
    input: &Input,
    options: &Options,
) -> Result<MarkerUncertainty, FteError> {
    let sk = &input.skeleton;
    let q: Vec<Vec<f64>> = fp
        .blocks
        .iter()
        .map(|&b| fp.problem.block(b).to_vec())
        .collect();
    let s = measurement_scale(input, &q, options.likelihood_threshold)?;
    let s = s * residual_dof_factor(input, &q, options.likelihood_threshold, s).sqrt();
    let w0 = options.loss.evaluate(0.25).weight;
    let opts = CovarianceOptions {
        term_scale: vec![
            ("measurement".into(), 1.0 / (w0 * s * s)),
            ("pose_prior".into(), 2.0),
            // The ground floor is an inequality: where it is active it cuts the distribution off
            // below the plane rather than narrowing it, and its σ (0.02 m) would claim a certainty
            // of centimetres about the depth of every frame with a foot at the plane. The covariance
            // is the problem's without it (measured on the synthetic gallops of the synth tests:
            // coverage 0.75 with it, see BENCHMARKS.md).
            ("ground".into(), 0.0),
        ],
        ..Default::default()
    };
    let cov = fp
        .problem
        .covariance_blocks(&fp.blocks, &opts)
        .map_err(|e| FteError::Input(format!("uncertainty: {e}")))?;
    let (nm, nc) = (sk.n_markers(), sk.n_coords());
    let mut pos = vec![[0.0; 3]; nm];
    let mut jac = vec![0.0; 3 * nm * nc];
    let covariance = q
        .iter()
        .zip(&cov)
        .map(|(qf, sq)| {
            sk.markers_with_jacobian(qf, &mut pos, &mut jac);
            (0..nm)
                .map(|l| {
                    // C = J Σ Jᵀ with J the marker's 3 × nc rows.
                    let j = |k: usize| &jac[(3 * l + k) * nc..(3 * l + k + 1) * nc];
                    let js: Vec<Vec<f64>> = (0..3)
                        .map(|k| {
                            (0..nc)
                                .map(|b| (0..nc).map(|a| j(k)[a] * sq[a * nc + b]).sum())
                                .collect()
                        })
                        .collect();
                    let c = |a: usize, b: usize| -> f64 {
                        js[a].iter().zip(j(b)).map(|(x, y)| x * y).sum()
                    };
                    [c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2)]
                })
                .collect()
        })
        .collect();
    Ok(MarkerUncertainty {
        covariance,
        measurement_scale: s,
    })
}
