//! Readers that turn result files into [`Trajectory`]s:
//!
//! * the monocular paper's JSON (`gt_multiview.json`, `paper_*.json`): `start_frame`, `fps`, `positions`
//!   (N × 24 × 3, the cheetah-24 marker order) and the centre of mass computed with the cheetah-24
//!   skeleton from `q` (54 absolute coordinates, preferred: unambiguous) or `x` (28 reduced ones), falling
//!   back to the file's own `com_pos`;
//! * an `acinonyx reconstruct` output directory: `positions.csv` (`frame,marker,x,y,z`), `states.csv`
//!   (`frame` + one column per generalised coordinate) and `summary.json` (optional `skeleton`,
//!   `skeleton_file` — a user's skeleton written beside it —, `animal`,
//!   `fps`); the COM comes from the states through the skeleton;
//! * a bare positions CSV (COM only if a `states.csv` sits beside it).
//!
//! The animal (link masses) for the cheetah-24 COM is taken from, in order: `--animal`, the file's own
//! metadata (`summary.json`; or the trial's `metadata.json` when the file sits in `<trial>/reference/`),
//! the caller's default (the reference's animal when reading the estimate), else the paper's catch-all
//! `acinoset` set (noted).

use crate::error::{EvalError, Result};
use crate::metrics::Trajectory;
use acinonyx_model::{builtin, cheetah24, Skeleton, BUILTIN_NAMES};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Options of the readers. The `*_default` fields apply only when the file itself says nothing.
#[derive(Clone, Debug, Default)]
pub struct ReadOptions {
    /// Animal for the cheetah-24 link parameters; overrides the files' metadata.
    pub animal: Option<String>,
    /// Frame rate (Hz); overrides the files.
    pub fps: Option<f64>,
    /// Skeleton (built-in name or file) for `states.csv`; overrides `summary.json`.
    pub skeleton: Option<String>,
    /// Animal used when neither `animal` nor the file's metadata names one.
    pub default_animal: Option<String>,
    /// Frame rate used when neither `fps` nor the file gives one.
    pub default_fps: Option<f64>,
}

/// The trial metadata found next to a result file (`<trial>/metadata.json`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrialInfo {
    /// The metadata file.
    pub path: PathBuf,
    /// Its `animal`.
    pub animal: Option<String>,
    /// Its `fps`.
    pub fps: Option<f64>,
}

fn io_err(path: &Path, source: std::io::Error, hint: &str) -> EvalError {
    EvalError::Io {
        path: path.to_path_buf(),
        err: source,
        hint: hint.to_string(),
    }
}

fn not_found() -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::NotFound, "no such file or directory")
}

/// Largest magnitude of a state coordinate or a marker position (m, rad, or their rates): beyond it a value
/// is broken, not physical, and would overflow when squared.
pub const MAX_STATE: f64 = 1e6;

fn read_text(path: &Path) -> Result<String> {
    acinonyx_text::read_text(path).map_err(|e| match e {
        acinonyx_text::TextError::Io { source, .. } => io_err(path, source, ""),
        acinonyx_text::TextError::Utf8 { line, .. } => EvalError::Line {
            path: path.to_path_buf(),
            line,
            msg: "invalid UTF-8 (expected UTF-8 text)".into(),
        },
        acinonyx_text::TextError::NotAFile { .. } => EvalError::File {
            path: path.to_path_buf(),
            msg: "not a file (a folder?)".into(),
        },
    })
}

/// Parses JSON text, errors on the physical line.
fn parse_json<T: serde::de::DeserializeOwned>(path: &Path, text: &str) -> Result<T> {
    serde_json::from_str(text).map_err(|e| {
        let index = acinonyx_text::LineIndex::new(text.as_bytes());
        let (line, column) = acinonyx_text::json_line(text, &index, e.line(), e.column());
        let what = e.to_string();
        let what = what.split(" at line ").next().unwrap_or(&what).to_string();
        EvalError::Line {
            path: path.to_path_buf(),
            line,
            msg: format!("column {column}: {what}"),
        }
    })
}

