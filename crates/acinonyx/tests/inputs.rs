//! The same trial from three input layouts gives the same bits: lily (real data) as DeepLabCut HDF5 files with
//! an AcinoSet scene, as SLEAP analysis files (written by h5py from the DeepLabCut points) and as an Anipose
//! trial (calibration.toml in mm + pose-2d/, no metadata.json). The copies are made in a temporary folder.
//!
//! calibration.toml stores rotations as Rodrigues vectors, so its R differs from the scene JSON's in the last
//! bits: all three copies use the scene as read back from the calibration.toml they share (the AcinoSet and
//! SLEAP copies get it as a scene JSON), and the difference to the original scene is printed.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use acinonyx::{load_trial, reconstruct, CalibrationUnits, ReconstructOptions};
use serde_json::json;

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

/// The test venv's Python (`.ci/venv.sh`), or `None` with the reason printed.
fn venv_python() -> Option<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let o = Command::new("bash")
        .arg(root.join(".ci/venv.sh"))
        .current_dir(&root)
        .output()
        .ok()?;
    if !o.status.success() {
        eprintln!(
            "SKIPPED (SLEAP part): .ci/venv.sh failed: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        return None;
    }
    let out = String::from_utf8_lossy(&o.stdout);
    let py = Path::new(out.lines().last().unwrap_or("").trim()).join("bin/python");
    if !py.is_file() {
        eprintln!("SKIPPED (SLEAP part): no Python in the venv `.ci/venv.sh` printed");
    }
    py.is_file().then_some(py)
}

/// A scene as AcinoSet's scene JSON (the numbers print in their shortest round-trip form).
fn scene_json(scene: &acinonyx_io::Scene) -> String {
    let cams: Vec<_> = scene
        .cameras
        .iter()
        .map(|c| {
            json!({"k": c.k, "d": c.d.iter().map(|v| [v]).collect::<Vec<_>>(), "r": c.r,
                   "t": c.t.iter().map(|v| [v]).collect::<Vec<_>>()})
        })
        .collect();
    json!({"camera_resolution": scene.resolution, "cameras": cams}).to_string()
}

/// SLEAP analysis files from DeepLabCut detections: one track; frame axis 0..=last (frames before the first
/// unoccupied); every body part a node.
const SLEAP_WRITER: &str = r#"
import json, sys
import numpy as np, h5py
for f in json.load(sys.stdin):
    n_frames, nodes = f["n_frames"], f["nodes"]
    tracks = np.full((1, 2, len(nodes), n_frames), np.nan)
    scores = np.full((1, len(nodes), n_frames), np.nan)
    occ = np.zeros((n_frames, 1), dtype=np.uint8)
    for frame, row in zip(f["frames"], f["points"]):
        occ[frame, 0] = 1
        for n, p in enumerate(row):
            if p is not None:
                tracks[0, 0, n, frame], tracks[0, 1, n, frame], scores[0, n, frame] = p
    with h5py.File(f["path"], "w") as h:
        h.create_dataset("tracks", data=tracks)
        h.create_dataset("point_scores", data=scores)
        h.create_dataset("track_occupancy", data=occ)
        h.create_dataset("node_names", data=np.array([s.encode() for s in nodes], dtype="S"))
        h.create_dataset("track_names", data=np.array([b"track_0"], dtype="S"))
"#;

fn write_sleap(py: &Path, dlc: &[(PathBuf, acinonyx_io::Detections2d)]) {
    let files: Vec<_> = dlc
        .iter()
        .map(|(path, d)| {
            let points: Vec<Vec<Option<[f64; 3]>>> = d
                .points
                .iter()
                .map(|row| {
                    row.iter()
                        .map(|p| {
                            p.map(|p| [p.x, p.y, p.likelihood.expect("DeepLabCut likelihoods")])
                        })
                        .collect()
                })
                .collect();
            json!({"path": path, "nodes": d.bodyparts, "frames": d.frames,
                   "n_frames": d.frames.last().unwrap() + 1, "points": points})
        })
        .collect();
    let mut child = Command::new(py)
        .arg("-c")
        .arg(SLEAP_WRITER)
        .stdin(Stdio::piped())
        .spawn()
        .unwrap();
    use std::io::Write;
    child
        .stdin
        .take()
        .unwrap()
        .write_all(json!(files).to_string().as_bytes())
        .unwrap();
    assert!(child.wait().unwrap().success(), "h5py failed");
}

fn run(trial: &Path, opts: &ReconstructOptions) -> acinonyx::Reconstruction {
    let t = load_trial(trial, opts).unwrap_or_else(|e| panic!("{}: {e:#}", trial.display()));
    reconstruct(&t, opts, &mut |_| {}).unwrap()
}

/// Positions as bits, for an exact comparison.
fn bits(r: &acinonyx::Reconstruction) -> Vec<Vec<Option<[u64; 3]>>> {
    r.positions
        .iter()
        .map(|row| row.iter().map(|p| p.map(|p| p.map(f64::to_bits))).collect())
        .collect()
}

