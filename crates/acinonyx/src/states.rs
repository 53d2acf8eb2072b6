//! `states.csv` as a warm start (`--init-states`): `frame` + one column per generalised coordinate.

use acinonyx_model::Skeleton;
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// Largest magnitude a generalised coordinate may have in a states file (metres or radians): anything
/// larger is not a pose but a broken file.
pub const MAX_COORDINATE: f64 = 1e5;

/// Coordinates per frame for `frames` from a states.csv with the skeleton's coordinate columns (in any
/// order; extra columns are ignored). Every requested frame must have a row.
pub fn read_states(path: &Path, sk: &Skeleton, frames: &[i64]) -> Result<Vec<Vec<f64>>> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    // Physical line of a byte offset, whatever the line endings (the CSV reader counts a CRLF file's
    // records, not its lines).
    let newlines: Vec<usize> = bytes
        .iter()
        .enumerate()
        .filter_map(|(i, &b)| (b == b'\n').then_some(i))
        .collect();
    let line_at = |byte: u64| {
        // The reader may place a record's start on the line break before it: step over breaks first.
        let start = bytes[(byte as usize).min(bytes.len())..]
            .iter()
            .position(|&b| b != b'\r' && b != b'\n')
            .map_or(bytes.len(), |k| byte as usize + k);
        newlines.partition_point(|&i| i < start) as u64 + 1
    };
    let mut r = csv::ReaderBuilder::new().from_reader(&bytes[..]);
    let header: Vec<String> = r
        .headers()
        .with_context(|| format!("{}: line 1: cannot read the header", path.display()))?
        .iter()
        .map(|h| h.trim_start_matches('\u{feff}').trim().to_string())
        .collect();
    if header.first().map(String::as_str) != Some("frame") {
        bail!(
            "{}: line 1: the first column must be 'frame'",
            path.display()
        );
    }
    let cols: Vec<usize> = sk
        .coord_names()
        .iter()
        .map(|n| {
            header.iter().position(|h| h == n).with_context(|| {
                format!(
                    "{}: line 1: no column '{n}' (skeleton '{}')",
                    path.display(),
                    sk.name()
                )
            })
        })
        .collect::<Result<_>>()?;
    let mut by_frame: BTreeMap<i64, (u64, Vec<f64>)> = BTreeMap::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| line_at(p.byte()));
            anyhow::anyhow!(
                "{}: line {line}: not a CSV row with {} fields",
                path.display(),
                header.len()
            )
        })?;
        let line = rec.position().map_or(0, |p| line_at(p.byte()));
        let cell = |k: usize| rec.get(k).unwrap_or("").trim();
        let frame: i64 = cell(0).parse().map_err(|_| {
            anyhow::anyhow!(
                "{}: line {line}: frame '{}' is not an integer",
                path.display(),
                cell(0)
            )
        })?;
        let values = cols
            .iter()
            .map(|&c| {
                let v: f64 = cell(c).parse().map_err(|_| {
                    anyhow::anyhow!(
                        "{}: line {line}: column '{}' is not a number: '{}'",
                        path.display(),
                        header[c],
                        cell(c)
                    )
                })?;
                if !(v.is_finite() && v.abs() <= MAX_COORDINATE) {
                    bail!(
                        "{}: line {line}: column '{}' = {} is not a coordinate (expected a finite value within ±{MAX_COORDINATE:e})",
                        path.display(),
                        header[c],
                        cell(c)
                    );
                }
                Ok(v)
            })
            .collect::<Result<Vec<f64>>>()?;
        if let Some((first, _)) = by_frame.insert(frame, (line, values)) {
            bail!(
                "{}: line {line}: frame {frame} appears twice (also on line {first})",
                path.display()
            );
        }
    }
    frames
        .iter()
        .map(|f| {
            by_frame
                .get(f)
                .map(|(_, v)| v.clone())
                .with_context(|| format!("{}: no row for frame {f}", path.display()))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn states(text: &str) -> Result<Vec<Vec<f64>>> {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("states.csv");
        std::fs::write(&p, text).unwrap();
        let sk = acinonyx_model::acinoset();
        read_states(&p, &sk, &[1, 2])
    }

    fn row(frame: &str, v: &str) -> String {
        let sk = acinonyx_model::acinoset();
        let n = sk.n_coords();
        format!("{frame},{}\n", vec![v; n].join(","))
    }

    fn header() -> String {
        format!(
            "frame,{}\n",
            acinonyx_model::acinoset().coord_names().join(",")
        )
    }

    #[test]
    fn reads_rows_and_names_bad_cells_by_physical_line() {
        let ok = header() + &row("1", "0.5") + &row("2", "0.25");
        let q = states(&ok).unwrap();
        assert_eq!(q[1][0], 0.25);
        let crlf = ok.replace('\n', "\r\n");
        assert_eq!(states(&crlf).unwrap(), q);

        let huge = (header() + &row("1", "0") + &row("2", "1e308")).replace('\n', "\r\n");
        let e = states(&huge).unwrap_err().to_string();
        assert!(e.contains("line 3") && e.contains("1e308"), "{e}");
        let e = states(&(header() + &row("1.5", "0")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2") && e.contains("not an integer"), "{e}");
        let e = states(&(header() + &row("1", "0") + &row("1", "0")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 3") && e.contains("also on line 2"), "{e}");
        let e = states(&(header() + &row("1", "0")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("no row for frame 2"), "{e}");
        let e = states("frame,x_0\n1,0\n").unwrap_err().to_string();
        assert!(e.contains("line 1: no column"), "{e}");
    }
}
