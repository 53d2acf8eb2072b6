//! Checks against the scikit-learn reference fits in `shared/data/priors/` (monocular-reference.md §5–6).

use acinonyx_prior::motion::rmse;
use acinonyx_prior::{
    fit_gmm, fit_motion, Dataset, GmmOptions, LrMethod, MotionOptions, MotionPrior, PosePrior,
    State, N_COORDS, POSE_DIM,
};
use serde_json::Value;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data").into())
}

fn dataset() -> Dataset {
    Dataset::load(&data_dir().join("priors/dataset_full_pose.csv")).unwrap()
}

fn reference(name: &str) -> Value {
    let p = data_dir().join("priors").join(name);
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn reference_motion(name: &str) -> (MotionPrior, Value) {
    let r = reference(name);
    let coef: Vec<f64> = r["coef"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(floats)
        .collect();
    let b: State = floats(&r["intercept"]).try_into().unwrap();
    let s: State = floats(&r["error_variance"])
        .iter()
        .map(|v| v.sqrt())
        .collect::<Vec<_>>()
        .try_into()
        .unwrap();
    (
        MotionPrior::from_parts(r["window"].as_u64().unwrap() as usize, coef, b, s).unwrap(),
        r,
    )
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn dataset_has_the_documented_shape() {
    let d = dataset();
    assert_eq!(d.segments.len(), 15);
    assert_eq!(d.n_frames(), 1539);
    let segs: Vec<&[State]> = d.segments.iter().map(|s| s.states.as_slice()).collect();
    assert_eq!(
        acinonyx_prior::motion::build_windows(
            segs,
            4,
            0,
            acinonyx_prior::motion::MotionFrame::Absolute
        )
        .n,
        1479
    );
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn reference_gmm_reproduces_its_training_loglik() {
    let r = reference("reference_gmm_k5.json");
    let means: Vec<[f64; POSE_DIM]> = r["means"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| floats(m).try_into().unwrap())
        .collect();
    let covs: Vec<[[f64; POSE_DIM]; POSE_DIM]> = r["covariances"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let rows: Vec<[f64; POSE_DIM]> = c
                .as_array()
                .unwrap()
                .iter()
                .map(|row| floats(row).try_into().unwrap())
                .collect();
            rows.try_into().unwrap()
        })
        .collect();
    let g = PosePrior::from_parts(floats(&r["weights"]), means, covs).unwrap();
    let ll = g.mean_log_likelihood(&dataset().poses());
    let expect = r["mean_loglik_train"].as_f64().unwrap();
    println!("reference GMM evaluated here: {ll:.10} (scikit-learn: {expect:.10})");
    assert!((ll - expect).abs() < 1e-8, "{ll} vs {expect}");
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn gmm_k5_matches_reference_loglik() {
    let poses = dataset().poses();
    let fit = fit_gmm(&poses, &GmmOptions::default()).unwrap();
    let single = fit_gmm(
        &poses,
        &GmmOptions {
            restarts: 1,
            ..Default::default()
        },
    )
    .unwrap();
    println!(
        "K=5 train log-lik/frame: best of {} restarts {:.4} ({:?}); one restart {:.4}",
        fit.restart_log_likelihoods.len(),
        fit.mean_log_likelihood,
        fit.restart_log_likelihoods,
        single.mean_log_likelihood
    );
    assert!(fit.converged);
    assert!((single.mean_log_likelihood - 4.7539).abs() < 0.5);
    assert!((fit.mean_log_likelihood - 4.7539).abs() < 0.5);
    for w in fit.history.windows(2) {
        assert!(w[1] >= w[0] - 1e-9, "EM decreased {} -> {}", w[0], w[1]);
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn reference_lr_fits_are_reproduced_by_our_windows() {
    let d = dataset();
    let segs: Vec<&[State]> = d.segments.iter().map(|s| s.states.as_slice()).collect();
    for name in ["reference_lr_lasso_w4.json", "reference_lr_ols_w4.json"] {
        let (prior, r) = reference_motion(name);
        let (e, n) = rmse(&prior, &segs, 0);
        let expect = r["train_rmse"].as_f64().unwrap();
        println!("{name}: RMSE with our windows {e:.8} (reference {expect:.8}), {n} samples");
        assert_eq!(n, 1479);
        assert!((e - expect).abs() < 1e-6 * expect.max(1.0));
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn lasso_w4_matches_reference() {
    let d = dataset();
    let segs: Vec<&[State]> = d.segments.iter().map(|s| s.states.as_slice()).collect();
    let fit = fit_motion(&segs, &MotionOptions::default()).unwrap();
    let (reference, r) = reference_motion("reference_lr_lasso_w4.json");
    let max_coef_diff = fit
        .prior
        .coef()
        .iter()
        .zip(reference.coef())
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    let max_sigma_rel = (0..N_COORDS)
        .map(|o| (fit.prior.sigma()[o] / reference.sigma()[o] - 1.0).abs())
        .fold(0.0, f64::max);
    println!(
        "lasso w4: RMSE {:.6} (reference {:.6}), non-zeros {} (reference {}), {} sweeps, max |ΔW| {max_coef_diff:.2e}, max σ rel diff {max_sigma_rel:.2e}",
        fit.train_rmse,
        r["train_rmse"].as_f64().unwrap(),
        fit.prior.nonzeros(),
        r["nonzeros"],
        fit.n_iter
    );
    assert!(fit.converged);
    assert!((fit.train_rmse - 0.064147).abs() < 5e-4);
    assert_eq!(fit.prior.nonzeros(), 1008);
    assert!(max_coef_diff < 1e-6, "{max_coef_diff}");
    assert!(max_sigma_rel < 1e-6, "{max_sigma_rel}");
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn ols_w4_matches_reference() {
    let d = dataset();
    let segs: Vec<&[State]> = d.segments.iter().map(|s| s.states.as_slice()).collect();
    let opts = MotionOptions {
        method: LrMethod::Ols,
        ..Default::default()
    };
    let fit = fit_motion(&segs, &opts).unwrap();
    println!(
        "OLS w4: train RMSE {:.8} (reference 0.00397031)",
        fit.train_rmse
    );
    assert!((fit.train_rmse - 0.00397031).abs() < 1e-5);
    assert_eq!(fit.prior.nonzeros(), 28 * 112);
}
