//! DeepLabCut HDF5 files as pandas/PyTables write them (`DataFrame.to_hdf(key="df_with_missing", format="table")`,
//! or `format="fixed"`).

use std::path::Path;

use hdf5_reader::{Datatype, Hdf5File, OpenOptions};
use serde_pickle::Value;

use crate::csv_formats::{layout_columns, HeaderLevel, Layout};
use crate::detections::{Assembler, Detections2d, Point2};
use crate::error::{IoError, Result};
use crate::limits::PixelBounds;

/// The key DeepLabCut uses.
const DLC_KEY: &str = "df_with_missing";

/// Reads a DeepLabCut `.h5` file (pandas "table" format, or "fixed") into [`Detections2d`]. See the crate
/// documentation.
pub fn read_dlc_h5(path: impl AsRef<Path>) -> Result<Detections2d> {
    let path = path.as_ref();
    parse_dlc_h5(path, crate::csv_formats::read_bytes(path)?, None)
}

/// How many times its own size a file's decoded datasets may be: uncompressed data cannot exceed the file,
/// and DeepLabCut writes its tables uncompressed; the margin admits compressed ones.
pub const MAX_DECODED_FACTOR: u64 = 16;

/// The most bytes one decoded read (a dataset, a chunk, an attribute) of a file of `n_bytes` may allocate:
/// [`MAX_DECODED_FACTOR`] × its size, and at least 64 KiB.
pub fn decoded_limit(n_bytes: u64) -> u64 {
    n_bytes.saturating_mul(MAX_DECODED_FACTOR).max(64 * 1024)
}

/// [`read_dlc_h5`] of a file's bytes (`path` names it in errors); points must lie within
/// [`PixelBounds::for_image`] of `image_size`. Every size the file declares (dimensions, chunk sizes, string
/// lengths, object headers) is held to [`decoded_limit`] of the file's real size before anything is allocated
/// for it.
pub fn parse_dlc_h5(
    path: &Path,
    bytes: Vec<u8>,
    image_size: Option<[u32; 2]>,
) -> Result<Detections2d> {
    let n_bytes = bytes.len() as u64;
    let file = open_limited(path, bytes)?;
    parse_dlc_file(path, &file, n_bytes, image_size)
}

/// Opens an HDF5 file's bytes with every declared size held to [`decoded_limit`] of the real size, and refuses a
/// file shorter than its superblock says.
pub(crate) fn open_limited(path: &Path, bytes: Vec<u8>) -> Result<Hdf5File> {
    let h5err =
        |object: &str, e: hdf5_reader::error::Error| IoError::hdf5(path, object, e.to_string());
    let n_bytes = bytes.len() as u64;
    let limit = decoded_limit(n_bytes);
    let limit_usize = usize::try_from(limit).unwrap_or(usize::MAX);
    let options = OpenOptions::default()
        .with_max_read_bytes(limit_usize)
        .with_max_chunk_bytes(limit_usize)
        .with_max_object_header_bytes(usize::try_from(n_bytes).unwrap_or(usize::MAX))
        .with_chunk_cache_bytes(0);
    let file = Hdf5File::from_vec_with_options(bytes, options).map_err(|e| h5err("/", e))?;
    // A truncated file can still parse when only unused tail data (e.g. PyTables indexes) is lost.
    let sb = file.superblock();
    let declared = sb.base_address.saturating_add(sb.eof_address);
    if declared > n_bytes {
        return Err(IoError::hdf5(
            path,
            "/",
            format!(
                "truncated file: the superblock declares {declared} bytes, the file has {n_bytes}"
            ),
        ));
    }
    Ok(file)
}

