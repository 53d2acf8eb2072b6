//! Scaling benchmark (plain timing, not a test): whole `reconstruct` wall time and peak memory on
//! synthetic 6-camera trials of 100 and 1000 frames, each size measured in a fresh child process (the
//! benchmark re-executes itself with `--child N`) so that the peak resident set (VmHWM) is per size.
//! Then, when the real data is present, end to end through the CLI binary: `lily` (all frames, and
//! frames 100–109) and the test set's dev trials monocular on the paper's camera, without and with a
//! prior the CLI trains first. Prints markdown tables.
//!
//! Run: `cargo bench -p acinonyx-fte --bench scaling` (build the CLI first, `cargo build --release -p
//! acinonyx-cli`, or point `ACINONYX_BIN` at it, for the real-data rows).

#[path = "../tests/common/mod.rs"]
mod common;

use acinonyx_eval::{metrics, Trajectory};
use acinonyx_fte::{reconstruct, Options};
use common::{trial, Synth};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

/// Walking speed of the benchmark trials (m/s): the 1000-frame path (8.3 s) stays inside the ring.
const SPEED: f64 = 1.2;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Peak resident set size of this process (kB), from /proc/self/status.
fn vm_hwm_kb() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
}

/// Child mode: time `runs` reconstructions of an `n`-frame trial; print one machine-readable line.
fn child(n: usize, runs: usize) {
    let (input, truth) = trial(Synth {
        frames: n,
        cameras: 6,
        speed: SPEED,
        noise_px: 2.0,
        seed: 9,
    });
    let mut times = vec![];
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        let sol = reconstruct(&input, &Options::default(), |_| {}).expect("reconstruct");
        times.push(t.elapsed().as_secs_f64());
        last = Some(sol);
    }
    let sol = last.unwrap();
    let names: Vec<String> = input
        .skeleton
        .marker_names()
        .iter()
        .map(|s| s.to_string())
        .collect();
    let m = metrics(
        &Trajectory::new(input.frames.clone(), names.clone(), truth),
        &Trajectory::new(input.frames.clone(), names, sol.positions),
    )
    .expect("metrics");
    println!(
        "RESULT {n} {} {} {} {:.1} {:.1} {:?}",
        median(&mut times),
        vm_hwm_kb().unwrap_or(0),
        sol.summary.iterations,
        m.mpe_mm.unwrap_or(f64::NAN),
        m.mpjpe_mm.unwrap_or(f64::NAN),
        sol.summary.termination
    );
}

struct Row {
    n: usize,
    seconds: f64,
    peak_mb: f64,
    iterations: String,
    mpe: String,
    mpjpe: String,
    stop: String,
}

