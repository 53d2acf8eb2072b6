//! A trajectory measured against the 2-D data: reprojection errors and their statistics, AcinoSet's
//! objective, and the removal of gross outliers.

use crate::problem;
use crate::robust::median;
use crate::{FteError, Input};
use acinonyx_solver::RedescendingLoss;

/// Reprojection errors (px) of the used observations: (camera, marker, error).
pub fn reprojection_errors(
    input: &Input,
    positions: &[Vec<[f64; 3]>],
    threshold: f64,
) -> Result<Vec<(usize, usize, f64)>, FteError> {
    let mut out = vec![];
    for (f, pos) in positions.iter().enumerate() {
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in input.points[c][f].iter().enumerate() {
                if let Some(uv) = Input::usable(pt, threshold) {
                    if let Some(p) = cam.project(&ext[c], pos[l]) {
                        out.push((
                            c,
                            l,
                            ((p[0] - uv[0]).powi(2) + (p[1] - uv[1]).powi(2)).sqrt(),
                        ));
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Median, mean and 90th percentile.
pub fn stats(v: &[f64]) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    let med = median(&mut s.clone()).unwrap();
    let p90 = s[((0.9 * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)];
    Some((med, mean, p90))
}

/// AcinoSet's own objective (fte-reference.md §4.3) evaluated on a trajectory: Σ_n Σ_p (Δ³x·fps²/σ_p)²
/// (dx, ddx by backward differences; the free first-frame velocity and acceleration set so the first two
/// model slacks vanish, as at AcinoSet's optimum) + Σ ρ(w·(π(FK) − meas)) over every present 2-D point,
/// where w = 1/σ if its likelihood passes the threshold and 0 (cost ρ(0)) otherwise. Returns
/// (model term, measurement term).
pub fn acinoset_objective(
    input: &Input,
    q: &[Vec<f64>],
    threshold: f64,
    loss: &RedescendingLoss,
) -> Result<(f64, f64), FteError> {
    let sk = &input.skeleton;
    let (rows, sig) = sk.model_map().map_err(|e| FteError::Input(e.to_string()))?;
    let fps2 = input.fps * input.fps;
    let mut model = 0.0;
    for n in 3..q.len() {
        for (row, s) in rows.iter().zip(&sig) {
            let x = |k: usize| row.iter().zip(&q[n - k]).map(|(a, b)| a * b).sum::<f64>();
            let d = x(0) - 3.0 * x(1) + 3.0 * x(2) - x(3);
            model += (d * fps2 / s).powi(2);
        }
    }
    let mut meas = 0.0;
    for (f, qf) in q.iter().enumerate() {
        let pos: Vec<[f64; 3]> = sk.markers(qf);
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in input.points[c][f].iter().enumerate() {
                let Some(pt) = pt else { continue };
                match Input::usable(&Some(*pt), threshold) {
                    Some(uv) => {
                        let w = 1.0 / sk.markers[l].sigma_px;
                        let (a, b) = match cam.project(&ext[c], pos[l]) {
                            Some(p) => ((p[0] - uv[0]) * w, (p[1] - uv[1]) * w),
                            None => (
                                problem::BEHIND_CAMERA_RESIDUAL,
                                problem::BEHIND_CAMERA_RESIDUAL,
                            ),
                        };
                        meas += loss.rho_e(a.abs()).0 + loss.rho_e(b.abs()).0;
                    }
                    None => meas += 2.0 * loss.rho_zero(),
                }
            }
        }
    }
    Ok((model, meas))
}

/// Robust re-selection for points of unknown confidence (no likelihood): after a first solve, points
/// whose reprojection error exceeds `max_px` are removed and the problem can be solved again from the
/// first solution. Points that carry a likelihood are left to the threshold. Returns the new input and
/// the number of points removed.
pub fn without_gross_outliers(
    input: &Input,
    positions: &[Vec<[f64; 3]>],
    max_px: f64,
) -> Result<(Input, usize), FteError> {
    let mut out = input.clone();
    let mut removed = 0;
    for f in 0..input.n_frames() {
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in out.points[c][f].iter_mut().enumerate() {
                let Some(p) = pt else { continue };
                if p.likelihood.is_some() {
                    continue;
                }
                let far = match cam.project(&ext[c], positions[f][l]) {
                    Some(uv) => ((uv[0] - p.x).powi(2) + (uv[1] - p.y).powi(2)).sqrt() > max_px,
                    None => true,
                };
                if far {
                    *pt = None;
                    removed += 1;
                }
            }
        }
    }
    Ok((out, removed))
}
