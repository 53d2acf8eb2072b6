//! Full-state-feedback (FSF) motor controller with an integral state, current limit and anti-windup.
//!
//! Paper law (reference r enters only through the integrator):
//! `i = k_Int·∫(r − θ)dt − k_Pos·θ − k_Vel·θ̇`, `|i| ≤ i_max`; the integral is not accumulated on a step
//! whose previous output saturated. With a current-driven inertia θ̈ = b·i the closed loop is
//! `s³ + b·k_Vel·s² + b·k_Pos·s + b·k_Int = 0` ([`closed_loop_polynomial`]).

use libm::{atan2, cbrt, cos, sqrt};

/// Controller gains (A/rad, A·s/rad, A/(rad·s)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FsfGains {
    /// Position gain k_Pos (A/rad).
    pub k_pos: f64,
    /// Velocity gain k_Vel (A·s/rad).
    pub k_vel: f64,
    /// Integral gain k_Int (A/(rad·s)).
    pub k_int: f64,
}

impl FsfGains {
    /// The paper's gain set ("current best, old → GoPros"): 6.0918 / 0.9208 / 14.6307.
    pub const PAPER: Self = Self {
        k_pos: 6.0918,
        k_vel: 0.9208,
        k_int: 14.6307,
    };
    /// The set active in the public firmware source ("new (with thia lenses)"): 4.448 / 0.5792 / 12.1221.
    pub const FIRMWARE_ACTIVE: Self = Self {
        k_pos: 4.448,
        k_vel: 0.5792,
        k_int: 12.1221,
    };

    /// Gains placing all three closed-loop poles at `−pole` (rad/s) for plant gain `b`:
    /// (s + p)³ = s³ + 3p·s² + 3p²·s + p³ ⇒ k_Vel = 3p/b, k_Pos = 3p²/b, k_Int = p³/b.
    pub fn triple_pole(pole: f64, b: f64) -> Self {
        Self {
            k_pos: 3.0 * pole * pole / b,
            k_vel: 3.0 * pole / b,
            k_int: pole * pole * pole / b,
        }
    }

    /// The firmware defect: the gains are declared `int`, so each is truncated towards zero
    /// (paper set → 6 / 0 / 14: no velocity feedback at all).
    pub fn int_truncated(self) -> Self {
        Self {
            k_pos: libm::trunc(self.k_pos),
            k_vel: libm::trunc(self.k_vel),
            k_int: libm::trunc(self.k_int),
        }
    }
}

/// Coefficients `[a2, a1, a0]` of the continuous closed loop `s³ + a2·s² + a1·s + a0` for plant gain `b`
/// (rad s⁻² A⁻¹): `[b·k_Vel, b·k_Pos, b·k_Int]`.
pub fn closed_loop_polynomial(g: &FsfGains, b: f64) -> [f64; 3] {
    [b * g.k_vel, b * g.k_pos, b * g.k_int]
}

/// A complex number `re + j·im` (only what the pole computation needs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Complex {
    /// Real part.
    pub re: f64,
    /// Imaginary part.
    pub im: f64,
}

/// Roots of the monic cubic `s³ + a2·s² + a1·s + a0` (real coefficients), by the trigonometric /
/// Cardano formulas. Real roots have `im == 0`; ordering: real root(s) first.
pub fn cubic_roots(a2: f64, a1: f64, a0: f64) -> [Complex; 3] {
    // Depressed cubic t³ + p·t + q with s = t − a2/3.
    let shift = a2 / 3.0;
    let p = a1 - a2 * a2 / 3.0;
    let q = 2.0 * a2 * a2 * a2 / 27.0 - a2 * a1 / 3.0 + a0;
    let disc = q * q / 4.0 + p * p * p / 27.0;
    let re = |v: f64| Complex { re: v, im: 0.0 };
    if disc > 0.0 {
        let sd = sqrt(disc);
        let u = cbrt(-q / 2.0 + sd);
        let v = cbrt(-q / 2.0 - sd);
        let t1 = u + v;
        let real = -(u + v) / 2.0 - shift;
        let imag = (u - v) * sqrt(3.0) / 2.0;
        [
            re(t1 - shift),
            Complex { re: real, im: imag },
            Complex {
                re: real,
                im: -imag,
            },
        ]
    } else {
        // Three real roots (p ≤ 0).
        let m = 2.0 * sqrt(-p / 3.0);
        let arg = if m == 0.0 {
            0.0
        } else {
            (3.0 * q / (p * m)).clamp(-1.0, 1.0)
        };
        let th = atan2(sqrt(1.0 - arg * arg), arg) / 3.0;
        let two_pi_3 = 2.0 * core::f64::consts::PI / 3.0;
        [
            re(m * cos(th) - shift),
            re(m * cos(th - two_pi_3) - shift),
            re(m * cos(th - 2.0 * two_pi_3) - shift),
        ]
    }
}

