//! Model selection: number of mixture components K and motion window by k-fold cross-validation over
//! whole segments (segment i is held out in fold i mod folds, so no held-out frame has a training
//! neighbour from the same trajectory).
//!
//! * K maximises the mean held-out log-likelihood per frame (all held-out frames of all folds pooled).
//! * The window minimises the pooled held-out RMSE; every window is scored on the same targets (frames
//!   with index ≥ the largest window tried), so short windows are not favoured by extra easy samples.

use crate::gmm::{fit_gmm, GmmOptions};
use crate::motion::{fit_motion, rmse, MotionOptions};
use crate::{Dataset, State};
use anyhow::{bail, Context};
use serde::{Deserialize, Serialize};

/// Candidate values and number of folds.
#[derive(Debug, Clone, PartialEq)]
pub struct SelectOptions {
    /// Candidate numbers of components.
    pub components: Vec<usize>,
    /// Candidate windows.
    pub windows: Vec<usize>,
    /// Number of folds (capped at the number of segments).
    pub folds: usize,
}

impl Default for SelectOptions {
    fn default() -> Self {
        SelectOptions {
            components: (1..=8).collect(),
            windows: (1..=8).collect(),
            folds: 5,
        }
    }
}

/// Cross-validation score of one K.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmScore {
    /// Number of components.
    pub n_components: usize,
    /// Mean log-likelihood per held-out frame.
    pub heldout_loglik: f64,
    /// Mean log-likelihood per training frame, averaged over folds.
    pub train_loglik: f64,
}

/// Cross-validation score of one window.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MotionScore {
    /// Window length.
    pub window: usize,
    /// Pooled held-out RMSE.
    pub heldout_rmse: f64,
    /// Training RMSE averaged over folds.
    pub train_rmse: f64,
}

/// Outcome of [`select`] (stored in the prior file's training record).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Selection {
    /// Folds used.
    pub folds: usize,
    /// Score of every candidate K.
    pub gmm: Vec<GmmScore>,
    /// Score of every candidate window.
    pub motion: Vec<MotionScore>,
    /// Chosen K.
    pub chosen_components: usize,
    /// Chosen window.
    pub chosen_window: usize,
}

/// Chooses K and the window by cross-validation over segments, with the other settings of `gmm` and
/// `motion` (their `n_components` / `window` are ignored).
pub fn select(
    data: &Dataset,
    gmm: &GmmOptions,
    motion: &MotionOptions,
    opts: &SelectOptions,
) -> anyhow::Result<Selection> {
    let n_seg = data.segments.len();
    let folds = opts.folds.min(n_seg);
    if folds < 2 {
        bail!("model selection needs at least 2 segments and 2 folds (have {n_seg} segments)");
    }
    if opts.components.is_empty() || opts.windows.is_empty() {
        bail!("model selection needs candidate components and windows");
    }
    let split = |f: usize| {
        (
            data.subset(|i| i % folds != f),
            data.subset(|i| i % folds == f),
        )
    };

    let mut gmm_scores = Vec::new();
    for &k in &opts.components {
        let (mut ll, mut frames, mut train) = (0.0, 0usize, 0.0);
        for f in 0..folds {
            let (tr, te) = split(f);
            let o = GmmOptions {
                n_components: k,
                ..gmm.clone()
            };
            let fit = fit_gmm(&tr.poses(), &o)
                .with_context(|| format!("GMM with {k} components, fold {f}"))?;
            let test = te.poses();
            ll -= test.iter().map(|x| fit.mixture.nll(x)).sum::<f64>();
            frames += test.len();
            train += fit.mean_log_likelihood / folds as f64;
        }
        gmm_scores.push(GmmScore {
            n_components: k,
            heldout_loglik: ll / frames as f64,
            train_loglik: train,
        });
    }

    let first_target = *opts.windows.iter().max().expect("non-empty");
    let mut motion_scores = Vec::new();
    for &w in &opts.windows {
        let (mut sq, mut n, mut train) = (0.0, 0usize, 0.0);
        for f in 0..folds {
            let (tr, te) = split(f);
            let segs: Vec<&[State]> = tr.segments.iter().map(|s| s.states.as_slice()).collect();
            let o = MotionOptions {
                window: w,
                ..motion.clone()
            };
            let fit =
                fit_motion(&segs, &o).with_context(|| format!("motion window {w}, fold {f}"))?;
            let test: Vec<&[State]> = te.segments.iter().map(|s| s.states.as_slice()).collect();
            let (r, m) = rmse(&fit.prior, &test, first_target);
            if m > 0 {
                sq += r * r * m as f64;
                n += m;
            }
            train += fit.train_rmse / folds as f64;
        }
        if n == 0 {
            bail!("no held-out segment is longer than {first_target} frames; try smaller windows");
        }
        motion_scores.push(MotionScore {
            window: w,
            heldout_rmse: (sq / n as f64).sqrt(),
            train_rmse: train,
        });
    }
    let chosen_components = gmm_scores
        .iter()
        .max_by(|a, b| a.heldout_loglik.total_cmp(&b.heldout_loglik))
        .expect("non-empty")
        .n_components;
    let chosen_window = motion_scores
        .iter()
        .min_by(|a, b| a.heldout_rmse.total_cmp(&b.heldout_rmse))
        .expect("non-empty")
        .window;
    Ok(Selection {
        folds,
        gmm: gmm_scores,
        motion: motion_scores,
        chosen_components,
        chosen_window,
    })
}
