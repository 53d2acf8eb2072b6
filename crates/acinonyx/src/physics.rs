//! `--method physics`: the kinematic solution first (data-driven with a prior, or the kinematic FTE),
//! then the contact schedule (detected on it, or `--contacts FILE`), then the physics stage
//! (`acinonyx-physics`); and the centre of mass every method with a dynamics-capable skeleton reports.

use crate::options::ReconstructOptions;
use crate::run::Progress;
use crate::trial::LoadedTrial;
use acinonyx_dynamics::contacts::{backward_rates, detect_contacts, ContactOptions, FootTracks};
use acinonyx_dynamics::{ComTrajectory, Dynamics};
use acinonyx_physics::{PhysicsOptions, Schedule};
use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use std::sync::Arc;
use std::time::Instant;

/// The kinetics of a physics run, in physical units, at the frames that carry the equations of motion
/// (every frame but the first and the last: q̇ and q̈ are central differences).
#[derive(Clone, Debug)]
pub struct Kinetics {
    /// Torque column names, one per motor axis (`<motor>_<axis>`).
    pub torque_names: Vec<String>,
    /// Foot names.
    pub feet: Vec<String>,
    /// Video frames of the rows.
    pub frames: Vec<i64>,
    /// Torques per row (N·m).
    pub torques: Vec<Vec<f64>>,
    /// `grf[row][foot]`: world-frame force (N).
    pub grf: Vec<Vec<[f64; 3]>>,
    /// `stance[row][foot]`.
    pub stance: Vec<Vec<bool>>,
    /// The contact schedule in the paper's JSON layout.
    pub contacts_json: String,
}

/// The dynamics of a skeleton for `--method physics`: a skeleton without inertial parameters, motors or
/// feet is an error that names what is missing.
pub fn dynamics_for_physics(trial: &LoadedTrial) -> Result<Dynamics> {
    let sk = &trial.skeleton;
    let dy = Dynamics::new(sk).with_context(|| {
        format!(
            "--method physics needs a skeleton with inertial parameters (mass, com, inertia per link); skeleton '{}'",
            sk.name()
        )
    })?;
    dy.require_feet()
        .with_context(|| format!("--method physics: skeleton '{}'", sk.name()))?;
    if dy.n_torques() == 0 {
        bail!(
            "--method physics: skeleton '{}' has no [[motors]] (the joint torques the equations of motion need)",
            sk.name()
        );
    }
    Ok(dy)
}

/// The COM trajectory of a solution, when the skeleton carries inertial parameters (else `None`).
pub fn com_trajectory(trial: &LoadedTrial, q: &[Vec<f64>]) -> Result<Option<ComTrajectory>> {
    match Dynamics::new(&trial.skeleton) {
        Ok(dy) => Ok(Some(dy.com_trajectory(q, trial.fps)?)),
        Err(_) => Ok(None),
    }
}

/// The paper's contact detection on a kinematic solution `q` (rates by backward differences, the
/// paper's implicit-Euler convention), with its quirks, above the ground height `ground`.
pub fn detect_schedule(
    dy: &Dynamics,
    q: &[Vec<f64>],
    frames: &[i64],
    fps: f64,
    ground: f64,
) -> Result<Schedule> {
    let dq = backward_rates(q, fps);
    let names: Vec<String> = dy.skeleton().feet.iter().map(|f| f.name.clone()).collect();
    let nf = names.len();
    let mut tracks = FootTracks {
        names: names.clone(),
        height: vec![Vec::with_capacity(q.len()); nf],
        vz: vec![Vec::with_capacity(q.len()); nf],
    };
    let mut com = Vec::with_capacity(q.len());
    for (qf, v) in q.iter().zip(&dq) {
        com.push(dy.centre_of_mass(qf)?);
        for (i, s) in dy.feet(qf, v)?.iter().enumerate() {
            tracks.height[i].push(s.position[2]);
            tracks.vz[i].push(s.velocity[2]);
        }
    }
    let speed = ComTrajectory::from_positions(com, fps)
        .mean_speed()
        .context("contact detection needs at least two frames")?;
    let opts = ContactOptions {
        ground_height: ground,
        ..Default::default()
    };
    let c = detect_contacts(&tracks, speed, fps, frames[0], &opts);
    Ok(Schedule::new(c, &names, frames, "detected contacts")?)
}