/// Controller output of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput {
    /// Commanded motor current after the limit (A).
    pub current: f64,
    /// Whether the unlimited command exceeded the limit on this step.
    pub saturated: bool,
}

/// Reference feed-forward for [`FsfController::step_tracking`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Feedforward {
    /// Reference rate ṙ (rad/s).
    pub r_dot: f64,
    /// Reference acceleration r̈ (rad/s²).
    pub r_ddot: f64,
    /// Nominal plant gain b̂ (rad s⁻² A⁻¹) used to turn r̈ into current.
    pub plant_gain: f64,
}

/// Parameters of [`FsfController::step_ptos`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PtosParams {
    /// Position-error gain of the approach rate (1/s).
    pub k_e: f64,
    /// Rate-loop gain (1/s).
    pub k_v: f64,
    /// Fraction of the available acceleration used for braking (0..1).
    pub alpha: f64,
    /// Integral gain (A/(rad·s)).
    pub k_int: f64,
    /// Integrate only when |e| is below this (rad).
    pub integrate_within: f64,
}

impl Default for PtosParams {
    fn default() -> Self {
        Self {
            k_e: 10.0,
            k_v: 25.0,
            alpha: 0.7,
            k_int: 2.0,
            integrate_within: 0.05,
        }
    }
}

/// FSF controller state (integral and the anti-windup flag).
#[derive(Clone, Copy, Debug)]
pub struct FsfController {
    /// Gains.
    pub gains: FsfGains,
    /// Current limit (A); 1.5 on the rig.
    pub current_limit: f64,
    /// Integration step (s); 0.02 on the rig.
    pub dt: f64,
    /// ∫(r − θ)dt (rad·s).
    pub integral: f64,
    /// Whether the previous step saturated (anti-windup flag).
    pub prev_saturated: bool,
}

impl FsfController {
    /// Controller with zero integral.
    pub fn new(gains: FsfGains, current_limit: f64, dt: f64) -> Self {
        Self {
            gains,
            current_limit,
            dt,
            integral: 0.0,
            prev_saturated: false,
        }
    }

    /// The firmware/paper law `i = k_Int·∫(r − θ) − k_Pos·θ − k_Vel·θ̇`.
    pub fn step(&mut self, reference: f64, theta: f64, theta_dot: f64) -> ControlOutput {
        self.integrate(reference - theta);
        let g = self.gains;
        let raw = g.k_int * self.integral - g.k_pos * theta - g.k_vel * theta_dot;
        self.limit(raw)
    }

    /// Tracking law with the same error dynamics plus feed-forward:
    /// `i = k_Int·∫e + k_Pos·e + k_Vel·(ṙ − θ̇) + r̈/b̂`, `e = r − θ`.
    /// With a perfect reference and b̂ = b the error obeys the same characteristic polynomial as the paper
    /// law but ramps and parabolas are tracked without lag.
    pub fn step_tracking(
        &mut self,
        reference: f64,
        ff: Feedforward,
        theta: f64,
        theta_dot: f64,
    ) -> ControlOutput {
        let e = reference - theta;
        self.integrate(e);
        let g = self.gains;
        let raw = g.k_int * self.integral
            + g.k_pos * e
            + g.k_vel * (ff.r_dot - theta_dot)
            + ff.r_ddot / ff.plant_gain;
        self.limit(raw)
    }

