//! The two CSV layouts: DeepLabCut's wide CSV and the long `frame,marker,x,y[,likelihood]` CSV.

use std::collections::BTreeMap;
use std::path::Path;

use crate::detections::{Assembler, Detections2d, Point2};
use crate::error::{IoError, Result};
use crate::limits::PixelBounds;

/// The tolerance on likelihoods outside [0, 1] (rounding of the writer).
const LIKELIHOOD_TOL: f64 = 1e-6;

/// All records of a CSV file with their 1-based physical line numbers; no header interpretation, rows may
/// differ in length.
fn read_records(path: &Path, bytes: &[u8]) -> Result<Vec<(u64, Vec<String>)>> {
    acinonyx_text::CsvRecords::new(bytes)
        .map(|r| {
            r.map(|r| (r.line, r.fields))
                .map_err(|e| IoError::csv(path, e.line, None, e.message))
        })
        .collect()
}

/// The bytes of a file (a folder is an error naming it).
pub(crate) fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    if path.is_dir() {
        return Err(IoError::trial(path, "is a folder, expected a file"));
    }
    std::fs::read(path).map_err(|e| IoError::io(path, e))
}

/// Parses a numeric cell: empty / `nan` → `None` (missing), finite number → `Some`, anything else → error.
fn parse_cell(
    path: &Path,
    line: u64,
    col: usize,
    what: &dyn Fn() -> String,
    cell: &str,
) -> Result<Option<f64>> {
    if cell.is_empty() || cell.eq_ignore_ascii_case("nan") {
        return Ok(None);
    }
    let column = || Some(format!("column {} ({})", col + 1, what()));
    match cell.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(Some(v)),
        Ok(_) => Err(IoError::csv(
            path,
            line,
            column(),
            format!(
                "non-finite value `{cell}` (expected a finite number, or empty/NaN for missing)"
            ),
        )),
        Err(_) => Err(IoError::csv(
            path,
            line,
            column(),
            format!("non-numeric value `{cell}` (expected a number, or empty/NaN for missing)"),
        )),
    }
}

fn parse_frame(path: &Path, line: u64, col: usize, cell: &str) -> Result<i64> {
    let column = || Some(format!("column {} (frame)", col + 1));
    let f = cell.parse::<i64>().map_err(|_| {
        IoError::csv(
            path,
            line,
            column(),
            format!("expected an integer video frame number, found `{cell}`"),
        )
    })?;
    if f < 0 {
        return Err(IoError::csv(
            path,
            line,
            column(),
            format!("negative frame number {f} (video frames count from 0)"),
        ));
    }
    Ok(f)
}

/// Combines parsed x, y, likelihood into a point; x and y must be both present or both missing.
#[allow(clippy::too_many_arguments)]
fn make_point(
    path: &Path,
    line: u64,
    name: &str,
    (xc, x): (usize, Option<f64>),
    (yc, y): (usize, Option<f64>),
    l: Option<(usize, Option<f64>)>,
    bounds: &PixelBounds,
) -> Result<Option<Point2>> {
    let likelihood = match l {
        Some((lc, Some(v))) => {
            if !(-LIKELIHOOD_TOL..=1.0 + LIKELIHOOD_TOL).contains(&v) {
                return Err(IoError::csv(
                    path,
                    line,
                    Some(format!("column {} ({name}/likelihood)", lc + 1)),
                    format!("likelihood {v} outside [0, 1]"),
                ));
            }
            Some(v.clamp(0.0, 1.0))
        }
        _ => None,
    };
    match (x, y) {
        (Some(x), Some(y)) => match bounds.check(x, y) {
            None => Ok(Some(Point2 { x, y, likelihood })),
            Some(m) => Err(IoError::csv(
                path,
                line,
                Some(format!("columns {}, {} ({name}/x, y)", xc + 1, yc + 1)),
                m,
            )),
        },
        (None, None) => Ok(None),
        (None, Some(_)) | (Some(_), None) => {
            let (c, which) = if x.is_none() { (xc, "x") } else { (yc, "y") };
            Err(IoError::csv(
                path,
                line,
                Some(format!("column {} ({name}/{which})", c + 1)),
                "only one of x, y is present (both must be numbers, or both empty/NaN)",
            ))
        }
    }
}

