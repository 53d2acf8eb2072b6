//! Readers and the `evaluate` command on synthetic files: known answers through the real skeleton, and
//! malformed inputs as clear errors naming the file and line or field.

use acinonyx_eval::{
    evaluate, read_output_dir, read_paper_json, read_positions_csv, read_trajectory, render_table,
    EvaluateArgs, ReadOptions,
};
use acinonyx_model::{cheetah24, CHEETAH24_COORDS};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

const FPS: f64 = 90.0;

/// A trotting pose sequence in the 28 reduced coordinates: base moving along −x at 6 m/s plus `drift`
/// (m/s, along +x), legs swinging.
fn poses(n: usize, drift: f64) -> Vec<Vec<f64>> {
    (0..n)
        .map(|k| {
            let t = k as f64 / FPS;
            let mut q = vec![0.0; 28];
            q[0] = 5.0 - 6.0 * t + drift * t;
            q[1] = 2.0 + 0.1 * t;
            q[2] = 0.55 + 0.02 * (9.0 * t).sin();
            q[5] = std::f64::consts::PI;
            q[7] = 0.1 * (12.0 * t).sin();
            q[12] = 0.3;
            for (i, j) in (16..28).enumerate() {
                q[j] = 0.4 * (12.0 * t + i as f64).sin();
            }
            q[17] = -0.5 - 0.3 * (12.0 * t).sin().abs(); // fore knees bend one way,
            q[20] = -0.6;
            q[23] = 0.5 + 0.3 * (12.0 * t).cos().abs(); // hind knees the other
            q[25] = 0.6;
            q[26] = -0.4;
            q[27] = -0.5;
            q
        })
        .collect()
}

/// Writes a reconstruct-style output directory; positions get `offset` (m) added.
fn write_dir(dir: &Path, first: i64, qs: &[Vec<f64>], summary: &str, offset: [f64; 3]) {
    write_dir_of("jules", dir, first, qs, summary, offset)
}

fn write_dir_of(
    animal: &str,
    dir: &Path,
    first: i64,
    qs: &[Vec<f64>],
    summary: &str,
    offset: [f64; 3],
) {
    let sk = cheetah24(animal);
    std::fs::create_dir_all(dir).unwrap();
    let mut pos = String::from("frame,marker,x,y,z\n");
    let mut st = format!("frame,{}\n", CHEETAH24_COORDS.join(","));
    for (k, q) in qs.iter().enumerate() {
        let f = first + k as i64;
        for (name, p) in sk.marker_names().iter().zip(sk.markers(q)) {
            writeln!(
                pos,
                "{f},{name},{},{},{}",
                p[0] + offset[0],
                p[1] + offset[1],
                p[2] + offset[2]
            )
            .unwrap();
        }
        writeln!(
            st,
            "{f},{}",
            q.iter()
                .map(|v| v.to_string())
                .collect::<Vec<_>>()
                .join(",")
        )
        .unwrap();
    }
    std::fs::write(dir.join("positions.csv"), pos).unwrap();
    std::fs::write(dir.join("states.csv"), st).unwrap();
    std::fs::write(dir.join("summary.json"), summary).unwrap();
}

fn args(reference: &Path, estimate: &Path) -> EvaluateArgs {
    EvaluateArgs {
        reference: reference.to_path_buf(),
        estimate: estimate.to_path_buf(),
        json: false,
        animal: None,
        fps: None,
        skeleton: None,
    }
}

fn err_of(r: anyhow::Result<acinonyx_eval::EvaluateReport>) -> String {
    format!("{:#}", r.expect_err("an error"))
}

const SUMMARY: &str =
    r#"{"method": "fte", "skeleton": "cheetah-24", "animal": "jules", "fps": 90.0}"#;

