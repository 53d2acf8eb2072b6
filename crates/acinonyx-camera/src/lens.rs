//! Intrinsics and lens distortion: the map from normalised camera coordinates (a, b) = (X_c/Z_c, Y_c/Z_c)
//! to pixels, its analytic Jacobian, a generic-scalar version and its inverse (undistortion).
//!
//! Both models are written as `pixel = K · distort(a, b)`, with `distort` returning the distorted
//! normalised point; for the fisheye model that is `(θ_d / r)·(a, b)` (fte-reference.md §3.1), for the
//! rad-tan model `(x″, y″)` (§3.2).

use num_dual::DualNum;
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics in pixels (skew is not modelled, as in the AcinoSet NLP).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along x, px.
    pub fx: f64,
    /// Focal length along y, px.
    pub fy: f64,
    /// Principal point x, px (origin at the top-left pixel).
    pub cx: f64,
    /// Principal point y, px.
    pub cy: f64,
}

/// Lens distortion model with OpenCV's coefficient conventions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Distortion {
    /// OpenCV fisheye (Kannala–Brandt) `[k1, k2, k3, k4]`, as `cv2.fisheye.projectPoints`.
    Fisheye([f64; 4]),
    /// OpenCV radial–tangential, standard order `(k1, k2, p1, p2, k3)`, as `cv2.projectPoints`.
    RadTan {
        /// Radial r² coefficient.
        k1: f64,
        /// Radial r⁴ coefficient.
        k2: f64,
        /// Tangential coefficient p1.
        p1: f64,
        /// Tangential coefficient p2.
        p2: f64,
        /// Radial r⁶ coefficient.
        k3: f64,
    },
    /// Ideal pinhole.
    None,
}

/// Constant added under the fisheye root, r = √(a² + b² + ε) (the AcinoSet NLP's value). It keeps the
/// model smooth at the optical axis; the difference to OpenCV's special case r = 0 is far below 1e−6 px
/// except within ~1e−5 rad of the axis, where both give the principal point to ~1e−9 px.
pub const FISHEYE_R_EPS2: f64 = 1e-12;

/// Maximum Newton iterations of the undistortion.
const UNDISTORT_MAX_ITER: usize = 30;
/// Convergence tolerance of the undistortion (normalised units, ≈ 1e−9 px at f ≈ 1000 px).
const UNDISTORT_TOL: f64 = 1e-12;

/// 2×2 matrix, row-major.
pub type Mat2 = [[f64; 2]; 2];

impl Distortion {
    /// Distorted normalised point for the normalised point `p = (a, b)`.
    #[inline(always)]
    pub fn distort(&self, p: [f64; 2]) -> [f64; 2] {
        // Inlined, the unused Jacobian is optimised away (one implementation of each model).
        self.distort_with_jacobian(p).0
    }

