//! The closed-loop simulation: subject, detector, tracker (the `no_std` core), drive and motor, a
//! rotating recording camera and a static one on the same scenario.
//!
//! Time base: a 1200 Hz physics tick, so the 200 Hz encoder publish (every 6 ticks), the 100 Hz image
//! stream (12), and the 50 Hz control loop (24) fall on ticks. Recording frames at any rate are sampled by
//! linear interpolation between ticks.

use crate::rig::{
    encoder_count, image_x, published_ticks, pwm_current, speed_sense, DetectorModel, Motor,
    MotorParams,
};
use crate::scenario::{Scenario, Subject};
use acinonyx_track::control::{Feedforward, FsfController, PtosParams};
use acinonyx_track::tracker::BEST_Q_THETA;
use acinonyx_track::{encoder_angle, ControllerMode, PseudoObs, StepInput, Tracker, TrackerConfig};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::collections::VecDeque;

/// Physics tick rate (Hz).
pub const TICK_HZ: u32 = 1200;
const TICKS_PER_CONTROL: u64 = 24;
const TICKS_PER_IMAGE: u64 = 12;
const TICKS_PER_ENCODER_PUB: u64 = 6;
/// Images per detector run (every 10th image of the 100 Hz stream).
pub const DETECTOR_EVERY: u64 = 10;

/// Everything that defines one simulated run.
#[derive(Clone, Debug, Serialize)]
pub struct SimConfig {
    /// Subject scenario.
    pub scenario: Scenario,
    /// Controller mode.
    #[serde(serialize_with = "ser_mode")]
    pub mode: ControllerMode,
    /// Dropout pseudo-observation reading for `paper` / `firmware-as-built` (`best` and the oracles use
    /// none). Not serialised here: outputs report the reading in effect, [`SimConfig::pseudo_observation`].
    #[serde(skip)]
    pub pseudo: PseudoObs,
    /// Detector model (the detector camera is the recording camera above the axis).
    pub detector: DetectorModel,
    /// Motor / drive model.
    pub motor: MotorParams,
    /// Recording frame rate (fps) for counting frames.
    pub fps: f64,
    /// `best`: triple closed-loop pole (rad/s).
    pub best_pole: f64,
    /// `best`: subject white-jerk spectral density (rad² s⁻⁵).
    pub best_q_phi: f64,
    /// RNG seed.
    pub seed: u64,
    /// Simulated duration (s); defaults to the scenario's.
    pub duration: f64,
    /// Record rig-format log lines (encoder, KF, detector, frame stamps).
    pub record_logs: bool,
    /// The microcontroller stamps each detector message on arrival with its own clock (`best` uses the
    /// message age; the firmware modes ignore it).
    pub stamp_arrivals: bool,
    /// Replace the tracker by a zero-latency oracle (an upper bound, not a rig controller).
    #[serde(serialize_with = "ser_oracle")]
    pub oracle: Option<Oracle>,
}

impl SimConfig {
    /// The dropout pseudo-observation reading in effect, as every output names it: `firmware` or
    /// `paper` (the `--pseudo` values) for the `paper` and `firmware-as-built` controllers, `none` for
    /// `best` and the oracles, which use none.
    pub fn pseudo_observation(&self) -> &'static str {
        if self.oracle.is_some() || self.mode == ControllerMode::Best {
            "none"
        } else {
            self.pseudo.name()
        }
    }
}

/// A controller that knows the true subject azimuth, rate and acceleration with zero latency, runs at the
/// physics rate without PWM quantisation and knows the true plant gain. No rig can do better at
/// *tracking* than this under the same actuator (1.5 A, ±60° travel); it bounds what `best` can reach.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Oracle {
    /// Starts when the subject first enters the rotating camera's image (the earliest instant a detector
    /// could see it): the bound relevant to any camera-based tracker.
    Entry,
    /// Knows the subject from t = 0 and may pre-position the camera (the ±60° travel alone limits it).
    Start,
}

impl Oracle {
    /// Name used in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Entry => "oracle-entry",
            Self::Start => "oracle-start",
        }
    }
}

fn ser_oracle<S: serde::Serializer>(m: &Option<Oracle>, s: S) -> Result<S::Ok, S::Error> {
    match m {
        Some(o) => s.serialize_str(o.name()),
        None => s.serialize_none(),
    }
}

