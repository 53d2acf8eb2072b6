//! The `acinonyx` binary end to end: bad input gives a clear error (naming what is wrong) and a non-zero
//! exit code, never a panic; `demo` runs and prints its error table; `reconstruct` on the demo's trial
//! folder writes its three result files without any NaN text, the same bits whatever the number of
//! threads; the help documents `--cameras`.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn acinonyx(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_acinonyx"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

/// A fresh scratch folder under Cargo's per-target temporary directory.
fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("acinonyx-cli-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs `acinonyx demo --frames 40` once for all tests; returns its output folder and its stdout.
fn demo() -> &'static (PathBuf, String) {
    static DEMO: OnceLock<(PathBuf, String)> = OnceLock::new();
    DEMO.get_or_init(|| {
        let out = scratch("demo");
        let o = acinonyx(&["demo", "--out", out.to_str().unwrap(), "--frames", "40"]);
        let (stdout, stderr) = text(&o);
        assert!(o.status.success(), "demo failed: {stderr}");
        (out, stdout)
    })
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let dst = to.join(e.file_name());
        if e.file_type().unwrap().is_dir() {
            copy_dir(&e.path(), &dst);
        } else {
            std::fs::copy(e.path(), dst).unwrap();
        }
    }
}

/// Runs `reconstruct` expecting failure; returns stderr after checking the exit code and that it is not a panic.
fn fails(args: &[&str]) -> String {
    let o = acinonyx(args);
    let (_, stderr) = text(&o);
    assert_eq!(
        o.status.code(),
        Some(1),
        "expected exit code 1 for {args:?}, stderr: {stderr}"
    );
    assert!(
        stderr.starts_with("error: "),
        "expected an error message for {args:?}, got: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{args:?} panicked: {stderr}");
    stderr
}

fn trial_dir() -> String {
    demo().0.join("trial").to_str().unwrap().to_string()
}

