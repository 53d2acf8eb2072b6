//! # acinonyx-tracksim — closed-loop rig simulator, capture-yield metrics and rig-log tooling
//!
//! No recorded rig logs are public, so the tracker of `acinonyx-track` is evaluated in a faithful
//! closed-loop simulation: a subject scenario ([`scenario`]), the detector (10 Hz on a 100 Hz stream,
//! latency, 5 px noise, misses, false positives, only inside the field of view), the 50 Hz tracker,
//! the firmware's PWM current command, and the motor as a current-driven inertia θ̈ = b·i (b = N·K_t/J is
//! not public; default 19.5 rad s⁻² A⁻¹, always recorded) with optional friction, 1.5 A limit, encoder
//! quantisation (102000 counts/rev) and the ESCON speed-sense quantisation ([`rig`]). A rotating and a
//! static recording camera (60 fps by default) watch the same scenario; [`metrics`] counts frames in view,
//! the 10-bin histogram of the subject's image position, the central-20 % fraction, RMS centring error and
//! time at current saturation. [`logs`] parses the rig's log formats and synchronises encoder angle to frames.
//!
//! Entry points for the CLI: [`TrackSimArgs`] + [`run`] (`track-sim`), [`TrackSweepArgs`] + [`run_sweep`]
//! (`track-sweep`).

pub mod logs;
pub mod metrics;
pub mod plot;
pub mod rig;
pub mod scenario;
pub mod sim;

use acinonyx_track::{ControllerMode, PseudoObs, F_WEBCAM_PX, F_ZOOM_PX, IMAGE_WIDTH_PX};
use anyhow::{bail, Context, Result};
use metrics::{summarise, Summary};
use rig::{DetectorModel, MotorParams};
use scenario::{Scenario, SCENARIOS};
use sim::{simulate, SimConfig, SimOutput};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Controller selection on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum ControllerArg {
    /// Paper gains (float), firmware EKF.
    Paper,
    /// Integer-truncated gains as the public firmware compiles them.
    FirmwareAsBuilt,
    /// Latency-compensated estimator + feed-forward tracking controller.
    Best,
}

impl From<ControllerArg> for ControllerMode {
    fn from(c: ControllerArg) -> Self {
        match c {
            ControllerArg::Paper => ControllerMode::Paper,
            ControllerArg::FirmwareAsBuilt => ControllerMode::FirmwareAsBuilt,
            ControllerArg::Best => ControllerMode::Best,
        }
    }
}

/// Pseudo-observation reading on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum PseudoArg {
    /// As coded in the firmware (φ = θ̂ for 10 steps, then freeze).
    Firmware,
    /// As the paper text reads (encoder-only, then φ ~ N(0, (π/4)²)).
    Paper,
}

impl From<PseudoArg> for PseudoObs {
    fn from(p: PseudoArg) -> Self {
        match p {
            PseudoArg::Firmware => PseudoObs::Firmware,
            PseudoArg::Paper => PseudoObs::Paper,
        }
    }
}

/// Oracle selection on the command line.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OracleArg {
    /// Starts when the subject enters the rotating camera's image.
    Entry,
    /// Knows the subject from t = 0.
    Start,
}

impl From<OracleArg> for sim::Oracle {
    fn from(o: OracleArg) -> Self {
        match o {
            OracleArg::Entry => sim::Oracle::Entry,
            OracleArg::Start => sim::Oracle::Start,
        }
    }
}

/// Camera optics.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum OpticsArg {
    /// Logitech C920-class webcam, 1280×720, f = 948.8 px (HFOV 68°).
    Webcam,
    /// Arducam zoom option, 1280×720, f = 1969.7 px (HFOV 36°).
    Zoom,
}

