//! A whole reconstruction: initialise, build, solve, and its result.

use crate::{build, initialise, FteError, FteProblem, Input, Options};
use acinonyx_solver::Summary;
use std::time::Instant;

/// Result of a reconstruction.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Generalised coordinates per frame.
    pub q: Vec<Vec<f64>>,
    /// Marker positions per frame.
    pub positions: Vec<Vec<[f64; 3]>>,
    /// Summary of the initialisation solve (if any).
    pub init_summary: Option<Summary>,
    /// Summary of the main solve.
    pub summary: Summary,
    /// Seconds spent initialising (triangulation, placement, 3-D fit).
    pub init_seconds: f64,
    /// Number of observations used / left out by the likelihood threshold.
    pub used_observations: usize,
    /// Observations below the likelihood threshold.
    pub dropped_observations: usize,
}

/// Initialise, build and solve. `configure` may add residual blocks (priors) before the solve.
pub fn reconstruct(
    input: &Input,
    opts: &Options,
    configure: impl FnOnce(&mut FteProblem),
) -> Result<Solution, FteError> {
    let t0 = Instant::now();
    let (q0, init_summary) = initialise(input, opts)?;
    let init_seconds = t0.elapsed().as_secs_f64();
    let mut fp = build(input, opts, &q0)?;
    configure(&mut fp);
    let summary = fp.problem.solve(&opts.solver);
    let q: Vec<Vec<f64>> = fp
        .blocks
        .iter()
        .map(|&b| fp.problem.block(b).to_vec())
        .collect();
    let positions = q.iter().map(|qf| input.skeleton.markers(qf)).collect();
    Ok(Solution {
        q,
        positions,
        init_summary,
        summary,
        init_seconds,
        used_observations: fp.used,
        dropped_observations: fp.dropped,
    })
}