fn field_err(path: &Path, field: impl Into<String>, msg: impl Into<String>) -> EvalError {
    EvalError::Field {
        path: path.to_path_buf(),
        field: field.into(),
        msg: msg.into(),
    }
}

/// Reads `metadata.json` of a testset trial layout: for `<trial>/reference/x.json` (or a file directly in
/// `<trial>/`), `<trial>/metadata.json`. `Ok(None)` if there is none.
pub fn trial_info(path: &Path) -> Result<Option<TrialInfo>> {
    let dir = if path.is_dir() {
        Some(path)
    } else {
        path.parent()
    };
    let mut candidates = Vec::new();
    if let Some(d) = dir {
        if d.file_name().is_some_and(|n| n == "reference") {
            candidates.extend(d.parent().map(|t| t.join("metadata.json")));
        }
        candidates.push(d.join("metadata.json"));
    }
    for m in candidates {
        if m.is_file() {
            return read_metadata(&m).map(Some);
        }
    }
    Ok(None)
}

fn read_metadata(path: &Path) -> Result<TrialInfo> {
    let v: serde_json::Value = parse_json(path, &read_text(path)?)?;
    let animal = match v.get("animal") {
        None | Some(serde_json::Value::Null) => None,
        Some(a) => Some(
            a.as_str()
                .ok_or_else(|| field_err(path, "animal", "expected a string"))?
                .to_string(),
        ),
    };
    Ok(TrialInfo {
        path: path.to_path_buf(),
        animal,
        fps: opt_fps(path, &v, "fps")?,
    })
}

fn opt_fps(path: &Path, v: &serde_json::Value, key: &str) -> Result<Option<f64>> {
    match v.get(key) {
        None | Some(serde_json::Value::Null) => Ok(None),
        Some(x) => match x.as_f64() {
            Some(f) if f.is_finite() && f > 0.0 => Ok(Some(f)),
            _ => Err(field_err(
                path,
                key,
                format!("expected a positive number of frames per second, got {x}"),
            )),
        },
    }
}

/// Reads any supported result: a directory (reconstruct output), a `.json` (paper layout) or a CSV of
/// positions. See the module documentation.
pub fn read_trajectory(path: &Path, opts: &ReadOptions) -> Result<Trajectory> {
    if path.is_dir() {
        read_output_dir(path, opts)
    } else if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"))
    {
        read_paper_json(path, opts)
    } else if !path.exists() {
        Err(io_err(path, not_found(), ""))
    } else {
        read_positions_file(path, opts)
    }
}

/// Which animal to use, and a description of where it came from.
fn choose_animal(opts: &ReadOptions, own: Option<(String, String)>) -> (String, String) {
    if let Some(a) = &opts.animal {
        return (a.clone(), "--animal".into());
    }
    if let Some(own) = own {
        return own;
    }
    if let Some(a) = &opts.default_animal {
        return (a.clone(), "the reference's animal".into());
    }
    (
        "acinoset".into(),
        "animal unknown: the paper's catch-all 'acinoset' parameter set".into(),
    )
}

fn choose_fps(opts: &ReadOptions, own: &[Option<f64>]) -> Option<f64> {
    opts.fps
        .or(own.iter().find_map(|f| *f))
        .or(opts.default_fps)
}

#[derive(Deserialize)]
struct PaperJson {
    start_frame: i64,
    n_frames: Option<usize>,
    fps: Option<f64>,
    positions: Vec<Vec<Vec<Option<f64>>>>,
    q: Option<Vec<Vec<Option<f64>>>>,
    x: Option<Vec<Vec<Option<f64>>>>,
    com_pos: Option<Vec<Vec<Option<f64>>>>,
    markers: Option<Vec<String>>,
    animal: Option<String>,
}

