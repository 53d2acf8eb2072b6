//! Anipose / aniposelib `calibration.toml` (also written by Pose2Sim), ecosystem.md §1.
//!
//! One table per camera (`[cam_0]`, `[cam_1]`, …; every table except `[metadata]` is a camera, ordered by
//! table name with numeric parts compared as numbers) with `name`, `size = [w, h]`, `matrix` (3×3 K),
//! `distortions`, `rotation` (Rodrigues vector, world→camera), `translation`, and optionally
//! `fisheye = true|false`. The translation unit is whatever the calibration board used (often mm in
//! Anipose, m in Pose2Sim), so the caller states it as `metres_per_unit`; cameras in this crate carry
//! translations in metres.

use crate::camera::{Camera, CameraError, Extrinsics, ModelHint, Pose};
use crate::lens::Distortion;
use toml::{Table, Value};

fn fmt_err(msg: String) -> CameraError {
    CameraError::Format(msg)
}

/// Largest magnitude of any number in a calibration file (pixels, or translations in the file's unit, e.g.
/// 1e7 mm = 10 km): beyond it a value is broken, not physical.
pub const MAX_CALIBRATION_VALUE: f64 = 1e7;

fn num(v: &Value, what: &str) -> Result<f64, CameraError> {
    let bounded = |x: f64| {
        if x.is_finite() && x.abs() > MAX_CALIBRATION_VALUE {
            Err(fmt_err(format!(
                "{what}: {x:e} is outside ±{MAX_CALIBRATION_VALUE:e} (not a physical value)"
            )))
        } else {
            Ok(x)
        }
    };
    match v {
        Value::Float(f) => bounded(*f),
        Value::Integer(i) => bounded(*i as f64),
        other => Err(fmt_err(format!(
            "{what}: expected a number, got {}",
            other.type_str()
        ))),
    }
}

fn nums(v: Option<&Value>, what: &str) -> Result<Vec<f64>, CameraError> {
    match v {
        Some(Value::Array(a)) => a
            .iter()
            .enumerate()
            .map(|(i, x)| num(x, &format!("{what}[{i}]")))
            .collect(),
        Some(other) => Err(fmt_err(format!(
            "{what}: expected an array, got {}",
            other.type_str()
        ))),
        None => Err(fmt_err(format!("{what}: missing"))),
    }
}

fn fixed<const N: usize>(v: Option<&Value>, what: &str) -> Result<[f64; N], CameraError> {
    let x = nums(v, what)?;
    x.try_into()
        .map_err(|x: Vec<f64>| fmt_err(format!("{what}: expected {N} numbers, got {}", x.len())))
}

fn matrix3(v: Option<&Value>, what: &str) -> Result<[[f64; 3]; 3], CameraError> {
    let rows = match v {
        Some(Value::Array(rows)) if rows.len() == 3 => rows,
        _ => return Err(fmt_err(format!("{what}: expected a 3×3 array of arrays"))),
    };
    let mut k = [[0.0; 3]; 3];
    for (i, row) in rows.iter().enumerate() {
        k[i] = fixed(Some(row), &format!("{what}[{i}]"))?;
    }
    Ok(k)
}

/// Natural order of table names: digit runs compare as numbers ("cam_2" < "cam_10").
fn natural_key(s: &str) -> Vec<(String, u64)> {
    let mut out = Vec::new();
    let mut text = String::new();
    let mut chars = s.chars().peekable();
    while let Some(&c) = chars.peek() {
        if c.is_ascii_digit() {
            let mut n = 0u64;
            while let Some(d) = chars.peek().and_then(|c| c.to_digit(10)) {
                n = n.saturating_mul(10).saturating_add(d as u64);
                chars.next();
            }
            out.push((std::mem::take(&mut text), n));
        } else {
            text.push(c);
            chars.next();
        }
    }
    out.push((text, u64::MAX));
    out
}

