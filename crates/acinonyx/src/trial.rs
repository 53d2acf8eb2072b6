//! A trial folder, read and cut to the frames and cameras of one reconstruction.

use crate::options::ReconstructOptions;
use acinonyx_fte::Input;
use acinonyx_model::Skeleton;
use anyhow::{bail, Context, Result};
use std::path::Path;
use std::sync::Arc;

/// A built-in skeleton (`acinoset`, `cheetah-24`) or a skeleton file (.toml or .json). An unknown name, and
/// for cheetah-24 an unknown animal, are errors that say what is known.
pub fn load_skeleton(name: &str, animal: Option<&str>) -> Result<Skeleton> {
    Ok(acinonyx_model::skeleton_named(name, animal)?)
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
        track: opts.track,
        calibration_units: opts.calibration_units,
        ..Default::default()
    };
    let trial = acinonyx_io::load_trial(dir, &io_opts)?;
    prepare_trial(trial, opts, t0)
}

/// The part of [`load_trial`] after reading: cut to the requested frames, pick the skeleton and the frame
/// rate, assemble the estimation input. A trial assembled in memory ([`crate::arrays`]) takes the same path,
/// so it reconstructs exactly as the same data read from a folder. `t0` is when loading started.
pub fn prepare_trial(
    trial: acinonyx_io::Trial,
    opts: &ReconstructOptions,
    t0: std::time::Instant,
) -> Result<LoadedTrial> {
    opts.validate()?;
    // Clamped to the data, narrowed to the frames present, and no long gap: the consecutive frames the motion
    // model needs are bounded by the frames in the files, not by the numbers in them.
    let (start, end) = trial.reconstruction_frames(opts.start, opts.end)?;
    let trial = trial.cut(start, end)?;
    let skel_name = opts
        .skeleton
        .clone()
        .or(trial.metadata.skeleton.clone())
        .unwrap_or_else(|| "acinoset".into());
    let animal = opts.animal.clone().or(trial.metadata.animal.clone());
    // Names that come from metadata.json are errors naming the file and the field.
    let meta = trial.dir.join("metadata.json");
    let skeleton = match acinonyx_model::skeleton_named(&skel_name, animal.as_deref()) {
        Ok(s) => Arc::new(s),
        Err(acinonyx_model::SkeletonError::Invalid { field, message, .. })
            if field == "animal" && opts.animal.is_none() =>
        {
            bail!("{}: field `animal`: {message}", meta.display())
        }
        Err(e) if opts.skeleton.is_none() && trial.metadata.skeleton.is_some() => {
            bail!("{}: field `skeleton`: {e}", meta.display())
        }
        Err(e) => return Err(e.into()),
    };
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
