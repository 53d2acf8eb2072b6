//! Six-state extended Kalman filter for the motor angle θ and the subject azimuth φ.
//!
//! State order (as the firmware): `x = [θ̈, φ̈, θ̇, φ̇, θ, φ]` in rad/s², rad/s², rad/s, rad/s, rad, rad.
//! Fixed-size arrays only: no allocation, no `std`.

use libm::{cos, tan};

/// A 6-vector (state, or one row of a measurement matrix).
pub type Vec6 = [f64; 6];
/// A 6×6 matrix, row-major.
pub type Mat6 = [[f64; 6]; 6];

/// Index of the motor angular acceleration θ̈ (rad/s²).
pub const THETA_DD: usize = 0;
/// Index of the subject azimuth acceleration φ̈ (rad/s²).
pub const PHI_DD: usize = 1;
/// Index of the motor angular rate θ̇ (rad/s).
pub const THETA_D: usize = 2;
/// Index of the subject azimuth rate φ̇ (rad/s).
pub const PHI_D: usize = 3;
/// Index of the motor (camera) angle θ (rad).
pub const THETA: usize = 4;
/// Index of the subject azimuth φ (rad).
pub const PHI: usize = 5;

/// Filter constants. [`EkfParams::firmware`] reproduces the Teensy firmware exactly.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EkfParams {
    /// Filter period (s); 0.02 on the rig.
    pub dt: f64,
    /// Focal length of the detector camera (px).
    pub f_px: f64,
    /// State transition matrix.
    pub transition: Mat6,
    /// Process noise covariance.
    pub q: Mat6,
    /// Encoder measurement variance (rad²); 1e-6 in the firmware, 1e-4 in the paper.
    pub r_encoder: f64,
    /// Detection measurement variance (px²); 25 on the rig.
    pub r_pixel: f64,
    /// Variance of the azimuth pseudo-observation (rad²); (π/4)² on the rig.
    pub r_pseudo: f64,
    /// θ and φ are clamped to ±`angle_limit` (rad) after every update; π/3 on the rig.
    pub angle_limit: f64,
    /// Initial state.
    pub x0: Vec6,
    /// Diagonal of the initial covariance.
    pub p0_diag: Vec6,
}

/// Jerk standard deviation σ_j used by the firmware ("max jerk").
pub const FIRMWARE_SIGMA_JERK: f64 = 0.4110;

impl EkfParams {
    /// The firmware's constants (first-order F, its diagonal Q, R, P0, x0, ±π/3 clamps) for focal length `f_px`.
    pub fn firmware(f_px: f64) -> Self {
        let dt = 0.02;
        let s2 = FIRMWARE_SIGMA_JERK * FIRMWARE_SIGMA_JERK;
        let pi3 = core::f64::consts::FRAC_PI_3;
        let mut q = [[0.0; 6]; 6];
        let qd = [
            0.25 * dt * dt * dt * dt * s2,
            0.25 * dt * dt * dt * dt * s2,
            dt * dt * s2,
            dt * dt * s2,
            10.0 * dt * dt * s2,
            10.0 * dt * dt * s2,
        ];
        for (i, v) in qd.iter().enumerate() {
            q[i][i] = *v;
        }
        let pi4 = core::f64::consts::FRAC_PI_4;
        Self {
            dt,
            f_px,
            transition: transition(dt, false),
            q,
            r_encoder: 1e-6,
            r_pixel: 25.0,
            r_pseudo: pi4 * pi4,
            angle_limit: pi3,
            x0: [0.0, 0.0, 0.0, 0.5, 0.0, 0.0],
            p0_diag: [
                1e-6 / (dt * dt),
                pi3 * pi3 / (dt * dt),
                1e-6 / dt,
                pi3 * pi3 / dt,
                1e-6,
                pi3 * pi3,
            ],
        }
    }
}

/// Constant-acceleration transition for period `dt`. `second_order = false` is the firmware's F
/// (the ½dt² terms are commented out there); `true` adds them.
pub fn transition(dt: f64, second_order: bool) -> Mat6 {
    let mut f = identity();
    f[THETA_D][THETA_DD] = dt;
    f[PHI_D][PHI_DD] = dt;
    f[THETA][THETA_D] = dt;
    f[PHI][PHI_D] = dt;
    if second_order {
        f[THETA][THETA_DD] = 0.5 * dt * dt;
        f[PHI][PHI_DD] = 0.5 * dt * dt;
    }
    f
}

