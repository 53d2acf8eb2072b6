//! The leave-one-segment-out generalisation benchmark (`acinonyx synth benchmark`).
//!
//! For each segment K of a pose dataset (`priors/dataset_full_pose.csv`: 15 segments):
//!
//! 1. train the prior on the other segments, with `prior train`'s defaults (`--exclude-segment K`);
//! 2. take segment K's trajectory (the paper's coordinates converted to cheetah-24's) and synthesise
//!    it through each camera geometry ([`crate::geometry`]) with a real camera's intrinsics and the
//!    noise model;
//! 3. reconstruct each synthetic trial monocular with the prior and without, each with the default
//!    options and with `--max-iterations 300` (converged), and score it against the truth with
//!    `acinonyx evaluate`'s metrics, plus the uncertainty's coverage ([`crate::coverage`]);
//! 4. with `--multiview`, also one trial seen by one camera of every direction at once (the
//!    geometries' first distance and height), reconstructed without prior.
//!
//! Every run appends one JSON line to `OUT/results.jsonl` (a rerun with `--resume` skips the runs
//! found there); the table of means goes to `OUT/table.md` and stdout.

use crate::coverage::{coverage, mahalanobis_values, Coverage};
use crate::geometry::{look_at, place, Direction, Geometry};
use crate::noise::NoiseModel;
use crate::trial::{centroids, synthesise, trial_cameras, SynthCamera, SynthOptions};
use anyhow::{bail, Context, Result};
use clap::Parser;
use serde::{Deserialize, Serialize};
use serde_json::json;
use std::collections::{BTreeMap, BTreeSet};
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What the benchmark runs.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Pose dataset with a `segment` column (the paper's coordinates).
    pub data: PathBuf,
    /// Trial whose camera supplies the intrinsics.
    pub trial: PathBuf,
    /// That camera (default: the trial's `monocular_camera`, else its first).
    pub camera: Option<String>,
    /// Animal of the synthetic trials (cheetah-24 link parameters).
    pub animal: String,
    /// Output folder.
    pub out: PathBuf,
    /// Segments to hold out (default all).
    pub segments: Option<Vec<String>>,
    /// Camera geometries.
    pub geometries: Vec<Geometry>,
    /// Noise of the 2-D points.
    pub noise: NoiseModel,
    /// Seed of the noise (each trial draws its own stream from it).
    pub seed: u64,
    /// Iteration budget of the converged runs.
    pub converged_iterations: usize,
    /// Cut each segment to at most this many frames (its middle), to bound the runtime.
    pub max_frames: Option<usize>,
    /// Also a multi-view trial per segment.
    pub multiview: bool,
    /// Skip runs already in `results.jsonl`.
    pub resume: bool,
    /// Height of the ground plane of the dataset's world frame (m); default per segment its lowest
    /// marker ([`crate::trial::lowest_marker`]).
    pub ground: Option<f64>,
    /// `--mono-headings` of the monocular runs (`None`: the reconstruction's default).
    pub mono_headings: Option<bool>,
    /// The monocular configurations to run (`None`: all of [`configs`]).
    pub configs: Option<Vec<String>>,
    /// Extra `prior train` arguments for the held-out priors.
    pub prior_args: Vec<String>,
    /// The ground term of the monocular runs (`reconstruct --ground-sigma`; `None`: off).
    pub ground_sigma: Option<(f64, f64)>,
}

/// The default geometries: each direction at three (distance, height) pairs spanning 4–15 m and
/// 0.5–3 m.
pub fn default_geometries() -> Vec<Geometry> {
    let mut g = vec![];
    for direction in [Direction::Across, Direction::Oblique, Direction::Towards] {
        for (distance_m, height_m) in [(5.0, 0.5), (9.0, 1.5), (14.0, 3.0)] {
            g.push(Geometry {
                direction,
                distance_m,
                height_m,
            });
        }
    }
    g
}

/// One reconstruction's result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunResult {
    /// Held-out segment.
    pub segment: String,
    /// Geometry label (or `multiview`).
    pub geometry: String,
    /// Direction (or `multiview`).
    pub direction: String,
    /// `prior`, `prior-converged`, `no-prior`, `no-prior-converged`, `multiview`.
    pub config: String,
    /// Frames reconstructed.
    pub frames: usize,
    /// Solver iterations and why it stopped.
    pub iterations: usize,
    /// Stop reason.
    pub stop: String,
    /// Wall-clock seconds of the reconstruction.
    pub seconds: f64,
    /// Metrics (null when not computable).
    pub mpe_mm: Option<f64>,
    /// Root-relative MPJPE (mm).
    pub mpjpe_mm: Option<f64>,
    /// COM velocity error (m/s).
    pub cve_mps: Option<f64>,
    /// Uncertainty coverage.
    pub coverage: Coverage,
    /// An error instead of a result.
    pub error: Option<String>,
}

