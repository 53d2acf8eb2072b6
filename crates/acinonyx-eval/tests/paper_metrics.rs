//! Real data: the paper's own result files must reproduce `testset/paper_metrics_dev_trials.csv`.

use acinonyx_eval::{
    evaluate, metrics, read_paper_json, read_paper_metrics, read_trajectory, testset_trials,
    EvaluateArgs, ReadOptions,
};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

fn trials() -> Vec<PathBuf> {
    testset_trials(&data_dir().join("testset")).unwrap()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn args(reference: PathBuf, estimate: PathBuf) -> EvaluateArgs {
    EvaluateArgs {
        reference,
        estimate,
        json: true,
        animal: None,
        fps: None,
        skeleton: None,
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn reproduces_the_papers_dev_trial_metrics() {
    let rows =
        read_paper_metrics(&data_dir().join("testset/paper_metrics_dev_trials.csv")).unwrap();
    let tol = [0.1, 0.1, 0.01, 0.1];
    let mut worst = [0.0f64; 4];
    let mut checked = 0;
    for row in &rows {
        let trial = trials()
            .into_iter()
            .find(|t| json(&t.join("metadata.json"))["trial"] == row.trial.as_str())
            .unwrap_or_else(|| panic!("no folder for trial {}", row.trial));
        let method = row.method.strip_prefix("mono_").unwrap();
        let reference = trial.join("reference");
        let r = evaluate(&args(
            reference.join("gt_multiview.json"),
            reference.join(format!("paper_{method}.json")),
        ))
        .unwrap();
        let m = &r.metrics;
        assert_eq!(m.n_frames, row.n_frames);
        assert_eq!(m.n_markers, 24);
        let got = [m.mpe_mm, m.mpjpe_mm, m.cve_mps, m.smoothness_mm].map(|v| v.expect("computed"));
        println!(
            "{:<32} {:<14} MPE {:9.4} MPJPE {:9.4} CVE {:7.4} smooth {:8.4}",
            row.trial, method, got[0], got[1], got[2], got[3]
        );
        let want = [row.mpe_mm, row.mpjpe_mm, row.cve_mps, row.smoothness_mm];
        let names = ["mpe_mm", "mpjpe_mm", "cve_mps", "smoothness_mm"];
        for i in 0..4 {
            let d = (got[i] - want[i]).abs();
            worst[i] = worst[i].max(d);
            assert!(
                d <= tol[i],
                "{} {method}: {} = {} but the paper has {}",
                row.trial,
                names[i],
                got[i],
                want[i]
            );
        }
        checked += 1;
    }
    assert_eq!(checked, 12, "4 trials × 3 methods");
    println!("largest deviation from the CSV (MPE, MPJPE mm; CVE m/s; smoothness mm): {worst:?}");
    // The CSV is rounded to 4 decimals, and the computation is the paper's: agreement to the rounding.
    assert!(worst.iter().all(|&d| d <= 6e-5), "{worst:?}");
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn com_from_q_and_x_matches_the_files_com_pos() {
    let mut worst_q = 0.0f64;
    let mut worst_x = 0.0f64;
    let mut worst_x_gt = 0.0f64;
    let mut worst_cve = 0.0f64;
    for trial in trials() {
        for f in [
            "gt_multiview",
            "paper_default",
            "paper_data_driven",
            "paper_physics_based",
        ] {
            let path = trial.join("reference").join(format!("{f}.json"));
            let t = read_paper_json(&path, &ReadOptions::default()).unwrap();
            assert!(
                t.com_note.contains("`q`") && t.com_note.contains("metadata.json"),
                "{}",
                t.com_note
            );
            let file = json(&path);
            let com_pos = file["com_pos"].as_array().unwrap();
            // The same through the 28 reduced coordinates (a copy of the file without `q`).
            let mut no_q = file.clone();
            no_q.as_object_mut().unwrap().remove("q");
            let dir = tempfile::tempdir().unwrap();
            let p2 = dir.path().join("x_only.json");
            std::fs::write(&p2, serde_json::to_string(&no_q).unwrap()).unwrap();
            let animal = json(&trial.join("metadata.json"))["animal"]
                .as_str()
                .unwrap()
                .to_string();
            let tx = read_paper_json(
                &p2,
                &ReadOptions {
                    animal: Some(animal),
                    ..Default::default()
                },
            )
            .unwrap();
            assert!(tx.com_note.contains("`x`"), "{}", tx.com_note);
            let mut file_x = 0.0f64;
            for (k, c) in com_pos.iter().enumerate() {
                for a in 0..3 {
                    let want = c[a].as_f64().unwrap();
                    worst_q = worst_q.max((t.com.as_ref().unwrap()[k][a] - want).abs());
                    file_x = file_x.max((tx.com.as_ref().unwrap()[k][a] - want).abs());
                }
            }
            worst_x = worst_x.max(file_x);
            let gt = read_paper_json(
                &trial.join("reference/gt_multiview.json"),
                &ReadOptions::default(),
            )
            .unwrap();
            let cve = |e| metrics(&gt, e).unwrap().cve_mps.unwrap();
            worst_cve = worst_cve.max((cve(&t) - cve(&tx)).abs());
            if f == "gt_multiview" {
                worst_x_gt = worst_x_gt.max(file_x);
            }
            assert_eq!(t.fps, file["fps"].as_f64());
        }
    }
    println!("max |COM − com_pos|: from q {worst_q:.3e} m; from x {worst_x:.3e} m (gt_multiview: {worst_x_gt:.3e} m)");
    // q reproduces the paper's COM to rounding. The 28 reduced coordinates cannot carry the residuals of
    // the paper's holonomic constraints (solver tolerance; loosest in the physics-based results), so the
    // COM through them differs slightly: measured 0.24 mm on the ground truth, 2.8 mm at worst
    // (physics-based); that moves the CVE by up to 6e-3 m/s — inside the 0.01 m/s tolerance, but it is
    // why the reader prefers q.
    println!("max |CVE(q) − CVE(x)| = {worst_cve:.2e} m/s");
    assert!(worst_cve < 0.01, "{worst_cve}");
    assert!(worst_q < 1e-7, "COM from q: {worst_q} m");
    assert!(
        worst_x_gt < 5e-4 && worst_x < 5e-3,
        "COM from x: {worst_x_gt} m (ground truth), {worst_x} m (all)"
    );
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn positions_csv_equals_the_json_and_has_no_cve() {
    for trial in trials() {
        let reference = trial.join("reference");
        let csv = read_trajectory(
            &reference.join("gt_multiview_positions.csv"),
            &ReadOptions::default(),
        )
        .unwrap();
        let js = read_paper_json(
            &reference.join("gt_multiview.json"),
            &ReadOptions::default(),
        )
        .unwrap();
        assert_eq!(
            (&csv.frames, &csv.marker_names),
            (&js.frames, &js.marker_names)
        );
        assert_eq!(csv.fps, js.fps, "fps from the trial's metadata.json");
        for (a, b) in csv
            .positions
            .iter()
            .flatten()
            .zip(js.positions.iter().flatten())
        {
            assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-9));
        }
        let r = evaluate(&args(
            reference.join("gt_multiview.json"),
            reference.join("gt_multiview_positions.csv"),
        ))
        .unwrap();
        assert!(r.metrics.mpe_mm.unwrap() < 1e-6);
        assert!(r.metrics.cve_mps.is_none());
        assert!(
            r.metrics.unavailable["cve_mps"].contains("no centre of mass"),
            "{:?}",
            r.metrics.unavailable
        );
    }
}
