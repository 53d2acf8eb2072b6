//! [`write_index`]: the `index.html` of a batch run, one table row per trial linking its report.

use crate::html::escape;
use anyhow::{Context, Result};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// One trial of a batch: what the index table shows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexRow {
    /// Trial name.
    pub trial: String,
    /// Link to the trial's report, relative to the index file (e.g. `lily/report.html`); `None` when
    /// there is no report (a failed trial).
    pub report: Option<String>,
    /// Frames reconstructed.
    pub frames: Option<usize>,
    /// Cameras used.
    pub cameras: Option<usize>,
    /// Method (`fte`, `tri`).
    pub method: Option<String>,
    /// Solver iterations.
    pub iterations: Option<usize>,
    /// Median reprojection error (px).
    pub reprojection_median_px: Option<f64>,
    /// Wall time (s).
    pub seconds: Option<f64>,
    /// `ok`, `skipped`, `failed`, …
    pub status: String,
    /// The error of a failed trial.
    pub error: Option<String>,
}

impl IndexRow {
    /// A row filled from a run's summary.json (frames, cameras, method, iterations, reprojection
    /// median, total seconds).
    pub fn from_summary(
        trial: &str,
        report: Option<String>,
        status: &str,
        summary: &Value,
    ) -> IndexRow {
        IndexRow {
            trial: trial.into(),
            report,
            frames: summary["frames"]["count"].as_u64().map(|v| v as usize),
            cameras: summary["cameras"].as_array().map(Vec::len),
            method: summary["method"].as_str().map(String::from),
            iterations: summary["iterations"].as_u64().map(|v| v as usize),
            reprojection_median_px: summary["reprojection_px"]["median"].as_f64(),
            seconds: summary["total_seconds"].as_f64(),
            status: status.into(),
            error: None,
        }
    }
}

/// The index page's HTML (self-contained, like the reports).
pub fn index_html(title: &str, rows: &[IndexRow]) -> String {
    let opt = |v: Option<String>| v.unwrap_or_else(|| "–".into());
    let mut body = String::new();
    for r in rows {
        let name = match &r.report {
            Some(href) => format!("<a href=\"{}\">{}</a>", escape(href), escape(&r.trial)),
            None => escape(&r.trial),
        };
        writeln!(
            body,
            "<tr class=\"{cls}\"><td>{name}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            opt(r.frames.map(|v| v.to_string())),
            opt(r.cameras.map(|v| v.to_string())),
            escape(&opt(r.method.clone())),
            opt(r.iterations.map(|v| v.to_string())),
            opt(r.reprojection_median_px.map(|v| format!("{v:.2}"))),
            opt(r.seconds.map(|v| format!("{v:.2}"))),
            escape(&r.status),
            escape(r.error.as_deref().unwrap_or("")),
            cls = if r.error.is_some() { "bad" } else { "" },
        )
        .unwrap();
    }
    format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n\
         <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'\">\n\
         <style>body{{font:13px system-ui,sans-serif;margin:12px;background:#15171c;color:#dde1e8}}a{{color:#7fb8ff}}\
         table{{border-collapse:collapse}}td,th{{padding:2px 8px;border-bottom:1px solid #2c313b;text-align:left}}\
         td:nth-child(n+2):nth-child(-n+7){{text-align:right}}tr.bad td{{color:#ff8c8c}}</style></head><body>\n\
         <h1>{t}</h1>\n<table><tr><th>trial</th><th>frames</th><th>cameras</th><th>method</th><th>iterations</th>\
         <th>reprojection median (px)</th><th>seconds</th><th>status</th><th>error</th></tr>\n{body}</table>\n</body></html>\n",
        t = escape(title),
    )
}

/// Write `index.html` (`path`) for `rows`: written to a temporary sibling and renamed, so a reader
/// never sees half a page.
pub fn write_index(path: &Path, title: &str, rows: &[IndexRow]) -> Result<()> {
    let tmp = path.with_extension(format!("html.partial-{}", std::process::id()));
    std::fs::write(&tmp, index_html(title, rows))
        .with_context(|| format!("{}: cannot write", path.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        anyhow::Error::new(e).context(format!("{}: cannot write", path.display()))
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn the_index_links_each_report_and_shows_failures_with_their_error() {
        let s = json!({"frames": {"count": 100}, "cameras": ["a", "b"], "method": "fte", "iterations": 12,
            "reprojection_px": {"median": 3.456}, "total_seconds": 1.5});
        let ok = IndexRow::from_summary("lily", Some("lily/report.html".into()), "ok", &s);
        assert_eq!(
            (ok.frames, ok.cameras, ok.iterations),
            (Some(100), Some(2), Some(12))
        );
        let bad = IndexRow {
            trial: "broken<1>".into(),
            status: "failed".into(),
            error: Some("points2d/cam1.csv: line 7: bad".into()),
            ..Default::default()
        };
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("index.html");
        write_index(&p, "batch", &[ok, bad]).unwrap();
        let h = std::fs::read_to_string(&p).unwrap();
        assert!(h.contains("<a href=\"lily/report.html\">lily</a>"), "{h}");
        assert!(
            h.contains("3.46") && h.contains("broken&lt;1&gt;") && h.contains("line 7: bad"),
            "{h}"
        );
        assert_eq!(std::fs::read_dir(d.path()).unwrap().count(), 1);
    }
}
