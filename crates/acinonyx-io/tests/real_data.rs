//! Tests on the shared real data (`ACINONYX_DATA` or `../shared/data`); run with `cargo test -- --ignored`.

use std::path::PathBuf;

use acinonyx_io::*;

fn data() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

const ACINOSET_MARKERS: [&str; 20] = [
    "nose",
    "r_eye",
    "l_eye",
    "neck_base",
    "spine",
    "tail_base",
    "tail1",
    "tail2",
    "r_shoulder",
    "r_front_knee",
    "r_front_ankle",
    "l_shoulder",
    "l_front_knee",
    "l_front_ankle",
    "r_hip",
    "r_back_knee",
    "r_back_ankle",
    "l_hip",
    "l_back_knee",
    "l_back_ankle",
];

fn testset_trials() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(data().join("testset"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.join("metadata.json").is_file())
        .collect();
    v.sort();
    assert_eq!(v.len(), 4, "{v:?}");
    v
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn lily_csv_and_h5_agree() {
    for c in 1..=6 {
        let dir = data().join("lily/dlc");
        let csv = read_dlc_csv(dir.join(format!("cam{c}.csv"))).unwrap();
        let h5 = read_dlc_h5(dir.join(format!("cam{c}.h5"))).unwrap();
        assert_eq!(csv.bodyparts.len(), 25);
        assert!(csv.bodyparts.iter().any(|b| b == "lure"));
        assert_eq!(csv.frames, (80..=179).collect::<Vec<_>>());
        assert_eq!(h5.bodyparts, csv.bodyparts);
        assert_eq!(h5.frames, csv.frames);
        // The shared h5 files hold the same truncated values as the CSVs (0.01 px, likelihood 0.001): the
        // decimal CSV text and the stored f64 must parse to the identical double.
        let mut n = 0;
        for (rc, rh) in csv.points.iter().zip(&h5.points) {
            for (a, b) in rc.iter().zip(rh) {
                assert_eq!(a, b, "cam{c}");
                if let Some(p) = a {
                    assert!(p.likelihood.is_some());
                    assert!(
                        (p.x * 100.0 - (p.x * 100.0).round()).abs() < 1e-6,
                        "x truncated to 0.01 px"
                    );
                    n += 1;
                }
            }
        }
        assert!(n > 0);
        let track = h5.select_markers(&ACINOSET_MARKERS).unwrap();
        assert_eq!(track.markers.len(), 20);
        assert_eq!(track.frames.len(), 100);
        assert_eq!(read_detections(dir.join(format!("cam{c}.h5"))).unwrap(), h5);
        assert_eq!(
            read_detections(dir.join(format!("cam{c}.csv"))).unwrap(),
            csv
        );
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn lily_trial_loads() {
    let t = load_trial(data().join("lily"), &TrialOptions::default()).unwrap();
    assert_eq!(t.cameras, ["cam1", "cam2", "cam3", "cam4", "cam5", "cam6"]);
    assert_eq!(t.frame_range(), (80, 179));
    assert_eq!(t.metadata.frame_range(), Some((80, 179)));
    assert_eq!(t.metadata.fps, Some(120.0));
    assert!(t
        .detections
        .iter()
        .all(|d| d.source.extension().unwrap() == "h5"));
    assert_eq!(t.scene.resolution, [2704, 1520]);
    // AcinoSet convention: camera 1 at the origin looking along world +y.
    assert_eq!(
        t.scene_camera(0).r,
        [[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]
    );
    assert_eq!(t.scene_camera(0).t, [0.0; 3]);
    let csv = TrialOptions {
        prefer: DlcPreference::Csv,
        ..Default::default()
    };
    let tc = load_trial(data().join("lily"), &csv).unwrap();
    assert!(tc
        .detections
        .iter()
        .all(|d| d.source.extension().unwrap() == "csv"));
    for (a, b) in t.detections.iter().zip(&tc.detections) {
        assert_eq!(a.points, b.points);
    }
    let cut = t.cut(100, 109).unwrap();
    assert_eq!(cut.frame_range(), (100, 109));
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn testset_trials_load() {
    let mut total_missing = 0;
    for dir in testset_trials() {
        let t = load_trial(&dir, &TrialOptions::default()).unwrap();
        let name = dir.file_name().unwrap().to_string_lossy().into_owned();
        assert_eq!(t.cameras.len(), 6, "{name}");
        assert_eq!(t.scene_index, [0, 1, 2, 3, 4, 5]);
        assert_eq!(Some(t.frame_range()), t.metadata.frame_range(), "{name}");
        assert_eq!(t.metadata.skeleton.as_deref(), Some("cheetah-24"));
        assert!(t.metadata.fps == Some(90.0) || t.metadata.fps == Some(120.0));
        assert_eq!(Some(t.scene.resolution), t.metadata.image_size);
        let mono = t.metadata.monocular_camera.as_deref().unwrap();
        assert!(t.cameras.iter().any(|c| c == mono));
        let n = t.metadata.n_frames.unwrap();
        for det in &t.detections {
            assert_eq!(det.bodyparts.len(), 24, "{name}");
            assert_eq!(det.frames.len(), n);
            assert!(det
                .points
                .iter()
                .flatten()
                .flatten()
                .all(|p| p.likelihood.is_none()));
            total_missing += n * 24 - det.n_present();
            det.select_markers(&ACINOSET_MARKERS).unwrap();
        }
        assert!(t.detections[0].select_markers(&["lure"]).is_err());
    }
    // README: 88 empty rows in 2019_03_09_jules_flick1, none elsewhere.
    assert_eq!(total_missing, 88);
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn all_scenes_read() {
    let mut paths = vec![data().join("lily/extrinsic_calib/6_cam_scene_sba.json")];
    for dir in testset_trials() {
        let p = find_scene(&dir, Some(6)).unwrap();
        assert_eq!(p, dir.join("extrinsic_calib/6_cam_scene_sba.json"));
        paths.push(p);
    }
    for p in paths {
        let s = read_scene(&p).unwrap();
        assert_eq!(s.cameras.len(), 6, "{p:?}");
        for c in &s.cameras {
            assert_eq!(c.d.len(), 4);
            assert!(c.k[0][0] > 500.0 && c.k[0][2] > 0.0);
        }
    }
}

/// Truncated prefixes of real files must give an error (or, for CSV cut at a row boundary / inside the last
/// number, a consistent prefix of the data), never a panic.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn truncated_real_files_never_panic() {
    let tmp = tempfile::tempdir().unwrap();
    let check_csv =
        |src: PathBuf, read: fn(&std::path::Path) -> Result<Detections2d>, step: usize| {
            let bytes = std::fs::read(&src).unwrap();
            let full = read(&src).unwrap();
            let p = tmp.path().join(src.file_name().unwrap());
            let (mut n_ok, mut n_err) = (0, 0);
            for len in (0..bytes.len())
                .step_by(step)
                .chain(bytes.len() - 40..bytes.len())
            {
                std::fs::write(&p, &bytes[..len]).unwrap();
                match read(&p) {
                    Err(e) => {
                        assert!(e.to_string().contains(&*p.to_string_lossy()), "{e}");
                        n_err += 1;
                    }
                    Ok(d) => {
                        // A cut at a row boundary or inside the last number is a valid shorter file: every frame
                        // but the last must match the full file (body parts in the file order, as far as read).
                        let (k, nb) = (d.frames.len(), d.bodyparts.len());
                        assert!(k >= 1 && k <= full.frames.len());
                        assert_eq!(d.bodyparts[..], full.bodyparts[..nb]);
                        assert_eq!(d.frames[..], full.frames[..k]);
                        for (a, b) in d.points[..k - 1].iter().zip(&full.points) {
                            assert_eq!(a[..], b[..nb]);
                        }
                        n_ok += 1;
                    }
                }
            }
            assert!(n_err > 0 && n_ok > 0, "{src:?}: {n_ok} ok, {n_err} errors");
        };
    check_csv(data().join("lily/dlc/cam1.csv"), |p| read_dlc_csv(p), 97);
    check_csv(
        data().join("testset/2019_03_09_jules_flick1/points2d/cam2.csv"),
        |p| read_points_csv(p),
        53,
    );

    for name in ["cam1.h5", "cam4.h5"] {
        let bytes = std::fs::read(data().join("lily/dlc").join(name)).unwrap();
        let p = tmp.path().join(name);
        for len in (0..bytes.len())
            .step_by(211)
            .chain(bytes.len() - 64..bytes.len())
        {
            std::fs::write(&p, &bytes[..len]).unwrap();
            let r = read_dlc_h5(&p);
            assert!(
                r.is_err(),
                "{name} truncated to {len} of {} bytes read without error",
                bytes.len()
            );
            assert!(r.unwrap_err().to_string().contains(name));
        }
    }

    let scene = std::fs::read(data().join("lily/extrinsic_calib/6_cam_scene_sba.json")).unwrap();
    let p = tmp.path().join("6_cam_scene_sba.json");
    for len in (0..scene.len()).step_by(29) {
        std::fs::write(&p, &scene[..len]).unwrap();
        assert!(read_scene(&p).is_err());
    }
}