/// `[x, y, z]` from a JSON triple; `null` entries become NaN (missing).
fn triple(path: &Path, field: &str, v: &[Option<f64>]) -> Result<[f64; 3]> {
    if v.len() != 3 {
        return Err(field_err(
            path,
            field,
            format!("expected 3 coordinates [x, y, z], found {}", v.len()),
        ));
    }
    Ok([0, 1, 2].map(|a| v[a].unwrap_or(f64::NAN)))
}

/// Reads the monocular paper's result JSON (`gt_multiview.json`, `paper_{default,data_driven,physics_based}.json`).
pub fn read_paper_json(path: &Path, opts: &ReadOptions) -> Result<Trajectory> {
    let text = read_text(path)?;
    let j: PaperJson = parse_json(path, &text)?;
    let n = j.positions.len();
    if n == 0 {
        return Err(field_err(path, "positions", "no frames"));
    }
    if let Some(nf) = j.n_frames {
        if nf != n {
            return Err(field_err(
                path,
                "n_frames",
                format!("says {nf} but `positions` has {n} frames"),
            ));
        }
    }
    let trial = trial_info(path)?;
    let own_animal = j
        .animal
        .clone()
        .map(|a| (a, "the file's `animal`".to_string()))
        .or_else(|| {
            let t = trial.as_ref()?;
            Some((t.animal.clone()?, format!("{}", t.path.display())))
        });
    let (animal, animal_from) = choose_animal(opts, own_animal);
    let skeleton = cheetah24(&animal);
    let names: Vec<String> = match j.markers {
        Some(m) => m,
        None => skeleton
            .marker_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
    };
    let mut positions = Vec::with_capacity(n);
    for (k, row) in j.positions.iter().enumerate() {
        if row.len() != names.len() {
            return Err(field_err(
                path,
                format!("positions[{k}]"),
                format!(
                    "expected {} markers (the cheetah-24 order, or a `markers` list), found {}",
                    names.len(),
                    row.len()
                ),
            ));
        }
        positions.push(
            row.iter()
                .enumerate()
                .map(|(l, p)| triple(path, &format!("positions[{k}][{l}]"), p))
                .collect::<Result<Vec<_>>>()?,
        );
    }
    let with = format!("cheetah-24 '{animal}' ({animal_from})");
    let coords = |key: &str, rows: &[Vec<Option<f64>>], len: usize| -> Result<Vec<Vec<f64>>> {
        if rows.len() != n {
            return Err(field_err(
                path,
                key,
                format!("has {} rows for {n} frames", rows.len()),
            ));
        }
        rows.iter()
            .enumerate()
            .map(|(k, r)| {
                if r.len() != len {
                    return Err(field_err(
                        path,
                        format!("{key}[{k}]"),
                        format!("expected {len} coordinates, found {}", r.len()),
                    ));
                }
                Ok(r.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
            })
            .collect()
    };
    let (com, com_note) = if let Some(q) = &j.q {
        let q = coords("q", q, 3 + 3 * skeleton.links.len())?;
        let com = q.iter().map(|r| com_absolute(&skeleton, r)).collect();
        (
            Some(com),
            format!("from `q` (54 absolute coordinates) with {with}"),
        )
    } else if let Some(x) = &j.x {
        let x = coords("x", x, skeleton.n_coords())?;
        // The paper's `x` holds its own reduced coordinates (Euler differences for the legs); the
        // cheetah-24 skeleton's leg coordinates are hinge angles.
        let paper_cheetah = skeleton.n_coords() == 28 && skeleton.name() == "cheetah-24";
        let com = x
            .iter()
            .map(|r| {
                if paper_cheetah && r.iter().all(|v| v.is_finite()) {
                    let xr: [f64; 28] = std::array::from_fn(|i| r[i]);
                    com_reduced(
                        &skeleton,
                        &acinonyx_model::builtin::cheetah24_from_paper_coords(&xr),
                    )
                } else {
                    com_reduced(&skeleton, r)
                }
            })
            .collect();
        (
            Some(com),
            format!("from `x` (28 reduced coordinates) with {with}"),
        )
    } else if let Some(c) = &j.com_pos {
        let c = coords("com_pos", c, 3)?;
        (
            Some(c.iter().map(|r| [r[0], r[1], r[2]]).collect()),
            "the file's `com_pos`".into(),
        )
    } else {
        (
            None,
            format!("{} has neither `q`, `x` nor `com_pos`", path.display()),
        )
    };
    let fps = choose_fps(opts, &[j.fps, trial.as_ref().and_then(|t| t.fps)]);
    if j.start_frame < 0 || j.start_frame.checked_add(n as i64).is_none() {
        return Err(field_err(
            path,
            "start_frame",
            format!(
                "{} is not a frame number for {n} frames (0 or more, and start_frame + {n} at most {})",
                j.start_frame,
                i64::MAX
            ),
        ));
    }
    let t = Trajectory {
        frames: (0..n as i64).map(|k| j.start_frame + k).collect(),
        marker_names: names,
        positions,
        com,
        fps,
        source: path.display().to_string(),
        com_note,
    };
    t.validate()?;
    Ok(t)
}

const NAN3: [f64; 3] = [f64::NAN; 3];

/// COM from the 54 absolute coordinates; NaN (missing) if any is missing.
fn com_absolute(skeleton: &Skeleton, q: &[f64]) -> [f64; 3] {
    if q.iter().any(|v| !v.is_finite()) {
        return NAN3;
    }
    skeleton
        .frames_from_absolute(q)
        .and_then(|f| skeleton.centre_of_mass_from_frames(&f))
        .unwrap_or(NAN3)
}

/// COM from the skeleton's own coordinates; NaN (missing) if any is missing.
fn com_reduced(skeleton: &Skeleton, q: &[f64]) -> [f64; 3] {
    if q.iter().any(|v| !v.is_finite()) {
        return NAN3;
    }
    skeleton.centre_of_mass(q).unwrap_or(NAN3)
}

/// Parses one CSV number; an empty field is `None`, a non-finite or unparsable one an error.
fn number(path: &Path, line: u64, column: &str, s: &str) -> Result<Option<f64>> {
    let s = s.trim();
    if s.is_empty() {
        return Ok(None);
    }
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v.abs() <= MAX_STATE => Ok(Some(v)),
        Ok(v) if v.is_finite() => Err(EvalError::Line {
            path: path.to_path_buf(),
            line,
            msg: format!("column `{column}`: {s} is outside ±{MAX_STATE:e} (not a physical value)"),
        }),
        Ok(_) => Err(EvalError::Line {
            path: path.to_path_buf(),
            line,
            msg: format!("column `{column}`: {s:?} is not a finite number (leave the field empty for a missing value)"),
        }),
        Err(_) => Err(EvalError::Line { path: path.to_path_buf(), line, msg: format!("column `{column}`: {s:?} is not a number") }),
    }
}