/// Proximate-time-optimal law of the oracle (tuned for it: no noise, no latency).
pub const ORACLE_PTOS: PtosParams = PtosParams {
    k_e: 30.0,
    k_v: 200.0,
    alpha: 0.9,
    k_int: 0.0,
    integrate_within: 0.0,
};

fn ser_mode<S: serde::Serializer>(m: &ControllerMode, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(m.name())
}

/// One 50 Hz control step of the trace.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct TraceRow {
    /// Time (s).
    pub t: f64,
    /// True motor angle (rad).
    pub theta: f64,
    /// Encoder angle seen by the tracker (rad).
    pub theta_enc: f64,
    /// Speed-sense rate seen by the tracker (rad/s).
    pub theta_dot_meas: f64,
    /// True subject azimuth (rad).
    pub phi: f64,
    /// Estimated motor angle (rad).
    pub theta_hat: f64,
    /// Estimated subject azimuth (rad).
    pub phi_hat: f64,
    /// Estimated subject azimuth rate (rad/s).
    pub phi_dot_hat: f64,
    /// Controller reference (rad).
    pub reference: f64,
    /// Commanded current after the limit (A).
    pub current: f64,
    /// Saturated on this step.
    pub saturated: bool,
    /// Filter update kind.
    pub update: &'static str,
    /// Box used on this step (`640 − c_x`, px).
    pub selected_pix: Option<f64>,
    /// True subject position `640 − c_x` in the rotating camera at this instant, if in view (px).
    pub true_pix: Option<f64>,
}

/// Image position of the subject in one recording frame.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct FrameRow {
    /// Frame time (s).
    pub t: f64,
    /// True camera angle (rad).
    pub theta: f64,
    /// True subject azimuth (rad).
    pub phi: f64,
    /// c_x in the rotating camera, if in view (px).
    pub x_rotating: Option<f64>,
    /// c_x in the static camera, if in view (px).
    pub x_static: Option<f64>,
}

/// Rig-format log lines (tracker-reference §10) with the Jetson clock starting at `clock0_ns`.
#[derive(Clone, Debug, Default)]
pub struct RigLogs {
    /// `ticks, sec.nsec` lines at 200 Hz (published, i.e. negated, ticks).
    pub encoder: Vec<String>,
    /// `[x0, ..., x5], time` lines every control step.
    pub kf: Vec<String>,
    /// `diff, time` lines per detector message.
    pub yolo: Vec<String>,
    /// `count-<sec><nsec>` lines per recording frame (nsec unpadded).
    pub timestamps: Vec<String>,
}

/// Jetson clock origin used for recorded logs (ns): an arbitrary 10-digit-second epoch.
pub const LOG_CLOCK0_NS: i64 = 1_663_825_560_000_000_000;

/// Result of one run.
#[derive(Clone, Debug)]
pub struct SimOutput {
    /// Control-rate trace.
    pub trace: Vec<TraceRow>,
    /// Recording frames.
    pub frames: Vec<FrameRow>,
    /// Number of detector messages that reached the tracker.
    pub messages: usize,
    /// Time the end stop was hit, if it was (s).
    pub endstop_time: Option<f64>,
    /// Rig-format logs if requested.
    pub logs: Option<RigLogs>,
}

/// Build the tracker configuration for a run.
pub fn tracker_config(cfg: &SimConfig) -> TrackerConfig {
    let f = cfg.detector.f_px;
    let mut t = match cfg.mode {
        ControllerMode::Paper => TrackerConfig::paper(f, cfg.pseudo),
        ControllerMode::FirmwareAsBuilt => TrackerConfig::firmware_as_built(f, cfg.pseudo),
        // The tracker is told the nominal latency, not the jitter; b̂ stays at the nominal 19.5.
        ControllerMode::Best => {
            let mut t = TrackerConfig::best(f, cfg.detector.latency, 19.5);
            t.gains = acinonyx_track::FsfGains::triple_pole(cfg.best_pole, 19.5);
            t.ekf.q = acinonyx_track::ekf::white_jerk_q(t.ekf.dt, BEST_Q_THETA, cfg.best_q_phi);
            t
        }
    };
    t.current_limit = cfg.motor.current_limit;
    t
}

