//! SLEAP analysis HDF5 files written by h5py (the test venv of `.ci/venv.sh`), read back: SLEAP's default
//! layout, a `dims`-labelled layout in float32, tracks, occupancy, scores as likelihoods, string encodings, and
//! bad files as errors naming the file and the object. Without the venv the tests say so and return.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use serde_json::{json, Value};

/// The test venv's Python, or `None` (with the reason printed) when it cannot be made; made once per run (the
/// tests run in parallel).
fn venv_python() -> Option<PathBuf> {
    static PY: std::sync::OnceLock<Option<PathBuf>> = std::sync::OnceLock::new();
    let py = PY.get_or_init(make_venv).clone();
    if py.is_none() {
        eprintln!("SKIPPED: no test venv (see above)");
    }
    py
}

fn make_venv() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let o = match Command::new("bash")
        .arg(root.join(".ci/venv.sh"))
        .current_dir(&root)
        .output()
    {
        Ok(o) => o,
        Err(e) => {
            eprintln!("SKIPPED: cannot run .ci/venv.sh: {e}");
            return None;
        }
    };
    if !o.status.success() {
        eprintln!(
            "SKIPPED: .ci/venv.sh failed (no numpy/h5py): {}",
            String::from_utf8_lossy(&o.stderr)
        );
        return None;
    }
    let out = String::from_utf8_lossy(&o.stdout);
    let venv = out.lines().last().unwrap_or("").trim().to_string();
    let py = Path::new(&venv).join("bin/python");
    py.is_file().then_some(py).or_else(|| {
        eprintln!("SKIPPED: .ci/venv.sh printed `{venv}`, which has no bin/python");
        None
    })
}

/// Writes HDF5 files from a JSON description: `[{"path", "datasets": {name: {"data", "dtype", "dims"?}}}]`;
/// `null` in data is NaN, `"inf"` is +∞; dtype `S` = fixed-length bytes, `str` = variable-length UTF-8.
const WRITER: &str = r#"
import json, sys
import numpy as np, h5py
def conv(x):
    if isinstance(x, list):
        return [conv(v) for v in x]
    if x is None:
        return float("nan")
    if x == "inf":
        return float("inf")
    return x
for f in json.load(sys.stdin):
    with h5py.File(f["path"], "w") as h:
        for name, d in f["datasets"].items():
            if d["dtype"] == "S":
                data = np.array([s.encode() for s in d["data"]], dtype="S")
            elif d["dtype"] == "str":
                data = np.array(d["data"], dtype=h5py.string_dtype())
            else:
                data = np.array(conv(d["data"]), dtype=d["dtype"])
            ds = h.create_dataset(name, data=data)
            if "dims" in d:
                ds.attrs["dims"] = json.dumps(d["dims"])
"#;

fn write_h5(py: &Path, files: &Value) {
    let mut child = Command::new(py)
        .arg("-c")
        .arg(WRITER)
        .stdin(Stdio::piped())
        .spawn()
        .expect("python runs");
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(files.to_string().as_bytes())
        .unwrap();
    assert!(child.wait().unwrap().success(), "h5py failed to write");
}

const NODES: [&str; 3] = ["nose", "l_eye", "r_eye"];
const N_FRAMES: usize = 5;

/// The test's points: track t, node n, frame f → (x, y, score), `None` for a missing point.
fn point(t: usize, n: usize, f: usize) -> Option<(f64, f64, f64)> {
    if (t, n, f) == (0, 1, 2) || (t == 1 && f == 0) {
        return None;
    }
    Some((
        100.0 * (t + 1) as f64 + 10.0 * n as f64 + f as f64 + 0.125,
        50.0 + 7.0 * n as f64 - f as f64 + 0.5,
        0.1 + 0.2 * n as f64 + 0.01 * f as f64 + 0.3 * t as f64,
    ))
}

/// SLEAP's default ("matlab") layout: tracks (track, xy, node, frame), point_scores (track, node, frame),
/// track_occupancy (frame, track); track 0 leaves frame 4 unoccupied (its points are NaN there too).
fn default_layout(path: &Path, names_dtype: &str) -> Value {
    let occupied = |t: usize, f: usize| !(t == 0 && f == 4);
    let pt = |t, n, f| point(t, n, f).filter(|_| occupied(t, f));
    let tracks: Vec<Value> = (0..2)
        .map(|t| {
            json!((0..2)
                .map(|xy| (0..3)
                    .map(|n| (0..N_FRAMES)
                        .map(|f| pt(t, n, f).map(|p| if xy == 0 { p.0 } else { p.1 }))
                        .collect::<Vec<_>>())
                    .collect::<Vec<_>>())
                .collect::<Vec<_>>())
        })
        .collect();
    let scores: Vec<Value> = (0..2)
        .map(|t| {
            json!((0..3)
                .map(|n| (0..N_FRAMES)
                    .map(|f| pt(t, n, f).map(|p| p.2))
                    .collect::<Vec<_>>())
                .collect::<Vec<_>>())
        })
        .collect();
    let occupancy: Vec<Vec<u8>> = (0..N_FRAMES)
        .map(|f| (0..2).map(|t| occupied(t, f) as u8).collect())
        .collect();
    json!({"path": path, "datasets": {
        "tracks": {"data": tracks, "dtype": "float64"},
        "point_scores": {"data": scores, "dtype": "float64"},
        "track_occupancy": {"data": occupancy, "dtype": "uint8"},
        "node_names": {"data": NODES, "dtype": names_dtype},
        "track_names": {"data": ["track_0", "track_1"], "dtype": "S"},
    }})
}

