//! # acinonyx-fte
//!
//! Full Trajectory Estimation: fit a [`Skeleton`](acinonyx_model::Skeleton) to every 2-D keypoint of a trial at once.
//!
//! The problem is built from the solver's vocabulary: one parameter block per frame (that frame's
//! generalised coordinates, bounded by the joint limits), one [`problem::FrameMeasurements`] residual
//! block per frame (all cameras × markers through AcinoSet's redescending loss, weight 1/σ_marker), and a
//! [`problem::ConstantAcceleration`] block per window of four frames. Later terms (pose and motion priors,
//! physics) are further residual blocks on the same parameter blocks; the solver does not change.
//!
//! Initialisation uses the data alone: with several cameras, robust multi-view triangulation, a rigid
//! placement of the zero pose and a robust 3-D fit of the skeleton to the triangulated markers; with one
//! camera, no solve at all: per frame the trunk marker on its viewing ray at the depth the trunk's
//! apparent length gives, robust straight lines in time through those points, and the heading from the
//! direction of motion (which in turn corrects the trunk's foreshortening).
//!
//! With one camera the depth velocity is invisible to the image; [`problem::SideSlip`] (on by default in
//! monocular reconstructions) ties the trunk's horizontal velocity to its heading, as a running animal
//! moves where its trunk points.

// Index loops over frames, cameras and markers mirror the formulas of the reference documents.
#![allow(clippy::needless_range_loop)]

pub mod encoder;
pub mod priors;
pub mod problem;

mod build;
mod evaluate;
mod init;
mod input;
mod monocular;
mod reconstruct;
mod robust;
mod triangulation;
mod uncertainty;
mod zero_pose;

pub use build::{build, build_with_encoders, EncoderBlocks, FteProblem};
pub use evaluate::{acinoset_objective, reprojection_errors, stats, without_gross_outliers};
pub use init::{initial_candidates, initialise};
pub use input::{
    default_max_iterations, FteError, Input, MonocularDepth, Options, DEFAULT_GROUND_FLOOR_SIGMA,
    DEFAULT_MAX_ITERATIONS, DEFAULT_SIDE_SLIP_SIGMA,
};
pub use monocular::MAX_MONOCULAR_RANGE;
pub use reconstruct::{reconstruct, Solution};
pub use triangulation::{triangulate, triangulate_robust};
pub use uncertainty::{marker_uncertainty, measurement_scale, MarkerUncertainty};
pub use zero_pose::trunk_marker;
