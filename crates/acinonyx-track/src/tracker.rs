//! The 50 Hz tracker step: detection association, EKF update schedule, controller.

use crate::control::{ControlOutput, Feedforward, FsfController, FsfGains, PtosParams};
use crate::ekf::{white_jerk_q, Ekf, EkfParams, Vec6, PHI, PHI_D, PHI_DD, THETA};
use crate::line::LineFilter;
use libm::atan;

/// Which controller/estimator combination runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerMode {
    /// Paper gains as floating point, firmware EKF and update schedule.
    Paper,
    /// As compiled from the public firmware: gains truncated to integers (no velocity feedback).
    FirmwareAsBuilt,
    /// Latency-compensated straight-line subject filter, acquisition on the first detection with an
    /// inward motion prior and false-positive recovery, and a time-optimal-style tracking controller with
    /// rate/acceleration feed-forward of the estimated subject motion.
    Best,
}

impl ControllerMode {
    /// Name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Paper => "paper",
            Self::FirmwareAsBuilt => "firmware-as-built",
            Self::Best => "best",
        }
    }
}

/// The two readings of the dropout pseudo-observation (tracker-reference §4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PseudoObs {
    /// As coded: on each of the first 10 steps without a new detection, observe φ = θ̂ (subject at the
    /// image centre) with variance (π/4)²; afterwards freeze the filter and hold the last reference.
    Firmware,
    /// As the paper reads: steps without detection are encoder-only updates; after more than 10 missed
    /// steps add the pseudo-measurement φ ~ N(0, (π/4)²) (towards the home direction).
    Paper,
}

impl PseudoObs {
    /// Name used on the command line and in outputs.
    pub fn name(self) -> &'static str {
        match self {
            Self::Firmware => "firmware",
            Self::Paper => "paper",
        }
    }
}

/// How one box is chosen when several arrive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Association {
    /// The box nearest the image centre (what the rig's detector node does).
    NearestCentre,
    /// The box nearest the subject's predicted image position; nearest the centre before any detection.
    NearestPrevious,
}

/// Choose one box among `boxes` (each `640 − c_x`, px). `predicted` is the predicted position of the
/// subject in the same units (used by [`Association::NearestPrevious`]). Boxes farther than `gate_px`
/// from the prediction are rejected (use `f64::INFINITY` for no gate). Returns `None` if nothing is left.
pub fn associate(
    boxes: &[f64],
    mode: Association,
    predicted: Option<f64>,
    gate_px: f64,
) -> Option<f64> {
    let target = match (mode, predicted) {
        (Association::NearestPrevious, Some(p)) => p,
        _ => 0.0,
    };
    let gated = matches!(mode, Association::NearestPrevious) && predicted.is_some();
    boxes
        .iter()
        .copied()
        .filter(|b| b.is_finite())
        .filter(|b| !gated || (b - target).abs() <= gate_px)
        .min_by(|a, b| (a - target).abs().total_cmp(&(b - target).abs()))
}

