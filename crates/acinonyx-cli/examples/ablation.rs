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
use acinonyx_prior::Prior;
use anyhow::{bail, Context, Result};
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
    /// Maximum solver iterations.
    #[arg(long, default_value_t = 100)]
    max_iterations: usize,
    /// Solver relative function tolerance (default: acinonyx_fte::Options' default).
    #[arg(long)]
    function_tolerance: Option<f64>,
    /// Initialisation: `lead` (acinonyx_fte::initialise: trunk ray ∩ standing-height plane) or `scale`
    /// (depth along the trunk ray from the apparent neck–tail length; see [`scale_init`]).
    #[arg(long, default_value = "lead")]
    init: String,
    /// Degree (1 or 2) of the robust polynomial fitted in time to the `scale` initialisation's root track.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=2))]
    init_degree: u8,
    /// Pose prior as the max-mixture surrogate (PosePriorBlock) instead of the exact mixture NLL
    /// (ExactPosePriorBlock, the default).
    #[arg(long)]
    max_mixture: bool,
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
    opts.solver.max_iterations = a.max_iterations;
    if let Some(tol) = a.function_tolerance {
        opts.solver.function_tolerance = tol;
    }
    let init = a.init.as_str();
    let t0 = Instant::now();
    let q0 = match init {
        "lead" => acinonyx_fte::initialise(&t.input, &opts)?.0,
        "scale" => scale_init(&t.input, a.init_degree as usize)?,
        other => bail!("unknown --init {other} (lead, scale)"),
    };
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

/// Least-squares polynomial of degree `deg` (≤ 2) in t, refitted without samples beyond 3 robust σ;
/// coefficients (c0, c1, c2) of `c0 + c1·t + c2·t²`.
fn robust_poly(t: &[f64], y: &[f64], deg: usize) -> Option<[f64; 3]> {
    let fit = |idx: &[usize]| -> Option<[f64; 3]> {
        let n = deg + 1;
        if idx.len() < n + 1 {
            return None;
        }
        // Normal equations (n × n, n ≤ 3), Gaussian elimination with partial pivoting.
        let mut a = [[0.0; 4]; 3];
        for &i in idx {
            let pw = [1.0, t[i], t[i] * t[i]];
            for r in 0..n {
                for c in 0..n {
                    a[r][c] += pw[r] * pw[c];
                }
                a[r][3] += pw[r] * y[i];
            }
        }
        for col in 0..n {
            let piv = (col..n).max_by(|&p, &q| a[p][col].abs().total_cmp(&a[q][col].abs()))?;
            a.swap(col, piv);
            if a[col][col].abs() < 1e-12 {
                return None;
            }
            for r in 0..n {
                if r != col {
                    let f = a[r][col] / a[col][col];
                    let pivot = a[col];
                    for (x, p) in a[r][col..].iter_mut().zip(&pivot[col..]) {
                        *x -= f * p;
                    }
                }
            }
        }
        let mut out = [0.0; 3];
        (0..n).for_each(|k| out[k] = a[k][3] / a[k][k]);
        Some(out)
    };
    let eval = |c: &[f64; 3], ti: f64| c[0] + c[1] * ti + c[2] * ti * ti;
    let all: Vec<usize> = (0..t.len()).collect();
    let c = fit(&all)?;
    let res: Vec<f64> = all.iter().map(|&i| (y[i] - eval(&c, t[i])).abs()).collect();
    let mut sorted = res.clone();
    sorted.sort_by(f64::total_cmp);
    let mad = sorted[sorted.len() / 2].max(1e-9);
    let keep: Vec<usize> = all
        .into_iter()
        .filter(|&i| res[i] <= 3.0 * 1.4826 * mad)
        .collect();
    fit(&keep).or(Some(c))
}

