//! `acinonyx export OUT_DIR --format F [--units U] --out FILE`.

use crate::{Format, Units};
use anyhow::Result;
use std::path::PathBuf;

/// Arguments of `acinonyx export`.
#[derive(clap::Args, Debug)]
pub struct ExportArgs {
    /// Output folder of `acinonyx reconstruct` (positions.csv, summary.json; reprojection.csv for
    /// Anipose's error, ncams and score columns).
    pub out_dir: PathBuf,
    /// File format.
    #[arg(long, value_enum)]
    pub format: Format,
    /// Length unit (default: mm for trc, c3d and anipose-csv; m for npy).
    #[arg(long, value_enum)]
    pub units: Option<Units>,
    /// File to write.
    #[arg(long)]
    pub out: PathBuf,
}

/// `acinonyx export`: write the file and say what was written.
pub fn run_export(a: &ExportArgs) -> Result<()> {
    let n = crate::write_export(&a.out_dir, a.format, a.units, &a.out)?;
    eprintln!("{} ({n} bytes)", a.out.display());
    Ok(())
}
