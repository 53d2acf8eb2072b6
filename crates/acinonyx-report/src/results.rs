//! [`Results`]: what a report shows, and its reader of an output folder.

use crate::scene::Scene;
use anyhow::{bail, Context, Result};
use serde_json::Value;
use std::fmt::Write as _;
use std::path::Path;

/// One used 2-D observation: its reprojection error and likelihood (`reprojection.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// Video frame number.
    pub frame: i64,
    /// Camera index (into [`Results::cameras`]).
    pub camera: usize,
    /// Marker index (into [`Results::markers`]).
    pub marker: usize,
    /// The detector's likelihood, if the input had one.
    pub likelihood: Option<f64>,
    /// Distance (px) between the observation and the reconstructed point's projection.
    pub error_px: f64,
}

/// A per-frame table with a `frame` column and numeric columns (torques.csv, grf.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Column names after `frame`.
    pub columns: Vec<String>,
    /// Video frame numbers, one per row.
    pub frames: Vec<i64>,
    /// `values[row][column]`; `None` for an empty field.
    pub values: Vec<Vec<Option<f64>>>,
}

/// A reconstruction's results, as the report and the exports use them.
#[derive(Clone, Debug)]
pub struct Results {
    /// A name for the trial (its folder's name).
    pub name: String,
    /// Frame rate (Hz), if known.
    pub fps: Option<f64>,
    /// Video frame numbers.
    pub frames: Vec<i64>,
    /// Marker names.
    pub markers: Vec<String>,
    /// `positions[frame][marker]` (m, world frame, z up); `None` where there is no estimate.
    pub positions: Vec<Vec<Option<[f64; 3]>>>,
    /// Per frame and marker the covariance `[cxx, cxy, cxz, cyy, cyz, czz]` (m²); empty if unknown.
    pub uncertainty: Vec<Vec<Option<[f64; 6]>>>,
    /// Camera names.
    pub cameras: Vec<String>,
    /// The used observations with their reprojection errors, if known.
    pub observations: Option<Vec<Observation>>,
    /// Cameras and stick figure, if known.
    pub scene: Option<Scene>,
    /// summary.json.
    pub summary: Value,
    /// torques.csv: the table, or why it could not be read; `None` if absent.
    pub torques: Option<std::result::Result<Table, String>>,
    /// grf.csv, as `torques`.
    pub grf: Option<std::result::Result<Table, String>>,
}

impl Results {
    /// Read an output folder: summary.json and positions.csv (required); uncertainty.csv,
    /// reprojection.csv, scene.json, torques.csv and grf.csv when present. A present file that cannot be
    /// read is an error naming it (torques.csv and grf.csv, written by other commands, are kept as the
    /// error message instead, which the report shows).
    pub fn read_folder(dir: &Path) -> Result<Results> {
        if !dir.is_dir() {
            bail!("{}: not an output folder (no such folder)", dir.display());
        }
        let sp = dir.join("summary.json");
        let summary: Value = serde_json::from_str(
            &std::fs::read_to_string(&sp)
                .with_context(|| format!("{}: cannot read", sp.display()))?,
        )
        .with_context(|| format!("{}: not JSON", sp.display()))?;
        let traj = acinonyx_eval::read_positions_csv(&dir.join("positions.csv"))?;
        let markers = traj.marker_names.clone();
        let positions: Vec<Vec<Option<[f64; 3]>>> = traj
            .positions
            .iter()
            .map(|r| {
                r.iter()
                    .map(|p| p.iter().all(|v| v.is_finite()).then_some(*p))
                    .collect()
            })
            .collect();
        let cameras: Vec<String> = summary["cameras"]
            .as_array()
            .map(|a| {
                a.iter()
                    .filter_map(|c| c.as_str().map(String::from))
                    .collect()
            })
            .unwrap_or_default();
        let up = dir.join("uncertainty.csv");
        let uncertainty = if up.is_file() {
            read_uncertainty(&up, &traj.frames, &markers)?
        } else {
            vec![]
        };
        let rp = dir.join("reprojection.csv");
        let observations = if rp.is_file() {
            Some(read_observations(&rp, &cameras, &markers)?)
        } else {
            None
        };
        let scp = dir.join("scene.json");
        let scene = if scp.is_file() {
            Some(Scene::read(&scp)?)
        } else {
            None
        };
        let table = |name: &str| {
            let p = dir.join(name);
            p.is_file()
                .then(|| read_table(&p).map_err(|e| format!("{e:#}")))
        };
        let name = summary["trial"]
            .as_str()
            .and_then(|t| {
                Path::new(t)
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
            })
            .or_else(|| dir.file_name().map(|n| n.to_string_lossy().into_owned()))
            .unwrap_or_else(|| "trial".into());
        Ok(Results {
            name,
            fps: summary["fps"].as_f64(),
            frames: traj.frames,
            markers,
            positions,
            uncertainty,
            cameras,
            observations,
            scene,
            torques: table("torques.csv"),
            grf: table("grf.csv"),
            summary,
        })
    }
}

