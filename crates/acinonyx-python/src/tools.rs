//! The other subcommands as functions: `train_prior` (and the `Prior` class), `evaluate`, `track_sim`,
//! `skeleton`. Their keyword arguments are parsed by the CLI's own argument definitions, so defaults,
//! accepted values and messages are the command line's.

use crate::{bad, error, json_to_py};
use clap::Parser;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};
use std::path::PathBuf;

/// Keyword arguments as command-line arguments: `name=value` → `--name=value` (underscores become
/// dashes), `True` → `--name`, `False`/`None` → nothing, a list or tuple → comma-separated values.
pub fn argv_from_kwargs(d: &Bound<'_, PyDict>) -> PyResult<Vec<String>> {
    let mut argv = vec![];
    for (k, v) in d.iter() {
        let flag = format!("--{}", k.extract::<String>()?.replace('_', "-"));
        if v.is_none() {
            continue;
        }
        if let Ok(b) = v.cast::<pyo3::types::PyBool>() {
            if b.is_true() {
                argv.push(flag);
            }
            continue;
        }
        let text = if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
            v.try_iter()?
                .map(|x| x.and_then(|x| Ok(x.str()?.to_string())))
                .collect::<PyResult<Vec<_>>>()?
                .join(",")
        } else if let Ok(p) = v.extract::<PathBuf>() {
            p.to_string_lossy().into_owned()
        } else {
            v.str()?.to_string()
        };
        // `--name=value`, so that a negative number is a value and not a flag.
        argv.push(format!("{flag}={text}"));
    }
    Ok(argv)
}

/// Parse `argv` with the CLI's definitions; a clap error becomes an `AcinonyxError` with its first line.
fn parse<P: Parser>(argv: Vec<String>) -> PyResult<P> {
    P::try_parse_from(argv).map_err(|e| {
        let text = e.render().to_string();
        let first = text.lines().next().unwrap_or("invalid arguments");
        bad(first.strip_prefix("error: ").unwrap_or(first).to_string())
    })
}

#[derive(Parser)]
#[command(name = "train_prior", no_binary_name = true)]
struct TrainCli {
    #[command(flatten)]
    args: acinonyx_prior::PriorTrainArgs,
}

#[derive(Parser)]
#[command(name = "evaluate", no_binary_name = true)]
struct EvaluateCli {
    #[command(flatten)]
    args: acinonyx_eval::EvaluateArgs,
}

#[derive(Parser)]
#[command(name = "track_sim", no_binary_name = true)]
struct TrackSimCli {
    #[command(flatten)]
    args: acinonyx_tracksim::TrackSimArgs,
}

/// A trained prior (GMM pose prior and linear motion prior), as `acinonyx prior train` writes it.
#[pyclass(module = "acinonyx", frozen)]
pub struct Prior {
    inner: acinonyx_prior::Prior,
    path: std::sync::Mutex<Option<PathBuf>>,
}

#[pymethods]
impl Prior {
    /// Read and validate a prior file.
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Prior> {
        let inner = py
            .detach(|| acinonyx_prior::Prior::read(&path))
            .map_err(|e| error(e.into()))?;
        Ok(Prior {
            inner,
            path: Some(path).into(),
        })
    }

    /// Write the prior file (JSON, written to a temporary sibling and moved into place). The file is then
    /// what `reconstruct(prior=...)` reads for this object.
    fn save(&self, path: PathBuf) -> PyResult<()> {
        self.inner.write(&path).map_err(|e| {
            error(
                anyhow::Error::from(e).context(format!("writing the prior to {}", path.display())),
            )
        })?;
        *self.path.lock().unwrap_or_else(|p| p.into_inner()) = Some(path);
        Ok(())
    }

    /// The file this prior was last loaded from or saved to, if any.
    #[getter]
    fn path(&self) -> Option<PathBuf> {
        self.path.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }

    /// The prior file's text (JSON).
    fn to_json(&self) -> PyResult<String> {
        self.inner.to_json().map_err(bad)
    }

