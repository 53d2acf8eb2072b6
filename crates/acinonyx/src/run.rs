//! One reconstruction: the method's solve, the reprojection report and the run's summary.

use crate::options::{Method, ReconstructOptions};
use crate::trial::LoadedTrial;
use acinonyx_fte::{priors, FteProblem, Options};
use acinonyx_solver::{Summary, Termination};
use anyhow::{bail, Context, Result};
use serde_json::{json, Value};
use std::time::Instant;

/// `--mono-headings`: iterations of the full problem each start of the monocular initialisation is
/// given before the lowest objective goes on to convergence.
const HEADING_RACE_ITERATIONS: usize = 20;

/// Progress of a running reconstruction, for a progress bar or a callback.
#[derive(Clone, Debug)]
pub struct Progress {
    /// Iterations done in the current solve.
    pub iteration: usize,
    /// The solve's iteration budget.
    pub max_iterations: usize,
    /// Objective after the latest iteration.
    pub cost: f64,
}

/// The result of [`reconstruct`].
#[derive(Clone, Debug)]
pub struct Reconstruction {
    /// Video frame numbers.
    pub frames: Vec<i64>,
    /// Marker names, in skeleton order.
    pub markers: Vec<String>,
    /// Marker positions per frame (world frame, m); `None` where the method placed no point.
    pub positions: Vec<Vec<Option<[f64; 3]>>>,
    /// Generalised coordinate names (states.csv's columns after `frame`).
    pub coordinates: Vec<String>,
    /// Generalised coordinates per frame (FTE only).
    pub states: Option<Vec<Vec<f64>>>,
    /// Camera names.
    pub cameras: Vec<String>,
    /// Reprojection errors of the used observations: (camera, marker, px).
    pub reprojection: Vec<(usize, usize, f64)>,
    /// Per frame, per marker: the position's covariance `[cxx, cxy, cxz, cyy, cyz, czz]` (m²); `None`
    /// where the method placed no point or the point is not determined.
    pub uncertainty: Vec<Vec<Option<[f64; 6]>>>,
    /// The centre of mass per frame with forward-difference velocities (methods with states, on a
    /// skeleton with inertial parameters).
    pub com: Option<acinonyx_dynamics::ComTrajectory>,
    /// Torques, ground reaction forces and contacts (`--method physics`).
    pub kinetics: Option<crate::physics::Kinetics>,
    /// Everything summary.json holds.
    pub summary: Value,
    /// Cameras as used, stick figure, ground (scene.json; for the report).
    pub scene: acinonyx_report::Scene,
    /// Every used observation's reprojection error by frame (reprojection.csv; for the report).
    pub observations: Vec<acinonyx_report::Observation>,
    /// `--refine-encoder`: encoder_refined.csv (`camera,frame,angle_rad,logged_rad,change_mrad`: the
    /// refined and the logged angle of every frame of every camera on a motor).
    pub encoder_refined: Option<String>,
    /// A skeleton that is not a built-in (a user's file): its TOML (skeleton.toml, so that the output
    /// folder can be evaluated without the original file).
    pub skeleton_toml: Option<String>,
}

/// The result of `--refine-encoder`: the input at the refined angles, and the angles.
struct Refined {
    input: acinonyx_fte::Input,
    angles: Vec<Option<Vec<f64>>>,
}

