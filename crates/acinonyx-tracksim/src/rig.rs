//! Rig hardware models: motor (current-driven inertia), encoder, speed sense, PWM current command,
//! and the detector.

use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::Serialize;
use std::f64::consts::PI;

/// Motor and drive parameters. The plant gain b = N·K_t/J is not public; 19.5 rad s⁻² A⁻¹ is an inference.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct MotorParams {
    /// Plant gain b (rad s⁻² A⁻¹): θ̈ = b·i − friction.
    pub plant_gain: f64,
    /// Viscous friction (1/s): θ̈ −= c·θ̇.
    pub viscous: f64,
    /// Coulomb friction expressed as an acceleration (rad/s²).
    pub coulomb: f64,
    /// Drive current limit (A).
    pub current_limit: f64,
    /// First-order current-loop time constant (s); 0 = ideal current source.
    pub current_tau: f64,
    /// Hard end stops at ±`endstop` (rad); hitting one latches the motor off (as the firmware).
    pub endstop: f64,
    /// Quantise the current command as the firmware's PWM (duty int 25..230 ↔ 0..1.5 A).
    pub pwm_quantise: bool,
}

impl Default for MotorParams {
    fn default() -> Self {
        Self {
            plant_gain: 19.5,
            viscous: 0.0,
            coulomb: 0.0,
            current_limit: 1.5,
            current_tau: 0.0,
            endstop: 65f64.to_radians(),
            pwm_quantise: true,
        }
    }
}

/// Motor state.
#[derive(Clone, Copy, Debug, Default)]
pub struct Motor {
    /// Output-shaft angle θ (rad, firmware sign).
    pub theta: f64,
    /// Rate θ̇ (rad/s).
    pub theta_dot: f64,
    /// Actual drive current (A).
    pub current: f64,
    /// End stop hit: motor latched off.
    pub stopped: bool,
}

impl Motor {
    /// Advance by `dt` with commanded current `i_cmd` (A).
    pub fn advance(&mut self, p: &MotorParams, i_cmd: f64, dt: f64) {
        let i_cmd = if self.stopped {
            0.0
        } else {
            i_cmd.clamp(-p.current_limit, p.current_limit)
        };
        self.current = if p.current_tau > 0.0 {
            self.current + (i_cmd - self.current) * (1.0 - (-dt / p.current_tau).exp())
        } else {
            i_cmd
        };
        if self.stopped {
            self.theta_dot = 0.0;
            return;
        }
        let drive = p.plant_gain * self.current - p.viscous * self.theta_dot;
        let a = if self.theta_dot == 0.0 {
            if drive.abs() <= p.coulomb {
                0.0 // static friction holds
            } else {
                drive - p.coulomb * drive.signum()
            }
        } else {
            drive - p.coulomb * self.theta_dot.signum()
        };
        let v1 = self.theta_dot + a * dt;
        // Coulomb friction cannot reverse the motion within a step.
        let v1 =
            if p.coulomb > 0.0 && self.theta_dot != 0.0 && v1.signum() != self.theta_dot.signum() {
                0.0
            } else {
                v1
            };
        self.theta += 0.5 * (self.theta_dot + v1) * dt;
        self.theta_dot = v1;
        if self.theta.abs() >= p.endstop {
            self.theta = p.endstop.copysign(self.theta);
            self.theta_dot = 0.0;
            self.stopped = true;
        }
    }
}

/// Firmware encoder count (quadrature, 102000 counts per output revolution) for angle `theta` (rad).
pub fn encoder_count(theta: f64) -> i32 {
    (theta / (2.0 * PI) * acinonyx_track::COUNTS_PER_REV).round() as i32
}

/// Published encoder value: −1 × firmware count as ROS Int16 (wraps beyond ±32767).
pub fn published_ticks(count: i32) -> i16 {
    (-count) as i16
}

/// The ESCON speed output read by the 10-bit ADC and converted as the firmware does:
/// θ̇ = ((ADC·5/1023 + 0.1)·3040 − 6080)/51·(−π/30) rad/s; output 0–4 V ↔ ±6080 motor rpm
/// (±12.5 rad/s at the shaft), LSB ≈ 0.03 rad/s.
pub fn speed_sense(theta_dot: f64) -> f64 {
    let rpm = -theta_dot * 51.0 * 30.0 / PI;
    let v_true = ((rpm + 6080.0) / 3040.0).clamp(0.0, 4.0);
    let v_pin = v_true - 0.1;
    let adc = (v_pin * 1023.0 / 5.0).round().clamp(0.0, 1023.0);
    ((adc * 5.0 / 1023.0 + 0.1) * 3040.0 - 6080.0) / 51.0 * (-PI / 30.0)
}

