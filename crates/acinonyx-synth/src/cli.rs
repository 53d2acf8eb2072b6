//! The `acinonyx synth` command: synthesise a trial (`acinonyx synth --states … --trial … --out …`),
//! fit the noise model (`synth fit-noise`) and run the leave-one-segment-out study (`synth benchmark`).

use crate::bench::{default_geometries, run_benchmark, BenchOptions};
use crate::fit::{fit_trials, markdown_table};
use crate::geometry::{Direction, Geometry};
use crate::noise::NoiseModel;
use crate::trial::{
    centroids, look_point, read_states, skeleton_reference, synthesise, trial_cameras, SynthOptions,
};
use anyhow::{bail, Context, Result};
use serde_json::json;
use std::path::PathBuf;

/// Synthetic trials with known truth: a state trajectory seen through a trial's cameras (or a
/// synthetic camera placed relative to the trajectory), the 2-D points drawn from a noise model fitted
/// to real detections.
///
/// Example: `acinonyx synth --states run/states.csv --trial ../shared/data/testset/2019_03_07_phantom_run
/// --geometry oblique --distance 6 --height 0.5 --out synth/oblique`, then `acinonyx reconstruct
/// synth/oblique --out rec` and `acinonyx evaluate --reference synth/oblique/reference/truth --estimate rec`.
#[derive(clap::Args, Debug, Clone)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SynthCommand {
    /// fit-noise or benchmark (without one: synthesise a trial).
    #[command(subcommand)]
    pub command: Option<SynthSubcommand>,
    /// Synthesise a trial.
    #[command(flatten)]
    pub args: SynthArgs,
}

/// The subcommands of `synth`.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum SynthSubcommand {
    /// Fit the noise model to trials' 2-D points against their ground truth's reprojections.
    FitNoise(FitNoiseArgs),
    /// Leave-one-segment-out generalisation study over a pose dataset's segments.
    Benchmark(Box<BenchArgs>),
}

/// Arguments of `acinonyx synth`.
#[derive(clap::Args, Debug, Clone)]
pub struct SynthArgs {
    /// State trajectory: `frame` + one column per coordinate of the skeleton (e.g. a reconstruction's
    /// states.csv), consecutive frames.
    #[arg(long, required = true, value_name = "STATES.csv")]
    pub states: Option<PathBuf>,
    /// Trial whose cameras (scene, names, image size) the synthetic trial uses.
    #[arg(long, required = true, value_name = "TRIAL")]
    pub trial: Option<PathBuf>,
    /// Cameras of --trial to use (default all); with --geometry, the first gives the intrinsics
    /// (default the trial's `monocular_camera`).
    #[arg(long, value_delimiter = ',')]
    pub cameras: Option<Vec<String>>,
    /// Instead of the trial's camera poses, synthetic cameras with its intrinsics placed relative to
    /// the trajectory: `across`, `oblique`, `towards` (with --distance, --height), or
    /// `DIRECTION:DISTANCE:HEIGHT`; repeat for several cameras.
    #[arg(long, value_name = "GEOMETRY")]
    pub geometry: Vec<String>,
    /// With --geometry DIRECTION: horizontal distance (m) to the nearest point of the placement rule.
    #[arg(long, default_value_t = 8.0)]
    pub distance: f64,
    /// With --geometry DIRECTION: camera height above the ground plane (m).
    #[arg(long, default_value_t = 1.5)]
    pub height: f64,
    /// Noise model file (`synth fit-noise`); default the built-in model fitted to the dev trials.
    #[arg(long, value_name = "NOISE.json")]
    pub noise: Option<PathBuf>,
    /// No noise: the points are the exact reprojections, none missing.
    #[arg(long, conflicts_with = "noise")]
    pub no_noise: bool,
    /// Random seed of the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Skeleton of the states (built-in name or file); default --trial's metadata, else acinoset.
    #[arg(long)]
    pub skeleton: Option<String>,
    /// Animal (cheetah-24 link parameters); default --trial's metadata.
    #[arg(long)]
    pub animal: Option<String>,
    /// Frame rate (Hz); default --trial's metadata.
    #[arg(long)]
    pub fps: Option<f64>,
    /// Height of the ground plane in the states' world frame (m) [default: the lowest marker of the
    /// trajectory]. With the trial's cameras the trajectory is moved vertically onto the trial's ground
    /// (its metadata's `ground_plane_height`, else 0) unless --keep-position.
    #[arg(long)]
    pub ground: Option<f64>,
    /// With the trial's cameras: keep the trajectory where it is (default: moved horizontally so its
    /// mean centroid is where the cameras' optical axes meet, and vertically onto the trial's ground).
    #[arg(long)]
    pub keep_position: bool,
    /// Keep every frame (default: cut to the longest run of frames some camera sees ¾ of the markers in).
    #[arg(long)]
    pub no_crop: bool,
    /// Output trial folder.
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
}

