//! The prior file: a versioned JSON document holding both priors and how they were trained.
//!
//! ```text
//! {
//!   "format": "acinonyx-prior",          // required, exactly this
//!   "version": 1,                        // required; readers reject other versions
//!   "coordinates": [28 names],           // the reduced state, COORD_NAMES order (checked on read)
//!   "pose": {                            // GMM over x[first_coordinate..28]
//!     "first_coordinate": 6,
//!     "coordinates": [22 names],
//!     "n_components": K,
//!     "weights": [K], "means": [K][22], "covariances": [K][22][22],
//!     "precision_cholesky": [K][22][22], // derived: upper U_j, Σ_j⁻¹ = U_jᵀU_j (row-major)
//!     "log_constants": [K]               // derived: c_j = −ln w_j + ½ ln det(2πΣ_j)
//!   },
//!   "motion": {                          // x_t ≈ coef · [x_{t−w}; …; x_{t−1}] + intercept
//!     "window": w, "method": "lasso" | "ols", "alpha": α,
//!     "frame": "absolute" | "heading",   // world coordinates, or every state relative to x_{t−1}
//!                                        // (MotionFrame; absent = absolute)
//!     "input_layout": "...",             // text description of the column order
//!     "coef": [28][28·w], "intercept": [28],
//!     "sigma": [28]                      // residual standard deviation per output; weight 1/σ²
//!   },
//!   "training": { data source, sizes, EM and Lasso settings, seed, restarts, selection table },
//!   "metrics":  { training log-likelihood, RMSE, non-zeros, iterations, time }
//! }
//! ```
//!
//! The derived fields are written for consumers in other languages; this reader recomputes them from
//! `weights`/`covariances` (so they can never disagree with the model it evaluates). All numbers are
//! finite (checked before writing). Files are written to a temporary sibling and renamed into place.

use crate::gmm::{GaussianMixture, PosePrior};
use crate::motion::{LrMethod, MotionFrame, MotionPrior};
use crate::{COORD_NAMES, N_COORDS, POSE_DIM, POSE_OFFSET};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Value of the `format` field.
pub const FORMAT: &str = "acinonyx-prior";
/// Version written by this crate (and the only one it reads).
pub const VERSION: u32 = 1;

/// Errors reading or writing a prior file.
#[derive(Debug, thiserror::Error)]
pub enum PriorFileError {
    /// I/O failure.
    #[error("{path}: {source}")]
    Io {
        /// Offending path.
        path: PathBuf,
        /// Underlying error.
        source: std::io::Error,
    },
    /// Not JSON, or a field is missing or of the wrong type.
    #[error("{path}: not a valid prior file: {source}")]
    Json {
        /// Offending path.
        path: PathBuf,
        /// Parser error (with line and column).
        source: serde_json::Error,
    },
    /// Wrong `format` or `version`, or inconsistent contents.
    #[error("{path}: {message}")]
    Invalid {
        /// Offending path.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// How a prior was trained (stored in the file's `training` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    /// Data path given to the trainer.
    pub data: String,
    /// Number of segments.
    pub n_segments: usize,
    /// Number of frames (GMM samples).
    pub n_frames: usize,
    /// EM settings (n_components, reg_covar, tol, max_iter, restarts, seed).
    pub gmm: crate::GmmOptions,
    /// Motion settings (window, method, alpha, tol, max_iter).
    pub motion: crate::MotionOptions,
    /// Model-selection table when `--select` was used.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub selection: Option<crate::Selection>,
    /// Crate version of the trainer.
    pub trainer: String,
}

/// Training metrics (stored in the file's `metrics` section).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingMetrics {
    /// Mean log-likelihood per training frame of the GMM.
    pub gmm_mean_loglik_train: f64,
    /// EM iterations of the kept restart.
    pub gmm_n_iter: usize,
    /// Whether EM converged.
    pub gmm_converged: bool,
    /// Final log-likelihood of every restart.
    pub gmm_restart_logliks: Vec<f64>,
    /// Number of motion training windows.
    pub lr_train_samples: usize,
    /// Motion training RMSE over all outputs.
    pub lr_train_rmse: f64,
    /// Non-zero coefficients of W.
    pub lr_nonzeros: usize,
    /// Lasso sweeps (0 for OLS).
    pub lr_n_iter: usize,
    /// Whether the Lasso converged (true for OLS).
    pub lr_converged: bool,
    /// Wall time of the whole training (s).
    pub train_seconds: f64,
}

