//! # acinonyx-solver
//!
//! A sparse, bound-constrained Levenberg–Marquardt solver for robust nonlinear least squares, with the
//! vocabulary of Ceres:
//!
//! * **parameter blocks** — contiguous groups of unknowns (here: one frame's generalised coordinates),
//!   each with optional lower/upper bounds per entry;
//! * **residual blocks** — a [`CostFunction`] (residuals and their Jacobians with respect to the blocks
//!   it reads), an optional [`LossFunction`], and a `term` label used to report the cost per term;
//! * the objective `F(x) = Σ_blocks Σ_i ρ(r_i²)`, with `ρ(s) = s` when a block has no loss. The loss is
//!   applied to each scalar residual (AcinoSet applies its redescending loss per pixel coordinate).
//!
//! Each iteration assembles the Gauss–Newton normal equations `H δ = −g` (robust losses enter through
//! their curvature weight — iteratively reweighted least squares with the exact gradient) into a sparse
//! matrix whose pattern follows from which parameter blocks share a residual block. The pattern, and
//! therefore faer's symbolic Cholesky factorisation, is computed once and reused; only the numeric
//! factorisation runs per iteration. Bounds are handled inside the step by an active set (variables at a
//! bound whose gradient points outwards are held) plus projection of the trial point onto the box; the
//! step is accepted on the true objective (trust-region ratio), so the robust weights never make the
//! solver accept an increase. Residual blocks are evaluated in parallel (rayon) but assembled
//! sequentially in block order, so results are bit-identical run to run. Linear blocks without a loss
//! ([`CostFunction::is_linear`]) contribute a constant `JᵀJ`, assembled once per solve.
//!
//! At a solution, [`Problem::covariance_blocks`] gives the parameter blocks' Gauss–Newton covariance
//! (the band of the normal matrix's inverse by selected inversion; see the `covariance` module).

mod check;
mod cost_function;
mod covariance;
mod lm;
mod loss;
mod normal_equations;
mod pattern;
mod problem;
mod step;
#[cfg(test)]
mod test_costs;

pub use check::check_jacobians;
pub use cost_function::CostFunction;
pub use covariance::{CovarianceError, CovarianceOptions};
pub use lm::{IterationInfo, SolverOptions, Summary, Termination, Timing};
pub use loss::{CauchyLoss, LossFunction, LossValue, RedescendingLoss};
pub use problem::{ParameterBlock, Problem};
