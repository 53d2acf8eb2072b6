//! Extrinsics, per-frame poses, the [`Camera`] type and its projection functions.

use crate::lens::{Distortion, Intrinsics};
use num_dual::DualNum;
use serde::{Deserialize, Serialize};

/// 3×3 matrix, row-major.
pub type Mat3 = [[f64; 3]; 3];

/// Points with camera depth Z_c ≤ this (metres, or the caller's unit) are behind the camera:
/// projection returns `None`.
pub const MIN_DEPTH: f64 = 1e-6;

/// Tolerance of the orthonormality check max|RᵀR − I| (and |det R − 1|).
pub const ORTHONORMAL_TOL: f64 = 1e-6;

/// Errors of camera construction and (de)serialisation.
#[derive(Debug, thiserror::Error)]
pub enum CameraError {
    /// A value is NaN or infinite.
    #[error("camera {camera:?}: {field} contains a non-finite value")]
    NonFinite {
        /// Camera name.
        camera: String,
        /// Offending field.
        field: String,
    },
    /// The rotation is not a proper rotation matrix.
    #[error("camera {camera:?}: rotation {field} is not orthonormal (max|RᵀR−I| = {ortho_err:.3e}, det = {det:.9}); expected a world→camera rotation matrix")]
    NotOrthonormal {
        /// Camera name.
        camera: String,
        /// Which rotation (`r`, or `extrinsics[i]` for per-frame poses).
        field: String,
        /// max|RᵀR − I|.
        ortho_err: f64,
        /// det R.
        det: f64,
    },
    /// Focal lengths must be positive.
    #[error("camera {camera:?}: focal lengths must be > 0, got fx = {fx}, fy = {fy}")]
    BadFocal {
        /// Camera name.
        camera: String,
        /// fx.
        fx: f64,
        /// fy.
        fy: f64,
    },
    /// K is not of the form [[fx, s, cx], [0, fy, cy], [0, 0, 1]].
    #[error("camera {camera:?}: intrinsic matrix must have rows [_, _, cx], [0, fy, cy], [0, 0, 1], got {k:?}")]
    BadIntrinsicMatrix {
        /// Camera name.
        camera: String,
        /// The matrix as given.
        k: Mat3,
    },
    /// Unsupported number of distortion coefficients for the model hint.
    #[error("camera {camera:?}: {len} distortion coefficients are not supported with model hint {hint:?} (expected 4 fisheye k1..k4, 4 or 5 rad-tan k1,k2,p1,p2[,k3], or 0)")]
    BadDistortion {
        /// Camera name.
        camera: String,
        /// Number of coefficients given.
        len: usize,
        /// Model hint given.
        hint: ModelHint,
    },
    /// Resolution has a zero side.
    #[error("camera {camera:?}: resolution must be positive, got {resolution:?}")]
    BadResolution {
        /// Camera name.
        camera: String,
        /// Resolution as given.
        resolution: [u32; 2],
    },
    /// Per-frame pose tables are inconsistent.
    #[error("camera {camera:?}: per-frame pose: {reason}")]
    BadPerFrame {
        /// Camera name.
        camera: String,
        /// What is wrong.
        reason: String,
    },
    /// Error reading or writing a calibration file.
    #[error("calibration file: {0}")]
    Format(String),
}

/// Which model to build from a distortion vector in [`Camera::from_kdrt`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ModelHint {
    /// 4 coefficients → fisheye, 5 → rad-tan, 0 → no distortion.
    Auto,
    /// Require the fisheye model (4 coefficients).
    Fisheye,
    /// Require the pinhole model: 4 (k1, k2, p1, p2) or 5 (…, k3) rad-tan coefficients, or 0.
    Pinhole,
}

/// World→camera rigid transform: X_c = R·X_w + t.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Extrinsics {
    /// Rotation world→camera (row-major).
    pub r: Mat3,
    /// Translation (world→camera), in the scene's length unit (metres for AcinoSet).
    pub t: [f64; 3],
}

