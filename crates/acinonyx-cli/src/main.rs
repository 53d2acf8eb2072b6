//! `acinonyx`: markerless 3-D motion capture of animals — reconstruct, evaluate, simulate.

mod demo;
mod output;

use acinonyx_fte::{Input, Options};
use acinonyx_model::Skeleton;
use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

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
    /// Print a skeleton (built-in or file) in the documented TOML format.
    Skeleton(SkeletonArgs),
    /// Simulate the rotating-camera rig in closed loop and measure capture yield.
    TrackSim(acinonyx_tracksim::TrackSimArgs),
    /// Run the tracker results table over scenarios × controllers × latency × miss rate.
    TrackSweep(acinonyx_tracksim::TrackSweepArgs),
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
        Command::Reconstruct(a) => reconstruct(&a).map(|_| ()),
        Command::Demo(a) => demo::run(&a),
        Command::Evaluate(a) => acinonyx_eval::run_evaluate(&a),
        Command::Skeleton(a) => {
            load_skeleton(&a.name, a.animal.as_deref()).map(|s| print!("{}", s.to_toml()))
        }
        Command::TrackSim(a) => acinonyx_tracksim::run(&a),
        Command::TrackSweep(a) => acinonyx_tracksim::run_sweep(&a),
        Command::Prior {
            command: PriorCommand::Train(a),
        } => acinonyx_prior::run_train(&a),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

/// A built-in skeleton or a skeleton file.
pub fn load_skeleton(name: &str, animal: Option<&str>) -> Result<Skeleton> {
    if let Some(s) = acinonyx_model::builtin(name, animal) {
        return Ok(s);
    }
    let p = Path::new(name);
    if p.exists() {
        return Ok(Skeleton::from_file(p)?);
    }
    bail!(
        "unknown skeleton '{name}': expected one of {:?} or a .toml/.json skeleton file",
        acinonyx_model::BUILTIN_NAMES
    )
}

/// What `reconstruct` produced (used by the benchmarks).
pub struct Reconstruction {
    summary: serde_json::Value,
}