/// A trained prior: both models plus their training record.
#[derive(Debug, Clone, PartialEq)]
pub struct Prior {
    /// GMM over `x[6..28]`.
    pub pose: PosePrior,
    /// Linear-regression motion model over all 28 coordinates.
    pub motion: MotionPrior,
    /// Settings and data used.
    pub training: TrainingInfo,
    /// Metrics of the fit.
    pub metrics: TrainingMetrics,
}

#[derive(Serialize, Deserialize)]
struct FileV1 {
    format: String,
    version: u32,
    coordinates: Vec<String>,
    pose: PoseSection,
    motion: MotionSection,
    training: TrainingInfo,
    metrics: TrainingMetrics,
}

#[derive(Serialize, Deserialize)]
struct PoseSection {
    first_coordinate: usize,
    coordinates: Vec<String>,
    n_components: usize,
    weights: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Vec<Vec<f64>>>,
    #[serde(default)]
    precision_cholesky: Vec<Vec<Vec<f64>>>,
    #[serde(default)]
    log_constants: Vec<f64>,
}

#[derive(Serialize, Deserialize)]
struct MotionSection {
    window: usize,
    method: LrMethod,
    alpha: f64,
    #[serde(default)]
    frame: MotionFrame,
    #[serde(default)]
    input_layout: String,
    coef: Vec<Vec<f64>>,
    intercept: Vec<f64>,
    sigma: Vec<f64>,
}

const INPUT_LAYOUT: &str = "input = concat(x[t-window], ..., x[t-1]) (oldest first, 28 each, coordinates order); prediction x[t] = coef @ input + intercept; with frame 'heading' every state is first expressed relative to x[t-1] (base x, y as the offset from it turned by -psi[t-1], base z and psi as differences) and the prediction turned back";

impl Prior {
    /// Reads and validates a prior file.
    pub fn read(path: &Path) -> Result<Prior, PriorFileError> {
        let text = acinonyx_text::read_text(path).map_err(|e| match e {
            acinonyx_text::TextError::Io { source, .. } => PriorFileError::Io {
                path: path.to_owned(),
                source,
            },
            other => PriorFileError::Invalid {
                path: path.to_owned(),
                message: other
                    .to_string()
                    .trim_start_matches(&format!("{}: ", path.display()))
                    .to_string(),
            },
        })?;
        Self::parse(path, &text)
    }