/// Tracker configuration. Constructors give the three rig modes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerConfig {
    /// Controller mode.
    pub mode: ControllerMode,
    /// Dropout behaviour for `Paper` and `FirmwareAsBuilt` (ignored by `Best`).
    pub pseudo: PseudoObs,
    /// Filter constants.
    pub ekf: EkfParams,
    /// Controller gains as used (already truncated for `FirmwareAsBuilt`).
    pub gains: FsfGains,
    /// Current limit (A).
    pub current_limit: f64,
    /// Reference clamp / software travel limit (rad); π/3 on the rig.
    pub angle_limit: f64,
    /// Box association.
    pub association: Association,
    /// Association gate (px) for `NearestPrevious`.
    pub gate_px: f64,
    /// Clamp incoming `pix` to ±320 px before the first detection and ±640 px after (firmware).
    pub clamp_pix: bool,
    /// Number of steps without detection before the dropout behaviour changes (10 on the rig).
    pub lost_steps: u32,
    /// `Best`: assumed age of a detection when it is used (s): detector latency + mean polling delay.
    pub detection_lag: f64,
    /// `Best`: variance of the delayed azimuth measurement (rad²).
    pub r_azimuth: f64,
    /// `Best`: nominal plant gain b̂ (rad s⁻² A⁻¹) for the acceleration feed-forward.
    pub plant_gain: f64,
    /// `Best`: prior azimuth rate (rad/s, towards the image centre) for a subject first seen more than
    /// 5 % of the width off centre — a subject entering the field of view must be moving inwards.
    pub entry_rate: f64,
    /// `Best`: detections needed before the association gate applies; the gate is also lifted after
    /// `lost_steps` steps without a detection so a diverged estimate can be recovered.
    pub gate_after: u32,
    /// `Best`: detections needed before the camera starts to follow the estimate (1 = slew on the first
    /// detection using the entry-rate prior; 2 = wait until a second detection has measured the rate).
    pub track_after: u32,
    /// `Best`: a track is tentative until this many detections; while tentative a detection farther than
    /// `confirm_gate_px` from the prediction re-initialises the track on it, and the track is dropped
    /// (camera back to home) after `tentative_steps` steps without a confirming detection. This is how a
    /// slew started by a lone false positive is undone.
    pub confirm_after: u32,
    /// `Best`: association gate (px) while the track is tentative (an upper bound on the next gate).
    pub confirm_gate_px: f64,
    /// `Best`: fastest plausible subject azimuth rate (rad/s). While tentative, a box is taken as the same
    /// subject if the rate it implies with the acquiring detection is below this; otherwise it
    /// re-initialises the track.
    pub max_rate: f64,
    /// `Best`: a confirmed track whose gate rejects this many detector messages in a row is replaced by
    /// a new track on the latest one.
    pub swap_after: u32,
    /// `Best`: steps without detection after which a tentative track is dropped.
    pub tentative_steps: u32,
    /// `Best`: a tentative track acquired with the entry-rate prior (a subject entering from the image's
    /// side moves towards its centre) takes a box as its confirmation only if the azimuth rate the box
    /// implies with the acquiring detection is not against the prior's direction by more than this
    /// (rad/s); a box that is, re-initialises the track on it and the contradicted hypothesis is kept as a
    /// backup, which the next box restores if it confirms the backup and not the new track. `INFINITY`:
    /// off (any box in the window confirms).
    pub counter_rate: f64,
    /// `Best`: estimate the subject with the straight-line filter on u = tan φ ([`LineFilter`]) instead of
    /// the constant-acceleration azimuth states of the EKF (the EKF then only tracks the motor).
    pub line_model: bool,
    /// `Best`: white-jerk spectral density of the line filter (s⁻⁵).
    pub line_q: f64,
    /// `Best`: initial standard deviation of ü in the line filter (s⁻²).
    pub line_sd_acc: f64,
    /// `Best` with `line_model`: the association gate is also limited to `gate_sigma` predicted standard
    /// deviations of the box position plus `gate_margin_px` (unmodelled timing); the smaller gate wins.
    pub gate_sigma: f64,
    /// `Best`: margin added to the σ-gate (px).
    pub gate_margin_px: f64,
    /// `Best`: parameters of the proximate-time-optimal tracking law.
    pub ptos: PtosParams,
    /// `Best`: standard deviation of the detection age around `detection_lag` (s). The Int16 message has
    /// no stamp and is polled at 50 Hz, so the age is uncertain by ±dt/2 plus latency jitter; the azimuth
    /// measurement variance grows by (σ_t·(φ̂̇ − θ̇))².
    pub timing_sigma: f64,
    /// `Best`: the same when the message arrival is stamped ([`StepInput::message_age`]): only the
    /// detector's own latency jitter remains (s).
    pub timing_sigma_stamped: f64,
}

impl TrackerConfig {
    /// Paper gains (floating point), firmware EKF, `pseudo` dropout reading, detector-style association.
    pub fn paper(f_px: f64, pseudo: PseudoObs) -> Self {
        let ekf = EkfParams::firmware(f_px);
        Self {
            mode: ControllerMode::Paper,
            pseudo,
            ekf,
            gains: FsfGains::PAPER,
            current_limit: 1.5,
            angle_limit: core::f64::consts::FRAC_PI_3,
            association: Association::NearestCentre,
            gate_px: f64::INFINITY,
            clamp_pix: true,
            lost_steps: 10,
            detection_lag: 0.0,
            r_azimuth: 0.0,
            plant_gain: 19.5,
            entry_rate: 0.0,
            gate_after: 0,
            track_after: 1,
            line_model: false,
            line_q: 0.0,
            line_sd_acc: 0.0,
            gate_sigma: f64::INFINITY,
            gate_margin_px: 0.0,
            confirm_after: 0,
            confirm_gate_px: f64::INFINITY,
            max_rate: f64::INFINITY,
            swap_after: u32::MAX,
            tentative_steps: u32::MAX,
            counter_rate: f64::INFINITY,
            ptos: PtosParams::default(),
            timing_sigma: 0.0,
            timing_sigma_stamped: 0.0,
        }
    }

    /// As [`TrackerConfig::paper`] but with the gains truncated to integers as the firmware compiles them.
    pub fn firmware_as_built(f_px: f64, pseudo: PseudoObs) -> Self {
        Self {
            mode: ControllerMode::FirmwareAsBuilt,
            gains: FsfGains::PAPER.int_truncated(),
            ..Self::paper(f_px, pseudo)
        }
    }

