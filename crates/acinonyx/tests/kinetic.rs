//! `import_kinetic` on a small synthetic force-plate trial: two known pinhole cameras, the published
//! positions a moving cloud of the 24 cheetah-24 markers, the reprojections exact. The converter must fit
//! both cameras (no calibration_recovered.json), write a trial that loads, and refuse broken rows.

use acinonyx::kinetic::{import_kinetic, CameraSource, KineticOptions};
use acinonyx_camera::rodrigues::rvec_to_matrix;
use std::fmt::Write as _;
use std::path::Path;

const N: usize = 8;

struct Cam {
    k: [f64; 4],
    d: [f64; 4],
    r: [[f64; 3]; 3],
    t: [f64; 3],
}

fn project(c: &Cam, x: [f64; 3]) -> [f64; 2] {
    let xc: [f64; 3] =
        std::array::from_fn(|i| (0..3).map(|j| c.r[i][j] * x[j]).sum::<f64>() + c.t[i]);
    let (a, b) = (xc[0] / xc[2], xc[1] / xc[2]);
    let r2 = a * a + b * b;
    let rad = 1.0 + c.d[0] * r2 + c.d[1] * r2 * r2;
    let xd = a * rad + 2.0 * c.d[2] * a * b + c.d[3] * (r2 + 2.0 * a * a);
    let yd = b * rad + c.d[2] * (r2 + 2.0 * b * b) + 2.0 * c.d[3] * a * b;
    [c.k[0] * xd + c.k[2], c.k[1] * yd + c.k[3]]
}

/// Writes the synthetic kinetic folder; returns the cameras.
fn write_trial(dir: &Path) -> Vec<Cam> {
    std::fs::create_dir_all(dir).unwrap();
    let cams = vec![
        Cam {
            k: [1075.0, 1076.0, 640.0, 280.0],
            d: [-0.03, 0.0, 0.0, 0.0],
            r: rvec_to_matrix([1.75, 0.05, -0.02]),
            t: [-1.0, 0.3, 4.5],
        },
        Cam {
            k: [1136.0, 1137.0, 640.0, 280.0],
            d: [-0.06, 0.01, 0.0, 0.0],
            r: rvec_to_matrix([1.6, -0.3, 0.25]),
            t: [0.2, 0.4, 5.0],
        },
    ];
    let markers = acinonyx_model::cheetah24("shiraz")
        .marker_names()
        .iter()
        .map(|s| s.to_string())
        .collect::<Vec<_>>();
    let start = 53;
    let positions: Vec<Vec<[f64; 3]>> = (0..N)
        .map(|f| {
            (0..markers.len())
                .map(|m| {
                    let (fm, ff) = (m as f64, f as f64);
                    [
                        0.1 * ff + 0.8 * (fm * 0.7).sin(),
                        0.25 * (fm * 1.3).cos(),
                        0.3 + 0.25 * (fm * 0.9 + ff * 0.2).sin(),
                    ]
                })
                .collect()
        })
        .collect();
    let json = serde_json::json!({"start_frame": start, "fps": 200.0, "n_frames": N, "positions": positions});
    std::fs::write(dir.join("kinematic_multiview.json"), json.to_string()).unwrap();
    let meta = serde_json::json!({"trial": "synthetic", "cheetah": "shiraz", "fps": 200.0,
        "camera_files_in_order": ["cam1", "cam2"], "sync_offsets": {"cam1": 0, "cam2": -7}});
    std::fs::write(dir.join("meta.json"), meta.to_string()).unwrap();
    let mut csv = String::from("camera,cam_index0,video_frame,fe0,marker,u_meas,v_meas,u_gt_reproj,v_gt_reproj,du_slack,dv_slack\n");
    for (c, cam) in cams.iter().enumerate() {
        let offset = [0, -7][c];
        for (f, row) in positions.iter().enumerate() {
            for (m, x) in row.iter().enumerate() {
                let uv = project(cam, *x);
                let vf = start + f as i64 - offset;
                if m == 3 {
                    writeln!(csv, "cam{},{c},{vf},{f},{},,,,,0,0", c + 1, markers[m]).unwrap();
                } else {
                    let meas = [uv[0] + 2.0, uv[1] - 1.0];
                    writeln!(
                        csv,
                        "cam{},{c},{vf},{f},{},{},{},{},{},0,0",
                        c + 1,
                        markers[m],
                        meas[0],
                        meas[1],
                        uv[0],
                        uv[1]
                    )
                    .unwrap();
                }
            }
        }
    }
    std::fs::write(dir.join("meas2d_recovered.csv"), csv).unwrap();
    cams
}

