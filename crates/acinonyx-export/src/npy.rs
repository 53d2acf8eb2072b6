//! NumPy `.npy`: frames × markers × 3, float64 (little-endian `<f8`, C order), NaN where a marker has
//! no estimate. The markers are in positions.csv's order (summary.json / the report list them).

use crate::Units;
use acinonyx_report::Results;
use anyhow::{Context, Result};
use npyz::WriterBuilder;

/// The `.npy` bytes of `r`.
pub fn npy(r: &Results, units: Units) -> Result<Vec<u8>> {
    let s = units.scale();
    let shape = [r.frames.len() as u64, r.markers.len() as u64, 3];
    let mut buf = vec![];
    let mut w = npyz::WriteOptions::<f64>::new()
        .default_dtype()
        .shape(&shape)
        .writer(&mut buf)
        .begin_nd()
        .context("npy: cannot start the array")?;
    let values = r
        .positions
        .iter()
        .flatten()
        .flat_map(|p| p.map_or([f64::NAN; 3], |p| p.map(|v| v * s)));
    w.extend(values).context("npy: cannot write")?;
    w.finish().context("npy: cannot finish")?;
    Ok(buf)
}