    /// The improved tracker for a detector of latency `latency_s` (s) and assumed plant gain `plant_gain`,
    /// with all closed-loop poles at −[`BEST_POLE`].
    pub fn best(f_px: f64, latency_s: f64, plant_gain: f64) -> Self {
        let mut ekf = EkfParams::firmware(f_px);
        let dt = ekf.dt;
        ekf.transition = crate::ekf::transition(dt, true);
        // Motor: the encoder dominates; subject: white jerk sized for a 25 m/s pass at ~8 m
        // (peak jerk 2(v/d)³ ≈ 60 rad/s³).
        ekf.q = white_jerk_q(dt, BEST_Q_THETA, BEST_Q_PHI);
        ekf.x0 = [0.0; 6];
        ekf.p0_diag[crate::ekf::PHI_DD] = 25.0;
        ekf.p0_diag[crate::ekf::PHI_D] = 4.0;
        // Estimates may leave the travel range (only the reference is clamped).
        ekf.angle_limit = core::f64::consts::FRAC_PI_2;
        let px_rad = 5.0 / f_px;
        Self {
            mode: ControllerMode::Best,
            gains: FsfGains::triple_pole(BEST_POLE, plant_gain),
            gate_after: 3,
            entry_rate: 2.0,
            confirm_after: 2,
            confirm_gate_px: 640.0,
            max_rate: 4.0,
            swap_after: 2,
            tentative_steps: 15,
            counter_rate: BEST_COUNTER_RATE,
            line_model: true,
            line_q: BEST_LINE_Q,
            line_sd_acc: BEST_LINE_SD_ACC,
            gate_sigma: 4.0,
            gate_margin_px: 40.0,
            timing_sigma: 0.0065,
            timing_sigma_stamped: 0.003,
            association: Association::NearestPrevious,
            gate_px: 400.0,
            clamp_pix: false,
            detection_lag: latency_s + 0.5 * dt,
            r_azimuth: px_rad * px_rad + 1e-6,
            plant_gain,
            ekf,
            ..Self::paper(f_px, PseudoObs::Paper)
        }
    }
}

/// `Best`: the largest azimuth rate against an entering subject's prior direction (rad/s) that a
/// confirming box may imply ([`TrackerConfig::counter_rate`]). A real subject entering the view keeps
/// its direction; half the entry-rate prior allows for the box noise and the latency's timing error
/// over one detector period (5 px and 3–6.5 ms give well under 0.1 rad/s).
pub const BEST_COUNTER_RATE: f64 = 1.0;

/// Closed-loop pole (rad/s, triple) of the `Best` controller.
pub const BEST_POLE: f64 = 10.0;
/// White-jerk spectral density of the motor axis in the `Best` filter (rad² s⁻⁵).
pub const BEST_Q_THETA: f64 = 10.0;
/// White-jerk spectral density of the subject azimuth in the `Best` filter (rad² s⁻⁵).
pub const BEST_Q_PHI: f64 = 100.0;

/// White-jerk spectral density of the `Best` line filter on u = tan φ (s⁻⁵).
pub const BEST_LINE_Q: f64 = 2.0;

/// Initial standard deviation of ü in the `Best` line filter (s⁻²).
pub const BEST_LINE_SD_ACC: f64 = 5.0;

/// Sensor inputs of one 50 Hz step.
#[derive(Clone, Copy, Debug)]
pub struct StepInput<'a> {
    /// Encoder angle (rad, firmware sign: +count·2π/102000).
    pub theta_enc: f64,
    /// Motor rate from the speed sense (rad/s).
    pub theta_dot: f64,
    /// Boxes of a detection message that arrived since the last step (each `640 − c_x`, px);
    /// `None` when no message arrived (the detector publishes nothing without a box).
    pub boxes: Option<&'a [f64]>,
    /// Time since that message arrived (s), if the microcontroller stamps arrivals with its own clock
    /// in the receive callback (the public firmware does not: `None`). `Best` then uses
    /// latency + age instead of latency + dt/2 as the detection's age.
    pub message_age: Option<f64>,
}

/// What the filter did on a step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UpdateKind {
    /// No detection yet: filter idle, reference 0.
    NotStarted,
    /// Predict + encoder + detection.
    Detection,
    /// Predict + encoder + firmware pseudo-observation φ = θ̂.
    PseudoCentre,
    /// Predict + encoder only.
    EncoderOnly,
    /// Predict + encoder + paper pseudo-observation φ = 0.
    PseudoHome,
    /// Filter frozen (firmware after 10 missed steps); last reference held.
    Frozen,
}

impl UpdateKind {
    /// Short name for logs.
    pub fn name(self) -> &'static str {
        match self {
            Self::NotStarted => "not_started",
            Self::Detection => "detection",
            Self::PseudoCentre => "pseudo_centre",
            Self::EncoderOnly => "encoder_only",
            Self::PseudoHome => "pseudo_home",
            Self::Frozen => "frozen",
        }
    }
}

/// Result of one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepOutput {
    /// Commanded current (A) and saturation flag.
    pub control: ControlOutput,
    /// Reference angle used by the controller (rad).
    pub reference: f64,
    /// Filter state after the step.
    pub state: Vec6,
    /// What the filter did.
    pub update: UpdateKind,
    /// The box used, if any (px).
    pub selected: Option<f64>,
}

/// Why `Best` re-initialises its track on a box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Reinit {
    No,
    /// A tentative track was contradicted: the new box is treated as an entering subject.
    Entry,
    /// A tentative track was contradicted by a box that confirms the backup hypothesis (the track the
    /// tentative one replaced): restart from the backup and fuse the box.
    Backup,
    /// A confirmed track was contradicted repeatedly: restart without a rate prior.
    Swap,
}

