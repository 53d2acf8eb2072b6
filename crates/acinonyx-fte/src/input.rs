//! What a reconstruction reads and how it is set: the input, its validation, the options and their
//! defaults, and the errors of the estimation layer.

use acinonyx_camera::{Camera, Extrinsics, MotorMount, Pose};
use acinonyx_io::Point2;
use acinonyx_model::Skeleton;
use acinonyx_solver::{RedescendingLoss, SolverOptions};
use std::sync::Arc;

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
    /// Per camera: its motor, zero pose and angles if it is on a motor (`encoder/<camera>.csv`); empty
    /// or shorter than `cameras` where no camera turns. What `--refine-encoder` refines.
    pub turning: Vec<Option<crate::encoder::Turning>>,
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
    /// σ (m/s) of the no-side-slip term [`problem::SideSlip`](crate::problem::SideSlip) in monocular reconstructions (`None`: off;
    /// never used with several cameras, which see the depth).
    pub monocular_side_slip: Option<f64>,
    /// Which apparent lengths place a monocular initialisation in depth.
    pub monocular_depth: MonocularDepth,
    /// Monocular initialisation: also start the rigid-trunk fit from the headings towards, away from,
    /// across and oblique to the line of sight (not only from the path's own heading and its mirror
    /// image). [`initialise`](crate::initialise) is not changed by it;
    /// [`initial_candidates`](crate::initial_candidates) returns every start, the initialisation's
    /// first, for a caller that races them on the full problem.
    pub monocular_headings: bool,
    /// The ground term of monocular reconstructions ([`problem::GroundContact`](crate::problem::GroundContact)
    /// on the ground plane `Input::ground_z`): `(σ_below, σ_above)` in m, `None`: off.
    pub monocular_ground: Option<(f64, f64)>,
}

/// The depth evidence of the monocular initialisation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum MonocularDepth {
    /// The trunk axis alone (`neck_base`–`tail_base`), corrected for its foreshortening by the heading.
    #[default]
    Trunk,
    /// The trunk, and every rigid segment of the skeleton: each bounds the depth from above (a
    /// foreshortened segment only looks shorter), and the segments square to the line of sight attain
    /// the bound, so a foreshortened trunk is told apart from a distant one by the legs and head.
    Segments,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            likelihood_threshold: 0.5,
            loss: RedescendingLoss::default(),
            solver: SolverOptions {
                max_iterations: DEFAULT_MAX_ITERATIONS,
                function_tolerance: 1e-7,
                ..Default::default()
            },
            monocular_side_slip: Some(DEFAULT_SIDE_SLIP_SIGMA),
            monocular_depth: MonocularDepth::default(),
            monocular_headings: false,
            monocular_ground: None,
        }
    }
}

/// Default iteration cap of the main solve, whatever the camera count and priors: a safety net, not a
/// budget. The solve stops when an accepted step lowers the objective by less than the function
/// tolerance (Options' `solver.function_tolerance`); every dev trial and benchmark trial converges well
/// before the cap (BENCHMARKS.md, "Solved to convergence").
pub const DEFAULT_MAX_ITERATIONS: usize = 500;

/// Default iteration cap of the main solve (the same for every camera count and prior:
/// [`DEFAULT_MAX_ITERATIONS`]); the arguments are kept so that callers need not know.
pub fn default_max_iterations(_n_cameras: usize, _seeded: bool) -> usize {
    DEFAULT_MAX_ITERATIONS
}

/// Default σ of the monocular no-side-slip term (m/s). In the test set's multi-view reconstructions the
/// trunk's horizontal velocity deviates from its heading by 5° (sd) at 6–13 m/s, i.e. about 0.5–1 m/s.
pub const DEFAULT_SIDE_SLIP_SIGMA: f64 = 1.0;

/// Default σ (m) of a foot below the ground plane in monocular reconstructions (the ground term as a
/// floor: no σ above the plane). The markers are joint centres, so a foot's marker never lies more
/// than a few centimetres below the ground; chosen on the generalisation benchmark and the dev
/// trials (BENCHMARKS.md).
pub const DEFAULT_GROUND_FLOOR_SIGMA: f64 = 0.02;

/// Errors of the estimation layer.
#[derive(Debug, thiserror::Error)]
pub enum FteError {
    /// Inconsistent input.
    #[error("{0}")]
    Input(String),
}

