//! Monocular initialisation: depth from the trunk's apparent length, robust straight lines in time, and
//! a rigid-trunk trajectory fit for the heading.

use crate::problem::{ConstantAcceleration, Obs, RigidSideSlip, RigidTrunk, SparseRows};
use crate::robust::robust_line;
use crate::zero_pose::{placed, rotz, ZeroPose};
use crate::{FteError, Input, MonocularDepth, Options, DEFAULT_SIDE_SLIP_SIGMA};
use acinonyx_model::Skeleton;
use acinonyx_solver::{CauchyLoss, LossFunction, Problem, SolverOptions};
use std::sync::Arc;

/// Largest depth (m) the monocular initialisation places the body at.
pub const MAX_MONOCULAR_RANGE: f64 = 60.0;

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Markers of the trunk: their layout barely changes with the gait (unlike legs, tail and head), so the
/// zero pose's trunk is a rigid body the monocular initialisation can fit.
const TRUNK_MARKERS: [&str; 7] = [
    "neck_base",
    "spine",
    "tail_base",
    "r_shoulder",
    "l_shoulder",
    "r_hip",
    "l_hip",
];

/// The trunk segment whose apparent length gives the monocular depth: `neck_base`–`tail_base` if the
/// skeleton has them, else the two markers farthest apart at the zero pose.
fn trunk_segment(sk: &Skeleton, zp: &ZeroPose) -> (usize, usize) {
    if let (Some(a), Some(b)) = (sk.marker_index("neck_base"), sk.marker_index("tail_base")) {
        return (a, b);
    }
    let n = zp.offsets.len();
    (0..n)
        .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
        .max_by(|&(a, b), &(c, d)| {
            dist(&zp.offsets[a], &zp.offsets[b]).total_cmp(&dist(&zp.offsets[c], &zp.offsets[d]))
        })
        .unwrap_or((0, 0))
}

/// Marker pairs whose distance no coordinate changes (both on one rigid link, or a link's joint marker
/// and a marker of the same link), with that distance (m): the segments whose apparent length bounds
/// the depth. Found by sampling poses inside the skeleton's bounds, so it holds for any skeleton file.
/// Pairs shorter than 5 cm are left out (their apparent length is mostly keypoint noise).
pub(crate) fn rigid_pairs(sk: &Skeleton) -> Vec<(usize, usize, f64)> {
    let (lo, hi) = sk.bounds();
    let n = sk.n_coords();
    let q0 = vec![0.0; n];
    let m0 = sk.markers(&q0);
    // Four deterministic poses spread over the bounds (infinite bounds: ±1 rad or m).
    let poses: Vec<Vec<f64>> = [0.17, 0.41, 0.68, 0.93]
        .iter()
        .enumerate()
        .map(|(s, &u)| {
            (0..n)
                .map(|i| {
                    let frac = (u + 0.29 * i as f64 + 0.11 * s as f64).fract();
                    let (a, b) = (lo[i].max(-1.0), hi[i].min(1.0));
                    a + frac * (b - a)
                })
                .collect()
        })
        .collect();
    let ms: Vec<Vec<[f64; 3]>> = poses.iter().map(|q| sk.markers(q)).collect();
    let mut pairs = vec![];
    for a in 0..m0.len() {
        for b in a + 1..m0.len() {
            let d0 = dist(&m0[a], &m0[b]);
            if d0 >= 0.05 && ms.iter().all(|m| (dist(&m[a], &m[b]) - d0).abs() < 1e-9) {
                pairs.push((a, b, d0));
            }
        }
    }
    pairs
}

/// Depth evidence of one frame from every rigid segment seen: a segment of length L whose ends are ℓ
/// apart in normalised image units lies at a depth of at most L/ℓ (foreshortening only shortens it),
/// and a segment square to the line of sight attains the bound. With many segments at different
/// orientations the smallest bounds are close to the depth; each bound is widened by two standard
/// deviations of its keypoint noise (`sigma_n`: σ of one end in normalised units) and the second
/// smallest is taken, so that one wrong detection (an apparent length too long) cannot pull the
/// depth in. None with fewer than two segments seen.
fn segment_depth_bound(
    ends: &[(usize, usize, f64)],
    norm: &dyn Fn(usize) -> Option<[f64; 2]>,
    sigma_n: f64,
) -> Option<f64> {
    let mut bounds: Vec<f64> = ends
        .iter()
        .filter_map(|&(a, b, len)| {
            let (na, nb) = (norm(a)?, norm(b)?);
            let ell = ((na[0] - nb[0]).powi(2) + (na[1] - nb[1]).powi(2)).sqrt();
            (ell > 4.0 * sigma_n)
                .then(|| len / ell * (1.0 + 2.0 * std::f64::consts::SQRT_2 * sigma_n / ell))
        })
        .collect();
    if bounds.len() < 2 {
        return None;
    }
    bounds.sort_by(f64::total_cmp);
    Some(bounds[1])
}

