//! Every export read back by an independent reader: a strict TRC parser written here, the `c3dio`
//! crate's C3D reader, numpy for NPY (in the tests' venv, `.ci/venv.sh`; skipped with a printed reason
//! when Python is unavailable), the `csv` crate for Anipose's CSV.

#![allow(clippy::needless_range_loop, clippy::type_complexity)]

use acinonyx_export::{export, write_export, Format, Units};
use acinonyx_report::{Observation, Results};
use serde_json::json;
use std::path::Path;

const NF: usize = 6;
const FIRST: i64 = 80;
const MARKERS: [&str; 3] = ["nose", "l_eye", "tail tip"];

/// Marker `m` at frame index `i`; marker 1 has no estimate at frame index 2.
fn pos(i: usize, m: usize) -> Option<[f64; 3]> {
    (!(i == 2 && m == 1)).then(|| {
        [
            0.1 * i as f64 + m as f64,
            -0.25 * m as f64 + 0.001 * i as f64,
            0.5 + 0.125 * m as f64,
        ]
    })
}

fn results() -> Results {
    let frames: Vec<i64> = (0..NF as i64).map(|i| FIRST + i).collect();
    let mut obs = vec![];
    for i in 0..NF {
        for m in 0..MARKERS.len() {
            if pos(i, m).is_none() {
                continue;
            }
            for c in 0..2 {
                // Camera 1 misses marker 0; marker 2 has no likelihood.
                if c == 1 && m == 0 {
                    continue;
                }
                obs.push(Observation {
                    frame: frames[i],
                    camera: c,
                    marker: m,
                    likelihood: (m != 2).then_some(0.5 + 0.25 * c as f64),
                    error_px: 1.0 + c as f64 + i as f64,
                });
            }
        }
    }
    Results {
        name: "synthetic".into(),
        fps: Some(120.0),
        positions: (0..NF)
            .map(|i| (0..MARKERS.len()).map(|m| pos(i, m)).collect())
            .collect(),
        frames,
        markers: MARKERS.map(String::from).to_vec(),
        uncertainty: vec![],
        cameras: vec!["cam1".into(), "cam2".into()],
        observations: Some(obs),
        scene: None,
        summary: json!({"fps": 120.0}),
        torques: None,
        grf: None,
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * (1.0 + b.abs())
}

/// A strict reader of OpenSim's TRC layout: fails on any deviation.
fn parse_trc(
    text: &str,
) -> (
    f64,
    String,
    Vec<String>,
    Vec<(usize, f64, Vec<Option<f64>>)>,
) {
    let lines: Vec<&str> = text.split('\n').collect();
    assert_eq!(lines.last(), Some(&""), "the file ends with a line break");
    let f = |l: &str| l.split('\t').map(String::from).collect::<Vec<_>>();
    let l1 = f(lines[0]);
    assert_eq!(&l1[..3], ["PathFileType", "4", "(X/Y/Z)"]);
    assert_eq!(l1.len(), 4);
    assert_eq!(
        f(lines[1]),
        [
            "DataRate",
            "CameraRate",
            "NumFrames",
            "NumMarkers",
            "Units",
            "OrigDataRate",
            "OrigDataStartFrame",
            "OrigNumFrames"
        ]
    );
    let l3 = f(lines[2]);
    assert_eq!(l3.len(), 8);
    let rate: f64 = l3[0].parse().unwrap();
    assert_eq!(l3[1].parse::<f64>().unwrap(), rate);
    let nf: usize = l3[2].parse().unwrap();
    let nm: usize = l3[3].parse().unwrap();
    let units = l3[4].clone();
    assert_eq!(l3[5].parse::<f64>().unwrap(), rate);
    let _start: i64 = l3[6].parse().unwrap();
    assert_eq!(l3[7].parse::<usize>().unwrap(), nf);
    let l4 = f(lines[3]);
    assert_eq!(
        l4.len(),
        2 + 3 * nm,
        "line 4: Frame#, Time, then each marker name over three columns"
    );
    assert_eq!(&l4[..2], ["Frame#", "Time"]);
    let mut names = vec![];
    for k in 0..nm {
        assert!(!l4[2 + 3 * k].is_empty());
        assert_eq!(&l4[3 + 3 * k..5 + 3 * k], ["", ""]);
        names.push(l4[2 + 3 * k].clone());
    }
    let l5 = f(lines[4]);
    assert_eq!(l5.len(), 2 + 3 * nm);
    assert_eq!(&l5[..2], ["", ""]);
    for k in 0..nm {
        assert_eq!(
            &l5[2 + 3 * k..5 + 3 * k],
            [
                format!("X{}", k + 1),
                format!("Y{}", k + 1),
                format!("Z{}", k + 1)
            ]
        );
    }
    assert_eq!(lines[5], "", "line 6 is empty");
    let rows: Vec<_> = lines[6..lines.len() - 1]
        .iter()
        .map(|l| {
            let c = f(l);
            assert_eq!(c.len(), 2 + 3 * nm, "row `{l}`");
            let v = c[2..]
                .iter()
                .map(|s| (!s.is_empty()).then(|| s.parse::<f64>().unwrap()))
                .collect::<Vec<_>>();
            for k in 0..nm {
                let n = v[3 * k..3 * k + 3].iter().filter(|x| x.is_some()).count();
                assert!(
                    n == 0 || n == 3,
                    "row `{l}`: a marker is all there or all empty"
                );
            }
            (c[0].parse().unwrap(), c[1].parse().unwrap(), v)
        })
        .collect();
    assert_eq!(rows.len(), nf);
    (rate, units, names, rows)
}

#[test]
fn trc_reads_back_in_opensim_layout_y_up() {
    let r = results();
    for (units, s) in [(Units::Mm, 1000.0), (Units::M, 1.0)] {
        let text = String::from_utf8(export(&r, Format::Trc, units).unwrap()).unwrap();
        let (rate, u, names, rows) = parse_trc(&text);
        assert_eq!(rate, 120.0);
        assert_eq!(u, units.symbol());
        assert_eq!(names, MARKERS);
        for (i, (frame_no, time, v)) in rows.iter().enumerate() {
            assert_eq!(*frame_no, i + 1);
            assert!(close(*time, i as f64 / 120.0));
            for m in 0..MARKERS.len() {
                match pos(i, m) {
                    None => assert!(v[3 * m].is_none()),
                    Some(p) => {
                        // OpenSim's Y is up: (X, Y, Z) = (x, z, −y).
                        let want = [p[0] * s, p[2] * s, -p[1] * s];
                        for k in 0..3 {
                            assert!(
                                close(v[3 * m + k].unwrap(), want[k]),
                                "frame {i} marker {m}: {v:?} vs {want:?}"
                            );
                        }
                    }
                }
            }
        }
    }
}

#[test]
fn c3d_reads_back_with_the_c3dio_reader() {
    let r = results();
    let bytes = export(&r, Format::C3d, Units::Mm).unwrap();
    let c =
        c3dio::C3d::from_bytes(&bytes).unwrap_or_else(|e| panic!("c3dio cannot read it: {e:?}"));
    let p = &c.points;
    assert_eq!(
        p.labels
            .iter()
            .map(|l| l.trim().to_string())
            .collect::<Vec<_>>(),
        MARKERS
    );
    assert_eq!(p.units.iter().collect::<String>().trim(), "mm");
    assert_eq!(p.frame_rate, 120.0);
    assert_eq!(
        (p.first_frame, p.last_frame),
        (FIRST as u16 + 1, FIRST as u16 + NF as u16)
    );
    assert_eq!((p.rows(), p.cols()), (NF, MARKERS.len()));
    for i in 0..NF {
        for m in 0..MARKERS.len() {
            let q = p[i][m];
            match pos(i, m) {
                Some(x) => {
                    for k in 0..3 {
                        assert!(
                            ((q.point[k] as f64) - x[k] * 1000.0).abs() < 1e-3,
                            "frame {i} marker {m}: {q:?}"
                        );
                    }
                    assert!(q.residual >= 0.0, "a valid point: {q:?}");
                    // Camera 0 saw every marker, camera 1 all but marker 0.
                    assert_eq!(q.cameras[..2], [true, m != 0], "{q:?}");
                }
                None => {
                    assert_eq!(q.point, [0.0; 3]);
                    assert!(
                        q.residual != 0.0 && q.cameras.iter().all(|&c| c),
                        "the invalid word −1: {q:?}"
                    );
                }
            }
        }
    }
    // The invalid word as C3D defines it: the fourth float of the point is −1.
    let data_start = u16::from_le_bytes([bytes[16], bytes[17]]) as usize;
    let at = (data_start - 1) * 512 + (2 * MARKERS.len() + 1) * 16 + 12;
    assert_eq!(
        f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()),
        -1.0
    );
}