    /// How the prior was trained (data, segments, frames, settings), as a dict.
    #[getter]
    fn training<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(&self.inner.training).map_err(|e| error(e.into()))?;
        json_to_py(py, &v)
    }

    /// The fit's metrics (log-likelihood, RMSE, iterations, seconds), as a dict.
    #[getter]
    fn metrics<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = serde_json::to_value(&self.inner.metrics).map_err(|e| error(e.into()))?;
        json_to_py(py, &v)
    }

    fn __repr__(&self) -> String {
        let t = &self.inner.training;
        format!(
            "<acinonyx.Prior: GMM K = {}, motion window {}, trained on {} frames in {} segments>",
            t.gmm.n_components, t.motion.window, t.n_frames, t.n_segments
        )
    }
}

/// Train a prior (see the package's `train_prior`); keyword arguments as `acinonyx prior train`'s.
#[pyfunction]
#[pyo3(signature = (data, options))]
pub fn train_prior(py: Python<'_>, data: PathBuf, options: &Bound<'_, PyDict>) -> PyResult<Prior> {
    let mut argv = vec![
        "--data".into(),
        data.to_string_lossy().into_owned(),
        // Required by the command, not used here (`Prior::save` writes).
        "--out=-".into(),
    ];
    argv.extend(argv_from_kwargs(options)?);
    let cli: TrainCli = parse(argv)?;
    let (inner, _) = py
        .detach(|| acinonyx_prior::train_from_args(&cli.args))
        .map_err(error)?;
    Ok(Prior {
        inner,
        path: None.into(),
    })
}

/// Compare an estimate with a reference (see the package's `evaluate`): the `--json` report as a dict.
#[pyfunction]
#[pyo3(signature = (reference, estimate, options))]
pub fn evaluate<'py>(
    py: Python<'py>,
    reference: PathBuf,
    estimate: PathBuf,
    options: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut argv = vec![
        "--reference".into(),
        reference.to_string_lossy().into_owned(),
        "--estimate".into(),
        estimate.to_string_lossy().into_owned(),
    ];
    argv.extend(argv_from_kwargs(options)?);
    let cli: EvaluateCli = parse(argv)?;
    let report = py
        .detach(|| acinonyx_eval::evaluate(&cli.args))
        .map_err(error)?;
    let v = serde_json::to_value(&report).map_err(|e| error(e.into()))?;
    json_to_py(py, &v)
}

/// Simulate the rotating-camera rig (see the package's `track_sim`): summary.json's contents as a dict.
/// With `out`, also writes `acinonyx track-sim`'s files there.
#[pyfunction]
#[pyo3(signature = (options))]
pub fn track_sim<'py>(
    py: Python<'py>,
    options: &Bound<'py, PyDict>,
) -> PyResult<Bound<'py, PyAny>> {
    let mut argv = argv_from_kwargs(options)?;
    let out_given = argv.iter().any(|a| a.starts_with("--out="));
    if !out_given {
        // Required by the command, not used: nothing is written without `out`.
        argv.push("--out=-".to_string());
    }
    let cli: TrackSimCli = parse(argv)?;
    let args = &cli.args;
    if !out_given && args.write_logs {
        return Err(bad("write_logs needs out (the folder the logs go to)"));
    }
    let summary = py
        .detach(|| -> anyhow::Result<serde_json::Value> {
            let (cfg, sim, s) = acinonyx_tracksim::simulate_args(args)?;
            if out_given {
                acinonyx_tracksim::write_outputs(&args.out, &cfg, &sim, &s)?;
            }
            acinonyx_tracksim::summary_json(&cfg, &s)
        })
        .map_err(error)?;
    json_to_py(py, &summary)
}

/// A skeleton (built-in name or file) as a dict in the documented file format's layout.
#[pyfunction]
#[pyo3(signature = (name, animal = None))]
pub fn skeleton<'py>(
    py: Python<'py>,
    name: &str,
    animal: Option<&str>,
) -> PyResult<Bound<'py, PyAny>> {
    let sk = acinonyx::load_skeleton(name, animal).map_err(error)?;
    let v = serde_json::to_value(&sk.spec).map_err(|e| error(e.into()))?;
    json_to_py(py, &v)
}
