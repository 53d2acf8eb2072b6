//! The monocular paper's Fig. 2 ablation on the testset dev trials: monocular FTE on each trial's
//! paper camera with no prior, the GMM pose prior, the linear motion prior, and both; scored against
//! the multi-view reference (MPE, MPJPE, CVE as the paper codes them) next to the paper's own numbers.
//!
//! ```text
//! cargo run --release -p acinonyx-cli -- prior train --data ../shared/data/priors/dataset_full_pose.csv --out /tmp/prior.json
//! cargo run --release -p acinonyx-cli --example ablation -- --prior /tmp/prior.json --out /tmp/ablation
//! ```
//!
//! Prints a markdown table and writes `ablation.md` and `ablation.svg` (bar chart of the means) into
//! `--out`. The reference is used for scoring only; the reconstruction sees the 2-D points of one camera.

use acinonyx_eval::{metrics, read_trajectory, ReadOptions, Trajectory};
use acinonyx_fte::priors::{add_priors, PriorTerms};
use acinonyx_fte::{Input, Options};
use acinonyx_plot::FONT;
use acinonyx_prior::Prior;
use anyhow::{Context, Result};
use clap::Parser;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

/// Ablation of the data-driven priors on the testset dev trials.
#[derive(Parser, Debug)]
struct Args {
    /// Prior file (`acinonyx prior train`).
    #[arg(long)]
    prior: PathBuf,
    /// The testset folder (one sub-folder per trial, plus paper_metrics_dev_trials.csv).
    #[arg(long, default_value = concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/testset"))]
    testset: PathBuf,
    /// Output folder for ablation.md and ablation.svg.
    #[arg(long)]
    out: PathBuf,
    /// Weight of the pose prior (the paper's: 1).
    #[arg(long, default_value_t = 1.0)]
    pose_weight: f64,
    /// Weight of the motion prior (the paper's: 1).
    #[arg(long, default_value_t = 1.0)]
    motion_weight: f64,
    /// Maximum solver iterations (default as `reconstruct` with one camera:
    /// acinonyx_fte::default_max_iterations).
    #[arg(long)]
    max_iterations: Option<usize>,
    /// Start the limbs at the zero pose also with the pose prior (default: in the prior's mode, as
    /// `reconstruct` does; see priors::seed_pose).
    #[arg(long)]
    zero_pose_start: bool,
    /// Solver relative function tolerance (default: acinonyx_fte::Options' default).
    #[arg(long)]
    function_tolerance: Option<f64>,
    /// Pose prior as the max-mixture surrogate (PosePriorBlock) instead of the exact mixture NLL
    /// (ExactPosePriorBlock, the default).
    #[arg(long)]
    max_mixture: bool,
    /// σ (m/s) of the monocular no-side-slip term; 0 turns it off.
    #[arg(long, default_value_t = acinonyx_fte::DEFAULT_SIDE_SLIP_SIGMA)]
    side_slip: f64,
    /// Only these configurations (none, pose, motion, both).
    #[arg(long, value_delimiter = ',', default_value = "none,pose,motion,both")]
    configs: Vec<String>,
}

/// One trial, loaded for monocular reconstruction.
struct Trial {
    name: String,
    paper_name: String,
    input: Input,
    reference: Trajectory,
}

/// Loads a trial as `acinonyx reconstruct --cameras <monocular camera>` does.
fn load(dir: &Path) -> Result<Trial> {
    let meta = acinonyx_io::read_metadata(dir.join("metadata.json"))?;
    let cam = meta
        .monocular_camera
        .clone()
        .with_context(|| format!("{}: metadata.json has no monocular_camera", dir.display()))?;
    let opts = acinonyx_io::TrialOptions {
        cameras: Some(vec![cam]),
        ..Default::default()
    };
    let trial = acinonyx_io::load_trial(dir, &opts)?;
    let (start, end) = trial
        .metadata
        .frame_range()
        .unwrap_or_else(|| trial.frame_range());
    let trial = trial.cut(start, end)?;
    let animal = trial.metadata.animal.clone();
    let skel = trial
        .metadata
        .skeleton
        .clone()
        .unwrap_or_else(|| "cheetah-24".into());
    let skeleton = Arc::new(
        acinonyx_model::builtin(&skel, animal.as_deref())
            .with_context(|| format!("unknown skeleton {skel}"))?,
    );
    let fps = trial
        .metadata
        .fps
        .with_context(|| format!("{}: no fps in metadata.json", dir.display()))?;
    let input = Input::from_trial(&trial, skeleton, start, end, fps)?;
    let reference = read_trajectory(
        &dir.join("reference/gt_multiview.json"),
        &ReadOptions::default(),
    )?;
    let name = dir
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    Ok(Trial {
        name,
        paper_name: trial.metadata.trial.clone().unwrap_or_default(),
        input,
        reference,
    })
}