#[test]
#[ignore = "real data: needs ../shared/data/lily (or ACINONYX_DATA)"]
fn lily_from_dlc_sleap_and_anipose_gives_bit_identical_positions() {
    let lily = data_dir().join("lily");
    assert!(lily.is_dir(), "{} missing", lily.display());
    let tmp = tempfile::tempdir().unwrap();
    let names: Vec<String> = (1..=6).map(|k| format!("cam{k}")).collect();

    // The calibration.toml (in mm, the default), and the scene it reads back as.
    let original =
        acinonyx_io::read_scene(lily.join("extrinsic_calib/6_cam_scene_sba.json")).unwrap();
    let named = acinonyx_io::Scene {
        names: Some(names.clone()),
        ..original.clone()
    };
    let toml = acinonyx_io::write_calibration(&named, CalibrationUnits::Mm);
    let anipose = tmp.path().join("anipose");
    std::fs::create_dir_all(anipose.join("pose-2d")).unwrap();
    std::fs::write(anipose.join("calibration.toml"), &toml).unwrap();
    let via_toml =
        acinonyx_io::read_calibration(anipose.join("calibration.toml"), CalibrationUnits::Mm)
            .unwrap();
    let worst = original
        .cameras
        .iter()
        .zip(&via_toml.cameras)
        .flat_map(|(a, b)| {
            (0..9)
                .map(move |i| (a.r[i / 3][i % 3] - b.r[i / 3][i % 3]).abs())
                .chain((0..3).map(move |i| (a.t[i] - b.t[i]).abs()))
        })
        .fold(0.0f64, f64::max);
    eprintln!("calibration.toml round trip: largest |ΔR|, |Δt| = {worst:e}");
    assert!(worst < 1e-12, "{worst}");

    // AcinoSet copy: DeepLabCut .h5 files and the scene as JSON.
    let acinoset = tmp.path().join("acinoset");
    let sleap = tmp.path().join("sleap-trial");
    for t in [&acinoset, &sleap] {
        std::fs::create_dir_all(t.join("extrinsic_calib")).unwrap();
        std::fs::write(
            t.join("extrinsic_calib/6_cam_scene_sba.json"),
            scene_json(&via_toml),
        )
        .unwrap();
        std::fs::copy(lily.join("metadata.json"), t.join("metadata.json")).unwrap();
    }
    std::fs::create_dir_all(acinoset.join("dlc")).unwrap();
    std::fs::create_dir_all(sleap.join("sleap")).unwrap();
    let mut dlc = vec![];
    for n in &names {
        let h5 = lily.join(format!("dlc/{n}.h5"));
        std::fs::copy(&h5, acinoset.join(format!("dlc/{n}.h5"))).unwrap();
        std::fs::copy(&h5, anipose.join(format!("pose-2d/{n}.h5"))).unwrap();
        dlc.push((
            sleap.join(format!("sleap/{n}.analysis.h5")),
            acinonyx_io::read_dlc_h5(&h5).unwrap(),
        ));
    }

    let opts = ReconstructOptions {
        fps: Some(120.0),
        skeleton: Some("acinoset".into()),
        animal: Some("lily".into()),
        ..Default::default()
    };
    let from_dlc = run(&acinoset, &opts);
    let from_anipose = run(&anipose, &opts);
    assert_eq!(from_dlc.cameras, names);
    assert_eq!(from_anipose.cameras, names);
    assert_eq!(from_dlc.frames, from_anipose.frames);
    assert!(
        bits(&from_dlc) == bits(&from_anipose),
        "DLC and Anipose differ"
    );
    assert_eq!(from_dlc.states, from_anipose.states);
    eprintln!(
        "DLC = Anipose: {} frames, {} markers, bit-identical",
        from_dlc.frames.len(),
        from_dlc.markers.len()
    );
    let from_original = run(&lily, &opts);
    let dmax = from_original
        .positions
        .iter()
        .flatten()
        .zip(from_dlc.positions.iter().flatten())
        .filter_map(|(a, b)| Some((a.as_ref()?, b.as_ref()?)))
        .flat_map(|(a, b)| (0..3).map(move |i| (a[i] - b[i]).abs()))
        .fold(0.0f64, f64::max);
    eprintln!(
        "original scene vs its calibration.toml round trip: largest position difference {dmax:e} m"
    );

    let Some(py) = venv_python() else { return };
    write_sleap(&py, &dlc);
    let from_sleap = run(&sleap, &opts);
    assert_eq!(from_sleap.frames, from_dlc.frames);
    assert!(bits(&from_dlc) == bits(&from_sleap), "DLC and SLEAP differ");
    assert_eq!(from_dlc.states, from_sleap.states);
    eprintln!("DLC = SLEAP: bit-identical");
}
