//! A catalogue of bad and unusual inputs for the readers: each case is a clear error naming the file and the
//! physical line or field (or, for a legal oddity, a correct read), never a panic, a dense allocation set by a
//! number inside the file, or a false success.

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

#[track_caller]
fn assert_err_mentions<T: std::fmt::Debug>(r: Result<T>, fragments: &[&str]) -> String {
    let msg = r.expect_err("expected an error").to_string();
    for f in fragments {
        assert!(msg.contains(f), "error `{msg}` does not mention `{f}`");
    }
    assert!(
        !msg.contains("{ ") && !msg.contains("Some("),
        "debug structure in `{msg}`"
    );
    msg
}

/// A points CSV: header, then `rows` (frame, marker, x, y) rows of frames 0.., one marker `nose`.
fn points_rows(n: usize) -> Vec<String> {
    let mut v = vec!["frame,marker,x,y".to_string()];
    v.extend((0..n).map(|f| format!("{f},nose,{}.5,{}.25", 100 + f, 200 + f)));
    v
}

const DLC_HEAD: [&str; 3] = [
    "scorer,S,S,S",
    "bodyparts,nose,nose,nose",
    "coords,x,y,likelihood",
];

fn dlc_rows(n: usize) -> Vec<String> {
    let mut v: Vec<String> = DLC_HEAD.iter().map(|s| s.to_string()).collect();
    v.extend((0..n).map(|f| format!("{f},{}.5,{}.5,0.9", 100 + f, 200 + f)));
    v
}

// ------------------------------------------------------------ physical line numbers (CRLF, blank, mixed)

#[test]
fn crlf_points_csv_bad_cell_is_on_its_physical_line() {
    let d = TempDir::new().unwrap();
    let mut rows = points_rows(120);
    rows[99] = "98,nose,abc,1".into(); // physical line 100
    let p = write(d.path(), "cam1.csv", &(rows.join("\r\n") + "\r\n"));
    assert_err_mentions(read_points_csv(&p), &["cam1.csv", "line 100", "abc"]);
}

#[test]
fn crlf_dlc_csv_duplicate_frame_names_both_physical_lines() {
    let d = TempDir::new().unwrap();
    let mut rows = dlc_rows(60);
    rows[50] = rows[49].clone(); // lines 50 and 51 hold the same frame
    let p = write(d.path(), "cam1.csv", &(rows.join("\r\n") + "\r\n"));
    assert_err_mentions(
        read_dlc_csv(&p),
        &["cam1.csv", "line 51", "also on line 50"],
    );
}

#[test]
fn crlf_points_csv_duplicate_names_both_physical_lines() {
    let d = TempDir::new().unwrap();
    let mut rows = points_rows(60);
    rows[50] = rows[49].clone();
    let p = write(d.path(), "cam1.csv", &(rows.join("\r\n") + "\r\n"));
    assert_err_mentions(read_points_csv(&p), &["line 51", "also on line 50"]);
}

#[test]
fn blank_and_mixed_line_endings_keep_physical_lines() {
    let d = TempDir::new().unwrap();
    // header LF, two rows CRLF, a blank line, a lone-CR row, then the bad row on physical line 7.
    let text =
        "frame,marker,x,y\n0,nose,1,2\r\n1,nose,1,2\r\n\n2,nose,1,2\r3,nose,1,2\n4,nose,1,zz\n";
    let p = write(d.path(), "cam1.csv", text);
    assert_err_mentions(read_points_csv(&p), &["line 7", "zz"]);
    let text = "scorer,S,S,S\r\nbodyparts,nose,nose,nose\r\ncoords,x,y,likelihood\r\n\r\n0,1,2,0.5\r\n1,1,2\r\n";
    let p = write(d.path(), "dlc.csv", text);
    assert_err_mentions(read_dlc_csv(&p), &["line 6", "fields"]);
}

#[test]
fn crlf_header_errors_are_on_physical_lines() {
    let d = TempDir::new().unwrap();
    let text = "scorer,S,S\r\nbodyparts,nose,nose\r\ncoords,x,q\r\n0,1,2\r\n";
    let p = write(d.path(), "dlc.csv", text);
    assert_err_mentions(read_dlc_csv(&p), &["line 3", "unknown coordinate"]);
}

// ------------------------------------------------------------ frame numbers