fn frame_number(path: &Path, line: u64, s: &str) -> Result<i64> {
    let f: i64 = s.trim().parse().map_err(|_| EvalError::Line {
        path: path.to_path_buf(),
        line,
        msg: format!("column `frame`: {s:?} is not an integer video frame number"),
    })?;
    if f < 0 {
        return Err(EvalError::Line {
            path: path.to_path_buf(),
            line,
            msg: format!("column `frame`: negative frame number {f} (video frames count from 0)"),
        });
    }
    Ok(f)
}

/// A CSV file's header and rows, each row with its physical line; a row whose length differs from the
/// header's is an error naming its line.
pub(crate) fn read_table(
    path: &Path,
    bytes: &[u8],
) -> Result<(Vec<String>, Vec<acinonyx_text::Record>)> {
    let mut rows = Vec::new();
    for r in acinonyx_text::CsvRecords::new(bytes) {
        let r = r.map_err(|e| EvalError::Line {
            path: path.to_path_buf(),
            line: e.line,
            msg: e.message,
        })?;
        rows.push(r);
    }
    if rows.is_empty() {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: "empty file (expected a header line)".into(),
        });
    }
    let header = rows.remove(0).fields;
    for r in &rows {
        if r.fields.len() != header.len() {
            return Err(EvalError::Line {
                path: path.to_path_buf(),
                line: r.line,
                msg: format!(
                    "row has {} fields, the header has {}",
                    r.fields.len(),
                    header.len()
                ),
            });
        }
    }
    Ok((header, rows))
}

fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    if path.is_dir() {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: "not a file (a folder?)".into(),
        });
    }
    std::fs::read(path).map_err(|e| io_err(path, e, ""))
}

fn column(path: &Path, header: &[String], name: &str, layout: &str) -> Result<usize> {
    header
        .iter()
        .position(|h| h == name)
        .ok_or_else(|| EvalError::File {
            path: path.to_path_buf(),
            msg: format!(
                "line 1: missing column `{name}`; expected {layout}, found header `{}`",
                header.join(",")
            ),
        })
}

/// Reads a long positions CSV `frame,marker,x,y,z` (metres; extra columns ignored). Markers keep the order
/// of first appearance, frames are sorted; an empty x, y, z marks a missing marker, and a marker absent in
/// some frame is missing there. No COM, no fps.
pub fn read_positions_csv(path: &Path) -> Result<Trajectory> {
    const LAYOUT: &str = "`frame,marker,x,y,z`";
    let (header, records) = read_table(path, &read_bytes(path)?)?;
    let [cf, cm, cx, cy, cz] =
        ["frame", "marker", "x", "y", "z"].map(|c| column(path, &header, c, LAYOUT));
    let (cf, cm, cx, cy, cz) = (cf?, cm?, cx?, cy?, cz?);
    let mut names: Vec<String> = Vec::new();
    let mut index: BTreeMap<String, usize> = BTreeMap::new();
    let mut rows: BTreeMap<i64, BTreeMap<usize, [f64; 3]>> = BTreeMap::new();
    for rec in &records {
        let (line, rec) = (rec.line, &rec.fields);
        let frame = frame_number(path, line, &rec[cf])?;
        let marker = rec[cm].to_string();
        if marker.is_empty() {
            return Err(EvalError::Line {
                path: path.to_path_buf(),
                line,
                msg: "column `marker` is empty".into(),
            });
        }
        let xyz = [(cx, "x"), (cy, "y"), (cz, "z")].map(|(c, n)| number(path, line, n, &rec[c]));
        let xyz = match [&xyz[0], &xyz[1], &xyz[2]] {
            [Ok(Some(x)), Ok(Some(y)), Ok(Some(z))] => [*x, *y, *z],
            [Ok(None), Ok(None), Ok(None)] => NAN3,
            _ => {
                for v in xyz {
                    v?;
                }
                return Err(EvalError::Line {
                    path: path.to_path_buf(),
                    line,
                    msg: "x, y, z must be all present or all empty (missing marker)".into(),
                });
            }
        };
        let next = names.len();
        let l = *index.entry(marker.clone()).or_insert(next);
        if l == next {
            names.push(marker.clone());
        }
        if rows.entry(frame).or_default().insert(l, xyz).is_some() {
            return Err(EvalError::Line {
                path: path.to_path_buf(),
                line,
                msg: format!("marker `{marker}` appears twice in frame {frame}"),
            });
        }
    }
    if rows.is_empty() {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: format!("no data rows after the header {LAYOUT}"),
        });
    }
    if rows.values().all(|m| m.values().all(|p| p[0].is_nan())) {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: "no marker position in any frame (every x, y, z is empty): nothing to evaluate"
                .into(),
        });
    }
    let positions = rows
        .values()
        .map(|m| {
            (0..names.len())
                .map(|l| m.get(&l).copied().unwrap_or(NAN3))
                .collect()
        })
        .collect();
    let mut t = Trajectory::new(rows.keys().copied().collect(), names, positions)
        .with_source(path.display().to_string());
    t.com_note = "a positions file alone has no centre of mass (needs states.csv with a skeleton that has masses)".into();
    t.validate()?;
    Ok(t)
}

