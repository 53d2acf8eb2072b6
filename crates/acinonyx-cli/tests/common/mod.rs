//! Shared by the CLI tests: a reconstruction run in a child process with a given rayon thread count, and
//! its result files in a form that can be compared bit for bit.

use std::path::Path;
use std::process::Command;

/// What a reconstruction wrote, for bit-for-bit comparison: every result file's bytes (the CSVs print
/// the shortest round-trip form of each number, so equal text is equal bits) and `summary.json` without
/// its wall-clock timings.
#[derive(Debug, PartialEq)]
pub struct Outputs {
    /// (file name, contents) of every file but `summary.json`, sorted by name.
    pub files: Vec<(String, Vec<u8>)>,
    /// `summary.json` without the keys that hold times (`*_seconds`, `solver_timing`'s seconds).
    pub summary: serde_json::Value,
}

/// Drops wall-clock times from a summary: keys containing `seconds`, and the non-integer entries of
/// `solver_timing` (its factorisation count stays).
pub fn without_timings(v: &mut serde_json::Value) {
    if let Some(map) = v.as_object_mut() {
        map.retain(|k, _| !k.contains("seconds"));
        if let Some(t) = map.get_mut("solver_timing").and_then(|t| t.as_object_mut()) {
            t.retain(|_, x| x.is_u64());
        }
        map.values_mut().for_each(without_timings);
    }
}

/// Runs `acinonyx reconstruct <trial> --out <out> --no-plots <extra>` with `RAYON_NUM_THREADS=threads`
/// and returns what it wrote (removing `out` afterwards).
pub fn reconstruct_with_threads(
    trial: &Path,
    out: &Path,
    extra: &[&str],
    threads: usize,
) -> Outputs {
    let _ = std::fs::remove_dir_all(out);
    let o = Command::new(env!("CARGO_BIN_EXE_acinonyx"))
        .arg("reconstruct")
        .arg(trial)
        .arg("--out")
        .arg(out)
        .arg("--no-plots")
        .args(extra)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output()
        .expect("the binary runs");
    assert!(
        o.status.success(),
        "reconstruct {} {extra:?} with {threads} threads failed: {}",
        trial.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    let mut files = Vec::new();
    let mut summary = None;
    for e in std::fs::read_dir(out).unwrap() {
        let e = e.unwrap();
        let name = e.file_name().to_string_lossy().into_owned();
        let bytes = std::fs::read(e.path()).unwrap();
        if name == "summary.json" {
            let mut v: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
            without_timings(&mut v);
            summary = Some(v);
        } else if name == "report.html" {
            // The page embeds the summary: compare its data without the timings.
            let page = String::from_utf8(bytes).unwrap();
            let tag = "<script id=\"data\" type=\"application/json\">";
            let start = page.find(tag).expect("report.html holds its data") + tag.len();
            let end = start + page[start..].find("</script>").unwrap();
            let mut v: serde_json::Value = serde_json::from_str(&page[start..end]).unwrap();
            without_timings(&mut v);
            let rest = format!("{}{}", &page[..start], &page[end..]);
            files.push((
                name,
                [rest.into_bytes(), v.to_string().into_bytes()].concat(),
            ));
        } else {
            files.push((name, bytes));
        }
    }
    files.sort();
    std::fs::remove_dir_all(out).ok();
    Outputs {
        files,
        summary: summary.expect("summary.json written"),
    }
}

/// JSON paths at which `a` and `b` differ.
fn json_differences(
    a: &serde_json::Value,
    b: &serde_json::Value,
    path: &str,
    out: &mut Vec<String>,
) {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for k in x.keys().chain(y.keys().filter(|k| !x.contains_key(*k))) {
                let null = Value::Null;
                let (u, v) = (x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null));
                json_differences(u, v, &format!("{path}/{k}"), out);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (u, v)) in x.iter().zip(y).enumerate() {
                json_differences(u, v, &format!("{path}/{i}"), out);
            }
        }
        _ if a != b => out.push(format!("{path}: {a} vs {b}")),
        _ => {}
    }
}

/// Runs the reconstruction with 1, 2, 3 and 4 threads; returns every difference from the 1-thread
/// result (files that differ, summary entries that differ), empty when all are bit-identical.
pub fn differences_across_thread_counts(trial: &Path, out: &Path, extra: &[&str]) -> Vec<String> {
    let one = reconstruct_with_threads(trial, out, extra, 1);
    assert!(
        one.files.iter().any(|(n, _)| n == "positions.csv"),
        "{:?}",
        one.files.iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let mut diffs = Vec::new();
    for threads in [2, 3, 4] {
        let other = reconstruct_with_threads(trial, out, extra, threads);
        let names = |o: &Outputs| o.files.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
        if names(&one) != names(&other) {
            diffs.push(format!(
                "{extra:?}, 1 vs {threads} threads: files {:?} vs {:?}",
                names(&one),
                names(&other)
            ));
        }
        for ((name, a), (_, b)) in one.files.iter().zip(&other.files) {
            if a != b {
                diffs.push(format!("{extra:?}, 1 vs {threads} threads: {name} differs"));
            }
        }
        let mut d = Vec::new();
        json_differences(&one.summary, &other.summary, "summary.json", &mut d);
        diffs.extend(
            d.into_iter()
                .take(5)
                .map(|d| format!("{extra:?}, 1 vs {threads} threads: {d}")),
        );
    }
    diffs
}