#[test]
fn negative_frame_numbers_are_errors_naming_file_and_line() {
    let d = TempDir::new().unwrap();
    let mut rows = points_rows(10);
    rows[4] = "-1,nose,1,2".into();
    let p = write(d.path(), "cam1.csv", &rows.join("\n"));
    assert_err_mentions(
        read_points_csv(&p),
        &["cam1.csv", "line 5", "-1", "negative"],
    );
    let mut rows = dlc_rows(10);
    rows[6] = "-7,1,2,0.5".into();
    let p = write(d.path(), "dlc.csv", &rows.join("\n"));
    assert_err_mentions(read_dlc_csv(&p), &["dlc.csv", "line 7", "-7", "negative"]);
}

#[test]
fn huge_frame_numbers_are_stored_sparsely() {
    let d = TempDir::new().unwrap();
    for stray in [i64::MAX, 2_000_000_000, 100_000] {
        let mut rows = points_rows(5);
        rows.push(format!("{stray},nose,1,2"));
        let p = write(d.path(), "cam1.csv", &rows.join("\n"));
        let det = read_points_csv(&p).unwrap();
        assert_eq!(det.frames, [0, 1, 2, 3, 4, stray]);
        assert_eq!(det.points.len(), 6);
    }
}

#[test]
fn metadata_frame_arithmetic_does_not_wrap() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "metadata.json",
        &format!(r#"{{"start_frame": {}, "n_frames": 5}}"#, i64::MAX),
    );
    assert_err_mentions(read_metadata(&p), &["metadata.json", "n_frames"]);
    let p = write(
        d.path(),
        "metadata.json",
        &format!(
            r#"{{"start_frame": 0, "end_frame": {}, "n_frames": 5}}"#,
            i64::MAX
        ),
    );
    assert_err_mentions(read_metadata(&p), &["metadata.json", "n_frames"]);
    let p = write(d.path(), "metadata.json", r#"{"start_frame": -3}"#);
    assert_err_mentions(read_metadata(&p), &["start_frame", "negative"]);
}

// ------------------------------------------------------------ JSON files: BOM, folders, physical sense

fn scene_json(n: usize, edit: &dyn Fn(usize) -> Option<(&'static str, String)>) -> String {
    let cams: Vec<String> = (0..n)
        .map(|i| {
            let mut k = "[[1000.0, 0.0, 960.0], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]".to_string();
            let mut t = format!("[{i}.0, 0.5, 10.0]");
            let mut dd = "[0.01, 0.02, -0.03, 0.004]".to_string();
            match edit(i) {
                Some(("k", v)) => k = v,
                Some(("t", v)) => t = v,
                Some(("d", v)) => dd = v,
                _ => {}
            }
            format!(
                r#"{{"k": {k}, "d": {dd}, "r": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], "t": {t}}}"#
            )
        })
        .collect();
    format!(
        r#"{{"camera_resolution": [1920, 1080], "cameras": [{}]}}"#,
        cams.join(", ")
    )
}

#[test]
fn json_with_a_bom_is_accepted_like_csv() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "scene.json",
        &format!("\u{feff}{}", scene_json(2, &|_| None)),
    );
    assert_eq!(read_scene(&p).unwrap().cameras.len(), 2);
    let p = write(d.path(), "metadata.json", "\u{feff}{\"fps\": 120}");
    assert_eq!(read_metadata(&p).unwrap().fps, Some(120.0));
}

#[test]
fn json_syntax_errors_are_on_physical_lines() {
    let d = TempDir::new().unwrap();
    let p = write(
        d.path(),
        "metadata.json",
        "{\r\"fps\": 120,\r\"trial\": x}\r",
    );
    assert_err_mentions(read_metadata(&p), &["metadata.json", "line 3"]);
}