/// [`parse_dlc_h5`] of an opened file of `n_bytes` bytes.
pub(crate) fn parse_dlc_file(
    path: &Path,
    file: &Hdf5File,
    n_bytes: u64,
    image_size: Option<[u32; 2]>,
) -> Result<Detections2d> {
    let bounds = PixelBounds::for_image(image_size);
    let h5err =
        |object: &str, e: hdf5_reader::error::Error| IoError::hdf5(path, object, e.to_string());
    let limit = decoded_limit(n_bytes);
    let root = file.root_group().map_err(|e| h5err("/", e))?;
    let (groups, _) = root.member_names().map_err(|e| h5err("/", e))?;
    // The DataFrame's key: DeepLabCut's, else the only group in the file.
    let key = if groups.iter().any(|g| g == DLC_KEY) {
        DLC_KEY.to_string()
    } else if groups.len() == 1 {
        groups[0].clone()
    } else {
        return Err(IoError::hdf5(
            path,
            "/",
            format!(
                "expected a pandas DataFrame under key `{DLC_KEY}`, found groups [{}]",
                groups.join(", ")
            ),
        ));
    };
    let gpath = format!("/{key}");
    let group = file.group(&gpath).map_err(|e| h5err(&gpath, e))?;
    let attrs = group.attributes().map_err(|e| h5err(&gpath, e))?;
    let attr_str = |name: &str| -> Option<String> {
        attrs
            .iter()
            .find(|a| a.name == name)
            .and_then(|a| a.read_string().ok())
    };
    let attr_path = |name: &str| format!("{gpath}@{name}");
    match attr_str("pandas_type").as_deref() {
        Some("frame_table") => {}
        Some("frame") => return read_fixed(path, &group, &gpath, n_bytes, &bounds),
        other => {
            return Err(IoError::hdf5(
                path,
                attr_path("pandas_type"),
                format!(
                    "expected a pandas DataFrame (`frame_table` or `frame`), found {}",
                    other.map_or("no pandas_type attribute".to_string(), |s| format!("`{s}`"))
                ),
            ))
        }
    }

    // Column labels: protocol-0 pickle of [(1, [(scorer, [individual,] bodypart, coord), …])].
    let nia = attr_path("non_index_axes");
    let raw = attrs
        .iter()
        .find(|a| a.name == "non_index_axes")
        .ok_or_else(|| IoError::hdf5(path, &nia, "missing attribute (column labels)"))?;
    let labels = decode_column_labels(&raw.raw_data).map_err(|m| IoError::hdf5(path, &nia, m))?;
    let Layout { names, cols } = layout_from_labels(path, &nia, &labels)?;

    // The table: compound rows (index: i64, values_block_0: f64[n_cols]).
    let tpath = format!("{gpath}/table");
    let table = group.dataset("table").map_err(|e| h5err(&tpath, e))?;
    let Datatype::Compound { size, fields } = table.dtype().clone() else {
        return Err(IoError::hdf5(
            path,
            &tpath,
            "expected a compound (PyTables table) datatype",
        ));
    };
    let field = |name: &str| fields.iter().find(|f| f.name == name);
    if let Some(extra) = fields
        .iter()
        .find(|f| f.name != "index" && f.name != "values_block_0")
    {
        return Err(IoError::hdf5(
            path,
            &tpath,
            format!(
                "unexpected field `{}` (only all-float DeepLabCut tables with one values block are supported)",
                extra.name
            ),
        ));
    }
    let idx = match field("index") {
        Some(f) if matches!(f.datatype, Datatype::FixedPoint { size: 8, .. }) => {
            f.byte_offset as usize
        }
        _ => {
            return Err(IoError::hdf5(
                path,
                &tpath,
                "expected an 8-byte integer field `index` (video frame)",
            ))
        }
    };
    let n_labels = labels.len();
    let vals = match field("values_block_0") {
        Some(f) => match &f.datatype {
            Datatype::Array { base, dims }
                if matches!(**base, Datatype::FloatingPoint { size: 8, .. })
                    && dims.len() == 1
                    && dims[0] as usize == n_labels =>
            {
                f.byte_offset as usize
            }
            Datatype::Array { dims, .. } => {
                return Err(IoError::hdf5(
                    path,
                    &tpath,
                    format!("field `values_block_0` has shape {dims:?}, expected [{n_labels}] f64 (one per column label)"),
                ))
            }
            _ => return Err(IoError::hdf5(path, &tpath, "field `values_block_0` is not an f64 array")),
        },
        None => return Err(IoError::hdf5(path, &tpath, "missing field `values_block_0`")),
    };
    let row_size = size as usize;
    if idx + 8 > row_size || vals + 8 * n_labels > row_size {
        return Err(IoError::hdf5(
            path,
            &tpath,
            "compound fields exceed the row size",
        ));
    }
    let shape = table.shape().to_vec();
    let declared_rows = match shape.as_slice() {
        [n] => *n,
        other => {
            return Err(IoError::hdf5(
                path,
                &tpath,
                format!("expected a 1-D table, found shape {other:?}"),
            ))
        }
    };
    check_declared(path, &tpath, declared_rows, row_size as u64, limit, n_bytes)?;
    let data = table.read_native_bytes().map_err(|e| h5err(&tpath, e))?;
    if row_size == 0 || data.len() % row_size != 0 {
        return Err(IoError::hdf5(
            path,
            &tpath,
            "table data is not a whole number of rows",
        ));
    }
    let n_rows = data.len() / row_size;
    if n_rows == 0 {
        return Err(IoError::hdf5(path, &tpath, "table has no rows"));
    }
    let f64_at = |row: &[u8], off: usize| {
        let mut b = [0u8; 8];
        b.copy_from_slice(&row[off..off + 8]);
        f64::from_ne_bytes(b)
    };
    let mut asm = Assembler::new(names.len());
    for (r, row) in data.chunks_exact(row_size).enumerate() {
        let mut b = [0u8; 8];
        b.copy_from_slice(&row[idx..idx + 8]);
        let frame = i64::from_ne_bytes(b);
        let value = |c: usize| f64_at(row, vals + 8 * c);
        let cells = row_cells(path, &tpath, r, frame, &names, &cols, &value, &bounds)?;
        asm.push_row(frame, r as u64, cells);
    }
    asm.finish(path.to_path_buf(), names, |f, r1, r2| {
        IoError::hdf5(
            path,
            &tpath,
            format!("frame {f} appears twice (rows {r1} and {r2})"),
        )
    })
}

