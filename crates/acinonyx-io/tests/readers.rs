//! Readers on small files written by the tests: well-formed inputs and each malformed case.

use std::fs;
use std::path::{Path, PathBuf};

use acinonyx_io::*;
use tempfile::TempDir;

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    if let Some(parent) = p.parent() {
        fs::create_dir_all(parent).unwrap();
    }
    fs::write(&p, text).unwrap();
    p
}

/// Asserts the error message contains every fragment.
fn assert_err_mentions<T: std::fmt::Debug>(r: Result<T>, fragments: &[&str]) -> IoError {
    let e = r.expect_err("expected an error");
    let msg = e.to_string();
    for f in fragments {
        assert!(msg.contains(f), "error `{msg}` does not mention `{f}`");
    }
    e
}

const DLC_HEAD: &str = "scorer,S,S,S,S,S,S\n\
bodyparts,nose,nose,nose,lure,lure,lure\n\
coords,x,y,likelihood,x,y,likelihood\n";

#[test]
fn dlc_csv_well_formed() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "cam1.csv",
        &format!("{DLC_HEAD}11,1.5,2.5,0.9,,,\n10,3,4,0.25,NaN,nan,NaN\n12,5,6,,7,8,1.0\n"),
    );
    let det = read_dlc_csv(&p).unwrap();
    assert_eq!(det.source, p);
    assert_eq!(det.bodyparts, ["nose", "lure"]);
    assert_eq!(det.frames, [10, 11, 12], "rows are sorted by frame");
    let nose11 = det.get(11, "nose").unwrap();
    assert_eq!(
        (nose11.x, nose11.y, nose11.likelihood),
        (1.5, 2.5, Some(0.9))
    );
    assert_eq!(det.get(11, "lure"), None);
    assert_eq!(det.get(10, "lure"), None);
    assert_eq!(det.get(12, "nose").unwrap().likelihood, None);
    assert_eq!(det.get(12, "lure").unwrap().x, 7.0);
    // Dispatch by content gives the same.
    assert_eq!(read_detections(&p).unwrap(), det);
}

#[test]
fn dlc_csv_columns_by_name_not_position() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "c.csv",
        "scorer,S,S,S,S\nbodyparts,tail1,nose,nose,tail1\ncoords,y,x,y,x\n0,1,2,3,4\n",
    );
    let det = read_dlc_csv(&p).unwrap();
    assert_eq!(det.bodyparts, ["tail1", "nose"]);
    let t = det.get(0, "tail1").unwrap();
    assert_eq!((t.x, t.y, t.likelihood), (4.0, 1.0, None));
    let n = det.get(0, "nose").unwrap();
    assert_eq!((n.x, n.y), (2.0, 3.0));
}

#[test]
fn dlc_csv_multi_animal() {
    let d = TempDir::new().unwrap();
    let one = write(
        d.path(),
        "one.csv",
        "scorer,S,S,S,S,S,S\nindividuals,cheetah,cheetah,cheetah,single,single,single\n\
         bodyparts,nose,nose,nose,lure,lure,lure\ncoords,x,y,likelihood,x,y,likelihood\n5,1,2,0.5,3,4,0.6\n",
    );
    let det = read_dlc_csv(&one).unwrap();
    assert_eq!(det.bodyparts, ["nose", "lure"]);
    assert_eq!(det.get(5, "lure").unwrap().x, 3.0);

    let two = write(
        d.path(),
        "two.csv",
        "scorer,S,S,S,S,S,S\nindividuals,a1,a1,a1,a2,a2,a2\n\
         bodyparts,nose,nose,nose,nose,nose,nose\ncoords,x,y,likelihood,x,y,likelihood\n5,1,2,0.5,3,4,0.6\n",
    );
    assert_err_mentions(read_dlc_csv(&two), &["two.csv", "line 2", "a1, a2"]);
}

