//! # acinonyx
//!
//! The library behind the `acinonyx` command: load a trial folder, reconstruct it, write the results.
//! The CLI, batch runs and the Python package all call these functions, so a trial gives the same files
//! whichever way it is run.
//!
//! ```no_run
//! use acinonyx::{load_trial, reconstruct, ReconstructOptions};
//! let opts = ReconstructOptions::default();
//! let trial = load_trial("../shared/data/lily".as_ref(), &opts)?;
//! let rec = reconstruct(&trial, &opts, &mut |_| {})?;
//! rec.write("out/lily".as_ref(), true)?;
//! # Ok::<(), anyhow::Error>(())
//! ```
//!
//! * [`load_trial`] reads the trial (metadata, scene, 2-D points), cuts it to the requested frames and
//!   cameras, picks the skeleton, and assembles the estimation input.
//! * [`reconstruct`] runs the chosen [`Method`] and returns a [`Reconstruction`]: positions, generalised
//!   coordinates, reprojection errors and the run's summary. A solve that did not run (a start outside
//!   the cost's domain, a non-finite gradient) is an error, never a result.
//! * [`Reconstruction::write`] renders every output file in memory, writes them into a temporary sibling
//!   of the output folder and moves them into place, so a failure leaves nothing behind and a reused
//!   folder holds exactly the files of the last run ([`output`]).
//! * [`run_batch`] reconstructs every trial folder of a project (AcinoSet or Anipose layout) the same way,
//!   in parallel, resumable and sharded for a cluster, and writes `batch.csv` and `index.html` ([`batch`]).
//! * [`trial_from_arrays`] assembles a trial from 2-D points and cameras held in memory (what the Python
//!   package's `reconstruct_arrays` calls), validated as the folder's files are.

pub mod arrays;
pub mod batch;
pub mod camera_fit;
pub mod kinetic;
pub mod options;
pub mod output;
pub mod physics;
pub mod plots;
pub mod report;
pub mod run;
pub mod states;
pub mod trial;
pub mod uncertainty;

pub use acinonyx_fte::encoder::EncoderRefinement;
pub use acinonyx_fte::MonocularDepth;
pub use acinonyx_io::CalibrationUnits;
pub use arrays::{trial_from_arrays, ArrayCamera, ArrayPose, ArrayTrial, DistortionModel};
pub use batch::{run_batch, BatchEvent, BatchOptions, BatchSummary, Shard, Status, TrialRow};
pub use options::{parse_ground_sigma, GroundSigma, Method, ReconstructOptions};
pub use run::{reconstruct, Progress, Reconstruction};
pub use trial::{load_skeleton, load_trial, prepare_trial, LoadedTrial};

/// Errors carry their context chain (file, line or field, what was expected); `{:#}` prints it whole.
pub type Error = anyhow::Error;
/// Result with [`Error`].
pub type Result<T> = anyhow::Result<T>;
