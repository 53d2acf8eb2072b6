//! Triangulation of the 2-D points: AcinoSet's pairwise baseline and the robust multi-view version the
//! initialisation uses.

use crate::{FteError, Input};
use acinonyx_camera::{triangulate_pairwise, Camera, Extrinsics};

/// TRI baseline (AcinoSet): pairwise fisheye DLT of every marker over camera pairs (i, i+1 mod C), mean
/// over pairs; None where no pair saw the marker.
pub fn triangulate(input: &Input, threshold: f64) -> Result<Vec<Vec<Option<[f64; 3]>>>, FteError> {
    input.validate()?;
    let mut out = Vec::with_capacity(input.n_frames());
    for f in 0..input.n_frames() {
        let ext = input.extrinsics(f)?;
        let cams: Vec<(&Camera, &Extrinsics)> = input.cameras.iter().zip(ext.iter()).collect();
        let row = (0..input.skeleton.n_markers())
            .map(|l| {
                let obs: Vec<Option<[f64; 2]>> = (0..cams.len())
                    .map(|c| Input::usable(&input.points[c][f][l], threshold))
                    .collect();
                triangulate_pairwise(&cams, &obs)
            })
            .collect();
        out.push(row);
    }
    Ok(out)
}

/// Robust multi-view triangulation (initialisation): every camera pair proposes a point by DLT; the
/// proposal that reprojects within `inlier_px` in the most cameras wins and is re-triangulated from those
/// inliers. Unlike the pairwise mean of [`triangulate`], one wrong detection cannot drag the point.
pub fn triangulate_robust(
    input: &Input,
    threshold: f64,
    inlier_px: f64,
) -> Result<Vec<Vec<Option<[f64; 3]>>>, FteError> {
    use rayon::prelude::*;
    input.validate()?;
    // Frames in parallel (results in frame order).
    (0..input.n_frames())
        .into_par_iter()
        .map(|f| -> Result<Vec<Option<[f64; 3]>>, FteError> {
            let ext = input.extrinsics(f)?;
            Ok((0..input.skeleton.n_markers())
                .map(|l| {
                    // (camera, pixel, undistorted normalised point): each point is undistorted once.
                    let obs: Vec<(usize, [f64; 2], [f64; 2])> = (0..input.cameras.len())
                        .filter_map(|c| {
                            let uv = Input::usable(&input.points[c][f][l], threshold)?;
                            Some((c, uv, input.cameras[c].undistort(uv)?))
                        })
                        .collect();
                    let inliers = |x: [f64; 3]| -> (Vec<usize>, f64) {
                        let mut v = vec![];
                        let mut err = 0.0;
                        for (k, &(c, uv, _)) in obs.iter().enumerate() {
                            if let Some(p) = input.cameras[c].project(&ext[c], x) {
                                let e = ((p[0] - uv[0]).powi(2) + (p[1] - uv[1]).powi(2)).sqrt();
                                if e < inlier_px {
                                    v.push(k);
                                    err += e;
                                }
                            }
                        }
                        (v, err)
                    };
                    let mut best: Option<(Vec<usize>, f64)> = None;
                    for i in 0..obs.len() {
                        for j in i + 1..obs.len() {
                            let views = [(&ext[obs[i].0], obs[i].2), (&ext[obs[j].0], obs[j].2)];
                            let Some(x) = acinonyx_camera::triangulate_normalised(&views) else {
                                continue;
                            };
                            let (v, e) = inliers(x);
                            let better = match &best {
                                None => v.len() >= 2,
                                Some((bv, be)) => {
                                    v.len() > bv.len() || (v.len() == bv.len() && e < *be)
                                }
                            };
                            if better {
                                best = Some((v, e));
                            }
                        }
                    }
                    let (v, _) = best?;
                    let views: Vec<(&Extrinsics, [f64; 2])> =
                        v.iter().map(|&k| (&ext[obs[k].0], obs[k].2)).collect();
                    acinonyx_camera::triangulate_normalised(&views)
                })
                .collect())
        })
        .collect()
}