fn reconstruct(a: &ReconstructArgs) -> Result<Reconstruction> {
    let t0 = Instant::now();
    let opts = acinonyx_io::TrialOptions {
        cameras: a.cameras.clone(),
        ..Default::default()
    };
    let trial = acinonyx_io::load_trial(&a.trial, &opts)?;
    let (first, last) = trial.frame_range();
    let (start, end) = (a.start.unwrap_or(first), a.end.unwrap_or(last));
    if start > end {
        bail!("--start {start} is after --end {end}");
    }
    let trial = trial.cut(start, end)?;
    let skel_name = a
        .skeleton
        .clone()
        .or(trial.metadata.skeleton.clone())
        .unwrap_or_else(|| "acinoset".into());
    let animal = a.animal.clone().or(trial.metadata.animal.clone());
    let skeleton = Arc::new(load_skeleton(&skel_name, animal.as_deref())?);
    let fps = a.fps.or(trial.metadata.fps).with_context(|| {
        format!(
            "{}: no fps in metadata.json; pass --fps",
            trial.dir.display()
        )
    })?;
    let input = Input::from_trial(&trial, skeleton.clone(), start, end, fps)?;
    let markers = skeleton.marker_names();
    let frames = input.frames.clone();
    if !(a.side_slip >= 0.0 && a.side_slip.is_finite()) {
        bail!(
            "--side-slip must be a finite σ ≥ 0 (m/s), got {}",
            a.side_slip
        );
    }
    let mut options = Options {
        likelihood_threshold: a.likelihood,
        monocular_side_slip: (a.side_slip > 0.0).then_some(a.side_slip),
        ..Default::default()
    };
    // One camera with the pose prior (and no warm start): the limbs start in the prior's mode.
    let seeded = input.cameras.len() == 1
        && a.prior.is_some()
        && !a.no_pose_prior
        && a.init_states.is_none();
    options.solver.max_iterations = a
        .max_iterations
        .unwrap_or_else(|| acinonyx_fte::default_max_iterations(input.cameras.len(), seeded));
    let load_seconds = t0.elapsed().as_secs_f64();

    let (positions, q, mut summary) = match a.method {
        Method::Tri => {
            let ts = Instant::now();
            let tri = acinonyx_fte::triangulate(&input, a.likelihood)?;
            let n_nan = tri.iter().flatten().filter(|p| p.is_none()).count();
            let s = json!({"method": "tri", "solve_seconds": ts.elapsed().as_secs_f64(), "untriangulated_marker_frames": n_nan});
            (tri, None, s)
        }
        Method::Fte => {
            let pb = progress(options.solver.max_iterations);
            let (q0, init_summary) = match &a.init_states {
                Some(p) => (read_states(p, &skeleton, &frames)?, None),
                None => acinonyx_fte::initialise(&input, &options)?,
            };
            let init_s = t0.elapsed().as_secs_f64() - load_seconds;
            let prior = match &a.prior {
                Some(p) => Some(
                    acinonyx_prior::Prior::read(p)
                        .with_context(|| format!("{}: cannot load the prior", p.display()))?,
                ),
                None => None,
            };
            let terms = acinonyx_fte::priors::PriorTerms {
                pose: !a.no_pose_prior,
                motion: !a.no_motion_prior,
                ..Default::default()
            };
            let add_priors = |fp: &mut acinonyx_fte::FteProblem| -> Result<()> {
                if let Some(prior) = &prior {
                    acinonyx_fte::priors::add_priors(fp, &skeleton, prior, &terms)?;
                }
                Ok(())
            };
            // One camera cannot place the limbs: start them in the pose prior's mode.
            let mut q0 = q0;
            if let Some(pr) = prior.as_ref().filter(|_| seeded) {
                acinonyx_fte::priors::seed_pose(&mut q0, &skeleton, pr)?;
            }
            let mut fp = acinonyx_fte::build(&input, &options, &q0)?;
            add_priors(&mut fp)?;
            let ts = Instant::now();
            let s = fp.problem.solve_with_callback(&options.solver, |it| {
                pb.set_position(it.iteration as u64 + 1);
                pb.set_message(format!("cost {:.4e}", it.cost));
            });
            pb.finish_and_clear();
            let mut q: Vec<Vec<f64>> = fp
                .blocks
                .iter()
                .map(|&b| fp.problem.block(b).to_vec())
                .collect();
            let mut s = s;
            if let Some(px) = a.outlier_px {
                let pos: Vec<Vec<[f64; 3]>> = q.iter().map(|qf| skeleton.markers(qf)).collect();
                let (input2, removed) = acinonyx_fte::without_gross_outliers(&input, &pos, px)?;
                fp = acinonyx_fte::build(&input2, &options, &q)?;
                add_priors(&mut fp)?;
                let s2 = fp.problem.solve(&options.solver);
                eprintln!(
                    "second pass without {removed} points beyond {px} px: {} iterations",
                    s2.iterations
                );
                q = fp
                    .blocks
                    .iter()
                    .map(|&b| fp.problem.block(b).to_vec())
                    .collect();
                s = s2;
            }
            let pos: Vec<Vec<Option<[f64; 3]>>> = q
                .iter()
                .map(|qf| skeleton.markers(qf).into_iter().map(Some).collect())
                .collect();
            let (m_model, m_meas) =
                acinonyx_fte::acinoset_objective(&input, &q, a.likelihood, &options.loss)?;
            let sj = json!({
                "method": "fte",
                "prior": a.prior.as_ref().map(|p| json!({"file": p.display().to_string(), "pose": !a.no_pose_prior, "motion": !a.no_motion_prior})),
                "iterations": s.iterations,
                "accepted_steps": s.accepted_steps,
                "stop_reason": s.termination,
                "init_seconds": init_s,
                "init_iterations": init_summary.as_ref().map(|x| x.iterations),
                "solve_seconds": ts.elapsed().as_secs_f64(),
                "solver_timing": s.timing,
                "final_cost": s.final_cost,
                "initial_cost": s.initial_cost,
                "final_cost_per_term": s.term_costs.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
                "acinoset_objective": {"total": m_model + m_meas, "model": m_model, "measurement": m_meas,
                    "note": "AcinoSet's cost evaluated on this trajectory: ρ(0) offset of every ignored point included, dx/ddx by backward differences"},
                "observations_used": fp.used,
                "observations_below_threshold": fp.dropped,
                "unknowns": s.num_parameters,
                "residuals": s.num_residuals,
                "solver_log": s.log.iter().map(|i| json!([i.iteration, i.cost, i.damping, i.accepted, i.active_bounds])).collect::<Vec<_>>(),
            });
            (pos, Some(q), sj)
        }
    };
    // Reprojection statistics on the observations that pass the threshold.
    let full_pos: Vec<Vec<[f64; 3]>> = positions
        .iter()
        .map(|r| r.iter().map(|p| p.unwrap_or([f64::NAN; 3])).collect())
        .collect();
    let errs: Vec<(usize, usize, f64)> =
        acinonyx_fte::reprojection_errors(&input, &full_pos, a.likelihood)?
            .into_iter()
            .filter(|e| e.2.is_finite())
            .collect();
    let all: Vec<f64> = errs.iter().map(|e| e.2).collect();
    let per_cam: serde_json::Map<String, serde_json::Value> = trial
        .cameras
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let v: Vec<f64> = errs.iter().filter(|e| e.0 == c).map(|e| e.2).collect();
            (
                name.clone(),
                acinonyx_fte::stats(&v).map_or(
                    json!(null),
                    |(m, mean, p90)| json!({"median": m, "mean": mean, "p90": p90, "n": v.len()}),
                ),
            )
        })
        .collect();
    let (med, mean, p90) = acinonyx_fte::stats(&all).unwrap_or((f64::NAN, f64::NAN, f64::NAN));
    let obj = summary.as_object_mut().unwrap();
    obj.insert("trial".into(), json!(trial.dir.display().to_string()));
    obj.insert("skeleton".into(), json!(skeleton.name()));
    obj.insert("animal".into(), json!(animal));
    obj.insert("cameras".into(), json!(trial.cameras));
    obj.insert(
        "frames".into(),
        json!({"start": start, "end": end, "count": frames.len()}),
    );
    obj.insert("fps".into(), json!(fps));
    obj.insert("likelihood_threshold".into(), json!(a.likelihood));
    obj.insert(
        "reprojection_px".into(),
        json!({"median": finite(med), "mean": finite(mean), "p90": finite(p90), "n": all.len(), "per_camera": per_cam}),
    );
    let total = t0.elapsed().as_secs_f64();
    obj.insert("load_seconds".into(), json!(load_seconds));
    obj.insert("total_seconds".into(), json!(total));

    let mut files: Vec<(&str, Vec<u8>)> = vec![(
        "positions.csv",
        output::positions_csv(&frames, &markers, &positions).into_bytes(),
    )];
    if let Some(q) = &q {
        files.push((
            "states.csv",
            output::states_csv(&frames, &skeleton.coord_names(), q)?.into_bytes(),
        ));
    }
    let plots = !a.no_plots && acinonyx_plot::font_available();
    if !a.no_plots && !plots {
        eprintln!(
            "warning: no TrueType font found (set ACINONYX_FONT to a .ttf file); plots skipped"
        );
    }
    if plots {
        files.push((
            "reprojection.svg",
            output::reprojection_svg(&trial.cameras, &markers, &errs)?.into_bytes(),
        ));
        files.push((
            "trajectory.svg",
            output::trajectory_svg(&markers, &positions)?.into_bytes(),
        ));
    }
    files.push(("summary.json", serde_json::to_vec_pretty(&summary)?));
    output::write_all(&a.out, &files)?;
    eprintln!(
        "{}: {} frames × {} cameras, {} — reprojection median {:.2} px, total {:.3} s → {}",
        trial.dir.display(),
        frames.len(),
        trial.cameras.len(),
        summary["method"].as_str().unwrap_or(""),
        med,
        total,
        a.out.display()
    );
    Ok(Reconstruction { summary })
}