/// Length of the encoder history (steps) used to look up the camera angle at capture time.
pub const HISTORY: usize = 32;

/// The tracker: everything the microcontroller keeps between steps.
#[derive(Clone, Copy, Debug)]
pub struct Tracker {
    /// Configuration.
    pub cfg: TrackerConfig,
    /// Filter.
    pub ekf: Ekf,
    /// Controller.
    pub ctrl: FsfController,
    /// Straight-line subject filter (`Best` with `line_model`).
    pub line: LineFilter,
    started: bool,
    /// Azimuth at capture of the detection that (re-)acquired the track, and the step it was used on.
    first: (f64, u32),
    /// Direction of the entry-rate prior of the tentative track (±1; 0: acquired without it).
    entry_sign: f64,
    /// The tentative hypothesis the current one replaced: (azimuth at capture, step, prior direction).
    backup: Option<(f64, u32, f64)>,
    rejected: u32,
    missed: u32,
    detections: u32,
    reference: f64,
    history: [f64; HISTORY],
    head: usize,
    steps: u32,
}

impl Tracker {
    /// New tracker at rest.
    pub fn new(cfg: TrackerConfig) -> Self {
        Self {
            cfg,
            ekf: Ekf::new(cfg.ekf),
            ctrl: FsfController::new(cfg.gains, cfg.current_limit, cfg.ekf.dt),
            line: LineFilter::new(0.0, 0.0, 1.0, 1.0, 1.0),
            started: false,
            first: (0.0, 0),
            entry_sign: 0.0,
            backup: None,
            rejected: 0,
            missed: 0,
            detections: 0,
            reference: 0.0,
            history: [0.0; HISTORY],
            head: 0,
            steps: 0,
        }
    }

    /// Encoder angle `lag` seconds ago, linearly interpolated in the step history.
    fn theta_at_lag(&self, lag: f64, now: f64) -> f64 {
        let dt = self.cfg.ekf.dt;
        let avail = (self.steps as usize).min(HISTORY);
        if avail == 0 {
            return now;
        }
        let back = (lag / dt).max(0.0);
        let max_back = (avail - 1) as f64;
        let back = back.min(max_back);
        let k = libm::floor(back) as usize;
        let frac = back - k as f64;
        let at = |k: usize| self.history[(self.head + HISTORY - 1 - k) % HISTORY];
        let a = at(k);
        let b = if k < avail - 1 { at(k + 1) } else { a };
        a + frac * (b - a)
    }

