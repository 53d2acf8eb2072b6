//! # acinonyx-export
//!
//! A reconstruction's marker trajectories (an output folder, read as [`acinonyx_report::Results`]) in
//! the formats other tools read:
//!
//! * [`Format::Trc`]: OpenSim's marker file (tab-separated; Y up, as OpenSim's ground frame is).
//! * [`Format::C3d`]: C3D, little-endian (Intel) float data, POINT group with labels, units and rate.
//! * [`Format::Npy`]: NumPy `.npy`, frames × markers × 3, float64, NaN where a marker has no estimate.
//! * [`Format::AniposeCsv`]: Anipose's pose-3d CSV (`<marker>_x, _y, _z, _error, _ncams, _score`, then
//!   `M_ij`, `center_i`, `fnum`).
//!
//! [`export`] renders a file in memory; [`write_export`] writes it all-or-nothing.

pub mod anipose;
pub mod c3d;
pub mod cli;
pub mod npy;
pub mod trc;

pub use cli::{run_export, ExportArgs};

use acinonyx_report::Results;
use anyhow::{Context, Result};
use std::path::Path;

/// An export format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Format {
    /// OpenSim TRC.
    Trc,
    /// C3D.
    C3d,
    /// NumPy .npy (frames × markers × 3, float64).
    Npy,
    /// Anipose pose-3d CSV.
    AniposeCsv,
}

impl Format {
    /// The unit used when none is given: millimetres for TRC, C3D and Anipose (their tools' custom),
    /// metres (the output folder's unit) for NPY.
    pub fn default_units(self) -> Units {
        match self {
            Format::Npy => Units::M,
            _ => Units::Mm,
        }
    }

    /// The usual file extension.
    pub fn extension(self) -> &'static str {
        match self {
            Format::Trc => "trc",
            Format::C3d => "c3d",
            Format::Npy => "npy",
            Format::AniposeCsv => "csv",
        }
    }
}

/// Length unit of an export.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Units {
    /// Millimetres.
    Mm,
    /// Metres.
    M,
}

impl Units {
    /// Factor from metres.
    pub fn scale(self) -> f64 {
        match self {
            Units::Mm => 1000.0,
            Units::M => 1.0,
        }
    }

    /// The unit's symbol.
    pub fn symbol(self) -> &'static str {
        match self {
            Units::Mm => "mm",
            Units::M => "m",
        }
    }
}

/// `results` in `format` and `units`, rendered in memory.
pub fn export(results: &Results, format: Format, units: Units) -> Result<Vec<u8>> {
    if results.frames.is_empty() || results.markers.is_empty() {
        anyhow::bail!(
            "{}: nothing to export (no frames or no markers)",
            results.name
        );
    }
    match format {
        Format::Trc => trc::trc(results, units).map(String::into_bytes),
        Format::C3d => c3d::c3d(results, units),
        Format::Npy => npy::npy(results, units),
        Format::AniposeCsv => Ok(anipose::pose3d_csv(results, units).into_bytes()),
    }
}

/// Write `bytes` to `path` all-or-nothing: into a temporary sibling first, then renamed.
pub fn write_file(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .with_context(|| format!("{}: not a file name", path.display()))?
        .to_string_lossy();
    if path.is_dir() {
        anyhow::bail!("{}: is a folder", path.display());
    }
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => ".".into(),
    };
    std::fs::create_dir_all(&parent)
        .with_context(|| format!("{}: cannot create", parent.display()))?;
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::Error::new(e).context(format!("{}: cannot write", path.display()))
    })?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::Error::new(e).context(format!("{}: cannot write", path.display()))
    })
}

/// Read the output folder `dir`, export it and write `out` all-or-nothing. Returns the bytes written.
pub fn write_export(dir: &Path, format: Format, units: Option<Units>, out: &Path) -> Result<usize> {
    let results = Results::read_folder(dir)?;
    let bytes = export(&results, format, units.unwrap_or(format.default_units()))?;
    write_file(out, &bytes)?;
    Ok(bytes.len())
}
