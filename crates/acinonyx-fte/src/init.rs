//! Initial coordinates from the data alone: with several cameras, robust triangulation, a rigid
//! placement of the zero pose and a robust 3-D fit; with one, [`monocular_init`].

use crate::build::add_model;
use crate::monocular::monocular_init;
use crate::problem::MarkerTargets;
use crate::robust::{median, robust_line};
use crate::zero_pose::{rotz, zero_pose};
use crate::{triangulate_robust, FteError, Input, Options};
use acinonyx_solver::{CauchyLoss, LossFunction, Problem, SolverOptions, Summary};
use std::sync::Arc;

/// Initial coordinates from the data alone (no ground truth): see the crate documentation.
pub fn initialise(
    input: &Input,
    opts: &Options,
) -> Result<(Vec<Vec<f64>>, Option<Summary>), FteError> {
    input.validate()?;
    let sk = &input.skeleton;
    let zp = zero_pose(sk)?;
    let nf = input.n_frames();
    let t: Vec<f64> = input.frames.iter().map(|&f| f as f64).collect();
    let root = sk.root_position();
    if input.cameras.len() >= 2 {
        let tri = triangulate_robust(input, opts.likelihood_threshold, 20.0)?;
        // Track of the per-frame median of triangulated markers → heading from its motion.
        let mut tt = vec![];
        let mut cen = [vec![], vec![], vec![]];
        for (f, row) in tri.iter().enumerate() {
            let pts: Vec<[f64; 3]> = row.iter().flatten().copied().collect();
            if pts.len() >= 3 {
                tt.push(t[f]);
                for k in 0..3 {
                    cen[k].push(median(&mut pts.iter().map(|p| p[k]).collect::<Vec<_>>()).unwrap());
                }
            }
        }
        let lines: Vec<(f64, f64)> = (0..3)
            .map(|k| robust_line(&tt, &cen[k]))
            .collect::<Option<_>>()
            .ok_or_else(|| {
                FteError::Input(
                    "fewer than two frames with triangulated markers: cannot initialise".into(),
                )
            })?;
        let heading = lines[1].1.atan2(lines[0].1);
        let psi = (heading - zp.forward) * zp.yaw.1;
        let mut q = vec![vec![0.0; sk.n_coords()]; nf];
        for f in 0..nf {
            q[f][zp.yaw.0] = psi;
            // Root = median over markers of (X_l − R offset_l); else the line.
            let est: Vec<[f64; 3]> = tri[f]
                .iter()
                .enumerate()
                .filter_map(|(l, x)| {
                    x.map(|x| {
                        let o = rotz(heading - zp.forward, zp.offsets[l]);
                        [x[0] - o[0], x[1] - o[1], x[2] - o[2]]
                    })
                })
                .collect();
            for k in 0..3 {
                let v = if est.len() >= 3 {
                    median(&mut est.iter().map(|p| p[k]).collect::<Vec<_>>()).unwrap()
                } else {
                    let o = rotz(heading - zp.forward, [0.0; 3]);
                    lines[k].0 + lines[k].1 * t[f] - o[k]
                };
                q[f][root[k].index] = v * root[k].sign;
            }
        }
        // Robust 3-D fit of the skeleton to the triangulated markers with the motion model.
        let mut p = Problem::new();
        let (lo, hi) = sk.bounds();
        let blocks: Vec<usize> = q.iter().map(|qf| p.add_parameter_block(qf)).collect();
        for &b in &blocks {
            p.set_bounds(b, &lo, &hi);
        }
        let loss: Arc<dyn LossFunction> = Arc::new(CauchyLoss { scale: 1.0 });
        for (f, row) in tri.iter().enumerate() {
            let targets: Vec<(usize, [f64; 3])> = row
                .iter()
                .enumerate()
                .filter_map(|(l, x)| x.map(|x| (l, x)))
                .collect();
            if !targets.is_empty() {
                p.add_residual_block(
                    "targets",
                    Box::new(MarkerTargets {
                        skeleton: sk.clone(),
                        targets,
                        scale: 0.02,
                    }),
                    Some(loss.clone()),
                    &[blocks[f]],
                );
            }
        }
        add_model(&mut p, input, &blocks)?;
        let s = p.solve(&SolverOptions {
            max_iterations: 30,
            function_tolerance: 1e-4,
            ..Default::default()
        });
        let q = blocks.iter().map(|&b| p.block(b).to_vec()).collect();
        Ok((q, Some(s)))
    } else {
        Ok((monocular_init(input, opts, &zp, &t)?, None))
    }
}

/// The starts a caller may solve the full problem from, [`initialise`]'s first: with one camera and
/// [`Options::monocular_headings`], one per start of the monocular initialisation's rigid-trunk fit
/// (the image motion's path and its mirror image, then the paths at the depths of the headings around
/// the line of sight, each group ordered by that fit's objective); otherwise only [`initialise`]'s.
pub fn initial_candidates(input: &Input, opts: &Options) -> Result<Vec<Vec<Vec<f64>>>, FteError> {
    if input.cameras.len() == 1 && opts.monocular_headings {
        input.validate()?;
        let sk = &input.skeleton;
        let zp = zero_pose(sk)?;
        let t: Vec<f64> = input.frames.iter().map(|&f| f as f64).collect();
        let starts = crate::monocular::monocular_starts(input, opts, &zp, &t)?;
        Ok(starts.into_iter().map(|(_, q)| q).collect())
    } else {
        Ok(vec![initialise(input, opts)?.0])
    }
}