/// Model options shared by `track-sim` and `track-sweep`.
#[derive(clap::Args, Debug, Clone)]
pub struct ModelArgs {
    /// Plant gain b = N·K_t/J (rad s⁻² A⁻¹); not public, 19.5 is an inference.
    #[arg(long, default_value_t = 19.5)]
    pub plant_gain: f64,
    /// Viscous friction (1/s).
    #[arg(long, default_value_t = 0.0)]
    pub friction_viscous: f64,
    /// Coulomb friction as an acceleration (rad/s²).
    #[arg(long, default_value_t = 0.0)]
    pub friction_coulomb: f64,
    /// Current-loop time constant (ms); 0 = ideal current drive.
    #[arg(long, default_value_t = 0.0)]
    pub current_tau_ms: f64,
    /// Dropout pseudo-observation reading for `paper` and `firmware-as-built` (`best` and the oracles use
    /// none); outputs report the reading in effect as `pseudo_observation` (firmware, paper or none).
    #[arg(long, value_enum, default_value_t = PseudoArg::Firmware)]
    pub pseudo: PseudoArg,
    /// Camera optics.
    #[arg(long, value_enum, default_value_t = OpticsArg::Webcam)]
    pub optics: OpticsArg,
    /// Detector latency jitter, full width of a uniform distribution (ms).
    #[arg(long, default_value_t = 10.0)]
    pub jitter_ms: f64,
    /// Probability of a false-positive box per processed image.
    #[arg(long, default_value_t = 0.02)]
    pub false_positive_rate: f64,
    /// Detector box-centre noise σ (px).
    #[arg(long, default_value_t = 5.0)]
    pub noise_px: f64,
    /// Recording frame rate for counting frames (fps).
    #[arg(long, default_value_t = 60.0)]
    pub fps: f64,
    /// `best` only: triple closed-loop pole (rad/s) for the gains.
    #[arg(long, default_value_t = acinonyx_track::tracker::BEST_POLE)]
    pub best_pole: f64,
    /// `best` only: white-jerk spectral density of the subject azimuth (rad² s⁻⁵).
    #[arg(long, default_value_t = acinonyx_track::tracker::BEST_Q_PHI)]
    pub best_q_phi: f64,
    /// `best` only: do not stamp detector messages on arrival (as the public firmware, which only sees
    /// that a message arrived since the last 50 Hz step).
    #[arg(long)]
    pub unstamped_arrivals: bool,
    /// Simulated duration (s); default: the scenario's (the subject keeps moving beyond it).
    #[arg(long)]
    pub duration: Option<f64>,
}