/// Discrete white-jerk process noise (jerk spectral densities `q_theta`, `q_phi` in rad² s⁻⁵) for period `dt`.
pub fn white_jerk_q(dt: f64, q_theta: f64, q_phi: f64) -> Mat6 {
    let mut q = [[0.0; 6]; 6];
    // Per axis, order (acc, vel, pos).
    let blk = [
        [dt, dt * dt / 2.0, dt * dt * dt / 6.0],
        [dt * dt / 2.0, dt * dt * dt / 3.0, dt * dt * dt * dt / 8.0],
        [
            dt * dt * dt / 6.0,
            dt * dt * dt * dt / 8.0,
            dt * dt * dt * dt * dt / 20.0,
        ],
    ];
    for (axis, qa) in [(0usize, q_theta), (1usize, q_phi)] {
        let idx = [axis, axis + 2, axis + 4];
        for a in 0..3 {
            for b in 0..3 {
                q[idx[a]][idx[b]] = qa * blk[a][b];
            }
        }
    }
    q
}

/// Detection measurement h(x) = f·tan(θ − φ) (px), equal to the detector's `640 − c_x`.
pub fn h_detection(x: &Vec6, f_px: f64) -> f64 {
    f_px * tan(x[THETA] - x[PHI])
}

/// Row of the measurement Jacobian ∂h/∂x for [`h_detection`].
pub fn jacobian_detection(x: &Vec6, f_px: f64) -> Vec6 {
    let c = cos(x[THETA] - x[PHI]);
    let g = f_px / (c * c);
    let mut h = [0.0; 6];
    h[THETA] = g;
    h[PHI] = -g;
    h
}

/// Unit row selecting state `i`.
pub fn unit_row(i: usize) -> Vec6 {
    let mut h = [0.0; 6];
    h[i] = 1.0;
    h
}

/// The filter: state, covariance and constants.
#[derive(Clone, Copy, Debug)]
pub struct Ekf {
    /// State estimate `[θ̈, φ̈, θ̇, φ̇, θ, φ]`.
    pub x: Vec6,
    /// State covariance.
    pub p: Mat6,
    /// Constants.
    pub params: EkfParams,
}

impl Ekf {
    /// Filter at its initial state `params.x0`, covariance `diag(params.p0_diag)`.
    pub fn new(params: EkfParams) -> Self {
        let mut p = [[0.0; 6]; 6];
        for (i, v) in params.p0_diag.iter().enumerate() {
            p[i][i] = *v;
        }
        Self {
            x: params.x0,
            p,
            params,
        }
    }

    /// Prediction x ← F·x, P ← F·P·Fᵀ + Q.
    pub fn predict(&mut self) {
        let f = &self.params.transition;
        self.x = mat_vec(f, &self.x);
        let fp = mat_mul(f, &self.p);
        let mut p = mat_mul_bt(&fp, f);
        for (row, qrow) in p.iter_mut().zip(self.params.q.iter()) {
            for (v, q) in row.iter_mut().zip(qrow.iter()) {
                *v += q;
            }
        }
        self.p = p;
    }

    /// Scalar update with row `h`, innovation `y` and variance `r`. Returns the innovation variance.
    pub fn update1(&mut self, h: &Vec6, y: f64, r: f64) -> f64 {
        let ph = mat_vec(&self.p, h); // P·hᵀ (P symmetric)
        let s = dot(h, &ph) + r;
        let mut k = [0.0; 6];
        for i in 0..6 {
            k[i] = ph[i] / s;
            self.x[i] += k[i] * y;
        }
        // P ← P − K·(H·P), H·P = (P·Hᵀ)ᵀ
        for (i, prow) in self.p.iter_mut().enumerate() {
            for (j, v) in prow.iter_mut().enumerate() {
                *v -= k[i] * ph[j];
            }
        }
        s
    }

