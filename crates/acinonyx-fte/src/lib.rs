//! # acinonyx-fte
//!
//! Full Trajectory Estimation: fit a [`Skeleton`] to every 2-D keypoint of a trial at once.
//!
//! The problem is built from the solver's vocabulary: one parameter block per frame (that frame's
//! generalised coordinates, bounded by the joint limits), one [`problem::FrameMeasurements`] residual
//! block per frame (all cameras × markers through AcinoSet's redescending loss, weight 1/σ_marker), and a
//! [`problem::ConstantAcceleration`] block per window of four frames. Later terms (pose and motion priors,
//! physics) are further residual blocks on the same parameter blocks; the solver does not change.
//!
//! Initialisation uses the data alone: with several cameras, robust multi-view triangulation, a rigid
//! placement of the zero pose and a robust 3-D fit of the skeleton to the triangulated markers; with one
//! camera, no solve at all: per frame the trunk marker on its viewing ray at the depth the trunk's
//! apparent length gives, robust straight lines in time through those points, and the heading from the
//! direction of motion (which in turn corrects the trunk's foreshortening).
//!
//! With one camera the depth velocity is invisible to the image; [`problem::SideSlip`] (on by default in
//! monocular reconstructions) ties the trunk's horizontal velocity to its heading, as a running animal
//! moves where its trunk points.

// Index loops over frames, cameras and markers mirror the formulas of the reference documents.
#![allow(clippy::needless_range_loop)]

pub mod priors;
pub mod problem;

use acinonyx_camera::{triangulate_pairwise, Camera, Extrinsics};
use acinonyx_io::Point2;
use acinonyx_model::Skeleton;
use acinonyx_solver::{
    CauchyLoss, LossFunction, Problem, RedescendingLoss, SolverOptions, Summary,
};
use problem::{
    ConstantAcceleration, FrameMeasurements, MarkerTargets, Obs, RigidSideSlip, RigidTrunk,
    SideSlip, SparseRows,
};
use std::sync::Arc;
use std::time::Instant;

/// Everything a reconstruction reads.
#[derive(Clone)]
pub struct Input {
    /// Skeleton.
    pub skeleton: Arc<Skeleton>,
    /// Cameras (fixed or per-frame poses).
    pub cameras: Arc<Vec<Camera>>,
    /// Consecutive video frame numbers.
    pub frames: Vec<i64>,
    /// Frame rate (Hz).
    pub fps: f64,
    /// `points[camera][frame_index][marker]`, markers in skeleton order.
    pub points: Vec<Vec<Vec<Option<Point2>>>>,
    /// Height of the ground plane (world z, m).
    pub ground_z: f64,
}

/// Settings of a reconstruction.
#[derive(Clone, Debug)]
pub struct Options {
    /// Points with a likelihood ≤ this are left out (AcinoSet: 0.5). Points without likelihood are kept.
    pub likelihood_threshold: f64,
    /// The measurement loss.
    pub loss: RedescendingLoss,
    /// Solver settings of the main solve.
    pub solver: SolverOptions,
    /// σ (m/s) of the no-side-slip term [`problem::SideSlip`] in monocular reconstructions (`None`: off;
    /// never used with several cameras, which see the depth).
    pub monocular_side_slip: Option<f64>,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            likelihood_threshold: 0.5,
            loss: RedescendingLoss::default(),
            solver: SolverOptions {
                max_iterations: 100,
                function_tolerance: 1e-7,
                ..Default::default()
            },
            monocular_side_slip: Some(DEFAULT_SIDE_SLIP_SIGMA),
        }
    }
}

/// Default iteration budget of a monocular main solve without the pose prior (with it:
/// [`priors::MONOCULAR_PRIOR_MAX_ITERATIONS`]): on the test set's four dev trials the metrics settle by
/// then (25 iterations: mean MPE/MPJPE 188/87 mm; 40: 184/85), while the objective keeps creeping down
/// along the poorly seen depth.
pub const MONOCULAR_MAX_ITERATIONS: usize = 25;

/// Default iteration budget of the main solve: [`Options`]' default with several cameras; with one,
/// [`MONOCULAR_MAX_ITERATIONS`], or [`priors::MONOCULAR_PRIOR_MAX_ITERATIONS`] when the limbs start in
/// the pose prior's mode (`seeded`, see [`priors::seed_pose`]).
pub fn default_max_iterations(n_cameras: usize, seeded: bool) -> usize {
    match (n_cameras, seeded) {
        (1, true) => priors::MONOCULAR_PRIOR_MAX_ITERATIONS,
        (1, false) => MONOCULAR_MAX_ITERATIONS,
        _ => Options::default().solver.max_iterations,
    }
}

