//! The memory rule, measured on the binary: whatever the input, `acinonyx reconstruct` peaks at no more than
//! 64 MB + 20 × the input's size on disk — stray frame numbers, absurd `--start/--end`, an HDF5 file whose
//! declared row count is mutated, and ordinary trials alike. Peak = the child's maximum resident set size
//! (`wait4`'s `ru_maxrss`, the kernel's high-water mark of the process). A memory bound, not a timing.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// Runs the binary with `args`; returns (exit code, stderr, peak RSS in bytes). One child at a time: the
/// kernel's high-water mark of a spawned process also counts the spawning process's resident pages at the
/// moment of the spawn (a few MB for this test), so the measure is an upper bound, and children spawned
/// while another runs would be charged more.
// The child is reaped by `wait4` (for its resource usage), not by `Child::wait`.
#[allow(clippy::zombie_processes)]
fn run_measured(args: &[&str]) -> (i32, String, u64) {
    static ONE: std::sync::Mutex<()> = std::sync::Mutex::new(());
    let _one = ONE.lock().unwrap_or_else(|e| e.into_inner());
    let child = Command::new(env!("CARGO_BIN_EXE_acinonyx"))
        .args(args)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary runs");
    let pid = child.id() as libc::pid_t;
    let mut stderr = child.stderr.expect("piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut stderr, &mut s).ok();
        s
    });
    let mut status = 0;
    // SAFETY: an all-zero rusage is a valid value for wait4 to fill.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our own child, not yet waited for; the pointers are valid for the call.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4 failed");
    let code = if libc::WIFEXITED(status) {
        libc::WEXITSTATUS(status)
    } else {
        -1
    };
    (code, reader.join().unwrap(), usage.ru_maxrss as u64 * 1024)
}

fn dir_size(p: &Path) -> u64 {
    std::fs::read_dir(p)
        .unwrap()
        .map(|e| {
            let e = e.unwrap();
            if e.file_type().unwrap().is_dir() {
                dir_size(&e.path())
            } else {
                e.metadata().unwrap().len()
            }
        })
        .sum()
}

fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("acinonyx-memory-tests")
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

/// Asserts the rule for one run; returns (exit code, stderr).
#[track_caller]
fn check(what: &str, trial: &Path, extra: &[&str], out: &Path) -> (i32, String) {
    let mut args = vec![
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ];
    args.extend_from_slice(extra);
    let (code, stderr, peak) = run_measured(&args);
    let size = dir_size(trial);
    let bound = 64_000_000 + 20 * size;
    eprintln!(
        "{what}: exit {code}, peak {:.1} MB, input {:.1} kB, bound {:.1} MB",
        peak as f64 / 1e6,
        size as f64 / 1e3,
        bound as f64 / 1e6
    );
    assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    assert!(
        code == 0 || code == 1,
        "{what}: exit {code} (abort?): {stderr}"
    );
    assert!(
        peak <= bound,
        "{what}: peak {peak} B > {bound} B for {size} B of input"
    );
    (code, stderr)
}

/// The demo's synthetic trial (6 cameras, 40 frames), written once.
fn demo_trial() -> PathBuf {
    static T: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let d = scratch("demo");
        let (code, e, _) = run_measured(&["demo", "--out", d.to_str().unwrap(), "--frames", "40"]);
        assert_eq!(code, 0, "{e}");
        d.join("trial")
    })
    .clone()
}

#[test]
fn stray_frame_numbers_do_not_set_the_memory() {
    for stray in ["2000000000", "9223372036854775807", "100000"] {
        let d = scratch(&format!("stray-{stray}"));
        let t = d.join("trial");
        copy_dir(&demo_trial(), &t);
        let csv = t.join("points2d/cam2.csv");
        let mut text = std::fs::read_to_string(&csv).unwrap();
        text += &format!("{stray},nose,100,200,0.9\n");
        std::fs::write(&csv, text).unwrap();
        let (code, e) = check(&format!("stray frame {stray}"), &t, &[], &d.join("out"));
        assert_eq!(code, 1, "a stray frame must be an error: {e}");
        assert!(e.contains(stray) && e.contains("--start"), "{e}");
        // Reconstructing one side works within the bound too.
        let (code, e) = check(
            "one side",
            &t,
            &["--end", "1039", "--method", "tri"],
            &d.join("out2"),
        );
        assert_eq!(code, 0, "{e}");
    }
}

#[test]
fn absurd_frame_ranges_are_clamped_to_the_data() {
    let d = scratch("ranges");
    for (i, range) in [["-2000000000", "2000000000"], ["0", "200000"]]
        .iter()
        .enumerate()
    {
        let (s, e) = (
            format!("--start={}", range[0]),
            format!("--end={}", range[1]),
        );
        let (code, e) = check(
            &format!("{s} {e}"),
            &demo_trial(),
            &[s.as_str(), e.as_str(), "--max-iterations", "3"],
            &d.join(format!("out{i}")),
        );
        assert_eq!(code, 0, "{e}");
    }
}

#[test]
fn a_mutated_hdf5_row_count_does_not_set_the_memory() {
    let d = scratch("h5");
    let t = d.join("trial");
    copy_dir(&demo_trial(), &t);
    std::fs::remove_dir_all(t.join("points2d")).unwrap();
    std::fs::create_dir_all(t.join("dlc")).unwrap();
    let fixture =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../acinonyx-io/tests/fixtures/single.h5");
    let bytes = std::fs::read(fixture).unwrap();
    // The table's row count (5) set to 8 000 000 wherever it is stored.
    let five = 5u64.to_le_bytes();
    let mut b = bytes.clone();
    for i in 0..b.len() - 8 {
        if b[i..i + 8] == five {
            b[i..i + 8].copy_from_slice(&8_000_000u64.to_le_bytes());
        }
    }
    std::fs::write(t.join("dlc/cam1.h5"), &b).unwrap();
    std::fs::write(t.join("dlc/cam2.h5"), &bytes).unwrap();
    let (code, e) = check(
        "HDF5 rows 8 000 000",
        &t,
        &["--cameras", "cam1,cam2"],
        &d.join("out"),
    );
    assert_eq!(code, 1, "{e}");
    assert!(e.contains("cam1.h5"), "{e}");
}

#[test]
fn an_ordinary_trial_is_within_the_rule() {
    let d = scratch("ordinary");
    let (code, e) = check("demo trial, FTE", &demo_trial(), &[], &d.join("out"));
    assert_eq!(code, 0, "{e}");
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn the_real_trials_are_within_the_rule() {
    let data = std::env::var("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|_| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    let d = scratch("real");
    let lily = data.join("lily");
    let (code, e) = check("lily", &lily, &[], &d.join("lily"));
    assert_eq!(code, 0, "{e}");
    for t in std::fs::read_dir(data.join("testset")).unwrap() {
        let t = t.unwrap().path();
        if t.join("metadata.json").is_file() {
            let name = t.file_name().unwrap().to_string_lossy().into_owned();
            let (code, e) = check(&name, &t, &[], &d.join(&name));
            assert_eq!(code, 0, "{e}");
        }
    }
}