    /// Distorted normalised point and its Jacobian `d(distorted)/d(a, b)` (row i = output i).
    // Forced inlining: without it LLVM was seen to keep an out-of-line call (48-byte result through memory)
    // on the `Camera::project` path.
    #[inline(always)]
    pub fn distort_with_jacobian(&self, p: [f64; 2]) -> ([f64; 2], Mat2) {
        let [a, b] = p;
        match *self {
            Distortion::Fisheye(k) => {
                let r2 = a * a + b * b + FISHEYE_R_EPS2;
                let r = r2.sqrt();
                let th = r.atan();
                let t2 = th * th;
                let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
                // dθ_d/dθ = 1 + 3k1θ² + 5k2θ⁴ + 7k3θ⁶ + 9k4θ⁸
                let dpoly = 1.0
                    + t2 * (3.0 * k[0] + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
                let thd = th * poly;
                let s = thd / r;
                // ds/dr = (θ_d'(θ)·θ'(r)·r − θ_d) / r², and dr/da = a/r: q = (ds/dr)/r.
                let q = (dpoly / (1.0 + r2) * r - thd) / (r2 * r);
                let j = [[s + q * a * a, q * a * b], [q * a * b, s + q * b * b]];
                ([s * a, s * b], j)
            }
            Distortion::RadTan { k1, k2, p1, p2, k3 } => {
                let r2 = a * a + b * b;
                let g = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
                let dg = k1 + r2 * (2.0 * k2 + r2 * 3.0 * k3); // dg/d(r²)
                let xd = a * g + 2.0 * p1 * a * b + p2 * (r2 + 2.0 * a * a);
                let yd = b * g + p1 * (r2 + 2.0 * b * b) + 2.0 * p2 * a * b;
                let cross = 2.0 * a * b * dg + 2.0 * p1 * a + 2.0 * p2 * b;
                let j = [
                    [g + 2.0 * a * a * dg + 2.0 * p1 * b + 6.0 * p2 * a, cross],
                    [cross, g + 2.0 * b * b * dg + 6.0 * p1 * b + 2.0 * p2 * a],
                ];
                ([xd, yd], j)
            }
            Distortion::None => (p, [[1.0, 0.0], [0.0, 1.0]]),
        }
    }

    /// [`Distortion::distort`] for any scalar implementing [`DualNum`] (dual numbers for automatic
    /// derivatives, or `f64`).
    pub fn distort_generic<T: DualNum<Primitive = f64> + Copy>(&self, p: [T; 2]) -> [T; 2] {
        let [a, b] = p;
        match *self {
            Distortion::Fisheye(k) => {
                let r = (a * a + b * b + FISHEYE_R_EPS2).sqrt();
                let th = r.atan();
                let t2 = th * th;
                let poly = (((t2 * k[3] + k[2]) * t2 + k[1]) * t2 + k[0]) * t2 + 1.0;
                let s = th * poly / r;
                [s * a, s * b]
            }
            Distortion::RadTan { k1, k2, p1, p2, k3 } => {
                let r2 = a * a + b * b;
                let g = ((r2 * k3 + k2) * r2 + k1) * r2 + 1.0;
                let ab = a * b;
                [
                    a * g + ab * (2.0 * p1) + (r2 + a * a * 2.0) * p2,
                    b * g + (r2 + b * b * 2.0) * p1 + ab * (2.0 * p2),
                ]
            }
            Distortion::None => p,
        }
    }

    /// Inverse of [`Distortion::distort`]: the normalised point (a, b) whose distorted image is `pd`.
    ///
    /// Fisheye: θ_d = |pd|, θ from θ_d(θ) by Newton (as OpenCV `fisheye.undistortPoints`, but without
    /// its clamp of θ_d to π/2, which would silently move valid extreme-angle points; instead the result must
    /// satisfy 0 ≤ θ < π/2), then (a, b) = pd·tan θ / θ_d. Rad-tan: 2-D Newton with the analytic Jacobian, started at
    /// `pd`. Returns `None` if the iteration does not converge to 1e−12 (normalised units), or if the
    /// solution is not on the monotone branch of the model (θ ∉ [0, π/2), or a singular Jacobian).
    pub fn undistort(&self, pd: [f64; 2]) -> Option<[f64; 2]> {
        if !(pd[0].is_finite() && pd[1].is_finite()) {
            return None;
        }
        match *self {
            Distortion::Fisheye(k) => {
                let thd = (pd[0] * pd[0] + pd[1] * pd[1]).sqrt();
                if thd < 1e-15 {
                    return Some(pd);
                }
                let mut th = thd;
                for _ in 0..UNDISTORT_MAX_ITER {
                    let t2 = th * th;
                    let poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
                    let dpoly = 1.0
                        + t2 * (3.0 * k[0]
                            + t2 * (5.0 * k[1] + t2 * (7.0 * k[2] + t2 * 9.0 * k[3])));
                    if dpoly <= 0.0 {
                        return None; // past the maximum of θ_d(θ): not invertible here
                    }
                    let step = (th * poly - thd) / dpoly;
                    th -= step;
                    if step.abs() < UNDISTORT_TOL {
                        if !(0.0..std::f64::consts::FRAC_PI_2).contains(&th) {
                            return None;
                        }
                        let scale = th.tan() / thd;
                        return Some([pd[0] * scale, pd[1] * scale]);
                    }
                }
                None
            }
            Distortion::RadTan { .. } => {
                let mut p = pd;
                for _ in 0..UNDISTORT_MAX_ITER {
                    let (d, j) = self.distort_with_jacobian(p);
                    let (ex, ey) = (d[0] - pd[0], d[1] - pd[1]);
                    let det = j[0][0] * j[1][1] - j[0][1] * j[1][0];
                    if det.is_nan() || det.abs() <= 1e-12 {
                        return None;
                    }
                    let dx = (j[1][1] * ex - j[0][1] * ey) / det;
                    let dy = (j[0][0] * ey - j[1][0] * ex) / det;
                    p = [p[0] - dx, p[1] - dy];
                    if dx.abs().max(dy.abs()) < UNDISTORT_TOL {
                        // Stay on the invertible branch: the Jacobian must keep its orientation.
                        return (det > 0.0 && p[0].is_finite() && p[1].is_finite()).then_some(p);
                    }
                }
                None
            }
            Distortion::None => Some(pd),
        }
    }

    /// Coefficients in OpenCV order: 4 (fisheye), 5 (rad-tan) or none.
    pub fn coefficients(&self) -> Vec<f64> {
        match *self {
            Distortion::Fisheye(k) => k.to_vec(),
            Distortion::RadTan { k1, k2, p1, p2, k3 } => vec![k1, k2, p1, p2, k3],
            Distortion::None => Vec::new(),
        }
    }
}

impl Intrinsics {
    /// The 3×3 intrinsic matrix K (zero skew).
    pub fn k_matrix(&self) -> [[f64; 3]; 3] {
        [
            [self.fx, 0.0, self.cx],
            [0.0, self.fy, self.cy],
            [0.0, 0.0, 1.0],
        ]
    }

    /// Pixel of a distorted normalised point.
    #[inline]
    pub fn to_pixel(&self, pd: [f64; 2]) -> [f64; 2] {
        [self.fx * pd[0] + self.cx, self.fy * pd[1] + self.cy]
    }

    /// Distorted normalised point of a pixel.
    #[inline]
    pub fn from_pixel(&self, uv: [f64; 2]) -> [f64; 2] {
        [(uv[0] - self.cx) / self.fx, (uv[1] - self.cy) / self.fy]
    }
}
