//! What a reconstruction reads and how it is set: the input, its validation, the options and their
//! defaults, and the errors of the estimation layer.

use crate::priors;
use acinonyx_camera::{Camera, Extrinsics};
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
        let (start, end) = trial
            .reconstruction_frames(Some(start), Some(end))
            .map_err(|e| FteError::Input(e.to_string()))?;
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