fn fmt_stamp(ns: i64) -> String {
    format!(
        "{}.{:09}",
        ns.div_euclid(1_000_000_000),
        ns.rem_euclid(1_000_000_000)
    )
}

/// Oracle current: true φ, φ̇, φ̈ (finite differences of the true path), exact plant gain.
fn oracle_current(
    cfg: &SimConfig,
    subject: &Subject,
    motor: &crate::rig::Motor,
    ctrl: &mut FsfController,
    dt: f64,
) -> f64 {
    let mut s1 = *subject;
    s1.advance(&cfg.scenario, dt);
    let mut s2 = s1;
    s2.advance(&cfg.scenario, dt);
    let (p0, p1, p2) = (subject.azimuth(), s1.azimuth(), s2.azimuth());
    let rate = (p1 - p0) / dt;
    let acc = (p2 - 2.0 * p1 + p0) / (dt * dt);
    let l = std::f64::consts::FRAC_PI_3;
    let clamped = p0.abs() >= l;
    let ff = Feedforward {
        r_dot: if clamped { 0.0 } else { rate },
        r_ddot: if clamped { 0.0 } else { acc },
        plant_gain: cfg.motor.plant_gain,
    };
    ctrl.step_ptos(
        p0.clamp(-l, l),
        ff,
        motor.theta,
        motor.theta_dot,
        &ORACLE_PTOS,
        l,
    )
    .current
}