/// `acinonyx track-sim`: one closed-loop run.
#[derive(clap::Args, Debug, Clone)]
pub struct TrackSimArgs {
    /// Scenario: cheetah-25ms-8m, cheetah-25ms-10m, cheetah-25ms-12m, human-5ms-6m, cheetah-curve-decel.
    #[arg(long, default_value = "cheetah-25ms-10m")]
    pub scenario: String,
    /// Controller.
    #[arg(long, value_enum, default_value_t = ControllerArg::Paper)]
    pub controller: ControllerArg,
    /// Mean detector latency, capture to controller (ms).
    #[arg(long, default_value_t = 100.0)]
    pub latency_ms: f64,
    /// Probability that the detector misses a visible subject.
    #[arg(long, default_value_t = 0.0)]
    pub miss_rate: f64,
    /// RNG seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Output directory (created): summary.json, trace.csv, frames.csv, histogram.png, traces.png.
    ///
    /// summary.json: the run's options (scenario, controller, pseudo_observation, plant_gain, latency_ms,
    /// miss_rate, seed, …) and results — frames_in_view_rotating / _static / _ideal and their view_ratio,
    /// histogram_rotating / _static (the subject's horizontal image position in 10 bins), central20_fraction
    /// (share of in-view frames in the central 20 % of the width), central20_fraction_in_travel (the same
    /// share over the in-view frames with the subject within the ±60° travel, frames_in_view_in_travel of
    /// them), rms_centring_px, saturation_fraction,
    /// endstop_hit, max_abs_theta_deg — and under "config" the whole simulation set-up.
    ///
    /// trace.csv, one row per 50 Hz control step: t (s); theta, theta_enc (true and encoder motor angle,
    /// rad); theta_dot_meas (speed sense, rad/s); phi (true subject azimuth, rad); theta_hat, phi_hat,
    /// phi_dot_hat (the filter's estimates); reference (rad); current (A, after the limit); saturated;
    /// update (not_started, detection, pseudo_centre, encoder_only, pseudo_home or frozen); selected_pix
    /// (the box used) and true_pix (the subject), both as 640 − c_x in px, empty when absent.
    ///
    /// frames.csv, one row per recording frame (--fps): t (s), theta, phi (rad), x_rotating, x_static
    /// (the subject's c_x in each camera, px; empty when out of view).
    ///
    /// histogram.png: the two histograms; traces.png: θ, φ, φ̂ and the reference (degrees) and the
    /// current against time.
    #[arg(long, verbatim_doc_comment)]
    pub out: PathBuf,
    /// Also write rig-format logs to OUT/logs/ (the rig's Jetson formats, simulated clock).
    ///
    /// 1_encoder_vals-sim.txt: "ticks, sec.nsec" at 200 Hz (published ticks: −1 × the firmware's count);
    /// kf_vals-sim.txt: "[x0, …, x5], sec.nsec" per control step, the EKF state (θ̈, φ̈, θ̇, φ̇, θ, φ);
    /// yolo_cmds-sim.txt: "640 − c_x, sec.nsec" for the box nearest the centre of each message that reaches
    /// the controller; 1_timestamps-sim.txt: "count-<sec><nsec>" per recording frame, nanoseconds not
    /// zero-padded, as the rig writes them.
    #[arg(long, verbatim_doc_comment)]
    pub write_logs: bool,
    /// Replace the controller by a zero-latency oracle that knows the true subject path (upper bound):
    /// `entry` starts when the subject enters the image, `start` at t = 0.
    #[arg(long, value_enum)]
    pub oracle: Option<OracleArg>,
    /// Model options.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// Build and validate a simulation config.
#[allow(clippy::too_many_arguments)]
pub fn build_config(
    scenario: &str,
    controller: ControllerMode,
    latency_ms: f64,
    miss_rate: f64,
    seed: u64,
    m: &ModelArgs,
    record_logs: bool,
) -> Result<SimConfig> {
    let scenario = Scenario::by_name(scenario)?;
    let check = |ok: bool, what: &str| -> Result<()> {
        if ok {
            Ok(())
        } else {
            bail!("invalid option: {what}")
        }
    };
    check(
        (0.0..=1.0).contains(&miss_rate),
        "--miss-rate must be in [0, 1]",
    )?;
    check(
        (0.0..=1.0).contains(&m.false_positive_rate),
        "--false-positive-rate must be in [0, 1]",
    )?;
    check(
        (0.0..=500.0).contains(&latency_ms),
        "--latency-ms must be in [0, 500]",
    )?;
    check(
        (0.0..=100.0).contains(&m.jitter_ms),
        "--jitter-ms must be in [0, 100]",
    )?;
    check(
        m.plant_gain > 0.0 && m.plant_gain.is_finite(),
        "--plant-gain must be > 0",
    )?;
    check(
        m.friction_viscous >= 0.0 && m.friction_coulomb >= 0.0,
        "friction must be >= 0",
    )?;
    check(m.current_tau_ms >= 0.0, "--current-tau-ms must be >= 0")?;
    check(
        m.noise_px >= 0.0 && m.noise_px.is_finite(),
        "--noise-px must be >= 0",
    )?;
    check(
        m.best_pole > 0.0 && m.best_pole <= 50.0,
        "--best-pole must be in (0, 50]",
    )?;
    check(
        m.best_q_phi > 0.0 && m.best_q_phi.is_finite(),
        "--best-q-phi must be > 0",
    )?;
    check(m.fps > 0.0 && m.fps <= 1000.0, "--fps must be in (0, 1000]")?;
    let duration = m.duration.unwrap_or(scenario.duration);
    check(
        duration > 0.0 && duration <= 3600.0,
        "--duration must be in (0, 3600] s",
    )?;
    let f_px = match m.optics {
        OpticsArg::Webcam => F_WEBCAM_PX,
        OpticsArg::Zoom => F_ZOOM_PX,
    };
    Ok(SimConfig {
        scenario,
        mode: controller,
        pseudo: m.pseudo.into(),
        detector: DetectorModel {
            f_px,
            width: IMAGE_WIDTH_PX,
            latency: latency_ms * 1e-3,
            jitter: m.jitter_ms * 1e-3,
            noise_px: m.noise_px,
            miss_rate,
            false_positive_rate: m.false_positive_rate,
        },
        motor: MotorParams {
            plant_gain: m.plant_gain,
            viscous: m.friction_viscous,
            coulomb: m.friction_coulomb,
            current_tau: m.current_tau_ms * 1e-3,
            ..MotorParams::default()
        },
        fps: m.fps,
        best_pole: m.best_pole,
        best_q_phi: m.best_q_phi,
        seed,
        duration,
        record_logs,
        stamp_arrivals: !m.unstamped_arrivals,
        oracle: None,
    })
}

fn create_dir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir)
        .with_context(|| format!("creating output directory {}", dir.display()))
}

