//! The `acinonyx evaluate` command: arguments, the report and its text / JSON rendering.

use crate::metrics::{metrics, Metrics, Trajectory};
use crate::read::{read_trajectory, trial_info, ReadOptions};
use anyhow::Context;
use serde::Serialize;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::PathBuf;

/// Compare an estimated trajectory with a reference: MPE, MPJPE, CVE, smoothness error and PCK@50 mm,
/// computed exactly as the monocular cheetah paper codes them.
///
/// Frames are matched by video frame number and markers by name; every reference marker must be in the
/// estimate. MPE: mean over markers of the mean over frames of the 3D distance (no alignment). MPJPE: the
/// same after subtracting each skeleton's per-frame marker centroid. CVE: RMS over frames and x, y, z of
/// the error of the mass-weighted centre-of-mass velocity (forward differences × fps). Smoothness: mean
/// absolute difference of per-frame marker displacements. A metric that cannot be computed is shown as
/// n/a (null in JSON) with the reason.
///
/// Example: `acinonyx evaluate --reference TRIAL/reference/gt_multiview.json --estimate OUT_DIR --json`
#[derive(clap::Args, Debug, Clone)]
pub struct EvaluateArgs {
    /// Reference (ground truth): a paper-style JSON such as `<trial>/reference/gt_multiview.json`, an
    /// `acinonyx reconstruct` output directory, or a positions CSV `frame,marker,x,y,z`.
    #[arg(long, value_name = "FILE|DIR")]
    pub reference: PathBuf,
    /// Estimate to score: a `reconstruct` output directory (positions.csv, states.csv, summary.json), a
    /// paper-style JSON (e.g. `reference/paper_default.json`) or a positions CSV (no CVE without states).
    #[arg(long, value_name = "FILE|DIR")]
    pub estimate: PathBuf,
    /// Print one JSON object {"mpe_mm": …, "mpjpe_mm": …, "cve_mps": …, …} instead of the table;
    /// metrics that cannot be computed are null, with the reason under "unavailable".
    #[arg(long)]
    pub json: bool,
    /// Animal whose link masses and lengths define the cheetah-24 centre of mass (jules, phantom,
    /// acinoset, shiraz, arabia) [default: from the trial's metadata.json or summary.json, else acinoset].
    #[arg(long)]
    pub animal: Option<String>,
    /// Frame rate in Hz for the COM velocity, overriding the files [default: from the JSON, summary.json
    /// or the trial's metadata.json].
    #[arg(long, value_parser = parse_fps)]
    pub fps: Option<f64>,
    /// Skeleton (built-in name or file) of the estimate's states.csv [default: summary.json `skeleton`,
    /// else the built-in whose coordinate names match the columns].
    #[arg(long, value_name = "NAME|FILE")]
    pub skeleton: Option<String>,
}

fn parse_fps(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive frame rate in Hz")),
    }
}

/// Where a trajectory came from, as reported.
#[derive(Clone, Debug, Serialize)]
pub struct SourceInfo {
    /// Path as given.
    pub path: String,
    /// Frame range of the file.
    pub frames: String,
    /// Number of markers in the file.
    pub markers: usize,
    /// Frame rate, if known.
    pub fps: Option<f64>,
    /// How the centre of mass was obtained, or why it is absent.
    pub com: String,
}

impl SourceInfo {
    fn of(t: &Trajectory) -> Self {
        SourceInfo {
            path: t.source.clone(),
            frames: t.frame_range(),
            markers: t.marker_names.len(),
            fps: t.fps,
            com: t.com_note.clone(),
        }
    }
}

/// The result of `evaluate`: the metrics plus the provenance of both inputs.
#[derive(Clone, Debug, Serialize)]
pub struct EvaluateReport {
    /// The metrics (flattened into the JSON object).
    #[serde(flatten)]
    pub metrics: Metrics,
    /// The reference.
    pub reference: SourceInfo,
    /// The estimate.
    pub estimate: SourceInfo,
}

/// Reads both inputs and computes the metrics (no printing).
pub fn evaluate(args: &EvaluateArgs) -> anyhow::Result<EvaluateReport> {
    let mut opts = ReadOptions {
        animal: args.animal.clone(),
        fps: args.fps,
        skeleton: None,
        ..Default::default()
    };
    let reference = read_trajectory(&args.reference, &opts).context("reading the reference")?;
    // The estimate inherits the reference trial's animal and fps when it says nothing itself.
    let trial = trial_info(&args.reference).context("reading the reference trial's metadata")?;
    opts.default_animal = trial.and_then(|t| t.animal);
    opts.default_fps = reference.fps;
    opts.skeleton = args.skeleton.clone();
    let estimate = read_trajectory(&args.estimate, &opts).context("reading the estimate")?;
    let metrics = metrics(&reference, &estimate)?;
    Ok(EvaluateReport {
        metrics,
        reference: SourceInfo::of(&reference),
        estimate: SourceInfo::of(&estimate),
    })
}