    /// Proximate-time-optimal tracking law used by the `Best` mode. The desired camera rate is the
    /// reference rate plus an approach rate `min(k_e·|e|, √(2·α·A·|e|))·sgn e` (linear near the target,
    /// braking-limited far from it, A = b̂·i_max − |r̈|), capped so that the camera can always stop
    /// (with deceleration α·b̂·i_max) before ±`travel_limit`. Current:
    /// `i = (r̈ + k_v·(v_des − θ̇))/b̂ + k_Int·∫e` with the integral accumulated only near the target
    /// (|e| < `PtosParams::integrate_within`) and not after a saturated step.
    pub fn step_ptos(
        &mut self,
        reference: f64,
        ff: Feedforward,
        theta: f64,
        theta_dot: f64,
        p: &PtosParams,
        travel_limit: f64,
    ) -> ControlOutput {
        let b = ff.plant_gain;
        let a_max = b * self.current_limit;
        let e = reference - theta;
        let a_avail = (a_max - libm::fabs(ff.r_ddot)).max(0.2 * a_max);
        let ae = libm::fabs(e);
        let approach = (p.k_e * ae).min(sqrt(2.0 * p.alpha * a_avail * ae));
        let mut v_des = ff.r_dot + libm::copysign(approach, e);
        let brake = 2.0 * p.alpha * a_max;
        let v_hi = sqrt(brake * (travel_limit - theta).max(0.0));
        let v_lo = -sqrt(brake * (travel_limit + theta).max(0.0));
        v_des = v_des.clamp(v_lo, v_hi);
        if ae < p.integrate_within {
            self.integrate(e);
        }
        let raw = (ff.r_ddot + p.k_v * (v_des - theta_dot)) / b + p.k_int * self.integral;
        self.limit(raw)
    }

    fn integrate(&mut self, e: f64) {
        if !self.prev_saturated {
            self.integral += e * self.dt;
        }
    }

