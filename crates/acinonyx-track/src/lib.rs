#![no_std]
//! # acinonyx-track — the rotating-camera tracker core
//!
//! The code a rig's microcontroller runs at 50 Hz: an extended Kalman filter that fuses the motor encoder
//! with 10 Hz detector messages, and a full-state-feedback (FSF) controller with an integral state that
//! turns the camera towards the estimated subject azimuth. `#![no_std]`, [`libm`] for the maths, fixed-size
//! arrays only (no allocation); it builds with `cargo build -p acinonyx-track --no-default-features`.
//! The closed-loop simulator, metrics and log tooling live in `acinonyx-tracksim`.
//!
//! ## Units and sign conventions
//! * SI throughout: angles in rad, rates in rad/s, accelerations in rad/s², current in A, time in s.
//!   Image quantities are pixels.
//! * θ is the motor (camera) angle, φ the subject azimuth, both measured from the rig's home direction and
//!   **increasing towards image +x** (to the right in the image). A subject with φ > θ appears right of
//!   the image centre.
//! * Encoder: θ_enc = +count·2π/102000 (the firmware count; the rig *publishes* −count on ROS).
//! * Detector message `pix = 640 − c_x` (px; positive when the subject is left of centre). The filter's
//!   measurement model is `pix = f·tan(θ − φ)`.
//! * Positive current accelerates θ positively (θ̈ = b·i for the current-driven inertia model).
//!
//! ## Modes ([`ControllerMode`])
//! * `Paper`: the firmware's EKF and update schedule with the paper's gains in floating point
//!   (k_Pos 6.0918, k_Vel 0.9208, k_Int 14.6307), reference r = φ̂ entering only through the integrator.
//! * `FirmwareAsBuilt`: the same with the gains truncated to `int` as the public firmware compiles them
//!   (6 / 0 / 14: no velocity feedback; unstable for an undamped inertia).
//! * `Best`: the EKF tracks the motor only; the subject is estimated by a straight-line filter on
//!   u = tan φ ([`line::LineFilter`], exact for a constant-velocity pass, bearing-only) fed with each
//!   detection as an absolute azimuth at capture time (encoder history, latency + message age). The
//!   camera slews from the first detection using an inward motion prior, tentative tracks are confirmed
//!   or dropped (false positives; a tentative hypothesis a box replaced is kept as a backup and restored
//!   when the next box fits it better), and a proximate-time-optimal law tracks φ̂ with rate and acceleration
//!   feed-forward, braking in time for the ±60° travel limit.
//!
//! The dropout pseudo-observation exists in two readings ([`PseudoObs`]): the firmware's (φ observed equal
//! to θ̂ for 10 steps, then freeze) and the paper's (encoder-only, then φ ~ N(0, (π/4)²)).

pub mod control;
pub mod ekf;
pub mod line;
pub mod tracker;

pub use control::{
    closed_loop_polynomial, cubic_roots, Complex, ControlOutput, Feedforward, FsfController,
    FsfGains,
};
pub use ekf::{h_detection, jacobian_detection, Ekf, EkfParams, Mat6, Vec6};
pub use tracker::{
    associate, Association, ControllerMode, PseudoObs, StepInput, StepOutput, Tracker,
    TrackerConfig, UpdateKind,
};

/// Encoder counts per output revolution (500 CPR × 4 × 51).
pub const COUNTS_PER_REV: f64 = 102_000.0;
/// Control / filter period (s).
pub const CONTROL_DT: f64 = 0.02;
/// Focal length of the Logitech C920-class webcam at 1280×720 (px).
pub const F_WEBCAM_PX: f64 = 948.8390198482;
/// Focal length of the Arducam zoom option at 1280×720 (px), active in the public firmware.
pub const F_ZOOM_PX: f64 = 1969.717464;
/// Image width (px).
pub const IMAGE_WIDTH_PX: f64 = 1280.0;

/// Encoder angle (rad, firmware sign) from a firmware count.
pub fn encoder_angle(count: i32) -> f64 {
    count as f64 * 2.0 * core::f64::consts::PI / COUNTS_PER_REV
}
