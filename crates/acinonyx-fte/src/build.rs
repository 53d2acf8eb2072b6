//! The FTE problem: one bounded parameter block per frame, a measurement residual block per frame, the
//! constant-acceleration model and, with one camera, the no-side-slip term.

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
    input.validate()?;
    let sk = &input.skeleton;
    let mut p = Problem::new();
    let (lo, hi) = sk.bounds();
    let blocks: Vec<usize> = q0.iter().map(|qf| p.add_parameter_block(qf)).collect();
    for &b in &blocks {
        p.set_bounds(b, &lo, &hi);
    }
    let loss: Arc<dyn LossFunction> = Arc::new(opts.loss);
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
        if !obs.is_empty() {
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
    Ok(FteProblem {
        problem: p,
        blocks,
        used,
        dropped,
    })
}

/// The markers that can touch the ground: those within 5 cm of the lowest marker at the zero pose
/// (the paws of a standing animal), whatever the skeleton.
pub(crate) fn feet(sk: &acinonyx_model::Skeleton) -> Vec<usize> {
    let m = sk.markers(&vec![0.0; sk.n_coords()]);
    let low = m.iter().map(|p| p[2]).fold(f64::INFINITY, f64::min);
    (0..m.len()).filter(|&i| m[i][2] <= low + 0.05).collect()
}