#[test]
fn anipose_csv_has_anipose_columns_and_values() {
    let r = results();
    let text = export(&r, Format::AniposeCsv, Units::Mm).unwrap();
    let mut rd = csv::ReaderBuilder::new().from_reader(&text[..]);
    let h: Vec<String> = rd.headers().unwrap().iter().map(String::from).collect();
    let mut want: Vec<String> = vec![];
    for m in MARKERS {
        for s in ["x", "y", "z", "error", "ncams", "score"] {
            want.push(format!("{m}_{s}"));
        }
    }
    for i in 0..3 {
        for j in 0..3 {
            want.push(format!("M_{i}{j}"));
        }
    }
    want.extend(["center_0", "center_1", "center_2", "fnum"].map(String::from));
    assert_eq!(h, want);
    let rows: Vec<csv::StringRecord> = rd.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), NF);
    for (i, row) in rows.iter().enumerate() {
        let g = |k: usize| row.get(k).unwrap();
        let num = |k: usize| g(k).parse::<f64>().unwrap();
        assert_eq!(num(h.len() - 1), (FIRST + i as i64) as f64);
        for m in 0..MARKERS.len() {
            let b = 6 * m;
            match pos(i, m) {
                None => {
                    assert_eq!(
                        [g(b), g(b + 1), g(b + 2), g(b + 3), g(b + 4), g(b + 5)],
                        ["", "", "", "", "0", ""]
                    );
                }
                Some(p) => {
                    for k in 0..3 {
                        assert!(close(num(b + k), p[k] * 1000.0));
                    }
                    let ncams = if m == 0 { 1 } else { 2 };
                    assert_eq!(num(b + 4), ncams as f64);
                    let err = if m == 0 {
                        1.0 + i as f64
                    } else {
                        1.5 + i as f64
                    };
                    assert!(close(num(b + 3), err));
                    match m {
                        0 => assert!(close(num(b + 5), 0.5)),
                        1 => assert!(close(num(b + 5), 0.625)),
                        _ => assert_eq!(g(b + 5), "", "no likelihood: empty score"),
                    }
                }
            }
        }
        let m: Vec<f64> = (0..12).map(|k| num(18 + k)).collect();
        assert_eq!(m, [1., 0., 0., 0., 1., 0., 0., 0., 1., 0., 0., 0.]);
    }
}