/// Default σ of the monocular no-side-slip term (m/s). In the test set's multi-view reconstructions the
/// trunk's horizontal velocity deviates from its heading by 5° (sd) at 6–13 m/s, i.e. about 0.5–1 m/s.
pub const DEFAULT_SIDE_SLIP_SIGMA: f64 = 1.0;

/// Errors of the estimation layer.
#[derive(Debug, thiserror::Error)]
pub enum FteError {
    /// Inconsistent input.
    #[error("{0}")]
    Input(String),
}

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

impl Input {
    /// Assemble the input of a reconstruction from a loaded trial (already cut to `start..=end`): cameras
    /// from its scene, and each camera's 2-D points mapped to the skeleton's markers by name for every
    /// video frame in `start..=end` (frames without data stay empty).
    pub fn from_trial(
        trial: &acinonyx_io::Trial,
        skeleton: Arc<Skeleton>,
        start: i64,
        end: i64,
        fps: f64,
    ) -> Result<Input, FteError> {
        let cameras = (0..trial.cameras.len())
            .map(|i| {
                let c = trial.scene_camera(i);
                Camera::from_kdrt(
                    trial.cameras[i].clone(),
                    trial.scene.resolution,
                    c.k,
                    &c.d,
                    c.r,
                    c.t,
                    acinonyx_camera::ModelHint::Auto,
                )
                .map_err(|e| {
                    FteError::Input(format!(
                        "{}: camera {}: {e}",
                        trial.scene.path.display(),
                        trial.cameras[i]
                    ))
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let markers = skeleton.marker_names();
        let frames: Vec<i64> = (start..=end).collect();
        let mut points = vec![];
        for det in &trial.detections {
            let track = det
                .select_markers(&markers)
                .map_err(|e| FteError::Input(e.to_string()))?;
            points.push(
                frames
                    .iter()
                    .map(|&f| {
                        track
                            .at(f)
                            .map(|r| r.to_vec())
                            .unwrap_or_else(|| vec![None; markers.len()])
                    })
                    .collect(),
            );
        }
        Ok(Input {
            skeleton,
            cameras: Arc::new(cameras),
            frames,
            fps,
            points,
            ground_z: trial.metadata.ground_plane_height.unwrap_or(0.0),
        })
    }

    fn n_frames(&self) -> usize {
        self.frames.len()
    }
    fn extrinsics(&self, f: usize) -> Result<Vec<Extrinsics>, FteError> {
        self.cameras
            .iter()
            .map(|c| {
                c.extrinsics_at(self.frames[f]).copied().ok_or_else(|| {
                    FteError::Input(format!(
                        "camera {} has no pose for frame {}",
                        c.name, self.frames[f]
                    ))
                })
            })
            .collect()
    }
    /// Whether a point passes the likelihood threshold (unknown likelihood passes).
    pub fn usable(p: &Option<Point2>, threshold: f64) -> Option<[f64; 2]> {
        match p {
            Some(p) if p.likelihood.is_none_or(|l| l > threshold) => Some([p.x, p.y]),
            _ => None,
        }
    }
    fn validate(&self) -> Result<(), FteError> {
        if self.frames.is_empty() {
            return Err(FteError::Input("no frames to reconstruct".into()));
        }
        if self.points.len() != self.cameras.len() {
            return Err(FteError::Input(format!(
                "{} cameras but 2-D points for {}",
                self.cameras.len(),
                self.points.len()
            )));
        }
        for (c, p) in self.points.iter().enumerate() {
            if p.len() != self.n_frames() || p.iter().any(|f| f.len() != self.skeleton.n_markers())
            {
                return Err(FteError::Input(format!(
                    "camera {}: 2-D points do not match frames × markers",
                    self.cameras[c].name
                )));
            }
        }
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return Err(FteError::Input(format!(
                "frame rate must be a positive number, got {}",
                self.fps
            )));
        }
        Ok(())
    }
}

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

fn median(v: &mut [f64]) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Least-squares line y = a + b·t over the given samples; None with fewer than two distinct t.
fn line_fit(t: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = t.len() as f64;
    if t.len() < 2 {
        return None;
    }
    let (mt, my) = (t.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let stt: f64 = t.iter().map(|v| (v - mt) * (v - mt)).sum();
    if stt <= 0.0 {
        return None;
    }
    let sty: f64 = t.iter().zip(y).map(|(a, b)| (a - mt) * (b - my)).sum();
    let b = sty / stt;
    Some((my - b * mt, b))
}

/// Robust line fit: least squares, then again without samples beyond 3 median absolute deviations.
fn robust_line(t: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let (a, b) = line_fit(t, y)?;
    let mut res: Vec<f64> = t
        .iter()
        .zip(y)
        .map(|(ti, yi)| (yi - a - b * ti).abs())
        .collect();
    let mad = median(&mut res.clone())?.max(1e-9);
    res = t
        .iter()
        .zip(y)
        .map(|(ti, yi)| (yi - a - b * ti).abs())
        .collect();
    let keep: Vec<usize> = (0..t.len())
        .filter(|&i| res[i] <= 3.0 * 1.4826 * mad)
        .collect();
    let tk: Vec<f64> = keep.iter().map(|&i| t[i]).collect();
    let yk: Vec<f64> = keep.iter().map(|&i| y[i]).collect();
    line_fit(&tk, &yk).or(Some((a, b)))
}

/// Geometry of the skeleton's zero pose that initialisation needs.
struct ZeroPose {
    /// Marker offsets from the root origin at q = 0 (except root position).
    offsets: Vec<[f64; 3]>,
    /// Forward direction angle in the xy plane at q = 0 (towards the nose).
    forward: f64,
    /// Index of the trunk marker (nearest the centroid).
    trunk: usize,
    /// Yaw coordinate of the root and its sign.
    yaw: (usize, f64),
}

fn zero_pose(sk: &Skeleton) -> Result<ZeroPose, FteError> {
    let q0 = vec![0.0; sk.n_coords()];
    let m: Vec<[f64; 3]> = sk.markers(&q0);
    let n = m.len() as f64;
    let c = [0, 1, 2].map(|k| m.iter().map(|p| p[k]).sum::<f64>() / n);
    let nose = sk.marker_index("nose").unwrap_or(0);
    let forward = (m[nose][1] - c[1]).atan2(m[nose][0] - c[0]);
    let trunk = (0..m.len())
        .min_by(|&a, &b| {
            let d = |p: &[f64; 3]| {
                (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)
            };
            d(&m[a]).total_cmp(&d(&m[b]))
        })
        .expect("skeleton has markers");
    // The root's yaw: the coordinate whose change rotates the zero pose about world z.
    let yaw = find_yaw(sk).ok_or_else(|| {
        FteError::Input(format!(
            "skeleton '{}': cannot find a root yaw coordinate",
            sk.name()
        ))
    })?;
    Ok(ZeroPose {
        offsets: m,
        forward,
        trunk,
        yaw,
    })
}

fn find_yaw(sk: &Skeleton) -> Option<(usize, f64)> {
    let q0 = vec![0.0; sk.n_coords()];
    let base: Vec<[f64; 3]> = sk.markers(&q0);
    let nose = sk.marker_index("nose").unwrap_or(0);
    let root = sk.root_position();
    let centroid =
        |m: &[[f64; 3]]| [0, 1].map(|k| m.iter().map(|p| p[k]).sum::<f64>() / m.len() as f64);
    let angle = |m: &[[f64; 3]]| {
        let c = centroid(m);
        (m[nose][1] - c[1]).atan2(m[nose][0] - c[0])
    };
    (0..sk.n_coords())
        .filter(|i| !root.iter().any(|r| r.index == *i))
        .find_map(|i| {
            let mut q = q0.clone();
            q[i] = 0.1;
            let m: Vec<[f64; 3]> = sk.markers(&q);
            // Pure yaw of the whole body: every marker keeps its height while the body turns.
            let heights_kept = m.iter().zip(&base).all(|(a, b)| (a[2] - b[2]).abs() < 1e-9);
            let turn = angle(&m) - angle(&base);
            (heights_kept && turn.abs() > 1e-3).then(|| (i, turn.signum()))
        })
}

fn rotz(a: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = a.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// Largest depth (m) the monocular initialisation places the body at.
pub const MAX_MONOCULAR_RANGE: f64 = 60.0;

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

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

/// Coordinates of the zero pose turned to world heading `heading` with the trunk marker at `x`.
fn placed(sk: &Skeleton, zp: &ZeroPose, heading: f64, x: [f64; 3]) -> Vec<f64> {
    let mut q = vec![0.0; sk.n_coords()];
    q[zp.yaw.0] = (heading - zp.forward) * zp.yaw.1;
    let o = rotz(heading - zp.forward, zp.offsets[zp.trunk]);
    for (k, r) in sk.root_position().iter().enumerate() {
        q[r.index] = (x[k] - o[k]) * r.sign;
    }
    q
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
///    frame: position and heading, [`problem::RigidTrunk`]) with the constant-acceleration model on
///    them and the no-side-slip term ([`problem::RigidSideSlip`]), from that path — and, when the path
///    is not square to the line of sight, also from its mirror image about the line of sight, which
///    looks almost the same from one camera; the lower objective wins. The fit gives each frame's
///    heading (from the layout of the trunk's left and right markers); the position stays on the path.
///
/// All joint angles start at 0.
fn monocular_init(
    input: &Input,
    opts: &Options,
    zp: &ZeroPose,
    t: &[f64],
) -> Result<Vec<Vec<f64>>, FteError> {
    let sk = &input.skeleton;
    let nf = input.n_frames();
    let cam = &input.cameras[0];
    let (fa, fb) = trunk_segment(sk, zp);
    let len = dist(&zp.offsets[fa], &zp.offsets[fb]);
    // Per usable frame: (time, camera centre, unnormalised ray d = Rᵀ(n, 1), apparent length ℓ).
    let mut obs: Vec<(f64, [f64; 3], [f64; 3], f64)> = vec![];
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
        obs.push((t[f], e.centre(), d, ell));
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
    let mut heading: Option<f64> = None;
    let mut lines: Vec<(f64, f64)> = vec![];
    for _round in 0..3 {
        let pts: Vec<[f64; 3]> = obs
            .iter()
            .map(|(_, c, d, ell)| {
                let dn = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                let across = heading.map_or(1.0, |h| {
                    let ud = (h.cos() * d[0] + h.sin() * d[1]) / dn;
                    (1.0 - ud * ud).max(0.05).sqrt()
                });
                let z = (len * across / ell).clamp(0.2, MAX_MONOCULAR_RANGE);
                [0, 1, 2].map(|k| c[k] + z * d[k])
            })
            .collect();
        lines = (0..3)
            .map(|k| robust_line(&tt, &pts.iter().map(|p| p[k]).collect::<Vec<_>>()))
            .collect::<Option<_>>()
            .ok_or_else(fail)?;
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
    // (objective, [x, y, z, ψ] per frame, path) of the best start.
    type Start = (f64, Vec<Vec<f64>>, Vec<[f64; 3]>);
    // The starts are independent small solves on the same terms: one per core, compared in their
    // fixed order.
    let terms = rigid_trunk_terms(input, opts, zp)?;
    let fits: Vec<(f64, Vec<Vec<f64>>)> = {
        use rayon::prelude::*;
        starts
            .par_iter()
            .map(|(h, pts)| rigid_trunk_fit(&terms, pts, *h))
            .collect()
    };
    let mut best: Option<Start> = None;
    for ((_, pts), (cost, x)) in starts.into_iter().zip(fits) {
        if best.as_ref().is_none_or(|b| cost < b.0) {
            best = Some((cost, x, pts));
        }
    }
    let (_, x, pts) = best.expect("at least one start");
    // Heading from the rigid fit; position from the path (the rigid trunk's depth is biased by the
    // spread of its shoulder and hip markers, the long axis's apparent length is not: on the test set's
    // four trials the fitted positions gave a mean MPE of 349 mm, the path's 182 mm).
    Ok(x.iter()
        .zip(&pts)
        .map(|(xf, pf)| placed(sk, zp, xf[3], *pf))
        .collect())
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

fn add_model(p: &mut Problem, input: &Input, blocks: &[usize]) -> Result<(), FteError> {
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
    Ok(FteProblem {
        problem: p,
        blocks,
        used,
        dropped,
    })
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

/// Reprojection errors (px) of the used observations: (camera, marker, error).
pub fn reprojection_errors(
    input: &Input,
    positions: &[Vec<[f64; 3]>],
    threshold: f64,
) -> Result<Vec<(usize, usize, f64)>, FteError> {
    let mut out = vec![];
    for (f, pos) in positions.iter().enumerate() {
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in input.points[c][f].iter().enumerate() {
                if let Some(uv) = Input::usable(pt, threshold) {
                    if let Some(p) = cam.project(&ext[c], pos[l]) {
                        out.push((
                            c,
                            l,
                            ((p[0] - uv[0]).powi(2) + (p[1] - uv[1]).powi(2)).sqrt(),
                        ));
                    }
                }
            }
        }
    }
    Ok(out)
}

/// Median, mean and 90th percentile.
pub fn stats(v: &[f64]) -> Option<(f64, f64, f64)> {
    if v.is_empty() {
        return None;
    }
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let mean = s.iter().sum::<f64>() / s.len() as f64;
    let med = median(&mut s.clone()).unwrap();
    let p90 = s[((0.9 * (s.len() - 1) as f64).round() as usize).min(s.len() - 1)];
    Some((med, mean, p90))
}

/// AcinoSet's own objective (fte-reference.md §4.3) evaluated on a trajectory: Σ_n Σ_p (Δ³x·fps²/σ_p)²
/// (dx, ddx by backward differences; the free first-frame velocity and acceleration set so the first two
/// model slacks vanish, as at AcinoSet's optimum) + Σ ρ(w·(π(FK) − meas)) over every present 2-D point,
/// where w = 1/σ if its likelihood passes the threshold and 0 (cost ρ(0)) otherwise. Returns
/// (model term, measurement term).
pub fn acinoset_objective(
    input: &Input,
    q: &[Vec<f64>],
    threshold: f64,
    loss: &RedescendingLoss,
) -> Result<(f64, f64), FteError> {
    let sk = &input.skeleton;
    let (rows, sig) = sk.model_map().map_err(|e| FteError::Input(e.to_string()))?;
    let fps2 = input.fps * input.fps;
    let mut model = 0.0;
    for n in 3..q.len() {
        for (row, s) in rows.iter().zip(&sig) {
            let x = |k: usize| row.iter().zip(&q[n - k]).map(|(a, b)| a * b).sum::<f64>();
            let d = x(0) - 3.0 * x(1) + 3.0 * x(2) - x(3);
            model += (d * fps2 / s).powi(2);
        }
    }
    let mut meas = 0.0;
    for (f, qf) in q.iter().enumerate() {
        let pos: Vec<[f64; 3]> = sk.markers(qf);
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in input.points[c][f].iter().enumerate() {
                let Some(pt) = pt else { continue };
                match Input::usable(&Some(*pt), threshold) {
                    Some(uv) => {
                        let w = 1.0 / sk.markers[l].sigma_px;
                        let (a, b) = match cam.project(&ext[c], pos[l]) {
                            Some(p) => ((p[0] - uv[0]) * w, (p[1] - uv[1]) * w),
                            None => (
                                problem::BEHIND_CAMERA_RESIDUAL,
                                problem::BEHIND_CAMERA_RESIDUAL,
                            ),
                        };
                        meas += loss.rho_e(a.abs()).0 + loss.rho_e(b.abs()).0;
                    }
                    None => meas += 2.0 * loss.rho_zero(),
                }
            }
        }
    }
    Ok((model, meas))
}

/// Robust re-selection for points of unknown confidence (no likelihood): after a first solve, points
/// whose reprojection error exceeds `max_px` are removed and the problem can be solved again from the
/// first solution. Points that carry a likelihood are left to the threshold. Returns the new input and
/// the number of points removed.
pub fn without_gross_outliers(
    input: &Input,
    positions: &[Vec<[f64; 3]>],
    max_px: f64,
) -> Result<(Input, usize), FteError> {
    let mut out = input.clone();
    let mut removed = 0;
    for f in 0..input.n_frames() {
        let ext = input.extrinsics(f)?;
        for (c, cam) in input.cameras.iter().enumerate() {
            for (l, pt) in out.points[c][f].iter_mut().enumerate() {
                let Some(p) = pt else { continue };
                if p.likelihood.is_some() {
                    continue;
                }
                let far = match cam.project(&ext[c], positions[f][l]) {
                    Some(uv) => ((uv[0] - p.x).powi(2) + (uv[1] - p.y).powi(2)).sqrt() > max_px,
                    None => true,
                };
                if far {
                    *pt = None;
                    removed += 1;
                }
            }
        }
    }
    Ok((out, removed))
}
