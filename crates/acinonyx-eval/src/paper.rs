//! The monocular paper's published figures for the test set (`testset/paper_metrics_dev_trials.csv`)
//! and the test set's trial folders: what the comparisons with the paper (the real-data tests, the
//! ablation study, the benchmarks) read.

use crate::read::read_table;
use crate::{EvalError, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// One row of `paper_metrics_dev_trials.csv`: one paper method on one trial.
#[derive(Clone, Debug, Deserialize, PartialEq)]
pub struct PaperMetrics {
    /// The trial as the paper names it, e.g. `2019_03_09/jules/flick1` (`metadata.json` → `trial`).
    pub trial: String,
    /// `mono_default`, `mono_data_driven` or `mono_physics_based`.
    pub method: String,
    /// 0-based index of the monocular camera.
    pub cam_index0: usize,
    /// Frames of the trial.
    pub n_frames: usize,
    /// MPE (mm).
    pub mpe_mm: f64,
    /// MPJPE (mm).
    pub mpjpe_mm: f64,
    /// CVE (m/s).
    pub cve_mps: f64,
    /// Smoothness error (mm).
    pub smoothness_mm: f64,
    /// The optimiser's wall time on the authors' machine (s).
    pub time_s: f64,
}

/// Read `paper_metrics_dev_trials.csv` (header `trial,method,cam_index0,n_frames,mpe_mm,mpjpe_mm,
/// cve_mps,smoothness_mm,time_s`, columns in any order). A missing column, a field that is not a
/// number or a non-finite number is an error naming the file and line.
pub fn read_paper_metrics(path: &Path) -> Result<Vec<PaperMetrics>> {
    let bytes = std::fs::read(path).map_err(|e| EvalError::Io {
        path: path.to_path_buf(),
        err: e,
        hint: String::new(),
    })?;
    let (header, records) = read_table(path, &bytes)?;
    let header = csv::StringRecord::from(header);
    let mut rows = vec![];
    for rec in records {
        let line = rec.line;
        let row: PaperMetrics = csv::StringRecord::from(rec.fields)
            .deserialize(Some(&header))
            .map_err(|e| EvalError::Line {
                path: path.to_path_buf(),
                line,
                msg: acinonyx_text::csv_message(&e),
            })?;
        let numbers = [
            ("mpe_mm", row.mpe_mm),
            ("mpjpe_mm", row.mpjpe_mm),
            ("cve_mps", row.cve_mps),
            ("smoothness_mm", row.smoothness_mm),
            ("time_s", row.time_s),
        ];
        if let Some((name, v)) = numbers.iter().find(|(_, v)| !v.is_finite()) {
            return Err(EvalError::Line {
                path: path.to_path_buf(),
                line,
                msg: format!("column `{name}`: {v} is not a finite number"),
            });
        }
        rows.push(row);
    }
    if rows.is_empty() {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: "no rows (expected one per trial and method)".into(),
        });
    }
    Ok(rows)
}

/// Mean (MPE mm, MPJPE mm, CVE m/s, time s) of one method over the rows that have it; None if none do.
pub fn method_means(rows: &[PaperMetrics], method: &str) -> Option<[f64; 4]> {
    let sel: Vec<&PaperMetrics> = rows.iter().filter(|r| r.method == method).collect();
    if sel.is_empty() {
        return None;
    }
    let n = sel.len() as f64;
    let mean = |f: fn(&PaperMetrics) -> f64| sel.iter().map(|r| f(r)).sum::<f64>() / n;
    Some([
        mean(|r| r.mpe_mm),
        mean(|r| r.mpjpe_mm),
        mean(|r| r.cve_mps),
        mean(|r| r.time_s),
    ])
}

/// The trial folders of a test-set directory (the sub-folders with a `metadata.json`), sorted by name.
pub fn testset_trials(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|err| EvalError::Io {
        path: dir.to_path_buf(),
        err,
        hint: " (expected the test-set folder: one sub-folder per trial)".into(),
    })?;
    let mut trials: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("metadata.json").is_file())
        .collect();
    trials.sort();
    if trials.is_empty() {
        return Err(EvalError::File {
            path: dir.to_path_buf(),
            msg: "no trial folders (sub-folders with a metadata.json)".into(),
        });
    }
    Ok(trials)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let p = std::env::temp_dir().join(format!("acinonyx-paper-{}-{name}", std::process::id()));
        std::fs::write(&p, text).unwrap();
        p
    }

    const HEADER: &str =
        "trial,method,cam_index0,n_frames,mpe_mm,mpjpe_mm,cve_mps,smoothness_mm,time_s\n";

    #[test]
    fn reads_rows_and_averages_a_method() {
        let p = write(
            "ok.csv",
            &format!(
                "{HEADER}a/b,mono_default,4,34,100.0,50.0,1.0,10.0,20.0\n\
                 c/d,mono_default,1,30,200.0,70.0,0.5,12.0,10.0\n\
                 c/d,mono_data_driven,1,30,90.0,40.0,0.4,8.0,30.0\n"
            ),
        );
        let rows = read_paper_metrics(&p).unwrap();
        assert_eq!(rows.len(), 3);
        assert_eq!(rows[0].trial, "a/b");
        assert_eq!(rows[1].cam_index0, 1);
        assert_eq!(
            method_means(&rows, "mono_default"),
            Some([150.0, 60.0, 0.75, 15.0])
        );
        assert_eq!(method_means(&rows, "mono_physics_based"), None);
        std::fs::remove_file(p).ok();
    }

    #[test]
    fn malformed_files_are_errors_naming_file_and_line() {
        let cases = [
            (
                "nan.csv",
                format!("{HEADER}a/b,mono_default,4,34,NaN,50.0,1.0,10.0,20.0\n"),
                "line 2: column `mpe_mm`",
            ),
            (
                "text.csv",
                format!("{HEADER}a/b,mono_default,4,34,100,fifty,1.0,10.0,20.0\n"),
                "line 2",
            ),
            (
                "short.csv",
                "trial,method,n_frames\na/b,mono_default,34\n".to_string(),
                "line 2",
            ),
            ("empty.csv", HEADER.to_string(), "no rows"),
        ];
        for (name, text, want) in cases {
            let p = write(name, &text);
            let e = read_paper_metrics(&p).unwrap_err().to_string();
            assert!(e.contains(&p.display().to_string()), "{name}: {e}");
            assert!(e.contains(want), "{name}: {e}");
            std::fs::remove_file(p).ok();
        }
        let missing = std::env::temp_dir().join("acinonyx-paper-no-such-dir");
        let e = testset_trials(&missing).unwrap_err().to_string();
        assert!(e.contains("acinonyx-paper-no-such-dir"), "{e}");
    }
}