#[test]
fn dlc_csv_truncated() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "cam2.csv",
        &format!("{DLC_HEAD}0,1,2,0.5,3,4,0.5\n1,1,2,0.5,3"),
    );
    let e = assert_err_mentions(read_dlc_csv(&p), &["cam2.csv", "line 5", "truncated"]);
    assert!(matches!(e, IoError::Csv { line: 5, .. }), "{e:?}");

    let header_only = write(d.path(), "h.csv", DLC_HEAD);
    assert_err_mentions(
        read_dlc_csv(&header_only),
        &["h.csv", "line 4", "no data rows"],
    );

    let cut_header = write(
        d.path(),
        "c.csv",
        "scorer,S,S,S\nbodyparts,nose,nose,nose\n",
    );
    assert_err_mentions(read_dlc_csv(&cut_header), &["c.csv", "line 3", "coords"]);

    let empty = write(d.path(), "e.csv", "");
    assert_err_mentions(read_dlc_csv(&empty), &["e.csv", "scorer"]);
}

#[test]
fn dlc_csv_wrong_header() {
    let d = TempDir::new().unwrap();
    let p = write(d.path(), "w.csv", "frame,marker,x,y\n0,nose,1,2\n");
    assert_err_mentions(
        read_dlc_csv(&p),
        &["w.csv", "line 1", "column 1", "expected `scorer`"],
    );

    let p = write(
        d.path(),
        "w2.csv",
        "scorer,S,S,S\nbodyparts,nose,nose,nose\ncoords,x,y,score\n0,1,2,3\n",
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["w2.csv", "line 3", "column 4", "`score`"],
    );

    let p = write(
        d.path(),
        "w3.csv",
        "scorer,S,S\nbodyparts,nose,nose\ncoords,x,likelihood\n0,1,0.5\n",
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["w3.csv", "line 3", "nose", "lacks an x or a y"],
    );

    let p = write(
        d.path(),
        "w4.csv",
        "scorer,S,S,S\nbodyparts,nose,nose\ncoords,x,y,likelihood\n0,1,2,3\n",
    );
    assert_err_mentions(read_dlc_csv(&p), &["w4.csv", "line 2", "fields"]);

    let p = write(
        d.path(),
        "w5.csv",
        "scorer,S,S,S\nbodyparts,nose,nose,nose\ncoords,x,x,y\n0,1,2,3\n",
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["w5.csv", "line 3", "column 3", "duplicate"],
    );
}

#[test]
fn dlc_csv_bad_cells() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "n.csv",
        &format!("{DLC_HEAD}0,1,2,0.5,3,4,0.5\n1,1,2,0.5,3,abc,0.5\n"),
    );
    let e = assert_err_mentions(
        read_dlc_csv(&p),
        &[
            "n.csv",
            "line 5",
            "column 6",
            "lure/y",
            "non-numeric",
            "abc",
        ],
    );
    assert!(matches!(e, IoError::Csv { line: 5, .. }));

    let p = write(
        d.path(),
        "i.csv",
        &format!("{DLC_HEAD}0,1,inf,0.5,3,4,0.5\n"),
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["i.csv", "line 4", "column 3", "nose/y", "non-finite"],
    );

    let p = write(
        d.path(),
        "f.csv",
        &format!("{DLC_HEAD}img01.png,1,2,0.5,3,4,0.5\n"),
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["f.csv", "line 4", "column 1", "integer video frame"],
    );

    let p = write(
        d.path(),
        "dup.csv",
        &format!("{DLC_HEAD}7,1,2,0.5,3,4,0.5\n8,1,2,0.5,3,4,0.5\n7,1,2,0.5,3,4,0.5\n"),
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["dup.csv", "line 6", "frame 7 appears twice", "line 4"],
    );

    let p = write(d.path(), "l.csv", &format!("{DLC_HEAD}0,1,2,1.5,3,4,0.5\n"));
    assert_err_mentions(
        read_dlc_csv(&p),
        &["l.csv", "line 4", "column 4", "outside [0, 1]"],
    );

    let p = write(
        d.path(),
        "half.csv",
        &format!("{DLC_HEAD}0,1,,0.5,3,4,0.5\n"),
    );
    assert_err_mentions(
        read_dlc_csv(&p),
        &["half.csv", "line 4", "column 3", "only one of x, y"],
    );

    let p = d.path().join("bin.csv");
    fs::write(&p, b"scorer,S,S\nbodyparts,n\xff,n\ncoords,x,y\n0,1,2\n").unwrap();
    assert_err_mentions(read_dlc_csv(&p), &["bin.csv", "line 2", "UTF-8"]);
}