/// Which DeepLabCut header level an error concerns.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum HeaderLevel {
    Individuals,
    Bodyparts,
    Coords,
}

/// Body-part columns of a DeepLabCut table: `cols[k] = (x, y, likelihood)` indices into the label list.
pub(crate) struct Layout {
    pub(crate) names: Vec<String>,
    pub(crate) cols: Vec<(usize, usize, Option<usize>)>,
}

/// Maps DeepLabCut column labels `(individual, bodypart, coord)` to body parts. For multi-animal labels
/// (`individual` is `Some`), the one animal individual is taken together with the `single` (unique) body parts;
/// several animals are an error. `err(level, label_index, message)` builds the error.
pub(crate) fn layout_columns(
    labels: &[(Option<&str>, &str, &str)],
    err: &dyn Fn(HeaderLevel, Option<usize>, String) -> IoError,
) -> Result<Layout> {
    let mut animals: Vec<&str> = Vec::new();
    for (ind, _, _) in labels {
        if let Some(ind) = ind {
            if *ind != "single" && !animals.contains(ind) {
                animals.push(ind);
            }
        }
    }
    if animals.len() > 1 {
        return Err(err(
            HeaderLevel::Individuals,
            None,
            format!(
                "multi-animal data with {} individuals ({}); only single-animal data is supported",
                animals.len(),
                animals.join(", ")
            ),
        ));
    }
    let mut names: Vec<String> = Vec::new();
    let mut slots: Vec<[Option<usize>; 3]> = Vec::new();
    for (i, &(_, name, coord)) in labels.iter().enumerate() {
        if name.is_empty() {
            return Err(err(
                HeaderLevel::Bodyparts,
                Some(i),
                "empty body-part name".into(),
            ));
        }
        let k = match names.iter().position(|n| n == name) {
            Some(k) => k,
            None => {
                names.push(name.to_string());
                slots.push([None; 3]);
                names.len() - 1
            }
        };
        let j = match coord {
            "x" => 0,
            "y" => 1,
            "likelihood" => 2,
            other => {
                return Err(err(
                    HeaderLevel::Coords,
                    Some(i),
                    format!(
                        "unknown coordinate `{other}` of `{name}` (expected x, y or likelihood)"
                    ),
                ))
            }
        };
        if slots[k][j].is_some() {
            return Err(err(
                HeaderLevel::Coords,
                Some(i),
                format!("duplicate column `{name}/{coord}`"),
            ));
        }
        slots[k][j] = Some(i);
    }
    let mut cols = Vec::with_capacity(names.len());
    for (name, s) in names.iter().zip(&slots) {
        match (s[0], s[1]) {
            (Some(x), Some(y)) => cols.push((x, y, s[2])),
            _ => {
                return Err(err(
                    HeaderLevel::Coords,
                    None,
                    format!("body part `{name}` lacks an x or a y column"),
                ))
            }
        }
    }
    if names.is_empty() {
        return Err(err(HeaderLevel::Coords, None, "no x, y columns".into()));
    }
    Ok(Layout { names, cols })
}

/// Reads a DeepLabCut CSV (3 header rows `scorer` / `bodyparts` / `coords`, or 4 with `individuals` for
/// multi-animal files) into [`Detections2d`]. See the crate documentation for the accepted layout.
pub fn read_dlc_csv(path: impl AsRef<Path>) -> Result<Detections2d> {
    let path = path.as_ref();
    parse_dlc_csv(path, &read_bytes(path)?, None)
}