/// One usable frame of the monocular initialisation: (time, camera centre, unnormalised ray
/// d = Rᵀ(n, 1), the trunk's apparent length ℓ, the rigid segments' depth bound).
type FrameDepthObs = (f64, [f64; 3], [f64; 3], f64, Option<f64>);

/// Iterations of the rigid-trunk stage of the monocular initialisation.
const MONO_RIGID_ITERATIONS: usize = 30;

/// Monocular initialisation from the image alone, in two steps.
///
/// 1. Without any solve: in every frame the trunk marker lies on its viewing ray at the depth where the
///    trunk segment (length L at the zero pose) has its apparent length ℓ in normalised image units,
///    Z = L⊥/ℓ, with L⊥ = L·√(1 − (u·d̂)²) the part across the line of sight d̂ for a trunk pointing along
///    u. Robust straight lines in time through these points give the path; its direction of motion is
///    the heading u, which in turn corrects the foreshortening (three rounds, starting across the line of
///    sight).
/// 2. A small robust trajectory fit of the rigid zero-pose trunk ([`TRUNK_MARKERS`]; four unknowns per
///    frame: position and heading, [`problem::RigidTrunk`](crate::problem::RigidTrunk)) with the constant-acceleration model on
///    them and the no-side-slip term ([`problem::RigidSideSlip`](crate::problem::RigidSideSlip)), from that path — and, when the path
///    is not square to the line of sight, also from its mirror image about the line of sight, which
///    looks almost the same from one camera; the lower objective wins. The fit gives each frame's
///    heading (from the layout of the trunk's left and right markers); the position stays on the path.
///
/// All joint angles start at 0.
pub(crate) fn monocular_init(
    input: &Input,
    opts: &Options,
    zp: &ZeroPose,
    t: &[f64],
) -> Result<Vec<Vec<f64>>, FteError> {
    // The path's own starts only: the first of them is the initialisation whatever the switch says.
    let own = Options {
        monocular_headings: false,
        ..opts.clone()
    };
    let mut starts = monocular_starts(input, &own, zp, t)?;
    Ok(starts.swap_remove(0).1)
}

/// A start of the monocular initialisation: the rigid-trunk fit's objective and the coordinates per
/// frame.
pub(crate) type MonocularStart = (f64, Vec<Vec<f64>>);