/// Camera pose over time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Pose {
    /// A static camera.
    Fixed(Extrinsics),
    /// A moving (rotating) camera: `extrinsics[i]` holds at video frame `frames[i]`; `frames` is
    /// strictly increasing and has the same length as `extrinsics`.
    PerFrame {
        /// Video frame numbers, strictly increasing.
        frames: Vec<i64>,
        /// Extrinsics per listed frame.
        extrinsics: Vec<Extrinsics>,
    },
}

/// A calibrated camera: intrinsics, distortion model and pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Camera {
    /// Name (for messages and files).
    pub name: String,
    /// Image size [width, height] in pixels.
    pub resolution: [u32; 2],
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
    /// Pose (fixed or per frame).
    pub pose: Pose,
}

#[inline]
fn mat_vec(r: &Mat3, x: [f64; 3]) -> [f64; 3] {
    [
        r[0][0] * x[0] + r[0][1] * x[1] + r[0][2] * x[2],
        r[1][0] * x[0] + r[1][1] * x[1] + r[1][2] * x[2],
        r[2][0] * x[0] + r[2][1] * x[1] + r[2][2] * x[2],
    ]
}

fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in c.iter_mut().enumerate() {
        for (j, cij) in row.iter_mut().enumerate() {
            *cij = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    c
}

fn transpose(a: &Mat3) -> Mat3 {
    let mut c = [[0.0; 3]; 3];
    for (i, row) in a.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            c[j][i] = *v;
        }
    }
    c
}

/// Passive rotation about y, Ry(a) = [[cos a, 0, −sin a], [0, 1, 0], [sin a, 0, cos a]]
/// (tracker-reference.md §9).
pub fn ry_passive(a: f64) -> Mat3 {
    let (s, c) = a.sin_cos();
    [[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]]
}

fn all_finite<'a>(v: impl IntoIterator<Item = &'a f64>) -> bool {
    v.into_iter().all(|x| x.is_finite())
}

impl Extrinsics {
    /// Extrinsics from a rotation matrix and translation (not validated; see [`Extrinsics::validate`]).
    pub fn new(r: Mat3, t: [f64; 3]) -> Self {
        Self { r, t }
    }

    /// Identity pose (camera at the world origin looking along world +z).
    pub fn identity() -> Self {
        Self::new(
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            [0.0; 3],
        )
    }

    /// World point to camera coordinates: R·X_w + t.
    #[inline]
    pub fn to_camera(&self, xw: [f64; 3]) -> [f64; 3] {
        let p = mat_vec(&self.r, xw);
        [p[0] + self.t[0], p[1] + self.t[1], p[2] + self.t[2]]
    }

    /// [`Extrinsics::to_camera`] for any scalar implementing [`DualNum`].
    #[inline]
    pub fn to_camera_generic<T: DualNum<Primitive = f64> + Copy>(&self, xw: [T; 3]) -> [T; 3] {
        let r = &self.r;
        std::array::from_fn(|i| xw[0] * r[i][0] + xw[1] * r[i][1] + xw[2] * r[i][2] + self.t[i])
    }

    /// Camera centre in world coordinates, C = −Rᵀt.
    pub fn centre(&self) -> [f64; 3] {
        let c = mat_vec(&transpose(&self.r), self.t);
        [-c[0], -c[1], -c[2]]
    }

    /// Rodrigues rotation vector of R (axis · angle, OpenCV `cv2.Rodrigues` convention).
    pub fn rodrigues(&self) -> [f64; 3] {
        crate::rodrigues::matrix_to_rvec(&self.r)
    }

    /// Extrinsics from a Rodrigues vector and a translation.
    pub fn from_rodrigues(rvec: [f64; 3], t: [f64; 3]) -> Self {
        Self::new(crate::rodrigues::rvec_to_matrix(rvec), t)
    }