fn check_track(d: &acinonyx_io::Detections2d, t: usize, frames: &[i64], f32: bool) {
    assert_eq!(d.bodyparts, NODES);
    assert_eq!(d.frames, frames);
    for (row, &f) in d.points.iter().zip(frames) {
        for (n, cell) in row.iter().enumerate() {
            match (point(t, n, f as usize), cell) {
                (None, None) => {}
                (Some((x, y, s)), Some(p)) => {
                    let (x, y, s) = if f32 {
                        (x as f32 as f64, y as f32 as f64, s as f32 as f64)
                    } else {
                        (x, y, s)
                    };
                    assert_eq!((p.x, p.y, p.likelihood), (x, y, Some(s)), "t{t} n{n} f{f}");
                }
                (want, got) => panic!("track {t} node {n} frame {f}: {want:?} vs {got:?}"),
            }
        }
    }
}

#[test]
fn sleap_default_layout_tracks_occupancy_and_scores() {
    let Some(py) = venv_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (
        dir.path().join("cam1.analysis.h5"),
        dir.path().join("vlen.analysis.h5"),
    );
    write_h5(
        &py,
        &json!([default_layout(&a, "S"), default_layout(&b, "str")]),
    );
    for p in [&a, &b] {
        let d = acinonyx_io::read_sleap_h5(p, 0).unwrap();
        check_track(&d, 0, &[0, 1, 2, 3], false);
        // read_detections sniffs SLEAP and takes the first track.
        assert_eq!(acinonyx_io::read_detections(p).unwrap().points, d.points);
        let d1 = acinonyx_io::read_sleap_h5(p, 1).unwrap();
        // Track 1 occupies frame 0 but has no point there: the row is present and empty.
        check_track(&d1, 1, &[0, 1, 2, 3, 4], false);
    }
    let e = acinonyx_io::read_sleap_h5(&a, 2).unwrap_err().to_string();
    assert!(
        e.contains("cam1.analysis.h5") && e.contains("/tracks") && e.contains("2 track(s)"),
        "{e}"
    );
}

#[test]
fn sleap_dims_attribute_orders_the_axes() {
    let Some(py) = venv_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("std.analysis.h5");
    // "standard" layout: tracks (frame, node, xy, track), point_scores (frame, node, track), float32; no
    // occupancy: a frame is present where the track has a point.
    let tracks: Vec<Value> = (0..N_FRAMES)
        .map(|f| {
            json!((0..3)
                .map(|n| (0..2)
                    .map(|xy| (0..2)
                        .map(|t| point(t, n, f).map(|p| if xy == 0 { p.0 } else { p.1 }))
                        .collect::<Vec<_>>())
                    .collect::<Vec<_>>())
                .collect::<Vec<_>>())
        })
        .collect();
    let scores: Vec<Value> = (0..N_FRAMES)
        .map(|f| {
            json!((0..3)
                .map(|n| (0..2)
                    .map(|t| point(t, n, f).map(|p| p.2))
                    .collect::<Vec<_>>())
                .collect::<Vec<_>>())
        })
        .collect();
    write_h5(
        &py,
        &json!([{"path": path, "datasets": {
            "tracks": {"data": tracks, "dtype": "float32", "dims": ["frame", "node", "xy", "track"]},
            "point_scores": {"data": scores, "dtype": "float32", "dims": ["frame", "node", "track"]},
            "node_names": {"data": NODES, "dtype": "S"},
        }}]),
    );
    check_track(
        &acinonyx_io::read_sleap_h5(&path, 0).unwrap(),
        0,
        &[0, 1, 2, 3, 4],
        true,
    );
    // Track 1 has no point in frame 0: without occupancy that frame is absent.
    check_track(
        &acinonyx_io::read_sleap_h5(&path, 1).unwrap(),
        1,
        &[1, 2, 3, 4],
        true,
    );
}

#[test]
fn bad_sleap_files_name_file_and_object() {
    let Some(py) = venv_python() else { return };
    let dir = tempfile::tempdir().unwrap();
    let good = |name: &str| default_layout(&dir.path().join(name), "S");
    let mut fewer_names = good("names.h5");
    fewer_names["datasets"]["node_names"]["data"] = json!(["nose", "l_eye"]);
    let mut dup_names = good("dup.h5");
    dup_names["datasets"]["node_names"]["data"] = json!(["nose", "nose", "r_eye"]);
    let mut inf = good("inf.h5");
    inf["datasets"]["tracks"]["data"][0][1][2][3] = json!("inf");
    let mut scores_shape = good("scores.h5");
    scores_shape["datasets"]["point_scores"]["data"] = json!(vec![vec![vec![0.5; N_FRAMES]; 3]; 1]);
    let mut bad_dims = good("dims.h5");
    bad_dims["datasets"]["tracks"]["dims"] = json!(["track", "xy", "node", "time"]);
    let mut no_names = good("nonames.h5");
    no_names["datasets"]
        .as_object_mut()
        .unwrap()
        .remove("node_names");
    let cases = [
        (fewer_names, "/tracks", "node_names has 2"),
        (dup_names, "/node_names", "appears twice"),
        (inf, "/tracks", "frame 3, track 0, node `r_eye`"),
        (scores_shape, "/point_scores", "track"),
        (bad_dims, "/tracks@dims", "expected the axes"),
        (no_names, "/node_names", "missing dataset"),
    ];
    write_h5(
        &py,
        &Value::Array(cases.iter().map(|c| c.0.clone()).collect()),
    );
    for (spec, object, what) in &cases {
        let path = PathBuf::from(spec["path"].as_str().unwrap());
        let e = acinonyx_io::read_sleap_h5(&path, 0)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(path.file_name().unwrap().to_str().unwrap())
                && e.contains(object)
                && e.contains(what),
            "{}: expected `{object}` and `{what}` in: {e}",
            path.display()
        );
    }
}