/// The reconstruction configurations of the monocular runs: (name, prior?, max iterations).
fn configs(converged: usize) -> Vec<(&'static str, bool, Option<usize>)> {
    vec![
        ("prior", true, None),
        ("prior-converged", true, Some(converged)),
        ("no-prior", false, None),
        ("no-prior-converged", false, Some(converged)),
    ]
}

#[derive(Parser)]
struct PriorCli {
    #[command(flatten)]
    args: acinonyx_prior::PriorTrainArgs,
}

/// Trains the prior without segment `k` with `prior train`'s defaults, changed by `extra` (more
/// `prior train` arguments), and writes it to `out`.
pub fn train_without(data: &Path, k: &str, out: &Path, extra: &[String]) -> Result<()> {
    let mut args: Vec<String> = [
        "prior",
        "--data",
        &data.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--exclude-segment",
        k,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    args.extend(extra.iter().cloned());
    let cli = PriorCli::try_parse_from(&args).context("--prior-args")?;
    let (prior, _) = acinonyx_prior::train_from_args(&cli.args)?;
    if let Some(p) = out.parent() {
        std::fs::create_dir_all(p).with_context(|| format!("{}: cannot create", p.display()))?;
    }
    prior.write(out)?;
    Ok(())
}

/// Segment `k` of a pose dataset (its longest piece) in cheetah-24 coordinates.
pub fn segment_states(
    data: &acinonyx_prior::Dataset,
    k: &str,
) -> Result<(Vec<i64>, Vec<Vec<f64>>)> {
    let seg = data
        .segments
        .iter()
        .filter(|s| s.name.split('#').next() == Some(k))
        .max_by_key(|s| s.frames.len())
        .with_context(|| format!("{}: no segment `{k}`", data.source))?;
    let states = seg
        .states
        .iter()
        .map(|x| acinonyx_model::builtin::cheetah24_from_paper_coords(x).to_vec())
        .collect();
    Ok((seg.frames.clone(), states))
}

fn run_one(
    trial: &Path,
    out: &Path,
    prior: Option<&Path>,
    max_iterations: Option<usize>,
    mono_headings: Option<bool>,
    ground: Option<(f64, f64)>,
) -> Result<(acinonyx::Reconstruction, f64)> {
    let opts = acinonyx::ReconstructOptions {
        prior: prior.map(Path::to_path_buf),
        max_iterations,
        mono_headings,
        ground,
        ..Default::default()
    };
    let t0 = Instant::now();
    let loaded = acinonyx::load_trial(trial, &opts)?;
    let rec = acinonyx::reconstruct(&loaded, &opts, &mut |_| {})?;
    let secs = t0.elapsed().as_secs_f64();
    rec.write(out, false)?;
    Ok((rec, secs))
}

/// Which run a result belongs to: segment, geometry label, direction, configuration.
struct RunKey<'a> {
    segment: &'a str,
    geometry: &'a str,
    direction: &'a str,
    config: &'a str,
}

fn score(
    key: RunKey,
    trial_dir: &Path,
    synth: &crate::trial::SynthTrial,
    out: &Path,
    result: Result<(acinonyx::Reconstruction, f64)>,
) -> RunResult {
    let RunKey {
        segment,
        geometry,
        direction,
        config,
    } = key;
    let mut r = RunResult {
        segment: segment.into(),
        geometry: geometry.into(),
        direction: direction.into(),
        config: config.into(),
        frames: synth.frames.len(),
        iterations: 0,
        stop: String::new(),
        seconds: f64::NAN,
        mpe_mm: None,
        mpjpe_mm: None,
        cve_mps: None,
        coverage: Coverage::default(),
        error: None,
    };
    let scored = (|| -> Result<()> {
        let (rec, secs) = result?;
        r.seconds = secs;
        r.iterations = rec.summary["iterations"].as_u64().unwrap_or(0) as usize;
        r.stop = rec.summary["stop_reason"]
            .as_str()
            .unwrap_or("")
            .to_string();
        let args = acinonyx_eval::EvaluateArgs {
            reference: trial_dir.join("reference/truth"),
            estimate: out.to_path_buf(),
            json: true,
            animal: None,
            fps: None,
            skeleton: None,
        };
        let rep = acinonyx_eval::cli::evaluate(&args)?;
        r.mpe_mm = rep.metrics.mpe_mm;
        r.mpjpe_mm = rep.metrics.mpjpe_mm;
        r.cve_mps = rep.metrics.cve_mps;
        r.coverage = coverage(mahalanobis_values(
            &synth.frames,
            &synth.truth,
            &rec.frames,
            &rec.positions,
            &rec.uncertainty,
        ));
        Ok(())
    })();
    if let Err(e) = scored {
        r.error = Some(format!("{e:#}"));
    }
    r
}