/// Coordinates per frame from a states.csv (`frame` + the skeleton's coordinate names).
fn read_states(path: &Path, sk: &Skeleton, frames: &[i64]) -> Result<Vec<Vec<f64>>> {
    let mut r = csv_reader(path)?;
    let header: Vec<String> = r
        .headers()
        .with_context(|| format!("{}: no header", path.display()))?
        .iter()
        .map(String::from)
        .collect();
    let names = sk.coord_names();
    let cols: Vec<usize> = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .with_context(|| format!("{}: line 1: no column '{n}'", path.display()))
        })
        .collect::<Result<_>>()?;
    let mut by_frame = std::collections::BTreeMap::new();
    for (i, rec) in r.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: line {}", path.display(), i + 2))?;
        let num = |k: usize| -> Result<f64> {
            let v: f64 = rec.get(k).unwrap_or("").trim().parse().with_context(|| {
                format!(
                    "{}: line {}: column {} is not a number",
                    path.display(),
                    i + 2,
                    k + 1
                )
            })?;
            anyhow::ensure!(
                v.is_finite(),
                "{}: line {}: column {} is not finite",
                path.display(),
                i + 2,
                k + 1
            );
            Ok(v)
        };
        let f = num(0)? as i64;
        by_frame.insert(
            f,
            cols.iter().map(|&c| num(c)).collect::<Result<Vec<f64>>>()?,
        );
    }
    frames
        .iter()
        .map(|f| {
            by_frame
                .get(f)
                .cloned()
                .with_context(|| format!("{}: no row for frame {f}", path.display()))
        })
        .collect()
}

fn csv_reader(path: &Path) -> Result<csv::Reader<std::fs::File>> {
    csv::ReaderBuilder::new()
        .from_path(path)
        .with_context(|| format!("{}: cannot read", path.display()))
}

fn finite(v: f64) -> serde_json::Value {
    if v.is_finite() {
        json!(v)
    } else {
        json!(null)
    }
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