/// What `summary.json` holds: the summary's fields at the top level, the full config under "config".
pub fn summary_json(cfg: &SimConfig, s: &Summary) -> Result<serde_json::Value> {
    let mut obj = serde_json::to_value(s)?;
    if let Some(o) = obj.as_object_mut() {
        o.insert("config".into(), serde_json::to_value(cfg)?);
    }
    Ok(obj)
}

/// Write `summary.json`, `trace.csv`, `frames.csv`, `histogram.png`, `traces.png` (and logs) into `dir`.
pub fn write_outputs(dir: &Path, cfg: &SimConfig, out: &SimOutput, s: &Summary) -> Result<()> {
    create_dir(dir)?;
    let p = dir.join("summary.json");
    let obj = summary_json(cfg, s)?;
    std::fs::write(&p, serde_json::to_string_pretty(&obj)?)
        .with_context(|| format!("writing {}", p.display()))?;
    let write_csv =
        |name: &str, rows: &mut dyn FnMut(&mut csv::Writer<std::fs::File>) -> Result<()>| {
            let p = dir.join(name);
            let mut w =
                csv::Writer::from_path(&p).with_context(|| format!("creating {}", p.display()))?;
            rows(&mut w).with_context(|| format!("writing {}", p.display()))?;
            w.flush()
                .with_context(|| format!("writing {}", p.display()))
        };
    write_csv("trace.csv", &mut |w| {
        for r in &out.trace {
            w.serialize(r)?;
        }
        Ok(())
    })?;
    write_csv("frames.csv", &mut |w| {
        for r in &out.frames {
            w.serialize(r)?;
        }
        Ok(())
    })?;
    plot::histogram_png(&dir.join("histogram.png"), s)?;
    plot::traces_png(&dir.join("traces.png"), s, &out.trace)?;
    if let Some(l) = &out.logs {
        let ld = dir.join("logs");
        create_dir(&ld)?;
        for (name, lines) in [
            ("1_encoder_vals-sim.txt", &l.encoder),
            ("kf_vals-sim.txt", &l.kf),
            ("yolo_cmds-sim.txt", &l.yolo),
            ("1_timestamps-sim.txt", &l.timestamps),
        ] {
            let p = ld.join(name);
            let mut f = std::io::BufWriter::new(
                std::fs::File::create(&p).with_context(|| format!("creating {}", p.display()))?,
            );
            for line in lines {
                writeln!(f, "{line}").with_context(|| format!("writing {}", p.display()))?;
            }
        }
    }
    Ok(())
}

/// The configuration, simulation and summary of one `track-sim` run (nothing written: `--out` and
/// `--write-logs` are used by [`run`] only). What `acinonyx track-sim` and the Python package's
/// `track_sim` run.
pub fn simulate_args(args: &TrackSimArgs) -> Result<(SimConfig, SimOutput, Summary)> {
    let mut cfg = build_config(
        &args.scenario,
        args.controller.into(),
        args.latency_ms,
        args.miss_rate,
        args.seed,
        &args.model,
        args.write_logs,
    )?;
    cfg.oracle = args.oracle.map(Into::into);
    let out = simulate(&cfg);
    let s = summarise(&cfg, &out);
    Ok((cfg, out, s))
}