/// Metrics of one run.
#[derive(Clone, Copy, Default)]
struct Row {
    mpe: f64,
    mpjpe: f64,
    cve: f64,
    seconds: f64,
}

/// Monocular reconstruction with the chosen prior terms; returns the trajectory and the wall time of
/// initialisation + build + solve.
fn run(t: &Trial, prior: &Prior, terms: &PriorTerms, a: &Args) -> Result<(Trajectory, f64)> {
    let mut opts = Options::default();
    let seeded = terms.pose && !a.zero_pose_start;
    opts.solver.max_iterations = a
        .max_iterations
        .unwrap_or_else(|| acinonyx_fte::default_max_iterations(1, seeded));
    opts.monocular_side_slip = (a.side_slip > 0.0).then_some(a.side_slip);
    if let Some(tol) = a.function_tolerance {
        opts.solver.function_tolerance = tol;
    }
    let t0 = Instant::now();
    let mut q0 = acinonyx_fte::initialise(&t.input, &opts)?.0;
    if seeded {
        acinonyx_fte::priors::seed_pose(&mut q0, &t.input.skeleton, prior)?;
    }
    let mut fp = acinonyx_fte::build(&t.input, &opts, &q0)?;
    add_priors(&mut fp, &t.input.skeleton, prior, terms)?;
    let summary = fp.problem.solve(&opts.solver);
    let q: Vec<Vec<f64>> = fp
        .blocks
        .iter()
        .map(|&b| fp.problem.block(b).to_vec())
        .collect();
    let seconds = t0.elapsed().as_secs_f64();
    eprintln!(
        "{} pose={} motion={}: {} iterations ({:?}), solve {:.3} s, total {:.3} s, cost {:.4e}",
        t.name,
        terms.pose,
        terms.motion,
        summary.iterations,
        summary.termination,
        summary.seconds,
        seconds,
        summary.final_cost
    );
    let sk = &t.input.skeleton;
    let positions = q.iter().map(|qf| sk.markers(qf)).collect();
    let com = q
        .iter()
        .map(|qf| sk.centre_of_mass(qf).unwrap_or([f64::NAN; 3]))
        .collect();
    let names = sk.marker_names().iter().map(|s| s.to_string()).collect();
    let traj = Trajectory::new(t.input.frames.clone(), names, positions)
        .with_com(com)
        .with_fps(t.input.fps)
        .with_source(&t.name);
    Ok((traj, seconds))
}

impl From<&acinonyx_eval::PaperMetrics> for Row {
    fn from(p: &acinonyx_eval::PaperMetrics) -> Self {
        Row {
            mpe: p.mpe_mm,
            mpjpe: p.mpjpe_mm,
            cve: p.cve_mps,
            seconds: p.time_s,
        }
    }
}

fn mean(rows: &[Row]) -> Row {
    let n = rows.len() as f64;
    Row {
        mpe: rows.iter().map(|r| r.mpe).sum::<f64>() / n,
        mpjpe: rows.iter().map(|r| r.mpjpe).sum::<f64>() / n,
        cve: rows.iter().map(|r| r.cve).sum::<f64>() / n,
        seconds: rows.iter().map(|r| r.seconds).sum::<f64>() / n,
    }
}

const COLOURS: [RGBColor; 4] = [
    RGBColor(120, 120, 200),
    RGBColor(200, 120, 60),
    RGBColor(60, 160, 90),
    RGBColor(200, 50, 50),
];

