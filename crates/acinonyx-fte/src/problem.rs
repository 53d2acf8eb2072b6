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
    pub rows: Arc<SparseRows>,
    /// Model σ per quantity (> 0).
    pub sigma: Arc<Vec<f64>>,
}

/// The rows of a linear map by their non-zeros: (column, coefficient) in column order. A motion model's
/// rows (a coordinate, or an absolute link angle as a sum along the chain) touch a few of the
/// coordinates, and its residuals are evaluated at every trial point.
#[derive(Clone, Debug, PartialEq)]
pub struct SparseRows {
    rows: Vec<Vec<(usize, f64)>>,
}

impl SparseRows {
    /// From dense rows (zeros dropped).
    pub fn from_dense(rows: &[Vec<f64>]) -> Self {
        SparseRows {
            rows: rows
                .iter()
                .map(|r| {
                    r.iter()
                        .enumerate()
                        .filter(|(_, a)| **a != 0.0)
                        .map(|(c, &a)| (c, a))
                        .collect()
                })
                .collect(),
        }
    }
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }
    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }
}

const THIRD_DIFF: [f64; 4] = [-1.0, 3.0, -3.0, 1.0];

impl CostFunction for ConstantAcceleration {
    fn num_residuals(&self) -> usize {
        self.rows.len()
    }
    fn is_linear(&self) -> bool {
        true
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let p = params[0].len();
        for (i, row) in self.rows.rows.iter().enumerate() {
            let d: f64 = (0..4)
                .map(|k| THIRD_DIFF[k] * row.iter().map(|&(c, a)| a * params[k][c]).sum::<f64>())
                .sum();
            r[i] = d * self.fps2 / self.sigma[i];
        }
        if let Some(j) = jac {
            for (k, jk) in j.iter_mut().enumerate() {
                jk.fill(0.0);
                for (i, row) in self.rows.rows.iter().enumerate() {
                    let f = THIRD_DIFF[k] * self.fps2 / self.sigma[i];
                    for &(c, a) in row {
                        jk[i * p + c] = f * a;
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

/// No side slip: a running animal moves where its trunk points. Residual: the horizontal velocity of
/// the `mid` marker (central difference of frames n−1 and n+1) across the trunk's horizontal heading at
/// frame n (`front` − `back`), over σ (m/s). Parameter blocks: q of frames n−1, n, n+1.
///
/// With one camera the depth velocity is otherwise free: the constant-acceleration model accepts any
/// drift along the line of sight that the image cannot see. Coupling the velocity to the heading (which
/// the image does constrain through the body's apparent shape) removes that drift.
pub struct SideSlip {
    /// Skeleton.
    pub skeleton: Arc<Skeleton>,
    /// Marker at the front of the trunk (e.g. `neck_base`).
    pub front: usize,
    /// Marker at the back of the trunk (e.g. `tail_base`).
    pub back: usize,
    /// Marker whose velocity is the body's (e.g. `spine`).
    pub mid: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// σ of the lateral velocity (m/s).
    pub sigma: f64,
}

impl CostFunction for SideSlip {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let sk = &self.skeleton;
        let p = sk.n_coords();
        // Only the markers this term reads: `mid` at frames n ± 1, `front` and `back` at frame n.
        let sets: [&[usize]; 3] = [&[self.mid], &[self.front, self.back], &[self.mid]];
        let mut pos: [Vec<[f64; 3]>; 3] = Default::default();
        let mut fk: [Vec<f64>; 3] = Default::default();
        for k in 0..3 {
            if jac.is_some() {
                pos[k] = vec![[0.0; 3]; sets[k].len()];
                fk[k] = vec![0.0; 3 * sets[k].len() * p];
                sk.markers_subset_with_jacobian(params[k], sets[k], &mut pos[k], &mut fk[k]);
            } else {
                pos[k] = sk.markers_subset(params[k], sets[k]);
            }
        }
        let half = 0.5 * self.fps;
        let v = [0, 1].map(|k| (pos[2][0][k] - pos[0][0][k]) * half);
        let h = [0, 1].map(|k| pos[1][0][k] - pos[1][1][k]);
        let nh = (h[0] * h[0] + h[1] * h[1]).sqrt();
        if nh < 1e-9 {
            r[0] = 0.0;
            if let Some(j) = jac {
                j.iter_mut().for_each(|b| b.fill(0.0));
            }
            return true;
        }
        let u = [h[0] / nh, h[1] / nh];
        r[0] = (v[0] * u[1] - v[1] * u[0]) / self.sigma;
        if let Some(j) = jac {
            // ∂r/∂v and ∂r/∂h (through the normalisation ĥ = h/|h|).
            let dv = [u[1] / self.sigma, -u[0] / self.sigma];
            let c = [-v[1], v[0]];
            let cu = c[0] * u[0] + c[1] * u[1];
            let dh = [0, 1].map(|k| (c[k] - cu * u[k]) / (nh * self.sigma));
            // Row of marker i (within its frame's set), axis k.
            let row = |f: usize, i: usize, k: usize, c: usize| fk[f][(3 * i + k) * p + c];
            for c in 0..p {
                let dmid1 = dv[0] * row(2, 0, 0, c) + dv[1] * row(2, 0, 1, c);
                let dmid0 = dv[0] * row(0, 0, 0, c) + dv[1] * row(0, 0, 1, c);
                j[2][c] = half * dmid1;
                j[0][c] = -half * dmid0;
                j[1][c] = (0..2)
                    .map(|k| dh[k] * (row(1, 0, k, c) - row(1, 1, k, c)))
                    .sum();
            }
        }
        r[0].is_finite()
    }
}

/// Monocular initialisation stage: one frame of a rigid trunk. Parameters `[x, y, z, ψ]`: the world
/// position of a reference marker and the body's world heading; marker l sits at
/// `p + Rz(ψ)·offsets[l]` (offsets at heading 0, relative to the reference marker). Residual: weighted
/// pixel error in one camera, as [`FrameMeasurements`].
#[derive(Clone)]
pub struct RigidTrunk {
    /// The cameras (shared, not copied per frame: a rotating camera carries its pose table).
    pub cameras: Arc<Vec<Camera>>,
    /// Which of them sees these observations.
    pub camera: usize,
    /// Its pose at this frame.
    pub extrinsics: Extrinsics,
    /// Marker offsets (heading 0), indexed by `Obs::marker`.
    pub offsets: Arc<Vec<[f64; 3]>>,
    /// Observations (their camera index is ignored: all are `camera`'s).
    pub obs: Vec<Obs>,
}

impl CostFunction for RigidTrunk {
    fn num_residuals(&self) -> usize {
        2 * self.obs.len()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let x = params[0];
        let (s, c) = x[3].sin_cos();
        let mut jac = jac;
        for (i, o) in self.obs.iter().enumerate() {
            let v = self.offsets[o.marker];
            let rv = [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]];
            let w = [x[0] + rv[0], x[1] + rv[1], x[2] + rv[2]];
            match self.cameras[self.camera].project_with_jacobian(&self.extrinsics, w) {
                Some((uv, dj)) => {
                    r[2 * i] = o.weight * (uv[0] - o.uv[0]);
                    r[2 * i + 1] = o.weight * (uv[1] - o.uv[1]);
                    if let Some(j) = jac.as_deref_mut() {
                        // ∂w/∂p = I, ∂w/∂ψ = e_z × Rz(ψ)v.
                        let dpsi = [-rv[1], rv[0], 0.0];
                        for a in 0..2 {
                            let row = &mut j[0][(2 * i + a) * 4..(2 * i + a + 1) * 4];
                            for k in 0..3 {
                                row[k] = o.weight * dj[a][k];
                            }
                            row[3] = o.weight * (0..3).map(|k| dj[a][k] * dpsi[k]).sum::<f64>();
                        }
                    }
                }
                None => {
                    r[2 * i] = BEHIND_CAMERA_RESIDUAL;
                    r[2 * i + 1] = BEHIND_CAMERA_RESIDUAL;
                    if let Some(j) = jac.as_deref_mut() {
                        j[0][2 * i * 4..(2 * i + 2) * 4].fill(0.0);
                    }
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

/// [`SideSlip`] for the rigid-trunk stage: parameters `[x, y, z, ψ]` of frames n−1, n, n+1; residual
/// the horizontal velocity across the heading ψ_n, over σ (m/s).
pub struct RigidSideSlip {
    /// Frame rate (Hz).
    pub fps: f64,
    /// σ of the lateral velocity (m/s).
    pub sigma: f64,
}

impl CostFunction for RigidSideSlip {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let half = 0.5 * self.fps;
        let v = [0, 1].map(|k| (params[2][k] - params[0][k]) * half);
        let (s, c) = params[1][3].sin_cos();
        r[0] = (v[0] * s - v[1] * c) / self.sigma;
        if let Some(j) = jac {
            j.iter_mut().for_each(|b| b.fill(0.0));
            j[2][0] = half * s / self.sigma;
            j[2][1] = -half * c / self.sigma;
            j[0][0] = -half * s / self.sigma;
            j[0][1] = half * c / self.sigma;
            j[1][3] = (v[0] * c + v[1] * s) / self.sigma;
        }
        r[0].is_finite()
    }
}

/// The ground plane seen by the lowest foot of one frame: with `h` the height above the ground plane of
/// the lowest of the `feet` markers, residual `h/σ_below` when the foot is below the plane and
/// `h/σ_above` when it is above. A foot never sinks into the ground (σ_below small), and in most frames
/// of a run one foot stands on it (σ_above broad: the flight phases lift every foot). With σ_above
/// infinite the term is a floor: zero wherever the lowest foot is above the plane. Parameter block:
/// the frame's coordinates.
///
/// In a monocular reconstruction this is depth evidence wherever the camera sees the ground at an
/// angle: along a viewing ray that points down, a body placed too far away has its feet below the
/// plane. A camera low above the ground makes it weak, a high one strong.
pub struct GroundContact {
    /// Skeleton.
    pub skeleton: Arc<Skeleton>,
    /// The markers that can touch the ground.
    pub feet: Vec<usize>,
    /// Height of the ground plane (world z, m).
    pub ground_z: f64,
    /// σ (m) of a foot below the plane.
    pub sigma_below: f64,
    /// σ (m) of the lowest foot above the plane.
    pub sigma_above: f64,
}

impl CostFunction for GroundContact {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let sk = &self.skeleton;
        let p = sk.n_coords();
        let n = self.feet.len();
        let mut pos = vec![[0.0; 3]; n];
        let mut fk = vec![];
        if jac.is_some() {
            fk = vec![0.0; 3 * n * p];
            sk.markers_subset_with_jacobian(params[0], &self.feet, &mut pos, &mut fk);
        } else {
            pos = sk.markers_subset(params[0], &self.feet);
        }
        let Some(low) = (0..n).min_by(|&a, &b| pos[a][2].total_cmp(&pos[b][2])) else {
            r[0] = 0.0;
            return true;
        };
        let h = pos[low][2] - self.ground_z;
        // σ_above = ∞ (a floor): h/σ and its derivatives are zero above the plane.
        let s = if h < 0.0 {
            self.sigma_below
        } else {
            self.sigma_above
        };
        r[0] = h / s;
        if let Some(j) = jac {
            for c in 0..p {
                j[0][c] = fk[(3 * low + 2) * p + c] / s;
            }
        }
        r[0].is_finite()
    }
}