/// The tests' Python (`.ci/venv.sh`), or why there is none.
fn python() -> Result<std::path::PathBuf, String> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let out = std::process::Command::new("bash")
        .arg(root.join(".ci/venv.sh"))
        .current_dir(&root)
        .output()
        .map_err(|e| format!("cannot run .ci/venv.sh: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            ".ci/venv.sh failed: {}",
            String::from_utf8_lossy(&out.stderr).trim()
        ));
    }
    let venv = String::from_utf8_lossy(&out.stdout)
        .lines()
        .last()
        .unwrap_or("")
        .to_string();
    let py = Path::new(&venv).join("bin/python");
    py.is_file()
        .then_some(py)
        .ok_or_else(|| format!("no python in the venv `{venv}`"))
}

#[test]
fn npy_reads_back_with_numpy() {
    let py = match python() {
        Ok(p) => p,
        Err(why) => {
            println!("SKIPPED: NPY read-back with numpy: {why}");
            return;
        }
    };
    let d = tempfile::tempdir().unwrap();
    // Through the command's path: an output folder on disk.
    let out = d.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let r = results();
    let mut csv = String::from("frame,marker,x,y,z\n");
    for (i, f) in r.frames.iter().enumerate() {
        for (m, name) in MARKERS.iter().enumerate() {
            match pos(i, m) {
                Some(p) => csv.push_str(&format!("{f},{name},{},{},{}\n", p[0], p[1], p[2])),
                None => csv.push_str(&format!("{f},{name},,,\n")),
            }
        }
    }
    std::fs::write(out.join("positions.csv"), csv).unwrap();
    std::fs::write(
        out.join("summary.json"),
        r#"{"fps": 120.0, "cameras": ["cam1", "cam2"]}"#,
    )
    .unwrap();
    let file = d.path().join("p.npy");
    write_export(&out, Format::Npy, None, &file).unwrap();
    let script = "import sys, json, numpy as np\n\
a = np.load(sys.argv[1], allow_pickle=False)\n\
print(json.dumps({'shape': list(a.shape), 'dtype': str(a.dtype), 'c': bool(a.flags['C_CONTIGUOUS']),\n\
 'data': [[[None if np.isnan(v) else float(v) for v in p] for p in f] for f in a]}))\n";
    let o = std::process::Command::new(&py)
        .args(["-c", script])
        .arg(&file)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "numpy: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["shape"], json!([NF, MARKERS.len(), 3]));
    assert_eq!(v["dtype"], "float64");
    for i in 0..NF {
        for m in 0..MARKERS.len() {
            let got = &v["data"][i][m];
            match pos(i, m) {
                None => assert_eq!(got, &json!([null, null, null]), "NaN where no estimate"),
                Some(p) => {
                    for k in 0..3 {
                        // Metres by default, read back through positions.csv's text: exact.
                        assert_eq!(got[k].as_f64().unwrap(), p[k], "frame {i} marker {m}");
                    }
                }
            }
        }
    }
}

#[test]
fn an_export_without_a_frame_rate_or_of_a_missing_folder_is_a_clear_error() {
    let mut r = results();
    r.fps = None;
    let e = format!("{:#}", export(&r, Format::Trc, Units::Mm).unwrap_err());
    assert!(e.contains("fps"), "{e}");
    let d = tempfile::tempdir().unwrap();
    let e = format!(
        "{:#}",
        write_export(
            &d.path().join("nope"),
            Format::Npy,
            None,
            &d.path().join("x.npy")
        )
        .unwrap_err()
    );
    assert!(e.contains("nope"), "{e}");
    assert_eq!(
        std::fs::read_dir(d.path()).unwrap().count(),
        0,
        "nothing written"
    );
}
