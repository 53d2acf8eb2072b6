//! Real-data regression checks of the reconstructions against the data's references (run by `.ci/run`
//! with `-- --ignored`).

mod common;
mod shared_data;

use shared_data::{data, run};

/// `acinonyx evaluate --json` of the reconstruction in `out` against the trial's multi-view reference.
fn evaluate(trial: &std::path::Path, out: &std::path::Path) -> serde_json::Value {
    let reference = trial.join("reference/gt_multiview.json");
    serde_json::from_str(&run(&[
        "evaluate",
        "--reference",
        reference.to_str().unwrap(),
        "--estimate",
        out.to_str().unwrap(),
        "--json",
    ]))
    .unwrap()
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

/// Multi-view FTE (all six cameras, default options) on each dev trial against the trial's multi-view
/// ground truth (the paper's own multi-view FTE). The bounds are regression bounds: the MPE and MPJPE
/// (mm) this version measures, plus about 5 %, rounded up to 0.5 mm. The results are bit-identical run
/// to run and across thread counts, so only a change of the code or its defaults can cross a bound; one
/// that makes any trial 5 % worse has to be explained (and the table updated) —
///
/// | trial | MPE | MPJPE |
/// |---|---:|---:|
/// | 2017_08_29_top_jules_run1_1 (steady run) | 27.0 | 24.6 |
/// | 2017_09_02_top_phantom_run1_2 (manoeuvre) | 17.5 | 15.5 |
/// | 2019_03_07_phantom_run (steady run) | 23.2 | 21.3 |
/// | 2019_03_09_jules_flick1 (manoeuvre) | 47.1 | 48.6 |
/// | mean | 28.7 | 27.5 |
///
/// The flick (a sharp turn, with 88 missing points) is the hard one; only phantom run1_2 is within 20 mm.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn multiview_fte_on_every_dev_trial_is_within_its_regression_bound() {
    // (trial, MPE bound, MPJPE bound), mm
    let bounds = [
        ("2017_08_29_top_jules_run1_1", 28.5, 26.0),
        ("2017_09_02_top_phantom_run1_2", 18.5, 16.5),
        ("2019_03_07_phantom_run", 24.5, 22.5),
        ("2019_03_09_jules_flick1", 49.5, 51.0),
    ];
    let trials = acinonyx_eval::testset_trials(&data().join("testset")).unwrap();
    let names: Vec<String> = trials
        .iter()
        .map(|t| t.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        bounds.map(|b| b.0.to_string()),
        "the four dev trials"
    );
    let mut failures = Vec::new();
    let mut mean = [0.0; 2];
    for (trial, (name, mpe_max, mpjpe_max)) in trials.iter().zip(bounds) {
        let out =
            std::env::temp_dir().join(format!("acinonyx-real-mv-{name}-{}", std::process::id()));
        run(&[
            "reconstruct",
            trial.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
        ]);
        let m = evaluate(trial, &out);
        std::fs::remove_dir_all(&out).ok();
        let (mpe, mpjpe) = (
            m["mpe_mm"].as_f64().unwrap(),
            m["mpjpe_mm"].as_f64().unwrap(),
        );
        eprintln!(
            "{name}: MPE {mpe:.1} mm (bound {mpe_max}), MPJPE {mpjpe:.1} mm (bound {mpjpe_max})"
        );
        if !(mpe <= mpe_max && mpjpe <= mpjpe_max) {
            failures.push(format!(
                "{name}: MPE {mpe:.1} mm (bound {mpe_max}), MPJPE {mpjpe:.1} mm (bound {mpjpe_max})"
            ));
        }
        mean[0] += mpe / 4.0;
        mean[1] += mpjpe / 4.0;
    }
    eprintln!("mean: MPE {:.1} mm, MPJPE {:.1} mm", mean[0], mean[1]);
    if !(mean[0] <= 30.0 && mean[1] <= 29.0) {
        failures.push(format!(
            "mean: MPE {:.1} mm (bound 30), MPJPE {:.1} mm (bound 29)",
            mean[0], mean[1]
        ));
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// Multi-view FTE and monocular FTE with a trained prior on a dev trial give the same bits with 1, 2, 3
/// and 4 rayon threads.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn reconstructions_are_bit_identical_across_thread_counts() {
    let tmp = std::env::temp_dir().join(format!("acinonyx-real-threads-{}", std::process::id()));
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
    let trial = data().join("testset/2019_03_07_phantom_run");
    let out = tmp.join("out");
    let mut diffs = common::differences_across_thread_counts(&trial, &out, &[]);
    diffs.extend(common::differences_across_thread_counts(
        &trial,
        &out,
        &["--cameras", "cam2", "--prior", prior.to_str().unwrap()],
    ));
    std::fs::remove_dir_all(&tmp).ok();
    assert!(diffs.is_empty(), "{}", diffs.join("\n"));
}

/// Mean (MPE, MPJPE, CVE) of a paper method over the dev trials, from paper_metrics_dev_trials.csv.
fn paper_means(method: &str) -> [f64; 3] {
    let rows =
        acinonyx_eval::read_paper_metrics(&data().join("testset/paper_metrics_dev_trials.csv"))
            .unwrap();
    assert_eq!(
        rows.iter().filter(|r| r.method == method).count(),
        4,
        "{method}: four dev trials"
    );
    let m = acinonyx_eval::method_means(&rows, method).unwrap();
    [m[0], m[1], m[2]]
}

/// Monocular reconstructions of the dev trials on each trial's paper camera (extra args appended);
/// mean (MPE, MPJPE, CVE) against the multi-view ground truth.
fn monocular_means(tag: &str, extra: &[&str]) -> [f64; 3] {
    let mut sum = [0.0; 3];
    let trials = acinonyx_eval::testset_trials(&data().join("testset")).unwrap();
    assert_eq!(trials.len(), 4, "the four dev trials");
    for trial in &trials {
        let t = trial.file_name().unwrap().to_string_lossy();
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(trial.join("metadata.json")).unwrap())
                .unwrap();
        let cam = meta["monocular_camera"].as_str().unwrap();
        let out =
            std::env::temp_dir().join(format!("acinonyx-real-{tag}-{t}-{}", std::process::id()));
        let mut args = vec![
            "reconstruct",
            trial.to_str().unwrap(),
            "--cameras",
            cam,
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
        ];
        args.extend_from_slice(extra);
        run(&args);
        // The default solve converges: it stops on a tolerance, never on the iteration cap.
        let summary: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        assert_ne!(
            summary["stop_reason"], "max_iterations",
            "{t} ({tag}): the default solve stopped on its iteration cap"
        );
        let m = evaluate(trial, &out);
        for (s, k) in sum.iter_mut().zip(["mpe_mm", "mpjpe_mm", "cve_mps"]) {
            *s += m[k].as_f64().unwrap() / trials.len() as f64;
        }
        std::fs::remove_dir_all(&out).ok();
    }
    sum
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn monocular_without_priors_beats_the_papers_default_method() {
    let ours = monocular_means("mono", &[]);
    let paper = paper_means("mono_default");
    eprintln!("monocular, no priors: ours {ours:?}, paper default {paper:?}");
    assert!(
        ours[0] < paper[0],
        "mean MPE {} ≥ paper {}",
        ours[0],
        paper[0]
    );
    assert!(
        ours[1] < paper[1],
        "mean MPJPE {} ≥ paper {}",
        ours[1],
        paper[1]
    );
}

/// A held-out segment running towards a low camera (the pose dataset's segment 5 in full, towards at
/// 5 m, the camera 0.5 m up, the prior trained on the other segments): from the initialisation's one
/// start the solve with the prior creeps to the iteration cap with the body at about twice its depth
/// (MPE ≈ 10 m). A solve that stops at the cap is not a solution: the heading race runs, and its start
/// converges at the right depth.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn a_monocular_solve_stuck_at_the_cap_races_the_heading_starts() {
    let out = std::env::temp_dir().join(format!("acinonyx-real-capped-{}", std::process::id()));
    let dataset = data().join("priors/dataset_full_pose.csv");
    let trial = data().join("testset/2019_03_07_phantom_run");
    run(&[
        "synth",
        "benchmark",
        "--data",
        dataset.to_str().unwrap(),
        "--trial",
        trial.to_str().unwrap(),
        "--segments",
        "5",
        "--geometries",
        "towards:5:0.5",
        "--configs",
        "prior",
        "--out",
        out.to_str().unwrap(),
    ]);
    let s = summary(&out.join("runs/seg5/towards-5m-h0.5/prior"));
    let race = &s["capped_start_race"];
    // The cap (500) and the ground stage after it.
    assert!(
        race["own_start_iterations"].as_u64().unwrap() >= 500,
        "{race}"
    );
    assert_eq!(race["kept"], "raced", "{race}");
    assert!(
        race["raced_final_cost"].as_f64().unwrap() < race["own_start_final_cost"].as_f64().unwrap()
    );
    assert_eq!(s["stop_reason"], "function_tolerance");
    let results = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    let r: serde_json::Value = serde_json::from_str(results.lines().next().unwrap()).unwrap();
    let mpe = r["mpe_mm"].as_f64().unwrap();
    assert!(mpe < 400.0, "MPE {mpe} mm");
    std::fs::remove_dir_all(&out).ok();
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn monocular_with_a_trained_prior_beats_the_papers_data_driven_method() {
    let prior =
        std::env::temp_dir().join(format!("acinonyx-real-prior-{}.json", std::process::id()));
    let dataset = data().join("priors/dataset_full_pose.csv");
    run(&[
        "prior",
        "train",
        "--data",
        dataset.to_str().unwrap(),
        "--out",
        prior.to_str().unwrap(),
    ]);
    let ours = monocular_means("monoprior", &["--prior", prior.to_str().unwrap()]);
    let paper = paper_means("mono_data_driven");
    eprintln!("monocular with prior: ours {ours:?}, paper data-driven {paper:?}");
    for (k, name) in ["MPE", "MPJPE", "CVE"].iter().enumerate() {
        assert!(
            ours[k] < paper[k],
            "mean {name} {} ≥ paper {}",
            ours[k],
            paper[k]
        );
    }
    assert!(ours[1] <= 65.0, "mean MPJPE {} > 65 mm", ours[1]);
    std::fs::remove_file(&prior).ok();
}
