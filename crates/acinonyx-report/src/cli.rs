//! `acinonyx report OUT_DIR`: redo an output folder's report.html from the files in it.

use crate::results::Results;
use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// Arguments of `acinonyx report`.
#[derive(clap::Args, Debug)]
pub struct ReportArgs {
    /// Output folder of `acinonyx reconstruct` (summary.json, positions.csv and, when present,
    /// scene.json, reprojection.csv, uncertainty.csv, torques.csv, grf.csv).
    pub out_dir: PathBuf,
}

/// Read `dir` and write `dir/report.html` (to a temporary sibling first, then renamed). Returns the
/// page's path and size in bytes.
pub fn write_report(dir: &Path) -> Result<(PathBuf, usize)> {
    let results = Results::read_folder(dir)?;
    let html = crate::render(&results);
    let path = dir.join("report.html");
    let tmp = dir.join(format!(".report.html.partial-{}", std::process::id()));
    std::fs::write(&tmp, &html).with_context(|| format!("{}: cannot write", path.display()))?;
    std::fs::rename(&tmp, &path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::Error::new(e).context(format!("{}: cannot write", path.display()))
    })?;
    Ok((path, html.len()))
}

/// `acinonyx report`: write the page and say where.
pub fn run_report(a: &ReportArgs) -> Result<()> {
    let (path, n) = write_report(&a.out_dir)?;
    eprintln!("{} ({:.0} kB)", path.display(), n as f64 / 1e3);
    Ok(())
}
