//! Shared by the real-data tests: where the data is and how the binary is run on it.

use std::path::PathBuf;
use std::process::Command;

/// The shared data folder: `ACINONYX_DATA`, else `../shared/data` beside the repository.
pub fn data() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

/// Runs `acinonyx` with `args`; panics with its stderr if it fails; returns its stdout.
pub fn run(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_acinonyx"))
        .args(args)
        .output()
        .expect("run acinonyx");
    assert!(
        out.status.success(),
        "acinonyx {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}