/// Runs `acinonyx evaluate`: prints the table (or JSON with `--json`) to stdout.
pub fn run_evaluate(args: &EvaluateArgs) -> anyhow::Result<()> {
    let report = evaluate(args)?;
    let text = if args.json {
        serde_json::to_string_pretty(&report)? + "\n"
    } else {
        render_table(&report)
    };
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        // A closed pipe (`| head`) is the reader's choice, not an error.
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

fn fmt(v: Option<f64>, decimals: usize, unit: &str) -> String {
    v.map_or_else(|| "n/a".to_string(), |v| format!("{v:.decimals$}{unit}"))
}

/// The human-readable report.
pub fn render_table(r: &EvaluateReport) -> String {
    let m = &r.metrics;
    let mut s = String::new();
    for (label, src) in [("reference", &r.reference), ("estimate", &r.estimate)] {
        let fps = src.fps.map_or("fps unknown".into(), |f| format!("{f} fps"));
        let _ = writeln!(
            s,
            "{label:<10} {}  [{} markers, frames {}, {fps}]",
            src.path, src.markers, src.frames
        );
        let _ = writeln!(s, "{:<10} COM: {}", "", src.com);
    }
    let _ = writeln!(
        s,
        "compared   {} frames ({}..={}), {} markers\n",
        m.n_frames, m.first_frame, m.last_frame, m.n_markers
    );
    let rows = [
        ("MPE", "mpe_mm", fmt(m.mpe_mm, 1, " mm")),
        (
            "MPJPE (root-relative)",
            "mpjpe_mm",
            fmt(m.mpjpe_mm, 1, " mm"),
        ),
        ("CVE (COM velocity)", "cve_mps", fmt(m.cve_mps, 3, " m/s")),
        (
            "smoothness error",
            "smoothness_mm",
            fmt(m.smoothness_mm, 1, " mm"),
        ),
        (
            "PCK @ 50 mm",
            "pck50",
            fmt(m.pck50.map(|v| 100.0 * v), 1, " %"),
        ),
    ];
    let _ = writeln!(s, "{:<24}{:>12}", "metric", "value");
    for (label, key, value) in rows {
        let why = m
            .unavailable
            .get(key)
            .map_or(String::new(), |w| format!("   ({w})"));
        let _ = writeln!(s, "{label:<24}{value:>12}{why}");
    }
    let _ = writeln!(
        s,
        "\n{:<16}{:>10}{:>12}{:>8}",
        "marker", "MPE mm", "MPJPE mm", "frames"
    );
    for p in &m.per_marker {
        let _ = writeln!(
            s,
            "{:<16}{:>10}{:>12}{:>8}",
            p.name,
            fmt(p.mpe_mm, 1, ""),
            fmt(p.mpjpe_mm, 1, ""),
            p.frames
        );
    }
    for n in &m.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::{CommandFactory, Parser};

    // Stand-in for the binary's subcommand.
    #[derive(Parser, Debug)]
    #[command(name = "evaluate")]
    struct Cli {
        #[command(flatten)]
        args: EvaluateArgs,
    }

    #[derive(Parser, Debug)]
    #[command(name = "acinonyx")]
    struct Bin {
        #[command(subcommand)]
        cmd: Cmd,
    }

    #[derive(clap::Subcommand, Debug)]
    enum Cmd {
        Evaluate(EvaluateArgs),
    }

    #[test]
    fn arguments_parse_and_help_documents_them() {
        let c = Cli::try_parse_from([
            "evaluate",
            "--reference",
            "gt.json",
            "--estimate",
            "out",
            "--json",
            "--fps",
            "120",
        ])
        .unwrap();
        assert_eq!(
            (
                c.args.reference.to_str(),
                c.args.estimate.to_str(),
                c.args.json,
                c.args.fps
            ),
            (Some("gt.json"), Some("out"), true, Some(120.0))
        );
        let e = Cli::try_parse_from([
            "evaluate",
            "--reference",
            "a",
            "--estimate",
            "b",
            "--fps=-3",
        ])
        .unwrap_err()
        .to_string();
        assert!(e.contains("not a positive frame rate"), "{e}");
        assert!(
            Cli::try_parse_from(["evaluate", "--reference", "a"]).is_err(),
            "--estimate is required"
        );
        let mut bin = Bin::command();
        let help = bin
            .find_subcommand_mut("evaluate")
            .unwrap()
            .render_long_help()
            .to_string();
        println!("{help}");
        for flag in [
            "--reference",
            "--estimate",
            "--json",
            "--animal",
            "--fps",
            "--skeleton",
            "MPJPE",
        ] {
            assert!(help.contains(flag), "{flag} in {help}");
        }
    }
}
