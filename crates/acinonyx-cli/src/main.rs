//! `acinonyx`: markerless 3-D motion capture of animals — reconstruct, evaluate, simulate.

mod demo;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;

/// acinonyx — 3-D skeleton trajectories of running animals from 2-D keypoints (DeepLabCut, SLEAP).
///
/// Start with `acinonyx demo` (no data needed). Reconstruct a trial folder (metadata.json +
/// extrinsic_calib/ + dlc/ or points2d/) with `acinonyx reconstruct TRIAL --out DIR`.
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
    /// Synthesise a galloping cheetah seen by a ring of cameras, reconstruct it and score it against truth.
    Demo(demo::DemoArgs),
    /// Compare an estimate with a reference trajectory (MPE, MPJPE, CVE as the monocular paper codes them).
    Evaluate(acinonyx_eval::EvaluateArgs),
    /// Detect foot contacts of a reconstruction as the monocular paper does; writes its contact JSON.
    Contacts(acinonyx_dynamics::ContactsArgs),
    /// Print a skeleton (built-in or file) in the documented TOML format.
    Skeleton(SkeletonArgs),
    /// Simulate the rotating-camera rig in closed loop and measure capture yield.
    TrackSim(acinonyx_tracksim::TrackSimArgs),
    /// Run the tracker results table over scenarios × controllers × latency × miss rate.
    TrackSweep(acinonyx_tracksim::TrackSweepArgs),
    /// Synthetic trials with known truth, the noise model fitted to real detections, the generalisation benchmark.
    Synth(Box<acinonyx_synth::SynthCommand>),
    /// Train data-driven priors (GMM pose prior, linear motion prior).
    Prior {
        #[command(subcommand)]
        command: PriorCommand,
    },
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
}

#[derive(clap::Args, Debug)]
struct ReconstructArgs {
    /// Trial folder: metadata.json (optional), extrinsic_calib/ here or in a parent folder, and dlc/ (DeepLabCut
    /// .h5 or .csv per camera) or points2d/ (`frame,marker,x,y[,likelihood]` per camera).
    trial: PathBuf,
    /// Output folder for positions.csv, states.csv, summary.json and plots.
    #[arg(long)]
    out: PathBuf,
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
    /// Maximum solver iterations (default: 100 with several cameras; with one, where the objective keeps
    /// creeping down along the poorly seen depth long after the pose has settled, 25 — or 20 with the
    /// pose prior, whose mode the limbs then start from).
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
    /// Skip the SVG plots.
    #[arg(long)]
    no_plots: bool,
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Reconstruct(a) => run_reconstruct(&a),
        Command::Demo(a) => demo::run(&a),
        Command::Evaluate(a) => acinonyx_eval::run_evaluate(&a),
        Command::Contacts(a) => acinonyx_dynamics::run_contacts(&a),
        Command::Skeleton(a) => {
            acinonyx::load_skeleton(&a.name, a.animal.as_deref()).map(|s| print!("{}", s.to_toml()))
        }
        Command::TrackSim(a) => acinonyx_tracksim::run(&a),
        Command::TrackSweep(a) => acinonyx_tracksim::run_sweep(&a),
        Command::Synth(a) => acinonyx_synth::run(&a),
        Command::Prior {
            command: PriorCommand::Train(a),
        } => acinonyx_prior::run_train(&a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

impl ReconstructArgs {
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
        }
    }
}

/// `acinonyx reconstruct`: load, solve (with a progress bar), write, and say what was written.
fn reconstruct(a: &ReconstructArgs) -> Result<acinonyx::Reconstruction> {
    let opts = a.options();
    let trial = acinonyx::load_trial(&a.trial, &opts)?;
    let pb = progress(0);
    let rec = acinonyx::reconstruct(&trial, &opts, &mut |p| {
        pb.set_length(p.max_iterations as u64);
        pb.set_position(p.iteration as u64);
        pb.set_message(format!("cost {:.4e}", p.cost));
    });
    pb.finish_and_clear();
    let rec = rec?;
    if !a.no_plots && !acinonyx_plot::font_available() {
        eprintln!(
            "warning: no TrueType font found (set ACINONYX_FONT to a .ttf file); plots skipped"
        );
    }
    rec.write(&a.out, !a.no_plots)?;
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
    Ok(rec)
}

fn run_reconstruct(a: &ReconstructArgs) -> Result<()> {
    reconstruct(a).map(|_| ())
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