#[test]
fn scene_values_outside_physical_sense_are_rejected() {
    let d = TempDir::new().unwrap();
    let cases: Vec<(&str, (&'static str, String), &str)> = vec![
        (
            "focal",
            (
                "k",
                "[[1e308, 0.0, 960.0], [0.0, 1e308, 540.0], [0.0, 0.0, 1.0]]".into(),
            ),
            "cameras[1].k",
        ),
        (
            "principal",
            (
                "k",
                "[[1000.0, 0.0, 1e155], [0.0, 1000.0, 540.0], [0.0, 0.0, 1.0]]".into(),
            ),
            "cameras[1].k",
        ),
        (
            "translation",
            ("t", "[1e155, 0.0, 1.0]".into()),
            "cameras[1].t",
        ),
        (
            "distortion",
            ("d", "[1e308, 0.0, 0.0, 0.0]".into()),
            "cameras[1].d",
        ),
    ];
    for (name, edit, field) in cases {
        let text = scene_json(3, &|i| (i == 1).then(|| edit.clone()));
        let p = write(d.path(), &format!("{name}.json"), &text);
        assert_err_mentions(read_scene(&p), &[&format!("{name}.json"), field]);
    }
    let p = write(
        d.path(),
        "res.json",
        &scene_json(1, &|_| None).replace("[1920, 1080]", "[4000000000, 1080]"),
    );
    assert_err_mentions(read_scene(&p), &["camera_resolution[0]"]);
}

#[test]
fn points_far_outside_any_image_are_rejected() {
    let d = TempDir::new().unwrap();
    let mut rows = points_rows(6);
    rows[3] = "2,nose,1e155,3".into();
    let p = write(d.path(), "cam1.csv", &rows.join("\n"));
    assert_err_mentions(read_points_csv(&p), &["cam1.csv", "line 4", "1e155"]);
    let mut rows = dlc_rows(6);
    rows[5] = "2,1,1e308,0.5".into();
    let p = write(d.path(), "dlc.csv", &rows.join("\n"));
    assert_err_mentions(read_dlc_csv(&p), &["dlc.csv", "line 6", "1e308"]);
}

// ------------------------------------------------------------ trial folders

/// A trial folder: a scene of `n_scene` cameras, metadata `meta` (if any), and `points2d/<name>.csv` files
/// with `frames` of one marker each.
fn trial(
    root: &Path,
    n_scene: usize,
    meta: Option<&str>,
    files: &[&str],
    frames: &[i64],
) -> PathBuf {
    let t = root.join("trial");
    write(
        &t,
        &format!("extrinsic_calib/{n_scene}_cam_scene_sba.json"),
        &scene_json(n_scene, &|_| None),
    );
    if let Some(m) = meta {
        write(&t, "metadata.json", m);
    }
    for name in files {
        let mut rows = vec!["frame,marker,x,y".to_string()];
        rows.extend(frames.iter().map(|f| format!("{f},nose,100,200")));
        write(&t, &format!("points2d/{name}.csv"), &rows.join("\n"));
    }
    t
}

#[test]
fn metadata_json_that_is_a_folder_is_a_clear_error() {
    let d = TempDir::new().unwrap();
    let t = trial(d.path(), 2, None, &["cam1", "cam2"], &[0, 1, 2]);
    fs::create_dir_all(t.join("metadata.json")).unwrap();
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["metadata.json", "not a file"],
    );
}

#[test]
fn cameras_are_named_by_the_metadata_list() {
    let d = TempDir::new().unwrap();
    let meta = r#"{"cameras": ["cam1", "cam2", "cam3", "cam6"]}"#;
    let t = trial(
        d.path(),
        4,
        Some(meta),
        &["cam1", "cam2", "cam3", "cam6"],
        &[0, 1, 2],
    );
    let tr = load_trial(&t, &TrialOptions::default()).unwrap();
    assert_eq!(tr.cameras, ["cam1", "cam2", "cam3", "cam6"]);
    assert_eq!(tr.scene_index, [0, 1, 2, 3]);
    assert!(tr.detections[3].source.ends_with("cam6.csv"));
    let mono = TrialOptions {
        cameras: Some(vec!["cam6".into()]),
        ..Default::default()
    };
    let tr = load_trial(&t, &mono).unwrap();
    assert_eq!(
        (tr.cameras.clone(), tr.scene_index.clone()),
        (vec!["cam6".to_string()], vec![3])
    );
}

#[test]
fn a_camera_in_no_list_is_an_error_naming_file_and_list() {
    let d = TempDir::new().unwrap();
    let meta = r#"{"cameras": ["cam1", "cam2", "cam3", "cam6"]}"#;
    let t = trial(
        d.path(),
        4,
        Some(meta),
        &["cam1", "cam2", "cam3", "cam6", "cam7"],
        &[0, 1],
    );
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["cam7.csv", "cam1, cam2, cam3, cam6"],
    );
    let t = trial(
        &d.path().join("b"),
        4,
        Some(meta),
        &["cam1", "cam2", "cam3", "cam6"],
        &[0, 1],
    );
    let opts = TrialOptions {
        cameras: Some(vec!["cam4".into()]),
        ..Default::default()
    };
    assert_err_mentions(load_trial(&t, &opts), &["cam4", "cam1, cam2, cam3, cam6"]);
}

#[test]
fn a_metadata_list_that_does_not_fit_the_scene_is_an_error() {
    let d = TempDir::new().unwrap();
    let meta = r#"{"cameras": ["cam1", "cam2", "cam6"]}"#;
    let t = trial(d.path(), 4, Some(meta), &["cam1", "cam2", "cam6"], &[0, 1]);
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["metadata.json", "cameras", "3", "4"],
    );
}