/// A metric of the chart: title and accessor.
type Metric = (&'static str, fn(&Row) -> f64);

/// Bar chart of the mean metrics per configuration (and the paper's two monocular methods).
fn chart(path: &Path, bars: &[(String, Row)]) -> Result<()> {
    let root = SVGBackend::new(path, (1200, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 3));
    let metric: [Metric; 3] = [
        ("mean MPE (mm)", |r| r.mpe),
        ("mean MPJPE (mm)", |r| r.mpjpe),
        ("mean CVE (m/s)", |r| r.cve),
    ];
    for (area, (title, f)) in panels.iter().zip(metric) {
        let top = bars.iter().map(|b| f(&b.1)).fold(0.0, f64::max) * 1.15;
        let mut c = ChartBuilder::on(area)
            .caption(title, (FONT, 18))
            .margin(10)
            .x_label_area_size(70)
            .y_label_area_size(50)
            .build_cartesian_2d((0..bars.len()).into_segmented(), 0.0..top.max(1e-9))?;
        c.configure_mesh()
            .disable_x_mesh()
            .x_labels(bars.len())
            .x_label_formatter(&|v| match v {
                SegmentValue::CenterOf(i) => bars.get(*i).map_or(String::new(), |b| b.0.clone()),
                _ => String::new(),
            })
            .x_label_style((FONT, 12).into_font().transform(FontTransform::Rotate90))
            .draw()?;
        c.draw_series(bars.iter().enumerate().map(|(i, (name, r))| {
            let colour = if name.starts_with("paper") {
                RGBColor(150, 150, 150)
            } else {
                COLOURS[i % COLOURS.len()]
            };
            Rectangle::new(
                [
                    (SegmentValue::Exact(i), 0.0),
                    (SegmentValue::Exact(i + 1), f(r)),
                ],
                colour.filled(),
            )
        }))?;
    }
    root.present()?;
    Ok(())
}

fn main() -> Result<()> {
    let a = Args::parse();
    let prior = Prior::read(&a.prior)?;
    let paper = acinonyx_eval::read_paper_metrics(&a.testset.join("paper_metrics_dev_trials.csv"))?;
    let dirs = acinonyx_eval::testset_trials(&a.testset)?;
    let trials = dirs
        .iter()
        .map(|d| load(d).with_context(|| format!("loading {}", d.display())))
        .collect::<Result<Vec<_>>>()?;
    let all = [
        ("none", false, false),
        ("pose", true, false),
        ("motion", false, true),
        ("both", true, true),
    ];
    let configs: Vec<_> = all
        .iter()
        .filter(|c| a.configs.iter().any(|n| n == c.0))
        .collect();
    let mut md = String::new();
    writeln!(
        md,
        "prior: {} (K = {}, window {}); weights pose {}, motion {}; pose form {}; side slip σ {}; with the pose \
         prior the limbs start {}; iterations {}\n",
        a.prior.display(),
        prior.pose.n_components(),
        prior.motion.window(),
        a.pose_weight,
        a.motion_weight,
        if !a.max_mixture {
            "exact NLL"
        } else {
            "max-mixture"
        },
        if a.side_slip > 0.0 {
            format!("{} m/s", a.side_slip)
        } else {
            "off".into()
        },
        if a.zero_pose_start {
            "at the zero pose"
        } else {
            "in its mode"
        },
        match a.max_iterations {
            Some(n) => n.to_string(),
            None if a.zero_pose_start => acinonyx_fte::default_max_iterations(1, false).to_string(),
            None => format!(
                "{} ({} with the pose prior)",
                acinonyx_fte::default_max_iterations(1, false),
                acinonyx_fte::default_max_iterations(1, true)
            ),
        }
    )?;
    writeln!(md, "| trial | prior | MPE (mm) | MPJPE (mm) | CVE (m/s) | time (s) | paper MPE | paper MPJPE | paper CVE | paper time (s) |")?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|")?;
    let mut per_config: Vec<Vec<Row>> = vec![vec![]; configs.len()];
    let mut paper_rows: [Vec<Row>; 2] = [vec![], vec![]];
    for t in &trials {
        let p = |m: &str| {
            paper
                .iter()
                .find(|r| r.trial == t.paper_name && r.method == m)
                .map(Row::from)
        };
        let (pd, pdd) = (p("mono_default"), p("mono_data_driven"));
        paper_rows[0].extend(pd);
        paper_rows[1].extend(pdd);
        for (ci, &&(name, pose, motion)) in configs.iter().enumerate() {
            let terms = PriorTerms {
                pose,
                motion,
                pose_weight: a.pose_weight,
                motion_weight: a.motion_weight,
                exact_pose: !a.max_mixture,
            };
            let (traj, seconds) = match run(t, &prior, &terms, &a) {
                Ok(v) => v,
                Err(e) => {
                    writeln!(md, "| {} | {name} | failed: {e:#} | | | | | | | |", t.name)?;
                    continue;
                }
            };
            let m = metrics(&t.reference, &traj)?;
            if std::env::var("ABLATION_DEBUG").is_ok_and(|v| v == t.name) {
                let (rc, ec) = (
                    t.reference.com.as_ref().unwrap(),
                    traj.com.as_ref().unwrap(),
                );
                for k in 0..ec.len() - 1 {
                    let v = |c: &[[f64; 3]], a: usize| {
                        [0, 1, 2].map(|i| (c[a + 1][i] - c[a][i]) * t.input.fps)
                    };
                    let (ve, vr) = (v(ec, k), v(rc, k));
                    eprintln!(
                        "{name} frame {k}: v_est {:.2?} v_ref {:.2?} com_err {:.3?}",
                        ve,
                        vr,
                        [0, 1, 2].map(|i| ec[k][i] - rc[k][i])
                    );
                }
            }
            let get = |v: Option<f64>, what: &str| {
                v.with_context(|| format!("{}: {what} not computable: {:?}", t.name, m.unavailable))
            };
            let row = Row {
                mpe: get(m.mpe_mm, "MPE")?,
                mpjpe: get(m.mpjpe_mm, "MPJPE")?,
                cve: get(m.cve_mps, "CVE")?,
                seconds,
            };
            per_config[ci].push(row);
            let paper_ref = match name {
                "none" => pd,
                "both" => pdd,
                _ => None,
            };
            let pc = |f: fn(&Row) -> f64, prec: usize| {
                paper_ref.map_or("".into(), |r| format!("{:.prec$}", f(&r)))
            };
            writeln!(
                md,
                "| {} | {name} | {:.1} | {:.1} | {:.3} | {:.3} | {} | {} | {} | {} |",
                t.name,
                row.mpe,
                row.mpjpe,
                row.cve,
                row.seconds,
                pc(|r| r.mpe, 1),
                pc(|r| r.mpjpe, 1),
                pc(|r| r.cve, 3),
                pc(|r| r.seconds, 1)
            )?;
        }
    }
    let mut bars = vec![];
    for (ci, &&(name, _, _)) in configs.iter().enumerate() {
        let r = mean(&per_config[ci]);
        let pr = match name {
            "none" if !paper_rows[0].is_empty() => Some(mean(&paper_rows[0])),
            "both" if !paper_rows[1].is_empty() => Some(mean(&paper_rows[1])),
            _ => None,
        };
        let pc =
            |f: fn(&Row) -> f64, prec: usize| pr.map_or("".into(), |r| format!("{:.prec$}", f(&r)));
        writeln!(
            md,
            "| **mean** | {name} | **{:.1}** | **{:.1}** | **{:.3}** | {:.3} | {} | {} | {} | {} |",
            r.mpe,
            r.mpjpe,
            r.cve,
            r.seconds,
            pc(|r| r.mpe, 1),
            pc(|r| r.mpjpe, 1),
            pc(|r| r.cve, 3),
            pc(|r| r.seconds, 1)
        )?;
        bars.push((name.to_string(), r));
    }
    if !paper_rows[0].is_empty() {
        bars.push(("paper default".into(), mean(&paper_rows[0])));
    }
    if !paper_rows[1].is_empty() {
        bars.push(("paper data-driven".into(), mean(&paper_rows[1])));
    }
    print!("{md}");
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("{}: cannot create", a.out.display()))?;
    std::fs::write(a.out.join("ablation.md"), &md)
        .with_context(|| format!("{}: cannot write", a.out.display()))?;
    if acinonyx_plot::font_available() {
        chart(&a.out.join("ablation.svg"), &bars)?;
        eprintln!("wrote {}", a.out.join("ablation.svg").display());
    } else {
        eprintln!("warning: no TrueType font found (set ACINONYX_FONT); ablation.svg skipped");
    }
    Ok(())
}
