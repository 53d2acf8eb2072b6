//! The `Reconstruction` class: a finished reconstruction as NumPy arrays and dicts.

use crate::{error, json_to_py};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// The result of `reconstruct` or `reconstruct_arrays`.
///
/// Arrays are NumPy float64; NaN where the method placed no point (the CSV files leave those fields
/// empty). `write(out_dir)` writes the command line's output folder.
#[pyclass(module = "acinonyx", frozen)]
pub struct Reconstruction {
    pub(crate) inner: acinonyx::Reconstruction,
}

fn grid<const N: usize>(rows: &[Vec<Option<[f64; N]>>], n_markers: usize) -> Array3<f64> {
    Array3::from_shape_fn((rows.len(), n_markers, N), |(f, m, k)| {
        rows[f][m].map_or(f64::NAN, |p| p[k])
    })
}

#[pymethods]
impl Reconstruction {
    /// Marker positions, frames × markers × 3 (world frame, m; NaN where no point was placed).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<f64>> {
        grid(&self.inner.positions, self.inner.markers.len()).into_pyarray(py)
    }

    /// Marker names (the positions' second axis), in skeleton order.
    #[getter]
    fn markers(&self) -> Vec<String> {
        self.inner.markers.clone()
    }

    /// Video frame numbers (the positions' first axis), int64.
    #[getter]
    fn frames<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<i64>> {
        PyArray1::from_slice(py, &self.inner.frames)
    }

    /// Camera names.
    #[getter]
    fn cameras(&self) -> Vec<String> {
        self.inner.cameras.clone()
    }

    /// Generalised coordinate names (the states' columns).
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        self.inner.coordinates.clone()
    }

    /// Generalised coordinates, frames × coordinates (FTE); None for the triangulation baseline.
    #[getter]
    fn states<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        let q = self.inner.states.as_ref()?;
        let n = self.inner.coordinates.len();
        Some(Array2::from_shape_fn((q.len(), n), |(f, c)| q[f][c]).into_pyarray(py))
    }

    /// Each marker position's covariance `[cxx, cxy, cxz, cyy, cyz, czz]` (m²), frames × markers × 6
    /// (NaN where a point is not determined); None when no position has one.
    #[getter]
    fn uncertainty<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray3<f64>>> {
        let u = &self.inner.uncertainty;
        if u.iter().flatten().all(Option::is_none) {
            return None;
        }
        Some(grid(u, self.inner.markers.len()).into_pyarray(py))
    }

    /// Reprojection errors of the observations used: a dict of equal-length arrays `camera` (index into
    /// `cameras`), `marker` (index into `markers`) and `px` (error, pixels).
    #[getter]
    fn reprojection<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let r = &self.inner.reprojection;
        let d = PyDict::new(py);
        let cam: Vec<i64> = r.iter().map(|e| e.0 as i64).collect();
        let marker: Vec<i64> = r.iter().map(|e| e.1 as i64).collect();
        let px: Vec<f64> = r.iter().map(|e| e.2).collect();
        d.set_item("camera", cam.into_pyarray(py))?;
        d.set_item("marker", marker.into_pyarray(py))?;
        d.set_item("px", px.into_pyarray(py))?;
        Ok(d)
    }

    /// Joint torques of a physics run (`method="physics"`), else None: a dict with `frames` (int64, the
    /// frames that carry the equations of motion: all but the first and the last), `names` (one per
    /// motor axis, torques.csv's columns) and `values` (frames × names, N·m).
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(k) = &self.inner.kinetics else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("frames", PyArray1::from_slice(py, &k.frames))?;
        d.set_item("names", k.torque_names.clone())?;
        let n = k.torque_names.len();
        let values = Array2::from_shape_fn((k.torques.len(), n), |(r, c)| k.torques[r][c]);
        d.set_item("values", values.into_pyarray(py))?;
        Ok(Some(d))
    }

    /// Ground reaction forces of a physics run, else None: a dict with `frames` (int64), `feet` (names),
    /// `force` (frames × feet × 3, world frame, N) and `in_contact` (frames × feet, bool): grf.csv's
    /// content.
    #[getter]
    fn grf<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(k) = &self.inner.kinetics else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        d.set_item("frames", PyArray1::from_slice(py, &k.frames))?;
        d.set_item("feet", k.feet.clone())?;
        let (rows, n) = (k.grf.len(), k.feet.len());
        let force = Array3::from_shape_fn((rows, n, 3), |(r, f, c)| k.grf[r][f][c]);
        d.set_item("force", force.into_pyarray(py))?;
        let stance = Array2::from_shape_fn((rows, n), |(r, f)| k.stance[r][f]);
        d.set_item("in_contact", stance.into_pyarray(py))?;
        Ok(Some(d))
    }

    /// The centre of mass (com.csv) for a skeleton with inertial parameters, else None: a dict with
    /// `position` (frames × 3, m) and `velocity` (frames × 3, m/s, forward differences; NaN in the last
    /// frame).
    #[getter]
    fn com<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyDict>>> {
        let Some(c) = &self.inner.com else {
            return Ok(None);
        };
        let d = PyDict::new(py);
        let pos = Array2::from_shape_fn((c.position.len(), 3), |(f, k)| c.position[f][k]);
        let vel = Array2::from_shape_fn((c.velocity.len(), 3), |(f, k)| {
            c.velocity[f].map_or(f64::NAN, |v| v[k])
        });
        d.set_item("position", pos.into_pyarray(py))?;
        d.set_item("velocity", vel.into_pyarray(py))?;
        Ok(Some(d))
    }

    /// Everything summary.json holds, as a dict.
    #[getter]
    fn summary<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        json_to_py(py, &self.inner.summary)
    }

    /// Write the command line's output folder (positions.csv, states.csv, uncertainty.csv,
    /// summary.json and, with `plots` and a font, the SVG plots): all files or none; files of an
    /// earlier run that this one does not write are removed.
    #[pyo3(signature = (out_dir, *, plots = true))]
    fn write(&self, py: Python<'_>, out_dir: PathBuf, plots: bool) -> PyResult<()> {
        let rec = &self.inner;
        py.detach(|| rec.write(&out_dir, plots)).map_err(error)
    }

    /// The positions as a long pandas DataFrame: columns frame, marker, x, y, z (positions.csv's layout).
    /// Needs pandas.
    fn to_pandas<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let pd = py.import("pandas").map_err(|e| {
            pyo3::exceptions::PyImportError::new_err(format!(
                "Reconstruction.to_pandas needs pandas (pip install pandas): {e}"
            ))
        })?;
        let rec = &self.inner;
        let n = rec.frames.len() * rec.markers.len();
        let (mut frame, mut marker) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut xyz = [(); 3].map(|_| Vec::with_capacity(n));
        for (f, row) in rec.frames.iter().zip(&rec.positions) {
            for (m, p) in rec.markers.iter().zip(row) {
                frame.push(*f);
                marker.push(m.clone());
                for (k, column) in xyz.iter_mut().enumerate() {
                    column.push(p.map_or(f64::NAN, |p| p[k]));
                }
            }
        }
        let cols = PyDict::new(py);
        cols.set_item("frame", frame.into_pyarray(py))?;
        cols.set_item("marker", marker)?;
        for (name, v) in ["x", "y", "z"].into_iter().zip(xyz) {
            cols.set_item(name, v.into_pyarray(py))?;
        }
        pd.call_method1("DataFrame", (cols,))
    }

    fn __repr__(&self) -> String {
        let r = &self.inner;
        let s = &r.summary;
        format!(
            "<acinonyx.Reconstruction {}: {} frames × {} markers, {} cameras, reprojection median {} px>",
            s["method"].as_str().unwrap_or("?"),
            r.frames.len(),
            r.markers.len(),
            r.cameras.len(),
            s["reprojection_px"]["median"]
                .as_f64()
                .map_or("n/a".into(), |m| format!("{m:.2}"))
        )
    }
}