#[test]
fn points_far_outside_the_trial_images_are_rejected() {
    let d = TempDir::new().unwrap();
    let t = trial(d.path(), 2, None, &["cam1", "cam2"], &[0, 1, 2]);
    let mut rows = points_rows(3);
    rows[2] = "1,nose,30000,200".into(); // beyond 10 × the 1920-px width
    write(&t, "points2d/cam2.csv", &rows.join("\n"));
    assert_err_mentions(
        load_trial(&t, &TrialOptions::default()),
        &["cam2.csv", "line 3", "30000"],
    );
}

// ------------------------------------------------------------ HDF5 declared sizes

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures")).join(name)
}

/// Every 8-byte field of a fixture that holds its row count (5), set to `rows`: the table's dimensions among
/// them. The reader must refuse before allocating what the number says.
#[test]
fn hdf5_declared_row_counts_are_checked_against_the_file_size() {
    for name in ["single.h5", "fixed.h5"] {
        let bytes = fs::read(fixture(name)).unwrap();
        let five = 5u64.to_le_bytes();
        let offsets: Vec<usize> = (0..bytes.len() - 8)
            .filter(|&i| bytes[i..i + 8] == five)
            .collect();
        assert!(!offsets.is_empty());
        let mut refused = 0;
        for rows in [4_194_404u64, 8_000_000] {
            for &i in &offsets {
                let mut b = bytes.clone();
                b[i..i + 8].copy_from_slice(&rows.to_le_bytes());
                match parse_dlc_h5(Path::new(name), b, None) {
                    Ok(d) => assert!(d.frames.len() <= 5, "{name}@{i}: {} rows", d.frames.len()),
                    Err(e) => {
                        let m = e.to_string();
                        assert!(m.contains(name), "{m}");
                        refused += m.contains("declares") as usize;
                    }
                }
            }
        }
        assert!(
            refused >= 2,
            "{name}: no mutation was refused for its declared size"
        );
    }
}

// ------------------------------------------------------------ reconstruction frames (sparse, gaps, clamping)

#[test]
fn reconstruction_frames_are_clamped_to_the_data() {
    let d = TempDir::new().unwrap();
    let frames: Vec<i64> = (80..180).collect();
    let t = trial(d.path(), 2, None, &["cam1", "cam2"], &frames);
    let tr = load_trial(&t, &TrialOptions::default()).unwrap();
    assert_eq!(tr.reconstruction_frames(None, None).unwrap(), (80, 179));
    assert_eq!(
        tr.reconstruction_frames(Some(-2_000_000_000), Some(2_000_000_000))
            .unwrap(),
        (80, 179)
    );
    assert_eq!(
        tr.reconstruction_frames(Some(0), Some(200_000)).unwrap(),
        (80, 179)
    );
    assert_eq!(
        tr.reconstruction_frames(Some(100), Some(120)).unwrap(),
        (100, 120)
    );
    let m = tr
        .reconstruction_frames(Some(500), Some(600))
        .unwrap_err()
        .to_string();
    assert!(m.contains("80..=179"), "{m}");
}

#[test]
fn a_stray_frame_number_is_an_error_naming_the_gap() {
    let d = TempDir::new().unwrap();
    let frames: Vec<i64> = (80..180).collect();
    let t = trial(d.path(), 2, None, &["cam1", "cam2"], &frames);
    for stray in [2_000_000_000, i64::MAX, 100_000] {
        let mut rows = vec!["frame,marker,x,y".to_string()];
        rows.extend(frames.iter().map(|f| format!("{f},nose,100,200")));
        rows.push(format!("{stray},nose,100,200"));
        write(&t, "points2d/cam2.csv", &rows.join("\n"));
        let tr = load_trial(&t, &TrialOptions::default()).unwrap();
        let m = tr
            .reconstruction_frames(None, None)
            .unwrap_err()
            .to_string();
        for f in ["179", &stray.to_string(), "--start", "--end"] {
            assert!(m.contains(f), "`{m}` lacks {f}");
        }
        // The frames on one side reconstruct.
        assert_eq!(
            tr.reconstruction_frames(None, Some(1000)).unwrap(),
            (80, 179)
        );
        assert_eq!(tr.frames_present(0, i64::MAX).len(), 101);
    }
    // A short gap (an occlusion) is filled.
    let mut rows = vec!["frame,marker,x,y".to_string()];
    rows.extend(
        frames
            .iter()
            .chain(&[250])
            .map(|f| format!("{f},nose,100,200")),
    );
    write(&t, "points2d/cam2.csv", &rows.join("\n"));
    let tr = load_trial(&t, &TrialOptions::default()).unwrap();
    assert_eq!(tr.reconstruction_frames(None, None).unwrap(), (80, 250));
}
