//! Solve a built physics problem and read the kinetics back in physical units.

use crate::grf::force;
use crate::problem::{PhysicsOptions, PhysicsProblem};
use crate::{PhysicsError, Result};
use acinonyx_solver::{Summary, Termination};

/// The physics stage's result.
#[derive(Clone, Debug)]
pub struct PhysicsSolution {
    /// Generalised coordinates per frame.
    pub q: Vec<Vec<f64>>,
    /// Joint torques per frame (N·m, one per motor axis); `None` at the first and last frame.
    pub torques: Vec<Option<Vec<f64>>>,
    /// `grf[frame][foot]`: world force (N); zero in flight; `None` at the first and last frame.
    pub grf: Vec<Option<Vec<[f64; 3]>>>,
    /// Per EOM frame (1..n−2): the EOM residual r (N or N·m per coordinate).
    pub eom_residual: Vec<Option<Vec<f64>>>,
    /// RMS of r/(m g) over every coordinate of the EOM frames.
    pub eom_rms_bw: f64,
    /// The solver's summary (cost per term in `term_costs`).
    pub summary: Summary,
}

/// Solves `pp` from its current values and reads back coordinates, torques (N·m) and forces (N).
pub fn solve(mut pp: PhysicsProblem, opts: &PhysicsOptions, fps: f64) -> Result<PhysicsSolution> {
    solve_with_callback(&mut pp, opts, fps, |_| {})
}

/// [`solve`] with a callback after every iteration (for progress).
pub fn solve_with_callback(
    pp: &mut PhysicsProblem,
    opts: &PhysicsOptions,
    fps: f64,
    callback: impl FnMut(&acinonyx_solver::IterationInfo),
) -> Result<PhysicsSolution> {
    let summary = pp.problem.solve_with_callback(&opts.solver, callback);
    match summary.termination {
        Termination::InvalidStart => {
            return Err(PhysicsError::Invalid(
                "the physics solve did not run: the starting point is outside the cost's domain"
                    .into(),
            ))
        }
        Termination::NumericalFailure => {
            return Err(PhysicsError::Invalid(
                "the physics solve did not run: a Jacobian or gradient became non-finite".into(),
            ))
        }
        _ if !summary.final_cost.is_finite() => {
            return Err(PhysicsError::Invalid(
                "the physics objective is not finite".into(),
            ))
        }
        _ => {}
    }
    let dy = pp.dynamics.clone();
    let bw = dy.body_weight();
    let n = pp.q_blocks.len();
    let q: Vec<Vec<f64>> = pp
        .q_blocks
        .iter()
        .map(|&b| pp.problem.block(b).to_vec())
        .collect();
    let mut torques = vec![None; n];
    let mut grf = vec![None; n];
    let mut eom_residual = vec![None; n];
    let (mut ss, mut cnt) = (0.0, 0usize);
    for f in 1..n - 1 {
        let tau: Vec<f64> = pp
            .problem
            .block(pp.tau_blocks[f].expect("EOM frame"))
            .iter()
            .map(|t| t * bw)
            .collect();
        let feet: Vec<[f64; 3]> = pp.grf_blocks[f]
            .iter()
            .map(|b| match b {
                Some(b) => force(opts.mu, pp.problem.block(*b)).map(|v| v * bw),
                None => [0.0; 3],
            })
            .collect();
        let forces: Vec<f64> = feet.iter().flatten().copied().collect();
        let [qn, dq, ddq] = opts.stencil.states([&q[f - 1], &q[f], &q[f + 1]], fps);
        let r = dy.eom_residual(&qn, &dq, &ddq, &tau, &forces)?;
        for v in &r {
            ss += (v / bw).powi(2);
            cnt += 1;
        }
        torques[f] = Some(tau);
        grf[f] = Some(feet);
        eom_residual[f] = Some(r);
    }
    let eom_rms_bw = (ss / cnt.max(1) as f64).sqrt();
    Ok(PhysicsSolution {
        q,
        torques,
        grf,
        eom_residual,
        eom_rms_bw,
        summary,
    })
}

/// Newton's second law of the whole body at every inner frame: `m·a_COM − Σ F − m g` (N) with a_COM
/// by central differences of the COM positions `com` (m) at `fps`; `None` at the ends or where a
/// frame has no forces.
pub fn newton_residuals(
    mass: f64,
    gravity: f64,
    com: &[[f64; 3]],
    grf: &[Option<Vec<[f64; 3]>>],
    fps: f64,
) -> Vec<Option<[f64; 3]>> {
    let n = com.len();
    (0..n)
        .map(|k| {
            if k == 0 || k + 1 >= n {
                return None;
            }
            let g = grf.get(k)?.as_ref()?;
            let mut r = [0.0; 3];
            for c in 0..3 {
                let a = (com[k + 1][c] - 2.0 * com[k][c] + com[k - 1][c]) * fps * fps;
                let sum: f64 = g.iter().map(|f| f[c]).sum();
                r[c] = mass * a - sum + if c == 2 { mass * gravity } else { 0.0 };
            }
            Some(r)
        })
        .collect()
}

/// RMS over frames of ‖m·a_COM − ΣF − m g‖ in body weights (see [`newton_residuals`]); `None` without
/// inner frames.
pub fn newton_rms_bw(residuals: &[Option<[f64; 3]>], body_weight: f64) -> Option<f64> {
    let v: Vec<f64> = residuals
        .iter()
        .flatten()
        .map(|r| (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) / (body_weight * body_weight))
        .collect();
    (!v.is_empty()).then(|| (v.iter().sum::<f64>() / v.len() as f64).sqrt())
}