    /// Two-row update with rows `h`, innovations `y` and diagonal variances `r`; S is inverted in closed form.
    /// Returns the innovation covariance S.
    pub fn update2(&mut self, h: &[Vec6; 2], y: &[f64; 2], r: &[f64; 2]) -> [[f64; 2]; 2] {
        let ph = [mat_vec(&self.p, &h[0]), mat_vec(&self.p, &h[1])]; // columns of P·Hᵀ
        let s = [
            [dot(&h[0], &ph[0]) + r[0], dot(&h[0], &ph[1])],
            [dot(&h[1], &ph[0]), dot(&h[1], &ph[1]) + r[1]],
        ];
        let det = s[0][0] * s[1][1] - s[0][1] * s[1][0];
        let si = [
            [s[1][1] / det, -s[0][1] / det],
            [-s[1][0] / det, s[0][0] / det],
        ];
        let mut k = [[0.0; 2]; 6];
        for (i, ki) in k.iter_mut().enumerate() {
            for (c, kic) in ki.iter_mut().enumerate() {
                *kic = ph[0][i] * si[0][c] + ph[1][i] * si[1][c];
            }
            self.x[i] += ki[0] * y[0] + ki[1] * y[1];
        }
        for (i, prow) in self.p.iter_mut().enumerate() {
            for (j, v) in prow.iter_mut().enumerate() {
                *v -= k[i][0] * ph[0][j] + k[i][1] * ph[1][j];
            }
        }
        s
    }

    /// Encoder + detection update: z = [θ_enc (rad), pix (px, = 640 − c_x)], h = [θ, f·tan(θ − φ)].
    pub fn update_detection(&mut self, theta_enc: f64, pix: f64) {
        let f = self.params.f_px;
        let h = [unit_row(THETA), jacobian_detection(&self.x, f)];
        let y = [theta_enc - self.x[THETA], pix - h_detection(&self.x, f)];
        self.update2(&h, &y, &[self.params.r_encoder, self.params.r_pixel]);
        self.clamp_angles();
    }

    /// Encoder-only update z = θ_enc.
    pub fn update_encoder(&mut self, theta_enc: f64) {
        let y = theta_enc - self.x[THETA];
        self.update1(&unit_row(THETA), y, self.params.r_encoder);
        self.clamp_angles();
    }

    /// Encoder update plus the pseudo-observation "φ = `phi_obs`" with variance `r_pseudo`.
    /// The firmware passes the predicted θ̂ (subject assumed at the image centre); the paper's reading passes 0
    /// (home direction).
    pub fn update_encoder_pseudo(&mut self, theta_enc: f64, phi_obs: f64) {
        let h = [unit_row(THETA), unit_row(PHI)];
        let y = [theta_enc - self.x[THETA], phi_obs - self.x[PHI]];
        self.update2(&h, &y, &[self.params.r_encoder, self.params.r_pseudo]);
        self.clamp_angles();
    }

    /// Encoder update plus a delayed absolute azimuth measurement: `phi_capture` is the subject azimuth at
    /// `lag` seconds before now (camera angle at capture − atan(pix/f)), modelled as
    /// φ(t − L) ≈ φ − L·φ̇ + ½L²·φ̈ with variance `r_phi` (rad²).
    pub fn update_delayed_azimuth(
        &mut self,
        theta_enc: f64,
        phi_capture: f64,
        lag: f64,
        r_phi: f64,
    ) {
        let mut row = [0.0; 6];
        row[PHI] = 1.0;
        row[PHI_D] = -lag;
        row[PHI_DD] = 0.5 * lag * lag;
        let pred = dot(&row, &self.x);
        let h = [unit_row(THETA), row];
        let y = [theta_enc - self.x[THETA], phi_capture - pred];
        self.update2(&h, &y, &[self.params.r_encoder, r_phi]);
        self.clamp_angles();
    }

    /// Clamp θ and φ to ±`angle_limit` (the firmware does this after every update).
    pub fn clamp_angles(&mut self) {
        let l = self.params.angle_limit;
        self.x[THETA] = self.x[THETA].clamp(-l, l);
        self.x[PHI] = self.x[PHI].clamp(-l, l);
    }
}

fn identity() -> Mat6 {
    let mut m = [[0.0; 6]; 6];
    for (i, row) in m.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    m
}

fn dot(a: &Vec6, b: &Vec6) -> f64 {
    a.iter().zip(b.iter()).map(|(x, y)| x * y).sum()
}

fn mat_vec(m: &Mat6, v: &Vec6) -> Vec6 {
    let mut out = [0.0; 6];
    for (o, row) in out.iter_mut().zip(m.iter()) {
        *o = dot(row, v);
    }
    out
}