    fn limit(&mut self, raw: f64) -> ControlOutput {
        let l = self.current_limit;
        let saturated = !(-l..=l).contains(&raw);
        self.prev_saturated = saturated;
        ControlOutput {
            current: raw.clamp(-l, l),
            saturated,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// Closed-loop matrix of (θ, θ̇, z = ∫(r − θ)) with θ̈ = b·i, built by probing the controller code itself.
    fn probed_closed_loop(g: FsfGains, b: f64) -> [[f64; 3]; 3] {
        // i is linear in (θ, θ̇, z): probe with unit states (no saturation, r = 0, dt → 0).
        let probe = |theta: f64, theta_dot: f64, z: f64| {
            let mut c = FsfController::new(g, f64::INFINITY, 0.0);
            c.integral = z;
            c.step(0.0, theta, theta_dot).current
        };
        let (ci_th, ci_thd, ci_z) = (
            probe(1.0, 0.0, 0.0),
            probe(0.0, 1.0, 0.0),
            probe(0.0, 0.0, 1.0),
        );
        [
            [0.0, 1.0, 0.0],
            [b * ci_th, b * ci_thd, b * ci_z],
            [-1.0, 0.0, 0.0],
        ]
    }

    fn char_poly3(a: &[[f64; 3]; 3]) -> [f64; 3] {
        let tr = a[0][0] + a[1][1] + a[2][2];
        let m2 = a[0][0] * a[1][1] - a[0][1] * a[1][0] + a[0][0] * a[2][2] - a[0][2] * a[2][0]
            + a[1][1] * a[2][2]
            - a[1][2] * a[2][1];
        let det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
        [-tr, m2, -det]
    }

    #[test]
    fn closed_loop_poles_paper_gains_b19_5() {
        let b = 19.5;
        let g = FsfGains::PAPER;
        let probed = char_poly3(&probed_closed_loop(g, b));
        let analytic = closed_loop_polynomial(&g, b);
        for i in 0..3 {
            assert!(
                close(probed[i], analytic[i], 1e-9),
                "coef {i}: {probed:?} vs {analytic:?}"
            );
        }
        let r = cubic_roots(analytic[0], analytic[1], analytic[2]);
        // Reference table: −5.85 ± 3.37j, −6.26.
        assert!(close(r[0].re, -6.26, 0.01) && r[0].im == 0.0, "{r:?}");
        assert!(
            close(r[1].re, -5.85, 0.01) && close(r[1].im.abs(), 3.37, 0.01),
            "{r:?}"
        );
        // Roots satisfy the polynomial.
        for z in r {
            let (re, im) = (z.re, z.im);
            // s² and s³ in complex arithmetic.
            let (s2r, s2i) = (re * re - im * im, 2.0 * re * im);
            let (s3r, s3i) = (s2r * re - s2i * im, s2r * im + s2i * re);
            let pr = s3r + analytic[0] * s2r + analytic[1] * re + analytic[2];
            let pi = s3i + analytic[0] * s2i + analytic[1] * im;
            assert!(pr.abs() < 1e-6 && pi.abs() < 1e-6);
        }
    }

    #[test]
    fn truncated_gains_are_unstable() {
        let g = FsfGains::PAPER.int_truncated();
        assert_eq!((g.k_pos, g.k_vel, g.k_int), (6.0, 0.0, 14.0));
        let a = closed_loop_polynomial(&g, 19.5);
        let r = cubic_roots(a[0], a[1], a[2]);
        // Reference table: +1.12 ± 10.99j, −2.24.
        assert!(close(r[0].re, -2.24, 0.01), "{r:?}");
        assert!(
            close(r[1].re, 1.12, 0.01) && close(r[1].im.abs(), 10.99, 0.01),
            "{r:?}"
        );
    }

    #[test]
    fn other_reference_poles() {
        let g = FsfGains::PAPER;
        let a = closed_loop_polynomial(&g, 10.0);
        let r = cubic_roots(a[0], a[1], a[2]);
        assert!(
            close(r[0].re, -3.59, 0.01) && close(r[1].re, -2.81, 0.01),
            "{r:?}"
        );
        let a = closed_loop_polynomial(&g, 40.0);
        let r = cubic_roots(a[0], a[1], a[2]);
        assert!(
            close(r[0].re, -29.2, 0.05) && close(r[1].im.abs(), 2.32, 0.01),
            "{r:?}"
        );
    }

    #[test]
    fn triple_pole_placement() {
        let g = FsfGains::triple_pole(10.0, 19.5);
        let a = closed_loop_polynomial(&g, 19.5);
        for z in cubic_roots(a[0], a[1], a[2]) {
            assert!(close(z.re, -10.0, 1e-3) && z.im.abs() < 1e-3, "{z:?}");
        }
    }

    #[test]
    fn ptos_brakes_before_the_travel_limit() {
        // Camera at 50° moving at 6 rad/s towards the 60° limit, reference beyond it: full braking.
        let mut c = FsfController::new(FsfGains::PAPER, 1.5, 0.02);
        let ff = Feedforward {
            r_dot: 2.5,
            r_ddot: 0.0,
            plant_gain: 19.5,
        };
        let lim = core::f64::consts::FRAC_PI_3;
        let o = c.step_ptos(
            lim,
            ff,
            50f64.to_radians(),
            6.0,
            &PtosParams::default(),
            lim,
        );
        assert_eq!(o.current, -1.5);
        // Small error, matching rate: small corrective current towards the target.
        let o = c.step_ptos(0.01, ff, 0.0, 2.5, &PtosParams::default(), lim);
        assert!(o.current > 0.0 && o.current < 0.5, "{o:?}");
    }

    #[test]
    fn three_real_roots() {
        // (s+1)(s+2)(s+3) = s³ + 6s² + 11s + 6
        let r = cubic_roots(6.0, 11.0, 6.0);
        let mut v = [r[0].re, r[1].re, r[2].re];
        v.sort_by(|a, b| a.partial_cmp(b).unwrap());
        assert!(close(v[0], -3.0, 1e-9) && close(v[1], -2.0, 1e-9) && close(v[2], -1.0, 1e-9));
    }

    #[test]
    fn anti_windup_skips_integration_after_saturation() {
        let g = FsfGains::PAPER;
        let mut c = FsfController::new(g, 1.5, 0.02);
        // A small error: the step integrates and the output is the unlimited law.
        let o = c.step(0.01, 0.0, 0.0);
        assert_eq!(c.integral, 0.01 * 0.02);
        assert_eq!(o.current, g.k_int * 0.01 * 0.02);
        assert!(!o.saturated && !c.prev_saturated);
        // A huge error: this step still integrates (the previous one did not saturate), and its
        // raw command k_Int·∫e − k_Pos·θ = 14.63·0.0402 + 6.09 ≈ 6.68 A is limited to 1.5 A.
        let o = c.step(1.0, -1.0, 0.0);
        assert_eq!(c.integral, 0.01 * 0.02 + 2.0 * 0.02);
        assert_eq!(
            (o.current, o.saturated, c.prev_saturated),
            (1.5, true, true)
        );
        // After the saturated step the integral stays, and the output stays limited.
        let before = c.integral;
        let o = c.step(1.0, -1.0, 0.0);
        assert_eq!(
            c.integral, before,
            "integral must not grow after a saturated step"
        );
        assert_eq!((o.current, o.saturated), (1.5, true));
        // Negative saturation is limited to −1.5 A.
        let o = c.step(-1.0, 1.0, 0.0);
        assert_eq!((o.current, o.saturated), (-1.5, true));
        assert_eq!(c.integral, before);
        // Back inside the limit: the step after the last saturated one still skips, the next integrates.
        let o = c.step(0.0, 0.0, 0.0);
        assert!(!o.saturated);
        assert_eq!(c.integral, before);
        c.step(0.5, 0.0, 0.0);
        assert_eq!(c.integral, before + 0.5 * 0.02);
    }
}