/// Runs `reconstruct` on the demo trial with `extra` options into `out`, expecting a clear error that
/// writes nothing; returns stderr.
fn reconstruct_fails(out: &Path, extra: &[&str]) -> String {
    let trial = trial_dir();
    let mut args = vec![
        "reconstruct",
        trial.as_str(),
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let e = fails(&args);
    assert!(
        !out.join("positions.csv").exists(),
        "no output on bad input {args:?}"
    );
    e
}

#[test]
fn missing_trial_folder() {
    let out = scratch("missing");
    let missing = out.join("no-such-trial");
    let e = fails(&[
        "reconstruct",
        missing.to_str().unwrap(),
        "--out",
        out.join("res").to_str().unwrap(),
    ]);
    assert!(
        e.contains("no-such-trial") && e.contains("not a folder"),
        "{e}"
    );
}

#[test]
fn truncated_points_csv_names_file_and_line() {
    let dir = scratch("truncated");
    let trial = dir.join("trial");
    copy_dir(&demo().0.join("trial"), &trial);
    let csv = trial.join("points2d/cam2.csv");
    let body = std::fs::read_to_string(&csv).unwrap();
    // Cut the file in the middle of a data line (after its x value).
    let lines: Vec<&str> = body.lines().collect();
    let keep = lines.len() / 2;
    let last = lines[keep];
    let cut_at =
        last.find(',').unwrap() + 1 + last[last.find(',').unwrap() + 1..].find(',').unwrap() + 4;
    let truncated = format!(
        "{}\n{}",
        lines[..keep].join("\n"),
        &last[..cut_at.min(last.len())]
    );
    std::fs::write(&csv, truncated).unwrap();
    let e = fails(&[
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        dir.join("res").to_str().unwrap(),
    ]);
    assert!(e.contains("cam2.csv"), "error must name the file: {e}");
    assert!(
        e.contains(&format!("line {}", keep + 1)),
        "error must name line {}: {e}",
        keep + 1
    );
}

#[test]
fn start_after_end() {
    let out = scratch("start-end");
    let e = reconstruct_fails(&out, &["--start", "1030", "--end", "1010"]);
    assert!(e.contains("1030") && e.contains("1010"), "{e}");
}

#[test]
fn frame_range_without_data() {
    let out = scratch("no-data");
    let e = reconstruct_fails(&out, &["--start", "5000", "--end", "5010"]);
    assert!(e.contains("no 2-D points") && e.contains("5000"), "{e}");
    // And it says which frames the trial has (the demo starts at 1000).
    assert!(e.contains("1000"), "{e}");
}

#[test]
fn unknown_skeleton() {
    let out = scratch("skeleton");
    let e = reconstruct_fails(&out, &["--skeleton", "wolf-7"]);
    assert!(
        e.contains("wolf-7") && e.contains("acinoset"),
        "must name the skeleton and the choices: {e}"
    );
}

#[test]
fn unknown_camera() {
    let out = scratch("camera");
    let e = reconstruct_fails(&out, &["--cameras", "cam2,cam9"]);
    assert!(e.contains("cam9"), "must name the missing camera: {e}");
}

#[test]
fn negative_side_slip() {
    let out = scratch("side-slip");
    let e = reconstruct_fails(&out, &["--cameras", "cam1", "--side-slip=-1"]);
    assert!(e.contains("--side-slip") && e.contains("-1"), "{e}");
}

#[test]
fn demo_prints_the_error_table() {
    let (out, stdout) = demo();
    assert!(
        stdout.contains("| method | MPE (mm) | MPJPE (mm) |"),
        "{stdout}"
    );
    for method in ["fte", "tri"] {
        let row = stdout
            .lines()
            .find(|l| l.starts_with(&format!("| {method} |")))
            .unwrap_or_else(|| panic!("no {method} row: {stdout}"));
        let cells: Vec<&str> = row.split('|').map(str::trim).collect();
        let mpe: f64 = cells[2]
            .parse()
            .unwrap_or_else(|_| panic!("MPE of {method} is not a number: {row}"));
        assert!(mpe.is_finite() && mpe > 0.0, "{row}");
        assert!(out.join(method).join("positions.csv").is_file());
    }
}

/// No `NaN`/`inf` token anywhere in a text file.
fn assert_no_nan(path: &Path) {
    let s = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    for (i, line) in s.lines().enumerate() {
        let bad = line
            .split(|c: char| !c.is_ascii_alphanumeric())
            .any(|t| ["nan", "inf", "infinity"].contains(&t.to_ascii_lowercase().as_str()));
        assert!(
            !bad,
            "{}: line {}: non-finite value: {line}",
            path.display(),
            i + 1
        );
    }
}

#[test]
fn reconstruct_demo_trial_writes_finite_results() {
    let out = scratch("reconstruct");
    let o = acinonyx(&[
        "reconstruct",
        &trial_dir(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    let (_, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    for f in [
        "positions.csv",
        "states.csv",
        "summary.json",
        "uncertainty.csv",
        "reprojection.csv",
        "scene.json",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
        assert_no_nan(&out.join(f));
    }
    // The page's data is JSON, which has no NaN or infinity: it parses.
    let page = std::fs::read_to_string(out.join("report.html")).unwrap();
    let tag = "<script id=\"data\" type=\"application/json\">";
    let start = page.find(tag).expect("report.html holds its data") + tag.len();
    let end = start + page[start..].find("</script>").unwrap();
    let data: serde_json::Value = serde_json::from_str(&page[start..end]).unwrap();
    assert_eq!(data["frames"].as_array().unwrap().len(), 40);
    let positions = std::fs::read_to_string(out.join("positions.csv")).unwrap();
    assert_eq!(positions.lines().next().unwrap(), "frame,marker,x,y,z");
    assert_eq!(
        positions.lines().count(),
        1 + 40 * 20,
        "40 frames × 20 markers"
    );
    let states = std::fs::read_to_string(out.join("states.csv")).unwrap();
    assert!(
        states
            .lines()
            .next()
            .unwrap()
            .starts_with("frame,x_0,y_0,z_0"),
        "{}",
        states.lines().next().unwrap()
    );
    assert_eq!(states.lines().count(), 41);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["method"], "fte");
    assert_eq!(summary["frames"]["count"], 40);
    assert!(
        summary["reprojection_px"]["median"]
            .as_f64()
            .is_some_and(|m| m > 0.0 && m < 10.0),
        "{}",
        summary["reprojection_px"]
    );
}

#[test]
fn reconstruct_exports_and_report_redo_what_the_run_wrote() {
    let out = scratch("exports");
    let o = acinonyx(&[
        "reconstruct",
        &trial_dir(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
        "--export",
        "trc,c3d,npy,anipose-csv",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    for f in [
        "positions.trc",
        "positions.c3d",
        "positions.npy",
        "pose-3d.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    // `acinonyx export` from the folder gives the same file as `--export` did.
    let trc = out.join("again.trc");
    let o = acinonyx(&[
        "export",
        out.to_str().unwrap(),
        "--format",
        "trc",
        "--out",
        trc.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    assert_eq!(
        std::fs::read(&trc).unwrap(),
        std::fs::read(out.join("positions.trc")).unwrap()
    );
    // `acinonyx report` rewrites the page from the folder's files: the same page.
    let page = std::fs::read(out.join("report.html")).unwrap();
    std::fs::remove_file(out.join("report.html")).unwrap();
    let o = acinonyx(&["report", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o).1);
    assert_eq!(
        std::fs::read(out.join("report.html")).unwrap(),
        page,
        "report.html from the folder differs from the run's"
    );
    // A run without --export removes the earlier run's exports.
    let o = acinonyx(&[
        "reconstruct",
        &trial_dir(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    assert!(!out.join("positions.c3d").exists());
    assert!(
        out.join("again.trc").exists(),
        "a user's file is left alone"
    );
    // Bad input names the file.
    std::fs::write(
        out.join("positions.csv"),
        "frame,marker,x,y,z\n1,nose,abc,0,0\n",
    )
    .unwrap();
    let e = fails(&[
        "export",
        out.to_str().unwrap(),
        "--format",
        "npy",
        "--out",
        out.join("x.npy").to_str().unwrap(),
    ]);
    assert!(e.contains("positions.csv") && e.contains("line 2"), "{e}");
    assert!(!out.join("x.npy").exists());
}

#[test]
fn reconstruct_is_bit_identical_across_thread_counts() {
    // The demo trial, multi-view and monocular (no prior: the demo's skeleton has none), with 1, 2, 3
    // and 4 rayon threads.
    let trial = PathBuf::from(trial_dir());
    let out = scratch("threads").join("out");
    let mut diffs = common::differences_across_thread_counts(&trial, &out, &[]);
    diffs.extend(common::differences_across_thread_counts(
        &trial,
        &out,
        &["--cameras", "cam2"],
    ));
    assert!(diffs.is_empty(), "{}", diffs.join("\n"));
}

#[test]
fn reconstruct_help_mentions_cameras() {
    let o = acinonyx(&["reconstruct", "--help"]);
    let (stdout, _) = text(&o);
    assert!(o.status.success());
    assert!(stdout.contains("--cameras"), "{stdout}");
}

#[test]
fn prior_with_the_wrong_skeleton_is_a_clear_error() {
    // A small prior trained by the tool from a synthetic cheetah-24 pose dataset.
    let dir = scratch("prior-wrong-skeleton");
    let mut csv = format!("segment,frame,{}\n", acinonyx_prior::COORD_NAMES.join(","));
    for seg in 0..2 {
        for f in 0..40 {
            let t = f as f64 / 90.0;
            let row: Vec<String> = (0..acinonyx_prior::COORD_NAMES.len())
                .map(|i| {
                    let w = 3.0 + i as f64 * 0.7 + seg as f64;
                    format!(
                        "{:.6}",
                        0.3 * (w * t + i as f64).sin() + 0.01 * ((f * 7 + i * 13) % 11) as f64
                    )
                })
                .collect();
            csv += &format!("{seg},{f},{}\n", row.join(","));
        }
    }
    let data = dir.join("poses.csv");
    std::fs::write(&data, csv).unwrap();
    let prior = dir.join("prior.json");
    let o = acinonyx(&[
        "prior",
        "train",
        "--data",
        data.to_str().unwrap(),
        "--out",
        prior.to_str().unwrap(),
        "--components",
        "2",
        "--window",
        "2",
    ]);
    assert!(o.status.success(), "training failed: {}", text(&o).1);
    // The demo trial uses the AcinoSet skeleton, which the prior's 28 coordinates do not fit.
    let out = dir.join("out");
    let e = reconstruct_fails(
        &out,
        &["--cameras", "cam1", "--prior", prior.to_str().unwrap()],
    );
    assert!(
        e.contains("cheetah-24"),
        "must say which skeleton fits: {e}"
    );
}

/// A copy of the demo trial in a scratch folder `name`, returned with an output path beside it.
fn trial_copy(name: &str) -> (PathBuf, PathBuf) {
    let dir = scratch(name);
    let trial = dir.join("trial");
    copy_dir(&demo().0.join("trial"), &trial);
    (trial, dir.join("out"))
}

/// Nothing of a failed run remains: no output folder, no staging folder beside it.
fn assert_nothing_written(out: &Path) {
    assert!(!out.exists(), "{} was written", out.display());
    let parent = out.parent().unwrap();
    for e in std::fs::read_dir(parent).unwrap() {
        let n = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(
            !n.contains("partial"),
            "{n} left behind in {}",
            parent.display()
        );
    }
}

#[test]
fn an_absurd_pixel_value_is_an_error_not_a_success() {
    let (trial, out) = trial_copy("absurd-pixel");
    let csv = trial.join("points2d/cam3.csv");
    let body = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = body.lines().map(String::from).collect();
    let k = lines.len() / 2;
    let cells: Vec<&str> = lines[k].split(',').collect();
    lines[k] = format!("{},{},1e155,{},{}", cells[0], cells[1], cells[3], cells[4]);
    std::fs::write(&csv, lines.join("\n") + "\n").unwrap();
    let e = fails(&[
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(e.contains("cam3.csv") || e.contains("did not run"), "{e}");
    assert_nothing_written(&out);
}

#[test]
fn an_absurd_warm_start_is_an_error_naming_file_and_line() {
    let (trial, out) = trial_copy("absurd-init");
    let first = trial.parent().unwrap().join("first");
    let o = acinonyx(&[
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        first.to_str().unwrap(),
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let states = first.join("states.csv");
    let body = std::fs::read_to_string(&states).unwrap();
    let mut lines: Vec<String> = body.lines().map(String::from).collect();
    let cells: Vec<&str> = lines[5].split(',').collect();
    lines[5] = format!("{},1e308,{}", cells[0], cells[2..].join(","));
    std::fs::write(&states, lines.join("\r\n")).unwrap();
    let e = fails(&[
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--init-states",
        states.to_str().unwrap(),
    ]);
    assert!(
        e.contains("states.csv") && e.contains("line 6") && e.contains("1e308"),
        "{e}"
    );
    assert_nothing_written(&out);
}

#[test]
fn a_reused_output_folder_holds_only_the_last_runs_files() {
    let (trial, out) = trial_copy("reuse");
    let run = |extra: &[&str]| {
        let mut args = vec![
            "reconstruct",
            trial.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = acinonyx(&args);
        assert!(o.status.success(), "{args:?}: {}", text(&o).1);
    };
    run(&[]);
    assert!(out.join("states.csv").is_file());
    std::fs::write(out.join("my-notes.txt"), "keep me").unwrap();
    run(&["--method", "tri", "--no-plots"]);
    assert!(
        !out.join("states.csv").exists(),
        "the FTE's states.csv survived a TRI run"
    );
    assert!(
        !out.join("trajectory.svg").exists(),
        "--no-plots left the old plots"
    );
    assert!(out.join("positions.csv").is_file() && out.join("summary.json").is_file());
    assert_eq!(
        std::fs::read_to_string(out.join("my-notes.txt")).unwrap(),
        "keep me"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["method"], "tri");
}

#[test]
fn a_failed_write_leaves_nothing_behind() {
    // A file-size limit makes the writes fail part-way, as a full disk does.
    let (trial, out) = trial_copy("full-disk");
    let script = format!(
        "trap '' XFSZ; ulimit -f 8; exec '{}' reconstruct '{}' --out '{}'",
        env!("CARGO_BIN_EXE_acinonyx"),
        trial.display(),
        out.display()
    );
    let o = Command::new("sh").arg("-c").arg(&script).output().unwrap();
    let (_, stderr) = text(&o);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.starts_with("error: ") && stderr.contains("cannot write"),
        "{stderr}"
    );
    assert_nothing_written(&out);
}

#[test]
fn meaningless_options_are_errors() {
    for (extra, expect) in [
        (&["--outlier-px=-5"][..], "--outlier-px"),
        (&["--cameras", "cam1,cam1"], "listed twice"),
        (&["--cameras", ""], "--cameras"),
        (&["--likelihood", "NaN"], "--likelihood"),
        (&["--likelihood", "2"], "--likelihood"),
    ] {
        let out = scratch("meaningless").join("out");
        let e = reconstruct_fails(&out, extra);
        assert!(e.contains(expect), "{extra:?}: {e}");
        assert_nothing_written(&out);
    }
}

/// The demo's 6-camera trial as a 4-camera trial whose cameras are named `cam1, cam2, cam3, cam6` (metadata
/// list, scene of 4 cameras, points2d files named after them).
fn cam6_trial(root: &Path) -> PathBuf {
    let demo_trial = PathBuf::from(trial_dir());
    let t = root.join("cam6-trial");
    std::fs::create_dir_all(t.join("points2d")).unwrap();
    std::fs::create_dir_all(t.join("extrinsic_calib")).unwrap();
    let keep = [(1, "cam1"), (2, "cam2"), (3, "cam3"), (6, "cam6")];
    for (k, name) in keep {
        std::fs::copy(
            demo_trial.join(format!("points2d/cam{k}.csv")),
            t.join(format!("points2d/{name}.csv")),
        )
        .unwrap();
    }
    let scene: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(demo_trial.join("extrinsic_calib/6_cam_scene_sba.json")).unwrap(),
    )
    .unwrap();
    let mut four = scene.clone();
    four["cameras"] = serde_json::Value::Array(
        keep.iter()
            .map(|(k, _)| scene["cameras"][k - 1].clone())
            .collect(),
    );
    std::fs::write(
        t.join("extrinsic_calib/4_cam_scene_sba.json"),
        serde_json::to_string(&four).unwrap(),
    )
    .unwrap();
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(demo_trial.join("metadata.json")).unwrap())
            .unwrap();
    meta["cameras"] = serde_json::json!(["cam1", "cam2", "cam3", "cam6"]);
    std::fs::write(t.join("metadata.json"), meta.to_string()).unwrap();
    t
}

fn reconstruct_ok(trial: &Path, out: &Path, extra: &[&str]) -> String {
    let mut args = vec![
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ];
    args.extend_from_slice(extra);
    let o = acinonyx(&args);
    assert!(o.status.success(), "{args:?}: {}", text(&o).1);
    std::fs::read_to_string(out.join("positions.csv")).unwrap()
}

#[test]
fn cameras_named_cam1_cam2_cam3_cam6_reconstruct_multi_view_and_on_cam6() {
    let dir = scratch("cam6");
    let t = cam6_trial(&dir);
    let demo_trial = PathBuf::from(trial_dir());
    // Multi-view: the same as the 6-camera trial restricted to those four cameras (same scene cameras).
    let four = reconstruct_ok(&t, &dir.join("multi"), &["--method", "tri"]);
    let subset = reconstruct_ok(
        &demo_trial,
        &dir.join("multi-ref"),
        &["--method", "tri", "--cameras", "cam1,cam2,cam3,cam6"],
    );
    assert_eq!(
        four, subset,
        "cam6 must be the fourth camera of the 4-camera scene"
    );
    let four = reconstruct_ok(&t, &dir.join("fte"), &["--max-iterations", "5"]);
    let subset = reconstruct_ok(
        &demo_trial,
        &dir.join("fte-ref"),
        &["--max-iterations", "5", "--cameras", "cam1,cam2,cam3,cam6"],
    );
    assert_eq!(four, subset);
    // Monocular on cam6.
    let mono = reconstruct_ok(
        &t,
        &dir.join("mono"),
        &["--cameras", "cam6", "--max-iterations", "5"],
    );
    let mono_ref = reconstruct_ok(
        &demo_trial,
        &dir.join("mono-ref"),
        &["--cameras", "cam6", "--max-iterations", "5"],
    );
    assert_eq!(mono, mono_ref);
    assert!(!mono.contains("NaN"));
    // A camera in no list.
    let e = fails(&[
        "reconstruct",
        t.to_str().unwrap(),
        "--out",
        dir.join("bad").to_str().unwrap(),
        "--cameras",
        "cam4",
    ]);
    assert!(
        e.contains("cam4") && e.contains("cam1, cam2, cam3, cam6"),
        "{e}"
    );
}

#[test]
fn unknown_animal_in_metadata_names_the_field_and_the_known_animals() {
    let dir = scratch("animal");
    let t = dir.join("trial");
    copy_dir(&PathBuf::from(trial_dir()), &t);
    let mut meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(t.join("metadata.json")).unwrap()).unwrap();
    meta["skeleton"] = serde_json::json!("cheetah-24");
    meta["animal"] = serde_json::json!("lilly");
    std::fs::write(t.join("metadata.json"), meta.to_string()).unwrap();
    let out = dir.join("out");
    let e = fails(&[
        "reconstruct",
        t.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    for f in ["metadata.json", "field `animal`", "lilly", "jules, phantom"] {
        assert!(e.contains(f), "`{e}` lacks {f}");
    }
    meta["skeleton"] = serde_json::json!("cheetah-25");
    meta["animal"] = serde_json::json!("jules");
    std::fs::write(t.join("metadata.json"), meta.to_string()).unwrap();
    let e = fails(&[
        "reconstruct",
        t.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    for f in ["metadata.json", "field `skeleton`", "cheetah-25"] {
        assert!(e.contains(f), "`{e}` lacks {f}");
    }
}

#[test]
fn physics_on_a_skeleton_without_inertias_is_a_clear_error_and_writes_nothing() {
    let (_, out) = trial_copy("physics-no-inertia");
    // The demo trial's AcinoSet skeleton has no masses or inertias.
    let e = reconstruct_fails(&out, &["--method", "physics", "--no-plots"]);
    assert!(
        e.contains("--method physics") && e.contains("inertial") && e.contains("acinoset"),
        "{e}"
    );
    assert_nothing_written(&out);
}

#[test]
fn physics_options_on_another_method_are_errors() {
    let (_, out) = trial_copy("physics-options");
    let e = reconstruct_fails(&out, &["--contacts", "c.json"]);
    assert!(e.contains("--contacts applies to --method physics"), "{e}");
    let e = reconstruct_fails(&out, &["--method", "tri", "--ground-height", "0.1"]);
    assert!(
        e.contains("--ground-height applies to --method physics"),
        "{e}"
    );
    assert_nothing_written(&out);
}

/// A user's skeleton travels with the output folder: reconstruct writes skeleton.toml and summary.json's
/// `skeleton_file`, so that `evaluate` reads the folder (moved elsewhere) without `--skeleton`: the
/// summary's `skeleton` is the skeleton's name, which is no built-in and no file.
#[test]
fn a_user_skeleton_is_written_beside_the_results_and_evaluate_finds_it() {
    let d = scratch("user-skeleton");
    let sim = d.join("sim");
    let o = acinonyx(&[
        "rig",
        "simulate",
        "--scenario",
        "human-5ms-6m",
        "--out",
        sim.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let out = d.join("out");
    let o = acinonyx(&[
        "reconstruct",
        sim.join("static").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
        "--max-iterations",
        "10",
    ]);
    assert!(o.status.success(), "{}", text(&o).1);
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary["skeleton"], "human-14");
    assert_eq!(summary["skeleton_file"], "skeleton.toml");
    let toml = std::fs::read_to_string(out.join("skeleton.toml")).unwrap();
    assert!(toml.contains("human-14"), "{toml}");
    let moved = d.join("moved");
    copy_dir(&out, &moved);
    let o = acinonyx(&[
        "evaluate",
        "--reference",
        sim.join("truth").to_str().unwrap(),
        "--estimate",
        moved.to_str().unwrap(),
        "--json",
    ]);
    let (stdout, stderr) = text(&o);
    assert!(o.status.success(), "{stderr}");
    let m: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert!(
        m["mpjpe_mm"].as_f64().is_some_and(f64::is_finite),
        "{stdout}"
    );
    // A built-in skeleton writes no skeleton.toml.
    let (demo_out, _) = demo();
    assert!(!demo_out.join("fte").join("skeleton.toml").exists());
}

/// A solve that stops at its iteration cap is written, with a warning that it did not converge and
/// which flag raises the cap; a converged one prints no warning.
#[test]
fn a_solve_stopped_at_its_cap_is_a_warning() {
    let d = scratch("cap-warning");
    let trial = trial_dir();
    let run = |extra: &[&str]| {
        let out = d.join(extra.len().to_string());
        let mut args = vec![
            "reconstruct",
            trial.as_str(),
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
        ];
        args.extend_from_slice(extra);
        let o = acinonyx(&args);
        assert!(o.status.success(), "{}", text(&o).1);
        assert!(out.join("positions.csv").is_file());
        text(&o).1
    };
    let e = run(&["--max-iterations", "2"]);
    assert!(
        e.contains("warning: the solve stopped at its iteration cap (2) before converging; --max-iterations raises it"),
        "{e}"
    );
    let e = run(&[]);
    assert!(!e.contains("warning:"), "{e}");
}

#[test]
fn the_monocular_ground_floor_is_a_second_stage_and_can_be_turned_off() {
    let d = scratch("ground-floor");
    let trial = PathBuf::from(trial_dir());
    let summary = |name: &str, extra: &[&str]| -> (serde_json::Value, String) {
        let out = d.join(name);
        let pos = reconstruct_ok(&trial, &out, extra);
        let s = std::fs::read_to_string(out.join("summary.json")).unwrap();
        (serde_json::from_str(&s).unwrap(), pos)
    };
    let mono = ["--cameras", "cam1"];
    // Default: the floor, solved after the problem without it.
    let (on, pos) = summary("on", &mono);
    let g = &on["ground_stage"];
    let first = g["first_stage_iterations"].as_u64().unwrap();
    assert!(first >= 1, "{g}");
    assert_eq!(
        on["iterations"].as_u64().unwrap(),
        first + g["iterations"].as_u64().unwrap(),
        "the run's iterations are both stages'"
    );
    assert!(on["final_cost_per_term"]["ground"].as_f64().unwrap() >= 0.0);
    // No paw ends up far below the plane (σ 2 cm below it).
    let scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("on/scene.json")).unwrap()).unwrap();
    let ground = scene["ground_z"].as_f64().unwrap();
    let lowest = pos
        .lines()
        .skip(1)
        .filter(|l| l.contains("paw"))
        .map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    assert!(
        lowest > ground - 0.1,
        "lowest paw {lowest} m, ground {ground} m"
    );
    // `off`: one stage, no ground term.
    let (off, _) = summary("off", &["--cameras", "cam1", "--ground-sigma", "off"]);
    assert!(off.get("ground_stage").is_none(), "{off}");
    assert!(off["final_cost_per_term"].get("ground").is_none());
    // Several cameras: no ground term.
    let (multi, _) = summary("multi", &["--max-iterations", "5"]);
    assert!(multi.get("ground_stage").is_none());
    // A σ that is not one is an error naming the flag.
    let bad = d.join("bad");
    let o = acinonyx(&[
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
        "--cameras",
        "cam1",
        "--ground-sigma",
        "0,0.1",
    ]);
    let e = text(&o).1;
    assert!(!o.status.success() && !bad.exists(), "{e}");
    assert!(e.contains("--ground-sigma") && e.contains("σ > 0"), "{e}");
}
