//! `acinonyx`: markerless 3-D motion capture of animals — reconstruct, evaluate, simulate.

mod demo;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// acinonyx — 3-D skeleton trajectories of running animals from 2-D keypoints (DeepLabCut, SLEAP).
///
/// Start with `acinonyx demo` (no data needed). Reconstruct a trial folder (metadata.json +
/// extrinsic_calib/ + dlc/ or points2d/, SLEAP's sleap/, or an Anipose trial's calibration.toml + pose-2d/)
/// with `acinonyx reconstruct TRIAL --out DIR`, a whole project with `acinonyx batch PROJECT --out DIR`.
#[derive(Parser, Debug)]
#[command(name = "acinonyx", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Reconstruct a trial: fit the skeleton to every 2-D keypoint of every frame at once (FTE).
    Reconstruct(ReconstructArgs),
    /// Reconstruct every trial folder under a project (resumable, in parallel, sharded for a cluster).
    Batch(BatchArgs),
    /// Synthesise a galloping cheetah seen by a ring of cameras, reconstruct it and score it against truth.
    Demo(demo::DemoArgs),
    /// Compare an estimate with a reference trajectory (MPE, MPJPE, CVE as the monocular paper codes them).
    Evaluate(acinonyx_eval::EvaluateArgs),
    /// Detect foot contacts of a reconstruction as the monocular paper does; writes its contact JSON.
    Contacts(acinonyx_dynamics::ContactsArgs),
    /// Redo an output folder's report.html (the 3-D report page) from the files in it.
    Report(acinonyx_report::ReportArgs),
    /// Write an output folder's marker trajectories as TRC, C3D, NPY or Anipose pose-3d CSV.
    Export(acinonyx_export::ExportArgs),
    /// Print a skeleton (built-in or file) in the documented TOML format.
    Skeleton(SkeletonArgs),
    /// Simulate the rotating-camera rig in closed loop and measure capture yield.
    TrackSim(acinonyx_tracksim::TrackSimArgs),
    /// Run the tracker results table over scenarios × controllers × latency × miss rate.
    TrackSweep(acinonyx_tracksim::TrackSweepArgs),
    /// Rotating-camera rig: synchronise its logs into a trial, calibrate the camera-on-motor mounts.
    Rig(acinonyx_rig::cli::RigArgs),
    /// Synthetic trials with known truth, the noise model fitted to real detections, the generalisation benchmark.
    Synth(Box<acinonyx_synth::SynthCommand>),
    /// Train data-driven priors (GMM pose prior, linear motion prior).
    Prior {
        #[command(subcommand)]
        command: PriorCommand,
    },
    /// Convert a dataset's trial into a trial folder.
    Import {
        #[command(subcommand)]
        command: ImportCommand,
    },
}

#[derive(Subcommand, Debug)]
enum ImportCommand {
    /// A force-plate trial of the K-FTE publication (meta.json, meas2d_recovered.csv,
    /// kinematic_multiview.json, calibration_recovered.json if any): metadata.json, calibration.toml and
    /// points2d/; cameras without a recovered calibration are fitted to the published reprojections.
    Kinetic(KineticArgs),
}

#[derive(clap::Args, Debug)]
struct KineticArgs {
    /// The kinetic trial folder.
    src: PathBuf,
    /// The trial folder to write (all-or-nothing).
    #[arg(long)]
    out: PathBuf,
    /// Fit every camera, also where calibration_recovered.json exists (prints the fit against it).
    #[arg(long)]
    refit_cameras: bool,
}

#[derive(Subcommand, Debug)]
enum PriorCommand {
    /// Train a prior file from 3-D trajectories.
    Train(acinonyx_prior::PriorTrainArgs),
}

