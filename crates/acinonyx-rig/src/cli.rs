//! Command-line hook for `acinonyx rig …` (the binary wires [`RigArgs`] as a subcommand and calls [`run`]).

use crate::calibrate::{run_calibrate, CalibSettings};
use crate::simulate::{run_simulate, CaptureSettings, SimulateSettings};
use crate::sync::{report_lines, run_sync, SyncSettings, REPORT_FILE};
use std::path::PathBuf;

/// Arguments of `rig`.
#[derive(clap::Args, Debug, Clone)]
pub struct RigArgs {
    /// What to do.
    #[command(subcommand)]
    pub command: RigCommand,
}

/// The `rig` subcommands.
// Parsed once per run: the simulator's many options make its variant large, which costs nothing here.
#[allow(clippy::large_enum_variant)]
#[derive(clap::Subcommand, Debug, Clone)]
pub enum RigCommand {
    /// Synchronise the rig's logs into a trial: TRIAL/encoder/<camera>.csv (frame,angle_rad) for every
    /// camera with frame stamps, and TRIAL/encoder/sync_report.json.
    ///
    /// LOGDIR holds, for camera N (the N-th of the trial's cameras, 1-based): N_timestamps-… (count-<sec><nsec>,
    /// nanoseconds unpadded), N_encoder_vals-… or a shared encoder_vals-… (ticks, sec.nsec: published Int16
    /// ticks), and optionally N_terminal_logs-… or a shared terminal_logs-… (`skipping` lines of dropped
    /// frames). Dropped frames are removed, the remaining frames numbered 0, 1, … in stamp order, and each
    /// gets the encoder angle interpolated linearly at its stamp + the latency (Int16 wrap unwrapped).
    Sync {
        /// Folder of the rig's logs of one recording.
        logdir: PathBuf,
        /// Trial folder to write encoder/ into.
        #[arg(long)]
        trial: PathBuf,
        /// Encoder angle taken at frame stamp + this (ms): the encoder's stamps lag the frames' by it.
        #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
        latency_ms: f64,
        /// Frames farther than this from any encoder sample get no angle (ms).
        #[arg(long, default_value_t = 50.0)]
        max_gap_ms: f64,
    },
    /// Calibrate the camera-on-motor mounts (R_CM, c_CM, per-frame encoder errors) from a static
    /// checkerboard seen while the motor turns: CALIBDIR holds scene.json (the cameras at encoder zero),
    /// board.csv (corner,x,y,z), corners.csv (frame,camera,corner,x,y) and encoder/<camera>.csv.
    Calibrate {
        /// Calibration folder.
        calibdir: PathBuf,
        /// Output mount file ({camera: {r_cm, c_cm_m, sd, …}}); as TRIAL/encoder/mount.json it is read by
        /// reconstruct.
        #[arg(long)]
        out: PathBuf,
        /// Corner detection noise σ (px).
        #[arg(long, default_value_t = 0.5)]
        corner_sd_px: f64,
    },
    /// Simulate a rig recording into DIR: `calibration` (DIR/calibration/ for rig calibrate, the true mount
    /// in DIR/truth/mount.json) or a track-sim scenario (cheetah-25ms-10m, human-5ms-6m, …): the closed
    /// loop turns the rotating pair (cam1, cam2 on one motor) while a galloping cheetah-24 (a running
    /// human-14 for human-… scenarios) runs the scenario's path; its logs with clock jitter and dropped
    /// frames in DIR/logs/; the skeleton's keypoints through each camera's per-frame extrinsics and the
    /// detection noise model as trials DIR/trial/ (rotating pair, no encoder angles: `rig sync DIR/logs
    /// --trial DIR/trial`), DIR/static/ (static pair) and DIR/both/ (all four); the truth (positions.csv,
    /// states.csv, summary.json for `evaluate --reference DIR/truth`, mount.json, encoder/) in DIR/truth/;
    /// the track-sim and capture metrics in DIR/summary.json.
    Simulate {
        /// `calibration` or a track-sim scenario name.
        #[arg(long)]
        scenario: String,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Tracker scenarios: controller.
        #[arg(long, value_enum, default_value_t = acinonyx_tracksim::ControllerArg::Best)]
        controller: acinonyx_tracksim::ControllerArg,
        /// Tracker scenarios: mean detector latency (ms).
        #[arg(long, default_value_t = 0.0)]
        latency_ms: f64,
        /// Tracker scenarios: detector miss probability.
        #[arg(long, default_value_t = 0.0)]
        miss_rate: f64,
        /// Seed.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Distance of the motor axis behind the optical centre (mm): the calibration camera's, or in a
        /// tracker scenario cam1's (the rotating pair shares the axis; the true mounts go to
        /// DIR/truth/mount.json).
        #[arg(long, default_value_t = 50.0, allow_negative_numbers = true)]
        lever_arm_mm: f64,
        /// Tracker scenarios: full width of the uniform clock jitter on every log stamp (ms).
        #[arg(long, default_value_t = 1.0)]
        clock_jitter_ms: f64,
        /// Tracker scenarios: probability that a frame is dropped.
        #[arg(long, default_value_t = 0.01)]
        drop_rate: f64,
        /// Tracker scenarios: the rig's calibrations from a cameras.json (data/rotating/cameras.json)
        /// [default: the built-in copy of its sportCentreNaoya_Ex1 scenes].
        #[arg(long, value_name = "CAMERAS.json")]
        rig: Option<PathBuf>,
        /// Tracker scenarios, with --rig: the recording whose rotating and static scenes to use.
        #[arg(long, requires = "rig")]
        rig_recording: Option<String>,
        /// Tracker scenarios: the subject's skeleton (built-in name or file) [default: cheetah-24, or
        /// human-14 for human-… scenarios].
        #[arg(long, value_name = "NAME|FILE")]
        skeleton: Option<String>,
        /// Tracker scenarios: a states.csv of the skeleton whose poses (repeated) run the scenario's path
        /// instead of the built-in gait.
        #[arg(long, value_name = "STATES.csv")]
        trajectory: Option<PathBuf>,
        /// Tracker scenarios: detection noise model file [default: acinonyx-synth's built-in model].
        #[arg(long)]
        noise: Option<PathBuf>,
        /// Tracker scenarios: no detection noise.
        #[arg(long, conflicts_with = "noise")]
        no_noise: bool,
        /// Tracker scenarios: scale the noise model's pixel standard deviations (Gaussian core and
        /// outliers; the outlier and missing rates stay) [default: 1].
        #[arg(long, conflicts_with = "no_noise")]
        noise_scale: Option<f64>,
        /// track-sim's model options.
        #[command(flatten)]
        model: acinonyx_tracksim::ModelArgs,
    },
}