/// The physics run's results handed back to [`crate::reconstruct`].
pub(crate) struct PhysicsRun {
    pub q: Vec<Vec<f64>>,
    pub kinetics: Kinetics,
    pub summary: Value,
}

/// The physics stage from the kinematic solution `q_kin`.
pub(crate) fn physics_stage(
    trial: &LoadedTrial,
    opts: &ReconstructOptions,
    dy: Dynamics,
    schedule_file: Option<Schedule>,
    q_kin: &[Vec<f64>],
    progress: &mut dyn FnMut(&Progress),
) -> Result<PhysicsRun> {
    let t0 = Instant::now();
    let input = &trial.input;
    let frames = &input.frames;
    let (ground, ground_source) =
        match (opts.ground_height, trial.trial.metadata.ground_plane_height) {
            (Some(g), _) => (g, "--ground-height"),
            (None, Some(g)) => (g, "metadata.json"),
            (None, None) => (
                acinonyx_physics::estimate_ground(&dy, q_kin)?,
                "estimated: median over feet of each foot's lowest point in the kinematic solution",
            ),
        };
    let (schedule, contacts_source) = match schedule_file {
        Some(s) => (s, opts.contacts.as_ref().map(|p| p.display().to_string())),
        None => (
            detect_schedule(&dy, q_kin, frames, input.fps, ground)?,
            None,
        ),
    };
    let prior = match &opts.prior {
        Some(p) if !opts.no_pose_prior => Some(
            acinonyx_prior::Prior::read(p)
                .with_context(|| format!("{}: cannot load the prior", p.display()))?,
        ),
        _ => None,
    };
    let fte_opts = acinonyx_fte::Options {
        likelihood_threshold: opts.likelihood,
        ..Default::default()
    };
    let mut popts = PhysicsOptions::default();
    if input.cameras.len() == 1 && opts.side_slip > 0.0 {
        popts.side_slip = Some(opts.side_slip);
    }
    if let Some(m) = opts.physics_iterations {
        popts.solver.max_iterations = m;
    }
    if let Some(b) = opts.stance_band {
        popts.height_band = b;
    }
    if let Some(f) = opts.grf_xy_max {
        popts.fxy_max = f;
    }
    let dy = Arc::new(dy);
    let mut pp = acinonyx_physics::build(
        input,
        &fte_opts,
        dy.clone(),
        prior.as_ref(),
        q_kin,
        &schedule,
        ground,
        &popts,
    )?;
    let build_s = t0.elapsed().as_secs_f64();
    let ts = Instant::now();
    let max = popts.solver.max_iterations;
    let sol = acinonyx_physics::solve_with_callback(&mut pp, &popts, input.fps, |it| {
        progress(&Progress {
            iteration: it.iteration + 1,
            max_iterations: max,
            cost: it.cost,
        })
    })?;
    let solve_s = ts.elapsed().as_secs_f64();
    if let Some((f, _)) = sol
        .q
        .iter()
        .enumerate()
        .find(|(_, qf)| qf.iter().any(|v| !v.is_finite()))
    {
        bail!(
            "frame {}: the physics solution has a non-finite coordinate; nothing written",
            frames[f]
        );
    }
    let n = frames.len();
    let feet: Vec<String> = dy.skeleton().feet.iter().map(|f| f.name.clone()).collect();
    let torque_names: Vec<String> = dy
        .skeleton()
        .motors
        .iter()
        .flat_map(|m| {
            m.axes
                .iter()
                .map(move |a| format!("{}_{}", m.name, format!("{a:?}").to_lowercase()))
        })
        .collect();
    let mut k = Kinetics {
        torque_names,
        feet: feet.clone(),
        frames: vec![],
        torques: vec![],
        grf: vec![],
        stance: vec![],
        contacts_json: schedule.contacts.to_json(),
    };
    for (f, &frame) in frames.iter().enumerate().take(n - 1).skip(1) {
        let (Some(t), Some(g)) = (&sol.torques[f], &sol.grf[f]) else {
            continue;
        };
        if t.iter().chain(g.iter().flatten()).any(|v| !v.is_finite()) {
            bail!(
                "frame {frame}: a non-finite torque or force in the physics solution; nothing written"
            );
        }
        k.frames.push(frame);
        k.torques.push(t.clone());
        k.grf.push(g.clone());
        k.stance
            .push((0..feet.len()).map(|ft| schedule.stance[ft][f]).collect());
    }
    // How far the solution leaves the inequalities the penalties hold (stance frames).
    let (mut band_max, mut slip_max, mut fz_excess) = (0.0f64, 0.0f64, 0.0f64);
    for f in 1..n - 1 {
        let dq: Vec<f64> = (0..dy.n_coords())
            .map(|i| 0.5 * input.fps * (sol.q[f + 1][i] - sol.q[f - 1][i]))
            .collect();
        let st = dy.feet(&sol.q[f], &dq)?;
        for (ft, s) in st.iter().enumerate() {
            if !schedule.stance[ft][f] {
                continue;
            }
            band_max = band_max.max((s.position[2] - ground).abs() - popts.height_band);
            slip_max = slip_max.max(s.velocity[0].abs().max(s.velocity[1].abs()) - popts.max_slip);
            if let Some(g) = &sol.grf[f] {
                fz_excess = fz_excess.max(g[ft][2] / dy.body_weight() - popts.fz_max);
            }
        }
    }
    let com = dy.com_trajectory(&sol.q, input.fps)?;
    let newton = acinonyx_physics::newton_residuals(
        dy.total_mass(),
        dy.gravity(),
        &com.position,
        &sol.grf,
        input.fps,
    );
    let newton_rms = acinonyx_physics::newton_rms_bw(&newton, dy.body_weight());
    let s = &sol.summary;
    let summary = json!({
        "total_mass_kg": dy.total_mass(),
        "body_weight_n": dy.body_weight(),
        "ground_height_m": ground,
        "ground_height_source": ground_source,
        "contacts_source": contacts_source.unwrap_or_else(|| "detected on the kinematic solution (monocular-reference §9, paper quirks)".into()),
        "stance_frames_per_foot": feet.iter().zip(schedule.stance_counts()).map(|(f, c)| (f.clone(), json!(c))).collect::<serde_json::Map<_, _>>(),
        "eom_residual_rms_bw": sol.eom_rms_bw,
        "largest_violation": {
            "foot_height_band_m": band_max.max(0.0),
            "no_slip_mps": slip_max.max(0.0),
            "fz_limit_bw": fz_excess.max(0.0),
        },
        "newton_residual_rms_bw": newton_rms,
        "iterations": s.iterations,
        "max_iterations": max,
        "stop_reason": s.termination,
        "initial_cost": s.initial_cost,
        "final_cost": s.final_cost,
        "final_cost_per_term": s.term_costs.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "unknowns": s.num_parameters,
        "residuals": s.num_residuals,
        "build_seconds": build_s,
        "solve_seconds": solve_s,
        "solver_timing": s.timing,
        "solver_log": s.log.iter().map(|i| json!({"iteration": i.iteration, "cost": i.cost, "damping": i.damping, "accepted": i.accepted, "active_bounds": i.active_bounds})).collect::<Vec<_>>(),
        "options": {
            "eom_weight": popts.eom_weight, "torque_weight": popts.torque_weight,
            "smoothness_weight": popts.smoothness_weight, "pose_weight": if prior.is_some() { popts.pose_weight } else { 0.0 },
            "mu": popts.mu, "fz_max_bw": popts.fz_max, "fxy_max_bw": popts.fxy_max, "fz_min_bw": popts.fz_min,
            "height_band_m": popts.height_band, "max_slip_mps": popts.max_slip,
            "side_slip_sigma": popts.side_slip,
        },
    });
    Ok(PhysicsRun {
        q: sol.q,
        kinetics: k,
        summary,
    })
}