/// The line `track-sim` prints: the run's options (always the plant gain) and its main numbers.
fn summary_line(s: &Summary, out: &Path) -> String {
    format!(
        "track-sim {} controller={} pseudo_observation={} plant_gain b={} rad/s^2/A latency={} ms miss={} \
         seed={}: frames in view rotating {} / static {} (ideal {}), central-20% {:.3} (within the travel {:.3}), \
         RMS centring {:.1} px, saturation {:.3}{} -> {}",
        s.scenario,
        s.controller,
        s.pseudo_observation,
        s.plant_gain,
        s.latency_ms,
        s.miss_rate,
        s.seed,
        s.frames_in_view_rotating,
        s.frames_in_view_static,
        s.frames_in_view_ideal,
        s.central20_fraction,
        s.central20_fraction_in_travel,
        s.rms_centring_px,
        s.saturation_fraction,
        if s.endstop_hit { ", END STOP HIT" } else { "" },
        out.display()
    )
}

/// Run `track-sim`: simulate, write outputs, print a one-line summary (always including the plant gain).
pub fn run(args: &TrackSimArgs) -> Result<()> {
    let (cfg, out, s) = simulate_args(args)?;
    write_outputs(&args.out, &cfg, &out, &s)?;
    println!("{}", summary_line(&s, &args.out));
    Ok(())
}

/// `acinonyx track-sweep`: scenarios × controllers × latency × miss rate, averaged over seeds.
#[derive(clap::Args, Debug, Clone)]
pub struct TrackSweepArgs {
    /// Output directory for `sweep.csv` and `sweep.md`.
    #[arg(long)]
    pub out: PathBuf,
    /// Seeds per cell (1..=N), averaged.
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// Scenarios, comma-separated without spaces (names as for `track-sim --scenario`); default: all.
    #[arg(long, value_delimiter = ',')]
    pub scenarios: Vec<String>,
    /// Mean detector latencies (ms), comma-separated without spaces.
    #[arg(long, value_delimiter = ',', default_value = "0,50,100,150")]
    pub latencies_ms: Vec<f64>,
    /// Miss rates (probability that the detector misses a visible subject), comma-separated without
    /// spaces.
    #[arg(long, value_delimiter = ',', default_value = "0,0.3,0.5")]
    pub miss_rates: Vec<f64>,
    /// Model options.
    #[command(flatten)]
    pub model: ModelArgs,
}

/// One averaged cell of the sweep.
#[derive(Clone, Debug, serde::Serialize)]
pub struct SweepRow {
    /// Scenario.
    pub scenario: String,
    /// Controller.
    pub controller: String,
    /// Latency (ms).
    pub latency_ms: f64,
    /// Miss rate.
    pub miss_rate: f64,
    /// Seeds averaged.
    pub seeds: u64,
    /// Mean frames in view, rotating.
    pub frames_rotating: f64,
    /// Mean frames in view, static.
    pub frames_static: f64,
    /// Mean ideal frames (upper bound).
    pub frames_ideal: f64,
    /// Mean rotating/static ratio.
    pub ratio: f64,
    /// Smallest ratio over the seeds.
    pub ratio_min: f64,
    /// Mean central-20 % fraction (rotating).
    pub central20: f64,
    /// Mean RMS centring error (px).
    pub rms_px: f64,
    /// Mean saturation fraction.
    pub saturation: f64,
    /// Fraction of seeds that hit the end stop.
    pub endstop: f64,
}

