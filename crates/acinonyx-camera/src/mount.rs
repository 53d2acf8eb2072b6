//! A camera on a motor: the camera-to-motor transform and the per-frame extrinsics it gives
//! (tracker-reference.md §9's chain).
//!
//! world→camera at encoder angle θ:  T(θ) = T_MC · T_MM(θ) · T_CM · T_WC0, with
//! * T_WC0 = [R0 | t0], the world→camera extrinsics at encoder zero;
//! * T_CM = [R_CM | −R_CM·c_CM], camera (at zero) → motor frame: X_m = R_CM·(X_c0 − c_CM); the motor
//!   frame's y axis is the motor axis and its origin the point c_CM (camera coordinates) on the axis;
//! * T_MM(θ) = [Ry(θ)ᵀ | 0], the motor turned by the published encoder angle θ (passive [`ry_passive`]);
//! * T_MC = T_CM⁻¹ = [R_CMᵀ | c_CM].
//!
//! So R(θ) = R_CMᵀ·Ry(θ)ᵀ·R_CM·R0 and t(θ) = R_CMᵀ·Ry(θ)ᵀ·R_CM·(t0 − c_CM) + c_CM. With R_CM = I and
//! c_CM = 0 this is the published no-lever-arm model R = Ry(θ)ᵀ·R0, t = Ry(θ)ᵀ·t0
//! ([`Extrinsics::rotated_about_camera_y`]); with c_CM ≠ 0 the camera centre moves on a circle about the
//! axis. θ is the **published** angle: ticks · 2π/102000 with ticks = −1 × the firmware count.

use crate::camera::{ry_passive, Extrinsics, Mat3};
use num_dual::DualNum;
use serde::{Deserialize, Serialize};

/// Encoder counts per output revolution of the rig's motor (500 CPR × 4 × 51:1).
pub const COUNTS_PER_REV: f64 = 102_000.0;

/// The published encoder angle (rad) of published ticks (= −1 × the firmware count).
pub fn published_angle(ticks: f64) -> f64 {
    ticks * 2.0 * std::f64::consts::PI / COUNTS_PER_REV
}

/// The camera-to-motor transform of a camera on a motor (module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MotorMount {
    /// R_CM: camera (at encoder zero) → motor frame rotation, row-major.
    pub r_cm: Mat3,
    /// c_CM: the motor frame's origin, a point on the motor axis, in camera coordinates (m).
    pub c_cm: [f64; 3],
}

impl Default for MotorMount {
    fn default() -> Self {
        Self::no_lever_arm()
    }
}

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

fn mat_vec(a: &Mat3, v: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
}

fn transpose(a: &Mat3) -> Mat3 {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

/// R_CM from its three angles (rad): R_CM = Ry(β)·Rx(α)·Rz(γ) with the right-handed (active) elementary
/// rotations Rx(a) = [[1, 0, 0], [0, c, −s], [0, s, c]], Ry(b) = [[c, 0, s], [0, 1, 0], [−s, 0, c]],
/// Rz(g) = [[c, −s, 0], [s, c, 0], [0, 0, 1]] (tracker-reference.md §9's parametrisation), generic scalars.
pub fn r_cm_from_angles<T: DualNum<Primitive = f64> + Copy>(
    beta: T,
    alpha: T,
    gamma: T,
) -> [[T; 3]; 3] {
    let (sb, cb) = beta.sin_cos();
    let (sa, ca) = alpha.sin_cos();
    let (sg, cg) = gamma.sin_cos();
    let z = T::from(0.0);
    let o = T::from(1.0);
    let ry = [[cb, z, sb], [z, o, z], [-sb, z, cb]];
    let rx = [[o, z, z], [z, ca, -sa], [z, sa, ca]];
    let rz = [[cg, -sg, z], [sg, cg, z], [z, z, o]];
    let mul = |a: &[[T; 3]; 3], b: &[[T; 3]; 3]| -> [[T; 3]; 3] {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j])
        })
    };
    mul(&mul(&ry, &rx), &rz)
}

/// Camera coordinates at encoder angle θ of a point with camera coordinates `xc0` at encoder zero, through
/// the chain with R_CM and c_CM given (generic scalars, so that the mount and the angle can be unknowns):
/// X_c = R_CMᵀ·Ry(θ)ᵀ·R_CM·(X_c0 − c_CM) + c_CM.
pub fn turn_camera_point<T: DualNum<Primitive = f64> + Copy>(
    r_cm: &[[T; 3]; 3],
    c_cm: [T; 3],
    theta: T,
    xc0: [T; 3],
) -> [T; 3] {
    let d = [xc0[0] - c_cm[0], xc0[1] - c_cm[1], xc0[2] - c_cm[2]];
    let m: [T; 3] =
        std::array::from_fn(|i| r_cm[i][0] * d[0] + r_cm[i][1] * d[1] + r_cm[i][2] * d[2]);
    // Ry(θ)ᵀ·m (the active rotation by θ about y).
    let (s, c) = theta.sin_cos();
    let m = [m[0] * c + m[2] * s, m[1], m[2] * c - m[0] * s];
    std::array::from_fn(|i| r_cm[0][i] * m[0] + r_cm[1][i] * m[1] + r_cm[2][i] * m[2] + c_cm[i])
}

impl MotorMount {
    /// The published model: R_CM = I, c_CM = 0 (the motor axis is the camera's own y axis through its
    /// optical centre).
    pub fn no_lever_arm() -> Self {
        Self {
            r_cm: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            c_cm: [0.0; 3],
        }
    }

    /// The mount of the angles (β, α, γ) of [`r_cm_from_angles`] and the offset c_CM (m).
    pub fn from_angles(beta: f64, alpha: f64, gamma: f64, c_cm: [f64; 3]) -> Self {
        Self {
            r_cm: r_cm_from_angles(beta, alpha, gamma),
            c_cm,
        }
    }

    /// World→camera extrinsics at published encoder angle `theta` (rad) of a camera whose extrinsics at
    /// encoder zero are `zero`: R(θ) = R_CMᵀ·Ry(θ)ᵀ·R_CM·R0, t(θ) = R_CMᵀ·Ry(θ)ᵀ·R_CM·(t0 − c_CM) + c_CM.
    pub fn extrinsics(&self, zero: &Extrinsics, theta: f64) -> Extrinsics {
        let m = mat_mul(
            &mat_mul(&transpose(&self.r_cm), &transpose(&ry_passive(theta))),
            &self.r_cm,
        );
        let d = [
            zero.t[0] - self.c_cm[0],
            zero.t[1] - self.c_cm[1],
            zero.t[2] - self.c_cm[2],
        ];
        let md = mat_vec(&m, d);
        Extrinsics::new(
            mat_mul(&m, &zero.r),
            [
                md[0] + self.c_cm[0],
                md[1] + self.c_cm[1],
                md[2] + self.c_cm[2],
            ],
        )
    }

    /// Check finite values, a proper rotation R_CM; `camera` names the source.
    pub fn validate(&self, camera: &str) -> Result<(), crate::CameraError> {
        Extrinsics::new(self.r_cm, self.c_cm).validate(camera, "mount r_cm/c_cm")
    }
}