/// `reprojection.csv`: `frame,camera,marker,likelihood,error_px`, one row per used observation.
pub fn observations_csv(obs: &[Observation], cameras: &[String], markers: &[String]) -> String {
    let mut s = String::from("frame,camera,marker,likelihood,error_px\n");
    for o in obs {
        let l = o.likelihood.map_or(String::new(), |l| format!("{l}"));
        writeln!(
            s,
            "{},{},{},{l},{}",
            o.frame, cameras[o.camera], markers[o.marker], o.error_px
        )
        .unwrap();
    }
    s
}

fn reader(path: &Path) -> Result<csv::Reader<std::io::Cursor<Vec<u8>>>> {
    let bytes = std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?;
    Ok(reader_of(bytes))
}

fn reader_of(bytes: Vec<u8>) -> csv::Reader<std::io::Cursor<Vec<u8>>> {
    csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(std::io::Cursor::new(bytes))
}

fn header<R: std::io::Read>(
    path: &Path,
    r: &mut csv::Reader<R>,
    want: &[&str],
) -> Result<Vec<usize>> {
    let h = r
        .headers()
        .with_context(|| format!("{}: line 1: unreadable header", path.display()))?
        .clone();
    want.iter()
        .map(|w| {
            h.iter().position(|c| c == *w).with_context(|| {
                format!(
                    "{}: line 1: missing column `{w}` (expected {})",
                    path.display(),
                    want.join(",")
                )
            })
        })
        .collect()
}

fn line_of(rec: &csv::StringRecord) -> u64 {
    rec.position().map_or(0, |p| p.line())
}

fn num(path: &Path, rec: &csv::StringRecord, i: usize, name: &str) -> Result<Option<f64>> {
    let s = rec.get(i).unwrap_or("").trim();
    if s.is_empty() {
        return Ok(None);
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        _ => bail!(
            "{}: line {}: field `{name}`: expected a finite number, got `{s}`",
            path.display(),
            line_of(rec)
        ),
    }
}

fn frame(path: &Path, rec: &csv::StringRecord, i: usize) -> Result<i64> {
    let s = rec.get(i).unwrap_or("").trim();
    s.parse::<i64>().with_context(|| {
        format!(
            "{}: line {}: field `frame`: expected an integer, got `{s}`",
            path.display(),
            line_of(rec)
        )
    })
}

fn read_uncertainty(
    path: &Path,
    frames: &[i64],
    markers: &[String],
) -> Result<Vec<Vec<Option<[f64; 6]>>>> {
    let cols = ["frame", "marker", "cxx", "cxy", "cxz", "cyy", "cyz", "czz"];
    let mut r = reader(path)?;
    let idx = header(path, &mut r, &cols)?;
    let mut out = vec![vec![None; markers.len()]; frames.len()];
    for rec in r.records() {
        let rec = rec.with_context(|| format!("{}: malformed CSV", path.display()))?;
        let f = frame(path, &rec, idx[0])?;
        let m = rec.get(idx[1]).unwrap_or("");
        let (Ok(fi), Some(mi)) = (
            frames.binary_search(&f),
            markers.iter().position(|x| x == m),
        ) else {
            bail!(
                "{}: line {}: frame {f}, marker `{m}` is not in positions.csv",
                path.display(),
                line_of(&rec)
            );
        };
        let v: Vec<Option<f64>> = (2..8)
            .map(|k| num(path, &rec, idx[k], cols[k]))
            .collect::<Result<_>>()?;
        if v.iter().all(Option::is_some) {
            out[fi][mi] = Some(std::array::from_fn(|k| v[k].unwrap()));
        }
    }
    Ok(out)
}