    /// Parses and validates a prior file's text (UTF-8, a byte-order mark ignored); `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Prior, PriorFileError> {
        let text = text.strip_prefix(acinonyx_text::BOM).unwrap_or(text);
        Self::from_json(text).map_err(|e| match e {
            FromJsonError::Json(source) => PriorFileError::Json {
                path: path.to_owned(),
                source,
            },
            FromJsonError::Invalid(message) => PriorFileError::Invalid {
                path: path.to_owned(),
                message,
            },
        })
    }

    /// Writes the prior atomically (temporary sibling file, then rename); nothing is left at `path`
    /// on error.
    pub fn write(&self, path: &Path) -> Result<(), PriorFileError> {
        let io = |source| PriorFileError::Io {
            path: path.to_owned(),
            source,
        };
        let text = self.to_json().map_err(|message| PriorFileError::Invalid {
            path: path.to_owned(),
            message,
        })?;
        let name = path
            .file_name()
            .map_or_else(|| "prior".into(), |n| n.to_string_lossy().into_owned());
        let tmp = path.with_file_name(format!(".{name}.tmp{}", std::process::id()));
        let res = std::fs::write(&tmp, text).and_then(|_| std::fs::rename(&tmp, path));
        if res.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        res.map_err(io)
    }

    /// Serialises to the JSON document described in the module docs; fails on a non-finite number.
    pub fn to_json(&self) -> Result<String, String> {
        let k = self.pose.n_components();
        let file = FileV1 {
            format: FORMAT.into(),
            version: VERSION,
            coordinates: COORD_NAMES.iter().map(|s| s.to_string()).collect(),
            pose: PoseSection {
                first_coordinate: POSE_OFFSET,
                coordinates: COORD_NAMES[POSE_OFFSET..]
                    .iter()
                    .map(|s| s.to_string())
                    .collect(),
                n_components: k,
                weights: self.pose.weights().to_vec(),
                means: self.pose.means().iter().map(|m| m.to_vec()).collect(),
                covariances: self.pose.covariances().iter().map(mat_to_vec).collect(),
                precision_cholesky: (0..k)
                    .map(|j| mat_to_vec(self.pose.precision_cholesky(j)))
                    .collect(),
                log_constants: (0..k).map(|j| self.pose.component_constant(j)).collect(),
            },
            motion: MotionSection {
                window: self.motion.window(),
                method: self.training.motion.method,
                alpha: self.training.motion.alpha,
                frame: self.motion.frame(),
                input_layout: INPUT_LAYOUT.into(),
                coef: self
                    .motion
                    .coef()
                    .chunks_exact(N_COORDS * self.motion.window())
                    .map(|r| r.to_vec())
                    .collect(),
                intercept: self.motion.intercept().to_vec(),
                sigma: self.motion.sigma().to_vec(),
            },
            training: self.training.clone(),
            metrics: self.metrics.clone(),
        };
        let value = serde_json::to_value(&file).map_err(|e| e.to_string())?;
        if has_null(&value) {
            return Err("refusing to write a prior with a non-finite number".into());
        }
        // serialise the struct itself (not `value`) to keep the documented field order
        serde_json::to_string_pretty(&file).map_err(|e| e.to_string())
    }

    /// Parses a prior from JSON text (see [`Prior::read`]).
    fn from_json(text: &str) -> Result<Prior, FromJsonError> {
        let head: serde_json::Value = serde_json::from_str(text).map_err(FromJsonError::Json)?;
        let format = head.get("format").and_then(|v| v.as_str());
        if format != Some(FORMAT) {
            return Err(FromJsonError::Invalid(format!(
                "field `format` is {format:?}, expected \"{FORMAT}\""
            )));
        }
        let version = head.get("version").and_then(|v| v.as_u64());
        if version != Some(u64::from(VERSION)) {
            return Err(FromJsonError::Invalid(format!(
                "unsupported prior file version {version:?}; this build reads version {VERSION}"
            )));
        }
        let f: FileV1 = serde_json::from_value(head).map_err(FromJsonError::Json)?;
        let inv = FromJsonError::Invalid;
        if f.coordinates != COORD_NAMES {
            return Err(inv(format!(
                "`coordinates` must be the 28 reduced coordinates {COORD_NAMES:?}"
            )));
        }
        let p = &f.pose;
        if p.first_coordinate != POSE_OFFSET || p.coordinates != COORD_NAMES[POSE_OFFSET..] {
            return Err(inv(format!(
                "`pose` must cover coordinates {POSE_OFFSET}..28 ({}…)",
                COORD_NAMES[POSE_OFFSET]
            )));
        }
        let k = p.weights.len();
        if p.n_components != k || p.means.len() != k || p.covariances.len() != k {
            return Err(inv(format!(
                "`pose`: n_components {} but {} weights, {} means, {} covariances",
                p.n_components,
                k,
                p.means.len(),
                p.covariances.len()
            )));
        }
        let means = p
            .means
            .iter()
            .enumerate()
            .map(|(j, m)| to_array::<POSE_DIM>(m, &format!("pose.means[{j}]")))
            .collect::<Result<Vec<_>, _>>()
            .map_err(inv)?;
        let covs = p
            .covariances
            .iter()
            .enumerate()
            .map(|(j, c)| {
                if c.len() != POSE_DIM {
                    return Err(format!(
                        "pose.covariances[{j}] has {} rows, expected {POSE_DIM}",
                        c.len()
                    ));
                }
                let rows = c
                    .iter()
                    .enumerate()
                    .map(|(a, r)| to_array::<POSE_DIM>(r, &format!("pose.covariances[{j}][{a}]")))
                    .collect::<Result<Vec<_>, _>>()?;
                Ok(std::array::from_fn(|a| rows[a]))
            })
            .collect::<Result<Vec<_>, _>>()
            .map_err(inv)?;
        let pose = GaussianMixture::from_parts(p.weights.clone(), means, covs)
            .map_err(|e| inv(format!("`pose`: {e}")))?;
        let m = &f.motion;
        let n_in = N_COORDS * m.window;
        if m.coef.len() != N_COORDS || m.coef.iter().any(|r| r.len() != n_in) {
            return Err(inv(format!(
                "`motion.coef` must be 28 rows of 28·window = {n_in} entries"
            )));
        }
        let intercept = to_array::<N_COORDS>(&m.intercept, "motion.intercept").map_err(inv)?;
        let sigma = to_array::<N_COORDS>(&m.sigma, "motion.sigma").map_err(inv)?;
        let motion = MotionPrior::from_parts(m.window, m.coef.concat(), intercept, sigma)
            .map_err(|e| inv(format!("`motion`: {e}")))?
            .with_frame(m.frame);
        if f.training.motion.window != m.window
            || f.training.motion.frame != m.frame
            || f.training.gmm.n_components != k
        {
            return Err(inv(
                "`training` settings disagree with the stored model sizes".into(),
            ));
        }
        Ok(Prior {
            pose,
            motion,
            training: f.training,
            metrics: f.metrics,
        })
    }
}

