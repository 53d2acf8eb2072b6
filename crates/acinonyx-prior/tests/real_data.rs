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

/// Largest differences of a fitted motion prior from a reference one: coefficients (absolute), intercept
/// (absolute), σ (relative).
fn motion_differences(fit: &MotionPrior, reference: &MotionPrior) -> [f64; 3] {
    let max_abs = |a: &[f64], b: &[f64]| {
        assert_eq!(a.len(), b.len());
        a.iter()
            .zip(b)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    };
    [
        max_abs(fit.coef(), reference.coef()),
        max_abs(fit.intercept(), reference.intercept()),
        (0..N_COORDS)
            .map(|o| (fit.sigma()[o] / reference.sigma()[o] - 1.0).abs())
            .fold(0.0, f64::max),
    ]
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

/// The scikit-learn mixture of `reference_gmm_k5.json` and the file itself.
fn reference_gmm() -> (PosePrior, Value) {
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
    (
        PosePrior::from_parts(floats(&r["weights"]), means, covs).unwrap(),
        r,
    )
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn reference_gmm_reproduces_its_training_loglik() {
    let (g, r) = reference_gmm();
    let ll = g.mean_log_likelihood(&dataset().poses());
    let expect = r["mean_loglik_train"].as_f64().unwrap();
    println!("reference GMM evaluated here: {ll:.10} (scikit-learn: {expect:.10})");
    assert!((ll - expect).abs() < 1e-8, "{ll} vs {expect}");
}

/// Largest parameter differences of `b` from the reference `a` (same component order): weights
/// (absolute), means (in standard deviations of `a`), covariances (relative to √(Σ_aa Σ_bb) of `a`).
fn parameter_differences(a: &PosePrior, b: &PosePrior) -> [f64; 3] {
    let mut d = [0.0f64; 3];
    for j in 0..a.n_components() {
        let (ca, cb) = (&a.covariances()[j], &b.covariances()[j]);
        d[0] = d[0].max((a.weights()[j] - b.weights()[j]).abs());
        for u in 0..POSE_DIM {
            d[1] = d[1].max((a.means()[j][u] - b.means()[j][u]).abs() / ca[u][u].sqrt());
            for v in 0..POSE_DIM {
                d[2] = d[2].max((ca[u][v] - cb[u][v]).abs() / (ca[u][u] * ca[v][v]).sqrt());
            }
        }
    }
    d
}

/// Our E- and M-step against scikit-learn's, parameter by parameter.
///
/// scikit-learn's k-means initialisation (NumPy's Mersenne Twister inside `KMeans`) cannot be
/// reproduced here, and its fit is not a converged optimum: it stopped where the log-likelihood gain
/// of one iteration fell below `tol` = 1e-3, but EM continued from it climbs on (to 4.795 with the same
/// `tol`, to 4.847 when run out), its means moving by 0.12–0.34 standard deviations. A fit from
/// another start — even from the reference's own hard labels — therefore cannot be held to it
/// closely. What can be: one EM iteration started from the reference's parameters (warm start). Its
/// E-step must give scikit-learn's score exactly, and the M-step, if it is scikit-learn's, is one more
/// scikit-learn iteration: it may not lower the likelihood and moves the parameters only by one step
/// (measured: weights 8.6e-4, means 0.013 sd, covariances 0.017 of √(Σ_aa Σ_bb), log-likelihood
/// +0.0025). The bounds are about twice that; `reg_covar` 100× too large (1e-4 against variances from
/// 6.5e-4) moves the covariances by 0.15 and lowers the likelihood, and is checked to fail them.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn one_em_iteration_from_the_scikit_learn_gmm_is_one_more_of_its_iterations() {
    let (g, r) = reference_gmm();
    let expect = r["mean_loglik_train"].as_f64().unwrap();
    let poses = dataset().poses();
    let step = |reg_covar: f64| {
        let opts = GmmOptions {
            reg_covar,
            max_iter: 1,
            ..Default::default()
        };
        acinonyx_prior::fit_gmm_from(&poses, &g, &opts).unwrap()
    };
    let within = |fit: &acinonyx_prior::GmmFit<POSE_DIM>| {
        let d = parameter_differences(&g, &fit.mixture);
        let gain = fit.mean_log_likelihood - expect;
        println!(
            "one EM iteration from scikit-learn's fit: log-lik gain {gain:.2e}, max |Δw| {:.2e}, max |Δμ|/σ {:.2e}, max |ΔΣ|/√(Σ_aa Σ_bb) {:.2e}",
            d[0], d[1], d[2]
        );
        (0.0..0.005).contains(&gain) && d[0] < 2e-3 && d[1] < 0.03 && d[2] < 0.035
    };
    let fit = step(GmmOptions::default().reg_covar);
    assert_eq!(fit.history.len(), 1);
    assert!(
        (fit.history[0] - expect).abs() < 1e-10,
        "E-step log-lik {} vs scikit-learn's {expect}",
        fit.history[0]
    );
    assert!(within(&fit), "one iteration moved the fit too far");
    assert!(
        !within(&step(100.0 * GmmOptions::default().reg_covar)),
        "a 100× larger reg_covar passes the comparison"
    );
}

/// The default fit (best of 4 k-means++ restarts) against scikit-learn's one k-means start: at least as
/// likely (scikit-learn's stops early, see above: 4.754), EM never decreasing, the best restart kept.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn gmm_k5_fit_is_at_least_as_likely_as_scikit_learns() {
    let poses = dataset().poses();
    let fit = fit_gmm(&poses, &GmmOptions::default()).unwrap();
    let expect = reference("reference_gmm_k5.json")["mean_loglik_train"]
        .as_f64()
        .unwrap();
    println!(
        "K=5 train log-lik/frame: best of {} restarts {:.4} ({:?}); scikit-learn {expect:.4}",
        fit.restart_log_likelihoods.len(),
        fit.mean_log_likelihood,
        fit.restart_log_likelihoods,
    );
    assert!(fit.converged);
    assert!(fit.mean_log_likelihood >= expect);
    assert_eq!(fit.restart_log_likelihoods.len(), 4);
    assert_eq!(
        fit.restart_log_likelihoods
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max),
        fit.mean_log_likelihood
    );
    assert!((fit.mixture.mean_log_likelihood(&poses) - fit.mean_log_likelihood).abs() < 1e-12);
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
        let rel = e / expect - 1.0;
        println!("{name}: RMSE with our windows {e:.8} (reference {expect:.8}, relative difference {rel:.1e}), {n} samples");
        assert_eq!(n, 1479);
        // Measured: 2.6e-12 (Lasso), -5.0e-9 (OLS). The OLS fit is ill-conditioned (see below), so its
        // predictions are sensitive to the last digits of the data (the CSV holds 10 significant digits).
        assert!(rel.abs() < 1e-8, "{rel:e}");
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn lasso_w4_matches_reference() {
    let d = dataset();
    let segs: Vec<&[State]> = d.segments.iter().map(|s| s.states.as_slice()).collect();
    let fit = fit_motion(&segs, &MotionOptions::default()).unwrap();
    let (reference, r) = reference_motion("reference_lr_lasso_w4.json");
    let [dw, db, ds] = motion_differences(&fit.prior, &reference);
    println!(
        "lasso w4: RMSE {:.6} (reference {:.6}), non-zeros {} (reference {}), {} sweeps, max |ΔW| {dw:.2e}, max |Δb| {db:.2e}, max σ rel diff {ds:.2e}",
        fit.train_rmse,
        r["train_rmse"].as_f64().unwrap(),
        fit.prior.nonzeros(),
        r["nonzeros"],
        fit.n_iter
    );
    assert!(fit.converged);
    let rmse_ref = r["train_rmse"].as_f64().unwrap();
    assert!(
        (fit.train_rmse / rmse_ref - 1.0).abs() < 1e-9,
        "RMSE {}",
        fit.train_rmse
    );
    assert_eq!(fit.prior.nonzeros(), 1008);
    // The same coordinate descent as scikit-learn's to the same duality gap: measured 6e-11 on
    // coefficients of up to 1.07, intercepts and σ.
    assert!(dw < 1e-6, "coefficients: {dw}");
    assert!(db < 1e-6, "intercepts: {db}");
    assert!(ds < 1e-6, "σ: {ds}");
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
    let (reference, r) = reference_motion("reference_lr_ols_w4.json");
    let [dw, db, ds] = motion_differences(&fit.prior, &reference);
    println!(
        "OLS w4: RMSE {:.12} (reference {:.12}), max |ΔW| {dw:.2e}, max |Δb| {db:.2e}, max σ rel diff {ds:.2e}",
        fit.train_rmse,
        r["train_rmse"].as_f64().unwrap()
    );
    // OLS minimises the RMSE: ours may not exceed that of scikit-learn's coefficients on the same
    // windows (measured: 4e-14 below, relative).
    let (rmse_ref, n) = rmse(&reference, &segs, 0);
    let rel = fit.train_rmse / rmse_ref - 1.0;
    println!("OLS w4: RMSE relative to scikit-learn's coefficients on these windows {rel:.1e} ({n} windows)");
    assert!(
        rel <= 1e-12 && rel > -1e-9,
        "RMSE {rel:e} relative to scikit-learn's"
    );
    assert_eq!(fit.prior.nonzeros(), 28 * 112);
    // Four consecutive states of a smooth motion are nearly collinear, so the least-squares problem is
    // ill-conditioned: the coefficients follow the last digits of the arithmetic and of the data (the
    // reference's own train_rmse is 5e-9 above what its coefficients give on these windows). Measured:
    // 4.1e-5 on coefficients of up to 11.6, 1.2e-9 on the intercepts, 5.4e-8 relative on σ. The bounds
    // are 2.5× that.
    assert!(dw < 1e-4, "coefficients: {dw}");
    assert!(db < 3e-9, "intercepts: {db}");
    assert!(ds < 1.5e-7, "σ: {ds}");
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn exclude_segment_removes_exactly_that_segment() {
    let full = dataset();
    assert_eq!(
        full.segments.len(),
        15,
        "15 segments, delimited by the `segment` column"
    );
    for k in ["0", "9", "14"] {
        let kept = acinonyx_prior::cli::exclude_segments(full.clone(), &[k.to_string()]).unwrap();
        let removed: Vec<_> = full.segments.iter().filter(|s| s.name == k).collect();
        assert_eq!(removed.len(), 1);
        assert_eq!(kept.segments.len(), 14);
        assert!(kept.segments.iter().all(|s| s.name != k));
        assert_eq!(kept.n_frames(), full.n_frames() - removed[0].frames.len());
        // Every other segment is untouched.
        let others: Vec<_> = full
            .segments
            .iter()
            .filter(|s| s.name != k)
            .cloned()
            .collect();
        assert_eq!(kept.segments, others);
    }
}