#[test]
fn output_directories_give_known_answers() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("truth"), tmp.path().join("est"));
    // Truth: frames 105..=134; estimate: the same motion over frames 100..=139.
    write_dir(&a, 105, &poses(40, 0.0)[5..35], SUMMARY, [0.0; 3]);
    write_dir(&b, 100, &poses(40, 0.0), SUMMARY, [0.0; 3]);
    let t = read_output_dir(&a, &ReadOptions::default()).unwrap();
    assert_eq!(t.fps, Some(FPS));
    assert!(
        t.com_note.contains("'cheetah-24', animal 'jules'"),
        "{}",
        t.com_note
    );
    let sk = cheetah24("jules");
    let c = sk.centre_of_mass(&poses(40, 0.0)[5]).unwrap();
    assert!((0..3).all(|i| (t.com.as_ref().unwrap()[0][i] - c[i]).abs() < 1e-9));
    let r = evaluate(&args(&a, &b)).unwrap();
    assert_eq!(
        (
            r.metrics.n_frames,
            r.metrics.first_frame,
            r.metrics.last_frame
        ),
        (30, 105, 134)
    );
    assert!(r.metrics.mpe_mm.unwrap() < 1e-6 && r.metrics.cve_mps.unwrap() < 1e-9);
    assert!(
        r.metrics
            .notes
            .iter()
            .any(|n| n.contains("10 estimate frame(s)")),
        "{:?}",
        r.metrics.notes
    );

    // Estimate: the body drifts at +0.3 m/s along x and every marker sits 40 mm higher.
    // CVE = 0.3/√3 (RMS over x, y, z); MPJPE = 0; MPE = mean over frames of √(0.04² + (0.3·k/fps)²).
    write_dir(&a, 100, &poses(30, 0.0), SUMMARY, [0.0; 3]);
    write_dir(&b, 100, &poses(30, 0.3), SUMMARY, [0.0, 0.0, 0.04]);
    let r = evaluate(&args(&a, &b)).unwrap();
    let cve = r.metrics.cve_mps.unwrap();
    assert!((cve - 0.3 / 3f64.sqrt()).abs() < 1e-9, "{cve}");
    let want: f64 = (0..30)
        .map(|k| (0.04f64.powi(2) + (0.3 * k as f64 / FPS).powi(2)).sqrt())
        .sum::<f64>()
        / 30.0;
    assert!((r.metrics.mpe_mm.unwrap() - 1000.0 * want).abs() < 1e-6);
    assert!(r.metrics.mpjpe_mm.unwrap() < 1e-6);

    let table = render_table(&r);
    assert!(
        table.contains("MPE") && table.contains("CVE") && table.contains("r_back_paw"),
        "{table}"
    );
    let json = serde_json::to_value(&r).unwrap();
    assert!(json["mpe_mm"].is_f64() && json["mpjpe_mm"].is_f64() && json["cve_mps"].is_f64());
}

#[test]
fn missing_com_or_fps_is_na_with_a_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("truth"), tmp.path().join("est"));
    write_dir(
        &a,
        0,
        &poses(10, 0.0),
        r#"{"skeleton": "cheetah-24"}"#,
        [0.0; 3],
    );
    write_dir(&b, 0, &poses(10, 0.0), "{}", [0.01, 0.0, 0.0]);
    std::fs::remove_file(b.join("states.csv")).unwrap();
    let r = evaluate(&args(&a, &b)).unwrap();
    assert!(r.metrics.cve_mps.is_none());
    assert!(
        r.metrics.unavailable["cve_mps"].contains("no states.csv"),
        "{:?}",
        r.metrics.unavailable
    );
    assert!((r.metrics.mpe_mm.unwrap() - 10.0).abs() < 1e-9);
    let table = render_table(&r);
    assert!(
        table.contains("n/a") && table.contains("no states.csv"),
        "{table}"
    );
    assert!(
        r.reference.com.contains("catch-all 'acinoset'"),
        "{}",
        r.reference.com
    );
    let json = serde_json::to_string(&r).unwrap();
    assert!(json.contains("\"cve_mps\":null") && !json.contains("NaN"));

    // Both have COM but neither an fps: CVE n/a until --fps is given.
    write_dir(&b, 0, &poses(10, 0.0), "{}", [0.0; 3]);
    let r = evaluate(&args(&a, &b)).unwrap();
    assert!(
        r.metrics.unavailable["cve_mps"].contains("--fps"),
        "{:?}",
        r.metrics.unavailable
    );
    let r = evaluate(&EvaluateArgs {
        fps: Some(90.0),
        ..args(&a, &b)
    })
    .unwrap();
    assert!(r.metrics.cve_mps.unwrap() < 1e-9);
}