#[derive(clap::Args, Debug)]
struct SkeletonArgs {
    /// Built-in name (acinoset, cheetah-24) or a skeleton file (.toml or .json).
    name: String,
    /// Animal whose link parameters cheetah-24 uses (jules, phantom, acinoset, shiraz, arabia).
    #[arg(long)]
    animal: Option<String>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Method {
    /// Full trajectory estimation (robust, all frames at once).
    Fte,
    /// Pairwise triangulation baseline (AcinoSet TRI).
    Tri,
    /// FTE (data-driven with --prior), then contacts, then the physics stage: equations of motion,
    /// joint torques and ground reaction forces (skeleton with inertias, e.g. cheetah-24). Also writes
    /// torques.csv, grf.csv, contacts.json, grf.svg, torques.svg.
    Physics,
}

#[derive(clap::Args, Debug)]
struct ReconstructArgs {
    /// Trial folder: metadata.json (optional), the calibration (extrinsic_calib/ here or in a parent folder, or a
    /// calibration.toml), and the 2-D points: dlc/ (DeepLabCut .h5 or .csv per camera), sleap/
    /// (`<camera>.analysis.h5`), pose-2d/ (Anipose) or points2d/ (`frame,marker,x,y[,likelihood]` per camera).
    trial: PathBuf,
    /// Output folder for positions.csv, states.csv, summary.json and plots.
    #[arg(long)]
    out: PathBuf,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(clap::Args, Debug)]
struct BatchArgs {
    /// Project folder: every folder under it that holds dlc/, sleap/, pose-2d/ or points2d/ is a trial.
    project: PathBuf,
    /// Output root: trial `a/b` of the project goes to OUTROOT/a/b; OUTROOT/batch.csv and index.html sum up.
    #[arg(long)]
    out: PathBuf,
    /// Trials reconstructed at the same time.
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// Take shard I of N of the sorted trial list (1 ≤ I ≤ N; e.g. `--shard $SLURM_ARRAY_TASK_ID/8`).
    #[arg(long, default_value = "1/1")]
    shard: acinonyx::Shard,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Units {
    /// Millimetres (Anipose's convention).
    Mm,
    /// Metres (Pose2Sim).
    M,
}

/// The reconstruction options `reconstruct` and `batch` share.
#[derive(clap::Args, Debug)]
struct RunArgs {
    /// First video frame (inclusive); default: the first frame with data.
    #[arg(long)]
    start: Option<i64>,
    /// Last video frame (inclusive); default: the last frame with data.
    #[arg(long)]
    end: Option<i64>,
    /// Cameras to use, e.g. `cam2,cam5` (one camera = monocular). Default: all.
    #[arg(long, value_delimiter = ',')]
    cameras: Option<Vec<String>>,
    /// Skeleton: built-in name (acinoset, cheetah-24) or a .toml/.json file. Default: metadata.json's, else acinoset.
    #[arg(long)]
    skeleton: Option<String>,
    /// Animal for cheetah-24 link parameters (default: metadata.json's).
    #[arg(long)]
    animal: Option<String>,
    /// Reconstruction method.
    #[arg(long, value_enum, default_value_t = Method::Fte)]
    method: Method,
    /// Frame rate (Hz) if metadata.json has none.
    #[arg(long)]
    fps: Option<f64>,
    /// DeepLabCut likelihood threshold: points at or below it are ignored (points without likelihood are kept).
    #[arg(long, default_value_t = 0.5)]
    likelihood: f64,
    /// Iteration cap of the solver. The solve stops when it has converged (an accepted step lowers the
    /// objective by less than 1e-7 of it); the default cap of 500 is only a safety net, and a run that
    /// reaches it says so (summary.json `stop_reason`: max_iterations).
    #[arg(long)]
    max_iterations: Option<usize>,
    /// For points without a likelihood: after a first solve, drop those reprojecting farther than this
    /// (px) and solve again.
    #[arg(long)]
    outlier_px: Option<f64>,
    /// With one camera: σ (m/s) of the no-side-slip term that ties the trunk's horizontal velocity to
    /// its heading (depth drift is otherwise invisible); 0 = off.
    #[arg(long, default_value_t = acinonyx_fte::DEFAULT_SIDE_SLIP_SIGMA)]
    side_slip: f64,
    /// Data-driven prior file (`acinonyx prior train`): adds the GMM pose prior and the linear motion
    /// prior (cheetah-24 skeleton). With one camera the limbs then start in the pose prior's most
    /// probable pose.
    #[arg(long)]
    prior: Option<PathBuf>,
    /// With --prior: leave the pose prior out (ablation).
    #[arg(long)]
    no_pose_prior: bool,
    /// With --prior: leave the motion prior out (ablation).
    #[arg(long)]
    no_motion_prior: bool,
    /// Warm start from a states.csv (e.g. an earlier reconstruction) instead of the data-driven initialisation.
    #[arg(long)]
    init_states: Option<PathBuf>,
    /// With one camera: the apparent lengths that place the initialisation in depth.
    #[arg(long, value_enum, default_value_t = MonoDepth::Trunk)]
    mono_depth: MonoDepth,
    /// With one camera: solve the full problem for a few iterations from every start of the
    /// initialisation — the path of the image motion's heading, its mirror image, and the paths at the
    /// depths the trunk's foreshortening gives for eight headings around the line of sight (towards,
    /// away, across, oblique) — and go on from the lowest objective. `auto`: on
    /// without --prior; with it off (the prior already carries the heading; measured in BENCHMARKS.md)
    /// unless the one start's solve stops at the iteration cap, when the race runs and the lower
    /// objective is kept.
    #[arg(long, value_enum, default_value_t = Switch::Auto)]
    mono_headings: Switch,
    /// With one camera: the ground term on the ground plane (metadata.json's ground_plane_height,
    /// else z = 0). `BELOW`: a floor — no foot below the plane (σ in m), free above it; `BELOW,ABOVE`:
    /// also the lowest foot of each frame pulled onto the plane with σ ABOVE (e.g. `0.03,0.15`);
    /// `off`: no ground term. Solved as a second stage, from the solution without it.
    #[arg(long, value_name = "BELOW[,ABOVE]|off", default_value_t = acinonyx::GroundSigma::default())]
    ground_sigma: acinonyx::GroundSigma,
    /// The track of SLEAP analysis files to read (0 = the first).
    #[arg(long)]
    track: Option<usize>,
    /// Unit of a calibration.toml's translations (the calibration board's unit).
    #[arg(long, value_enum, default_value_t = Units::Mm)]
    calibration_units: Units,
    /// With --method physics: the contact schedule (the paper's contact JSON, e.g. from `acinonyx
    /// contacts`) instead of detecting it on the kinematic solution.
    #[arg(long)]
    contacts: Option<PathBuf>,
    /// With --method physics: the ground plane's height (m, world z). Default: metadata.json's
    /// `ground_plane_height`, else the median over feet of each foot's lowest point.
    #[arg(long)]
    ground_height: Option<f64>,
    /// With --method physics: iteration budget of the physics solve.
    #[arg(long)]
    physics_iterations: Option<usize>,
    /// With --method physics: a foot in stance stays within this height (m) of the ground plane.
    /// Default 0.10 (the monocular paper's); its force-plate runs used 0.03.
    #[arg(long, value_name = "M")]
    stance_band: Option<f64>,
    /// With --method physics: the largest horizontal ground reaction force (body weights) along each
    /// of the friction pyramid's four directions. Default 5 (the monocular paper's); its force-plate
    /// runs used 3.
    #[arg(long, value_name = "BW")]
    grf_xy_max: Option<f64>,
    /// Rotating cameras (encoder/<camera>.csv): make each frame's encoder angle of each camera on a motor
    /// an unknown of the FTE problem, tied to the logged angle (σ --encoder-sd-mrad) and smoothed by a
    /// constant-acceleration model (σ --encoder-accel-sd); writes encoder_refined.csv and the angles'
    /// change under summary.json's `encoder_refinement`. Needs two or more cameras.
    #[arg(long)]
    refine_encoder: bool,
    /// With --refine-encoder: σ of a logged encoder angle (mrad). The default is a 1 ms sync error of
    /// the frame stamps at 2 rad/s (the quantisation, 0.018 mrad, is negligible beside it).
    #[arg(long, default_value_t = acinonyx_fte::encoder::DEFAULT_ENCODER_SD_RAD * 1e3)]
    encoder_sd_mrad: f64,
    /// With --refine-encoder: σ of the motor's change of angular acceleration from one frame to the
    /// next (rad/s²).
    #[arg(long, default_value_t = acinonyx_fte::encoder::DEFAULT_ENCODER_ACCEL_SD)]
    encoder_accel_sd: f64,
    /// Skip the SVG plots.
    #[arg(long)]
    no_plots: bool,
    /// Also write exports into the output folder: trc (positions.trc), c3d (positions.c3d), npy
    /// (positions.npy), anipose-csv (pose-3d.csv); several separated by commas.
    #[arg(long, value_enum, value_delimiter = ',')]
    export: Vec<acinonyx_export::Format>,
    /// Length unit of the exports (default: mm for trc, c3d and anipose-csv; m for npy).
    #[arg(long, value_enum)]
    export_units: Option<acinonyx_export::Units>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum MonoDepth {
    /// The trunk axis alone, corrected for its foreshortening by the heading.
    Trunk,
    /// The trunk and every rigid segment: each bounds the depth from above.
    Segments,
}

/// An option that is on, off, or decided by the other options.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
enum Switch {
    /// Decided by the other options (see the option's help).
    Auto,
    On,
    Off,
}

impl From<Switch> for Option<bool> {
    fn from(s: Switch) -> Self {
        match s {
            Switch::Auto => None,
            Switch::On => Some(true),
            Switch::Off => Some(false),
        }
    }
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reconstruct(a) => run_reconstruct(&a),
        Command::Batch(a) => run_batch(&a),
        Command::Demo(a) => demo::run(&a),
        Command::Evaluate(a) => acinonyx_eval::run_evaluate(&a),
        Command::Contacts(a) => acinonyx_dynamics::run_contacts(&a),
        Command::Report(a) => acinonyx_report::run_report(&a),
        Command::Export(a) => acinonyx_export::run_export(&a),
        Command::Skeleton(a) => {
            acinonyx::load_skeleton(&a.name, a.animal.as_deref()).map(|s| print!("{}", s.to_toml()))
        }
        Command::TrackSim(a) => acinonyx_tracksim::run(&a),
        Command::TrackSweep(a) => acinonyx_tracksim::run_sweep(&a),
        Command::Rig(a) => acinonyx_rig::cli::run(&a),
        Command::Synth(a) => acinonyx_synth::run(&a),
        Command::Prior {
            command: PriorCommand::Train(a),
        } => acinonyx_prior::run_train(&a),
        Command::Import {
            command: ImportCommand::Kinetic(a),
        } => acinonyx::kinetic::import_kinetic(
            &a.src,
            &a.out,
            &acinonyx::kinetic::KineticOptions {
                refit_cameras: a.refit_cameras,
            },
        )
        .map(|imp| print!("{}", acinonyx::kinetic::describe(&imp))),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

impl RunArgs {
    /// The library's options for these arguments.
    fn options(&self) -> acinonyx::ReconstructOptions {
        acinonyx::ReconstructOptions {
            start: self.start,
            end: self.end,
            cameras: self.cameras.clone(),
            skeleton: self.skeleton.clone(),
            animal: self.animal.clone(),
            method: match self.method {
                Method::Fte => acinonyx::Method::Fte,
                Method::Tri => acinonyx::Method::Tri,
                Method::Physics => acinonyx::Method::Physics,
            },
            fps: self.fps,
            likelihood: self.likelihood,
            max_iterations: self.max_iterations,
            outlier_px: self.outlier_px,
            side_slip: self.side_slip,
            prior: self.prior.clone(),
            no_pose_prior: self.no_pose_prior,
            no_motion_prior: self.no_motion_prior,
            init_states: self.init_states.clone(),
            mono_depth: match self.mono_depth {
                MonoDepth::Trunk => acinonyx_fte::MonocularDepth::Trunk,
                MonoDepth::Segments => acinonyx_fte::MonocularDepth::Segments,
            },
            mono_headings: self.mono_headings.into(),
            ground: self.ground_sigma.0,
            track: self.track,
            calibration_units: match self.calibration_units {
                Units::Mm => acinonyx::CalibrationUnits::Mm,
                Units::M => acinonyx::CalibrationUnits::M,
            },
            contacts: self.contacts.clone(),
            ground_height: self.ground_height,
            stance_band: self.stance_band,
            grf_xy_max: self.grf_xy_max,
            physics_iterations: self.physics_iterations,
            refine_encoder: self.refine_encoder.then_some(
                acinonyx_fte::encoder::EncoderRefinement {
                    sd_rad: self.encoder_sd_mrad * 1e-3,
                    accel_sd: self.encoder_accel_sd,
                },
            ),
        }
    }
}

/// `acinonyx reconstruct`: load, solve (with a progress bar), write, and say what was written.
fn reconstruct(a: &ReconstructArgs) -> Result<acinonyx::Reconstruction> {
    let opts = a.run.options();
    let trial = acinonyx::load_trial(&a.trial, &opts)?;
    let pb = progress(0);
    let rec = acinonyx::reconstruct(&trial, &opts, &mut |p| {
        pb.set_length(p.max_iterations as u64);
        pb.set_position(p.iteration as u64);
        pb.set_message(format!("cost {:.4e}", p.cost));
    });
    pb.finish_and_clear();
    let rec = rec?;
    warn_without_font(a.run.no_plots);
    rec.write_with_exports(&a.out, !a.run.no_plots, &a.run.export, a.run.export_units)?;
    let s = &rec.summary;
    if let Some(p) = s.get("outlier_pass").filter(|p| !p.is_null()) {
        eprintln!(
            "second pass without {} points beyond {} px: {} iterations",
            p["removed_points"], p["outlier_px"], p["iterations"]
        );
    }
    eprintln!(
        "{}: {} frames × {} cameras, {} — reprojection median {} px, total {:.3} s → {}",
        trial.trial.dir.display(),
        rec.frames.len(),
        rec.cameras.len(),
        s["method"].as_str().unwrap_or(""),
        s["reprojection_px"]["median"]
            .as_f64()
            .map_or("n/a".into(), |m| format!("{m:.2}")),
        s["total_seconds"].as_f64().unwrap_or(f64::NAN),
        a.out.display()
    );
    // A solve that ran out of iterations is a result, but not a converged one: say so.
    for (what, stage, flag) in [
        ("the solve", s, "--max-iterations"),
        (
            "the kinematic stage",
            &s["kinematic_stage"],
            "--max-iterations",
        ),
        ("the physics solve", &s["physics"], "--physics-iterations"),
    ] {
        if stage["stop_reason"] == "max_iterations" {
            eprintln!(
                "warning: {what} stopped at its iteration cap ({}) before converging; {flag} raises it",
                stage["max_iterations"]
            );
        }
    }
    Ok(rec)
}

fn run_reconstruct(a: &ReconstructArgs) -> Result<()> {
    reconstruct(a).map(|_| ())
}

fn warn_without_font(no_plots: bool) {
    if !no_plots && !acinonyx_plot::font_available() {
        eprintln!(
            "warning: no TrueType font found (set ACINONYX_FONT to a .ttf file); plots skipped"
        );
    }
}

/// `acinonyx batch`: one progress bar over the trials, a line per failed trial, the totals.
fn run_batch(a: &BatchArgs) -> Result<()> {
    let opts = a.run.options();
    warn_without_font(a.run.no_plots);
    let batch = acinonyx::BatchOptions {
        out: a.out.clone(),
        jobs: a.jobs,
        shard: a.shard,
        plots: !a.run.no_plots,
    };
    let pb = ProgressBar::new(0);
    pb.set_style(
        ProgressStyle::with_template("{spinner} trials [{bar:30}] {pos}/{len} {msg}")
            .unwrap()
            .progress_chars("=> "),
    );
    let summary = acinonyx::run_batch(&a.project, &opts, &batch, &|e| match e {
        acinonyx::BatchEvent::Start { trials, .. } => pb.set_length(trials as u64),
        acinonyx::BatchEvent::Started(name) => pb.set_message(name),
        acinonyx::BatchEvent::Done(row) => {
            if let Some(err) = &row.error {
                pb.println(format!("{}: failed: {err}", row.trial));
            }
            pb.inc(1);
        }
    });
    pb.finish_and_clear();
    let s = summary?;
    use acinonyx::Status;
    eprintln!(
        "{} trials: {} reconstructed, {} up to date, {} failed → {}, {}",
        s.rows.len(),
        s.count(Status::Ok),
        s.count(Status::Skipped),
        s.count(Status::Failed),
        s.csv.display(),
        s.index.display()
    );
    if s.count(Status::Failed) > 0 {
        anyhow::bail!(
            "{} trial(s) failed (see {})",
            s.count(Status::Failed),
            s.csv.display()
        );
    }
    Ok(())
}

/// A progress bar over solver iterations (hidden when stderr is not a terminal).
pub fn progress(max: usize) -> ProgressBar {
    let pb = ProgressBar::new(max as u64);
    pb.set_style(
        ProgressStyle::with_template("{spinner} solving [{bar:30}] {pos}/{len} iterations {msg}")
            .unwrap()
            .progress_chars("=> "),
    );
    pb
}