fn mat_mul(a: &Mat6, b: &Mat6) -> Mat6 {
    let mut out = [[0.0; 6]; 6];
    for i in 0..6 {
        for k in 0..6 {
            let aik = a[i][k];
            if aik != 0.0 {
                for j in 0..6 {
                    out[i][j] += aik * b[k][j];
                }
            }
        }
    }
    out
}

/// a · bᵀ
fn mat_mul_bt(a: &Mat6, b: &Mat6) -> Mat6 {
    let mut out = [[0.0; 6]; 6];
    for i in 0..6 {
        for j in 0..6 {
            out[i][j] = dot(&a[i], &b[j]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_finite_differences() {
        let f = 948.8390198482;
        for &(th, ph) in &[(0.0, 0.0), (0.3, -0.2), (-0.9, 0.4), (1.0, 0.95)] {
            let x = [0.1, -0.2, 0.3, 0.4, th, ph];
            let jac = jacobian_detection(&x, f);
            for i in 0..6 {
                let e = 1e-6;
                let mut xp = x;
                let mut xm = x;
                xp[i] += e;
                xm[i] -= e;
                let fd = (h_detection(&xp, f) - h_detection(&xm, f)) / (2.0 * e);
                let tol = 1e-5 * (1.0 + fd.abs());
                assert!(
                    (fd - jac[i]).abs() < tol,
                    "state {i}: fd {fd} vs analytic {}",
                    jac[i]
                );
            }
        }
    }

    #[test]
    fn firmware_constants_match_reference() {
        let p = EkfParams::firmware(1969.717464);
        let want = [6.757e-9, 6.757e-9, 6.757e-5, 6.757e-5, 6.757e-4, 6.757e-4];
        for (i, w) in want.iter().enumerate() {
            assert!((p.q[i][i] - w).abs() / w < 1e-3, "Q[{i}] = {}", p.q[i][i]);
        }
        assert!((p.r_pseudo - 0.6168502750680849).abs() < 1e-12);
        // First-order F: position update ignores acceleration.
        assert_eq!(p.transition[THETA][THETA_DD], 0.0);
        assert_eq!(p.transition[THETA][THETA_D], 0.02);
    }

    #[test]
    fn sign_convention_subject_right_of_centre_is_negative_pix() {
        // φ > θ: subject right of centre, c_x > 640, pix = 640 − c_x < 0.
        let x = [0.0, 0.0, 0.0, 0.0, 0.0, 0.1];
        assert!(h_detection(&x, 948.8) < 0.0);
    }

    #[test]
    fn detection_update_moves_azimuth_towards_measurement() {
        let f = 948.8;
        let mut ekf = Ekf::new(EkfParams::firmware(f));
        ekf.x[PHI_D] = 0.0;
        let phi_true: f64 = 0.2;
        for _ in 0..20 {
            ekf.predict();
            ekf.update_detection(0.0, f * tan(-phi_true));
        }
        assert!((ekf.x[PHI] - phi_true).abs() < 0.01, "phi = {}", ekf.x[PHI]);
        assert!(ekf.x[THETA].abs() < 1e-3);
    }

    #[test]
    fn delayed_update_recovers_moving_azimuth() {
        let dt = 0.02;
        let mut params = EkfParams::firmware(948.8);
        params.transition = transition(dt, true);
        params.q = white_jerk_q(dt, 1.0, 50.0);
        params.x0 = [0.0; 6];
        let mut ekf = Ekf::new(params);
        let rate = 0.5;
        let lag = 0.1;
        for k in 1..=100 {
            let t = k as f64 * dt;
            ekf.predict();
            if k % 5 == 0 {
                ekf.update_delayed_azimuth(0.0, rate * (t - lag) - 0.5, lag, 1e-5);
            } else {
                ekf.update_encoder(0.0);
            }
        }
        let t = 100.0 * dt;
        assert!(
            (ekf.x[PHI] - (rate * t - 0.5)).abs() < 0.01,
            "phi {}",
            ekf.x[PHI]
        );
        assert!(
            (ekf.x[PHI_D] - rate).abs() < 0.05,
            "phi_dot {}",
            ekf.x[PHI_D]
        );
    }
}