/// Run the sweep and return its rows (also used by tests).
pub fn sweep_rows(args: &TrackSweepArgs) -> Result<Vec<SweepRow>> {
    if args.seeds == 0 {
        bail!("invalid option: --seeds must be >= 1");
    }
    let scenarios: Vec<String> = if args.scenarios.is_empty() {
        SCENARIOS.iter().map(|s| s.to_string()).collect()
    } else {
        args.scenarios.clone()
    };
    let mut rows = Vec::new();
    for sc in &scenarios {
        for ctrl in [
            ControllerMode::Paper,
            ControllerMode::FirmwareAsBuilt,
            ControllerMode::Best,
        ] {
            for &lat in &args.latencies_ms {
                for &miss in &args.miss_rates {
                    let mut acc = [0.0f64; 8];
                    let mut rmin = f64::INFINITY;
                    for seed in 1..=args.seeds {
                        let cfg = build_config(sc, ctrl, lat, miss, seed, &args.model, false)?;
                        let s = summarise(&cfg, &simulate(&cfg));
                        let ratio = s.view_ratio.unwrap_or(0.0);
                        rmin = rmin.min(ratio);
                        for (a, v) in acc.iter_mut().zip([
                            s.frames_in_view_rotating as f64,
                            s.frames_in_view_static as f64,
                            s.frames_in_view_ideal as f64,
                            ratio,
                            s.central20_fraction,
                            s.rms_centring_px,
                            s.saturation_fraction,
                            f64::from(u8::from(s.endstop_hit)),
                        ]) {
                            *a += v;
                        }
                    }
                    let n = args.seeds as f64;
                    let m = acc.map(|a| a / n);
                    rows.push(SweepRow {
                        scenario: sc.clone(),
                        controller: ctrl.name().into(),
                        latency_ms: lat,
                        miss_rate: miss,
                        seeds: args.seeds,
                        frames_rotating: m[0],
                        frames_static: m[1],
                        frames_ideal: m[2],
                        ratio: m[3],
                        ratio_min: rmin,
                        central20: m[4],
                        rms_px: m[5],
                        saturation: m[6],
                        endstop: m[7],
                    });
                }
            }
        }
    }
    Ok(rows)
}

/// Markdown table of sweep rows.
pub fn sweep_markdown(rows: &[SweepRow]) -> String {
    let mut s = String::from(
        "| scenario | controller | latency ms | miss | frames rot | frames static | frames ideal | ratio (mean) | ratio (min) | central 20 % | RMS px | saturation | end stop |\n\
         |---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        s.push_str(&format!(
            "| {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {:.2} | {:.2} | {:.3} | {:.0} | {:.3} | {:.1} |\n",
            r.scenario,
            r.controller,
            r.latency_ms,
            r.miss_rate,
            r.frames_rotating,
            r.frames_static,
            r.frames_ideal,
            r.ratio,
            r.ratio_min,
            r.central20,
            r.rms_px,
            r.saturation,
            r.endstop
        ));
    }
    s
}

/// Markdown table of the two oracle bounds per scenario (zero latency, no misses; deterministic, seed 1).
pub fn oracle_markdown(args: &TrackSweepArgs) -> Result<String> {
    let scenarios: Vec<String> = if args.scenarios.is_empty() {
        SCENARIOS.iter().map(|s| s.to_string()).collect()
    } else {
        args.scenarios.clone()
    };
    let mut s = String::from(
        "Oracle bounds (true subject path, zero latency, physics-rate control, exact b; not a rig \
         controller):\n\n| scenario | oracle | frames rot | frames static | ratio | central 20 % | RMS px |\n\
         |---|---|---:|---:|---:|---:|---:|\n",
    );
    for sc in &scenarios {
        for o in [sim::Oracle::Entry, sim::Oracle::Start] {
            let mut cfg = build_config(sc, ControllerMode::Best, 0.0, 0.0, 1, &args.model, false)?;
            cfg.oracle = Some(o);
            let r = summarise(&cfg, &simulate(&cfg));
            s.push_str(&format!(
                "| {} | {} | {} | {} | {:.2} | {:.3} | {:.0} |\n",
                sc,
                o.name(),
                r.frames_in_view_rotating,
                r.frames_in_view_static,
                r.view_ratio.unwrap_or(0.0),
                r.central20_fraction,
                r.rms_centring_px
            ));
        }
    }
    Ok(s)
}

