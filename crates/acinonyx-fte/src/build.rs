//! The FTE problem: one bounded parameter block per frame, a measurement residual block per frame, the
//! constant-acceleration model and, with one camera, the no-side-slip term.

use crate::encoder::{
    EncoderMeasurement, EncoderMotion, EncoderRefinement, TurningCamera, TurningFrameMeasurements,
};
use crate::problem::{
    ConstantAcceleration, FrameMeasurements, GroundContact, Obs, SideSlip, SparseRows,
};
use crate::zero_pose::zero_pose;
use crate::{FteError, Input, Options};
use acinonyx_solver::{LossFunction, Problem};
use std::sync::Arc;

pub(crate) fn add_model(p: &mut Problem, input: &Input, blocks: &[usize]) -> Result<(), FteError> {
    let (rows, sigma) = input
        .skeleton
        .model_map()
        .map_err(|e| FteError::Input(e.to_string()))?;
    let (rows, sigma) = (Arc::new(SparseRows::from_dense(&rows)), Arc::new(sigma));
    for n in 3..blocks.len() {
        p.add_residual_block(
            "model",
            Box::new(ConstantAcceleration {
                fps2: input.fps * input.fps,
                rows: rows.clone(),
                sigma: sigma.clone(),
            }),
            None,
            &[blocks[n - 3], blocks[n - 2], blocks[n - 1], blocks[n]],
        );
    }
    Ok(())
}

/// A built FTE problem: the solver problem plus the bookkeeping to read results back.
pub struct FteProblem {
    /// The solver problem (add further residual blocks, e.g. priors, before solving).
    pub problem: Problem,
    /// Parameter block of each frame.
    pub blocks: Vec<usize>,
    /// Observations used.
    pub used: usize,
    /// Observations below the threshold.
    pub dropped: usize,
}

/// Build the FTE problem from initial coordinates.
pub fn build(input: &Input, opts: &Options, q0: &[Vec<f64>]) -> Result<FteProblem, FteError> {
    Ok(build_with_encoders(input, opts, q0, None)?.0)
}

/// The angle blocks of `--refine-encoder`: per camera of the input, `None` for a fixed camera (or with
/// the refinement off), else the parameter block of its encoder angle at each input frame.
pub type EncoderBlocks = Vec<Option<Vec<usize>>>;