fn run_child(n: usize, runs: usize) -> Row {
    let exe = std::env::current_exe().expect("own path");
    let out = Command::new(exe)
        .args(["--child", &n.to_string(), &runs.to_string()])
        .output()
        .expect("child runs");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.starts_with("RESULT "))
        .unwrap_or_else(|| {
            panic!(
                "child for {n} frames failed: {}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let f: Vec<&str> = line.splitn(8, ' ').collect();
    Row {
        n,
        seconds: f[2].parse().unwrap(),
        peak_mb: f[3].parse::<f64>().unwrap() / 1024.0,
        iterations: f[4].into(),
        mpe: f[5].into(),
        mpjpe: f[6].into(),
        stop: f[7].into(),
    }
}

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

/// The CLI binary: `ACINONYX_BIN`, else `acinonyx` next to this benchmark's `deps/` folder.
fn cli_binary() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ACINONYX_BIN") {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    let p = exe.parent()?.parent()?.join("acinonyx");
    p.is_file().then_some(p)
}

/// `runs` runs of `acinonyx reconstruct dir --no-plots extra…`: their wall times (s) and the last
/// run's summary.json.
fn cli_runs(
    bin: &Path,
    dir: &Path,
    label: &str,
    extra: &[&str],
    runs: usize,
) -> (Vec<f64>, serde_json::Value) {
    let mut walls = vec![];
    let mut summary = serde_json::Value::Null;
    for i in 0..runs {
        let out =
            std::env::temp_dir().join(format!("acinonyx-bench-cli-{}-{i}", std::process::id()));
        let t = Instant::now();
        let o = Command::new(bin)
            .arg("reconstruct")
            .arg(dir)
            .arg("--out")
            .arg(&out)
            .args(["--no-plots"])
            .args(extra)
            .output()
            .expect("CLI runs");
        walls.push(t.elapsed().as_secs_f64());
        assert!(
            o.status.success(),
            "{label}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        summary = serde_json::from_str(
            &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
        )
        .expect("JSON");
        let _ = std::fs::remove_dir_all(&out);
    }
    (walls, summary)
}

fn num(v: &serde_json::Value) -> String {
    v.as_f64().map_or("n/a".to_string(), |x| format!("{x:.3}"))
}

fn lily(bin: &Path, lily: &Path, label: &str, extra: &[&str]) {
    let (mut walls, summary) = cli_runs(bin, lily, label, extra, 3);
    println!(
        "| {label} | {} | {:.3} | {} | {} | {} | {} |",
        summary["frames"]["count"],
        median(&mut walls),
        num(&summary["total_seconds"]),
        num(&summary["acinoset_objective"]["total"]),
        num(&summary["reprojection_px"]["median"]),
        summary["iterations"]
    );
}

/// The test set's dev trials, monocular on the paper's camera, without and with a prior trained by the
/// CLI from the paper's training set: median and largest wall time of 5 runs each.
fn testset_monocular(bin: &Path, data: &Path) {
    let testset = data.join("testset");
    let trials = match acinonyx_eval::testset_trials(&testset) {
        Ok(t) => t,
        Err(e) => {
            println!("\ntest set: skipped ({e})");
            return;
        }
    };
    let prior =
        std::env::temp_dir().join(format!("acinonyx-bench-prior-{}.json", std::process::id()));
    let t = Instant::now();
    let o = Command::new(bin)
        .args(["prior", "train", "--data"])
        .arg(data.join("priors/dataset_full_pose.csv"))
        .arg("--out")
        .arg(&prior)
        .output()
        .expect("CLI runs");
    assert!(
        o.status.success(),
        "prior train: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    println!(
        "\ntest set, monocular on the paper's camera, through `{} reconstruct` (--no-plots), 5 runs each; prior trained in {:.2} s (target ≤ 5 s); targets ≤ 0.1 s per trial without, ≤ 0.15 s with the prior\n",
        bin.display(),
        t.elapsed().as_secs_f64()
    );
    println!("| trial | frames | prior | wall median (s) | wall max (s) | total_seconds | iterations |\n|---|---|---|---|---|---|---|");
    for dir in &trials {
        let meta: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(dir.join("metadata.json")).expect("metadata.json"),
        )
        .expect("JSON");
        let Some(cam) = meta["monocular_camera"].as_str() else {
            continue;
        };
        let name = dir
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned());
        for with_prior in [false, true] {
            let mut extra = vec!["--cameras", cam];
            if with_prior {
                extra.extend(["--prior", prior.to_str().expect("UTF-8 temp path")]);
            }
            let (mut walls, summary) = cli_runs(bin, dir, &name, &extra, 5);
            let max = walls.iter().cloned().fold(0.0, f64::max);
            println!(
                "| {name} | {} | {} | {:.3} | {max:.3} | {} | {} |",
                summary["frames"]["count"],
                if with_prior { "yes" } else { "no" },
                median(&mut walls),
                num(&summary["total_seconds"]),
                summary["iterations"]
            );
        }
    }
    let _ = std::fs::remove_file(&prior);
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("--child") {
        child(
            args[2].parse().expect("frame count"),
            args[3].parse().expect("runs"),
        );
        return;
    }
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!(
        "\nmachine: {cores} cores, load average at start {}",
        load.split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!("\nsynthetic 6-camera trials (AcinoSet skeleton, 120 Hz, 2 px noise, 10 % dropouts, 2 % confident outliers), whole reconstruct (initialisation + solve), median of runs in a fresh process per size\n");
    println!("| frames | runs | wall time (s) | peak memory (MB) | iterations | MPE (mm) | MPJPE (mm) | stop |\n|---|---|---|---|---|---|---|---|");
    let rows: Vec<(Row, usize)> = [(100, 5), (1000, 3)]
        .into_iter()
        .map(|(n, runs)| (run_child(n, runs), runs))
        .collect();
    for (r, runs) in &rows {
        println!(
            "| {} | {runs} | {:.3} | {:.1} | {} | {} | {} | {} |",
            r.n, r.seconds, r.peak_mb, r.iterations, r.mpe, r.mpjpe, r.stop
        );
    }
    let ratio = rows[1].0.seconds / rows[0].0.seconds;
    println!("\ntime ratio 1000/100 frames: {ratio:.2}× (target ≤ 12×); peak memory at 1000 frames {:.1} MB (target ≤ 500 MB)", rows[1].0.peak_mb);

    let lily_dir = data_dir().join("lily");
    if !lily_dir.is_dir() {
        println!("\nlily: skipped ({} not found)", lily_dir.display());
        return;
    }
    let Some(bin) = cli_binary() else {
        println!("\nlily: skipped (no CLI binary; run `cargo build --release -p acinonyx-cli` or set ACINONYX_BIN)");
        return;
    };
    println!("\nlily through `{} reconstruct` (6 cameras, --no-plots), median wall time of 3 runs; other columns from summary.json\n", bin.display());
    println!("| trial | frames | wall (s) | total_seconds | AcinoSet objective | reprojection median (px) | iterations |\n|---|---|---|---|---|---|---|");
    lily(&bin, &lily_dir, "lily, all frames", &[]);
    lily(
        &bin,
        &lily_dir,
        "lily 100–109",
        &["--start", "100", "--end", "109"],
    );
    testset_monocular(&bin, &data_dir());
    println!(
        "\nload average at end {}",
        std::fs::read_to_string("/proc/loadavg")
            .unwrap_or_default()
            .split_whitespace()
            .take(3)
            .collect::<Vec<_>>()
            .join(" ")
    );
}