/// Refuses a dataset that declares `rows` rows of `row_bytes` each when that is more than `limit` bytes, before
/// anything is allocated for it.
pub(crate) fn check_declared(
    path: &Path,
    object: &str,
    rows: u64,
    row_bytes: u64,
    limit: u64,
    n_bytes: u64,
) -> Result<()> {
    let bytes = rows.saturating_mul(row_bytes);
    if bytes > limit {
        return Err(IoError::hdf5(
            path,
            object,
            format!(
                "declares {rows} elements of {row_bytes} bytes ({bytes} bytes), more than a file of {n_bytes} bytes can hold \
                 (at most {MAX_DECODED_FACTOR} × its size decoded): the file is corrupt"
            ),
        ));
    }
    Ok(())
}

/// Converts one table row (`value(c)` = column c) into points: NaN = missing, other non-finite = error.
#[allow(clippy::too_many_arguments)]
fn row_cells(
    path: &Path,
    object: &str,
    r: usize,
    frame: i64,
    names: &[String],
    cols: &[(usize, usize, Option<usize>)],
    value: &dyn Fn(usize) -> f64,
    bounds: &PixelBounds,
) -> Result<Vec<Option<Point2>>> {
    if frame < 0 {
        return Err(IoError::hdf5(
            path,
            object,
            format!("row {r}: negative frame number {frame} (video frames count from 0)"),
        ));
    }
    let mut cells = Vec::with_capacity(names.len());
    for (name, &(xc, yc, lc)) in names.iter().zip(cols) {
        let at = |what: &str| format!("row {r} (frame {frame}), {name}/{what}");
        let get = |c: usize, coord: &str| -> Result<Option<f64>> {
            let v = value(c);
            if v.is_nan() {
                Ok(None)
            } else if v.is_finite() {
                Ok(Some(v))
            } else {
                Err(IoError::hdf5(
                    path,
                    object,
                    format!("{}: non-finite value {v}", at(coord)),
                ))
            }
        };
        let (x, y) = (get(xc, "x")?, get(yc, "y")?);
        let likelihood = match lc {
            Some(lc) => get(lc, "likelihood")?,
            None => None,
        };
        if let Some(l) = likelihood {
            if !(-1e-6..=1.0 + 1e-6).contains(&l) {
                return Err(IoError::hdf5(
                    path,
                    object,
                    format!("{}: {l} outside [0, 1]", at("likelihood")),
                ));
            }
        }
        cells.push(match (x, y) {
            (Some(x), Some(y)) if bounds.check(x, y).is_some() => {
                return Err(IoError::hdf5(
                    path,
                    object,
                    format!("{}: {}", at("x/y"), bounds.check(x, y).unwrap_or_default()),
                ))
            }
            (Some(x), Some(y)) => Some(Point2 {
                x,
                y,
                likelihood: likelihood.map(|l| l.clamp(0.0, 1.0)),
            }),
            (None, None) => None,
            _ => {
                return Err(IoError::hdf5(
                    path,
                    object,
                    format!("{}: only one of x, y is NaN", at("x/y")),
                ))
            }
        });
    }
    Ok(cells)
}

