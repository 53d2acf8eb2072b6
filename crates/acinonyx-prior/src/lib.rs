//! # acinonyx-prior
//!
//! Training and evaluation of the two data-driven priors of monocular FTE
//! (monocular-reference.md §5–§6):
//!
//! * a **pose prior**: a Gaussian mixture with full covariances over the 22 pose coordinates
//!   `x[6..28]` of the reduced state (everything but the absolute base position and orientation),
//!   fitted by EM with k-means++ initialisation, covariance regularisation and restarts
//!   ([`fit_gmm`], evaluated by [`PosePrior`]);
//! * a **motion prior**: a linear regression predicting the full 28-coordinate state `x_t` from the
//!   previous `window` states, fitted by multi-task Lasso (block coordinate descent) or ordinary least
//!   squares, with a per-output residual variance σ² used as the weight 1/σ² ([`fit_motion`],
//!   evaluated by [`MotionPrior`]).
//!
//! Both are trained from trajectories ([`Dataset`]: `dataset_full_pose.csv` or a folder of `states.csv`
//! reconstructions), stored in a versioned JSON prior file ([`Prior`], format described in [`mod@file`]),
//! and evaluated with the exact mixture negative log-likelihood (stable log-sum-exp), its gradient,
//! and a per-component whitened-residual form that a least-squares solver can use as a surrogate.
//!
//! Why hand-written instead of linfa (checked with linfa 0.8.1, which builds on Rust 1.95):
//! linfa-clustering's `GaussianMixtureModel` does not re-initialise between its `n_runs` restarts (they
//! continue from the previous run's parameters), exposes neither the log-likelihood nor the iteration
//! history, and returns an error instead of the model when `max_n_iterations` is reached.
//! linfa-elasticnet's `MultiTaskElasticNet` centres only `y`, not `X`, when fitting the intercept (wrong
//! for uncentred inputs), and updates the full n × tasks residual at every coordinate step, ~40× the work
//! of the Gram-matrix form used here. Both pull in ndarray 0.16 and ~80 crates for about 300 lines of
//! numerics, so EM, k-means++ and coordinate descent are written here on plain arrays; OLS uses faer's
//! column-pivoted QR.
//!
//! The crate depends on no other acinonyx crate: the solver-side residual blocks are built on top of
//! [`PosePrior::whitened_residual`], [`PosePrior::nll_and_grad`] and [`MotionPrior::coef`].

// Dense matrix code reads best with explicit (row, column) index loops.
#![allow(clippy::needless_range_loop)]

pub mod cli;
pub mod data;
pub mod file;
pub mod gmm;
mod linalg;
pub mod motion;
pub mod select;
pub mod train;

pub use cli::{run_train, train_prior, PriorTrainArgs};
pub use data::{DataError, Dataset, Segment};
pub use file::{Prior, PriorFileError, TrainingInfo, TrainingMetrics};
pub use gmm::{fit_gmm, fit_gmm_from, GaussianMixture, GmmError, GmmFit, GmmOptions, PosePrior};
pub use motion::{fit_motion, LrMethod, MotionError, MotionFit, MotionOptions, MotionPrior};
pub use select::{select, SelectOptions, Selection};
pub use train::{train, TrainOptions};

/// Number of reduced coordinates in a state `x` (monocular-reference.md §2).
pub const N_COORDS: usize = 28;
/// Index of the first pose coordinate: the pose prior sees `x[POSE_OFFSET..]`.
pub const POSE_OFFSET: usize = 6;
/// Dimension of the pose prior (`x[6..28]`).
pub const POSE_DIM: usize = N_COORDS - POSE_OFFSET;

/// A reduced state: the 28 coordinates in [`COORD_NAMES`] order.
pub type State = [f64; N_COORDS];

/// Names of the 28 reduced coordinates, as the columns of `dataset_full_pose.csv` and `states.csv`: the
/// coordinates of the `cheetah-24` skeleton, defined once in `acinonyx-model`.
pub const COORD_NAMES: [&str; N_COORDS] = acinonyx_model::CHEETAH24_COORDS;

/// The pose part `x[6..28]` of a state.
pub fn pose_of(x: &State) -> [f64; POSE_DIM] {
    let mut p = [0.0; POSE_DIM];
    p.copy_from_slice(&x[POSE_OFFSET..]);
    p
}