    /// One 50 Hz step: association, filter, controller.
    pub fn step(&mut self, input: StepInput<'_>) -> StepOutput {
        // Record the encoder angle for capture-time lookups.
        self.history[self.head] = input.theta_enc;
        self.head = (self.head + 1) % HISTORY;
        self.steps = self.steps.saturating_add(1);

        let cfg = self.cfg;
        let f = cfg.ekf.f_px;
        let tentative =
            cfg.mode == ControllerMode::Best && self.started && self.detections < cfg.confirm_after;
        let (lag, timing_sigma) = match input.message_age {
            Some(age) => (
                cfg.detection_lag - 0.5 * cfg.ekf.dt + age.max(0.0),
                cfg.timing_sigma_stamped,
            ),
            None => (cfg.detection_lag, cfg.timing_sigma),
        };
        let theta_cap = self.theta_at_lag(lag, input.theta_enc);
        let mut gate = if tentative {
            cfg.confirm_gate_px
        } else {
            cfg.gate_px
        };
        let use_line = cfg.mode == ControllerMode::Best && cfg.line_model;
        let predicted = if self.started
            && (tentative || self.detections >= cfg.gate_after)
            && self.missed < cfg.lost_steps
        {
            if use_line && tentative {
                let (p, g) = self.window(self.first, theta_cap);
                gate = gate.min(g);
                Some(p)
            } else if use_line {
                // The line filter has not been propagated to this step yet: capture was lag − dt ago.
                let (phi_c, var_phi) = self.line.predict_capture(lag - cfg.ekf.dt);
                let c = libm::cos(theta_cap - phi_c);
                let sd_px = f * libm::sqrt(var_phi + cfg.r_azimuth) / (c * c);
                gate = gate.min(cfg.gate_sigma * sd_px + cfg.gate_margin_px);
                Some(f * libm::tan(theta_cap - phi_c))
            } else {
                let x = &self.ekf.x;
                let phi_cap = x[PHI] - lag * x[PHI_D] + 0.5 * lag * lag * x[PHI_DD];
                Some(f * libm::tan(theta_cap - phi_cap))
            }
        } else {
            None
        };
        let mut reinit = Reinit::No;
        let swap = cfg.mode == ControllerMode::Best && self.rejected + 1 >= cfg.swap_after;
        // While tentative with a direction prior: a box that implies a rate against it does not confirm.
        let steps = self.steps;
        let direction_ok = |p: f64, (phi0, step0): (f64, u32), sign: f64| -> bool {
            if !(tentative && use_line && sign != 0.0) {
                return true;
            }
            let elapsed = steps.wrapping_sub(step0) as f64 * cfg.ekf.dt;
            if elapsed <= 0.0 {
                return true;
            }
            let phi = theta_cap - atan(p / f);
            (phi - phi0) / elapsed * sign >= -cfg.counter_rate
        };
        let (first, entry_sign) = (self.first, self.entry_sign);
        let backup = self
            .backup
            .map(|(phi0, step0, sign)| (self.window((phi0, step0), theta_cap), phi0, step0, sign));
        let fits_backup = |b: &[f64]| -> Option<f64> {
            let ((pred, g), phi0, step0, sign) = backup?;
            associate(b, cfg.association, Some(pred), g.min(cfg.confirm_gate_px))
                .filter(|&p| direction_ok(p, (phi0, step0), sign))
        };
        // The azimuth error of a box against a tentative hypothesis moving at its prior rate.
        let miss_of = |p: f64, (phi0, step0): (f64, u32), sign: f64| -> f64 {
            let elapsed = steps.wrapping_sub(step0) as f64 * cfg.ekf.dt;
            libm::fabs(theta_cap - atan(p / f) - (phi0 + sign * cfg.entry_rate * elapsed))
        };
        let selected = input.boxes.and_then(|b| {
            let own = associate(b, cfg.association, predicted, gate)
                .filter(|&p| direction_ok(p, first, entry_sign));
            if tentative && use_line {
                if let Some(p) = fits_backup(b) {
                    // The backup explains the box, and the current hypothesis does not, or worse.
                    let better = match (own, backup) {
                        (None, _) => true,
                        (Some(q), Some((_, phi0, step0, sign))) => {
                            miss_of(p, (phi0, step0), sign) < miss_of(q, first, entry_sign)
                        }
                        _ => false,
                    };
                    if better {
                        reinit = Reinit::Backup;
                        return Some(p);
                    }
                }
            }
            own.or_else(|| {
                if b.is_empty() || cfg.mode != ControllerMode::Best {
                    return None;
                }
                // A tentative track that is contradicted restarts on the new box; so does a confirmed
                // one contradicted by `swap_after` messages in a row (it was locked on a false positive).
                if tentative || swap {
                    reinit = if tentative {
                        Reinit::Entry
                    } else {
                        Reinit::Swap
                    };
                    associate(b, Association::NearestCentre, None, f64::INFINITY)
                } else {
                    self.rejected += 1;
                    None
                }
            })
        });
        if selected.is_some() {
            self.rejected = 0;
        }
        let selected = selected.map(|p| {
            if cfg.clamp_pix {
                let l = if self.started { 640.0 } else { 320.0 };
                p.clamp(-l, l)
            } else {
                p
            }
        });

        let update = match cfg.mode {
            ControllerMode::Best => {
                let timing = (lag, timing_sigma);
                self.filter_best(input.theta_enc, input.theta_dot, selected, reinit, timing)
            }
            _ => self.filter_rig(input.theta_enc, selected),
        };
        if update == UpdateKind::Detection {
            self.detections = self.detections.saturating_add(1);
        }
        let x = self.ekf.x;
        let l = cfg.angle_limit;
        let control = match cfg.mode {
            ControllerMode::Best => {
                // Follow from `track_after` detections on (1: the first one plus the entry-rate prior).
                let settled = self.started && self.detections >= cfg.track_after;
                // Not (or no longer) tracking: back to the home direction, where subjects are acquired.
                let r = if settled {
                    x[PHI]
                } else if self.started {
                    input.theta_enc
                } else {
                    0.0
                };
                let clamped = r.abs() >= l;
                self.reference = r.clamp(-l, l);
                let ff = if clamped || !settled {
                    Feedforward {
                        r_dot: 0.0,
                        r_ddot: 0.0,
                        plant_gain: cfg.plant_gain,
                    }
                } else {
                    Feedforward {
                        r_dot: x[PHI_D],
                        r_ddot: x[PHI_DD],
                        plant_gain: cfg.plant_gain,
                    }
                };
                self.ctrl.step_ptos(
                    self.reference,
                    ff,
                    input.theta_enc,
                    input.theta_dot,
                    &cfg.ptos,
                    l,
                )
            }
            _ => {
                if matches!(
                    update,
                    UpdateKind::Detection
                        | UpdateKind::PseudoCentre
                        | UpdateKind::EncoderOnly
                        | UpdateKind::PseudoHome
                ) {
                    self.reference = x[PHI];
                }
                self.reference = self.reference.clamp(-l, l);
                self.ctrl
                    .step(self.reference, input.theta_enc, input.theta_dot)
            }
        };
        StepOutput {
            control,
            reference: self.reference,
            state: x,
            update,
            selected,
        }
    }