/// Monocular initialisation from the data alone, independent of the camera's height: in each frame the
/// depth of the body along the `spine` marker's viewing ray is the zero-pose `neck_base`–`tail_base`
/// distance over its apparent (undistorted, normalised) image length — i.e. the trunk is assumed
/// roughly perpendicular to the line of sight, as in side-on footage. The per-frame root positions are
/// fitted by robust polynomials in time (`degree` 1: straight lines, 2: parabolas), the heading from
/// their direction of motion at each frame (ψ continuous, starting in [0, 2π));
/// all joint angles 0. For cheetah-24 only (coordinates base_x, base_y, base_z, base_psi).
fn scale_init(input: &Input, degree: usize) -> Result<Vec<Vec<f64>>> {
    let sk = &input.skeleton;
    let idx = |n: &str| {
        sk.marker_index(n)
            .with_context(|| format!("scale init needs marker {n}"))
    };
    let (spine, neck, tail) = (idx("spine")?, idx("neck_base")?, idx("tail_base")?);
    let q0 = vec![0.0; sk.n_coords()];
    let m0: Vec<[f64; 3]> = sk.markers(&q0);
    let len = (0..3)
        .map(|k| (m0[neck][k] - m0[tail][k]).powi(2))
        .sum::<f64>()
        .sqrt();
    let cam = &input.cameras[0];
    let (mut tt, mut xs) = (vec![], [vec![], vec![], vec![]]);
    for f in 0..input.frames.len() {
        let pts = &input.points[0][f];
        let get = |l: usize| pts[l].as_ref().and_then(|p| cam.undistort([p.x, p.y]));
        let (Some(ns), Some(nn), Some(nt)) = (get(spine), get(neck), get(tail)) else {
            continue;
        };
        let ell = ((nn[0] - nt[0]).powi(2) + (nn[1] - nt[1]).powi(2)).sqrt();
        if ell < 1e-6 {
            continue;
        }
        let depth = len / ell;
        let ext = cam
            .extrinsics_at(input.frames[f])
            .context("camera pose missing")?;
        let c = ext.centre();
        for k in 0..3 {
            let d = ext.r[0][k] * ns[0] + ext.r[1][k] * ns[1] + ext.r[2][k];
            xs[k].push(c[k] + depth * d);
        }
        tt.push(input.frames[f] as f64);
    }
    // Time relative to the middle frame keeps the quadratic well conditioned.
    let t_mid = (input.frames[0] + input.frames[input.frames.len() - 1]) as f64 / 2.0;
    tt.iter_mut().for_each(|t| *t -= t_mid);
    let curves: Vec<[f64; 3]> = (0..3)
        .map(|k| robust_poly(&tt, &xs[k], degree))
        .collect::<Option<_>>()
        .context("scale init: too few frames with spine, neck_base and tail_base")?;
    let ci = |n: &str| {
        sk.coord_index(n)
            .with_context(|| format!("scale init needs coordinate {n}"))
    };
    let (ix, iy, iz, ipsi) = (ci("base_x")?, ci("base_y")?, ci("base_z")?, ci("base_psi")?);
    let o = m0[spine];
    let mut prev_psi: Option<f64> = None;
    Ok(input
        .frames
        .iter()
        .map(|&f| {
            let t = f as f64 - t_mid;
            // Heading = direction of motion; the zero pose faces −x, so ψ = heading + π, kept continuous
            // from frame to frame and started in [0, 2π).
            let v = [0, 1].map(|k| curves[k][1] + 2.0 * curves[k][2] * t);
            let mut psi =
                (v[1].atan2(v[0]) + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI);
            if let Some(p) = prev_psi {
                psi +=
                    ((p - psi) / (2.0 * std::f64::consts::PI)).round() * 2.0 * std::f64::consts::PI;
            }
            prev_psi = Some(psi);
            let (s, co) = psi.sin_cos();
            let off = [co * o[0] - s * o[1], s * o[0] + co * o[1], o[2]];
            let mut q = q0.clone();
            let p =
                [0, 1, 2].map(|k| curves[k][0] + curves[k][1] * t + curves[k][2] * t * t - off[k]);
            (q[ix], q[iy], q[iz], q[ipsi]) = (p[0], p[1], p[2], psi);
            q
        })
        .collect())
}

/// The paper's metrics per (trial, method) from paper_metrics_dev_trials.csv.
fn paper_metrics(path: &Path) -> Result<Vec<(String, String, Row)>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().context("empty file")?.split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .with_context(|| format!("{}: no column {n}", path.display()))
    };
    let (ct, cm, c1, c2, c3, c4) = (
        col("trial")?,
        col("method")?,
        col("mpe_mm")?,
        col("mpjpe_mm")?,
        col("cve_mps")?,
        col("time_s")?,
    );
    let mut out = vec![];
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let num = |c: usize| -> Result<f64> {
            f.get(c).and_then(|v| v.parse().ok()).with_context(|| {
                format!(
                    "{}: line {}: column {} is not a number",
                    path.display(),
                    i + 2,
                    header[c]
                )
            })
        };
        let row = Row {
            mpe: num(c1)?,
            mpjpe: num(c2)?,
            cve: num(c3)?,
            seconds: num(c4)?,
        };
        out.push((f[ct].to_string(), f[cm].to_string(), row));
    }
    Ok(out)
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
            .caption(title, ("sans-serif", 18))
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
            .x_label_style(
                ("sans-serif", 12)
                    .into_font()
                    .transform(FontTransform::Rotate90),
            )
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
    let paper = paper_metrics(&a.testset.join("paper_metrics_dev_trials.csv"))?;
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&a.testset)
        .with_context(|| format!("{}: cannot list", a.testset.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("metadata.json").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        bail!(
            "{}: no trial folders (with metadata.json)",
            a.testset.display()
        );
    }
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
        "prior: {} (K = {}, window {}); weights pose {}, motion {}; pose form {}; init {}\n",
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
        a.init
    )?;
    writeln!(md, "| trial | prior | MPE (mm) | MPJPE (mm) | CVE (m/s) | time (s) | paper MPE | paper MPJPE | paper CVE | paper time (s) |")?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|")?;
    let mut per_config: Vec<Vec<Row>> = vec![vec![]; configs.len()];
    let mut paper_rows: [Vec<Row>; 2] = [vec![], vec![]];
    for t in &trials {
        let p = |m: &str| {
            paper
                .iter()
                .find(|(tr, me, _)| *tr == t.paper_name && me == m)
                .map(|x| x.2)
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
    if acinonyx_tracksim::plot::font_available() {
        chart(&a.out.join("ablation.svg"), &bars)?;
        eprintln!("wrote {}", a.out.join("ablation.svg").display());
    } else {
        eprintln!("warning: no TrueType font found (set ACINONYX_FONT); ablation.svg skipped");
    }
    Ok(())
}