#[test]
fn a_synthetic_force_plate_trial_converts_with_its_cameras_recovered() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("kinetic");
    let cams = write_trial(&src);
    let out = tmp.path().join("trial");
    let imp = import_kinetic(&src, &out, &KineticOptions::default()).unwrap();
    assert_eq!(
        (imp.start_frame, imp.n_frames, imp.animal.as_str()),
        (53, N, "shiraz")
    );
    assert_eq!(imp.n_points, 2 * N * 23);
    for (c, cam) in imp.cameras.iter().zip(&cams) {
        assert_eq!(c.source, CameraSource::Fitted);
        assert!(c.rms_px < 1e-6, "{c:?}");
        assert!((c.focal_px[0] - cam.k[0]).abs() < 1e-3, "{c:?}");
        assert_eq!(c.size, [1280, 560]);
    }
    let scene =
        acinonyx_io::read_calibration(out.join("calibration.toml"), acinonyx::CalibrationUnits::Mm)
            .unwrap();
    for (s, cam) in scene.cameras.iter().zip(&cams) {
        for i in 0..3 {
            assert!((s.t[i] - cam.t[i]).abs() < 1e-6, "{:?} vs {:?}", s.t, cam.t);
        }
        assert_eq!(s.fisheye, Some(false));
    }
    // The trial loads as any other: cam2's rows are on the reference clock.
    let trial = acinonyx::load_trial(&out, &acinonyx::ReconstructOptions::default()).unwrap();
    assert_eq!(trial.trial.cameras, ["cam1", "cam2"]);
    assert_eq!(trial.trial.detections[1].frames.first().copied(), Some(53));
    let p2 = std::fs::read_to_string(out.join("points2d/cam2.csv")).unwrap();
    assert!(p2.lines().nth(1).unwrap().starts_with("53,nose,"), "{p2}");
    assert!(p2.contains("53,neck_base,,"), "{p2}");
}

#[test]
fn a_misaligned_row_or_unknown_marker_is_an_error_naming_the_line_and_writes_nothing() {
    let tmp = tempfile::tempdir().unwrap();
    let src = tmp.path().join("kinetic");
    write_trial(&src);
    let csv_path = src.join("meas2d_recovered.csv");
    let good = std::fs::read_to_string(&csv_path).unwrap();
    let out = tmp.path().join("trial");
    let mut lines: Vec<String> = good.lines().map(String::from).collect();
    // Line 30 gets its video frame one off.
    let mut f: Vec<String> = lines[29].split(',').map(String::from).collect();
    f[2] = (f[2].parse::<i64>().unwrap() + 1).to_string();
    lines[29] = f.join(",");
    std::fs::write(&csv_path, lines.join("\n")).unwrap();
    let e = format!(
        "{:#}",
        import_kinetic(&src, &out, &KineticOptions::default()).unwrap_err()
    );
    assert!(
        e.contains("meas2d_recovered.csv: line 30") && e.contains("sync offset"),
        "{e}"
    );
    assert!(!out.exists());
    std::fs::write(&csv_path, good.replacen(",nose,", ",snout,", 1)).unwrap();
    let e = format!(
        "{:#}",
        import_kinetic(&src, &out, &KineticOptions::default()).unwrap_err()
    );
    assert!(e.contains("line 2") && e.contains("`snout`"), "{e}");
    assert!(!out.exists());
    std::fs::write(&csv_path, &good).unwrap();
    std::fs::write(src.join("meta.json"), r#"{"cheetah":"shiraz","fps":200,"camera_files_in_order":["cam1","cam2"],"sync_offsets":{"cam1":0}}"#).unwrap();
    let e = format!(
        "{:#}",
        import_kinetic(&src, &out, &KineticOptions::default()).unwrap_err()
    );
    assert!(
        e.contains("meta.json") && e.contains("sync_offsets.cam2"),
        "{e}"
    );
    assert!(!out.exists());
}
