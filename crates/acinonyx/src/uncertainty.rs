//! Marker uncertainty for every method: the FTE's comes from its normal matrix
//! ([`acinonyx_fte::marker_uncertainty`]); the triangulation baseline's from each point's own
//! least-squares problem, and the summary's σ along each camera's line of sight.

use acinonyx_fte::Input;
use anyhow::Result;
use serde_json::{json, Value};

type Covariances = Vec<Vec<Option<[f64; 6]>>>;

/// First-order covariance of each point of the triangulation baseline, which is the mean of the
/// two-view triangulations of the camera pairs (c, c+1 mod C) that saw it: each pair's point moves with
/// its pixels as `δX_p = A_p⁻¹ Σ_{c∈p} J_cᵀ δu_c` (`J_c = ∂π_c/∂X`, `A_p = Σ_{c∈p} J_cᵀ J_c`), so the
/// mean's sensitivity to camera c's pixel is `G_c = (1/P) Σ_{p∋c} A_p⁻¹ J_cᵀ` and `Σ = s² Σ_c G_c G_cᵀ`,
/// with `s` the robust scale (px) of the reprojection residuals of all triangulated points (1.4826 ×
/// their median absolute value per pixel coordinate). Returns the covariances and `s`.
pub fn triangulation(
    input: &Input,
    points: &[Vec<Option<[f64; 3]>>],
    threshold: f64,
) -> Result<(Covariances, f64)> {
    let nc = input.cameras.len();
    let mut residuals = vec![];
    // Per point: the sum Σ_c G_c G_cᵀ (before s²), when at least one pair saw it.
    let mut unscaled: Vec<Vec<Option<[[f64; 3]; 3]>>> = vec![];
    for (f, row) in points.iter().enumerate() {
        let ext: Vec<_> = input
            .cameras
            .iter()
            .map(|c| c.extrinsics_at(input.frames[f]).copied())
            .collect();
        let mut out = vec![];
        for (l, x) in row.iter().enumerate() {
            let Some(x) = x else {
                out.push(None);
                continue;
            };
            // Each camera's Jacobian at the point, where it has a usable observation.
            let jac: Vec<Option<[[f64; 3]; 2]>> = (0..nc)
                .map(|c| {
                    let e = ext[c]?;
                    let uv = Input::usable(&input.points[c][f][l], threshold)?;
                    let (p, j) = input.cameras[c].project_with_jacobian(&e, *x)?;
                    residuals.push((p[0] - uv[0]).abs());
                    residuals.push((p[1] - uv[1]).abs());
                    Some(j)
                })
                .collect();
            let pairs: Vec<(usize, usize)> = (0..nc)
                .map(|i| (i, (i + 1) % nc))
                .filter(|&(i, j)| nc >= 2 && jac[i].is_some() && jac[j].is_some())
                .collect();
            let ata = |j: &[[f64; 3]; 2]| -> [[f64; 3]; 3] {
                std::array::from_fn(|r| {
                    std::array::from_fn(|s| j[0][r] * j[0][s] + j[1][r] * j[1][s])
                })
            };
            let inv: Vec<Option<[[f64; 3]; 3]>> = pairs
                .iter()
                .map(|&(i, j)| {
                    let (a, b) = (ata(&jac[i]?), ata(&jac[j]?));
                    inverse3(&std::array::from_fn(|r| {
                        std::array::from_fn(|s| a[r][s] + b[r][s])
                    }))
                })
                .collect();
            if pairs.is_empty() || inv.iter().any(Option::is_none) {
                out.push(None);
                continue;
            }
            let np = pairs.len() as f64;
            let mut sum = [[0.0; 3]; 3];
            for (c, jc) in jac.iter().enumerate() {
                let Some(jc) = jc else { continue };
                // G_c (3 × 2) = (1/P) Σ_{p∋c} A_p⁻¹ J_cᵀ.
                let mut g = [[0.0; 2]; 3];
                for (p, &(i, j)) in pairs.iter().enumerate() {
                    let k = (i == c) as usize + (j == c) as usize;
                    if k == 0 {
                        continue;
                    }
                    let a = inv[p].expect("checked");
                    for r in 0..3 {
                        for t in 0..2 {
                            g[r][t] +=
                                k as f64 * (0..3).map(|s| a[r][s] * jc[t][s]).sum::<f64>() / np;
                        }
                    }
                }
                for r in 0..3 {
                    for s in 0..3 {
                        sum[r][s] += g[r][0] * g[s][0] + g[r][1] * g[s][1];
                    }
                }
            }
            out.push(Some(sum));
        }
        unscaled.push(out);
    }
    residuals.sort_by(f64::total_cmp);
    let scale = if residuals.is_empty() {
        1.0
    } else {
        1.4826 * residuals[residuals.len() / 2]
    }
    .max(1e-6);
    let s2 = scale * scale;
    let cov = unscaled
        .iter()
        .map(|row| {
            row.iter()
                .map(|m| {
                    m.map(|m| {
                        [
                            s2 * m[0][0],
                            s2 * m[0][1],
                            s2 * m[0][2],
                            s2 * m[1][1],
                            s2 * m[1][2],
                            s2 * m[2][2],
                        ]
                    })
                })
                .collect()
        })
        .collect();
    Ok((cov, scale))
}