/// Maps `(scorer, [individual,] bodypart, coord)` label tuples to body-part columns.
fn layout_from_labels(path: &Path, object: &str, labels: &[Vec<String>]) -> Result<Layout> {
    let multi = labels.first().is_some_and(|l| l.len() == 4);
    let label_refs: Vec<(Option<&str>, &str, &str)> = labels
        .iter()
        .map(|l| {
            if multi {
                (Some(l[1].as_str()), l[2].as_str(), l[3].as_str())
            } else {
                (None, l[1].as_str(), l[2].as_str())
            }
        })
        .collect();
    layout_columns(&label_refs, &|level, i, msg| {
        let what = match level {
            HeaderLevel::Individuals => "individuals",
            HeaderLevel::Bodyparts => "bodyparts",
            HeaderLevel::Coords => "coords",
        };
        let at = i.map_or(String::new(), |i| format!(" of column {i}"));
        IoError::hdf5(path, object, format!("{what} level{at}: {msg}"))
    })
}

/// pandas "fixed" format: `axis1` (index), `block0_values` (rows × columns), column labels from
/// `block0_items_level<i>` / `block0_items_label<i>` (MultiIndex levels and codes).
fn read_fixed(
    path: &Path,
    group: &hdf5_reader::group::Group,
    gpath: &str,
    n_bytes: u64,
    bounds: &PixelBounds,
) -> Result<Detections2d> {
    let limit = decoded_limit(n_bytes);
    let obj = |name: &str| format!("{gpath}/{name}");
    // Every dataset's declared size is checked before it is read.
    let dataset = |name: &str| {
        let ds = group
            .dataset(name)
            .map_err(|e| IoError::hdf5(path, obj(name), e.to_string()))?;
        let n = ds.num_elements().unwrap_or(u64::MAX);
        let size = ds.raw_element_size().map_or(u64::MAX, |s| s as u64);
        check_declared(path, &obj(name), n, size, limit, n_bytes)?;
        Ok::<_, IoError>(ds)
    };
    let attrs = group
        .attributes()
        .map_err(|e| IoError::hdf5(path, gpath, e.to_string()))?;
    let int_attr = |name: &str| -> Option<i64> {
        attrs
            .iter()
            .find(|a| a.name == name)
            .and_then(|a| a.read_scalar::<i64>().ok())
    };
    if int_attr("nblocks") != Some(1) {
        return Err(IoError::hdf5(
            path,
            format!("{gpath}@nblocks"),
            "only all-float DataFrames with one block are supported",
        ));
    }
    let nlevels = match int_attr("block0_items_nlevels") {
        Some(n @ 3..=4) => n as usize,
        _ => {
            return Err(IoError::hdf5(
                path,
                format!("{gpath}@block0_items_nlevels"),
                "expected 3 or 4 column levels (scorer, [individual,] bodypart, coord)",
            ))
        }
    };
    let mut levels = Vec::with_capacity(nlevels);
    let mut codes = Vec::with_capacity(nlevels);
    for i in 0..nlevels {
        let lv = format!("block0_items_level{i}");
        levels.push(
            dataset(&lv)?
                .read_strings()
                .map_err(|e| IoError::hdf5(path, obj(&lv), e.to_string()))?,
        );
        let lb = format!("block0_items_label{i}");
        codes.push(read_ints(&dataset(&lb)?).map_err(|m| IoError::hdf5(path, obj(&lb), m))?);
    }
    let n_cols = codes[0].len();
    let mut labels = Vec::with_capacity(n_cols);
    for c in 0..n_cols {
        let mut label = Vec::with_capacity(nlevels);
        for i in 0..nlevels {
            let name = codes[i]
                .get(c)
                .and_then(|&k| usize::try_from(k).ok())
                .and_then(|k| levels[i].get(k));
            match name {
                Some(s) => label.push(s.clone()),
                None => {
                    return Err(IoError::hdf5(
                        path,
                        obj(&format!("block0_items_label{i}")),
                        format!("column {c}: code out of range of the level values"),
                    ))
                }
            }
        }
        labels.push(label);
    }
    let Layout { names, cols } = layout_from_labels(path, &obj("block0_items_level0"), &labels)?;
    let index = read_ints(&dataset("axis1")?).map_err(|m| IoError::hdf5(path, obj("axis1"), m))?;
    let vpath = obj("block0_values");
    let values = dataset("block0_values")?;
    let shape = values.shape().to_vec();
    if shape != [index.len() as u64, n_cols as u64] {
        return Err(IoError::hdf5(
            path,
            &vpath,
            format!(
                "shape {shape:?}, expected [{}, {n_cols}] (index length × columns)",
                index.len()
            ),
        ));
    }
    check_declared(
        path,
        &vpath,
        shape[0],
        shape[1].saturating_mul(8),
        limit,
        n_bytes,
    )?;
    let data: Vec<f64> = values
        .read_array::<f64>()
        .map_err(|e| IoError::hdf5(path, &vpath, e.to_string()))?
        .into_iter()
        .collect();
    if index.is_empty() || data.len() != index.len() * n_cols {
        return Err(IoError::hdf5(
            path,
            &vpath,
            "no rows, or fewer values than index × columns",
        ));
    }
    let mut asm = Assembler::new(names.len());
    for (r, (&frame, row)) in index.iter().zip(data.chunks_exact(n_cols)).enumerate() {
        let cells = row_cells(path, &vpath, r, frame, &names, &cols, &|c| row[c], bounds)?;
        asm.push_row(frame, r as u64, cells);
    }
    asm.finish(path.to_path_buf(), names, |f, r1, r2| {
        IoError::hdf5(
            path,
            obj("axis1"),
            format!("frame {f} appears twice (rows {r1} and {r2})"),
        )
    })
}

