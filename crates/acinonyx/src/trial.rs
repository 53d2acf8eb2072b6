//! A trial folder, read and cut to the frames and cameras of one reconstruction.

use crate::options::ReconstructOptions;
use acinonyx_fte::Input;
use acinonyx_model::Skeleton;
use anyhow::{bail, Context, Result};
use std::path::Path;
use std::sync::Arc;

/// A built-in skeleton (`acinoset`, `cheetah-24`) or a skeleton file (.toml or .json).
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

/// A trial ready to reconstruct: the folder's contents cut to the requested frames and cameras, the
/// skeleton, and the estimation input assembled from them.
pub struct LoadedTrial {
    /// The trial as read (cut to `start..=end` and the requested cameras).
    pub trial: acinonyx_io::Trial,
    /// The skeleton (with the animal's link parameters).
    pub skeleton: Arc<Skeleton>,
    /// The animal whose parameters the skeleton carries, if any.
    pub animal: Option<String>,
    /// Frame rate (Hz).
    pub fps: f64,
    /// First and last video frame reconstructed (inclusive).
    pub start: i64,
    /// Last video frame (inclusive).
    pub end: i64,
    /// What the estimation layer reads.
    pub input: Input,
    /// Seconds spent loading.
    pub load_seconds: f64,
}

/// Read a trial folder and prepare it for [`crate::reconstruct`]. `--start`/`--end` are clamped to the
/// frames that have data; a range that holds none is an error.
pub fn load_trial(dir: &Path, opts: &ReconstructOptions) -> Result<LoadedTrial> {
    let t0 = std::time::Instant::now();
    opts.validate()?;
    let io_opts = acinonyx_io::TrialOptions {
        cameras: opts.cameras.clone(),
        ..Default::default()
    };
    let trial = acinonyx_io::load_trial(dir, &io_opts)?;
    let (first, last) = trial.frame_range();
    let start = opts.start.map_or(first, |s| s.max(first));
    let end = opts.end.map_or(last, |e| e.min(last));
    if start > end {
        bail!(
            "{}: no 2-D points in the requested frames {}..={} (the data has frames {first}..={last})",
            trial.dir.display(),
            opts.start.unwrap_or(first),
            opts.end.unwrap_or(last)
        );
    }
    let trial = trial.cut(start, end)?;
    let skel_name = opts
        .skeleton
        .clone()
        .or(trial.metadata.skeleton.clone())
        .unwrap_or_else(|| "acinoset".into());
    let animal = opts.animal.clone().or(trial.metadata.animal.clone());
    let skeleton = Arc::new(load_skeleton(&skel_name, animal.as_deref())?);
    let fps = opts.fps.or(trial.metadata.fps).with_context(|| {
        format!(
            "{}: no fps in metadata.json; pass --fps",
            trial.dir.display()
        )
    })?;
    let input = Input::from_trial(&trial, skeleton.clone(), start, end, fps)?;
    Ok(LoadedTrial {
        trial,
        skeleton,
        animal,
        fps,
        start,
        end,
        input,
        load_seconds: t0.elapsed().as_secs_f64(),
    })
}