/// [`build`], and with `refine` the encoder angle of each frame of each camera on a motor
/// ([`Input::turning`]) as a parameter block ([`crate::encoder`]): an [`EncoderMeasurement`] on every frame
/// with a logged angle, an [`EncoderMotion`] over every four consecutive frames, and the frames'
/// reprojections as [`TurningFrameMeasurements`]. Without `refine`, or without a turning camera, the
/// blocks are `None` and the problem is [`build`]'s.
pub fn build_with_encoders(
    input: &Input,
    opts: &Options,
    q0: &[Vec<f64>],
    refine: Option<&EncoderRefinement>,
) -> Result<(FteProblem, EncoderBlocks), FteError> {
    input.validate()?;
    let sk = &input.skeleton;
    let mut p = Problem::new();
    let (lo, hi) = sk.bounds();
    // With the refinement, each frame's angle blocks follow its coordinates, so that the normal matrix
    // stays banded in the natural (time) order.
    let turning: Vec<(usize, &crate::encoder::Turning)> = match refine {
        Some(_) => input
            .turning
            .iter()
            .enumerate()
            .take(input.cameras.len())
            .filter_map(|(c, t)| t.as_ref().map(|t| (c, t)))
            .collect(),
        None => vec![],
    };
    for &(c, t) in &turning {
        if t.angles.len() != input.n_frames() || t.logged.len() != input.n_frames() {
            return Err(FteError::Input(format!(
                "camera {}: encoder angles do not match the frames",
                input.cameras[c].name
            )));
        }
    }
    let mut angle_blocks = vec![vec![]; turning.len()];
    let mut blocks = Vec::with_capacity(q0.len());
    for (f, qf) in q0.iter().enumerate() {
        blocks.push(p.add_parameter_block(qf));
        if f < input.n_frames() {
            for (k, &(_, t)) in turning.iter().enumerate() {
                angle_blocks[k].push(p.add_parameter_block(&[t.angles[f]]));
            }
        }
    }
    for &b in &blocks {
        p.set_bounds(b, &lo, &hi);
    }
    let loss: Arc<dyn LossFunction> = Arc::new(opts.loss);
    let mut enc_blocks: EncoderBlocks = vec![None; input.cameras.len()];
    if let Some(rf) = refine {
        if !(rf.sd_rad.is_finite()
            && rf.sd_rad > 0.0
            && rf.accel_sd.is_finite()
            && rf.accel_sd > 0.0)
        {
            return Err(FteError::Input(format!(
                "encoder refinement: the angle σ ({} rad) and the acceleration σ ({} rad/s²) must be positive",
                rf.sd_rad, rf.accel_sd
            )));
        }
        for (&(c, t), b) in turning.iter().zip(angle_blocks) {
            for (f, &bf) in b.iter().enumerate() {
                if t.logged[f] {
                    p.add_residual_block(
                        "encoder",
                        Box::new(EncoderMeasurement {
                            logged: t.angles[f],
                            sd: rf.sd_rad,
                        }),
                        None,
                        &[bf],
                    );
                }
            }
            for n in 3..b.len() {
                p.add_residual_block(
                    "encoder_motion",
                    Box::new(EncoderMotion {
                        fps2: input.fps * input.fps,
                        sd: rf.accel_sd,
                    }),
                    None,
                    &[b[n - 3], b[n - 2], b[n - 1], b[n]],
                );
            }
            enc_blocks[c] = Some(b);
        }
    }
    let (mut used, mut dropped) = (0, 0);
    for f in 0..input.n_frames() {
        let ext = input.extrinsics(f)?;
        let mut obs = vec![];
        for (c, cam_pts) in input.points.iter().enumerate() {
            for (l, pt) in cam_pts[f].iter().enumerate() {
                match Input::usable(pt, opts.likelihood_threshold) {
                    Some(uv) => obs.push(Obs {
                        camera: c,
                        marker: l,
                        uv,
                        weight: 1.0 / sk.markers[l].sigma_px,
                    }),
                    None if pt.is_some() => dropped += 1,
                    None => {}
                }
            }
        }
        used += obs.len();
        let mut turning = vec![];
        let mut tblocks = vec![blocks[f]];
        for (c, b) in enc_blocks.iter().enumerate() {
            if let (Some(b), Some(Some(t))) = (b, input.turning.get(c)) {
                if obs.iter().any(|o| o.camera == c) {
                    turning.push(TurningCamera {
                        camera: c,
                        zero: t.zero,
                        mount: t.mount,
                    });
                    tblocks.push(b[f]);
                }
            }
        }
        if !turning.is_empty() {
            p.add_residual_block(
                "measurement",
                Box::new(TurningFrameMeasurements {
                    skeleton: sk.clone(),
                    cameras: input.cameras.clone(),
                    extrinsics: ext,
                    turning,
                    obs,
                }),
                Some(loss.clone()),
                &tblocks,
            );
        } else if !obs.is_empty() {
            p.add_residual_block(
                "measurement",
                Box::new(FrameMeasurements {
                    skeleton: sk.clone(),
                    cameras: input.cameras.clone(),
                    extrinsics: ext,
                    obs,
                }),
                Some(loss.clone()),
                &[blocks[f]],
            );
        }
    }
    add_model(&mut p, input, &blocks)?;
    if let (1, Some(sigma)) = (input.cameras.len(), opts.monocular_side_slip) {
        if let (Some(front), Some(back)) =
            (sk.marker_index("neck_base"), sk.marker_index("tail_base"))
        {
            let mid = zero_pose(sk)?.trunk;
            for n in 1..blocks.len().saturating_sub(1) {
                p.add_residual_block(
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
                    &[blocks[n - 1], blocks[n], blocks[n + 1]],
                );
            }
        }
    }
    if let (1, Some((sigma_below, sigma_above))) = (input.cameras.len(), opts.monocular_ground) {
        let feet = feet(sk);
        for &b in &blocks {
            p.add_residual_block(
                "ground",
                Box::new(GroundContact {
                    skeleton: sk.clone(),
                    feet: feet.clone(),
                    ground_z: input.ground_z,
                    sigma_below,
                    sigma_above,
                }),
                None,
                &[b],
            );
        }
    }
    Ok((
        FteProblem {
            problem: p,
            blocks,
            used,
            dropped,
        },
        enc_blocks,
    ))
}

/// The markers that can touch the ground: those within 5 cm of the lowest marker at the zero pose
/// (the paws of a standing animal), whatever the skeleton.
pub(crate) fn feet(sk: &acinonyx_model::Skeleton) -> Vec<usize> {
    let m = sk.markers(&vec![0.0; sk.n_coords()]);
    let low = m.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    (0..m.len()).filter(|&i| m[i][2] <= low + 0.05).collect()
}