/// Run the simulation.
pub fn simulate(cfg: &SimConfig) -> SimOutput {
    let mut rng = rand::rngs::StdRng::seed_from_u64(cfg.seed);
    let dt = 1.0 / TICK_HZ as f64;
    let n_ticks = (cfg.duration * TICK_HZ as f64).round() as u64;
    let phase: u64 = rng.random_range(0..DETECTOR_EVERY);
    let det = cfg.detector;
    let width = det.width;

    let mut subject = Subject::start(&cfg.scenario);
    let mut motor = Motor::default();
    let mut tracker = Tracker::new(tracker_config(cfg));
    let mut queue: VecDeque<(f64, Vec<f64>)> = VecDeque::new();
    let mut i_cmd = 0.0;
    let mut trace = Vec::with_capacity((n_ticks / TICKS_PER_CONTROL + 1) as usize);
    let mut frames = Vec::with_capacity((cfg.duration * cfg.fps) as usize + 1);
    let mut next_frame: u64 = 0;
    let mut messages = 0;
    let mut endstop_time = None;
    let mut logs = cfg.record_logs.then(RigLogs::default);
    let stamp = |t: f64| LOG_CLOCK0_NS + (t * 1e9).round() as i64;
    let mut oracle_ctrl =
        FsfController::new(acinonyx_track::FsfGains::PAPER, cfg.motor.current_limit, dt);
    let mut oracle_on = cfg.oracle == Some(Oracle::Start);

    for k in 0..n_ticks {
        let t = k as f64 * dt;
        let phi = subject.azimuth();
        if k % TICKS_PER_IMAGE == 0 && (k / TICKS_PER_IMAGE) % DETECTOR_EVERY == phase {
            let boxes = det.detect(phi - motor.theta, &mut rng);
            if !boxes.is_empty() {
                let jit = if det.jitter > 0.0 {
                    rng.random_range(-0.5..0.5) * det.jitter
                } else {
                    0.0
                };
                let arrival = t + (det.latency + jit).max(0.0);
                let pos = queue
                    .iter()
                    .position(|(a, _)| *a > arrival)
                    .unwrap_or(queue.len());
                queue.insert(pos, (arrival, boxes));
            }
        }
        if let Some(l) = logs.as_mut() {
            if k % TICKS_PER_ENCODER_PUB == 0 {
                let ticks = published_ticks(encoder_count(motor.theta));
                l.encoder.push(format!("{ticks}, {}", fmt_stamp(stamp(t))));
            }
        }
        if k % TICKS_PER_CONTROL == 0 {
            // The firmware's callback overwrites `pix`: only the latest message counts.
            let mut latest = None;
            let mut arrived = t;
            while queue.front().is_some_and(|(a, _)| *a <= t) {
                if let Some((a, b)) = queue.pop_front() {
                    arrived = a;
                    latest = Some(b);
                }
            }
            if let (Some(l), Some(b)) = (logs.as_mut(), latest.as_ref()) {
                // The rig's detector node publishes the box nearest the centre.
                if let Some(p) = b.iter().copied().min_by(|a, b| a.abs().total_cmp(&b.abs())) {
                    l.yolo
                        .push(format!("{}, {}", p as i64, fmt_stamp(stamp(t))));
                }
            }
            messages += usize::from(latest.is_some());
            let theta_enc = encoder_angle(encoder_count(motor.theta));
            let theta_dot_meas = speed_sense(motor.theta_dot);
            if motor.stopped {
                i_cmd = 0.0;
                endstop_time.get_or_insert(t);
            } else {
                let out = tracker.step(StepInput {
                    theta_enc,
                    theta_dot: theta_dot_meas,
                    boxes: latest.as_deref(),
                    message_age: (cfg.stamp_arrivals && latest.is_some()).then_some(t - arrived),
                });
                i_cmd = if cfg.motor.pwm_quantise {
                    pwm_current(out.control.current, cfg.motor.current_limit)
                } else {
                    out.control.current
                };
                let x = out.state;
                if let Some(l) = logs.as_mut() {
                    l.kf.push(format!(
                        "[{}, {}, {}, {}, {}, {}], {}",
                        x[0],
                        x[1],
                        x[2],
                        x[3],
                        x[4],
                        x[5],
                        fmt_stamp(stamp(t))
                    ));
                }
                trace.push(TraceRow {
                    t,
                    theta: motor.theta,
                    theta_enc,
                    theta_dot_meas,
                    phi,
                    theta_hat: x[4],
                    phi_hat: x[5],
                    phi_dot_hat: x[3],
                    reference: out.reference,
                    current: out.control.current,
                    saturated: out.control.saturated,
                    update: out.update.name(),
                    selected_pix: out.selected,
                    true_pix: image_x(phi - motor.theta, det.f_px, width)
                        .map(|cx| width / 2.0 - cx),
                });
            }
            if motor.stopped {
                trace.push(TraceRow {
                    t,
                    theta: motor.theta,
                    theta_enc,
                    theta_dot_meas,
                    phi,
                    theta_hat: tracker.ekf.x[4],
                    phi_hat: tracker.ekf.x[5],
                    phi_dot_hat: tracker.ekf.x[3],
                    reference: 0.0,
                    current: 0.0,
                    saturated: false,
                    update: "endstop",
                    selected_pix: None,
                    true_pix: None,
                });
            }
        }
        if cfg.oracle.is_some() && !motor.stopped {
            oracle_on |= image_x(phi - motor.theta, det.f_px, width).is_some();
            i_cmd = if oracle_on {
                oracle_current(cfg, &subject, &motor, &mut oracle_ctrl, dt)
            } else {
                0.0
            };
        }
        let (th0, sx0, sy0) = (motor.theta, subject.x, subject.y);
        motor.advance(&cfg.motor, i_cmd, dt);
        subject.advance(&cfg.scenario, dt);
        // Frames in [t, t + dt).
        loop {
            let tf = next_frame as f64 / cfg.fps;
            if tf >= t + dt || tf >= cfg.duration {
                break;
            }
            let a = ((tf - t) / dt).clamp(0.0, 1.0);
            let th = th0 + a * (motor.theta - th0);
            let sx = sx0 + a * (subject.x - sx0);
            let sy = sy0 + a * (subject.y - sy0);
            let ph = sx.atan2(sy);
            frames.push(FrameRow {
                t: tf,
                theta: th,
                phi: ph,
                x_rotating: image_x(ph - th, det.f_px, width),
                x_static: image_x(ph, det.f_px, width),
            });
            if let Some(l) = logs.as_mut() {
                let ns = stamp(tf);
                let (s, n) = (ns.div_euclid(1_000_000_000), ns.rem_euclid(1_000_000_000));
                l.timestamps.push(format!("{}-{s}{n}", next_frame + 1));
            }
            next_frame += 1;
        }
    }
    SimOutput {
        trace,
        frames,
        messages,
        endstop_time,
        logs,
    }
}
