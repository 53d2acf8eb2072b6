//! # acinonyx-eval
//!
//! Scores a 3D reconstruction against a reference with the metrics of the monocular cheetah paper
//! (da Silva et al.; `monocular-reference.md` §11), computed the way its code computes them so that our
//! numbers are directly comparable with its tables:
//!
//! * **MPE** — mean over markers of the mean over frames of ‖p̂ − p‖ (mm), no alignment;
//! * **MPJPE** — the same after subtracting from each skeleton its own per-frame marker centroid (mm);
//! * **CVE** — RMS over frames and x, y, z of the error of the mass-weighted centre-of-mass velocity,
//!   v = fps·(c_{k+1} − c_k) (m/s); it therefore needs link masses (the cheetah-24 skeleton's);
//! * **smoothness error** — mean |‖p̂_{k+1} − p̂_k‖ − ‖p_{k+1} − p_k‖| over frames and markers (mm);
//! * **PCK@50 mm** — fraction of marker positions within 50 mm (not in the paper; cheap and telling).
//!
//! [`metrics()`] works on in-memory [`Trajectory`]s (frames matched by video frame number, markers by name,
//! missing values skipped consistently, never NaN out); [`read`] turns the paper's JSON results,
//! `acinonyx reconstruct` output directories and positions CSVs into trajectories; [`cli`] is the
//! `acinonyx evaluate` command ([`EvaluateArgs`], [`run_evaluate`]); [`paper`] reads the paper's published
//! figures for the test set and lists its trial folders.

pub mod cli;
pub mod error;
pub mod metrics;
pub mod paper;
pub mod read;

pub use cli::{evaluate, render_table, run_evaluate, EvaluateArgs, EvaluateReport};
pub use error::{EvalError, Result};
pub use metrics::{metrics, MarkerMetrics, Metrics, Trajectory, PCK_THRESHOLD_M};
pub use paper::{method_means, read_paper_metrics, testset_trials, PaperMetrics};
pub use read::{
    parse_states_csv, read_output_dir, read_paper_json, read_positions_csv, read_states_csv,
    read_trajectory, trial_info, ReadOptions, TrialInfo, MAX_STATE,
};