#[test]
fn points_csv_well_formed() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "cam1.csv",
        "frame,marker,x,y\n5,nose,1.25,2\n5,tail1,,\n4,tail1,3,4\n6,nose,NaN,NaN\n",
    );
    let det = read_points_csv(&p).unwrap();
    assert_eq!(det.bodyparts, ["nose", "tail1"]);
    assert_eq!(det.frames, [4, 5, 6]);
    assert_eq!(
        det.get(5, "nose").unwrap(),
        Point2 {
            x: 1.25,
            y: 2.0,
            likelihood: None
        }
    );
    assert_eq!(det.get(5, "tail1"), None);
    assert_eq!(det.get(4, "nose"), None, "no row for (4, nose)");
    assert_eq!(det.get(6, "nose"), None);
    assert_eq!(det.n_present(), 2);
    assert_eq!(read_detections(&p).unwrap(), det);

    let p = write(
        d.path(),
        "l.csv",
        "x,y,likelihood,marker,frame,note\n1,2,0.75,nose,3,hello\n",
    );
    let det = read_points_csv(&p).unwrap();
    assert_eq!(
        det.get(3, "nose").unwrap(),
        Point2 {
            x: 1.0,
            y: 2.0,
            likelihood: Some(0.75)
        }
    );
}

#[test]
fn points_csv_malformed() {
    let d = TempDir::new().unwrap();
    let p = write(d.path(), "h.csv", "frame,bodypart,x,y\n1,nose,1,2\n");
    assert_err_mentions(
        read_points_csv(&p),
        &["h.csv", "line 1", "wrong header", "frame, marker, x, y"],
    );

    let p = write(d.path(), "t.csv", "frame,marker,x,y\n1,nose,1,2\n2,nose,1");
    assert_err_mentions(read_points_csv(&p), &["t.csv", "line 3", "truncated"]);

    let p = write(d.path(), "o.csv", "frame,marker,x,y\n");
    assert_err_mentions(read_points_csv(&p), &["o.csv", "line 2", "no data rows"]);

    let p = write(
        d.path(),
        "n.csv",
        "frame,marker,x,y\n1,nose,1,2\n2,nose,1,two\n",
    );
    assert_err_mentions(
        read_points_csv(&p),
        &["n.csv", "line 3", "column 4", "nose/y", "`two`"],
    );

    let p = write(d.path(), "f.csv", "frame,marker,x,y\n1.5,nose,1,2\n");
    assert_err_mentions(
        read_points_csv(&p),
        &["f.csv", "line 2", "column 1", "integer"],
    );

    let p = write(
        d.path(),
        "d.csv",
        "frame,marker,x,y\n1,nose,1,2\n1,tail1,1,2\n1,nose,3,4\n",
    );
    assert_err_mentions(
        read_points_csv(&p),
        &["d.csv", "line 4", "appears twice", "line 2"],
    );

    let p = write(d.path(), "e.csv", "frame,marker,x,y\n1,,1,2\n");
    assert_err_mentions(
        read_points_csv(&p),
        &["e.csv", "line 2", "column 2", "empty marker"],
    );
}

#[test]
fn read_detections_rejects_unknown_files() {
    let d = TempDir::new().unwrap();
    let p = write(d.path(), "x.txt", "hello world\n");
    assert_err_mentions(read_detections(&p), &["x.txt", "unknown detections format"]);
    let p = write(d.path(), "fake.h5", "scorer,not,hdf5\n");
    assert_err_mentions(read_detections(&p), &["fake.h5", "HDF5"]);
    let p = d.path().join("absent.csv");
    assert_err_mentions(read_detections(&p), &["absent.csv"]);
}

// ---------------------------------------------------------------- scenes

/// A scene JSON with `n` cameras: camera i is rotated by i·30° about z and placed at x = i.
fn scene_json(n: usize) -> String {
    let cams: Vec<String> = (0..n)
        .map(|i| {
            let a = (i as f64 * 30.0).to_radians();
            let (s, c) = a.sin_cos();
            format!(
                r#"{{"k": [[1000.0, 0.0, 960.0], [0.0, 1001.0, 540.0], [0.0, 0.0, 1.0]],
                    "d": [[0.01], [0.02], [-0.03], [0.004]],
                    "r": [[{c}, {ms}, 0.0], [{s}, {c}, 0.0], [0.0, 0.0, 1.0]],
                    "t": [[{i}.0], [0.5], [2.0]]}}"#,
                ms = -s
            )
        })
        .collect();
    format!(
        r#"{{"timestamp": "now", "camera_resolution": [1920, 1080], "cameras": [{}]}}"#,
        cams.join(", ")
    )
}