/// Reads `states.csv` (`frame` + the skeleton's coordinate columns, by name; extra columns ignored).
/// Returns per frame the coordinate vector in skeleton order; an empty field becomes NaN (missing).
pub fn read_states_csv(path: &Path, skeleton: &Skeleton) -> Result<BTreeMap<i64, Vec<f64>>> {
    parse_states_csv(path, &read_bytes(path)?, skeleton)
}

/// [`read_states_csv`] of a file's bytes (`path` names it in errors). Values must be finite and within
/// ±[`MAX_STATE`]; empty fields are missing (NaN).
pub fn parse_states_csv(
    path: &Path,
    bytes: &[u8],
    skeleton: &Skeleton,
) -> Result<BTreeMap<i64, Vec<f64>>> {
    let (header, records) = read_table(path, bytes)?;
    let layout = format!(
        "`frame` + the {} coordinates of skeleton '{}'",
        skeleton.n_coords(),
        skeleton.name()
    );
    let cf = column(path, &header, "frame", &layout)?;
    let names = skeleton.coord_names();
    let missing: Vec<&str> = names
        .iter()
        .copied()
        .filter(|n| !header.iter().any(|h| h == n))
        .collect();
    if !missing.is_empty() {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: format!(
                "line 1: missing column(s) {} of skeleton '{}' (expected {layout})",
                missing.join(", "),
                skeleton.name()
            ),
        });
    }
    let cols: Vec<usize> = names
        .iter()
        .map(|n| header.iter().position(|h| h == n).expect("checked"))
        .collect();
    let mut out: BTreeMap<i64, (u64, Vec<f64>)> = BTreeMap::new();
    for rec in &records {
        let (line, rec) = (rec.line, &rec.fields);
        let frame = frame_number(path, line, &rec[cf])?;
        let q = cols
            .iter()
            .zip(&names)
            .map(|(&c, n)| number(path, line, n, &rec[c]).map(|v| v.unwrap_or(f64::NAN)))
            .collect::<Result<Vec<f64>>>()?;
        if let Some((l1, _)) = out.insert(frame, (line, q)) {
            return Err(EvalError::Line {
                path: path.to_path_buf(),
                line,
                msg: format!("frame {frame} appears twice (also on line {l1})"),
            });
        }
    }
    if out.is_empty() {
        return Err(EvalError::File {
            path: path.to_path_buf(),
            msg: format!("no data rows after the header ({layout})"),
        });
    }
    Ok(out.into_iter().map(|(f, (_, q))| (f, q)).collect())
}

/// A skeleton by built-in name or file path (relative paths are tried against `base` too).
pub fn load_skeleton(name: &str, animal: &str, base: Option<&Path>) -> Result<Skeleton> {
    if let Some(s) = builtin(name, Some(animal)) {
        return Ok(s);
    }
    let p = Path::new(name);
    let p = match base {
        Some(b) if p.is_relative() && !p.exists() && b.join(p).exists() => b.join(p),
        _ => p.to_path_buf(),
    };
    if !p.exists() {
        return Err(EvalError::Invalid {
            what: "skeleton".into(),
            msg: format!(
                "{name:?} is neither a built-in ({}) nor an existing file",
                BUILTIN_NAMES.join(", ")
            ),
        });
    }
    Skeleton::from_file(&p).map_err(|e| EvalError::File {
        path: p,
        msg: e.to_string(),
    })
}

/// Reads an `acinonyx reconstruct` output directory (see the module documentation).
pub fn read_output_dir(dir: &Path, opts: &ReadOptions) -> Result<Trajectory> {
    let pos = dir.join("positions.csv");
    if !pos.is_file() {
        return Err(io_err(
            &pos,
            not_found(),
            " (expected an `acinonyx reconstruct` output directory with positions.csv, states.csv, summary.json)",
        ));
    }
    read_positions_file(&pos, opts)
}

