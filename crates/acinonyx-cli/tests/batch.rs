//! `acinonyx batch` end to end on copies of the demo's trial: every trial's files are the bits a single
//! `reconstruct` writes; a broken trial among good ones fails alone, its error naming file and line and nothing
//! left in its output folder; a rerun skips every trial; two shards together give what one run gives.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn acinonyx(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_acinonyx"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("acinonyx-batch-tests")
        .join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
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

/// The demo's trial (40 frames), made once.
fn demo_trial() -> &'static PathBuf {
    static DEMO: OnceLock<PathBuf> = OnceLock::new();
    DEMO.get_or_init(|| {
        let out = scratch("demo");
        let o = acinonyx(&["demo", "--out", out.to_str().unwrap(), "--frames", "40"]);
        assert!(
            o.status.success(),
            "demo failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        out.join("trial")
    })
}

/// A project of `good` copies of the demo trial (`day1/run<i>`) and, with `broken`, `day2/broken` whose
/// cam2.csv is cut in the middle of a line; returns the project and the 1-based line of the cut.
fn project(name: &str, good: usize, broken: bool) -> (PathBuf, usize) {
    let p = scratch(name).join("project");
    for i in 1..=good {
        copy_dir(demo_trial(), &p.join(format!("day1/run{i}")));
    }
    let mut line = 0;
    if broken {
        let t = p.join("day2/broken");
        copy_dir(demo_trial(), &t);
        let csv = t.join("points2d/cam2.csv");
        let body = std::fs::read_to_string(&csv).unwrap();
        let lines: Vec<&str> = body.lines().collect();
        let keep = lines.len() / 2;
        let last = lines[keep];
        let cut = last.rfind(',').unwrap();
        std::fs::write(
            &csv,
            format!("{}\n{}", lines[..keep].join("\n"), &last[..cut]),
        )
        .unwrap();
        line = keep + 1;
    }
    (p, line)
}

fn batch(project: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "batch",
        project.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ];
    args.extend_from_slice(extra);
    acinonyx(&args)
}

/// batch.csv's rows as (trial, status, error), and the whole records.
fn rows(out: &Path) -> Vec<csv::StringRecord> {
    let mut r = csv::Reader::from_path(out.join("batch.csv")).unwrap();
    assert_eq!(
        r.headers().unwrap().iter().collect::<Vec<_>>(),
        [
            "trial",
            "frames",
            "cameras",
            "method",
            "iterations",
            "reprojection_median_px",
            "seconds",
            "status",
            "error"
        ]
    );
    r.records().map(|r| r.unwrap()).collect()
}

fn status(out: &Path) -> Vec<(String, String)> {
    rows(out)
        .iter()
        .map(|r| (r[0].to_string(), r[7].to_string()))
        .collect()
}

#[test]
fn a_broken_trial_fails_alone_and_a_rerun_skips_everything() {
    let (p, line) = project("broken", 3, true);
    let out = p.parent().unwrap().join("out");
    let o = batch(&p, &out, &["--jobs", "2"]);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(
        o.status.code(),
        Some(1),
        "a failed trial fails the run: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
    let st = status(&out);
    assert_eq!(
        st,
        [
            ("day1/run1".into(), "ok".into()),
            ("day1/run2".into(), "ok".into()),
            ("day1/run3".into(), "ok".into()),
            ("day2/broken".into(), "failed".into()),
        ]
    );
    let broken = &rows(&out)[3];
    let err = &broken[8];
    assert!(
        err.contains("cam2.csv") && err.contains(&format!("line {line}")),
        "the error names the file and line {line}: {err}"
    );
    // Nothing of the broken trial in its output folder, nor anything staged beside it.
    assert!(!out.join("day2/broken").exists());
    if out.join("day2").exists() {
        assert_eq!(std::fs::read_dir(out.join("day2")).unwrap().count(), 0);
    }
    // The good trials' files are the bits of a single reconstruct.
    let single = p.parent().unwrap().join("single");
    let o = acinonyx(&[
        "reconstruct",
        p.join("day1/run2").to_str().unwrap(),
        "--out",
        single.to_str().unwrap(),
        "--no-plots",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for f in ["positions.csv", "states.csv", "uncertainty.csv"] {
        assert_eq!(
            std::fs::read(single.join(f)).unwrap(),
            std::fs::read(out.join("day1/run2").join(f)).unwrap(),
            "{f}"
        );
    }
    let html = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(
        html.contains("href=\"day1/run1/") && html.contains("day2/broken"),
        "{html}"
    );

    // Fix nothing and rerun: the good trials are up to date, the broken one is tried again.
    let o = batch(&p, &out, &["--jobs", "2"]);
    assert_eq!(o.status.code(), Some(1));
    let st: Vec<String> = status(&out).into_iter().map(|(_, s)| s).collect();
    assert_eq!(st, ["skipped", "skipped", "skipped", "failed"]);
    // Touching an input makes its trial stale again.
    std::thread::sleep(std::time::Duration::from_millis(20));
    let csv = p.join("day1/run1/points2d/cam1.csv");
    std::fs::write(&csv, std::fs::read(&csv).unwrap()).unwrap();
    batch(&p, &out, &["--jobs", "2"]);
    let st: Vec<String> = status(&out).into_iter().map(|(_, s)| s).collect();
    assert_eq!(st, ["ok", "skipped", "skipped", "failed"]);
    // Other options are not up to date either.
    batch(&p, &out, &["--likelihood", "0.4"]);
    let st: Vec<String> = status(&out).into_iter().map(|(_, s)| s).collect();
    assert_eq!(st, ["ok", "ok", "ok", "failed"]);
}

#[test]
fn two_shards_together_equal_one_run() {
    let (p, _) = project("shards", 3, false);
    let whole = p.parent().unwrap().join("whole");
    let split = p.parent().unwrap().join("split");
    let o = batch(&p, &whole, &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = batch(&p, &split, &["--shard", "1/2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let first: Vec<(String, String)> = status(&split);
    assert_eq!(
        first,
        [
            ("day1/run1".into(), "ok".into()),
            ("day1/run2".into(), "pending".into()),
            ("day1/run3".into(), "ok".into()),
        ]
    );
    let o = batch(&p, &split, &["--shard", "2/2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(status(&split), status(&whole));
    for t in ["day1/run1", "day1/run2", "day1/run3"] {
        for f in ["positions.csv", "states.csv"] {
            assert_eq!(
                std::fs::read(whole.join(t).join(f)).unwrap(),
                std::fs::read(split.join(t).join(f)).unwrap(),
                "{t}/{f}"
            );
        }
    }
    // The table's columns other than the times agree too.
    let strip = |rs: Vec<csv::StringRecord>| -> Vec<Vec<String>> {
        rs.iter()
            .map(|r| {
                r.iter()
                    .enumerate()
                    .filter(|(i, _)| *i != 6)
                    .map(|(_, v)| v.to_string())
                    .collect()
            })
            .collect()
    };
    assert_eq!(strip(rows(&split)), strip(rows(&whole)));
    let e = batch(&p, &split, &["--shard", "3/2"]);
    assert!(String::from_utf8_lossy(&e.stderr).contains("--shard"));
}
