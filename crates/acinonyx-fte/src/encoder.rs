//! Refining the encoder angles of rotating cameras (`reconstruct --refine-encoder`): each frame's angle of
//! each camera on a motor is a parameter block; a measurement residual block ties it to the logged angle,
//! a constant-acceleration residual block runs along each camera's angle sequence, and the frame's
//! reprojection residual block ([`TurningFrameMeasurements`]) depends on it through the mount's chain
//! (docs/rig-format.md).
//!
//! One angle sequence per camera, not per motor: the trial format ties each camera to its own
//! `encoder/<camera>.csv`, and two cameras on one motor are exposed at different instants (each camera's
//! frame stamps have their own jitter), so their angles at a video frame differ by θ̇ × the stamps'
//! difference.

use crate::problem::{Obs, BEHIND_CAMERA_RESIDUAL};
use acinonyx_camera::{Camera, Extrinsics, MotorMount};
use acinonyx_model::Skeleton;
use acinonyx_solver::CostFunction;
use std::sync::Arc;

/// Default σ of a logged encoder angle (rad): the sync error of the frame stamps (1 ms, the rig's clock
/// jitter; `rig simulate`'s default) at an angular rate of 2 rad/s (a cheetah at 25 m/s passing at
/// 10–12 m), 2 mrad, beside which the quantisation (2π/102000/√12 = 0.018 mrad) is negligible:
/// √((2 rad/s · 1 ms)² + (2π/102000)²/12) ≈ 2.0 mrad.
pub const DEFAULT_ENCODER_SD_RAD: f64 = 2.0e-3;

/// Default σ of the motor's change of angular acceleration from one frame to the next (rad/s²): the
/// rig's current limit gives at most 1.5 A × 19.5 rad s⁻² A⁻¹ ≈ 29 rad/s², and the controller moves the
/// current over several 50 Hz steps.
pub const DEFAULT_ENCODER_ACCEL_SD: f64 = 10.0;

/// The settings of the refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EncoderRefinement {
    /// σ of a logged angle (rad).
    pub sd_rad: f64,
    /// σ of the angular acceleration's change per frame (rad/s²).
    pub accel_sd: f64,
}

impl Default for EncoderRefinement {
    fn default() -> Self {
        EncoderRefinement {
            sd_rad: DEFAULT_ENCODER_SD_RAD,
            accel_sd: DEFAULT_ENCODER_ACCEL_SD,
        }
    }
}

/// A camera on a motor, as a reconstruction reads it: its extrinsics at encoder zero, its mount and the
/// angle of every frame of the input.
#[derive(Clone, Debug, PartialEq)]
pub struct Turning {
    /// World→camera extrinsics at encoder angle 0 (the scene's).
    pub zero: Extrinsics,
    /// Camera-to-motor transform.
    pub mount: MotorMount,
    /// Published encoder angle (rad) of each input frame (interpolated where none was logged).
    pub angles: Vec<f64>,
    /// Whether the angle of each input frame was logged (`encoder/<camera>.csv` lists the frame).
    pub logged: Vec<bool>,
}

/// Residual `(θ − θ_logged)/σ` of one frame's encoder angle (parameter block: θ, one value).
pub struct EncoderMeasurement {
    /// The logged angle (rad).
    pub logged: f64,
    /// σ (rad).
    pub sd: f64,
}

impl CostFunction for EncoderMeasurement {
    fn num_residuals(&self) -> usize {
        1
    }
    fn is_linear(&self) -> bool {
        true
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        r[0] = (params[0][0] - self.logged) / self.sd;
        if let Some(j) = jac {
            j[0][0] = 1.0 / self.sd;
        }
        r[0].is_finite()
    }
}

/// Constant angular acceleration over four consecutive frames' angles:
/// `(θ_n − 3θ_{n−1} + 3θ_{n−2} − θ_{n−3})·fps²/σ` (parameter blocks: θ of frames n−3..n).
pub struct EncoderMotion {
    /// fps².
    pub fps2: f64,
    /// σ of the acceleration's change (rad/s²).
    pub sd: f64,
}

const THIRD_DIFF: [f64; 4] = [-1.0, 3.0, -3.0, 1.0];