/// Run the reconstruction `opts.method` on a loaded trial. `progress` is called after every solver
/// iteration.
pub fn reconstruct(
    trial: &LoadedTrial,
    opts: &ReconstructOptions,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Reconstruction> {
    opts.validate()?;
    let t0 = Instant::now();
    let input = &trial.input;
    let skeleton = &trial.skeleton;
    let mut options = Options {
        likelihood_threshold: opts.likelihood,
        monocular_side_slip: (opts.side_slip > 0.0).then_some(opts.side_slip),
        monocular_depth: opts.mono_depth,
        monocular_headings: opts.mono_headings.unwrap_or(opts.prior.is_none()),
        monocular_ground: opts.ground,
        ..Default::default()
    };
    // One camera with the pose prior (and no warm start): the limbs start in the prior's mode.
    let seeded = input.cameras.len() == 1
        && opts.prior.is_some()
        && !opts.no_pose_prior
        && opts.init_states.is_none();
    options.solver.max_iterations = opts
        .max_iterations
        .unwrap_or_else(|| acinonyx_fte::default_max_iterations(input.cameras.len(), seeded));

    let mut kinetics = None;
    let mut refined: Option<Refined> = None;
    let (positions, states, uncertainty, mut summary) = match opts.method {
        Method::Tri => {
            let tri = acinonyx_fte::triangulate(input, opts.likelihood)?;
            let n_none = tri.iter().flatten().filter(|p| p.is_none()).count();
            if n_none == tri.iter().map(Vec::len).sum::<usize>() {
                bail!(
                    "{}: no marker could be triangulated in any frame (fewer than two cameras saw each point above the likelihood threshold {})",
                    trial.trial.dir.display(),
                    opts.likelihood
                );
            }
            let s = json!({"method": "tri", "solve_seconds": t0.elapsed().as_secs_f64(), "untriangulated_marker_frames": n_none});
            let (unc, scale) = crate::uncertainty::triangulation(input, &tri, opts.likelihood)?;
            let mut s = s;
            s["measurement_scale_px"] = json!(scale);
            (tri, None, unc, s)
        }
        Method::Fte => {
            let (q, s, r) = fte_converged(trial, opts, &options, seeded, progress)?;
            refined = r;
            (q.0, Some(q.1), q.2, s)
        }
        Method::Physics => {
            // Every input is checked before the first solve.
            let dy = crate::physics::dynamics_for_physics(trial)?;
            let schedule = match &opts.contacts {
                Some(p) => {
                    let feet: Vec<String> = skeleton.feet.iter().map(|f| f.name.clone()).collect();
                    Some(acinonyx_physics::read_contacts(p, &feet, &input.frames)?)
                }
                None => None,
            };
            // Without a known ground height the physics stage estimates it from the kinematic
            // solution's feet; a floor at an assumed height would bias that estimate towards
            // itself, so the kinematic stage then has none.
            let ground_known =
                opts.ground_height.is_none() && trial.trial.metadata.ground_plane_height.is_some();
            let mut kin_options = options.clone();
            if !ground_known {
                kin_options.monocular_ground = None;
            }
            let (kin, s_kin, _) = fte_converged(trial, opts, &kin_options, seeded, progress)?;
            let run = crate::physics::physics_stage(trial, opts, dy, schedule, &kin.1, progress)?;
            let pos: Vec<Vec<Option<[f64; 3]>>> = run
                .q
                .iter()
                .map(|qf| skeleton.markers(qf).into_iter().map(Some).collect())
                .collect();
            let p = &run.summary;
            let s = json!({
                "method": "physics",
                "total_mass_kg": p["total_mass_kg"],
                "eom_residual_rms_bw": p["eom_residual_rms_bw"],
                "newton_residual_rms_bw": p["newton_residual_rms_bw"],
                "final_cost_per_term": p["final_cost_per_term"],
                "solve_seconds": s_kin["solve_seconds"].as_f64().unwrap_or(0.0) + p["solve_seconds"].as_f64().unwrap_or(0.0),
                "uncertainty_note": "uncertainty.csv is the kinematic stage's",
                "physics": run.summary,
                "kinematic_stage": s_kin,
            });
            kinetics = Some(run.kinetics);
            (pos, Some(run.q), kin.2, s)
        }
    };
    let com = match &states {
        Some(q) => crate::physics::com_trajectory(trial, q)?,
        None => None,
    };
    if let Some(c) = &com {
        let obj = summary.as_object_mut().expect("summary is an object");
        if !obj.contains_key("total_mass_kg") {
            if let Ok(dy) = acinonyx_dynamics::Dynamics::new(skeleton) {
                obj.insert("total_mass_kg".into(), json!(dy.total_mass()));
            }
        }
        let _ = c;
    }
    // With --refine-encoder, the reprojections, the report and the scene are those at the refined angles.
    let encoder_refined = refined
        .as_ref()
        .map(|r| encoder_refined_csv(input, &trial.trial.cameras, &r.angles));
    let input = refined.as_ref().map_or(input, |r| &r.input);
    let uncertainty_summary = crate::uncertainty::summary(input, &positions, &uncertainty)?;

    // Reprojection statistics on the observations that pass the threshold.
    let full_pos: Vec<Vec<[f64; 3]>> = positions
        .iter()
        .map(|r| r.iter().map(|p| p.unwrap_or([f64::NAN; 3])).collect())
        .collect();
    let errs: Vec<(usize, usize, f64)> =
        acinonyx_fte::reprojection_errors(input, &full_pos, opts.likelihood)?
            .into_iter()
            .filter(|e| e.2.is_finite())
            .collect();
    let cameras = trial.trial.cameras.clone();
    let all: Vec<f64> = errs.iter().map(|e| e.2).collect();
    let per_cam: serde_json::Map<String, Value> = cameras
        .iter()
        .enumerate()
        .map(|(c, name)| {
            let v: Vec<f64> = errs.iter().filter(|e| e.0 == c).map(|e| e.2).collect();
            let stats = acinonyx_fte::stats(&v).map_or(
                json!(null),
                |(m, mean, p90)| json!({"median": m, "mean": mean, "p90": p90, "n": v.len()}),
            );
            (name.clone(), stats)
        })
        .collect();
    let reproj = match acinonyx_fte::stats(&all) {
        Some((med, mean, p90)) => {
            json!({"median": med, "mean": mean, "p90": p90, "n": all.len(), "per_camera": per_cam})
        }
        None => json!({"median": null, "mean": null, "p90": null, "n": 0, "per_camera": per_cam}),
    };
    let frames = input.frames.clone();
    let observations = crate::report::observations(input, &positions, opts.likelihood);
    let obj = summary.as_object_mut().expect("summary is an object");
    obj.insert("trial".into(), json!(trial.trial.dir.display().to_string()));
    obj.insert("skeleton".into(), json!(skeleton.name()));
    let user_skeleton = !acinonyx_model::BUILTIN_NAMES.contains(&skeleton.name());
    if user_skeleton {
        obj.insert("skeleton_file".into(), json!("skeleton.toml"));
    }
    obj.insert("animal".into(), json!(trial.animal));
    obj.insert("cameras".into(), json!(cameras));
    obj.insert(
        "frames".into(),
        json!({"start": trial.start, "end": trial.end, "count": frames.len()}),
    );
    obj.insert("fps".into(), json!(trial.fps));
    obj.insert("likelihood_threshold".into(), json!(opts.likelihood));
    obj.insert("reprojection_px".into(), reproj);
    obj.insert("uncertainty".into(), uncertainty_summary);
    obj.insert("load_seconds".into(), json!(trial.load_seconds));
    obj.insert(
        "total_seconds".into(),
        json!(trial.load_seconds + t0.elapsed().as_secs_f64()),
    );
    Ok(Reconstruction {
        frames,
        markers: skeleton
            .marker_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        positions,
        coordinates: skeleton
            .coord_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        states,
        cameras,
        reprojection: errs,
        uncertainty,
        com,
        kinetics,
        summary,
        scene: crate::report::scene(input),
        observations,
        encoder_refined,
        skeleton_toml: user_skeleton.then(|| skeleton.to_toml()),
    })
}

/// encoder_refined.csv: per camera on a motor and frame, the refined and the logged angle (rad) and
/// their difference (mrad).
fn encoder_refined_csv(
    logged: &acinonyx_fte::Input,
    names: &[String],
    angles: &[Option<Vec<f64>>],
) -> String {
    let mut out = String::from("camera,frame,angle_rad,logged_rad,change_mrad\n");
    for (c, a) in angles.iter().enumerate() {
        let (Some(a), Some(Some(t))) = (a, logged.turning.get(c)) else {
            continue;
        };
        for (f, (&r, &l)) in a.iter().zip(&t.angles).enumerate() {
            out.push_str(&format!(
                "{},{},{:.9},{:.9},{:.4}\n",
                names[c],
                logged.frames[f],
                r,
                l,
                (r - l) * 1e3
            ));
        }
    }
    out
}

/// summary.json's `encoder_refinement`: the settings and per camera the refined angles' change from the
/// logged ones over the frames with a logged angle (mrad).
fn encoder_summary(
    logged: &acinonyx_fte::Input,
    names: &[String],
    angles: &[Option<Vec<f64>>],
    r: &acinonyx_fte::encoder::EncoderRefinement,
) -> Value {
    let mut cams = serde_json::Map::new();
    for (c, a) in angles.iter().enumerate() {
        let (Some(a), Some(Some(t))) = (a, logged.turning.get(c)) else {
            continue;
        };
        let d: Vec<f64> = a
            .iter()
            .zip(&t.angles)
            .zip(&t.logged)
            .filter(|(_, &l)| l)
            .map(|((r, l), _)| (r - l) * 1e3)
            .collect();
        let n = d.len().max(1) as f64;
        cams.insert(
            names[c].clone(),
            json!({
                "frames": d.len(),
                "mean_change_mrad": d.iter().sum::<f64>() / n,
                "rms_change_mrad": (d.iter().map(|v| v * v).sum::<f64>() / n).sqrt(),
                "max_abs_change_mrad": d.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            }),
        );
    }
    json!({
        "encoder_sd_mrad": r.sd_rad * 1e3,
        "encoder_accel_sd_rad_s2": r.accel_sd,
        "cameras": cams,
        "file": "encoder_refined.csv",
    })
}

type FteResult = (
    (
        Vec<Vec<Option<[f64; 3]>>>,
        Vec<Vec<f64>>,
        Vec<Vec<Option<[f64; 6]>>>,
    ),
    Value,
    Option<Refined>,
);

/// A solve that stopped without a solution is an error naming why.
fn check_solved(s: &Summary, what: &str) -> Result<()> {
    let why = match s.termination {
        Termination::InvalidStart => Some(
            "the starting point is outside the cost's domain (a non-finite residual: look for absurd values in the 2-D points, the calibration or --init-states)",
        ),
        Termination::NumericalFailure => Some("a Jacobian or gradient became non-finite"),
        _ if !s.final_cost.is_finite() => Some("the objective is not finite"),
        _ => None,
    };
    match why {
        Some(why) => bail!("{what} did not run: {why}; nothing written"),
        None => Ok(()),
    }
}

/// [`fte`], with one more try for a single camera whose heading race is off by default only (with a
/// prior, `--mono-headings` not given): a solve that stops at the iteration cap has not converged from
/// the initialisation's start, which can leave the body at twice its depth with every reprojection in
/// the robust loss's flat tail. The heading race then runs as with `--mono-headings on`, and the lower
/// objective is kept (summary.json's `capped_start_race` says which).
fn fte_converged(
    trial: &LoadedTrial,
    opts: &ReconstructOptions,
    options: &Options,
    seeded: bool,
    progress: &mut dyn FnMut(&Progress),
) -> Result<FteResult> {
    let first = fte(trial, opts, options, seeded, progress)?;
    let capped = first.1["stop_reason"] == json!(Termination::MaxIterations);
    if !capped
        || opts.mono_headings.is_some()
        || options.monocular_headings
        || trial.input.cameras.len() != 1
        || opts.init_states.is_some()
    {
        return Ok(first);
    }
    let raced_options = Options {
        monocular_headings: true,
        ..options.clone()
    };
    let second = fte(trial, opts, &raced_options, seeded, progress)?;
    let cost = |r: &FteResult| r.1["final_cost"].as_f64().unwrap_or(f64::INFINITY);
    let (own, raced) = (cost(&first), cost(&second));
    let note = json!({
        "why": "the initialisation's own start stopped at the iteration cap",
        "own_start_final_cost": own,
        "own_start_iterations": first.1["iterations"],
        "raced_final_cost": raced,
        "kept": if raced < own { "raced" } else { "own start" },
    });
    let mut kept = if raced < own { second } else { first };
    kept.1["capped_start_race"] = note;
    Ok(kept)
}

fn fte(
    trial: &LoadedTrial,
    opts: &ReconstructOptions,
    options: &Options,
    seeded: bool,
    progress: &mut dyn FnMut(&Progress),
) -> Result<FteResult> {
    let t0 = Instant::now();
    let input = &trial.input;
    let skeleton = &trial.skeleton;
    let refine = opts.refine_encoder.as_ref();
    // The monocular ground term is a second stage: the problem is solved without it first, then with
    // it from that solution. The start's depth can put the feet metres below the plane, and the term
    // then drags the solve into another basin (on the generalisation benchmark's oblique trials the
    // one-stage solve ended metres off where the staged one does not).
    let staged_ground = input.cameras.len() == 1 && options.monocular_ground.is_some();
    let first_stage;
    let full_options = options;
    let options: &Options = if staged_ground {
        first_stage = Options {
            monocular_ground: None,
            ..options.clone()
        };
        &first_stage
    } else {
        options
    };
    if refine.is_some() {
        if input.cameras.len() < 2 {
            bail!("--refine-encoder needs at least two cameras (one camera cannot tell a turn of the camera from a move of the subject)");
        }
        if !input.turning.iter().any(Option::is_some) {
            bail!(
                "{}: --refine-encoder: no camera of the trial is on a motor (no encoder/<camera>.csv)",
                trial.trial.dir.display()
            );
        }
    }
    // With --mono-headings, every start of the monocular initialisation (its own start first).
    let mut candidates = vec![];
    let (q0, init_summary) = match &opts.init_states {
        Some(p) => (
            crate::states::read_states(p, skeleton, &input.frames)?,
            None,
        ),
        None if options.monocular_headings && input.cameras.len() == 1 => {
            candidates = acinonyx_fte::initial_candidates(input, options)?;
            (candidates[0].clone(), None)
        }
        None => acinonyx_fte::initialise(input, options)?,
    };
    let init_s = t0.elapsed().as_secs_f64();
    let prior = match &opts.prior {
        Some(p) => Some(
            acinonyx_prior::Prior::read(p)
                .with_context(|| format!("{}: cannot load the prior", p.display()))?,
        ),
        None => None,
    };
    let terms = priors::PriorTerms {
        pose: !opts.no_pose_prior,
        motion: !opts.no_motion_prior,
        ..Default::default()
    };
    let add_priors = |fp: &mut FteProblem| -> Result<()> {
        if let Some(prior) = &prior {
            priors::add_priors(fp, skeleton, prior, &terms)?;
        }
        Ok(())
    };
    // One camera cannot place the limbs: start them in the pose prior's mode.
    let mut q0 = q0;
    if let Some(pr) = prior.as_ref().filter(|_| seeded) {
        priors::seed_pose(&mut q0, skeleton, pr)?;
    }
    let (mut fp, mut enc_blocks) = acinonyx_fte::build_with_encoders(input, options, &q0, refine)?;
    if fp.used == 0 {
        bail!(
            "{}: no 2-D point passes the likelihood threshold {} in frames {}..={}: nothing to fit",
            trial.trial.dir.display(),
            opts.likelihood,
            trial.start,
            trial.end
        );
    }
    add_priors(&mut fp)?;
    let mut heading_race = None;
    // With raced starts: the initialisation's own start, solved to convergence from scratch too when
    // another start won the race, so that the kept solution's objective is never above the single
    // start's (and is the single start's solution, bit for bit, when that is kept).
    let mut fallback: Option<FteProblem> = None;
    if candidates.len() > 1 {
        // Each start solved for a few iterations of the full problem; the lowest objective goes on
        // to convergence.
        let race = acinonyx_solver::SolverOptions {
            max_iterations: HEADING_RACE_ITERATIONS,
            ..options.solver.clone()
        };
        let mut costs = vec![];
        let mut raced = vec![];
        for c in &candidates {
            let mut qc = c.clone();
            if let Some(pr) = prior.as_ref().filter(|_| seeded) {
                priors::seed_pose(&mut qc, skeleton, pr)?;
            }
            let mut fc = acinonyx_fte::build(input, options, &qc)?;
            add_priors(&mut fc)?;
            let sc = fc.problem.solve(&race);
            costs.push(if sc.final_cost.is_finite() {
                sc.final_cost
            } else {
                f64::INFINITY
            });
            raced.push(fc);
        }
        let chosen = (1..costs.len()).fold(0, |b, i| if costs[i] < costs[b] { i } else { b });
        // The initialisation's own start is solved afresh (as without the race): alone when it won,
        // beside the winner otherwise.
        if chosen != 0 {
            let winner = raced.swap_remove(chosen);
            fallback = Some(std::mem::replace(&mut fp, winner));
        }
        heading_race = Some(json!({
            "starts": candidates.len(),
            "chosen": chosen,
            "iterations_each": HEADING_RACE_ITERATIONS,
            "costs": costs,
        }));
    }
    let ts = Instant::now();
    let max = options.solver.max_iterations;
    let mut s = fp.problem.solve_with_callback(&options.solver, |it| {
        progress(&Progress {
            iteration: it.iteration + 1,
            max_iterations: max,
            cost: it.cost,
        })
    });
    if let Some(mut f0) = fallback {
        let s0 = f0.problem.solve(&options.solver);
        // Kept unless the winner is strictly lower (a non-finite winner never is).
        let kept_first = !s.final_cost.is_finite()
            || (s0.final_cost.is_finite() && s0.final_cost <= s.final_cost);
        if let Some(h) = heading_race.as_mut() {
            h["first_start_final_cost"] = json!(s0.final_cost);
            h["chosen_final_cost"] = json!(s.final_cost);
            h["kept"] = if kept_first {
                json!(0)
            } else {
                h["chosen"].clone()
            };
        }
        if kept_first {
            fp = f0;
            s = s0;
        }
    }
    check_solved(&s, "the solve")?;
    let block_values = |fp: &FteProblem| -> Vec<Vec<f64>> {
        fp.blocks
            .iter()
            .map(|&b| fp.problem.block(b).to_vec())
            .collect()
    };
    let mut q = block_values(&fp);
    let mut ground_stage = None;
    let options = full_options;
    if staged_ground {
        (fp, enc_blocks) = acinonyx_fte::build_with_encoders(input, options, &q, refine)?;
        add_priors(&mut fp)?;
        // The progress goes on from the first stage's iterations, with the second stage's budget.
        let done = s.iterations;
        let s2 = fp.problem.solve_with_callback(&options.solver, |it| {
            progress(&Progress {
                iteration: done + it.iteration + 1,
                max_iterations: done + max,
                cost: it.cost,
            })
        });
        check_solved(&s2, "the ground stage")?;
        ground_stage = Some(json!({
            "first_stage_iterations": s.iterations,
            "first_stage_stop_reason": s.termination,
            "first_stage_final_cost": s.final_cost,
            "iterations": s2.iterations,
            "stop_reason": s2.termination,
        }));
        // The run's iterations are both stages'; it stopped at the cap if either stage did.
        let first = std::mem::replace(&mut s, s2);
        s.iterations += first.iterations;
        s.accepted_steps += first.accepted_steps;
        if first.termination == Termination::MaxIterations {
            s.termination = Termination::MaxIterations;
        }
        q = block_values(&fp);
    }
    let mut second_pass = None;
    let mut final_input = std::borrow::Cow::Borrowed(input);
    if let Some(px) = opts.outlier_px {
        let pos: Vec<Vec<[f64; 3]>> = q.iter().map(|qf| skeleton.markers(qf)).collect();
        // The outliers are judged at the refined angles; the second solve refines again from the logged ones.
        let at = match refine {
            Some(_) => std::borrow::Cow::Owned(acinonyx_fte::encoder::with_encoder_angles(
                input,
                &acinonyx_fte::encoder::encoder_angles(&fp.problem, &enc_blocks),
            )?),
            None => std::borrow::Cow::Borrowed(input),
        };
        let (mut input2, removed) = acinonyx_fte::without_gross_outliers(&at, &pos, px)?;
        input2.turning = input.turning.clone();
        if refine.is_some() {
            let logged: Vec<Option<Vec<f64>>> = input
                .turning
                .iter()
                .map(|t| t.as_ref().map(|t| t.angles.clone()))
                .collect();
            input2 = acinonyx_fte::encoder::with_encoder_angles(&input2, &logged)?;
        }
        (fp, enc_blocks) = acinonyx_fte::build_with_encoders(&input2, options, &q, refine)?;
        final_input = std::borrow::Cow::Owned(input2);
        if fp.used == 0 {
            bail!("--outlier-px {px}: every 2-D point lies farther than {px} px from the first solution; nothing left to fit");
        }
        add_priors(&mut fp)?;
        let s2 = fp.problem.solve(&options.solver);
        check_solved(&s2, "the second solve (--outlier-px)")?;
        second_pass =
            Some(json!({"outlier_px": px, "removed_points": removed, "iterations": s2.iterations}));
        q = block_values(&fp);
        s = s2;
    }
    if let Some((f, _)) = q
        .iter()
        .enumerate()
        .find(|(_, qf)| qf.iter().any(|v| !v.is_finite()))
    {
        bail!(
            "frame {}: the solution has a non-finite coordinate; nothing written",
            input.frames[f]
        );
    }
    let pos: Vec<Vec<Option<[f64; 3]>>> = q
        .iter()
        .map(|qf| skeleton.markers(qf).into_iter().map(Some).collect())
        .collect();
    let refined = match refine {
        Some(_) => {
            let angles = acinonyx_fte::encoder::encoder_angles(&fp.problem, &enc_blocks);
            if angles.iter().flatten().flatten().any(|v| !v.is_finite()) {
                bail!("--refine-encoder: a refined encoder angle is not finite; nothing written");
            }
            final_input = std::borrow::Cow::Owned(acinonyx_fte::encoder::with_encoder_angles(
                &final_input,
                &angles,
            )?);
            Some(Refined {
                input: acinonyx_fte::encoder::with_encoder_angles(input, &angles)?,
                angles,
            })
        }
        None => None,
    };
    let tu = Instant::now();
    let unc = acinonyx_fte::marker_uncertainty(&fp, &final_input, options)?;
    let uncertainty_seconds = tu.elapsed().as_secs_f64();
    let unc_rows: Vec<Vec<Option<[f64; 6]>>> = unc
        .covariance
        .iter()
        .map(|row| row.iter().map(|c| Some(*c)).collect())
        .collect();
    let (m_model, m_meas) = acinonyx_fte::acinoset_objective(
        refined.as_ref().map_or(input, |r| &r.input),
        &q,
        opts.likelihood,
        &options.loss,
    )?;
    let mut sj = json!({
        "method": "fte",
        "prior": opts.prior.as_ref().map(|p| json!({"file": p.display().to_string(), "pose": !opts.no_pose_prior, "motion": !opts.no_motion_prior})),
        "iterations": s.iterations,
        "max_iterations": max,
        "accepted_steps": s.accepted_steps,
        "stop_reason": s.termination,
        "init_seconds": init_s,
        "init_iterations": init_summary.as_ref().map(|x| x.iterations),
        "solve_seconds": ts.elapsed().as_secs_f64(),
        "solver_timing": s.timing,
        "uncertainty_seconds": uncertainty_seconds,
        "measurement_scale": unc.measurement_scale,
        "final_cost": s.final_cost,
        "initial_cost": s.initial_cost,
        "final_cost_per_term": s.term_costs.iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "acinoset_objective": {"total": m_model + m_meas, "model": m_model, "measurement": m_meas,
            "note": "AcinoSet's cost evaluated on this trajectory: ρ(0) offset of every ignored point included, dx/ddx by backward differences"},
        "observations_used": fp.used,
        "observations_below_threshold": fp.dropped,
        "outlier_pass": second_pass,
        "unknowns": s.num_parameters,
        "residuals": s.num_residuals,
        "solver_log": s.log.iter().map(|i| json!({"iteration": i.iteration, "cost": i.cost, "damping": i.damping, "accepted": i.accepted, "active_bounds": i.active_bounds})).collect::<Vec<_>>(),
    });
    if let Some(h) = heading_race {
        sj["heading_race"] = h;
    }
    if let Some(g) = ground_stage {
        sj["ground_stage"] = g;
    }
    if let (Some(r), Some(rf)) = (&refined, refine) {
        sj["encoder_refinement"] = encoder_summary(input, &trial.trial.cameras, &r.angles, rf);
    }
    Ok(((pos, q, unc_rows), sj, refined))
}