/// Every start of [`monocular_init`]'s step 2: the path's own (the image motion's and its mirror
/// image), best first, then with [`Options::monocular_headings`] the paths at the depths of eight
/// headings around the line of sight, best first, for a caller that solves the full problem from
/// several of them. The first is the initialisation's.
pub(crate) fn monocular_starts(
    input: &Input,
    opts: &Options,
    zp: &ZeroPose,
    t: &[f64],
) -> Result<Vec<MonocularStart>, FteError> {
    let sk = &input.skeleton;
    let nf = input.n_frames();
    let cam = &input.cameras[0];
    let (fa, fb) = trunk_segment(sk, zp);
    let len = dist(&zp.offsets[fa], &zp.offsets[fb]);
    let pairs = match opts.monocular_depth {
        MonocularDepth::Trunk => vec![],
        MonocularDepth::Segments => rigid_pairs(sk),
    };
    let sigma_n = {
        let med_px = {
            let mut s: Vec<f64> = sk.markers.iter().map(|m| m.sigma_px).collect();
            s.sort_by(f64::total_cmp);
            s[s.len() / 2]
        };
        med_px / cam.intrinsics.fx.max(1e-9)
    };
    // Per usable frame: (time, camera centre, unnormalised ray d = Rᵀ(n, 1), apparent length ℓ, the
    // segments' depth bound).
    let mut obs: Vec<FrameDepthObs> = vec![];
    for f in 0..nf {
        let ext = input.extrinsics(f)?;
        let norm = |l: usize| {
            Input::usable(&input.points[0][f][l], opts.likelihood_threshold)
                .and_then(|uv| cam.undistort(uv))
        };
        let (Some(nt), Some(na), Some(nb)) = (norm(zp.trunk), norm(fa), norm(fb)) else {
            continue;
        };
        let ell = ((na[0] - nb[0]).powi(2) + (na[1] - nb[1]).powi(2)).sqrt();
        if ell < 1e-6 {
            continue;
        }
        let e = &ext[0];
        let d = [0, 1, 2].map(|k| e.r[0][k] * nt[0] + e.r[1][k] * nt[1] + e.r[2][k]);
        let bound = segment_depth_bound(&pairs, &norm, sigma_n);
        obs.push((t[f], e.centre(), d, ell, bound));
    }
    let fail = || {
        FteError::Input(format!(
            "monocular initialisation needs the markers '{}', '{}' and '{}' in at least three frames",
            sk.markers[zp.trunk].name, sk.markers[fa].name, sk.markers[fb].name
        ))
    };
    if obs.len() < 3 {
        return Err(fail());
    }
    let tt: Vec<f64> = obs.iter().map(|o| o.0).collect();
    // The straight path (x, y, z lines in time) of the trunk marker at the depths the trunk's apparent
    // length gives for a trunk pointing along `heading` (None: square to the line of sight).
    let path_lines = |heading: Option<f64>| -> Result<Vec<(f64, f64)>, FteError> {
        let z_trunk: Vec<f64> = obs
            .iter()
            .map(|(_, _, d, ell, _)| {
                let dn = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let across = heading.map_or(1.0, |h| {
                    let ud = (h.cos() * d[0] + h.sin() * d[1]) / dn;
                    (1.0 - ud * ud).max(0.05).sqrt()
                });
                len * across / ell
            })
            .collect();
        // The segments' bounds are noisy frame by frame but their trial-wide ratio to the trunk's
        // estimate is not: where the trunk's estimate lies beyond the bounds in most frames (the
        // median ratio above 1), the whole path is brought nearer by that ratio. The trunk's estimate
        // rests on the heading; the bounds on no orientation.
        let scale = {
            let mut r: Vec<f64> = obs
                .iter()
                .zip(&z_trunk)
                .filter_map(|(o, z)| o.4.map(|b| z / b))
                .collect();
            r.sort_by(f64::total_cmp);
            if r.len() >= 3 {
                1.0 / r[r.len() / 2].max(1.0)
            } else {
                1.0
            }
        };
        let pts: Vec<[f64; 3]> = obs
            .iter()
            .zip(&z_trunk)
            .map(|((_, c, d, _, _), z)| {
                let z = (z * scale).clamp(0.2, MAX_MONOCULAR_RANGE);
                [0, 1, 2].map(|k| c[k] + z * d[k])
            })
            .collect();
        (0..3)
            .map(|k| robust_line(&tt, &pts.iter().map(|p| p[k]).collect::<Vec<_>>()))
            .collect::<Option<_>>()
            .ok_or_else(fail)
    };
    let mut heading: Option<f64> = None;
    let mut lines: Vec<(f64, f64)> = vec![];
    for _round in 0..3 {
        lines = path_lines(heading)?;
        heading = Some(lines[1].1.atan2(lines[0].1));
    }
    let h0 = heading.expect("three rounds");
    let path: Vec<[f64; 3]> = (0..nf)
        .map(|f| [0, 1, 2].map(|k| lines[k].0 + lines[k].1 * t[f]))
        .collect();
    // A path that is not square to the line of sight has a mirror image about it that looks almost
    // the same from the camera.
    let mid = path[nf / 2];
    let c = input.extrinsics(nf / 2)?[0].centre();
    let los = {
        let v = [mid[0] - c[0], mid[1] - c[1]];
        let n = (v[0] * v[0] + v[1] * v[1]).sqrt().max(1e-9);
        [v[0] / n, v[1] / n]
    };
    let along = h0.cos() * los[0] + h0.sin() * los[1];
    let mut starts = vec![(h0, path)];
    if along.abs() > 10f64.to_radians().sin() {
        // Reflect the heading about the line of sight: the straight path through the middle frame's
        // point with the reflected direction and the same speed.
        let u = [h0.cos(), h0.sin()];
        let m = [u[0] - 2.0 * along * los[0], u[1] - 2.0 * along * los[1]];
        let h1 = m[1].atan2(m[0]);
        let speed = (lines[0].1.powi(2) + lines[1].1.powi(2)).sqrt();
        let mirrored: Vec<[f64; 3]> = (0..nf)
            .map(|f| {
                let dt = t[f] - t[nf / 2];
                [
                    mid[0] + m[0] * speed * dt,
                    mid[1] + m[1] * speed * dt,
                    lines[2].0 + lines[2].1 * t[f],
                ]
            })
            .collect();
        starts.push((h1, mirrored));
    }
    // The path's own starts (and the initialisation's choice among them) come first.
    let n_own = starts.len();
    if opts.monocular_headings {
        // Headings the path's own fixed point may have missed: towards, away from and across the
        // line of sight and the four obliques between, each with the path its foreshortening gives
        // (the trunk's apparent length at that heading); those within 20° of a start already made
        // are left out.
        let phi = los[1].atan2(los[0]);
        for k in 0..8 {
            let h = phi + k as f64 * std::f64::consts::FRAC_PI_4;
            let near =
                |a: f64| (h - a).sin().abs() < 20f64.to_radians().sin() && (h - a).cos() > 0.0;
            if starts.iter().any(|(a, _)| near(*a)) {
                continue;
            }
            let l = path_lines(Some(h))?;
            let path: Vec<[f64; 3]> = (0..nf)
                .map(|f| [0, 1, 2].map(|k| l[k].0 + l[k].1 * t[f]))
                .collect();
            starts.push((h, path));
        }
    }
    // The starts are independent small solves on the same terms: one per core, compared in their
    // fixed order (a stable sort keeps the first of equal objectives first).
    let terms = rigid_trunk_terms(input, opts, zp)?;
    let fits: Vec<(f64, Vec<Vec<f64>>)> = {
        use rayon::prelude::*;
        starts
            .par_iter()
            .map(|(h, pts)| rigid_trunk_fit(&terms, pts, *h))
            .collect()
    };
    // Heading from the rigid fit; position from the path (the rigid trunk's depth is biased by the
    // spread of its shoulder and hip markers, the long axis's apparent length is not: on the test set's
    // four trials the fitted positions gave a mean MPE of 349 mm, the path's 182 mm).
    let mut out: Vec<MonocularStart> = starts
        .into_iter()
        .zip(fits)
        .map(|((_, pts), (cost, x))| {
            let q = x
                .iter()
                .zip(&pts)
                .map(|(xf, pf)| placed(sk, zp, xf[3], *pf))
                .collect();
            (cost, q)
        })
        .collect();
    // Each group by objective (a stable sort keeps the first of equal objectives first): the best of
    // the path's own starts is the initialisation's whatever `monocular_headings` says.
    let mut more = out.split_off(n_own);
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    more.sort_by(|a, b| a.0.total_cmp(&b.0));
    out.append(&mut more);
    Ok(out)
}

