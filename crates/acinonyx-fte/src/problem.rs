//! Residual blocks of the kinematic FTE: reprojection of every marker into every camera for one frame,
//! the constant-acceleration model over four consecutive frames, and 3-D marker targets (initialisation).

use acinonyx_camera::{Camera, Extrinsics};
use acinonyx_model::Skeleton;
use acinonyx_solver::CostFunction;
use std::sync::Arc;

/// One weighted 2-D observation of a marker in a camera at one frame.
#[derive(Clone, Debug)]
pub struct Obs {
    /// Camera index.
    pub camera: usize,
    /// Marker index.
    pub marker: usize,
    /// Measured pixel.
    pub uv: [f64; 2],
    /// Residual weight 1/σ (px⁻¹).
    pub weight: f64,
}

/// Weighted residual given to points behind a camera: beyond the redescending loss's plateau, constant.
pub const BEHIND_CAMERA_RESIDUAL: f64 = 50.0;

/// Reprojection residuals `w·(π(FK(q)) − uv)` of all observations of one frame (parameter block: q of
/// that frame). The FK Jacobian is computed once per evaluation and chained with each camera's analytic
/// projection Jacobian.
pub struct FrameMeasurements {
    /// Skeleton.
    pub skeleton: Arc<Skeleton>,
    /// Cameras.
    pub cameras: Arc<Vec<Camera>>,
    /// Extrinsics of each camera at this frame.
    pub extrinsics: Vec<Extrinsics>,
    /// Observations.
    pub obs: Vec<Obs>,
}

impl CostFunction for FrameMeasurements {
    fn num_residuals(&self) -> usize {
        2 * self.obs.len()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let q = params[0];
        let (l, p) = (self.skeleton.n_markers(), self.skeleton.n_coords());
        let mut pos = vec![[0.0; 3]; l];
        let mut fk_jac = Vec::new();
        match jac {
            Some(j) => {
                fk_jac.resize(3 * l * p, 0.0);
                self.skeleton
                    .markers_with_jacobian(q, &mut pos, &mut fk_jac);
                let j = &mut j[0];
                j.fill(0.0);
                for (i, o) in self.obs.iter().enumerate() {
                    let cam = &self.cameras[o.camera];
                    match cam.project_with_jacobian(&self.extrinsics[o.camera], pos[o.marker]) {
                        Some((uv, dj)) => {
                            r[2 * i] = o.weight * (uv[0] - o.uv[0]);
                            r[2 * i + 1] = o.weight * (uv[1] - o.uv[1]);
                            for a in 0..2 {
                                let row = &mut j[(2 * i + a) * p..(2 * i + a + 1) * p];
                                for k in 0..3 {
                                    let f = o.weight * dj[a][k];
                                    if f != 0.0 {
                                        let src = &fk_jac
                                            [(3 * o.marker + k) * p..(3 * o.marker + k + 1) * p];
                                        for (d, s) in row.iter_mut().zip(src) {
                                            *d += f * s;
                                        }
                                    }
                                }
                            }
                        }
                        None => {
                            r[2 * i] = BEHIND_CAMERA_RESIDUAL;
                            r[2 * i + 1] = BEHIND_CAMERA_RESIDUAL;
                        }
                    }
                }
            }
            None => {
                let m: Vec<[f64; 3]> = self.skeleton.markers(q);
                pos.copy_from_slice(&m);
                for (i, o) in self.obs.iter().enumerate() {
                    match self.cameras[o.camera].project(&self.extrinsics[o.camera], pos[o.marker])
                    {
                        Some(uv) => {
                            r[2 * i] = o.weight * (uv[0] - o.uv[0]);
                            r[2 * i + 1] = o.weight * (uv[1] - o.uv[1]);
                        }
                        None => {
                            r[2 * i] = BEHIND_CAMERA_RESIDUAL;
                            r[2 * i + 1] = BEHIND_CAMERA_RESIDUAL;
                        }
                    }
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

/// Constant-acceleration model: with backward-Euler velocities and accelerations,
/// `slack_n = ddx_n − ddx_{n−1} = (x_n − 3x_{n−1} + 3x_{n−2} − x_{n−3})·fps²`, residual `slack/σ_i` for
/// every modelled quantity x_i = rows_i · q (the skeleton's [`Skeleton::model_map`]: the coordinates
/// themselves, or absolute link angles). Parameter blocks: q of frames n−3, n−2, n−1, n.
pub struct ConstantAcceleration {
    /// fps².
    pub fps2: f64,
    /// Linear map from coordinates to modelled quantities.
    pub rows: Arc<Vec<Vec<f64>>>,
    /// Model σ per quantity (> 0).
    pub sigma: Arc<Vec<f64>>,
}

const THIRD_DIFF: [f64; 4] = [-1.0, 3.0, -3.0, 1.0];

impl CostFunction for ConstantAcceleration {
    fn num_residuals(&self) -> usize {
        self.rows.len()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let p = params[0].len();
        for (i, row) in self.rows.iter().enumerate() {
            let d: f64 = (0..4)
                .map(|k| THIRD_DIFF[k] * row.iter().zip(params[k]).map(|(a, b)| a * b).sum::<f64>())
                .sum();
            r[i] = d * self.fps2 / self.sigma[i];
        }
        if let Some(j) = jac {
            for (k, jk) in j.iter_mut().enumerate() {
                for (i, row) in self.rows.iter().enumerate() {
                    let f = THIRD_DIFF[k] * self.fps2 / self.sigma[i];
                    for c in 0..p {
                        jk[i * p + c] = f * row[c];
                    }
                }
            }
        }
        true
    }
}

/// 3-D marker targets for one frame (initialisation stage): residual `(FK_l(q) − X_l)/scale`.
pub struct MarkerTargets {
    /// Skeleton.
    pub skeleton: Arc<Skeleton>,
    /// (marker, target) pairs.
    pub targets: Vec<(usize, [f64; 3])>,
    /// Length scale (m).
    pub scale: f64,
}

impl CostFunction for MarkerTargets {
    fn num_residuals(&self) -> usize {
        3 * self.targets.len()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let (l, p) = (self.skeleton.n_markers(), self.skeleton.n_coords());
        let Some(j) = jac else {
            let pos: Vec<[f64; 3]> = self.skeleton.markers(params[0]);
            for (i, (m, x)) in self.targets.iter().enumerate() {
                for k in 0..3 {
                    r[3 * i + k] = (pos[*m][k] - x[k]) / self.scale;
                }
            }
            return r.iter().all(|v| v.is_finite());
        };
        let mut pos = vec![[0.0; 3]; l];
        let mut fk = vec![0.0; 3 * l * p];
        self.skeleton
            .markers_with_jacobian(params[0], &mut pos, &mut fk);
        for (i, (m, x)) in self.targets.iter().enumerate() {
            for k in 0..3 {
                r[3 * i + k] = (pos[*m][k] - x[k]) / self.scale;
            }
        }
        let j = &mut j[0];
        for (i, (m, _)) in self.targets.iter().enumerate() {
            for k in 0..3 {
                for c in 0..p {
                    j[(3 * i + k) * p + c] = fk[(3 * m + k) * p + c] / self.scale;
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}
