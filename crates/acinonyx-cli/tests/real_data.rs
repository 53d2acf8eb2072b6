//! Real-data regression checks of the targets (run by `.ci/run` with `-- --ignored`).

use std::path::PathBuf;
use std::process::Command;

fn data() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

fn run(args: &[&str]) -> String {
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

fn summary(dir: &std::path::Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn lily_ten_frames_beats_acinoset_objective_and_reprojection() {
    let out = std::env::temp_dir().join(format!("acinonyx-real-lily10-{}", std::process::id()));
    let lily = data().join("lily");
    run(&[
        "reconstruct",
        lily.to_str().unwrap(),
        "--start",
        "100",
        "--end",
        "109",
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    let s = summary(&out);
    let obj = s["acinoset_objective"]["total"].as_f64().unwrap();
    let med = s["reprojection_px"]["median"].as_f64().unwrap();
    assert!(
        obj <= 3428.503,
        "AcinoSet objective {obj} > AcinoSet's own 3428.503"
    );
    assert!(med <= 10.6, "median reprojection {med} px > 10.6");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn multiview_testset_trial_is_within_20_mm() {
    let out = std::env::temp_dir().join(format!("acinonyx-real-mv-{}", std::process::id()));
    let trial = data().join("testset/2017_09_02_top_phantom_run1_2");
    run(&[
        "reconstruct",
        trial.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--no-plots",
    ]);
    let reference = trial.join("reference/gt_multiview.json");
    let m: serde_json::Value = serde_json::from_str(&run(&[
        "evaluate",
        "--reference",
        reference.to_str().unwrap(),
        "--estimate",
        out.to_str().unwrap(),
        "--json",
    ]))
    .unwrap();
    let (mpe, mpjpe) = (
        m["mpe_mm"].as_f64().unwrap(),
        m["mpjpe_mm"].as_f64().unwrap(),
    );
    assert!(
        mpjpe <= 20.0 && mpe <= 25.0,
        "MPE {mpe} mm, MPJPE {mpjpe} mm"
    );
    std::fs::remove_dir_all(&out).ok();
}
