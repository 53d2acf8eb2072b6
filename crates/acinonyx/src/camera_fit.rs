//! A pinhole camera with OpenCV's (k1, k2, p1, p2) fitted to world–pixel pairs: the DLT
//! ([`acinonyx_camera::dlt_resection`]) gives K (skew dropped), R and t without distortion, then one bounded
//! Levenberg–Marquardt solve on `acinonyx-solver` refines all of them together. Parameter blocks: the
//! intrinsics (fx, fy, cx, cy, k1, k2, p1, p2; focal lengths within a factor 10 of the DLT's, |k| ≤ 1,
//! |p| ≤ 0.1), a rotation increment w (R = exp([w]×)·R_DLT, so the block starts at 0 away from any
//! singularity of the rotation vector) and t; one residual block per pair (its two pixel residuals) under
//! a Cauchy loss of scale 1 px, so a few wrong pairs cannot pull the camera. Jacobians by dual numbers.

use acinonyx_camera::rodrigues::{matrix_to_rvec, rvec_to_matrix, rvec_to_matrix_generic};
use acinonyx_camera::Mat3;
use acinonyx_solver::{CauchyLoss, CostFunction, Problem, SolverOptions};
use anyhow::{bail, Result};
use num_dual::{DualNum, DualSVec64};
use std::sync::Arc;

/// A fitted camera and how well it fits.
#[derive(Clone, Debug, PartialEq)]
pub struct FittedCamera {
    /// Intrinsic matrix (no skew).
    pub k: Mat3,
    /// k1, k2, p1, p2.
    pub d: [f64; 4],
    /// World → camera rotation.
    pub r: Mat3,
    /// World → camera translation.
    pub t: [f64; 3],
    /// Pairs used.
    pub n_points: usize,
    /// RMS over the pairs of the pixel distance of the DLT camera (no distortion), px.
    pub dlt_rms_px: f64,
    /// RMS over the pairs of the fitted camera's pixel distance, px.
    pub rms_px: f64,
    /// Largest pixel distance of the fitted camera, px.
    pub max_px: f64,
    /// Iterations of the LM solve.
    pub iterations: usize,
}

/// Pixel of camera-frame point `xc` through intrinsics `p` = (fx, fy, cx, cy, k1, k2, p1, p2).
fn pixel<T: DualNum<Primitive = f64> + Copy>(p: &[T; 8], xc: [T; 3]) -> [T; 2] {
    let (a, b) = (xc[0] / xc[2], xc[1] / xc[2]);
    let r2 = a * a + b * b;
    let radial = T::one() + p[4] * r2 + p[5] * r2 * r2;
    let two = T::from(2.0);
    let xd = a * radial + two * p[6] * a * b + p[7] * (r2 + two * a * a);
    let yd = b * radial + p[6] * (r2 + two * b * b) + two * p[7] * a * b;
    [p[0] * xd + p[2], p[1] * yd + p[3]]
}

/// Camera-frame point of `y` = R_DLT·X under the increment `w` and translation `t`.
fn camera_point<T: DualNum<Primitive = f64> + Copy>(w: [T; 3], t: [T; 3], y: [f64; 3]) -> [T; 3] {
    let r = rvec_to_matrix_generic(w);
    std::array::from_fn(|i| r[i][0] * y[0] + r[i][1] * y[1] + r[i][2] * y[2] + t[i])
}

struct PairCost {
    /// R_DLT · X.
    y: [f64; 3],
    uv: [f64; 2],
}

type D14 = DualSVec64<14>;