impl CostFunction for EncoderMotion {
    fn num_residuals(&self) -> usize {
        1
    }
    fn is_linear(&self) -> bool {
        true
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let f = self.fps2 / self.sd;
        r[0] = (0..4).map(|k| THIRD_DIFF[k] * params[k][0]).sum::<f64>() * f;
        if let Some(j) = jac {
            for k in 0..4 {
                j[k][0] = THIRD_DIFF[k] * f;
            }
        }
        r[0].is_finite()
    }
}

/// A camera whose angle is a parameter of [`TurningFrameMeasurements`].
#[derive(Clone, Debug)]
pub struct TurningCamera {
    /// Camera index.
    pub camera: usize,
    /// Extrinsics at encoder zero.
    pub zero: Extrinsics,
    /// Mount.
    pub mount: MotorMount,
}

/// Reprojection residuals `w·(π(FK(q)) − uv)` of one frame, as
/// [`FrameMeasurements`](crate::problem::FrameMeasurements), where the cameras listed in `turning` take
/// their extrinsics from the encoder angle: parameter blocks q of the frame, then θ of each turning camera
/// in `turning`'s order. Cameras not listed use `extrinsics`.
///
/// ∂uv/∂θ: with X_c = R_CMᵀ·Ry(θ)ᵀ·R_CM·(X_c0 − c_CM) + c_CM, dX_c/dθ = R_CMᵀ·G·R_CM·(X_c − c_CM), G the
/// generator of the active rotation about y (G·m = (m_z, 0, −m_x)); the projection's ∂uv/∂X_c is its
/// ∂uv/∂X_w · R(θ)ᵀ.
pub struct TurningFrameMeasurements {
    /// Skeleton.
    pub skeleton: Arc<Skeleton>,
    /// Cameras.
    pub cameras: Arc<Vec<Camera>>,
    /// Extrinsics of each camera at this frame (those of the turning cameras are not used).
    pub extrinsics: Vec<Extrinsics>,
    /// The cameras whose angle is a parameter block.
    pub turning: Vec<TurningCamera>,
    /// Observations.
    pub obs: Vec<Obs>,
}

fn mat_vec(a: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[i][0] * v[0] + a[i][1] * v[1] + a[i][2] * v[2])
}

fn mat_t_vec(a: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| a[0][i] * v[0] + a[1][i] * v[1] + a[2][i] * v[2])
}

impl TurningFrameMeasurements {
    /// The extrinsics of every camera at the angles `params[1..]`, and for each camera its slot in
    /// `turning` (if any).
    fn poses(&self, params: &[&[f64]]) -> (Vec<Extrinsics>, Vec<Option<usize>>) {
        let mut ext = self.extrinsics.clone();
        let mut slot = vec![None; self.cameras.len()];
        for (k, t) in self.turning.iter().enumerate() {
            ext[t.camera] = t.mount.extrinsics(&t.zero, params[1 + k][0]);
            slot[t.camera] = Some(k);
        }
        (ext, slot)
    }
}