/// A geometry's camera with `intr`'s intrinsics, for a trajectory's centroids.
pub fn geometry_camera(
    name: &str,
    intr: &SynthCamera,
    g: &Geometry,
    centroids: &[[f64; 3]],
    ground: f64,
) -> Result<SynthCamera> {
    let (c, target) = place(g, centroids, ground)?;
    let (r, t) = look_at(c, target)?;
    Ok(SynthCamera {
        name: name.into(),
        r,
        t,
        ..intr.clone()
    })
}

/// Runs the benchmark (see the module documentation).
pub fn run_benchmark(o: &BenchOptions) -> Result<Vec<RunResult>> {
    if o.geometries.is_empty() {
        bail!("no camera geometries to run");
    }
    let data = acinonyx_prior::Dataset::load(&o.data)?;
    let mut all: Vec<String> = vec![];
    for s in &data.segments {
        let b = s.name.split('#').next().unwrap_or(&s.name).to_string();
        if !all.contains(&b) {
            all.push(b);
        }
    }
    let segments = match &o.segments {
        Some(s) => {
            for k in s {
                if !all.contains(k) {
                    bail!(
                        "--segments: {} has no segment `{k}` (its segments: {})",
                        o.data.display(),
                        all.join(", ")
                    );
                }
            }
            s.clone()
        }
        None => all.clone(),
    };
    let (cams, meta) = trial_cameras(&o.trial, None)?;
    let want = o
        .camera
        .clone()
        .or(meta.monocular_camera.clone())
        .unwrap_or_else(|| cams[0].name.clone());
    let intr = cams
        .iter()
        .find(|c| c.name == want)
        .with_context(|| format!("{}: no camera `{want}`", o.trial.display()))?
        .clone();
    std::fs::create_dir_all(&o.out)
        .with_context(|| format!("{}: cannot create", o.out.display()))?;
    let jsonl = o.out.join("results.jsonl");
    let mut results: Vec<RunResult> = vec![];
    if o.resume && jsonl.is_file() {
        for (i, line) in std::fs::read_to_string(&jsonl)?.lines().enumerate() {
            let r: RunResult = serde_json::from_str(line)
                .with_context(|| format!("{}: line {}", jsonl.display(), i + 1))?;
            results.push(r);
        }
    } else if jsonl.exists() {
        std::fs::remove_file(&jsonl)?;
    }
    let done: BTreeSet<(String, String, String)> = results
        .iter()
        .map(|r| (r.segment.clone(), r.geometry.clone(), r.config.clone()))
        .collect();
    let mut file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&jsonl)
        .with_context(|| format!("{}: cannot open", jsonl.display()))?;
    let mono_configs: Vec<(&'static str, bool, Option<usize>)> = configs(o.converged_iterations)
        .into_iter()
        .filter(|c| {
            o.configs
                .as_ref()
                .is_none_or(|w| w.iter().any(|n| n == c.0))
        })
        .collect();
    if mono_configs.is_empty() {
        bail!("no monocular configuration to run");
    }
    let skeleton = acinonyx_model::skeleton_named("cheetah-24", Some(&o.animal))?;
    let started = Instant::now();
    for k in &segments {
        // The noise streams follow the segment's place in the dataset, so a subset of segments
        // reproduces the full run's trials.
        let si = all.iter().position(|s| s == k).expect("checked above");
        let prior_path = o.out.join("priors").join(format!("without-{k}.json"));
        let needs_prior = o.geometries.iter().any(|g| {
            mono_configs
                .iter()
                .any(|c| c.1 && !done.contains(&(k.clone(), g.label(), c.0.to_string())))
        });
        if needs_prior && !(o.resume && prior_path.is_file()) {
            let t = Instant::now();
            train_without(&o.data, k, &prior_path, &o.prior_args)?;
            eprintln!(
                "segment {k}: prior trained on the others in {:.1} s",
                t.elapsed().as_secs_f64()
            );
        }
        let (mut frames, mut states) = segment_states(&data, k)?;
        if let Some(m) = o.max_frames.filter(|&m| m < frames.len()) {
            let a = (frames.len() - m) / 2;
            frames = frames[a..a + m].to_vec();
            states = states[a..a + m].to_vec();
        }
        let truth: Vec<Vec<[f64; 3]>> = states.iter().map(|q| skeleton.markers(q)).collect();
        let cent = centroids(&truth);
        let ground = o
            .ground
            .unwrap_or_else(|| crate::trial::lowest_marker(&truth));
        let mut jobs: Vec<(String, String, Vec<SynthCamera>, bool)> = vec![];
        for g in &o.geometries {
            jobs.push((
                g.label(),
                g.direction.name().to_string(),
                vec![geometry_camera("cam1", &intr, g, &cent, ground)?],
                false,
            ));
        }
        if o.multiview {
            let g0 = o.geometries[0];
            let cams = [Direction::Across, Direction::Oblique, Direction::Towards]
                .iter()
                .enumerate()
                .map(|(i, &direction)| {
                    geometry_camera(
                        &format!("cam{}", i + 1),
                        &intr,
                        &Geometry { direction, ..g0 },
                        &cent,
                        ground,
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            jobs.push(("multiview".into(), "multiview".into(), cams, true));
        }
        for (gi, (label, direction, cams, multi)) in jobs.iter().enumerate() {
            let confs: Vec<(&str, bool, Option<usize>)> = if *multi {
                vec![("multiview", false, None)]
            } else {
                mono_configs.clone()
            };
            if confs
                .iter()
                .all(|c| done.contains(&(k.clone(), label.clone(), c.0.to_string())))
            {
                continue;
            }
            let trial_dir = o.out.join("trials").join(format!("seg{k}")).join(label);
            let sopts = SynthOptions {
                noise: o.noise.clone(),
                seed: crate::noise::stream_rng(o.seed, &[si as u64, gi as u64]).next_u64_value(),
                fps: meta.fps.unwrap_or(120.0),
                skeleton_name: "cheetah-24".into(),
                animal: Some(o.animal.clone()),
                trial_name: format!("segment {k}, {label}"),
                ground,
                min_in_view: 0.75,
                crop: true,
                description: json!({"segment": k, "geometry": label, "data": o.data.display().to_string(),
                    "intrinsics": format!("{} {}", o.trial.display(), intr.name), "noise": o.noise.source}),
            };
            let synth = match synthesise(&skeleton, &frames, &states, cams, &sopts) {
                Ok(s) => s,
                Err(e) => {
                    for c in &confs {
                        let r = RunResult {
                            segment: k.clone(),
                            geometry: label.clone(),
                            direction: direction.clone(),
                            config: c.0.into(),
                            frames: 0,
                            iterations: 0,
                            stop: String::new(),
                            seconds: f64::NAN,
                            mpe_mm: None,
                            mpjpe_mm: None,
                            cve_mps: None,
                            coverage: Coverage::default(),
                            error: Some(format!("synthesis: {e:#}")),
                        };
                        writeln!(file, "{}", serde_json::to_string(&r)?)?;
                        results.push(r);
                    }
                    continue;
                }
            };
            synth.write(&trial_dir)?;
            for (name, with_prior, iters) in confs {
                if done.contains(&(k.clone(), label.clone(), name.to_string())) {
                    continue;
                }
                let out = o
                    .out
                    .join("runs")
                    .join(format!("seg{k}"))
                    .join(label)
                    .join(name);
                let res = run_one(
                    &trial_dir,
                    &out,
                    with_prior.then_some(prior_path.as_path()),
                    iters,
                    o.mono_headings,
                    if *multi { None } else { o.ground_sigma },
                );
                let key = RunKey {
                    segment: k,
                    geometry: label,
                    direction,
                    config: name,
                };
                let r = score(key, &trial_dir, &synth, &out, res);
                eprintln!(
                    "[{:>5.0} s] segment {k} {label} {name}: {} frames, {} it ({}), MPE {} MPJPE {} CVE {} coverage {:.3}{}",
                    started.elapsed().as_secs_f64(),
                    r.frames,
                    r.iterations,
                    r.stop,
                    r.mpe_mm.map_or("n/a".into(), |v| format!("{v:.0}")),
                    r.mpjpe_mm.map_or("n/a".into(), |v| format!("{v:.0}")),
                    r.cve_mps.map_or("n/a".into(), |v| format!("{v:.2}")),
                    r.coverage.fraction,
                    r.error.as_ref().map_or(String::new(), |e| format!(" ERROR {e}"))
                );
                writeln!(file, "{}", serde_json::to_string(&r)?)?;
                results.push(r);
            }
        }
    }
    let table = markdown(&results);
    std::fs::write(o.out.join("table.md"), &table)?;
    print!("{table}");
    Ok(results)
}

trait NextU64 {
    fn next_u64_value(self) -> u64;
}

impl NextU64 for rand::rngs::StdRng {
    fn next_u64_value(mut self) -> u64 {
        rand::RngCore::next_u64(&mut self)
    }
}

fn mean(v: impl Iterator<Item = Option<f64>>) -> (Option<f64>, usize) {
    let v: Vec<f64> = v.flatten().filter(|x| x.is_finite()).collect();
    let n = v.len();
    ((n > 0).then(|| v.iter().sum::<f64>() / n as f64), n)
}

/// The table of means: one row per geometry, direction and overall; per configuration MPE / MPJPE /
/// CVE, the runs stopped by the budget, and the pooled coverage.
pub fn markdown(results: &[RunResult]) -> String {
    let configs: Vec<String> = {
        let mut c: Vec<String> = vec![];
        for r in results {
            if !c.contains(&r.config) {
                c.push(r.config.clone());
            }
        }
        c
    };
    let mut groups: BTreeMap<(u8, String), Vec<&RunResult>> = BTreeMap::new();
    for r in results {
        groups.entry((0, r.geometry.clone())).or_default().push(r);
        if r.direction != r.geometry {
            groups.entry((1, r.direction.clone())).or_default().push(r);
        }
        if r.config != "multiview" {
            groups
                .entry((2, "overall (monocular)".into()))
                .or_default()
                .push(r);
        }
    }
    let f = |v: Option<f64>, d: usize| v.map_or("–".to_string(), |v| format!("{v:.d$}"));
    let mut s = String::new();
    s.push_str("| geometry | configuration | runs | MPE mm | MPJPE mm | CVE m/s | budget stops | coverage (95 %) | failed |\n|---|---|---|---|---|---|---|---|---|\n");
    for ((_, name), rs) in &groups {
        for c in &configs {
            let rc: Vec<&&RunResult> = rs.iter().filter(|r| &r.config == c).collect();
            if rc.is_empty() {
                continue;
            }
            let ok: Vec<&&RunResult> = rc.iter().filter(|r| r.error.is_none()).copied().collect();
            let (mpe, n) = mean(ok.iter().map(|r| r.mpe_mm));
            let (mpjpe, _) = mean(ok.iter().map(|r| r.mpjpe_mm));
            let (cve, _) = mean(ok.iter().map(|r| r.cve_mps));
            let stops = ok.iter().filter(|r| r.stop == "max_iterations").count();
            let (inside, total) = ok.iter().fold((0, 0), |(a, b), r| {
                (a + r.coverage.inside, b + r.coverage.n)
            });
            let cov = (total > 0).then(|| inside as f64 / total as f64);
            s.push_str(&format!(
                "| {name} | {c} | {n} | {} | {} | {} | {stops}/{} | {} | {} |\n",
                f(mpe, 0),
                f(mpjpe, 0),
                f(cve, 2),
                ok.len(),
                f(cov, 3),
                rc.len() - ok.len()
            ));
        }
    }
    // Converged against default.
    let mut pairs = vec![];
    for (a, b) in [
        ("prior", "prior-converged"),
        ("no-prior", "no-prior-converged"),
    ] {
        let by: BTreeMap<(String, String), &RunResult> = results
            .iter()
            .filter(|r| r.config == b && r.error.is_none())
            .map(|r| ((r.segment.clone(), r.geometry.clone()), r))
            .collect();
        let mut d = vec![];
        for r in results
            .iter()
            .filter(|r| r.config == a && r.error.is_none())
        {
            if let Some(c) = by.get(&(r.segment.clone(), r.geometry.clone())) {
                if let (Some(x), Some(y)) = (r.mpe_mm, c.mpe_mm) {
                    d.push((y - x) / x);
                }
            }
        }
        if !d.is_empty() {
            let within = d.iter().filter(|v| v.abs() <= 0.05).count();
            d.sort_by(f64::total_cmp);
            pairs.push(format!(
                "{b} vs {a}: MPE within 5 % on {within}/{} trials; median change {:+.1} %, range {:+.1} % … {:+.1} %",
                d.len(),
                100.0 * d[d.len() / 2],
                100.0 * d[0],
                100.0 * d[d.len() - 1]
            ));
        }
    }
    if !pairs.is_empty() {
        s.push('\n');
        for p in pairs {
            s.push_str(&format!("- {p}\n"));
        }
    }
    s
}