    fn filter_rig(&mut self, theta_enc: f64, pix: Option<f64>) -> UpdateKind {
        if let Some(p) = pix {
            self.ekf.predict();
            self.ekf.update_detection(theta_enc, p);
            self.started = true;
            self.missed = 0;
            return UpdateKind::Detection;
        }
        if !self.started {
            return UpdateKind::NotStarted;
        }
        match self.cfg.pseudo {
            PseudoObs::Firmware => {
                if self.missed < self.cfg.lost_steps {
                    self.ekf.predict();
                    let theta_pred = self.ekf.x[THETA];
                    self.ekf.update_encoder_pseudo(theta_enc, theta_pred);
                    self.missed += 1;
                    UpdateKind::PseudoCentre
                } else {
                    UpdateKind::Frozen
                }
            }
            PseudoObs::Paper => {
                self.ekf.predict();
                self.missed = self.missed.saturating_add(1);
                if self.missed > self.cfg.lost_steps {
                    self.ekf.update_encoder_pseudo(theta_enc, 0.0);
                    UpdateKind::PseudoHome
                } else {
                    self.ekf.update_encoder(theta_enc);
                    UpdateKind::EncoderOnly
                }
            }
        }
    }

    fn filter_best(
        &mut self,
        theta_enc: f64,
        theta_dot: f64,
        pix: Option<f64>,
        reinit: Reinit,
        (lag, timing_sigma): (f64, f64),
    ) -> UpdateKind {
        if let Some(p) = pix {
            let theta_cap = self.theta_at_lag(lag, theta_enc);
            let phi_cap = theta_cap - atan(p / self.cfg.ekf.f_px);
            // (Re-)acquire on the first detection and after a long gap (e.g. after a lone false positive).
            let acquire =
                !self.started || reinit != Reinit::No || self.missed > 2 * self.cfg.lost_steps;
            if reinit == Reinit::Backup {
                if let Some(b) = self.backup.take() {
                    // Back to the hypothesis the tentative track replaced, with this box as its second
                    // detection.
                    self.restart_from_backup(b, theta_enc, lag);
                    let rel = (self.ekf.x[PHI_D] - theta_dot) * timing_sigma;
                    self.ekf.predict();
                    self.line.predict(self.cfg.ekf.dt, self.cfg.line_q);
                    self.line
                        .update_delayed(phi_cap, lag, self.cfg.r_azimuth + rel * rel);
                    self.ekf.update_encoder(theta_enc);
                    self.sync_line();
                    self.missed = 0;
                    return UpdateKind::Detection;
                }
            }
            if acquire {
                // The contradicted tentative hypothesis stays as a backup; any other acquisition drops it.
                self.backup =
                    (reinit == Reinit::Entry && self.started && self.cfg.counter_rate.is_finite())
                        .then_some((self.first.0, self.first.1, self.entry_sign));
                // A confirmed track lost for a while keeps its rate (bounded); a new one gets the prior.
                let lost_confirmed = self.started
                    && reinit == Reinit::No
                    && self.cfg.line_model
                    && self.detections >= self.cfg.confirm_after;
                let old_rate = self.ekf.x[PHI_D];
                self.detections = 0;
                // Initialise at the first detection instead of pulling from a guess; a subject first seen
                // more than 64 px off centre is entering the view from that side, i.e. moving towards the centre.
                let rate = if lost_confirmed {
                    old_rate.clamp(-self.cfg.max_rate, self.cfg.max_rate)
                } else if reinit == Reinit::Swap {
                    // Mid-pass: the side of the image says nothing about the direction of motion.
                    0.0
                } else if libm::fabs(p) > 0.05 * crate::IMAGE_WIDTH_PX {
                    self.cfg.entry_rate * libm::copysign(1.0, p)
                } else {
                    0.0
                };
                self.ekf = Ekf::new(self.cfg.ekf);
                self.ekf.x = [0.0; 6];
                self.ekf.x[PHI_D] = rate;
                self.ekf.x[PHI] = phi_cap + lag * rate;
                self.ekf.x[THETA] = theta_enc;
                self.started = true;
                let (sd_phi, sd_rate, sd_acc) = self.line_sd();
                // The detection fixes the azimuth at capture time, not now: start there and propagate
                // over the lag so that the covariance carries the rate uncertainty into u(now).
                self.line = LineFilter::new(phi_cap, rate, sd_phi, sd_rate, sd_acc);
                self.first = (phi_cap, self.steps);
                self.entry_sign = if rate != 0.0 && !lost_confirmed && reinit != Reinit::Swap {
                    libm::copysign(1.0, rate)
                } else {
                    0.0
                };
                self.line.predict(lag, 0.0);
            }
            self.ekf.predict();
            let rel = (self.ekf.x[PHI_D] - theta_dot) * timing_sigma;
            let r_phi = self.cfg.r_azimuth + rel * rel;
            if self.cfg.line_model {
                // The acquiring detection is already in the initial state: fuse it only once.
                if !acquire {
                    self.line.predict(self.cfg.ekf.dt, self.cfg.line_q);
                    self.line.update_delayed(phi_cap, lag, r_phi);
                }
                self.ekf.update_encoder(theta_enc);
                self.sync_line();
            } else {
                self.ekf
                    .update_delayed_azimuth(theta_enc, phi_cap, lag, r_phi);
            }
            self.missed = 0;
            return UpdateKind::Detection;
        }
        if !self.started {
            return UpdateKind::NotStarted;
        }
        if self.detections < self.cfg.confirm_after && self.missed >= self.cfg.tentative_steps {
            // Unconfirmed (likely a false positive): drop the track.
            self.started = false;
            self.detections = 0;
            return UpdateKind::NotStarted;
        }
        self.ekf.predict();
        self.ekf.update_encoder(theta_enc);
        if self.cfg.line_model {
            self.line.predict(self.cfg.ekf.dt, self.cfg.line_q);
            self.sync_line();
        }
        self.missed = self.missed.saturating_add(1);
        UpdateKind::EncoderOnly
    }