    /// Pose of a camera turned on a motor whose axis is the camera's own y axis (tracker-reference.md §9):
    /// R = Ry(θ)ᵀ·R0, t = Ry(θ)ᵀ·t0 with the passive [`ry_passive`]. `theta` is the *published* encoder
    /// angle (ticks · 2π/102000, ticks = −firmware count).
    ///
    /// Sign: Ry(θ)ᵀ is the active rotation by +θ about y applied to camera-frame coordinates,
    /// X_c(θ) = Ry(θ)ᵀ·X_c0, so a fixed world point moves towards image **+x** for θ > 0; physically the
    /// camera has turned by −θ about its y axis (its optical axis swings towards image −x), i.e. by
    /// θ_fw = −θ_pub towards image +x in the firmware convention. The centre C = −Rᵀt is unchanged
    /// (no lever arm).
    pub fn rotated_about_camera_y(&self, theta: f64) -> Self {
        let m = transpose(&ry_passive(theta));
        Self::new(mat_mul(&m, &self.r), mat_vec(&m, self.t))
    }

    /// Camera coordinates of a world point seen from this pose turned by `theta` (generic scalars, so the
    /// encoder angle can itself be a variable): X_c = Ry(θ)ᵀ·(R0·X_w + t0), the same as
    /// `self.rotated_about_camera_y(theta).to_camera(xw)`.
    pub fn to_camera_rotated_generic<T: DualNum<Primitive = f64> + Copy>(
        &self,
        theta: T,
        xw: [T; 3],
    ) -> [T; 3] {
        let v = self.to_camera_generic(xw);
        let (s, c) = theta.sin_cos();
        [v[0] * c + v[2] * s, v[1], v[2] * c - v[0] * s]
    }

    /// Check finite values and a proper orthonormal rotation; `camera` and `field` name the source.
    pub fn validate(&self, camera: &str, field: &str) -> Result<(), CameraError> {
        if !all_finite(self.r.iter().flatten().chain(self.t.iter())) {
            return Err(CameraError::NonFinite {
                camera: camera.into(),
                field: field.into(),
            });
        }
        let rtr = mat_mul(&transpose(&self.r), &self.r);
        let mut err: f64 = 0.0;
        for (i, row) in rtr.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                err = err.max((v - if i == j { 1.0 } else { 0.0 }).abs());
            }
        }
        let r = &self.r;
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1])
            - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        if err > ORTHONORMAL_TOL || (det - 1.0).abs() > ORTHONORMAL_TOL {
            return Err(CameraError::NotOrthonormal {
                camera: camera.into(),
                field: field.into(),
                ortho_err: err,
                det,
            });
        }
        Ok(())
    }
}

impl Camera {
    /// Build and validate a camera from OpenCV-style K, distortion vector, R (matrix) and t.
    ///
    /// Distortion: with [`ModelHint::Auto`] 4 coefficients → fisheye k1..k4, 5 → rad-tan (k1, k2, p1, p2, k3),
    /// 0 → none; [`ModelHint::Pinhole`] also accepts 4 as (k1, k2, p1, p2) with k3 = 0. Skew `K[0][1]` is ignored
    /// (as in the AcinoSet NLP). Errors: non-finite values, fx or fy ≤ 0, K not upper triangular with last
    /// row [0, 0, 1], R not orthonormal, unsupported coefficient count, zero resolution — each naming the camera.
    pub fn from_kdrt(
        name: impl Into<String>,
        resolution: [u32; 2],
        k: Mat3,
        d: &[f64],
        r: Mat3,
        t: [f64; 3],
        model_hint: ModelHint,
    ) -> Result<Camera, CameraError> {
        let name = name.into();
        let nonfinite = |field: &str| CameraError::NonFinite {
            camera: name.clone(),
            field: field.into(),
        };
        if !all_finite(k.iter().flatten()) {
            return Err(nonfinite("k"));
        }
        if !all_finite(d) {
            return Err(nonfinite("d"));
        }
        if k[1][0] != 0.0 || k[2] != [0.0, 0.0, 1.0] {
            return Err(CameraError::BadIntrinsicMatrix { camera: name, k });
        }
        let distortion = match (d.len(), model_hint) {
            (0, ModelHint::Auto | ModelHint::Pinhole) => Distortion::None,
            (4, ModelHint::Auto | ModelHint::Fisheye) => {
                Distortion::Fisheye([d[0], d[1], d[2], d[3]])
            }
            (4 | 5, ModelHint::Pinhole) | (5, ModelHint::Auto) => Distortion::RadTan {
                k1: d[0],
                k2: d[1],
                p1: d[2],
                p2: d[3],
                k3: d.get(4).copied().unwrap_or(0.0),
            },
            (len, hint) => {
                return Err(CameraError::BadDistortion {
                    camera: name,
                    len,
                    hint,
                })
            }
        };
        let cam = Camera {
            name,
            resolution,
            intrinsics: Intrinsics {
                fx: k[0][0],
                fy: k[1][1],
                cx: k[0][2],
                cy: k[1][2],
            },
            distortion,
            pose: Pose::Fixed(Extrinsics::new(r, t)),
        };
        cam.validate()?;
        Ok(cam)
    }