#[test]
fn scene_well_formed() {
    let d = TempDir::new().unwrap();
    let p = write(d.path(), "3_cam_scene_sba.json", &scene_json(3));
    let s = read_scene(&p).unwrap();
    assert_eq!(s.path, p);
    assert_eq!(s.resolution, [1920, 1080]);
    assert_eq!(s.cameras.len(), 3);
    assert_eq!(s.cameras[2].t, [2.0, 0.5, 2.0]);
    assert_eq!(s.cameras[0].d, [0.01, 0.02, -0.03, 0.004]);
    assert_eq!(s.cameras[1].k[1][1], 1001.0);
    assert!((s.cameras[1].r[1][0] - 0.5).abs() < 1e-12);

    // Flat d and t are accepted, created_timestamp ignored.
    let flat = r#"{"created_timestamp": "x", "camera_resolution": [640, 480], "cameras": [
        {"k": [[500, 0, 320], [0, 500, 240], [0, 0, 1]], "d": [0.1, 0, 0, 0, 0.01],
         "r": [[1, 0, 0], [0, 0, -1], [0, 1, 0]], "t": [1, 2, 3]}]}"#;
    let s = read_scene(write(d.path(), "flat.json", flat)).unwrap();
    assert_eq!(s.cameras[0].d.len(), 5);
    assert_eq!(s.cameras[0].t, [1.0, 2.0, 3.0]);
}

#[test]
fn scene_malformed_names_the_field() {
    use serde_json::{json, Value};
    let d = TempDir::new().unwrap();
    let good: Value = serde_json::from_str(&scene_json(3)).unwrap();
    let edit = |f: &dyn Fn(&mut Value)| {
        let mut v = good.clone();
        f(&mut v);
        v.to_string()
    };
    let cases: Vec<(&str, String, Vec<&str>)> = vec![
        (
            "rot.json",
            edit(&|v| v["cameras"][1]["r"][2][2] = json!(1.001)),
            vec!["cameras[1].r", "orthonormal"],
        ),
        (
            "refl.json",
            edit(&|v| v["cameras"][0]["r"][2][2] = json!(-1.0)),
            vec!["cameras[0].r", "det"],
        ),
        (
            "nan.json",
            scene_json(3).replacen("0.004", "NaN", 1),
            vec!["<document>", "line", "NaN"],
        ),
        (
            "shape_t.json",
            edit(&|v| v["cameras"][0]["t"] = json!([[0.0], [0.5]])),
            vec!["cameras[0].t", "3 elements"],
        ),
        (
            "shape_k.json",
            edit(&|v| v["cameras"][2]["k"][1] = json!([0.0, 1.0])),
            vec!["cameras[2].k[1]", "3 columns"],
        ),
        (
            "k_row.json",
            edit(&|v| v["cameras"][0]["k"][2][0] = json!(0.5)),
            vec!["cameras[0].k", "intrinsic"],
        ),
        (
            "d_len.json",
            edit(&|v| v["cameras"][0]["d"] = json!([[0.1], [0.2]])),
            vec!["cameras[0].d", "found 2"],
        ),
        (
            "d_nest.json",
            edit(&|v| v["cameras"][0]["d"][0] = json!([0.1, 0.5])),
            vec!["cameras[0].d[0]"],
        ),
        (
            "str.json",
            edit(&|v| v["cameras"][0]["k"][1][1] = json!("1001")),
            vec!["cameras[0].k[1][1]", "expected a number"],
        ),
        (
            "res.json",
            edit(&|v| v["camera_resolution"][1] = json!(-5)),
            vec!["camera_resolution[1]", "positive integer"],
        ),
        (
            "nocams.json",
            edit(&|v| v["cameras"] = json!([])),
            vec!["cameras", "no cameras"],
        ),
        (
            "missing.json",
            edit(&|v| {
                v["cameras"][1].as_object_mut().unwrap().remove("t");
            }),
            vec!["cameras[1].t", "missing"],
        ),
        (
            "fx.json",
            edit(&|v| v["cameras"][0]["k"][0][0] = json!(-1000.0)),
            vec!["cameras[0].k", "positive"],
        ),
        ("json.json", "[1, 2".into(), vec!["<document>", "line 1"]),
    ];
    for (name, text, frags) in cases {
        let p = write(d.path(), name, &text);
        let mut all = vec![name];
        all.extend(frags);
        let e = assert_err_mentions(read_scene(&p), &all);
        assert!(matches!(e, IoError::Field { .. }), "{name}: {e:?}");
    }
}