/// A positions CSV plus, if beside it, `states.csv` (COM) and `summary.json` (skeleton, animal, fps), and
/// the trial's `metadata.json` if it sits in a trial layout.
fn read_positions_file(path: &Path, opts: &ReadOptions) -> Result<Trajectory> {
    let mut t = read_positions_csv(path)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let summary_path = dir.join("summary.json");
    let summary: Option<serde_json::Value> = if summary_path.is_file() {
        Some(parse_json(&summary_path, &read_text(&summary_path)?)?)
    } else {
        None
    };
    let s_str = |key: &str| -> Result<Option<String>> {
        match summary.as_ref().and_then(|s| s.get(key)) {
            None | Some(serde_json::Value::Null) => Ok(None),
            Some(v) => Ok(Some(
                v.as_str()
                    .ok_or_else(|| field_err(&summary_path, key, "expected a string"))?
                    .to_string(),
            )),
        }
    };
    let s_fps = match &summary {
        Some(s) => opt_fps(&summary_path, s, "fps")?,
        None => None,
    };
    let trial = trial_info(path)?;
    let own_animal = match s_str("animal")? {
        Some(a) => Some((a, summary_path.display().to_string())),
        None => trial
            .as_ref()
            .and_then(|t| Some((t.animal.clone()?, t.path.display().to_string()))),
    };
    t.fps = choose_fps(opts, &[s_fps, trial.as_ref().and_then(|t| t.fps)]);

    let states_path = dir.join("states.csv");
    if !states_path.is_file() {
        t.com_note = "no states.csv beside it (the COM needs the generalised coordinates)".into();
        return Ok(t);
    }
    let (animal, animal_from) = choose_animal(opts, own_animal);
    // A user's skeleton travels with the output folder as `skeleton_file` (skeleton.toml beside it).
    let skeleton_name = match (&opts.skeleton, s_str("skeleton_file")?, s_str("skeleton")?) {
        (Some(s), _, _) => Some(s.clone()),
        (None, Some(file), _) => Some(dir.join(file).display().to_string()),
        (None, None, Some(s)) => Some(s),
        (None, None, None) => infer_skeleton(&states_path)?,
    };
    let Some(skeleton_name) = skeleton_name else {
        t.com_note = format!(
            "{}: the columns match no built-in skeleton and none is named (summary.json `skeleton` or --skeleton)",
            states_path.display()
        );
        return Ok(t);
    };
    let skeleton = load_skeleton(&skeleton_name, &animal, Some(dir))?;
    if skeleton.total_mass().is_none() {
        t.com_note = format!("skeleton '{}' has no link masses", skeleton.name());
        return Ok(t);
    }
    let states = read_states_csv(&states_path, &skeleton)?;
    let com: Vec<[f64; 3]> = t
        .frames
        .iter()
        .map(|f| states.get(f).map_or(NAN3, |q| com_reduced(&skeleton, q)))
        .collect();
    let missing = t.frames.iter().filter(|f| !states.contains_key(f)).count();
    let mut note = format!(
        "from {} with skeleton '{}'",
        states_path.display(),
        skeleton.name()
    );
    if skeleton.name() == "cheetah-24" {
        note += &format!(", animal '{animal}' ({animal_from})");
    }
    if missing > 0 {
        note += &format!("; {missing} frame(s) of positions.csv have no state (COM missing there)");
    }
    t.com = Some(com);
    t.com_note = note;
    Ok(t)
}

/// The built-in skeleton whose coordinate names all appear in the header of `states.csv`, if any.
fn infer_skeleton(states: &Path) -> Result<Option<String>> {
    let (header, _) = read_table(states, &read_bytes(states)?)?;
    Ok(BUILTIN_NAMES
        .iter()
        .find(|n| {
            builtin(n, None).is_some_and(|s| {
                s.coord_names()
                    .iter()
                    .all(|c| header.iter().any(|h| h == c))
            })
        })
        .map(|n| n.to_string()))
}