    /// Check all invariants (see [`Camera::from_kdrt`]; per-frame poses: equal lengths, strictly increasing
    /// frames, every rotation orthonormal).
    pub fn validate(&self) -> Result<(), CameraError> {
        let name = &self.name;
        let i = &self.intrinsics;
        if !all_finite(&[i.fx, i.fy, i.cx, i.cy]) {
            return Err(CameraError::NonFinite {
                camera: name.clone(),
                field: "intrinsics".into(),
            });
        }
        if !all_finite(&self.distortion.coefficients()) {
            return Err(CameraError::NonFinite {
                camera: name.clone(),
                field: "distortion".into(),
            });
        }
        if !(i.fx > 0.0 && i.fy > 0.0) {
            return Err(CameraError::BadFocal {
                camera: name.clone(),
                fx: i.fx,
                fy: i.fy,
            });
        }
        if self.resolution.contains(&0) {
            return Err(CameraError::BadResolution {
                camera: name.clone(),
                resolution: self.resolution,
            });
        }
        match &self.pose {
            Pose::Fixed(e) => e.validate(name, "r/t"),
            Pose::PerFrame { frames, extrinsics } => {
                let bad = |reason: String| CameraError::BadPerFrame {
                    camera: name.clone(),
                    reason,
                };
                if frames.len() != extrinsics.len() {
                    return Err(bad(format!(
                        "{} frames but {} extrinsics",
                        frames.len(),
                        extrinsics.len()
                    )));
                }
                if let Some(w) = frames.windows(2).position(|w| w[0] >= w[1]) {
                    return Err(bad(format!(
                        "frames must be strictly increasing, frames[{w}] = {} ≥ frames[{}] = {}",
                        frames[w],
                        w + 1,
                        frames[w + 1]
                    )));
                }
                extrinsics.iter().enumerate().try_for_each(|(j, e)| {
                    e.validate(name, &format!("extrinsics[{j}] (frame {})", frames[j]))
                })
            }
        }
    }

    /// Extrinsics at a video frame: the fixed pose for any frame, or the per-frame entry for exactly that
    /// frame (`None` if the frame is not listed).
    pub fn extrinsics_at(&self, frame: i64) -> Option<&Extrinsics> {
        match &self.pose {
            Pose::Fixed(e) => Some(e),
            Pose::PerFrame { frames, extrinsics } => frames
                .binary_search(&frame)
                .ok()
                .and_then(|i| extrinsics.get(i)),
        }
    }

    /// Project a camera-frame point to pixels; `None` if Z_c ≤ [`MIN_DEPTH`].
    #[inline]
    pub fn project_cam(&self, xc: [f64; 3]) -> Option<[f64; 2]> {
        if xc[2].is_nan() || xc[2] <= MIN_DEPTH {
            return None;
        }
        let iz = 1.0 / xc[2];
        let pd = self.distortion.distort([xc[0] * iz, xc[1] * iz]);
        Some(self.intrinsics.to_pixel(pd))
    }