#[test]
fn find_scene_walks_up_and_nearest_wins() {
    let d = TempDir::new().unwrap();
    let root = d.path();
    let trial = root.join("2019_03_09/lily/run");
    fs::create_dir_all(&trial).unwrap();
    let e = assert_err_mentions(
        find_scene(&trial, Some(6)),
        &[
            "no scene file",
            "lily/run/extrinsic_calib",
            "2019_03_09/extrinsic_calib",
        ],
    );
    assert!(matches!(e, IoError::Trial { .. }));

    write(
        root,
        "2019_03_09/extrinsic_calib/6_cam_scene_sba.json",
        "{}",
    );
    write(root, "2019_03_09/extrinsic_calib/6_cam_scene.json", "{}");
    write(
        root,
        "2019_03_09/extrinsic_calib/4_cam_scene_sba.json",
        "{}",
    );
    let found = find_scene(&trial, Some(6)).unwrap();
    assert!(
        found.ends_with("2019_03_09/extrinsic_calib/6_cam_scene_sba.json"),
        "{found:?}"
    );
    assert!(find_scene(&trial, Some(4))
        .unwrap()
        .ends_with("4_cam_scene_sba.json"));

    // Nearer folder wins even with a less preferred name.
    write(
        root,
        "2019_03_09/lily/extrinsic_calib/6_cam_scene_old.json",
        "{}",
    );
    assert!(find_scene(&trial, Some(6))
        .unwrap()
        .ends_with("lily/extrinsic_calib/6_cam_scene_old.json"));
    // Unknown n: any [1-9]_cam_scene*.json in the nearest folder.
    assert!(find_scene(&trial, None)
        .unwrap()
        .ends_with("lily/extrinsic_calib/6_cam_scene_old.json"));
    assert!(find_scene(&trial, Some(3))
        .unwrap()
        .ends_with("lily/extrinsic_calib/6_cam_scene_old.json"));
}

// ---------------------------------------------------------------- trials

fn points_csv(frames: std::ops::RangeInclusive<i64>, shift: f64) -> String {
    let mut s = String::from("frame,marker,x,y\n");
    for f in frames {
        for (m, name) in ["nose", "tail1"].iter().enumerate() {
            s += &format!(
                "{f},{name},{},{}\n",
                f as f64 + shift,
                m as f64 * 10.0 + shift
            );
        }
    }
    s
}

/// `root/2020_01_01/extrinsic_calib/3_cam_scene_sba.json` and trial `root/2020_01_01/cat/run` with 3 cameras.
fn trial_dir(root: &Path, metadata: Option<&str>) -> PathBuf {
    write(
        root,
        "2020_01_01/extrinsic_calib/3_cam_scene_sba.json",
        &scene_json(3),
    );
    let t = root.join("2020_01_01/cat/run");
    for c in 1..=3 {
        write(
            &t,
            &format!("points2d/cam{c}.csv"),
            &points_csv(10..=20, c as f64),
        );
    }
    if let Some(m) = metadata {
        write(&t, "metadata.json", m);
    }
    t
}