impl CostFunction for PairCost {
    fn num_residuals(&self) -> usize {
        2
    }
    fn evaluate(
        &self,
        params: &[&[f64]],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<f64>]>,
    ) -> bool {
        let (pi, pw, pt) = (params[0], params[1], params[2]);
        match jacobians {
            None => {
                let p: [f64; 8] = std::array::from_fn(|i| pi[i]);
                let xc = camera_point([pw[0], pw[1], pw[2]], [pt[0], pt[1], pt[2]], self.y);
                if xc[2].is_nan() || xc[2] <= 1e-9 {
                    return false;
                }
                let uv = pixel(&p, xc);
                for k in 0..2 {
                    residuals[k] = uv[k] - self.uv[k];
                }
            }
            Some(jac) => {
                let var = |x: f64, i: usize| D14::from_re(x).derivative(i);
                let p: [D14; 8] = std::array::from_fn(|i| var(pi[i], i));
                let w: [D14; 3] = std::array::from_fn(|i| var(pw[i], 8 + i));
                let t: [D14; 3] = std::array::from_fn(|i| var(pt[i], 11 + i));
                let xc = camera_point(w, t, self.y);
                if xc[2].re.is_nan() || xc[2].re <= 1e-9 {
                    return false;
                }
                let uv = pixel(&p, xc);
                for k in 0..2 {
                    residuals[k] = uv[k].re - self.uv[k];
                    let e = |j: usize| uv[k].eps.0.as_ref().map_or(0.0, |e| e[j]);
                    for j in 0..8 {
                        jac[0][k * 8 + j] = e(j);
                    }
                    for j in 0..3 {
                        jac[1][k * 3 + j] = e(8 + j);
                        jac[2][k * 3 + j] = e(11 + j);
                    }
                }
            }
        }
        residuals.iter().all(|r| r.is_finite())
    }
}

/// Pixel distances of a camera (K without skew, d, R, t) over the pairs; `None` for a point behind it.
pub fn pixel_errors(
    k: &Mat3,
    d: &[f64; 4],
    r: &Mat3,
    t: &[f64; 3],
    pairs: &[([f64; 3], [f64; 2])],
) -> Vec<f64> {
    let p = [k[0][0], k[1][1], k[0][2], k[1][2], d[0], d[1], d[2], d[3]];
    pairs
        .iter()
        .map(|(x, uv)| {
            let xc: [f64; 3] =
                std::array::from_fn(|i| (0..3).map(|j| r[i][j] * x[j]).sum::<f64>() + t[i]);
            if xc[2].is_nan() || xc[2] <= 1e-9 {
                return f64::INFINITY;
            }
            let q = pixel(&p, xc);
            (q[0] - uv[0]).hypot(q[1] - uv[1])
        })
        .collect()
}

/// RMS and maximum of pixel distances.
pub fn rms_max(e: &[f64]) -> (f64, f64) {
    let n = e.len().max(1) as f64;
    (
        (e.iter().map(|x| x * x).sum::<f64>() / n).sqrt(),
        e.iter().copied().fold(0.0, f64::max),
    )
}

