//! Capture-yield metrics of a run.

use crate::sim::{SimConfig, SimOutput};
use serde::Serialize;

/// Number of histogram bins over the image width.
pub const BINS: usize = 10;

/// Summary written to `summary.json`.
#[derive(Clone, Debug, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Scenario geometry and kinematics.
    pub scenario_description: String,
    /// Controller mode name.
    pub controller: String,
    /// Pseudo-observation reading in effect (`firmware`, `paper`; `none` for `best` and the oracles).
    pub pseudo_observation: String,
    /// Plant gain b (rad s⁻² A⁻¹) of the simulated motor.
    pub plant_gain: f64,
    /// Viscous friction (1/s).
    pub friction_viscous: f64,
    /// Coulomb friction (rad/s²).
    pub friction_coulomb: f64,
    /// Focal length (px).
    pub f_px: f64,
    /// Mean detector latency (ms).
    pub latency_ms: f64,
    /// Latency jitter, full width (ms).
    pub latency_jitter_ms: f64,
    /// Detector miss probability.
    pub miss_rate: f64,
    /// False-positive probability per processed image.
    pub false_positive_rate: f64,
    /// Seed.
    pub seed: u64,
    /// Recording frame rate (fps).
    pub fps: f64,
    /// Simulated duration (s).
    pub duration_s: f64,
    /// Recording frames in the run.
    pub frames_total: usize,
    /// Frames with the subject in the rotating camera's image.
    pub frames_in_view_rotating: usize,
    /// Frames with the subject in the static camera's image.
    pub frames_in_view_static: usize,
    /// Upper bound: frames in view for a camera pointing exactly at the subject within the ±60° travel.
    pub frames_in_view_ideal: usize,
    /// frames_in_view_rotating / frames_in_view_static (null if the static camera never sees the subject).
    pub view_ratio: Option<f64>,
    /// Histogram of c_x over 10 equal bins of the image width, rotating camera.
    pub histogram_rotating: [usize; BINS],
    /// Same for the static camera.
    pub histogram_static: [usize; BINS],
    /// Fraction of the rotating camera's in-view frames with c_x in the central 20 % of the width.
    pub central20_fraction: f64,
    /// Same for the static camera.
    pub central20_fraction_static: f64,
    /// Fraction of the rotating camera's in-view frames *with the subject within the motor's ±60° travel*
    /// (|φ| ≤ 60°) that have c_x in the central 20 % of the width: what the tracker controls. Outside the
    /// travel no controller can centre the subject, so [`Summary::central20_fraction`] is bounded by the
    /// geometry. 0 when there is no such frame.
    pub central20_fraction_in_travel: f64,
    /// Rotating camera's in-view frames with the subject within the travel (the denominator above).
    pub frames_in_view_in_travel: usize,
    /// RMS of c_x − 640 over the rotating camera's in-view frames (px).
    pub rms_centring_px: f64,
    /// Same for the static camera (px).
    pub rms_centring_px_static: f64,
    /// Fraction of control steps with the current command at the limit.
    pub saturation_fraction: f64,
    /// Detector messages that reached the tracker.
    pub detection_messages: usize,
    /// Whether the end stop was hit (motor latched off).
    pub endstop_hit: bool,
    /// Largest |θ| reached (deg).
    pub max_abs_theta_deg: f64,
}

fn hist_stats(xs: impl Iterator<Item = f64>, width: f64) -> ([usize; BINS], usize, f64, f64) {
    let mut h = [0usize; BINS];
    let (mut n, mut central, mut sq) = (0usize, 0usize, 0.0);
    for x in xs {
        let b = ((x / width * BINS as f64) as usize).min(BINS - 1);
        h[b] += 1;
        n += 1;
        let off = x - width / 2.0;
        if off.abs() < 0.1 * width {
            central += 1;
        }
        sq += off * off;
    }
    let frac = if n > 0 {
        central as f64 / n as f64
    } else {
        0.0
    };
    let rms = if n > 0 { (sq / n as f64).sqrt() } else { 0.0 };
    (h, n, frac, rms)
}

/// Compute the summary of a run.
pub fn summarise(cfg: &SimConfig, out: &SimOutput) -> Summary {
    let w = cfg.detector.width;
    let f = cfg.detector.f_px;
    let (hr, nr, cr, rr) = hist_stats(out.frames.iter().filter_map(|fr| fr.x_rotating), w);
    let (hs, ns, cs, rs) = hist_stats(out.frames.iter().filter_map(|fr| fr.x_static), w);
    let limit = std::f64::consts::FRAC_PI_3;
    let (_, nt, ct, _) = hist_stats(
        out.frames
            .iter()
            .filter(|fr| fr.phi.abs() <= limit)
            .filter_map(|fr| fr.x_rotating),
        w,
    );
    let ideal = out
        .frames
        .iter()
        .filter(|fr| crate::rig::image_x(fr.phi - fr.phi.clamp(-limit, limit), f, w).is_some())
        .count();
    let sat = out.trace.iter().filter(|r| r.saturated).count();
    Summary {
        scenario: cfg.scenario.name.clone(),
        scenario_description: cfg.scenario.description.clone(),
        controller: cfg.oracle.map_or(cfg.mode.name(), |o| o.name()).into(),
        pseudo_observation: cfg.pseudo_observation().into(),
        plant_gain: cfg.motor.plant_gain,
        friction_viscous: cfg.motor.viscous,
        friction_coulomb: cfg.motor.coulomb,
        f_px: f,
        latency_ms: cfg.detector.latency * 1e3,
        latency_jitter_ms: cfg.detector.jitter * 1e3,
        miss_rate: cfg.detector.miss_rate,
        false_positive_rate: cfg.detector.false_positive_rate,
        seed: cfg.seed,
        fps: cfg.fps,
        duration_s: cfg.duration,
        frames_total: out.frames.len(),
        frames_in_view_rotating: nr,
        frames_in_view_static: ns,
        frames_in_view_ideal: ideal,
        view_ratio: (ns > 0).then(|| nr as f64 / ns as f64),
        histogram_rotating: hr,
        histogram_static: hs,
        central20_fraction: cr,
        central20_fraction_static: cs,
        central20_fraction_in_travel: ct,
        frames_in_view_in_travel: nt,
        rms_centring_px: rr,
        rms_centring_px_static: rs,
        saturation_fraction: if out.trace.is_empty() {
            0.0
        } else {
            sat as f64 / out.trace.len() as f64
        },
        detection_messages: out.messages,
        endstop_hit: out.endstop_time.is_some(),
        max_abs_theta_deg: out
            .frames
            .iter()
            .map(|fr| fr.theta.abs())
            .fold(0.0, f64::max)
            .to_degrees(),
    }
}
