//! `acinonyx contacts`: the monocular paper's contact detection on a reconstruction, written as the paper's
//! contact JSON.

use crate::contacts::{
    backward_rates, detect_contacts, feet_from_absolute, ContactOptions, ContactSchedule,
    FootTracks,
};
use crate::{ComTrajectory, Dynamics};
use anyhow::{bail, ensure, Context, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Detect foot contacts as the monocular paper does (monocular-reference.md §9) and write its contact JSON.
///
/// The estimate's foot heights, foot vertical velocities (J_foot·q̇, q̇ by the paper's backward
/// differences where the file has none) and mean centre-of-mass speed (forward differences) give one
/// stance window per foot-strike, with leading/trailing labels per limb pair.
#[derive(clap::Args, Debug, Clone)]
pub struct ContactsArgs {
    /// The estimate: an `acinonyx reconstruct` output folder (its states.csv) or a result JSON in the
    /// monocular paper's layout (`start_frame` and `q`/`dq`, the 54 absolute coordinates, or `x`/`dx`,
    /// the 28 reduced ones), e.g. testset/<trial>/reference/paper_data_driven.json.
    #[arg(long)]
    pub estimate: PathBuf,
    /// Trial folder with metadata.json (animal for the link parameters, fps, skeleton, optional
    /// ground_plane_height in m).
    #[arg(long)]
    pub trial: PathBuf,
    /// Output contact JSON (written only when detection succeeded).
    #[arg(long)]
    pub out: PathBuf,
    /// Reproduce the paper's code exactly, quirks included (the default): crossings indexed in the
    /// velocity series without its zeros, the last argmin search one frame short, windows at the trial's
    /// end two frames short.
    #[arg(long, overrides_with = "no_paper_quirks")]
    pub paper_quirks: bool,
    /// Detect as intended instead: crossings at their frames, full searches and windows.
    #[arg(long, overrides_with = "paper_quirks")]
    pub no_paper_quirks: bool,
    /// Skeleton for a states.csv (built-in name or file); default: summary.json's, else the trial's,
    /// else cheetah-24.
    #[arg(long)]
    pub skeleton: Option<String>,
    /// Height of the ground plane (m, world z): feet count as low below ground + 0.05 m. Default:
    /// metadata.json's `ground_plane_height`, else 0.
    #[arg(long, allow_hyphen_values = true)]
    pub ground_height: Option<f64>,
}

#[derive(Deserialize)]
struct PaperStates {
    start_frame: i64,
    fps: Option<f64>,
    q: Option<Vec<Vec<Option<f64>>>>,
    dq: Option<Vec<Vec<Option<f64>>>>,
    x: Option<Vec<Vec<Option<f64>>>>,
}

/// A trajectory as contact detection needs it.
struct Estimate {
    start_frame: i64,
    fps: Option<f64>,
    /// Coordinates and rates per frame, absolute (54) or the skeleton's own.
    q: Vec<Vec<f64>>,
    dq: Vec<Vec<f64>>,
    absolute: bool,
    skeleton: acinonyx_model::Skeleton,
    note: String,
}

fn rows(path: &Path, key: &str, v: &[Vec<Option<f64>>], len: usize) -> Result<Vec<Vec<f64>>> {
    v.iter()
        .enumerate()
        .map(|(k, r)| {
            ensure!(
                r.len() == len,
                "{}: field `{key}[{k}]`: expected {len} coordinates, found {}",
                path.display(),
                r.len()
            );
            r.iter()
                .enumerate()
                .map(|(i, x)| match x {
                    Some(x) if x.is_finite() => Ok(*x),
                    _ => bail!(
                        "{}: field `{key}[{k}][{i}]`: missing or not a finite number",
                        path.display()
                    ),
                })
                .collect()
        })
        .collect()
}

fn read_json(path: &Path, animal: &str) -> Result<Estimate> {
    // Validates the layout (positions, frames) with the evaluation reader first.
    let opts = acinonyx_eval::ReadOptions {
        animal: Some(animal.to_string()),
        ..Default::default()
    };
    acinonyx_eval::read_paper_json(path, &opts)?;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let j: PaperStates = serde_json::from_str(&text).with_context(|| {
        format!(
            "{}: not a result JSON of the paper's layout",
            path.display()
        )
    })?;
    let skeleton = acinonyx_model::cheetah24(animal);
    let n_abs = 3 + 3 * skeleton.links.len();
    let (q, dq, absolute, key) = if let Some(q) = &j.q {
        let q = rows(path, "q", q, n_abs)?;
        let dq = match &j.dq {
            Some(d) => rows(path, "dq", d, n_abs)?,
            None => Vec::new(),
        };
        (q, dq, true, "q (54 absolute coordinates)")
    } else if let Some(x) = &j.x {
        let p = skeleton.n_coords();
        // The paper's reduced coordinates read the legs as Euler differences; cheetah-24 has hinge
        // angles there: convert, and take the rates by differences of the converted coordinates.
        let q = rows(path, "x", x, p)?
            .into_iter()
            .map(|r| {
                let a: [f64; 28] = r.try_into().expect("28 coordinates, checked");
                acinonyx_model::builtin::cheetah24_from_paper_coords(&a).to_vec()
            })
            .collect();
        (
            q,
            Vec::new(),
            false,
            "x (the paper's 28 reduced coordinates)",
        )
    } else {
        bail!(
            "{}: neither `q` (54 absolute coordinates) nor `x` (28 reduced ones): contact detection needs \
             the coordinates",
            path.display()
        );
    };
    ensure!(
        dq.is_empty() || dq.len() == q.len(),
        "{}: `{}` has {} rows for {} frames",
        path.display(),
        if absolute { "dq" } else { "dx" },
        dq.len(),
        q.len()
    );
    let note = format!(
        "{key}{}",
        if dq.is_empty() {
            ", rates by backward differences"
        } else {
            " and the file's rates"
        }
    );
    Ok(Estimate {
        start_frame: j.start_frame,
        fps: j.fps,
        q,
        dq,
        absolute,
        skeleton,
        note,
    })
}

fn read_dir(
    dir: &Path,
    args: &ContactsArgs,
    meta: &acinonyx_io::TrialMetadata,
) -> Result<Estimate> {
    let states = dir.join("states.csv");
    ensure!(
        states.is_file(),
        "{}: no such file (expected an `acinonyx reconstruct` output folder with states.csv)",
        states.display()
    );
    let summary_path = dir.join("summary.json");
    let summary: Option<serde_json::Value> = if summary_path.is_file() {
        let t = std::fs::read_to_string(&summary_path)
            .with_context(|| format!("{}: cannot read", summary_path.display()))?;
        Some(
            serde_json::from_str(&t)
                .with_context(|| format!("{}: not valid JSON", summary_path.display()))?,
        )
    } else {
        None
    };
    let s_str = |k: &str| {
        summary
            .as_ref()
            .and_then(|s| s.get(k))
            .and_then(|v| v.as_str())
            .map(str::to_string)
    };
    let name = args
        .skeleton
        .clone()
        .or_else(|| s_str("skeleton"))
        .or_else(|| meta.skeleton.clone())
        .unwrap_or_else(|| "cheetah-24".into());
    let animal = s_str("animal")
        .or_else(|| meta.animal.clone())
        .unwrap_or_else(|| "acinoset".into());
    let skeleton = acinonyx_eval::read::load_skeleton(&name, &animal, Some(dir))?;
    let by_frame = acinonyx_eval::read_states_csv(&states, &skeleton)?;
    let frames: Vec<i64> = by_frame.keys().copied().collect();
    if let Some(w) = frames.windows(2).find(|w| w[1] != w[0] + 1) {
        bail!(
            "{}: frames must be consecutive for the velocities; frame {} follows {}",
            states.display(),
            w[1],
            w[0]
        );
    }
    let q: Vec<Vec<f64>> = by_frame.into_values().collect();
    if let Some((k, i)) = q
        .iter()
        .enumerate()
        .find_map(|(k, r)| r.iter().position(|v| !v.is_finite()).map(|i| (k, i)))
    {
        bail!(
            "{}: frame {}: coordinate `{}` is missing",
            states.display(),
            frames[k],
            skeleton.coord_names()[i]
        );
    }
    let fps = summary
        .as_ref()
        .and_then(|s| s.get("fps"))
        .and_then(|v| v.as_f64());
    Ok(Estimate {
        start_frame: frames[0],
        fps,
        q,
        dq: Vec::new(),
        absolute: false,
        note: format!(
            "{} with skeleton '{}', rates by backward differences",
            states.display(),
            skeleton.name()
        ),
        skeleton,
    })
}

/// Runs contact detection for `args` and returns the schedule and a description of the inputs.
pub fn contacts(args: &ContactsArgs) -> Result<(ContactSchedule, String)> {
    ensure!(
        args.trial.is_dir(),
        "{}: no such trial folder",
        args.trial.display()
    );
    let meta_path = args.trial.join("metadata.json");
    ensure!(
        meta_path.is_file(),
        "{}: no such file (a trial folder needs metadata.json)",
        meta_path.display()
    );
    let meta = acinonyx_io::read_metadata(&meta_path)?;
    let animal = meta.animal.clone().unwrap_or_else(|| "acinoset".into());
    let est = if args.estimate.is_dir() {
        read_dir(&args.estimate, args, &meta)?
    } else if args
        .estimate
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        ensure!(
            args.estimate.is_file(),
            "{}: no such file",
            args.estimate.display()
        );
        read_json(&args.estimate, &animal)?
    } else if !args.estimate.exists() {
        bail!("{}: no such file or folder", args.estimate.display());
    } else {
        bail!(
            "{}: expected an output folder (states.csv) or a result JSON (.json)",
            args.estimate.display()
        );
    };
    let fps = match (est.fps, meta.fps) {
        (Some(a), Some(b)) if (a - b).abs() > 1e-9 * b => bail!(
            "{} says fps {a} but {} says {b}",
            args.estimate.display(),
            meta_path.display()
        ),
        (Some(f), _) | (None, Some(f)) => f,
        (None, None) => bail!(
            "{}: no `fps` (nor in {})",
            meta_path.display(),
            args.estimate.display()
        ),
    };
    ensure!(
        fps.is_finite() && fps > 0.0,
        "{}: `fps` must be positive",
        meta_path.display()
    );
    let n = est.q.len();
    ensure!(
        n >= 2,
        "{}: contact detection needs at least two frames, found {n}",
        args.estimate.display()
    );
    let dy = Dynamics::new(&est.skeleton)?;
    dy.require_feet()?;
    let dq = if est.dq.is_empty() {
        backward_rates(&est.q, fps)
    } else {
        est.dq.clone()
    };
    let names: Vec<String> = est.skeleton.feet.iter().map(|f| f.name.clone()).collect();
    let nf = names.len();
    let mut tracks = FootTracks {
        names,
        height: vec![Vec::with_capacity(n); nf],
        vz: vec![Vec::with_capacity(n); nf],
    };
    let mut com = Vec::with_capacity(n);
    for (k, (q, v)) in est.q.iter().zip(&dq).enumerate() {
        let feet: Vec<([f64; 3], [f64; 3])> = if est.absolute {
            let f = est
                .skeleton
                .frames_from_absolute(q)
                .context("absolute coordinates need an euler-difference skeleton")?;
            com.push(dy.com_from_frames(&f));
            feet_from_absolute(&est.skeleton, q, v).context("absolute coordinates")?
        } else {
            com.push(dy.centre_of_mass(q)?);
            dy.feet(q, v)?
                .into_iter()
                .map(|s| (s.position, s.velocity))
                .collect()
        };
        for (i, (p, vel)) in feet.iter().enumerate() {
            tracks.height[i].push(p[2]);
            tracks.vz[i].push(vel[2]);
        }
        let _ = k;
    }
    let speed = ComTrajectory::from_positions(com, fps)
        .mean_speed()
        .expect("two frames or more");
    let opts = ContactOptions {
        paper_quirks: !args.no_paper_quirks,
        ground_height: args
            .ground_height
            .or(meta.ground_plane_height)
            .unwrap_or(0.0),
        ..Default::default()
    };
    let schedule = detect_contacts(&tracks, speed, fps, est.start_frame, &opts);
    let note = format!(
        "{}: {} frames from {}, mean COM speed {:.2} m/s, stance {} frames at {} fps{}",
        args.estimate.display(),
        n,
        est.note,
        speed,
        schedule.stance_frames,
        fps,
        if opts.paper_quirks {
            " (paper quirks)"
        } else {
            ""
        }
    );
    Ok((schedule, note))
}

/// The `contacts` command: detect, then write `--out` (nothing is written on error).
pub fn run_contacts(args: &ContactsArgs) -> Result<()> {
    let (schedule, note) = contacts(args)?;
    let json = schedule.to_json();
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("{}: cannot create folder", dir.display()))?;
    }
    let tmp = args.out.with_extension("json.partial");
    std::fs::write(&tmp, json.as_bytes())
        .with_context(|| format!("{}: cannot write", tmp.display()))?;
    std::fs::rename(&tmp, &args.out)
        .with_context(|| format!("{}: cannot write", args.out.display()))?;
    eprintln!("{note} → {}", args.out.display());
    for (name, c) in &schedule.contacts {
        match c {
            None => eprintln!("  {name}: no contact"),
            Some(list) => {
                for c in list {
                    eprintln!("  {name}: frames {}..={} ({:?})", c.start, c.end, c.role);
                }
            }
        }
    }
    Ok(())
}