/// Fits a camera to ≥ 6 pairs (world point, pixel) in general position; `camera` names it in errors.
pub fn fit_pinhole_camera(camera: &str, pairs: &[([f64; 3], [f64; 2])]) -> Result<FittedCamera> {
    if pairs.len() < 6 {
        bail!(
            "camera {camera}: {} point pairs, a camera fit needs at least 6",
            pairs.len()
        );
    }
    let Some(dlt) = acinonyx_camera::dlt_resection(pairs) else {
        bail!(
            "camera {camera}: the DLT of its {} point pairs failed (the 3-D points are degenerate, e.g. all on one plane)",
            pairs.len()
        );
    };
    let k0 = [
        [dlt.k[0][0], 0.0, dlt.k[0][2]],
        [0.0, dlt.k[1][1], dlt.k[1][2]],
        [0.0, 0.0, 1.0],
    ];
    let (dlt_rms_px, _) = rms_max(&pixel_errors(&k0, &[0.0; 4], &dlt.r, &dlt.t, pairs));
    let mut p = Problem::new();
    let intr = p.add_parameter_block(&[k0[0][0], k0[1][1], k0[0][2], k0[1][2], 0.0, 0.0, 0.0, 0.0]);
    let f = |k: usize, s: f64| dlt.k[k][k] * s;
    let inf = f64::INFINITY;
    p.set_bounds(
        intr,
        &[f(0, 0.1), f(1, 0.1), -inf, -inf, -1.0, -1.0, -0.1, -0.1],
        &[f(0, 10.0), f(1, 10.0), inf, inf, 1.0, 1.0, 0.1, 0.1],
    );
    let w = p.add_parameter_block(&[0.0; 3]);
    let t = p.add_parameter_block(&dlt.t);
    let loss = Arc::new(CauchyLoss { scale: 1.0 });
    for (x, uv) in pairs {
        let y = std::array::from_fn(|i| (0..3).map(|j| dlt.r[i][j] * x[j]).sum());
        p.add_residual_block(
            "pixels",
            Box::new(PairCost { y, uv: *uv }),
            Some(loss.clone()),
            &[intr, w, t],
        );
    }
    let summary = p.solve(&SolverOptions {
        max_iterations: 500,
        function_tolerance: 1e-16,
        gradient_tolerance: 1e-14,
        parameter_tolerance: 1e-14,
        ..Default::default()
    });
    let q = p.block(intr).to_vec();
    let dr = rvec_to_matrix({
        let b = p.block(w);
        [b[0], b[1], b[2]]
    });
    let r: Mat3 = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|m| dr[i][m] * dlt.r[m][j]).sum())
    });
    // Through the rotation vector and back, so R is orthonormal to the last bit as calibration.toml stores it.
    let r = rvec_to_matrix(matrix_to_rvec(&r));
    let tb = p.block(t);
    let t = [tb[0], tb[1], tb[2]];
    let k = [[q[0], 0.0, q[2]], [0.0, q[1], q[3]], [0.0, 0.0, 1.0]];
    let d = [q[4], q[5], q[6], q[7]];
    let (rms_px, max_px) = rms_max(&pixel_errors(&k, &d, &r, &t, pairs));
    if !rms_px.is_finite()
        || k.iter()
            .flatten()
            .chain(&d)
            .chain(&t)
            .any(|v| !v.is_finite())
    {
        bail!("camera {camera}: the fit did not converge (a point behind the camera or a non-finite value)");
    }
    Ok(FittedCamera {
        k,
        d,
        r,
        t,
        n_points: pairs.len(),
        dlt_rms_px,
        rms_px,
        max_px,
        iterations: summary.iterations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_distorted_camera_from_exact_pixels_despite_outliers() {
        let k = [[1075.0, 0.0, 640.0], [0.0, 1076.0, 280.0], [0.0, 0.0, 1.0]];
        let d = [-0.05, 0.01, 0.001, -0.002];
        let r = rvec_to_matrix([1.7, 0.2, -0.1]);
        let t = [1.1, 0.35, 4.5];
        let mut pairs: Vec<([f64; 3], [f64; 2])> = (0..300)
            .map(|i| {
                let f = i as f64;
                let x = [
                    -1.5 + 3.0 * (f * 0.37).sin(),
                    0.3 * (f * 1.3).cos(),
                    0.3 + 0.3 * (f * 0.71).sin(),
                ];
                (x, [0.0, 0.0])
            })
            .collect();
        for pr in pairs.iter_mut() {
            let xc: [f64; 3] =
                std::array::from_fn(|i| (0..3).map(|j| r[i][j] * pr.0[j]).sum::<f64>() + t[i]);
            pr.1 = pixel(
                &[k[0][0], k[1][1], k[0][2], k[1][2], d[0], d[1], d[2], d[3]],
                xc,
            );
        }
        let clean = pairs.clone();
        for i in (0..300).step_by(50) {
            pairs[i].1[0] += 80.0;
        }
        let c = fit_pinhole_camera("c", &pairs).unwrap();
        let (rms, max) = rms_max(&pixel_errors(&c.k, &c.d, &c.r, &c.t, &clean));
        assert!(
            rms < 1e-3 && max < 1e-2,
            "clean RMS {rms} max {max} px: {c:?}"
        );
        assert!(
            (c.k[0][0] - 1075.0).abs() < 0.5 && (c.d[0] + 0.05).abs() < 1e-3,
            "{c:?}"
        );
        assert!(
            c.dlt_rms_px > 1.0,
            "the DLT alone cannot model the distortion: {}",
            c.dlt_rms_px
        );
        assert!(fit_pinhole_camera("c", &pairs[..5])
            .unwrap_err()
            .to_string()
            .contains("at least 6"));
    }
}
