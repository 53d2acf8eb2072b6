//! `--method physics` on the four dev trials, monocular on each trial's paper camera with a prior the
//! tool trains (run by `.ci/run` with `-- --ignored`):
//!
//! * Newton's second law of the whole body holds in the outputs, checked independently of the solver:
//!   m·a_COM = Σ GRF + m·g with a_COM by central differences of com.csv and the forces of grf.csv,
//!   RMS ≤ 0.15 body weights on every trial;
//! * the mean MPE / MPJPE / CVE against the multi-view ground truth, printed beside the paper's
//!   physics-based means on the same trials and held to regression bounds of the defaults;
//! * torques and vertical GRF against `paper_physics_based.json`: correlation and scale per DOF and
//!   foot, printed (BENCHMARKS.md keeps the table);
//! * a contact file naming an unknown foot or frames outside the trial is an error and writes nothing.

mod kinetics;
mod shared_data;

use kinetics::{corr_scale, newton_rms_bw, read_csv, read_json};
use shared_data::{data, run};
use std::path::Path;
use std::process::Command;

/// Our torques (body weights) and GRF against the paper's physics result, per DOF and foot, printed.
fn compare_kinetics(name: &str, out: &Path, trial: &Path, bw: f64) {
    let paper = read_json(&trial.join("reference/paper_physics_based.json"));
    let start = paper["start_frame"].as_i64().unwrap();
    let (h, rows) = read_csv(&out.join("torques.csv"));
    let frames: Vec<i64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    let idx: Vec<usize> = frames.iter().map(|f| (f - start) as usize).collect();
    let taus = paper["tau_body_weight_units"].as_object().unwrap();
    let mut line = Vec::new();
    for (c, col) in h.iter().enumerate().skip(1) {
        let (motor, axis) = col.rsplit_once('_').unwrap();
        let Some(t) = taus.get(motor) else { continue };
        let axes = match t[0].as_array().unwrap().len() {
            3 => "xyz",
            2 => "yz",
            _ => "y",
        };
        let a = axes.find(axis).unwrap();
        let p: Vec<f64> = idx.iter().map(|&i| t[i][a].as_f64().unwrap()).collect();
        let o: Vec<f64> = rows
            .iter()
            .map(|r| r[c].parse::<f64>().unwrap() / bw)
            .collect();
        let (r, s) = corr_scale(&o, &p);
        line.push(format!("{col}: r {r:.2} scale {s:.2}"));
    }
    eprintln!("{name} torques vs paper: {}", line.join("; "));
    let (_, grf) = read_csv(&out.join("grf.csv"));
    let feet = paper["feet_body_weight_units"].as_object().unwrap();
    let mut line = Vec::new();
    for (foot, v) in feet {
        let ours: Vec<(i64, f64)> = grf
            .iter()
            .filter(|r| &r[1] == foot)
            .map(|r| (r[0].parse().unwrap(), r[4].parse::<f64>().unwrap() / bw))
            .collect();
        let p: Vec<f64> = ours
            .iter()
            .map(|(f, _)| v["GRFz"][(f - start) as usize].as_f64().unwrap())
            .collect();
        let o: Vec<f64> = ours.iter().map(|x| x.1).collect();
        let (r, s) = corr_scale(&o, &p);
        let peak = |x: &[f64]| x.iter().cloned().fold(0.0, f64::max);
        line.push(format!(
            "{foot}: r {r:.2} scale {s:.2} peak {:.2}/{:.2} BW",
            peak(&o),
            peak(&p)
        ));
    }
    eprintln!("{name} Fz vs paper: {}", line.join("; "));
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn monocular_physics_on_the_dev_trials_obeys_newton_and_holds_its_regression_bounds() {
    let tmp = std::env::temp_dir().join(format!("acinonyx-real-physics-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let prior = tmp.join("prior.json");
    let dataset = data().join("priors/dataset_full_pose.csv");
    run(&[
        "prior",
        "train",
        "--data",
        dataset.to_str().unwrap(),
        "--out",
        prior.to_str().unwrap(),
    ]);
    let trials = acinonyx_eval::testset_trials(&data().join("testset")).unwrap();
    assert_eq!(trials.len(), 4, "the four dev trials");
    let mut mean = [0.0; 3];
    let mut failures = Vec::new();
    for trial in &trials {
        let name = trial.file_name().unwrap().to_string_lossy().into_owned();
        let meta = read_json(&trial.join("metadata.json"));
        let cam = meta["monocular_camera"].as_str().unwrap();
        let out = tmp.join(&name);
        run(&[
            "reconstruct",
            trial.to_str().unwrap(),
            "--cameras",
            cam,
            "--prior",
            prior.to_str().unwrap(),
            "--method",
            "physics",
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
        ]);
        let s = read_json(&out.join("summary.json"));
        assert_eq!(s["method"], "physics");
        let mass = s["total_mass_kg"].as_f64().unwrap();
        let fps = s["fps"].as_f64().unwrap();
        let newton = newton_rms_bw(&out, mass, fps);
        let m: serde_json::Value = serde_json::from_str(&run(&[
            "evaluate",
            "--reference",
            trial.join("reference/gt_multiview.json").to_str().unwrap(),
            "--estimate",
            out.to_str().unwrap(),
            "--json",
        ]))
        .unwrap();
        let v = ["mpe_mm", "mpjpe_mm", "cve_mps"].map(|k| m[k].as_f64().unwrap());
        eprintln!(
            "{name}: MPE {:.1} mm, MPJPE {:.1} mm, CVE {:.3} m/s; Newton RMS {newton:.4} BW; EOM RMS {:.4} BW; solve {:.2} s; cost per term {}",
            v[0], v[1], v[2], s["eom_residual_rms_bw"], s["solve_seconds"], s["final_cost_per_term"]
        );
        compare_kinetics(&name, &out, trial, mass * 9.81);
        if newton.is_nan() || newton > 0.15 {
            failures.push(format!("{name}: Newton RMS {newton} BW > 0.15"));
        }
        for (a, b) in mean.iter_mut().zip(v) {
            *a += b / 4.0;
        }
    }
    let paper = [153.4, 69.9, 0.427];
    eprintln!(
        "mean: MPE {:.1} / MPJPE {:.1} / CVE {:.3}; paper physics-based {paper:?}",
        mean[0], mean[1], mean[2]
    );
    // Regression bounds: below the paper's physics-based means on MPE and CVE (the requirement), and the
    // defaults' MPJPE (152.3 / 62.3 / 0.416 with the heading-frame prior) plus about 5 %. Runs are
    // bit-identical, so only a change of the code or its defaults can cross them (BENCHMARKS.md).
    let bound = [paper[0], 65.5, paper[2]];
    for (k, name) in ["MPE", "MPJPE", "CVE"].iter().enumerate() {
        if mean[k].is_nan() || mean[k] > bound[k] {
            failures.push(format!("mean {name} {} > bound {}", mean[k], bound[k]));
        }
    }
    std::fs::remove_dir_all(&tmp).ok();
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn a_bad_contact_file_is_an_error_naming_it_and_writes_nothing() {
    let tmp =
        std::env::temp_dir().join(format!("acinonyx-real-badcontacts-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let trial = data().join("testset/2019_03_07_phantom_run");
    let good = std::fs::read_to_string(trial.join("reference/paper_contacts.json")).unwrap();
    for (bad, expect) in [
        (
            good.replace("HBR_foot", "tail_foot"),
            "unknown foot `tail_foot`",
        ),
        (good.replacen("[[", "[[10,", 1), "outside the trial"),
    ] {
        let file = tmp.join("contacts.json");
        std::fs::write(&file, bad).unwrap();
        let out = tmp.join("out");
        let o = Command::new(env!("CARGO_BIN_EXE_acinonyx"))
            .args([
                "reconstruct",
                trial.to_str().unwrap(),
                "--method",
                "physics",
                "--contacts",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
                "--no-plots",
            ])
            .output()
            .unwrap();
        let e = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{e}");
        assert!(e.contains(expect) && e.contains("contacts.json"), "{e}");
        assert!(!out.exists(), "output written on bad input");
    }
    std::fs::remove_dir_all(&tmp).ok();
}