/// Arguments of `acinonyx synth fit-noise`.
#[derive(clap::Args, Debug, Clone)]
pub struct FitNoiseArgs {
    /// Trial folders (2-D points, scene, and the reference below).
    #[arg(required = true)]
    pub trials: Vec<PathBuf>,
    /// Ground truth, relative to each trial folder.
    #[arg(long, default_value = "reference/gt_multiview.json")]
    pub reference: PathBuf,
    /// Output noise file (JSON).
    #[arg(long)]
    pub out: PathBuf,
}

/// Arguments of `acinonyx synth benchmark`.
#[derive(clap::Args, Debug, Clone)]
pub struct BenchArgs {
    /// Pose dataset with a `segment` column (e.g. priors/dataset_full_pose.csv).
    #[arg(long)]
    pub data: PathBuf,
    /// Trial whose camera supplies the intrinsics.
    #[arg(long)]
    pub trial: PathBuf,
    /// That camera (default: the trial's monocular_camera).
    #[arg(long)]
    pub camera: Option<String>,
    /// Animal of the synthetic trials.
    #[arg(long, default_value = "acinoset")]
    pub animal: String,
    /// Segments to hold out, comma-separated (default all).
    #[arg(long, value_delimiter = ',')]
    pub segments: Option<Vec<String>>,
    /// Geometries `DIRECTION:DISTANCE:HEIGHT` (default each direction at 5:0.5, 9:1.5, 14:3).
    #[arg(long, value_delimiter = ',')]
    pub geometries: Option<Vec<Geometry>>,
    /// Noise model file; default the built-in one.
    #[arg(long)]
    pub noise: Option<PathBuf>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Iteration budget of the converged runs.
    #[arg(long, default_value_t = 300)]
    pub converged_iterations: usize,
    /// At most this many frames per segment (its middle).
    #[arg(long)]
    pub max_frames: Option<usize>,
    /// Also one multi-view trial per segment (one camera per direction at the first geometry's
    /// distance and height), reconstructed without prior.
    #[arg(long)]
    pub multiview: bool,
    /// Skip the runs already in OUT/results.jsonl.
    #[arg(long)]
    pub resume: bool,
    /// Height of the dataset's ground plane (m) [default: per segment, its lowest marker].
    #[arg(long)]
    pub ground: Option<f64>,
    /// `reconstruct --mono-headings` of the monocular runs: `auto` (the default: on without the prior,
    /// off with it), `on` or `off`.
    #[arg(long, default_value = "auto", value_parser = ["auto", "on", "off"])]
    pub mono_headings: String,
    /// Configurations of the monocular runs to make, comma-separated (default all four: `prior`,
    /// `prior-converged`, `no-prior`, `no-prior-converged`).
    #[arg(long, value_delimiter = ',', value_parser = ["prior", "prior-converged", "no-prior", "no-prior-converged"])]
    pub configs: Option<Vec<String>>,
    /// Extra `prior train` options for the held-out priors, as one string (e.g. `--motion-frame
    /// heading`); the priors are cached in OUT/priors, so use a fresh OUT when changing them.
    #[arg(long, allow_hyphen_values = true)]
    pub prior_args: Option<String>,
    /// `reconstruct --ground-sigma` of the monocular runs: `off`, `BELOW` or `BELOW,ABOVE` (default:
    /// reconstruct's).
    #[arg(long, value_name = "BELOW[,ABOVE]|off")]
    pub ground_sigma: Option<acinonyx::GroundSigma>,
    /// Output folder (trials, runs, priors, results.jsonl, table.md).
    #[arg(long)]
    pub out: PathBuf,
}