fn inverse3(m: &[[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let trace = m[0][0] + m[1][1] + m[2][2];
    if !(det.is_finite() && det > 1e-12 * trace.powi(3)) {
        return None;
    }
    Some([
        [
            (m[1][1] * m[2][2] - m[1][2] * m[2][1]) / det,
            (m[0][2] * m[2][1] - m[0][1] * m[2][2]) / det,
            (m[0][1] * m[1][2] - m[0][2] * m[1][1]) / det,
        ],
        [
            (m[1][2] * m[2][0] - m[1][0] * m[2][2]) / det,
            (m[0][0] * m[2][2] - m[0][2] * m[2][0]) / det,
            (m[0][2] * m[1][0] - m[0][0] * m[1][2]) / det,
        ],
        [
            (m[1][0] * m[2][1] - m[1][1] * m[2][0]) / det,
            (m[0][1] * m[2][0] - m[0][0] * m[2][1]) / det,
            (m[0][0] * m[1][1] - m[0][1] * m[1][0]) / det,
        ],
    ])
}

/// `summary.json`'s uncertainty section: per camera, the median σ (m) along its line of sight to each
/// estimated marker, and the median of each covariance's largest σ.
pub fn summary(
    input: &Input,
    positions: &[Vec<Option<[f64; 3]>>],
    cov: &[Vec<Option<[f64; 6]>>],
) -> Result<Value> {
    let median = |mut v: Vec<f64>| -> Value {
        if v.is_empty() {
            return json!(null);
        }
        v.sort_by(f64::total_cmp);
        json!(v[v.len() / 2])
    };
    let mut per_cam = serde_json::Map::new();
    for cam in input.cameras.iter() {
        let mut v = vec![];
        for (f, (prow, crow)) in positions.iter().zip(cov).enumerate() {
            let Some(e) = cam.extrinsics_at(input.frames[f]) else {
                continue;
            };
            let centre = e.centre();
            for (p, c) in prow.iter().zip(crow) {
                let (Some(p), Some(c)) = (p, c) else { continue };
                let d = [p[0] - centre[0], p[1] - centre[1], p[2] - centre[2]];
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if n > 0.0 {
                    v.push(sigma_along(c, [d[0] / n, d[1] / n, d[2] / n]));
                }
            }
        }
        per_cam.insert(cam.name.clone(), median(v));
    }
    let largest: Vec<f64> = cov.iter().flatten().flatten().map(largest_sigma).collect();
    Ok(json!({
        "median_sigma_line_of_sight_m": per_cam,
        "median_sigma_largest_m": median(largest),
        "file": "uncertainty.csv",
        "note": "Gauss–Newton covariance at the solution (robust weights as there; the measurement noise scaled by its robust estimate); 95 % ellipsoid: Mahalanobis² ≤ 7.81",
    }))
}

/// σ along the unit direction `d`: √(dᵀ C d).
pub fn sigma_along(c: &[f64; 6], d: [f64; 3]) -> f64 {
    let m = [[c[0], c[1], c[2]], [c[1], c[3], c[4]], [c[2], c[4], c[5]]];
    (0..3)
        .map(|i| (0..3).map(|j| d[i] * m[i][j] * d[j]).sum::<f64>())
        .sum::<f64>()
        .max(0.0)
        .sqrt()
}

/// The largest σ of a covariance (√ of its largest eigenvalue, by power iteration on the 3×3).
fn largest_sigma(c: &[f64; 6]) -> f64 {
    let m = [[c[0], c[1], c[2]], [c[1], c[3], c[4]], [c[2], c[4], c[5]]];
    let mut v = [1.0, 0.7, 0.4];
    let mut lambda = 0.0;
    for _ in 0..50 {
        let w: [f64; 3] = std::array::from_fn(|i| (0..3).map(|j| m[i][j] * v[j]).sum());
        let n = (w[0] * w[0] + w[1] * w[1] + w[2] * w[2]).sqrt();
        if n == 0.0 || !n.is_finite() {
            return 0.0;
        }
        lambda = n;
        v = w.map(|x| x / n);
    }
    lambda.sqrt()
}