/// [`read_dlc_csv`] of a file's bytes (`path` names it in errors); points must lie within
/// [`PixelBounds::for_image`] of `image_size`.
pub fn parse_dlc_csv(
    path: &Path,
    bytes: &[u8],
    image_size: Option<[u32; 2]>,
) -> Result<Detections2d> {
    let bounds = PixelBounds::for_image(image_size);
    let recs = read_records(path, bytes)?;
    let head = |i: usize| recs.get(i).map(|(l, r)| (*l, r.as_slice()));
    let expect_label = |i: usize, label: &str| -> Result<()> {
        match head(i) {
            None => Err(IoError::csv(
                path,
                recs.last().map_or(1, |r| r.0 + 1),
                None,
                format!("file ends inside the DeepLabCut header: expected a `{label},…` row"),
            )),
            Some((l, r)) if !r[0].eq_ignore_ascii_case(label) => Err(IoError::csv(
                path,
                l,
                Some("column 1".into()),
                format!(
                    "wrong DeepLabCut header: expected `{label}`, found `{}`",
                    r[0]
                ),
            )),
            _ => Ok(()),
        }
    };
    expect_label(0, "scorer")?;
    let multi = head(1).is_some_and(|(_, r)| r[0].eq_ignore_ascii_case("individuals"));
    let (ind_row, bp_row, coord_row) = if multi { (Some(1), 2, 3) } else { (None, 1, 2) };
    expect_label(bp_row, "bodyparts")?;
    expect_label(coord_row, "coords")?;
    let n_cols = recs[0].1.len();
    if n_cols < 3 {
        return Err(IoError::csv(
            path,
            recs[0].0,
            None,
            "DeepLabCut header has no x, y columns",
        ));
    }
    for &(l, ref r) in &recs[1..=coord_row] {
        if r.len() != n_cols {
            return Err(IoError::csv(
                path,
                l,
                None,
                format!(
                    "header row has {} fields, the scorer row has {n_cols}",
                    r.len()
                ),
            ));
        }
    }

    let labels: Vec<(Option<&str>, &str, &str)> = (1..n_cols)
        .map(|c| {
            (
                ind_row.map(|i| recs[i].1[c].as_str()),
                recs[bp_row].1[c].as_str(),
                recs[coord_row].1[c].as_str(),
            )
        })
        .collect();
    let coord_line = recs[coord_row].0;
    let Layout { names, cols } = layout_columns(&labels, &|level, i, msg| {
        let line = match level {
            HeaderLevel::Individuals => recs[ind_row.unwrap_or(0)].0,
            HeaderLevel::Bodyparts => recs[bp_row].0,
            HeaderLevel::Coords => coord_line,
        };
        IoError::csv(path, line, i.map(|i| format!("column {}", i + 2)), msg)
    })?;
    // Label index i is CSV column i + 1 (0-based).
    let cols: Vec<(usize, usize, Option<usize>)> = cols
        .into_iter()
        .map(|(x, y, l)| (x + 1, y + 1, l.map(|l| l + 1)))
        .collect();

    // Data rows.
    let data = &recs[coord_row + 1..];
    if data.is_empty() {
        return Err(IoError::csv(
            path,
            coord_line + 1,
            None,
            "no data rows after the header (truncated file?)",
        ));
    }
    let mut asm = Assembler::new(names.len());
    for (line, row) in data {
        let line = *line;
        if row.len() != n_cols {
            return Err(IoError::csv(
                path,
                line,
                None,
                format!(
                    "row has {} fields, the header has {n_cols} (truncated file?)",
                    row.len()
                ),
            ));
        }
        let frame = parse_frame(path, line, 0, &row[0])?;
        let mut cells = Vec::with_capacity(names.len());
        for (name, &(xc, yc, lc)) in names.iter().zip(&cols) {
            let get = |c: usize, coord: &str| {
                parse_cell(path, line, c, &|| format!("{name}/{coord}"), &row[c])
            };
            let x = get(xc, "x")?;
            let y = get(yc, "y")?;
            let l = match lc {
                Some(lc) => Some((lc, get(lc, "likelihood")?)),
                None => None,
            };
            cells.push(make_point(path, line, name, (xc, x), (yc, y), l, &bounds)?);
        }
        asm.push_row(frame, line, cells);
    }
    asm.finish(path.to_path_buf(), names, |f, l1, l2| {
        IoError::csv(
            path,
            l2,
            Some("column 1 (frame)".into()),
            format!("frame {f} appears twice (also on line {l1})"),
        )
    })
}