    /// Re-initialise the tentative track on the backup hypothesis `(φ at capture, step, direction)`: the
    /// filter as its acquisition left it, propagated to this step (before this step's own prediction).
    fn restart_from_backup(
        &mut self,
        (phi0, step0, sign): (f64, u32, f64),
        theta_enc: f64,
        lag: f64,
    ) {
        let rate = self.cfg.entry_rate * sign;
        let elapsed = self.steps.wrapping_sub(step0) as f64 * self.cfg.ekf.dt;
        self.ekf = Ekf::new(self.cfg.ekf);
        self.ekf.x = [0.0; 6];
        self.ekf.x[THETA] = theta_enc;
        let (sd_phi, sd_rate, sd_acc) = self.line_sd();
        self.line = LineFilter::new(phi0, rate, sd_phi, sd_rate, sd_acc);
        self.line.predict(lag, 0.0);
        if elapsed > self.cfg.ekf.dt {
            self.line
                .predict(elapsed - self.cfg.ekf.dt, self.cfg.line_q);
        }
        self.first = (phi0, step0);
        self.entry_sign = sign;
        // The backup's acquiring detection; this step's box makes the second.
        self.detections = 1;
        self.started = true;
    }

    /// Initial standard deviations of the line filter: azimuth, rate, ü.
    fn line_sd(&self) -> (f64, f64, f64) {
        (
            libm::sqrt(self.cfg.r_azimuth),
            libm::sqrt(self.cfg.ekf.p0_diag[PHI_D]),
            self.cfg.line_sd_acc,
        )
    }

    /// Predicted box position (px) and plausibility gate (px) of a tentative hypothesis acquired at
    /// `(φ, step)`: |Δφ| ≤ max_rate·Δt plus the margin.
    fn window(&self, (phi, step): (f64, u32), theta_cap: f64) -> (f64, f64) {
        let cfg = &self.cfg;
        let f = cfg.ekf.f_px;
        let elapsed = self.steps.wrapping_sub(step) as f64 * cfg.ekf.dt;
        let c = libm::cos(theta_cap - phi);
        (
            f * libm::tan(theta_cap - phi),
            f * cfg.max_rate * elapsed / (c * c) + cfg.gate_margin_px,
        )
    }

    /// Copy the line filter's azimuth, rate and acceleration into the EKF's subject states.
    fn sync_line(&mut self) {
        let (phi, phi_d, phi_dd) = self.line.azimuth();
        self.ekf.x[PHI] = phi;
        self.ekf.x[PHI_D] = phi_d;
        self.ekf.x[PHI_DD] = phi_dd;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn association_modes() {
        let boxes = [300.0, -40.0, 120.0];
        assert_eq!(
            associate(&boxes, Association::NearestCentre, Some(280.0), 1e9),
            Some(-40.0)
        );
        assert_eq!(
            associate(&boxes, Association::NearestPrevious, Some(280.0), 1e9),
            Some(300.0)
        );
        assert_eq!(
            associate(&boxes, Association::NearestPrevious, None, 1e9),
            Some(-40.0)
        );
        assert_eq!(
            associate(&boxes, Association::NearestPrevious, Some(600.0), 100.0),
            None
        );
        assert_eq!(associate(&[], Association::NearestCentre, None, 1e9), None);
    }

    fn input(theta: f64, boxes: Option<&[f64]>) -> StepInput<'_> {
        StepInput {
            theta_enc: theta,
            theta_dot: 0.0,
            boxes,
            message_age: None,
        }
    }

    #[test]
    fn firmware_schedule_pseudo_then_freeze() {
        let mut t = Tracker::new(TrackerConfig::paper(948.8, PseudoObs::Firmware));
        assert_eq!(t.step(input(0.0, None)).update, UpdateKind::NotStarted);
        assert_eq!(
            t.step(input(0.0, Some(&[-100.0]))).update,
            UpdateKind::Detection
        );
        for _ in 0..10 {
            assert_eq!(t.step(input(0.0, None)).update, UpdateKind::PseudoCentre);
        }
        let before = t.ekf.x;
        let out = t.step(input(0.0, None));
        assert_eq!(out.update, UpdateKind::Frozen);
        assert_eq!(before, t.ekf.x, "frozen filter must not change");
    }