fn read_observations(
    path: &Path,
    cameras: &[String],
    markers: &[String],
) -> Result<Vec<Observation>> {
    let mut r = reader(path)?;
    let idx = header(
        path,
        &mut r,
        &["frame", "camera", "marker", "likelihood", "error_px"],
    )?;
    let mut out = vec![];
    for rec in r.records() {
        let rec = rec.with_context(|| format!("{}: malformed CSV", path.display()))?;
        let line = line_of(&rec);
        let name = |i: usize, what: &str, list: &[String]| -> Result<usize> {
            let s = rec.get(idx[i]).unwrap_or("");
            list.iter()
                .position(|x| x == s)
                .with_context(|| format!("{}: line {line}: unknown {what} `{s}`", path.display()))
        };
        let error_px = num(path, &rec, idx[4], "error_px")?.with_context(|| {
            format!("{}: line {line}: field `error_px` is empty", path.display())
        })?;
        out.push(Observation {
            frame: frame(path, &rec, idx[0])?,
            camera: name(1, "camera", cameras)?,
            marker: name(2, "marker", markers)?,
            likelihood: num(path, &rec, idx[3], "likelihood")?,
            error_px,
        });
    }
    Ok(out)
}

/// Read a per-frame table: a `frame` column and numeric columns (empty = missing).
pub fn read_table(path: &Path) -> Result<Table> {
    parse_table(
        path,
        std::fs::read(path).with_context(|| format!("{}: cannot read", path.display()))?,
    )
}

/// [`read_table`] of a file's bytes; `path` names it in errors.
pub fn parse_table(path: &Path, bytes: Vec<u8>) -> Result<Table> {
    let mut r = reader_of(bytes);
    let fi = header(path, &mut r, &["frame"])?[0];
    let h = r.headers()?.clone();
    let cols: Vec<usize> = (0..h.len()).filter(|&i| i != fi).collect();
    let mut t = Table {
        columns: cols.iter().map(|&i| h[i].to_string()).collect(),
        frames: vec![],
        values: vec![],
    };
    for rec in r.records() {
        let rec = rec.with_context(|| format!("{}: malformed CSV", path.display()))?;
        t.frames.push(frame(path, &rec, fi)?);
        t.values.push(
            cols.iter()
                .map(|&i| num(path, &rec, i, &h[i]))
                .collect::<Result<_>>()?,
        );
    }
    Ok(t)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_with_text_in_a_number_column_names_the_file_line_and_column() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("torques.csv");
        std::fs::write(&p, "frame,hip\n1,0.5\n2,abc\n").unwrap();
        let e = format!("{:#}", read_table(&p).unwrap_err());
        assert!(e.contains("torques.csv: line 3: field `hip`"), "{e}");
        std::fs::write(&p, "frame,hip,knee\n1,0.5,\n2,1e3,2\n").unwrap();
        let t = read_table(&p).unwrap();
        assert_eq!(t.columns, ["hip", "knee"]);
        assert_eq!(
            t.values,
            vec![vec![Some(0.5), None], vec![Some(1e3), Some(2.0)]]
        );
    }

    #[test]
    fn observations_round_trip_through_reprojection_csv() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("reprojection.csv");
        let cams = vec!["a".to_string(), "b".to_string()];
        let ms = vec!["nose".to_string()];
        let obs = vec![
            Observation {
                frame: 3,
                camera: 1,
                marker: 0,
                likelihood: Some(0.75),
                error_px: 1.5,
            },
            Observation {
                frame: 4,
                camera: 0,
                marker: 0,
                likelihood: None,
                error_px: 0.25,
            },
        ];
        std::fs::write(&p, observations_csv(&obs, &cams, &ms)).unwrap();
        assert_eq!(read_observations(&p, &cams, &ms).unwrap(), obs);
        std::fs::write(&p, "frame,camera,marker,likelihood,error_px\n1,c,nose,,1\n").unwrap();
        let e = format!("{:#}", read_observations(&p, &cams, &ms).unwrap_err());
        assert!(e.contains("line 2: unknown camera `c`"), "{e}");
    }
}