#[test]
fn load_trial_well_formed() {
    let d = TempDir::new().unwrap();
    let t = trial_dir(
        d.path(),
        Some(
            r#"{"fps": 120.0, "start_frame": 12, "n_frames": 5, "animal": "lily", "cameras": ["cam1", "cam2", "cam3"],
               "monocular_camera": "cam3", "image_size": [1920, 1080], "cam_sync": [{"cam": 1, "offset": 0}]}"#,
        ),
    );
    assert_eq!(
        load_trial(&t, &TrialOptions::default()).unwrap().cameras,
        ["cam1", "cam2", "cam3"]
    );
    let pick = TrialOptions {
        cameras: Some(vec!["cam3".into(), "cam1".into()]),
        ..Default::default()
    };
    let trial = load_trial(&t, &pick).unwrap();
    assert_eq!(trial.cameras, ["cam1", "cam3"]);
    assert_eq!(trial.scene_index, [0, 2]);
    assert_eq!(trial.scene.cameras.len(), 3);
    assert_eq!(trial.scene_camera(1).t, [2.0, 0.5, 2.0]);
    assert_eq!(trial.detections[1].get(10, "nose").unwrap().x, 13.0);
    assert!(trial
        .scene
        .path
        .ends_with("2020_01_01/extrinsic_calib/3_cam_scene_sba.json"));
    assert_eq!(trial.metadata.fps, Some(120.0));
    assert_eq!(trial.metadata.animal.as_deref(), Some("lily"));
    assert_eq!(trial.metadata.frame_range(), Some((12, 16)));
    assert!(trial.metadata.extra.contains_key("cam_sync"));
    assert_eq!(frame_range(&trial), (10, 20));

    let cut = trial.cut(12, 16).unwrap();
    assert_eq!(cut.frame_range(), (12, 16));
    assert_eq!(cut.detections[0].frames, [12, 13, 14, 15, 16]);
    assert_err_mentions(
        cut_trial(&trial, 30, 40),
        &["run", "no detections in frames [30, 40]", "10..=20"],
    );
    assert_err_mentions(trial.cut(5, 4), &["empty frame range"]);

    // Without metadata every camera is used; options select a subset.
    fs::remove_file(t.join("metadata.json")).unwrap();
    let all = load_trial(&t, &TrialOptions::default()).unwrap();
    assert_eq!(all.cameras, ["cam1", "cam2", "cam3"]);
    assert_eq!(all.metadata, TrialMetadata::default());
    let opts = TrialOptions {
        cameras: Some(vec!["cam2".into()]),
        ..Default::default()
    };
    assert_eq!(load_trial(&t, &opts).unwrap().scene_index, [1]);
}

#[test]
fn load_trial_missing_camera() {
    let d = TempDir::new().unwrap();
    let t = trial_dir(d.path(), Some(r#"{"cameras": ["cam1", "cam2", "cam4"]}"#));
    // cam3.csv belongs to no listed camera.
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["cam3.csv", "metadata.json", "[cam1, cam2, cam4]"],
    );
    fs::remove_file(t.join("points2d/cam3.csv")).unwrap();
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &[
            "cat/run",
            "camera file missing for cam4",
            "metadata.json",
            "found: cam1, cam2",
        ],
    );
    write(&t, "points2d/cam3.csv", &points_csv(10..=20, 3.0));
    // A gap in the numbering without a camera list.
    fs::remove_file(t.join("metadata.json")).unwrap();
    fs::remove_file(t.join("points2d/cam2.csv")).unwrap();
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["camera file missing for cam2", "found: cam1, cam3"],
    );
    // No 2D folder at all.
    let empty = d.path().join("empty");
    fs::create_dir_all(&empty).unwrap();
    assert_err_mentions(
        load_trial(&empty, &TrialOptions::default()),
        &["empty", "dlc/", "points2d/"],
    );
}

#[test]
fn load_trial_scene_too_small() {
    let d = TempDir::new().unwrap();
    let t = trial_dir(d.path(), None);
    write(&t, "points2d/cam4.csv", &points_csv(10..=20, 0.0));
    // find_scene(n = 4) falls back to the 3-camera scene, which lacks cam4.
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["3_cam_scene_sba.json", "has 3 cameras", "cam4", "cam4.csv"],
    );
}

#[test]
fn load_trial_disjoint_frames() {
    let d = TempDir::new().unwrap();
    let t = trial_dir(d.path(), None);
    write(&t, "points2d/cam2.csv", &points_csv(50..=60, 0.0));
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &[
            "frames of cam2",
            "cam2.csv",
            "50..=60",
            "overlap no other camera",
            "cam1 10..=20",
        ],
    );
}

