//! The physics problem of a trial: parameter blocks, bounds and residual blocks, with the paper's
//! weights (monocular-reference.md §7) as defaults.

use crate::blocks::{
    slack_start, ComPoints, EomBlock, FootBandBlock, GrfLimitBlock, NewtonBlock, NoSlipBlock,
    SmoothnessBlock, TorqueBlock,
};
use crate::grf::EDGES;
use crate::schedule::Schedule;
use crate::{PhysicsError, Result};
use acinonyx_dynamics::{Dynamics, Stencil};
use acinonyx_fte::problem::{FrameMeasurements, Obs, SideSlip};
use acinonyx_fte::{FteProblem, Input};
use acinonyx_prior::Prior;
use acinonyx_solver::{LossFunction, Problem, SolverOptions};
use std::sync::Arc;

/// Settings of the physics stage. The defaults are the paper's (monocular-reference.md §7–§8) where it
/// has one; the penalty weights of the inequalities are ours.
#[derive(Clone, Debug)]
pub struct PhysicsOptions {
    /// Weight of Σ w², w = EOM residual / (m g) (the paper: 10⁴).
    pub eom_weight: f64,
    /// Weight of Newton's law of the whole body with the COM acceleration by central differences of the
    /// COM positions, Σ‖(m Δ²c fps² − ΣF − m g)/(m g)‖² (ours; the EOM's weight by default); 0 leaves it out.
    pub newton_weight: f64,
    /// Weight of Σ τ², τ in body weights (the paper: 1).
    pub torque_weight: f64,
    /// Weight of the marker smoothness Σ‖fps²Δ²p‖² times fps² (the paper's 0.1, i.e. 0.1·fps⁻²; on the
    /// four dev trials a larger weight gives a lower MPJPE, BENCHMARKS.md, but no benchmark beyond them
    /// backs another value yet).
    pub smoothness_weight: f64,
    /// Weight of the GMM pose prior (the paper: 1); 0 leaves it out.
    pub pose_weight: f64,
    /// Friction coefficient (the paper: 0.8).
    pub mu: f64,
    /// Largest vertical force per foot (body weights; the paper: 5).
    pub fz_max: f64,
    /// Largest horizontal force along each of the pyramid's four directions, the paper's GRFxy_i
    /// (body weights; the paper: 5, force-plate trials 3): the edge coefficient λ_i ≤ this / μ.
    pub fxy_max: f64,
    /// Smallest vertical force in stance (body weights; the paper: 0.01).
    pub fz_min: f64,
    /// Foot-height band in stance (m; the paper: ±0.10, force-plate trials ±0.03).
    pub height_band: f64,
    /// Largest horizontal foot speed in stance (m/s; the paper: 1).
    pub max_slip: f64,
    /// Penalty weight of the height band (per m of violation).
    pub band_penalty: f64,
    /// Penalty weight of no-slip (per m/s of violation).
    pub slip_penalty: f64,
    /// Penalty weight of the vertical limit (per body weight of violation).
    pub fz_penalty: f64,
    /// With one camera: σ (m/s) of the kinematic FTE's no-side-slip term (`None`: left out).
    pub side_slip: Option<f64>,
    /// Finite-difference stencil of q̇, q̈.
    pub stencil: Stencil,
    /// Solver settings.
    pub solver: SolverOptions,
}

impl Default for PhysicsOptions {
    fn default() -> Self {
        PhysicsOptions {
            eom_weight: 1e4,
            newton_weight: 1e4,
            torque_weight: 1.0,
            smoothness_weight: 0.1,
            pose_weight: 1.0,
            mu: 0.8,
            fz_max: 5.0,
            fxy_max: 5.0,
            fz_min: 0.01,
            height_band: 0.10,
            max_slip: 1.0,
            band_penalty: 1e3,
            slip_penalty: 1e2,
            fz_penalty: 1e2,
            side_slip: None,
            stencil: Stencil::Central,
            solver: SolverOptions {
                max_iterations: acinonyx_fte::DEFAULT_MAX_ITERATIONS,
                function_tolerance: 1e-7,
                ..Default::default()
            },
        }
    }
}

/// A built physics problem and where its variables are.
pub struct PhysicsProblem {
    /// The solver problem.
    pub problem: Problem,
    /// Coordinates' parameter block of each frame.
    pub q_blocks: Vec<usize>,
    /// Torques' parameter block of each frame (`None` at the first and last frame, which have no EOM).
    pub tau_blocks: Vec<Option<usize>>,
    /// `grf_blocks[frame][foot]`: edge coefficients of a foot in stance at an EOM frame.
    pub grf_blocks: Vec<Vec<Option<usize>>>,
    /// Observations used by the measurement term.
    pub used: usize,
    /// The dynamics.
    pub dynamics: Arc<Dynamics>,
}