/// Parse a `calibration.toml` text into validated cameras (fixed poses, translations converted to metres
/// by `metres_per_unit`, e.g. 0.001 for mm).
///
/// Model choice per camera: `fisheye = true` → fisheye (4 coefficients), `fisheye = false` → pinhole
/// rad-tan (4 or 5 coefficients); without the key, `default_hint` decides. aniposelib itself treats a
/// missing key as a pinhole camera, so pass [`ModelHint::Pinhole`] to read its files faithfully.
pub fn read_calibration_toml(
    text: &str,
    metres_per_unit: f64,
    default_hint: ModelHint,
) -> Result<Vec<Camera>, CameraError> {
    if !(metres_per_unit.is_finite() && metres_per_unit > 0.0) {
        return Err(fmt_err(format!(
            "metres_per_unit must be finite and > 0, got {metres_per_unit}"
        )));
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let table: Table = text
        .parse()
        .map_err(|e: toml::de::Error| fmt_err(format!("not valid TOML: {e}")))?;
    let mut keys: Vec<&String> = table
        .iter()
        .filter(|(k, v)| k.as_str() != "metadata" && v.is_table())
        .map(|(k, _)| k)
        .collect();
    keys.sort_by_cached_key(|k| natural_key(k));
    if keys.is_empty() {
        return Err(fmt_err("no camera tables found".into()));
    }
    keys.into_iter()
        .map(|key| {
            let c = table[key].as_table().expect("filtered to tables");
            let what = |f: &str| format!("[{key}].{f}");
            let name = match c.get("name") {
                Some(Value::String(s)) => s.clone(),
                Some(v) => {
                    return Err(fmt_err(format!(
                        "{}: expected a string, got {}",
                        what("name"),
                        v.type_str()
                    )))
                }
                None => key.clone(),
            };
            let size: [f64; 2] = fixed(c.get("size"), &what("size"))?;
            let resolution = size.map(|s| {
                if s.fract() == 0.0 && s > 0.0 && s <= u32::MAX as f64 {
                    s as u32
                } else {
                    0
                }
            });
            if resolution.contains(&0) {
                return Err(fmt_err(format!(
                    "{}: expected two positive integers, got {size:?}",
                    what("size")
                )));
            }
            let k = matrix3(c.get("matrix"), &what("matrix"))?;
            let d = nums(c.get("distortions"), &what("distortions"))?;
            let rvec: [f64; 3] = fixed(c.get("rotation"), &what("rotation"))?;
            let t: [f64; 3] = fixed(c.get("translation"), &what("translation"))?;
            let hint = match c.get("fisheye") {
                Some(Value::Boolean(true)) => ModelHint::Fisheye,
                Some(Value::Boolean(false)) => ModelHint::Pinhole,
                Some(v) => {
                    return Err(fmt_err(format!(
                        "{}: expected a boolean, got {}",
                        what("fisheye"),
                        v.type_str()
                    )))
                }
                None => default_hint,
            };
            if !rvec.iter().all(|x| x.is_finite()) {
                return Err(fmt_err(format!("{}: non-finite value", what("rotation"))));
            }
            let ext = Extrinsics::from_rodrigues(rvec, t.map(|x| x * metres_per_unit));
            Camera::from_kdrt(name, resolution, k, &d, ext.r, ext.t, hint)
        })
        .collect()
}

/// Write cameras as `calibration.toml`: tables `cam_0`, `cam_1`, … in slice order (zero-padded from 11
/// cameras on), translations in the unit given by `metres_per_unit`, `fisheye = true` for fisheye
/// cameras, no distortion written as five zeros. Errors for per-frame poses, which the format cannot hold.
pub fn write_calibration_toml(
    cams: &[Camera],
    metres_per_unit: f64,
) -> Result<String, CameraError> {
    if !(metres_per_unit.is_finite() && metres_per_unit > 0.0) {
        return Err(fmt_err(format!(
            "metres_per_unit must be finite and > 0, got {metres_per_unit}"
        )));
    }
    let arr = |x: &[f64]| Value::Array(x.iter().map(|&v| Value::Float(v)).collect());
    let mut root = Table::new();
    let width = cams.len().saturating_sub(1).to_string().len();
    for (i, cam) in cams.iter().enumerate() {
        cam.validate()?;
        let Pose::Fixed(ext) = &cam.pose else {
            return Err(fmt_err(format!(
                "camera {:?} has a per-frame pose; calibration.toml holds one fixed pose per camera",
                cam.name
            )));
        };
        let mut t = Table::new();
        t.insert("name".into(), Value::String(cam.name.clone()));
        t.insert(
            "size".into(),
            Value::Array(
                cam.resolution
                    .iter()
                    .map(|&s| Value::Integer(s.into()))
                    .collect(),
            ),
        );
        t.insert(
            "matrix".into(),
            Value::Array(cam.k_matrix().iter().map(|r| arr(r)).collect()),
        );
        let d = match cam.distortion {
            Distortion::None => vec![0.0; 5],
            other => other.coefficients(),
        };
        t.insert("distortions".into(), arr(&d));
        t.insert("rotation".into(), arr(&ext.rodrigues()));
        t.insert(
            "translation".into(),
            arr(&ext.t.map(|x| x / metres_per_unit)),
        );
        if matches!(cam.distortion, Distortion::Fisheye(_)) {
            t.insert("fisheye".into(), Value::Boolean(true));
        }
        // zero-padded so that aniposelib's lexicographic table order is the slice order
        root.insert(format!("cam_{i:0width$}"), Value::Table(t));
    }
    let mut meta = Table::new();
    meta.insert("written_by".into(), Value::String("acinonyx-camera".into()));
    root.insert("metadata".into(), Value::Table(meta));
    toml::to_string(&root).map_err(|e| fmt_err(format!("serialising TOML: {e}")))
}
