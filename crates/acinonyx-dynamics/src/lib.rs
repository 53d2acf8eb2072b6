//! # acinonyx-dynamics
//!
//! Rigid-body dynamics of a skeleton in its own generalised coordinates, for any skeleton file whose links
//! carry `mass`, `com` and `inertia` ([`Dynamics::new`] says which link lacks what):
//!
//! * total mass, mass-weighted centre of mass and its velocity ([`com`]);
//! * inverse dynamics Q = M(q) q̈ + C(q, q̇) + G(q), the mass matrix, the bias and gravity terms
//!   ([`eom`]), gravity 9.81 m/s² along world −z;
//! * motors: torque degrees of freedom between two links (the skeleton file's `[[motors]]`), as the
//!   generalised-force map B(q); feet: contact points (`[[feet]]`) with positions, velocities and Jacobians;
//! * the residual of the equations of motion of one frame, r = M q̈ + C + G − B τ − Σ J_footᵀ F, with its
//!   exact derivatives with respect to q, q̇, q̈, τ and F, for use as a least-squares residual block
//!   ([`Dynamics::eom_jacobian`], [`stencil`] for the finite-difference states of a frame window);
//! * the monocular paper's contact detection ([`contacts`]) and the `acinonyx contacts` command ([`cli`]).
//!
//! The derivatives come from the skeleton's own forward kinematics evaluated in dual numbers (see
//! [`kinematics`](crate) in ARCHITECTURE.md): whatever the joints — constraint-solved hinge angles of the
//! paper's Euler-difference cheetah included — the map q → link poses is all the dynamics needs.

// Index loops over 3-vectors and derivative slots mirror the formulas they implement.
#![allow(clippy::needless_range_loop)]

mod analytic;
pub mod cli;
pub mod com;
pub mod contacts;
pub mod eom;
mod error;
mod kinematics;
mod model;
pub mod stencil;

pub use cli::{run_contacts, ContactsArgs};
pub use com::ComTrajectory;
pub use eom::{EomJacobian, FootState};
pub use error::{DynamicsError, Result};
pub use model::{Derivatives, Dynamics, TorqueModel, GRAVITY, MAX_PATH_COORDS};
pub use stencil::Stencil;