/// Builds the physics problem: per frame the measurement block (all cameras through the robust loss,
/// as the kinematic FTE), the pose prior (with `prior`), and with q̇, q̈ by the stencil the EOM,
/// torque and smoothness blocks; per stance foot and frame the GRF variables with their bounds and, in
/// stance, the foot-height band and no-slip. Starts from `q0` (the kinematic solution), zero torques
/// and each stance frame's weight shared among the feet on the ground.
#[allow(clippy::too_many_arguments)]
pub fn build(
    input: &Input,
    fte: &acinonyx_fte::Options,
    dynamics: Arc<Dynamics>,
    prior: Option<&Prior>,
    q0: &[Vec<f64>],
    schedule: &Schedule,
    ground: f64,
    opts: &PhysicsOptions,
) -> Result<PhysicsProblem> {
    let sk = &input.skeleton;
    let n = input.frames.len();
    if n < 3 {
        return Err(PhysicsError::Invalid(format!(
            "the physics stage needs at least 3 frames, got {n}"
        )));
    }
    if q0.len() != n {
        return Err(PhysicsError::Invalid(format!(
            "{} initial frames for {n} frames",
            q0.len()
        )));
    }
    dynamics.require_feet()?;
    let nf = dynamics.n_feet();
    if schedule.stance.len() != nf || schedule.stance.iter().any(|s| s.len() != n) {
        return Err(PhysicsError::Invalid(
            "the contact schedule does not cover the trial's feet and frames".into(),
        ));
    }
    let (k, p) = (dynamics.n_torques(), dynamics.n_coords());
    let mut pr = Problem::new();
    let (lo, hi) = sk.bounds();
    let q_blocks: Vec<usize> = q0.iter().map(|qf| pr.add_parameter_block(qf)).collect();
    for &b in &q_blocks {
        pr.set_bounds(b, &lo, &hi);
    }
    let q0_of = |f: usize| q0[f].as_slice();
    // Measurements.
    let loss: Arc<dyn LossFunction> = Arc::new(fte.loss);
    let mut used = 0;
    for f in 0..n {
        let ext = input.extrinsics(f)?;
        let mut obs = vec![];
        for (c, cam_pts) in input.points.iter().enumerate() {
            for (l, pt) in cam_pts[f].iter().enumerate() {
                if let Some(uv) = Input::usable(pt, fte.likelihood_threshold) {
                    obs.push(Obs {
                        camera: c,
                        marker: l,
                        uv,
                        weight: 1.0 / sk.markers[l].sigma_px,
                    });
                }
            }
        }
        used += obs.len();
        if !obs.is_empty() {
            pr.add_residual_block(
                "measurement",
                Box::new(FrameMeasurements {
                    skeleton: sk.clone(),
                    cameras: input.cameras.clone(),
                    extrinsics: ext,
                    obs,
                }),
                Some(loss.clone()),
                &[q_blocks[f]],
            );
        }
    }
    let com_points = if opts.newton_weight > 0.0 {
        Some(Arc::new(ComPoints::new(&dynamics)?))
    } else {
        None
    };
    // Torques and forces at the EOM frames 1..n−2.
    let mut tau_blocks = vec![None; n];
    let mut grf_blocks = vec![vec![None; nf]; n];
    let lam_lo = vec![opts.fz_min / EDGES as f64; EDGES];
    // λ_i ≤ Fz_max follows from Σλ ≤ Fz_max; GRFxy_i = μ λ_i ≤ Fxy_max bounds each edge on its own.
    let lam_hi = vec![opts.fz_max.min(opts.fxy_max / opts.mu); EDGES];
    for f in 1..n - 1 {
        let tb = pr.add_parameter_block(&vec![0.0; k]);
        tau_blocks[f] = Some(tb);
        pr.add_residual_block(
            "torque",
            Box::new(TorqueBlock {
                n: k,
                sqrt_weight: opts.torque_weight.sqrt(),
            }),
            None,
            &[tb],
        );
        let on: Vec<usize> = (0..nf).filter(|&ft| schedule.stance[ft][f]).collect();
        let mut blocks = vec![q_blocks[f - 1], q_blocks[f], q_blocks[f + 1], tb];
        for &ft in &on {
            let share = 1.0 / (on.len() * EDGES) as f64;
            let b = pr.add_parameter_block(&[share; EDGES]);
            pr.set_bounds(b, &lam_lo, &lam_hi);
            grf_blocks[f][ft] = Some(b);
            blocks.push(b);
            let slack =
                pr.add_parameter_block(&[slack_start(share * EDGES as f64, 0.0, opts.fz_max)]);
            pr.set_bounds(slack, &[0.0], &[opts.fz_max]);
            pr.add_residual_block(
                "grf_limit",
                Box::new(GrfLimitBlock {
                    weight: opts.fz_penalty,
                }),
                None,
                &[b, slack],
            );
        }
        if let Some(com) = &com_points {
            let mut nb = vec![q_blocks[f - 1], q_blocks[f], q_blocks[f + 1]];
            nb.extend(
                on.iter()
                    .map(|&ft| grf_blocks[f][ft].expect("stance block")),
            );
            pr.add_residual_block(
                "newton",
                Box::new(NewtonBlock {
                    com: com.clone(),
                    gravity: dynamics.gravity(),
                    fps: input.fps,
                    weight: opts.newton_weight.sqrt(),
                    mu: opts.mu,
                    n_stance: on.len(),
                }),
                None,
                &nb,
            );
        }
        pr.add_residual_block(
            "eom",
            Box::new(EomBlock {
                dynamics: dynamics.clone(),
                stencil: opts.stencil,
                fps: input.fps,
                weight: opts.eom_weight.sqrt(),
                mu: opts.mu,
                stance_feet: on.clone(),
            }),
            None,
            &blocks,
        );
        for &ft in &on {
            let block = NoSlipBlock {
                dynamics: dynamics.clone(),
                foot: ft,
                fps: input.fps,
                weight: opts.slip_penalty,
            };
            let window = [q0_of(f - 1), q0_of(f), q0_of(f + 1)];
            let v = block.velocity(window).unwrap_or([0.0; 2]);
            let m = opts.max_slip;
            let slack = pr.add_parameter_block(&v.map(|x| slack_start(x, -m, m)));
            pr.set_bounds(slack, &[-m; 2], &[m; 2]);
            pr.add_residual_block(
                "no_slip",
                Box::new(block),
                None,
                &[q_blocks[f - 1], q_blocks[f], q_blocks[f + 1], slack],
            );
        }
    }
    for f in 0..n {
        for ft in 0..nf {
            if schedule.stance[ft][f] {
                let block = FootBandBlock {
                    dynamics: dynamics.clone(),
                    foot: ft,
                    ground,
                    weight: opts.band_penalty,
                };
                let b = opts.height_band;
                let h = block.height(q0_of(f)).unwrap_or(0.0);
                let slack = pr.add_parameter_block(&[slack_start(h, -b, b)]);
                pr.set_bounds(slack, &[-b], &[b]);
                pr.add_residual_block("foot_height", Box::new(block), None, &[q_blocks[f], slack]);
            }
        }
    }
    if opts.smoothness_weight > 0.0 {
        for f in 0..n - 2 {
            pr.add_residual_block(
                "smoothness",
                Box::new(SmoothnessBlock {
                    skeleton: sk.clone(),
                    fps: input.fps,
                    weight: opts.smoothness_weight / (input.fps * input.fps),
                }),
                None,
                &[q_blocks[f], q_blocks[f + 1], q_blocks[f + 2]],
            );
        }
    }
    let _ = p;
    if let (1, Some(sigma)) = (input.cameras.len(), opts.side_slip) {
        if let (Some(front), Some(back)) =
            (sk.marker_index("neck_base"), sk.marker_index("tail_base"))
        {
            let mid = acinonyx_fte::trunk_marker(sk)?;
            for f in 1..n - 1 {
                pr.add_residual_block(
                    "side_slip",
                    Box::new(SideSlip {
                        skeleton: sk.clone(),
                        front,
                        back,
                        mid,
                        fps: input.fps,
                        sigma,
                    }),
                    None,
                    &[q_blocks[f - 1], q_blocks[f], q_blocks[f + 1]],
                );
            }
        }
    }
    // The pose prior on the coordinates' blocks.
    if let (Some(prior), true) = (prior, opts.pose_weight > 0.0) {
        let mut fp = FteProblem {
            problem: pr,
            blocks: q_blocks.clone(),
            used,
            dropped: 0,
        };
        let terms = acinonyx_fte::priors::PriorTerms {
            pose: true,
            motion: false,
            pose_weight: opts.pose_weight,
            ..Default::default()
        };
        acinonyx_fte::priors::add_priors(&mut fp, sk, prior, &terms)?;
        pr = fp.problem;
    }
    Ok(PhysicsProblem {
        problem: pr,
        q_blocks,
        tau_blocks,
        grf_blocks,
        used,
        dynamics,
    })
}