    /// Project a world point with the given extrinsics to pixels; `None` if behind the camera
    /// (Z_c ≤ [`MIN_DEPTH`]).
    #[inline]
    pub fn project(&self, ext: &Extrinsics, xw: [f64; 3]) -> Option<[f64; 2]> {
        self.project_cam(ext.to_camera(xw))
    }

    /// Pixel and Jacobian d(u, v)/d(X_c) of a camera-frame point; `None` if Z_c ≤ [`MIN_DEPTH`].
    #[inline]
    pub fn project_cam_with_jacobian(&self, xc: [f64; 3]) -> Option<([f64; 2], [[f64; 3]; 2])> {
        if xc[2].is_nan() || xc[2] <= MIN_DEPTH {
            return None;
        }
        let iz = 1.0 / xc[2];
        let (a, b) = (xc[0] * iz, xc[1] * iz);
        let (pd, jd) = self.distortion.distort_with_jacobian([a, b]);
        let f = [self.intrinsics.fx, self.intrinsics.fy];
        // d(a, b)/dX_c = [[1/Z, 0, −a/Z], [0, 1/Z, −b/Z]]
        let mut j = [[0.0; 3]; 2];
        for i in 0..2 {
            let (g0, g1) = (f[i] * jd[i][0] * iz, f[i] * jd[i][1] * iz);
            j[i] = [g0, g1, -(g0 * a + g1 * b)];
        }
        Some((self.intrinsics.to_pixel(pd), j))
    }

    /// Pixel and analytic Jacobian d(u, v)/d(X_w) (= d/dX_c · R); `None` if behind the camera.
    /// Allocation-free; the solver's hot path.
    #[inline]
    pub fn project_with_jacobian(
        &self,
        ext: &Extrinsics,
        xw: [f64; 3],
    ) -> Option<([f64; 2], [[f64; 3]; 2])> {
        let (uv, jc) = self.project_cam_with_jacobian(ext.to_camera(xw))?;
        let r = &ext.r;
        let jw = jc.map(|row| {
            std::array::from_fn(|k| row[0] * r[0][k] + row[1] * r[1][k] + row[2] * r[2][k])
        });
        Some((uv, jw))
    }

    /// Generic-scalar projection of a camera-frame point (dual numbers for automatic derivatives, e.g.
    /// when the extrinsics themselves are variables); `None` if Re(Z_c) ≤ [`MIN_DEPTH`].
    pub fn project_cam_generic<T: DualNum<Primitive = f64> + Copy>(
        &self,
        xc: [T; 3],
    ) -> Option<[T; 2]> {
        if xc[2].re().is_nan() || xc[2].re() <= MIN_DEPTH {
            return None;
        }
        let iz = xc[2].recip();
        let pd = self.distortion.distort_generic([xc[0] * iz, xc[1] * iz]);
        let i = &self.intrinsics;
        Some([pd[0] * i.fx + i.cx, pd[1] * i.fy + i.cy])
    }

    /// Generic-scalar [`Camera::project`] of a world point.
    pub fn project_generic<T: DualNum<Primitive = f64> + Copy>(
        &self,
        ext: &Extrinsics,
        xw: [T; 3],
    ) -> Option<[T; 2]> {
        self.project_cam_generic(ext.to_camera_generic(xw))
    }

    /// Undistort a pixel to normalised camera coordinates (x, y) (the ray is (x, y, 1) in the camera
    /// frame); `None` if the inversion does not converge (see [`Distortion::undistort`]).
    pub fn undistort(&self, uv: [f64; 2]) -> Option<[f64; 2]> {
        self.distortion.undistort(self.intrinsics.from_pixel(uv))
    }

    /// The intrinsic matrix K.
    pub fn k_matrix(&self) -> Mat3 {
        self.intrinsics.k_matrix()
    }
}