impl CostFunction for TurningFrameMeasurements {
    fn num_residuals(&self) -> usize {
        2 * self.obs.len()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let q = params[0];
        let (l, p) = (self.skeleton.n_markers(), self.skeleton.n_coords());
        let (ext, slot) = self.poses(params);
        let Some(jac) = jac else {
            let pos = self.skeleton.markers(q);
            for (i, o) in self.obs.iter().enumerate() {
                match self.cameras[o.camera].project(&ext[o.camera], pos[o.marker]) {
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
            return r.iter().all(|v| v.is_finite());
        };
        let mut pos = vec![[0.0; 3]; l];
        let mut fk_jac = vec![0.0; 3 * l * p];
        self.skeleton
            .markers_with_jacobian(q, &mut pos, &mut fk_jac);
        for j in jac.iter_mut() {
            j.fill(0.0);
        }
        let (jq, jt) = jac.split_at_mut(1);
        let jq = &mut jq[0];
        for (i, o) in self.obs.iter().enumerate() {
            let e = &ext[o.camera];
            let Some((uv, dj)) = self.cameras[o.camera].project_with_jacobian(e, pos[o.marker])
            else {
                r[2 * i] = BEHIND_CAMERA_RESIDUAL;
                r[2 * i + 1] = BEHIND_CAMERA_RESIDUAL;
                continue;
            };
            r[2 * i] = o.weight * (uv[0] - o.uv[0]);
            r[2 * i + 1] = o.weight * (uv[1] - o.uv[1]);
            for a in 0..2 {
                let row = &mut jq[(2 * i + a) * p..(2 * i + a + 1) * p];
                for k in 0..3 {
                    let f = o.weight * dj[a][k];
                    if f != 0.0 {
                        let src = &fk_jac[(3 * o.marker + k) * p..(3 * o.marker + k + 1) * p];
                        for (d, s) in row.iter_mut().zip(src) {
                            *d += f * s;
                        }
                    }
                }
            }
            if let Some(k) = slot[o.camera] {
                let t = &self.turning[k];
                let x = pos[o.marker];
                let xc = mat_vec(&e.r, x);
                let xc = [xc[0] + e.t[0], xc[1] + e.t[1], xc[2] + e.t[2]];
                let c = t.mount.c_cm;
                let m = mat_vec(&t.mount.r_cm, [xc[0] - c[0], xc[1] - c[1], xc[2] - c[2]]);
                let dxc = mat_t_vec(&t.mount.r_cm, [m[2], 0.0, -m[0]]);
                // ∂uv/∂X_c · dX_c/dθ = ∂uv/∂X_w · Rᵀ · dX_c/dθ = ∂uv/∂X_w · (R · …)ᵀ: Rᵀ·dxc.
                let dxw = mat_t_vec(&e.r, dxc);
                for a in 0..2 {
                    jt[k][2 * i + a] =
                        o.weight * (dj[a][0] * dxw[0] + dj[a][1] * dxw[1] + dj[a][2] * dxw[2]);
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

/// Per camera of an input: its encoder angle at each frame (`None` for a fixed camera).
pub type EncoderAngles = Vec<Option<Vec<f64>>>;

/// The input with the turning cameras' per-frame extrinsics rebuilt from `angles` (per camera, per input
/// frame; `None` keeps the camera's poses), and their [`Turning::angles`] replaced.
pub fn with_encoder_angles(
    input: &crate::Input,
    angles: &[Option<Vec<f64>>],
) -> Result<crate::Input, crate::FteError> {
    let mut out = input.clone();
    let mut cams = (*input.cameras).clone();
    for (c, a) in angles.iter().enumerate() {
        let (Some(a), Some(Some(t))) = (a, out.turning.get_mut(c)) else {
            continue;
        };
        if a.len() != input.frames.len() || a.iter().any(|v| !v.is_finite()) {
            return Err(crate::FteError::Input(format!(
                "camera {}: refined encoder angles do not match the frames",
                input.cameras[c].name
            )));
        }
        let extrinsics = a
            .iter()
            .map(|&th| t.mount.extrinsics(&t.zero, th))
            .collect();
        cams[c].pose = acinonyx_camera::Pose::PerFrame {
            frames: input.frames.clone(),
            extrinsics,
        };
        t.angles = a.clone();
    }
    out.cameras = Arc::new(cams);
    Ok(out)
}

/// Read the angle blocks of [`build_with_encoders`](crate::build_with_encoders) back from a solved
/// problem.
pub fn encoder_angles(
    problem: &acinonyx_solver::Problem,
    blocks: &crate::EncoderBlocks,
) -> EncoderAngles {
    blocks
        .iter()
        .map(|b| {
            b.as_ref()
                .map(|b| b.iter().map(|&k| problem.block(k)[0]).collect())
        })
        .collect()
}

/// [`reconstruct`](crate::reconstruct) with the encoder angles refined (`refine`): the solution, and per
/// camera its refined angles (`None` for a fixed camera).
pub fn reconstruct_refining_encoders(
    input: &crate::Input,
    opts: &crate::Options,
    refine: &EncoderRefinement,
) -> Result<(crate::Solution, EncoderAngles), crate::FteError> {
    let t0 = std::time::Instant::now();
    let (q0, init_summary) = crate::initialise(input, opts)?;
    let init_seconds = t0.elapsed().as_secs_f64();
    let (mut fp, eb) = crate::build_with_encoders(input, opts, &q0, Some(refine))?;
    let summary = fp.problem.solve(&opts.solver);
    let q: Vec<Vec<f64>> = fp
        .blocks
        .iter()
        .map(|&b| fp.problem.block(b).to_vec())
        .collect();
    let positions = q.iter().map(|qf| input.skeleton.markers(qf)).collect();
    let angles = encoder_angles(&fp.problem, &eb);
    Ok((
        crate::Solution {
            q,
            positions,
            init_summary,
            summary,
            init_seconds,
            used_observations: fp.used,
            dropped_observations: fp.dropped,
        },
        angles,
    ))
}