#[test]
fn load_trial_bad_metadata() {
    let d = TempDir::new().unwrap();
    let cases = [
        (
            r#"{"fps": NaN}"#,
            vec!["metadata.json", "<document>", "NaN"],
        ),
        (
            r#"{"fps": -120}"#,
            vec!["metadata.json", "`fps`", "positive"],
        ),
        (r#"{"fps": "fast"}"#, vec!["`fps`", "expected a number"]),
        (r#"{"start_frame": 1.5}"#, vec!["`start_frame`", "integer"]),
        (
            r#"{"start_frame": 1, "end_frame": 5, "n_frames": 4}"#,
            vec!["`n_frames`", "disagrees"],
        ),
        (
            r#"{"cameras": ["cam1", 2]}"#,
            vec!["`cameras[1]`", "string"],
        ),
        (
            r#"{"cameras": ["cam1", "cam1"]}"#,
            vec!["`cameras`", "twice"],
        ),
        (
            r#"{"cameras": ["cam1"], "monocular_camera": "cam2"}"#,
            vec!["`monocular_camera`"],
        ),
        (r#"{"image_size": [1920]}"#, vec!["`image_size`"]),
        (
            r#"{"image_size": [640, 480]}"#,
            vec!["image_size [640, 480]", "[1920, 1080]"],
        ),
        (
            r#"{"start_frame": 100, "n_frames": 5}"#,
            vec!["frames 100..=104", "outside", "10..=20"],
        ),
        (r#"[1]"#, vec!["<document>", "object"]),
    ];
    for (i, (text, frags)) in cases.into_iter().enumerate() {
        let t = trial_dir(&d.path().join(i.to_string()), Some(text));
        assert_err_mentions(load_trial(&t, &TrialOptions::default()), &frags);
    }
}

#[test]
fn load_trial_dlc_folder_preference() {
    let d = TempDir::new().unwrap();
    write(
        d.path(),
        "extrinsic_calib/2_cam_scene_sba.json",
        &scene_json(2),
    );
    let t = d.path().join("run");
    for c in 1..=2 {
        let body = format!("scorer,S,S,S\nbodyparts,nose,nose,nose\ncoords,x,y,likelihood\n3,{c},2,0.5\n4,{c},2,0.5\n");
        write(&t, &format!("dlc/cam{c}DLC_resnet50_x.csv"), &body);
    }
    // A (broken) .h5 of the same stem for cam2: preferred by default, so its error surfaces …
    write(&t, "dlc/cam2DLC_resnet50_x.h5", "not an hdf5 file");
    write(&t, "dlc/cam2DLC_resnet50_x_meta.pickle", "ignored");
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["cam2DLC_resnet50_x.h5", "HDF5"],
    );
    // … and skipped when CSV is preferred.
    let opts = TrialOptions {
        prefer: DlcPreference::Csv,
        ..Default::default()
    };
    let trial = load_trial(&t, &opts).unwrap();
    assert_eq!(trial.cameras, ["cam1", "cam2"]);
    assert_eq!(trial.detections[1].get(4, "nose").unwrap().x, 2.0);
    // Two different files claiming cam1.
    write(&t, "dlc/cam1DLC_resnet50_x_filtered.csv", "x");
    assert_err_mentions(load_trial(&t, &opts), &["two files for cam1"]);
}

#[test]
fn load_trial_sorted_order_rule() {
    let d = TempDir::new().unwrap();
    write(
        d.path(),
        "extrinsic_calib/2_cam_scene_sba.json",
        &scene_json(2),
    );
    let t = d.path().join("run");
    write(
        &t,
        "dlc/videoB.csv",
        "scorer,S,S\nbodyparts,nose,nose\ncoords,x,y\n3,2,2\n",
    );
    write(
        &t,
        "dlc/videoA.csv",
        "scorer,S,S\nbodyparts,nose,nose\ncoords,x,y\n3,1,1\n",
    );
    let trial = load_trial(&t, &TrialOptions::default()).unwrap();
    assert_eq!(trial.cameras, ["cam1", "cam2"]);
    assert!(trial.detections[0].source.ends_with("videoA.csv"));
    assert_eq!(trial.detections[1].get(3, "nose").unwrap().x, 2.0);
}