/// Run `track-sweep`: write `OUT/sweep.csv` and `OUT/sweep.md`.
pub fn run_sweep(args: &TrackSweepArgs) -> Result<()> {
    let rows = sweep_rows(args)?;
    create_dir(&args.out)?;
    let p = args.out.join("sweep.csv");
    let mut w = csv::Writer::from_path(&p).with_context(|| format!("creating {}", p.display()))?;
    for r in &rows {
        w.serialize(r)
            .with_context(|| format!("writing {}", p.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", p.display()))?;
    let md = format!(
        "Plant gain b = {} rad s⁻² A⁻¹, optics {}, pseudo_observation {} (paper and firmware-as-built; \
         best and the oracles: none), fps {}, jitter {} ms, false positives {}/image, {} seeds per \
         cell.\n\n{}",
        args.model.plant_gain,
        clap::ValueEnum::to_possible_value(&args.model.optics)
            .expect("every optics value has a name")
            .get_name(),
        PseudoObs::from(args.model.pseudo).name(),
        args.model.fps,
        args.model.jitter_ms,
        args.model.false_positive_rate,
        args.seeds,
        sweep_markdown(&rows)
    );
    let md = format!("{md}\n{}", oracle_markdown(args)?);
    let p = args.out.join("sweep.md");
    std::fs::write(&p, md).with_context(|| format!("writing {}", p.display()))?;
    println!(
        "track-sweep: {} cells x {} seeds (plant_gain b = {}) -> {}",
        rows.len(),
        args.seeds,
        args.model.plant_gain,
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct SimCli {
        #[command(flatten)]
        args: TrackSimArgs,
    }

    /// Every value reported under a key containing "pseudo" in a JSON tree.
    fn pseudo_values(v: &serde_json::Value, out: &mut Vec<String>) {
        if let Some(m) = v.as_object() {
            for (k, x) in m {
                if k.contains("pseudo") {
                    out.push(x.to_string());
                }
                pseudo_values(x, out);
            }
        }
    }

    #[test]
    fn the_pseudo_observation_has_one_name_in_every_output() {
        // (extra options, the name every output must give)
        let cases: [(&[&str], &str); 4] = [
            (&["--controller", "paper"], "firmware"),
            (
                &["--controller", "firmware-as-built", "--pseudo", "paper"],
                "paper",
            ),
            (&["--controller", "best", "--pseudo", "paper"], "none"),
            (&["--controller", "paper", "--oracle", "entry"], "none"),
        ];
        let dir = tempfile::tempdir().unwrap();
        for (extra, name) in cases {
            let out = dir.path().join(name);
            let mut argv = vec!["x", "--duration", "0.5", "--out", out.to_str().unwrap()];
            argv.extend_from_slice(extra);
            let args = SimCli::parse_from(&argv).args;
            let (cfg, sim, s) = simulate_args(&args).unwrap();
            write_outputs(&out, &cfg, &sim, &s).unwrap();
            let line = summary_line(&s, &out);
            assert!(
                line.contains(&format!(" pseudo_observation={name} ")),
                "{extra:?}: {line}"
            );
            let json: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                    .unwrap();
            let mut found = Vec::new();
            pseudo_values(&json, &mut found);
            assert!(
                !found.is_empty() && found.iter().all(|v| *v == format!("\"{name}\"")),
                "{extra:?}: summary.json reports {found:?}"
            );
        }
    }

    #[test]
    fn sweep_md_names_the_pseudo_observation_as_the_option_does() {
        let dir = tempfile::tempdir().unwrap();
        #[derive(Parser)]
        struct SweepCli {
            #[command(flatten)]
            args: TrackSweepArgs,
        }
        let args = SweepCli::parse_from([
            "x",
            "--out",
            dir.path().to_str().unwrap(),
            "--seeds",
            "1",
            "--scenarios",
            "human-5ms-6m",
            "--latencies-ms",
            "0",
            "--miss-rates",
            "0",
            "--pseudo",
            "paper",
            "--duration",
            "0.5",
        ])
        .args;
        run_sweep(&args).unwrap();
        let md = std::fs::read_to_string(dir.path().join("sweep.md")).unwrap();
        let head = md.lines().next().unwrap();
        assert!(head.contains("pseudo_observation paper "), "{head}");
        assert!(head.contains("optics webcam,"), "{head}");
    }
}