fn noise_model(path: Option<&PathBuf>) -> Result<NoiseModel> {
    match path {
        Some(p) => NoiseModel::read(p),
        None => Ok(NoiseModel::builtin()),
    }
}

/// Runs `acinonyx synth` (or its subcommand).
pub fn run(c: &SynthCommand) -> Result<()> {
    match &c.command {
        Some(SynthSubcommand::FitNoise(a)) => {
            let m = fit_trials(&a.trials, &a.reference)?;
            if let Some(p) = a.out.parent().filter(|p| !p.as_os_str().is_empty()) {
                std::fs::create_dir_all(p)
                    .with_context(|| format!("{}: cannot create", p.display()))?;
            }
            std::fs::write(&a.out, m.to_json())
                .with_context(|| format!("{}: cannot write", a.out.display()))?;
            print!("{}", markdown_table(&m));
            eprintln!("noise model → {}", a.out.display());
            Ok(())
        }
        Some(SynthSubcommand::Benchmark(a)) => {
            let o = BenchOptions {
                data: a.data.clone(),
                trial: a.trial.clone(),
                camera: a.camera.clone(),
                animal: a.animal.clone(),
                out: a.out.clone(),
                segments: a.segments.clone(),
                geometries: a.geometries.clone().unwrap_or_else(default_geometries),
                noise: noise_model(a.noise.as_ref())?,
                seed: a.seed,
                converged_iterations: a.converged_iterations,
                max_frames: a.max_frames,
                multiview: a.multiview,
                resume: a.resume,
                ground: a.ground,
                mono_headings: match a.mono_headings.as_str() {
                    "on" => Some(true),
                    "off" => Some(false),
                    _ => None,
                },
                configs: a.configs.clone(),
                prior_args: a
                    .prior_args
                    .as_deref()
                    .map(|s| s.split_whitespace().map(String::from).collect())
                    .unwrap_or_default(),
                ground_sigma: a.ground_sigma.unwrap_or_default().0,
            };
            run_benchmark(&o).map(|_| ())
        }
        None => synth(&c.args),
    }
}