impl Input {
    /// Assemble the input of a reconstruction from a loaded trial (already cut to `start..=end`): cameras
    /// from its scene, and each camera's 2-D points mapped to the skeleton's markers by name for every
    /// video frame in `start..=end` (frames without data stay empty). The range is first clamped to the
    /// trial's data and checked for gaps ([`acinonyx_io::Trial::reconstruction_frames`]), so the frames
    /// allocated are bounded by the frames present, whatever numbers the caller passes.
    pub fn from_trial(
        trial: &acinonyx_io::Trial,
        skeleton: Arc<Skeleton>,
        start: i64,
        end: i64,
        fps: f64,
    ) -> Result<Input, FteError> {
        let mut turning_all = vec![];
        let cameras = (0..trial.cameras.len())
            .map(|i| {
                let c = trial.scene_camera(i);
                // The lens model the file states (calibration.toml), else by the coefficient count.
                let hint = match c.fisheye {
                    Some(true) => acinonyx_camera::ModelHint::Fisheye,
                    Some(false) => acinonyx_camera::ModelHint::Pinhole,
                    None => acinonyx_camera::ModelHint::Auto,
                };
                Camera::from_kdrt(
                    trial.cameras[i].clone(),
                    c.resolution,
                    c.k,
                    &c.d,
                    c.r,
                    c.t,
                    hint,
                )
                .map_err(|e| {
                    FteError::Input(format!(
                        "{}: camera {}: {e}",
                        trial.scene.path.display(),
                        trial.cameras[i]
                    ))
                })
                .and_then(|cam| rotating_pose(trial, i, cam, start, end))
                .map(|(cam, t)| {
                    turning_all.push(t);
                    cam
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let markers = skeleton.marker_names();
        let (start, end) = trial
            .reconstruction_frames(Some(start), Some(end))
            .map_err(|e| FteError::Input(e.to_string()))?;
        let frames: Vec<i64> = (start..=end).collect();
        let turning = turning_all
            .into_iter()
            .map(|t| {
                t.map(|(first, mut t): (i64, crate::encoder::Turning)| {
                    t.angles = frames
                        .iter()
                        .map(|&f| t.angles[(f - first) as usize])
                        .collect();
                    t.logged = frames
                        .iter()
                        .map(|&f| t.logged[(f - first) as usize])
                        .collect();
                    t
                })
            })
            .collect();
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
            turning,
        })
    }

    pub(crate) fn n_frames(&self) -> usize {
        self.frames.len()
    }
    /// Every camera's extrinsics at frame index `f`.
    pub fn extrinsics(&self, f: usize) -> Result<Vec<Extrinsics>, FteError> {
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
    pub(crate) fn validate(&self) -> Result<(), FteError> {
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

/// A camera on a motor (`encoder/<camera>.csv` in the trial) gets one pose per frame of `start..=end`: the
/// scene's extrinsics are those at encoder zero, turned by the frame's published encoder angle through the
/// mount's chain ([`MotorMount::extrinsics`]; without `encoder/mount.json` the no-lever-arm model). Every
/// frame where the camera has 2-D points needs its angle; frames without points and without an angle (no
/// effect on the solve) take the angle interpolated linearly between the nearest listed frames, or the
/// nearest listed angle beyond the ends. Cameras without encoder angles keep their fixed pose. Also
/// returned for a camera on a motor: the first frame and its [`Turning`](crate::encoder::Turning) over
/// `start..=end`.
type TurningAt = Option<(i64, crate::encoder::Turning)>;

fn rotating_pose(
    trial: &acinonyx_io::Trial,
    i: usize,
    mut cam: Camera,
    start: i64,
    end: i64,
) -> Result<(Camera, TurningAt), FteError> {
    let Some(enc) = trial.encoders.get(i).and_then(Option::as_ref) else {
        return Ok((cam, None));
    };
    let Pose::Fixed(zero) = cam.pose else {
        return Ok((cam, None));
    };
    let mount = match trial.mounts.get(&trial.cameras[i]) {
        Some(m) => MotorMount {
            r_cm: m.r_cm,
            c_cm: m.c_cm_m,
        },
        None => MotorMount::no_lever_arm(),
    };
    let det = &trial.detections[i];
    let frames: Vec<i64> = (start..=end).collect();
    let mut extrinsics = Vec::with_capacity(frames.len());
    let (mut angles, mut logged) = (vec![], vec![]);
    for &f in &frames {
        logged.push(enc.at(f).is_some());
        let theta = match enc.at(f) {
            Some(a) => a,
            None if det
                .frame_index(f)
                .is_some_and(|r| det.points[r].iter().any(Option::is_some)) =>
            {
                return Err(FteError::Input(format!(
                    "{}: no encoder angle for frame {f}, where camera {} has 2-D points",
                    enc.path.display(),
                    trial.cameras[i]
                )))
            }
            None => {
                let k = enc.frames.partition_point(|&g| g < f);
                match (k.checked_sub(1), enc.frames.get(k)) {
                    (Some(a), Some(&fb)) => {
                        let fa = enc.frames[a];
                        let w = (f - fa) as f64 / (fb - fa) as f64;
                        enc.angles[a] + w * (enc.angles[k] - enc.angles[a])
                    }
                    (Some(a), None) => enc.angles[a],
                    (None, _) => enc.angles[0],
                }
            }
        };
        angles.push(theta);
        extrinsics.push(mount.extrinsics(&zero, theta));
    }
    cam.pose = Pose::PerFrame { frames, extrinsics };
    cam.validate().map_err(|e| {
        FteError::Input(format!(
            "{}: camera {}: {e}",
            enc.path.display(),
            trial.cameras[i]
        ))
    })?;
    let turning = crate::encoder::Turning {
        zero,
        mount,
        angles,
        logged,
    };
    Ok((cam, Some((start, turning))))
}