/// Reads a 1-D integer dataset of any signed width (pandas stores MultiIndex codes as int8/int16/…).
fn read_ints(ds: &hdf5_reader::Dataset) -> std::result::Result<Vec<i64>, String> {
    let e = |e: hdf5_reader::error::Error| e.to_string();
    let v: Vec<i64> = match ds.dtype() {
        Datatype::FixedPoint {
            size: 1,
            signed: true,
            ..
        } => ds
            .read_array::<i8>()
            .map_err(e)?
            .iter()
            .map(|&x| x as i64)
            .collect(),
        Datatype::FixedPoint {
            size: 2,
            signed: true,
            ..
        } => ds
            .read_array::<i16>()
            .map_err(e)?
            .iter()
            .map(|&x| x as i64)
            .collect(),
        Datatype::FixedPoint {
            size: 4,
            signed: true,
            ..
        } => ds
            .read_array::<i32>()
            .map_err(e)?
            .iter()
            .map(|&x| x as i64)
            .collect(),
        Datatype::FixedPoint {
            size: 8,
            signed: true,
            ..
        } => ds.read_array::<i64>().map_err(e)?.into_iter().collect(),
        other => return Err(format!("expected a signed integer array, found {other:?}")),
    };
    Ok(v)
}

/// Decodes `non_index_axes` into column label tuples (each 3 or 4 strings, all the same length).
fn decode_column_labels(raw: &[u8]) -> std::result::Result<Vec<Vec<String>>, String> {
    // Fixed-length string attribute: the pickle ends at the first NUL padding byte, if any.
    let end = raw.iter().position(|&b| b == 0).unwrap_or(raw.len());
    let value = serde_pickle::value_from_slice(
        &raw[..end],
        serde_pickle::DeOptions::new().decode_strings(),
    )
    .map_err(|e| format!("cannot decode the pickled column labels: {e}"))?;
    let bad = |what: &str| format!("unexpected column-label structure: {what}");
    let Value::List(axes) = value else {
        return Err(bad("expected a list of (axis, labels)"));
    };
    let mut out = None;
    for axis in axes {
        let (Value::Tuple(pair) | Value::List(pair)) = axis else {
            return Err(bad("expected (axis, labels) pairs"));
        };
        match pair.as_slice() {
            [Value::I64(1), Value::List(cols)] => out = Some(cols.clone()),
            [Value::I64(_), _] => {}
            _ => return Err(bad("expected (axis, labels) pairs")),
        }
    }
    let cols = out.ok_or_else(|| bad("no labels for axis 1"))?;
    let mut labels = Vec::with_capacity(cols.len());
    for col in cols {
        let (Value::Tuple(parts) | Value::List(parts)) = col else {
            return Err(bad(
                "columns must be (scorer, [individual,] bodypart, coord) tuples",
            ));
        };
        let strs: Vec<String> = parts
            .into_iter()
            .map(|p| match p {
                Value::String(s) => Ok(s),
                other => Err(bad(&format!("non-string label {other:?}"))),
            })
            .collect::<std::result::Result<_, _>>()?;
        labels.push(strs);
    }
    let n = labels.first().map_or(3, Vec::len);
    if !(3..=4).contains(&n) || labels.iter().any(|l| l.len() != n) {
        return Err(bad(
            "columns must be (scorer, [individual,] bodypart, coord) tuples",
        ));
    }
    Ok(labels)
}