    #[test]
    fn paper_schedule_encoder_then_home() {
        let mut t = Tracker::new(TrackerConfig::paper(948.8, PseudoObs::Paper));
        t.step(input(0.0, Some(&[-100.0])));
        for _ in 0..10 {
            assert_eq!(t.step(input(0.0, None)).update, UpdateKind::EncoderOnly);
        }
        assert_eq!(t.step(input(0.0, None)).update, UpdateKind::PseudoHome);
    }

    #[test]
    fn first_detection_clamped_to_320() {
        let mut t = Tracker::new(TrackerConfig::paper(948.8, PseudoObs::Firmware));
        assert_eq!(t.step(input(0.0, Some(&[-500.0]))).selected, Some(-320.0));
        assert_eq!(t.step(input(0.0, Some(&[-500.0]))).selected, Some(-500.0));
    }

    #[test]
    fn subject_right_of_centre_drives_camera_positive() {
        // A box right of centre (pix < 0) means φ > θ: the reference and then the current go positive.
        for cfg in [
            TrackerConfig::paper(948.8, PseudoObs::Firmware),
            TrackerConfig::best(948.8, 0.05, 19.5),
        ] {
            // Best holds still until a second detection has given the subject's rate.
            let mut t = Tracker::new(cfg);
            let mut out = t.step(input(0.0, Some(&[-200.0])));
            for k in 1..10 {
                let b: &[f64] = &[-260.0];
                out = t.step(input(0.0, (k == 5).then_some(b)));
            }
            assert!(
                out.reference > 0.05,
                "{:?}: reference {}",
                cfg.mode,
                out.reference
            );
            assert!(out.control.current > 0.0, "{:?}", cfg.mode);
        }
    }

    #[test]
    fn best_drops_an_unconfirmed_track_and_returns_home() {
        let cfg = TrackerConfig::best(948.8, 0.1, 19.5);
        let mut t = Tracker::new(cfg);
        // A lone false positive left of centre starts a slew ...
        let out = t.step(input(0.0, Some(&[-400.0])));
        assert_eq!(out.update, UpdateKind::Detection);
        assert!(out.reference > 0.0);
        // ... which is abandoned after `tentative_steps` steps without confirmation.
        let mut last = out;
        for _ in 0..=cfg.tentative_steps {
            last = t.step(input(0.05, None));
        }
        assert_eq!(last.update, UpdateKind::NotStarted);
        assert_eq!(last.reference, 0.0);
        // A contradicting box while tentative restarts the track on it.
        t.step(input(0.0, Some(&[-400.0])));
        let out = t.step(input(0.0, Some(&[500.0])));
        assert_eq!(out.selected, Some(500.0));
        assert!(
            t.ekf.x[PHI] < -0.1,
            "re-initialised on the new box: {}",
            t.ekf.x[PHI]
        );
    }

    /// A subject entering from the left (first box +200 px, prior: moving right at the entry rate), then a
    /// false positive far right that contradicts the tentative track (the track restarts on it, moving
    /// left), then the subject where the first hypothesis puts it: the backup is restored and confirmed,
    /// moving right. Without the backup (`counter_rate` = ∞) the false positive's track takes the box.
    #[test]
    fn a_false_positive_after_the_first_detection_does_not_steal_the_track() {
        let run = |counter_rate: f64| {
            let mut cfg = TrackerConfig::best(948.8, 0.0, 19.5);
            cfg.counter_rate = counter_rate;
            let mut t = Tracker::new(cfg);
            t.step(input(0.0, Some(&[200.0])));
            for _ in 0..4 {
                t.step(input(0.0, None));
            }
            assert_eq!(t.step(input(0.0, Some(&[-600.0]))).selected, Some(-600.0));
            assert!(t.ekf.x[PHI_D] < 0.0, "restarted on the false positive");
            for _ in 0..4 {
                t.step(input(0.0, None));
            }
            // Where the first detection, moving at the entry rate, is 0.2 s later.
            let phi = -libm::atan(200.0 / 948.8) + 2.0 * 0.2;
            let out = t.step(input(0.0, Some(&[-948.8 * libm::tan(phi)])));
            assert_eq!(out.update, UpdateKind::Detection);
            (t.ekf.x[PHI], t.ekf.x[PHI_D], t.detections)
        };
        let (phi, rate, detections) = run(BEST_COUNTER_RATE);
        assert!(rate > 1.0, "moving right again: {rate}");
        assert!((phi - 0.19).abs() < 0.05, "{phi}");
        assert!(detections >= 2, "confirmed: {detections}");
        let (_, rate, _) = run(f64::INFINITY);
        assert!(
            rate < 0.0,
            "the false positive's track took the box: {rate}"
        );
    }

    #[test]
    fn encoder_history_interpolates() {
        let mut t = Tracker::new(TrackerConfig::best(948.8, 0.05, 19.5));
        for k in 0..10 {
            t.step(input(k as f64 * 0.1, None));
        }
        // Now = 0.9; 0.03 s ago = 1.5 steps back = 0.9 − 0.15.
        assert!((t.theta_at_lag(0.03, 0.9) - 0.75).abs() < 1e-12);
    }
}
