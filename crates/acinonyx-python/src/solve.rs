//! `reconstruct` and `reconstruct_arrays`: options from keyword arguments, the facade's load and solve
//! with the GIL released, progress through an optional callback.

use crate::reconstruction::Reconstruction;
use crate::{bad, error};
use acinonyx::ReconstructOptions;
use acinonyx::{ArrayCamera, ArrayPose, ArrayTrial, DistortionModel, LoadedTrial, Method};
use numpy::PyReadonlyArrayDyn;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The option names `reconstruct` accepts (the CLI's `reconstruct` options without `--out`, `--no-plots`).
pub const OPTION_NAMES: &[&str] = &[
    "start",
    "end",
    "cameras",
    "method",
    "prior",
    "skeleton",
    "animal",
    "fps",
    "likelihood",
    "max_iterations",
    "outlier_px",
    "side_slip",
    "no_pose_prior",
    "no_motion_prior",
    "init_states",
    "mono_depth",
    "mono_headings",
    "ground_sigma",
    "track",
    "calibration_units",
    "contacts",
    "ground_height",
    "physics_iterations",
    "stance_band",
    "grf_xy_max",
    "refine_encoder",
    "encoder_sd_mrad",
    "encoder_accel_sd",
];

/// The library's options from a dict of keyword arguments; `None` values keep the CLI's defaults. Values
/// are validated by the facade (`ReconstructOptions::validate`), with the CLI's messages.
pub fn options_from_dict(d: &Bound<'_, PyDict>) -> PyResult<ReconstructOptions> {
    let mut o = ReconstructOptions::default();
    let mut encoder = acinonyx::EncoderRefinement::default();
    let mut refine_encoder = false;
    for (k, v) in d.iter() {
        let key: String = k.extract()?;
        if v.is_none() {
            continue;
        }
        let typed = |what: &str, e: PyErr| bad(format!("{key}: expected {what} ({e})"));
        macro_rules! get {
            ($t:ty, $what:expr) => {
                v.extract::<$t>().map_err(|e| typed($what, e))?
            };
        }
        match key.as_str() {
            "start" => o.start = Some(get!(i64, "a frame number")),
            "end" => o.end = Some(get!(i64, "a frame number")),
            "cameras" => {
                o.cameras = Some(if let Ok(s) = v.extract::<String>() {
                    s.split(',').map(str::to_string).collect()
                } else {
                    get!(Vec<String>, "a list of camera names")
                })
            }
            "method" => {
                o.method = match get!(String, "\"fte\", \"tri\" or \"physics\"").as_str() {
                    "fte" => Method::Fte,
                    "tri" => Method::Tri,
                    "physics" => Method::Physics,
                    other => {
                        return Err(bad(format!(
                    "method: unknown method `{other}` (expected \"fte\", \"tri\" or \"physics\")"
                )))
                    }
                }
            }
            "prior" => o.prior = Some(get!(PathBuf, "a prior file path")),
            "skeleton" => o.skeleton = Some(get!(String, "a skeleton name or file")),
            "animal" => o.animal = Some(get!(String, "an animal name")),
            "fps" => o.fps = Some(get!(f64, "a frame rate (Hz)")),
            "likelihood" => o.likelihood = get!(f64, "a threshold in [0, 1)"),
            "max_iterations" => o.max_iterations = Some(get!(usize, "a number of iterations ≥ 0")),
            "outlier_px" => o.outlier_px = Some(get!(f64, "a distance in px")),
            "side_slip" => o.side_slip = get!(f64, "σ in m/s"),
            "no_pose_prior" => o.no_pose_prior = get!(bool, "True or False"),
            "no_motion_prior" => o.no_motion_prior = get!(bool, "True or False"),
            "init_states" => o.init_states = Some(get!(PathBuf, "a states.csv path")),
            "mono_depth" => {
                o.mono_depth = match get!(String, "\"trunk\" or \"segments\"").as_str() {
                    "trunk" => acinonyx::MonocularDepth::Trunk,
                    "segments" => acinonyx::MonocularDepth::Segments,
                    other => {
                        return Err(bad(format!(
                        "mono_depth: unknown value `{other}` (expected \"trunk\" or \"segments\")"
                    )))
                    }
                }
            }
            "mono_headings" => o.mono_headings = Some(get!(bool, "True or False")),
            "ground_sigma" => {
                o.ground = if let Ok(s) = v.extract::<String>() {
                    if s != "off" {
                        return Err(bad(format!(
                            "ground_sigma: unknown value `{s}` (expected \"off\", a σ below the ground plane in m, or two σ's below and above it)"
                        )));
                    }
                    None
                } else if let Ok(below) = v.extract::<f64>() {
                    Some((below, f64::INFINITY))
                } else {
                    Some(get!(
                        (f64, f64),
                        "\"off\", a σ (m) below the ground plane, or two: below and above it"
                    ))
                }
            }
            "track" => o.track = Some(get!(usize, "a SLEAP track index ≥ 0")),
            "calibration_units" => {
                o.calibration_units = match get!(String, "\"mm\" or \"m\"").as_str() {
                    "mm" => acinonyx::CalibrationUnits::Mm,
                    "m" => acinonyx::CalibrationUnits::M,
                    other => {
                        return Err(bad(format!(
                            "calibration_units: unknown unit `{other}` (expected \"mm\" or \"m\")"
                        )))
                    }
                }
            }
            "contacts" => o.contacts = Some(get!(PathBuf, "a contact JSON path")),
            "ground_height" => o.ground_height = Some(get!(f64, "a height (m)")),
            "stance_band" => o.stance_band = Some(get!(f64, "a half-width (m)")),
            "grf_xy_max" => o.grf_xy_max = Some(get!(f64, "a force (body weights)")),
            "refine_encoder" => refine_encoder = get!(bool, "True or False"),
            "encoder_sd_mrad" => encoder.sd_rad = get!(f64, "a σ in mrad") * 1e-3,
            "encoder_accel_sd" => encoder.accel_sd = get!(f64, "a σ in rad/s²"),
            "physics_iterations" => {
                o.physics_iterations = Some(get!(usize, "a number of iterations ≥ 1"))
            }
            _ => {
                return Err(bad(format!(
                    "unknown option `{key}` (expected one of {})",
                    OPTION_NAMES.join(", ")
                )))
            }
        }
    }
    o.refine_encoder = refine_encoder.then_some(encoder);
    o.validate().map_err(error)?;
    Ok(o)
}

/// Load with `load` and reconstruct, all with the GIL released; `progress(iteration, max_iterations,
/// cost)` is called after each solver iteration with the GIL held. An exception raised by the callback
/// stops further calls and is raised once the solve returns.
fn solve(
    py: Python<'_>,
    opts: ReconstructOptions,
    progress: Option<Py<PyAny>>,
    load: impl FnOnce(&ReconstructOptions) -> anyhow::Result<LoadedTrial> + Send,
) -> PyResult<Reconstruction> {
    let mut callback_error: Option<PyErr> = None;
    let result = py.detach(|| {
        let trial = load(&opts)?;
        acinonyx::reconstruct(&trial, &opts, &mut |p| {
            if let (Some(cb), None) = (&progress, &callback_error) {
                Python::attach(|py| {
                    if let Err(e) = cb.call1(py, (p.iteration, p.max_iterations, p.cost)) {
                        callback_error = Some(e);
                    }
                });
            }
        })
    });
    if let Some(e) = callback_error {
        return Err(e);
    }
    Ok(Reconstruction {
        inner: result.map_err(error)?,
    })
}

/// Reconstruct a trial folder (see the package's `reconstruct`).
#[pyfunction]
#[pyo3(signature = (trial_dir, options, progress = None))]
pub fn reconstruct(
    py: Python<'_>,
    trial_dir: PathBuf,
    options: &Bound<'_, PyDict>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Reconstruction> {
    let opts = options_from_dict(options)?;
    solve(py, opts, progress, |o| acinonyx::load_trial(&trial_dir, o))
}

/// One camera as the package passes it: name, K (9, row-major), distortion coefficients, model name,
/// R (9 per pose, row-major), t (3 per pose), whether R and t are per frame.
type CameraArg = (
    Option<String>,
    Vec<f64>,
    Vec<f64>,
    String,
    Vec<f64>,
    Vec<f64>,
    bool,
);

fn mat3(v: &[f64]) -> [[f64; 3]; 3] {
    [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]
}

fn camera(i: usize, c: CameraArg, n_frames: usize) -> PyResult<ArrayCamera> {
    let (name, k, d, model, r, t, per_frame) = c;
    let poses = if per_frame { n_frames } else { 1 };
    if k.len() != 9 {
        return Err(bad(format!("cameras[{i}].K: expected a 3 × 3 matrix")));
    }
    if r.len() != 9 * poses || t.len() != 3 * poses {
        return Err(bad(format!(
            "cameras[{i}]: expected R 3 × 3 and t of 3 (or frames × 3 × 3 and frames × 3 for a moving camera, {n_frames} frames)"
        )));
    }
    let pose = if per_frame {
        ArrayPose::PerFrame {
            r: r.chunks(9).map(mat3).collect(),
            t: t.chunks(3).map(|t| [t[0], t[1], t[2]]).collect(),
        }
    } else {
        ArrayPose::Fixed {
            r: mat3(&r),
            t: [t[0], t[1], t[2]],
        }
    };
    Ok(ArrayCamera {
        name,
        k: mat3(&k),
        d,
        model: DistortionModel::from_name(&model)
            .map_err(|e| bad(format!("cameras[{i}].model: {e:#}")))?,
        pose,
    })
}

/// Reconstruct from arrays in memory (see the package's `reconstruct_arrays`).
#[pyfunction]
#[pyo3(signature = (points, cameras, markers, fps, likelihood, image_size, first_frame, ground_plane_height, options, progress = None))]
#[allow(clippy::too_many_arguments)]
pub fn reconstruct_arrays(
    py: Python<'_>,
    points: PyReadonlyArrayDyn<'_, f64>,
    cameras: Vec<CameraArg>,
    markers: Option<Vec<String>>,
    fps: f64,
    likelihood: Option<PyReadonlyArrayDyn<'_, f64>>,
    image_size: (u32, u32),
    first_frame: i64,
    ground_plane_height: Option<f64>,
    options: &Bound<'_, PyDict>,
    progress: Option<Py<PyAny>>,
) -> PyResult<Reconstruction> {
    let opts = options_from_dict(options)?;
    let shape = points.as_array().shape().to_vec();
    if shape.len() != 4 || shape[3] != 2 {
        return Err(bad(format!(
            "points: expected an array cameras × frames × markers × 2, got shape {shape:?}"
        )));
    }
    let (nc, nf, nm) = (shape[0], shape[1], shape[2]);
    if nc != cameras.len() {
        return Err(bad(format!(
            "points: {nc} cameras on the first axis, but {} camera dicts",
            cameras.len()
        )));
    }
    let markers = match markers {
        Some(m) => m,
        None => {
            let name = opts.skeleton.as_deref().unwrap_or("acinoset");
            acinonyx::load_skeleton(name, opts.animal.as_deref())
                .map_err(error)?
                .marker_names()
                .iter()
                .map(|s| s.to_string())
                .collect()
        }
    };
    if nm != markers.len() {
        return Err(bad(format!(
            "points: {nm} markers on the third axis, but {} marker names (default: the skeleton's markers, in order)",
            markers.len()
        )));
    }
    let likelihood = match likelihood {
        Some(l) => {
            if l.as_array().shape() != &shape[..3] {
                return Err(bad(format!(
                    "likelihood: expected shape cameras × frames × markers {:?}, got {:?}",
                    &shape[..3],
                    l.as_array().shape()
                )));
            }
            Some(l.as_array().iter().copied().collect())
        }
        None => None,
    };
    let cameras = cameras
        .into_iter()
        .enumerate()
        .map(|(i, c)| camera(i, c, nf))
        .collect::<PyResult<Vec<_>>>()?;
    let arrays = ArrayTrial {
        cameras,
        markers,
        n_frames: nf,
        first_frame,
        points: points.as_array().iter().copied().collect(),
        likelihood,
        fps,
        image_size: [image_size.0, image_size.1],
        ground_plane_height,
    };
    solve(py, opts, progress, |o| {
        acinonyx::trial_from_arrays(arrays, o)
    })
}
