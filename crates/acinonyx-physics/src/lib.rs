//! # acinonyx-physics
//!
//! The physics stage of the monocular paper (K-FTE, monocular-reference.md §7–§8) as residual blocks
//! and bounds on the acinonyx solver, which stays ignorant of physics:
//!
//! * [`EomBlock`]: the equations of motion of one frame, `100·(M q̈ + C + G − B τ − Σ J_footᵀ F)/(m g)`
//!   (the paper's EOM slack w = r/(m g) at weight 10⁴), with q̇, q̈ from the frame's neighbours by the
//!   central finite-difference [`Stencil`](acinonyx_dynamics::Stencil);
//! * [`NewtonBlock`]: Newton's law of the whole body with the COM acceleration by central differences
//!   of the COM positions (the discrete law the outputs are checked against), at the EOM's weight;
//! * [`TorqueBlock`]: the joint torques (one per motor axis, in body weights, N·m/(m g)) and their
//!   magnitude term Σ τ²;
//! * [`SmoothnessBlock`]: marker smoothness 0.1·fps⁻²·Σ‖fps²Δ²p‖²;
//! * ground reaction forces per foot and stance frame as the four non-negative coefficients of the
//!   friction pyramid's edges ([`grf`]): friction (μ = 0.8) holds by construction, and the
//!   coefficients' non-negativity, the stance minimum and the vertical limit are plain bounds; a foot in
//!   flight has no force variable at all;
//! * in stance, the foot-height band and no-slip ([`FootBandBlock`], [`NoSlipBlock`]) and the vertical
//!   limit's sum ([`GrfLimitBlock`]), inequalities on functions of the states that bounds cannot express:
//!   one-sided quadratic penalties, each written as a smooth residual against a slack variable whose
//!   bounds are the allowed interval (ARCHITECTURE.md says why and what they leave).
//!
//! [`build`] assembles the physics problem of a trial (with the measurement blocks and the pose prior
//! of the kinematic FTE), [`solve`] runs it and reads torques, forces, the EOM residual and the cost per
//! term back; [`schedule`] holds the contact schedule (detected or read from a contact file).

// Index loops over frames, coordinates and feet mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

pub mod blocks;
pub mod grf;
pub mod problem;
pub mod schedule;
pub mod solve;

pub use blocks::{
    slack_start, ComPoints, EomBlock, FootBandBlock, GrfLimitBlock, NewtonBlock, NoSlipBlock,
    SmoothnessBlock, TorqueBlock,
};
pub use problem::{build, PhysicsOptions, PhysicsProblem};
pub use schedule::{estimate_ground, read_contacts, Schedule};
pub use solve::{newton_residuals, newton_rms_bw, solve, solve_with_callback, PhysicsSolution};

/// Errors of the physics stage.
#[derive(Debug, thiserror::Error)]
pub enum PhysicsError {
    /// The skeleton cannot carry dynamics, has no feet or motors, or a state is invalid.
    #[error(transparent)]
    Dynamics(#[from] acinonyx_dynamics::DynamicsError),
    /// The estimation input or prior is unusable.
    #[error(transparent)]
    Fte(#[from] acinonyx_fte::FteError),
    /// Anything else, said in a sentence.
    #[error("{0}")]
    Invalid(String),
}

/// Result with [`PhysicsError`].
pub type Result<T> = std::result::Result<T, PhysicsError>;