/// Reads a long-format CSV with header `frame,marker,x,y[,likelihood]` (columns in any order; other columns
/// ignored). Empty (or NaN) x and y mean "no point"; without a likelihood column every likelihood is `None`.
pub fn read_points_csv(path: impl AsRef<Path>) -> Result<Detections2d> {
    let path = path.as_ref();
    parse_points_csv(path, &read_bytes(path)?, None)
}

/// [`read_points_csv`] of a file's bytes (`path` names it in errors); points must lie within
/// [`PixelBounds::for_image`] of `image_size`.
pub fn parse_points_csv(
    path: &Path,
    bytes: &[u8],
    image_size: Option<[u32; 2]>,
) -> Result<Detections2d> {
    let bounds = PixelBounds::for_image(image_size);
    let recs = read_records(path, bytes)?;
    let Some((hline, header)) = recs.first() else {
        return Err(IoError::csv(
            path,
            1,
            None,
            "empty file: expected a header `frame,marker,x,y[,likelihood]`",
        ));
    };
    let find = |name: &str| header.iter().position(|h| h.eq_ignore_ascii_case(name));
    let (Some(fc), Some(mc), Some(xc), Some(yc)) =
        (find("frame"), find("marker"), find("x"), find("y"))
    else {
        return Err(IoError::csv(
            path,
            *hline,
            None,
            format!(
                "wrong header `{}`: expected columns frame, marker, x, y (and optionally likelihood)",
                header.join(",")
            ),
        ));
    };
    let lc = find("likelihood");
    let n_cols = header.len();
    if recs.len() < 2 {
        return Err(IoError::csv(
            path,
            hline + 1,
            None,
            "no data rows after the header (truncated file?)",
        ));
    }

    let mut markers: Vec<String> = Vec::new();
    // frame -> per-marker (line, point); markers are added as they appear.
    type Cells = Vec<Option<(u64, Option<Point2>)>>;
    let mut rows: BTreeMap<i64, Cells> = BTreeMap::new();
    for (line, row) in &recs[1..] {
        let line = *line;
        if row.len() != n_cols {
            return Err(IoError::csv(
                path,
                line,
                None,
                format!(
                    "row has {} fields, the header has {n_cols} (truncated file?)",
                    row.len()
                ),
            ));
        }
        let frame = parse_frame(path, line, fc, &row[fc])?;
        let name = row[mc].as_str();
        if name.is_empty() {
            return Err(IoError::csv(
                path,
                line,
                Some(format!("column {} (marker)", mc + 1)),
                "empty marker name",
            ));
        }
        let get = |c: usize, coord: &str| {
            parse_cell(path, line, c, &|| format!("{name}/{coord}"), &row[c])
        };
        let x = get(xc, "x")?;
        let y = get(yc, "y")?;
        let l = match lc {
            Some(lc) => Some((lc, get(lc, "likelihood")?)),
            None => None,
        };
        let point = make_point(path, line, name, (xc, x), (yc, y), l, &bounds)?;
        let k = match markers.iter().position(|m| m == name) {
            Some(k) => k,
            None => {
                markers.push(name.to_string());
                markers.len() - 1
            }
        };
        let cells = rows.entry(frame).or_default();
        if cells.len() <= k {
            cells.resize(k + 1, None);
        }
        if let Some((l1, _)) = cells[k] {
            return Err(IoError::csv(
                path,
                line,
                None,
                format!("frame {frame}, marker `{name}` appears twice (also on line {l1})"),
            ));
        }
        cells[k] = Some((line, point));
    }
    let n = markers.len();
    let mut asm = Assembler::new(n);
    for (frame, cells) in rows {
        let line = cells.iter().flatten().map(|c| c.0).min().unwrap_or(0);
        let mut pts: Vec<Option<Point2>> = cells.into_iter().map(|c| c.and_then(|c| c.1)).collect();
        pts.resize(n, None);
        asm.push_row(frame, line, pts);
    }
    asm.finish(path.to_path_buf(), markers, |f, l1, l2| {
        IoError::csv(
            path,
            l2,
            None,
            format!("frame {f} appears twice (also on line {l1})"),
        )
    })
}