#[test]
fn trial_metadata_supplies_animal_and_fps() {
    let tmp = tempfile::tempdir().unwrap();
    let trial = tmp.path().join("trial");
    std::fs::create_dir_all(trial.join("reference")).unwrap();
    std::fs::write(
        trial.join("metadata.json"),
        r#"{"animal": "phantom", "fps": 120.0}"#,
    )
    .unwrap();
    let sk = cheetah24("phantom");
    let qs = poses(5, 0.0);
    let positions: Vec<Vec<[f64; 3]>> = qs.iter().map(|q| sk.markers(q)).collect();
    let file =
        serde_json::json!({"start_frame": 7, "n_frames": 5, "positions": positions, "x": qs});
    let p = trial.join("reference/gt.json");
    std::fs::write(&p, file.to_string()).unwrap();
    let t = read_paper_json(&p, &ReadOptions::default()).unwrap();
    assert_eq!(
        (t.fps, t.frames.clone()),
        (Some(120.0), vec![7, 8, 9, 10, 11])
    );
    assert!(
        t.com_note.contains("'phantom'") && t.com_note.contains("metadata.json"),
        "{}",
        t.com_note
    );
    let c = sk.centre_of_mass(&qs[2]).unwrap();
    assert!((0..3).all(|i| (t.com.as_ref().unwrap()[2][i] - c[i]).abs() < 1e-12));
    // --animal overrides the metadata; --fps overrides the files.
    let t = read_paper_json(
        &p,
        &ReadOptions {
            animal: Some("jules".into()),
            fps: Some(30.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(
        t.com_note.contains("'jules' (--animal)") && t.fps == Some(30.0),
        "{}",
        t.com_note
    );
    // An estimate directory without its own animal inherits the reference trial's.
    let est = tmp.path().join("est");
    write_dir_of("phantom", &est, 7, &qs, "{}", [0.0; 3]);
    let r = evaluate(&args(&p, &est)).unwrap();
    assert!(
        r.estimate
            .com
            .contains("animal 'phantom' (the reference's animal)"),
        "{}",
        r.estimate.com
    );
    assert_eq!(r.estimate.fps, Some(120.0));
    assert!(r.metrics.cve_mps.unwrap() < 1e-9 && r.metrics.mpe_mm.unwrap() < 1e-9);
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn csv_err(text: &str) -> String {
    let tmp = tempfile::tempdir().unwrap();
    let p = write(tmp.path(), "positions.csv", text);
    let e = read_positions_csv(&p).unwrap_err().to_string();
    assert!(e.contains("positions.csv"), "names the file: {e}");
    e
}

#[test]
fn malformed_positions_csv_are_clear_errors() {
    let e = csv_err("frame,marker,x,y\n0,nose,1,2\n");
    assert!(
        e.contains("missing column `z`") && e.contains("frame,marker,x,y,z"),
        "{e}"
    );
    let e = csv_err("frame,marker,x,y,z\n0,nose,1,2,3\n0,l_eye,NaN,2,3\n");
    assert!(
        e.contains("line 3") && e.contains("column `x`") && e.contains("not a finite number"),
        "{e}"
    );
    let e = csv_err("frame,marker,x,y,z\n0,nose,1,2,3\n1,nose,1,two,3\n");
    assert!(
        e.contains("line 3") && e.contains("column `y`") && e.contains("\"two\""),
        "{e}"
    );
    let e = csv_err("frame,marker,x,y,z\n0,nose,1,2,3\n0.5,nose,1,2,3\n");
    assert!(e.contains("line 3") && e.contains("column `frame`"), "{e}");
    let e = csv_err("frame,marker,x,y,z\n0,nose,1,2,3\n0,nose,1,2,3\n");
    assert!(
        e.contains("line 3") && e.contains("appears twice in frame 0"),
        "{e}"
    );
    let e = csv_err("frame,marker,x,y,z\n0,nose,1,2,3\n1,nose,1,,3\n");
    assert!(
        e.contains("line 3") && e.contains("all present or all empty"),
        "{e}"
    );
    let e = csv_err("frame,marker,x,y,z\n0,nose,1,2,3\n1,nose,1,2\n");
    assert!(e.contains("line 3"), "truncated row: {e}");
    let e = csv_err("frame,marker,x,y,z\n");
    assert!(e.contains("no data rows"), "{e}");

    // Empty x, y, z = missing marker, skipped by the metrics.
    let tmp = tempfile::tempdir().unwrap();
    let p = write(
        tmp.path(),
        "p.csv",
        "frame,marker,x,y,z\n0,a,1,2,3\n0,b,,,\n1,a,1,2,3\n1,b,0,0,0\n",
    );
    let t = read_positions_csv(&p).unwrap();
    assert_eq!(t.marker_names, ["a", "b"]);
    assert!(t.positions[0][1][0].is_nan() && t.positions[1][1] == [0.0; 3]);
}

#[test]
fn malformed_states_and_directories_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("out");
    write_dir(&d, 0, &poses(3, 0.0), SUMMARY, [0.0; 3]);
    let states = std::fs::read_to_string(d.join("states.csv")).unwrap();
    std::fs::write(
        d.join("states.csv"),
        states.replacen("hbr_theta", "hbr_thet", 1),
    )
    .unwrap();
    let e = read_output_dir(&d, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("states.csv") && e.contains("missing column(s) hbr_theta"),
        "{e}"
    );
    let mut bad: Vec<String> = states.lines().map(String::from).collect();
    let mut cells: Vec<&str> = bad[2].split(',').collect();
    cells[3] = "nan";
    bad[2] = cells.join(",");
    std::fs::write(d.join("states.csv"), bad.join("\n")).unwrap();
    let e = read_output_dir(&d, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("states.csv: line 3") && e.contains("column `base_z`"),
        "{e}"
    );

    std::fs::write(
        d.join("summary.json"),
        r#"{"skeleton": "no-such-skeleton"}"#,
    )
    .unwrap();
    let e = format!(
        "{:#}",
        read_output_dir(&d, &ReadOptions::default()).unwrap_err()
    );
    assert!(
        e.contains("no-such-skeleton") && e.contains("cheetah-24"),
        "{e}"
    );
    std::fs::write(d.join("summary.json"), r#"{"fps": "fast"}"#).unwrap();
    let e = read_output_dir(&d, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("summary.json: field `fps`"), "{e}");
    std::fs::write(d.join("summary.json"), "{\n\"fps\": 90,\n").unwrap();
    let e = read_output_dir(&d, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("summary.json: line 3"), "{e}");

    let empty = tmp.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let e = read_trajectory(&empty, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("empty/positions.csv") && e.contains("reconstruct"),
        "{e}"
    );
    let e = read_trajectory(&tmp.path().join("nope.csv"), &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("nope.csv"), "{e}");
}

#[test]
fn malformed_paper_json_are_clear_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let sk = cheetah24("jules");
    let qs = poses(4, 0.0);
    let positions: Vec<Vec<[f64; 3]>> = qs.iter().map(|q| sk.markers(q)).collect();
    let ok = serde_json::json!({"start_frame": 0, "fps": 90.0, "positions": positions, "x": qs});
    let err = |v: &serde_json::Value| {
        let p = write(
            tmp.path(),
            "paper.json",
            &serde_json::to_string_pretty(v).unwrap(),
        );
        let e = read_paper_json(&p, &ReadOptions::default())
            .unwrap_err()
            .to_string();
        assert!(e.contains("paper.json"), "names the file: {e}");
        e
    };
    let mut v = ok.clone();
    v["positions"][2].as_array_mut().unwrap().pop();
    let e = err(&v);
    assert!(
        e.contains("field `positions[2]`") && e.contains("expected 24 markers"),
        "{e}"
    );
    let mut v = ok.clone();
    v["positions"][1][5] = serde_json::json!([1.0, 2.0]);
    assert!(err(&v).contains("field `positions[1][5]`: expected 3 coordinates"));
    let mut v = ok.clone();
    v["x"][3].as_array_mut().unwrap().push(0.0.into());
    assert!(err(&v).contains("field `x[3]`: expected 28 coordinates, found 29"));
    let mut v = ok.clone();
    v["n_frames"] = 5.into();
    assert!(err(&v).contains("field `n_frames`"));
    let mut v = ok.clone();
    v.as_object_mut().unwrap().remove("start_frame");
    let e = err(&v);
    assert!(e.contains("start_frame") && e.contains("line"), "{e}");
    let p = write(
        tmp.path(),
        "nan.json",
        "{\"start_frame\": 0,\n \"positions\": [[[NaN, 1, 2]]]}",
    );
    let e = read_paper_json(&p, &ReadOptions::default())
        .unwrap_err()
        .to_string();
    assert!(e.contains("nan.json: line 2"), "{e}");

    // A JSON null is a missing value: skipped, not an error.
    let mut v = ok.clone();
    v["positions"][0][0] = serde_json::json!([null, null, null]);
    let p = write(tmp.path(), "null.json", &v.to_string());
    let t = read_paper_json(&p, &ReadOptions::default()).unwrap();
    assert!(t.positions[0][0][0].is_nan());
}

#[test]
fn no_overlap_and_wrong_markers_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    write_dir(&a, 0, &poses(10, 0.0), SUMMARY, [0.0; 3]);
    write_dir(&b, 100, &poses(10, 0.0), SUMMARY, [0.0; 3]);
    let e = err_of(evaluate(&args(&a, &b)));
    assert!(
        e.contains("no video frames in common") && e.contains("0..=9") && e.contains("100..=109"),
        "{e}"
    );

    let p = write(
        tmp.path(),
        "other.csv",
        "frame,marker,x,y,z\n0,snout,1,2,3\n0,r_eye,1,2,3\n",
    );
    let e = err_of(evaluate(&args(&a, &p)));
    assert!(
        e.contains("lacks 23 marker(s)")
            && e.contains("nose")
            && e.contains("snout")
            && e.contains("other.csv"),
        "{e}"
    );
}