fn synth(a: &SynthArgs) -> Result<()> {
    let (Some(states), Some(trial), Some(out)) = (&a.states, &a.trial, &a.out) else {
        bail!("synth needs --states, --trial and --out");
    };
    let noise = if a.no_noise {
        NoiseModel::zero()
    } else {
        noise_model(a.noise.as_ref())?
    };
    let geometries: Vec<Geometry> = a
        .geometry
        .iter()
        .map(|g| {
            if g.contains(':') {
                g.parse()
            } else {
                let direction = match g.as_str() {
                    "across" => Direction::Across,
                    "oblique" => Direction::Oblique,
                    "towards" => Direction::Towards,
                    _ => bail!("--geometry {g:?}: expected across, oblique, towards or DIRECTION:DISTANCE:HEIGHT"),
                };
                let g = Geometry {
                    direction,
                    distance_m: a.distance,
                    height_m: a.height,
                };
                g.validate()?;
                Ok(g)
            }
        })
        .collect::<Result<_>>()?;
    let (all_cams, meta) = trial_cameras(trial, None)?;
    let skel_name = a
        .skeleton
        .clone()
        .or(meta.skeleton.clone())
        .unwrap_or_else(|| "acinoset".into());
    let animal = a.animal.clone().or(meta.animal.clone());
    let skeleton = acinonyx_model::skeleton_named(&skel_name, animal.as_deref())?;
    let (frames, mut q) = read_states(states, &skeleton)?;
    let fps = a
        .fps
        .or(meta.fps)
        .with_context(|| format!("{}: no fps in metadata.json; pass --fps", trial.display()))?;
    let first_truth: Vec<Vec<[f64; 3]>> = q.iter().map(|x| skeleton.markers(x)).collect();
    let states_ground = a
        .ground
        .unwrap_or_else(|| crate::trial::lowest_marker(&first_truth));
    let trial_ground = meta.ground_plane_height.unwrap_or(0.0);
    let mut ground = states_ground;
    let pick = |name: &str| {
        all_cams
            .iter()
            .find(|c| c.name == name)
            .cloned()
            .with_context(|| {
                format!(
                    "--cameras: {} has no camera `{name}` (its cameras: {})",
                    trial.display(),
                    all_cams
                        .iter()
                        .map(|c| c.name.as_str())
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            })
    };
    let mut shift = [0.0; 3];
    let cams = if geometries.is_empty() {
        let cams = match &a.cameras {
            Some(n) => n.iter().map(|n| pick(n)).collect::<Result<Vec<_>>>()?,
            None => all_cams.clone(),
        };
        if !a.keep_position {
            let truth: Vec<Vec<[f64; 3]>> = q.iter().map(|x| skeleton.markers(x)).collect();
            let c = centroids(&truth);
            let n = c.len() as f64;
            let mean = [0, 1, 2].map(|k| c.iter().map(|p| p[k]).sum::<f64>() / n);
            let target = look_point(&cams, mean[2]).context(
                "the cameras' optical axes do not meet in front of them: pass --keep-position",
            )?;
            shift = [
                target[0] - mean[0],
                target[1] - mean[1],
                trial_ground - states_ground,
            ];
            let root = skeleton.root_position();
            for x in &mut q {
                for (axis, r) in root.iter().enumerate() {
                    x[r.index] += r.sign * shift[axis];
                }
            }
            ground = trial_ground;
        }
        cams
    } else {
        let intr = match a.cameras.as_ref().and_then(|c| c.first()) {
            Some(n) => pick(n)?,
            None => match &meta.monocular_camera {
                Some(n) => pick(n)?,
                None => all_cams[0].clone(),
            },
        };
        let truth: Vec<Vec<[f64; 3]>> = q.iter().map(|x| skeleton.markers(x)).collect();
        let c = centroids(&truth);
        geometries
            .iter()
            .enumerate()
            .map(|(i, g)| {
                crate::bench::geometry_camera(&format!("cam{}", i + 1), &intr, g, &c, ground)
            })
            .collect::<Result<Vec<_>>>()?
    };
    let opts = SynthOptions {
        noise: noise.clone(),
        seed: a.seed,
        fps,
        skeleton_name: skeleton_reference(&skel_name)?,
        animal: animal.clone(),
        trial_name: format!("synthetic: {}", states.display()),
        ground,
        min_in_view: 0.75,
        crop: !a.no_crop,
        description: json!({
            "states": states.display().to_string(),
            "cameras_from": trial.display().to_string(),
            "geometry": geometries.iter().map(|g| g.label()).collect::<Vec<_>>(),
            "shift_m": shift,
            "noise": noise.source,
            "seed": a.seed,
        }),
    };
    let s = synthesise(&skeleton, &frames, &q, &cams, &opts)?;
    s.write(out)?;
    eprintln!(
        "{}: frames {}..={} ({}), {} cameras, {} marker-views in view, {} missing → {}",
        states.display(),
        s.frames[0],
        s.frames[s.frames.len() - 1],
        s.frames.len(),
        cams.len(),
        s.n_in_view,
        s.n_missing,
        out.display()
    );
    Ok(())
}