/// Run a `rig` subcommand, printing its report.
pub fn run(args: &RigArgs) -> anyhow::Result<()> {
    match &args.command {
        RigCommand::Sync {
            logdir,
            trial,
            latency_ms,
            max_gap_ms,
        } => {
            let r = run_sync(
                logdir,
                trial,
                SyncSettings {
                    latency_ms: *latency_ms,
                    max_gap_ms: *max_gap_ms,
                },
            )?;
            for l in report_lines(&r) {
                println!("{l}");
            }
            println!("report: {}", trial.join(REPORT_FILE).display());
        }
        RigCommand::Calibrate {
            calibdir,
            out,
            corner_sd_px,
        } => {
            if !(corner_sd_px.is_finite() && *corner_sd_px > 0.0) {
                anyhow::bail!("--corner-sd-px {corner_sd_px}: expected a positive number");
            }
            let res = run_calibrate(
                calibdir,
                out,
                CalibSettings {
                    corner_sd_px: *corner_sd_px,
                    ..Default::default()
                },
            )?;
            for m in &res {
                println!(
                    "{}: alpha {:.4}° ± {:.4}°, gamma {:.4}° ± {:.4}°, c_CM [{:.1}, {:.1}, {:.1}] ± [{:.1}, {:.1}, {:.1}] mm; \
                     {} corners in {} frames over {:.1}°, RMS {:.3} px, {} iterations",
                    m.camera,
                    m.angles_deg[1],
                    m.sd.alpha_deg,
                    m.angles_deg[2],
                    m.sd.gamma_deg,
                    m.c_cm_m[0] * 1e3,
                    m.c_cm_m[1] * 1e3,
                    m.c_cm_m[2] * 1e3,
                    m.sd.c_cm_mm[0],
                    m.sd.c_cm_mm[1],
                    m.sd.c_cm_mm[2],
                    m.corners,
                    m.frames,
                    m.angle_span_deg,
                    m.rms_px,
                    m.iterations
                );
            }
            println!("mounts: {}", out.display());
        }
        RigCommand::Simulate {
            scenario,
            out,
            controller,
            latency_ms,
            miss_rate,
            seed,
            lever_arm_mm,
            clock_jitter_ms,
            drop_rate,
            rig,
            rig_recording,
            skeleton,
            trajectory,
            noise,
            no_noise,
            noise_scale,
            model,
        } => {
            run_simulate(
                out,
                &SimulateSettings {
                    scenario: scenario.clone(),
                    controller: (*controller).into(),
                    latency_ms: *latency_ms,
                    miss_rate: *miss_rate,
                    seed: *seed,
                    lever_arm_mm: *lever_arm_mm,
                    clock_jitter_ms: *clock_jitter_ms,
                    drop_rate: *drop_rate,
                    model: model.clone(),
                    capture: CaptureSettings {
                        rig: rig.clone(),
                        recording: rig_recording.clone(),
                        skeleton: skeleton.clone(),
                        trajectory: trajectory.clone(),
                        noise: noise.clone(),
                        no_noise: *no_noise,
                        noise_scale: *noise_scale,
                    },
                },
            )?;
            println!("rig simulate {scenario}: {}", out.display());
        }
    }
    Ok(())
}