enum FromJsonError {
    Json(serde_json::Error),
    Invalid(String),
}

fn to_array<const N: usize>(v: &[f64], what: &str) -> Result<[f64; N], String> {
    v.try_into()
        .map_err(|_| format!("`{what}` has {} entries, expected {N}", v.len()))
}

fn mat_to_vec<const D: usize>(m: &[[f64; D]; D]) -> Vec<Vec<f64>> {
    m.iter().map(|r| r.to_vec()).collect()
}

fn has_null(v: &serde_json::Value) -> bool {
    match v {
        serde_json::Value::Null => true,
        serde_json::Value::Array(a) => a.iter().any(has_null),
        serde_json::Value::Object(o) => o.values().any(has_null),
        _ => false,
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::{train, Dataset, Segment, State, TrainOptions};
    use rand::{Rng, SeedableRng};

    /// Synthetic trajectories: smooth sinusoids with noise, three segments.
    pub(crate) fn synthetic() -> Dataset {
        let mut rng = rand::rngs::StdRng::seed_from_u64(9);
        let segments = (0..3)
            .map(|s| {
                let states: Vec<State> = (0..80)
                    .map(|t| {
                        std::array::from_fn(|i| {
                            (0.05 * t as f64 * (1.0 + i as f64 / 10.0) + s as f64).sin()
                                + 0.01 * (rng.random::<f64>() - 0.5)
                        })
                    })
                    .collect();
                Segment {
                    name: s.to_string(),
                    frames: (0..80).collect(),
                    states,
                }
            })
            .collect();
        Dataset {
            source: "synthetic".into(),
            segments,
        }
    }

    fn small_prior() -> Prior {
        let mut opts = TrainOptions::default();
        opts.gmm.n_components = 2;
        train(&synthetic(), &opts).unwrap()
    }

    #[test]
    fn round_trips_exactly() {
        let p = small_prior();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.json");
        p.write(&path).unwrap();
        let q = Prior::read(&path).unwrap();
        assert_eq!(p, q);
        let x = crate::pose_of(&synthetic().segments[1].states[5]);
        assert_eq!(p.pose.nll(&x), q.pose.nll(&x));
        // no temporary file left behind
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn rejects_foreign_or_inconsistent_files() {
        let text = small_prior().to_json().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.json");
        let check = |t: String, needle: &str| {
            std::fs::write(&path, t).unwrap();
            let e = Prior::read(&path).unwrap_err().to_string();
            assert!(e.contains(needle), "{e}");
        };
        check(
            text.replace("\"version\": 1", "\"version\": 2"),
            "unsupported prior file version",
        );
        check(text.replace("acinonyx-prior", "other"), "field `format`");
        check(text.replace("\"base_x\"", "\"x\""), "`coordinates`");
        check(
            text.replacen("\"weights\": [", "\"weights\": [0.5, ", 1),
            "n_components",
        );
        check(text[..text.len() / 2].to_owned(), "not a valid prior file");
        assert!(Prior::read(&dir.path().join("missing.json")).is_err());
    }

    #[test]
    fn write_failure_leaves_no_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("no/such/dir/p.json");
        assert!(small_prior().write(&path).is_err());
        assert!(!path.exists());
        let mut p = small_prior();
        p.metrics.lr_train_rmse = f64::NAN;
        let ok = dir.path().join("p.json");
        assert!(p.write(&ok).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