/// The terms of step 2 of [`monocular_init`], whatever its start: each frame's rigid-trunk measurement
/// block (None without observations), the constant-acceleration model of `[x, y, z, ψ]` (identity rows,
/// σ of position and heading), the frame rate and the no-side-slip σ.
struct RigidTrunkTerms {
    measurements: Vec<Option<RigidTrunk>>,
    rows: Arc<SparseRows>,
    sigma: Arc<Vec<f64>>,
    fps: f64,
    side_sigma: f64,
}

fn rigid_trunk_terms(
    input: &Input,
    opts: &Options,
    zp: &ZeroPose,
) -> Result<RigidTrunkTerms, FteError> {
    let sk = &input.skeleton;
    let mut rigid: Vec<usize> = TRUNK_MARKERS
        .iter()
        .filter_map(|m| sk.marker_index(m))
        .collect();
    if rigid.len() < 4 {
        rigid = (0..sk.n_markers()).collect();
    }
    // Offsets from the trunk marker at world heading 0.
    let o_t = zp.offsets[zp.trunk];
    let offsets: Arc<Vec<[f64; 3]>> = Arc::new(
        zp.offsets
            .iter()
            .map(|o| rotz(-zp.forward, [o[0] - o_t[0], o[1] - o_t[1], o[2] - o_t[2]]))
            .collect(),
    );
    // Model σ of the root position and yaw (from the skeleton's model map; defaults if not modelled).
    let (rows, sigma) = sk.model_map().map_err(|e| FteError::Input(e.to_string()))?;
    let unit_sigma = |idx: usize, default: f64| {
        rows.iter()
            .zip(&sigma)
            .find(|(r, _)| r.iter().enumerate().all(|(j, v)| (j == idx) == (*v != 0.0)))
            .map_or(default, |(_, s)| *s)
    };
    let root = sk.root_position();
    let sigma = vec![
        unit_sigma(root[0].index, 5.0),
        unit_sigma(root[1].index, 5.0),
        unit_sigma(root[2].index, 5.0),
        unit_sigma(zp.yaw.0, 20.0),
    ];
    let measurements = (0..input.n_frames())
        .map(|f| {
            let ext = input.extrinsics(f)?;
            let obs: Vec<Obs> = rigid
                .iter()
                .filter_map(|&l| {
                    Input::usable(&input.points[0][f][l], opts.likelihood_threshold).map(|uv| Obs {
                        camera: 0,
                        marker: l,
                        uv,
                        weight: 1.0 / sk.markers[l].sigma_px,
                    })
                })
                .collect();
            Ok((!obs.is_empty()).then(|| RigidTrunk {
                cameras: input.cameras.clone(),
                camera: 0,
                extrinsics: ext[0],
                offsets: offsets.clone(),
                obs,
            }))
        })
        .collect::<Result<_, FteError>>()?;
    let identity: Vec<Vec<f64>> = (0..4)
        .map(|i| (0..4).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
        .collect();
    Ok(RigidTrunkTerms {
        measurements,
        rows: Arc::new(SparseRows::from_dense(&identity)),
        sigma: Arc::new(sigma),
        fps: input.fps,
        side_sigma: opts.monocular_side_slip.unwrap_or(DEFAULT_SIDE_SLIP_SIGMA),
    })
}

/// Step 2 of [`monocular_init`]: the rigid-trunk trajectory fit from `path` (trunk-marker positions)
/// at the constant heading `heading`. Returns the final objective and `[x, y, z, ψ]` per frame.
fn rigid_trunk_fit(
    terms: &RigidTrunkTerms,
    path: &[[f64; 3]],
    heading: f64,
) -> (f64, Vec<Vec<f64>>) {
    let nf = path.len();
    let mut p = Problem::new();
    p.set_threads(1);
    let blocks: Vec<usize> = path
        .iter()
        .map(|x| p.add_parameter_block(&[x[0], x[1], x[2], heading]))
        .collect();
    let cauchy: Arc<dyn LossFunction> = Arc::new(CauchyLoss { scale: 10.0 });
    for (f, m) in terms.measurements.iter().enumerate() {
        if let Some(m) = m {
            p.add_residual_block(
                "measurement",
                Box::new(m.clone()),
                Some(cauchy.clone()),
                &[blocks[f]],
            );
        }
    }
    let fps2 = terms.fps * terms.fps;
    for n in 3..nf {
        p.add_residual_block(
            "model",
            Box::new(ConstantAcceleration {
                fps2,
                rows: terms.rows.clone(),
                sigma: terms.sigma.clone(),
            }),
            None,
            &[blocks[n - 3], blocks[n - 2], blocks[n - 1], blocks[n]],
        );
    }
    for n in 1..nf.saturating_sub(1) {
        p.add_residual_block(
            "side_slip",
            Box::new(RigidSideSlip {
                fps: terms.fps,
                sigma: terms.side_sigma,
            }),
            None,
            &[blocks[n - 1], blocks[n], blocks[n + 1]],
        );
    }
    let s = p.solve(&SolverOptions {
        max_iterations: MONO_RIGID_ITERATIONS,
        function_tolerance: 1e-6,
        ..Default::default()
    });
    (
        s.final_cost,
        blocks.iter().map(|&b| p.block(b).to_vec()).collect(),
    )
}