/// The firmware's PWM mapping: duty = int(|i|/1.5·205 + 25), i.e. the current is truncated to steps of
/// 1.5/205 A (≈ 7.3 mA).
pub fn pwm_current(i: f64, limit: f64) -> f64 {
    let i = i.clamp(-limit, limit);
    let duty = (i.abs() / limit * 205.0 + 25.0).floor();
    (duty - 25.0) / 205.0 * limit * i.signum()
}

/// Detector model: YOLO on every `period`-th image of a 100 Hz stream.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct DetectorModel {
    /// Detector focal length (px).
    pub f_px: f64,
    /// Image width (px).
    pub width: f64,
    /// Mean latency from capture to the message reaching the controller (s).
    pub latency: f64,
    /// Latency jitter: uniform ±jitter/2 (s).
    pub jitter: f64,
    /// Box-centre noise σ (px).
    pub noise_px: f64,
    /// Probability that a visible subject is missed.
    pub miss_rate: f64,
    /// Probability of one false-positive box per processed image (uniform over the image).
    pub false_positive_rate: f64,
}

impl DetectorModel {
    /// Boxes (`640 − c_x`, px, rounded to the Int16 the detector publishes) for a subject at angle
    /// `rel = φ − θ` from the optical axis.
    pub fn detect<R: Rng>(&self, rel: f64, rng: &mut R) -> Vec<f64> {
        let mut boxes = Vec::new();
        let half = self.width / 2.0;
        if let Some(cx) = image_x(rel, self.f_px, self.width) {
            if rng.random::<f64>() >= self.miss_rate {
                let noise = Normal::new(0.0, self.noise_px.max(1e-12))
                    .map(|n| n.sample(rng))
                    .unwrap_or(0.0);
                let cx = (cx + noise).clamp(0.0, self.width - 1.0);
                boxes.push((half - cx).round());
            }
        }
        if rng.random::<f64>() < self.false_positive_rate {
            let cx: f64 = rng.random_range(0.0..self.width);
            boxes.push((half - cx).round());
        }
        boxes
    }
}

/// Horizontal image position c_x (px) of a point at angle `rel = φ − θ` from the optical axis, if inside
/// the image `[0, width)`.
pub fn image_x(rel: f64, f_px: f64, width: f64) -> Option<f64> {
    if rel.abs() >= PI / 2.0 {
        return None;
    }
    let cx = width / 2.0 + f_px * rel.tan();
    (0.0..width).contains(&cx).then_some(cx)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn speed_sense_quantisation_and_range() {
        for &w in &[0.0, 0.5, -1.3, 2.5, -7.0] {
            assert!(
                (speed_sense(w) - w).abs() < 0.031,
                "{w} -> {}",
                speed_sense(w)
            );
        }
        assert!(speed_sense(30.0) < 13.5 && speed_sense(30.0) > 11.0);
    }

    #[test]
    fn encoder_and_pwm() {
        let c = encoder_count(0.5);
        assert!((acinonyx_track::encoder_angle(c) - 0.5).abs() < 3.1e-5);
        assert_eq!(published_ticks(100), -100);
        assert_eq!(published_ticks(40000), (-40000i32) as i16); // Int16 wrap
        assert_eq!(pwm_current(1.5, 1.5), 1.5);
        assert_eq!(pwm_current(0.001, 1.5), 0.0);
        assert!((pwm_current(-0.7, 1.5) + 0.7).abs() < 1.5 / 205.0);
    }

    #[test]
    fn inertia_integrates_exactly_for_constant_current() {
        let p = MotorParams::default();
        let mut m = Motor::default();
        for _ in 0..1000 {
            m.advance(&p, 0.01, 1e-3);
        }
        // θ = ½·b·i·t² = 0.5·19.5·0.01·1 = 0.0975
        assert!((m.theta - 0.0975).abs() < 1e-9, "{}", m.theta);
        let mut m = Motor::default();
        for _ in 0..2000 {
            m.advance(&p, 1.5, 1e-3);
        }
        assert!(m.stopped && m.theta == p.endstop);
    }

    #[test]
    fn coulomb_friction_holds_small_currents() {
        let p = MotorParams {
            coulomb: 1.0,
            ..Default::default()
        };
        let mut m = Motor::default();
        for _ in 0..100 {
            m.advance(&p, 0.04, 1e-3); // b·i = 0.78 < 1
        }
        assert_eq!(m.theta, 0.0);
    }

    #[test]
    fn detector_sees_only_inside_fov() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let d = DetectorModel {
            f_px: 948.8,
            width: 1280.0,
            latency: 0.0,
            jitter: 0.0,
            noise_px: 0.0,
            miss_rate: 0.0,
            false_positive_rate: 0.0,
        };
        assert_eq!(d.detect(0.0, &mut rng), vec![0.0]);
        // Subject right of centre → 640 − c_x < 0.
        assert!(d.detect(0.3, &mut rng)[0] < 0.0);
        assert!(d.detect(0.7, &mut rng).is_empty()); // beyond 34° half-FOV
    }
}
