//! Straight-line subject filter for the `Best` tracker.
//!
//! A subject moving at constant velocity along a straight line at perpendicular distance d has
//! u = tan(φ − φ₀) linear in time. For the rig's passes (φ₀ = 0: lines perpendicular to the home
//! direction) u = x/d, so a constant-velocity model in u is *exact*, whereas a constant-acceleration
//! model in φ has to chase φ̈ = −2(v/d)²·u/(1 + u²)² through white jerk. The filter keeps [u, u̇, ü]
//! (constant acceleration in u, white jerk for speed changes and curves) and is fed the azimuth at
//! capture time, u(t − L) ≈ u − L·u̇ + ½L²·ü. Range is never needed (bearing-only): u is x/d.

use libm::{atan, cos, tan};

/// Largest |φ| accepted as a measurement (rad); tan φ is not usable near ±90°.
pub const MAX_AZIMUTH: f64 = 1.45;

/// Kalman filter on u = tan φ with state [u, u̇, ü].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFilter {
    /// State [u, u̇ (1/s), ü (1/s²)].
    pub x: [f64; 3],
    /// Covariance.
    pub p: [[f64; 3]; 3],
}

impl LineFilter {
    /// Filter at azimuth `phi` (rad) with azimuth rate `phi_dot` (rad/s); standard deviations of the
    /// azimuth (rad), of the azimuth rate (rad/s) and of ü (1/s²).
    pub fn new(phi: f64, phi_dot: f64, sd_phi: f64, sd_rate: f64, sd_acc: f64) -> Self {
        let phi = phi.clamp(-MAX_AZIMUTH, MAX_AZIMUTH);
        let sec2 = 1.0 / (cos(phi) * cos(phi));
        let (su, sud) = (sd_phi * sec2, sd_rate * sec2);
        Self {
            x: [tan(phi), phi_dot * sec2, 0.0],
            p: [
                [su * su, 0.0, 0.0],
                [0.0, sud * sud, 0.0],
                [0.0, 0.0, sd_acc * sd_acc],
            ],
        }
    }

    /// Propagate by `dt` (s) with white-jerk spectral density `q` (s⁻⁵).
    pub fn predict(&mut self, dt: f64, q: f64) {
        let f = [[1.0, dt, 0.5 * dt * dt], [0.0, 1.0, dt], [0.0, 0.0, 1.0]];
        let x = self.x;
        for (i, xi) in self.x.iter_mut().enumerate() {
            *xi = (0..3).map(|j| f[i][j] * x[j]).sum();
        }
        let fp: [[f64; 3]; 3] = core::array::from_fn(|i| {
            core::array::from_fn(|j| (0..3).map(|k| f[i][k] * self.p[k][j]).sum())
        });
        let (d2, d3) = (dt * dt, dt * dt * dt);
        let qm = [
            [d3 * d2 / 20.0, d2 * d2 / 8.0, d3 / 6.0],
            [d2 * d2 / 8.0, d3 / 3.0, d2 / 2.0],
            [d3 / 6.0, d2 / 2.0, dt],
        ];
        for i in 0..3 {
            for j in 0..3 {
                self.p[i][j] = (0..3).map(|k| fp[i][k] * f[j][k]).sum::<f64>() + q * qm[i][j];
            }
        }
    }

    /// Fuse an azimuth `phi_capture` (rad) observed `lag` s ago, with azimuth variance `r_phi` (rad²).
    /// Returns the normalised innovation squared (for gating diagnostics).
    pub fn update_delayed(&mut self, phi_capture: f64, lag: f64, r_phi: f64) -> f64 {
        let phi = phi_capture.clamp(-MAX_AZIMUTH, MAX_AZIMUTH);
        let z = tan(phi);
        let sec2 = 1.0 + z * z;
        let r = r_phi * sec2 * sec2;
        let h = [1.0, -lag, 0.5 * lag * lag];
        let ph: [f64; 3] = core::array::from_fn(|i| (0..3).map(|k| self.p[i][k] * h[k]).sum());
        let s = (0..3).map(|k| h[k] * ph[k]).sum::<f64>() + r;
        let y = z - (0..3).map(|k| h[k] * self.x[k]).sum::<f64>();
        let k: [f64; 3] = core::array::from_fn(|i| ph[i] / s);
        for (xi, ki) in self.x.iter_mut().zip(k) {
            *xi += ki * y;
        }
        // Standard form is fine in f64 for a 3-state filter: P −= K·(PH)ᵀ.
        for (row, ki) in self.p.iter_mut().zip(k) {
            for (v, phj) in row.iter_mut().zip(ph) {
                *v -= ki * phj;
            }
        }
        y * y / s
    }

    /// Predicted azimuth `lag` s ago and its variance (rad, rad²).
    pub fn predict_capture(&self, lag: f64) -> (f64, f64) {
        let h = [1.0, -lag, 0.5 * lag * lag];
        let u: f64 = (0..3).map(|k| h[k] * self.x[k]).sum();
        let var_u: f64 = (0..3)
            .map(|i| (0..3).map(|j| h[i] * self.p[i][j] * h[j]).sum::<f64>())
            .sum();
        let c = 1.0 + u * u;
        (atan(u), var_u / (c * c))
    }

    /// Azimuth, azimuth rate and azimuth acceleration (rad, rad/s, rad/s²) of the current state.
    pub fn azimuth(&self) -> (f64, f64, f64) {
        let [u, ud, udd] = self.x;
        let c = 1.0 + u * u;
        let phi = atan(u);
        let phi_d = ud / c;
        let phi_dd = (udd * c - 2.0 * u * ud * ud) / (c * c);
        (phi, phi_d, phi_dd)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_pass_is_tracked_exactly() {
        // 25 m/s at 10 m: u = 2.5·t. Detections every 0.1 s with a 0.1 s lag, no noise.
        let (v_d, lag, dt) = (2.5, 0.1, 0.02);
        let u_at = |t: f64| v_d * (t - 1.0);
        let mut lf = LineFilter::new(atan(u_at(0.0)), 0.0, 0.01, 2.0, 1.0);
        for k in 1..=100 {
            let t = k as f64 * dt;
            lf.predict(dt, 1.0);
            if k % 5 == 0 {
                lf.update_delayed(atan(u_at(t - lag)), lag, 1e-6);
            }
        }
        let t = 2.0;
        let (phi, phi_d, phi_dd) = lf.azimuth();
        let u = u_at(t);
        assert!((phi - atan(u)).abs() < 2e-3, "{phi} vs {}", atan(u));
        assert!((phi_d - v_d / (1.0 + u * u)).abs() < 0.02, "{phi_d}");
        let acc = -2.0 * v_d * v_d * u / ((1.0 + u * u) * (1.0 + u * u));
        assert!((phi_dd - acc).abs() < 0.1, "{phi_dd} vs {acc}");
    }

    #[test]
    fn azimuth_derivatives_match_finite_differences() {
        let lf = LineFilter {
            x: [0.7, 1.9, -0.4],
            p: [[0.0; 3]; 3],
        };
        let (phi, phi_d, phi_dd) = lf.azimuth();
        let at = |t: f64| atan(0.7 + 1.9 * t - 0.2 * t * t);
        let h = 1e-4;
        assert!((phi - at(0.0)).abs() < 1e-12);
        assert!((phi_d - (at(h) - at(-h)) / (2.0 * h)).abs() < 1e-6);
        assert!((phi_dd - (at(h) - 2.0 * at(0.0) + at(-h)) / (h * h)).abs() < 1e-4);
    }
}
