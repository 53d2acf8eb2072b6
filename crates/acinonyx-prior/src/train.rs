//! End-to-end training: optional model selection, GMM pose prior, motion prior, metrics.

use crate::file::{Prior, TrainingInfo, TrainingMetrics};
use crate::gmm::{fit_gmm, GmmOptions};
use crate::motion::{fit_motion, MotionOptions};
use crate::select::{select, SelectOptions};
use crate::{Dataset, State};
use anyhow::Context;

/// Everything the trainer needs.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TrainOptions {
    /// EM settings.
    pub gmm: GmmOptions,
    /// Motion-model settings.
    pub motion: MotionOptions,
    /// When set, K and the window are chosen by cross-validation and override `gmm.n_components` and
    /// `motion.window`.
    pub select: Option<SelectOptions>,
}

/// Trains both priors on `data`.
pub fn train(data: &Dataset, opts: &TrainOptions) -> anyhow::Result<Prior> {
    let start = std::time::Instant::now();
    let mut gmm_opts = opts.gmm.clone();
    let mut motion_opts = opts.motion.clone();
    let selection = match &opts.select {
        Some(s) => {
            let sel = select(data, &gmm_opts, &motion_opts, s).context("model selection")?;
            gmm_opts.n_components = sel.chosen_components;
            motion_opts.window = sel.chosen_window;
            Some(sel)
        }
        None => None,
    };
    let poses = data.poses();
    let gmm = fit_gmm(&poses, &gmm_opts).context("fitting the GMM pose prior")?;
    let segs: Vec<&[State]> = data.segments.iter().map(|s| s.states.as_slice()).collect();
    let motion = fit_motion(&segs, &motion_opts).context("fitting the motion prior")?;
    let metrics = TrainingMetrics {
        gmm_mean_loglik_train: gmm.mean_log_likelihood,
        gmm_n_iter: gmm.n_iter,
        gmm_converged: gmm.converged,
        gmm_restart_logliks: gmm.restart_log_likelihoods.clone(),
        lr_train_samples: motion.n_samples,
        lr_train_rmse: motion.train_rmse,
        lr_nonzeros: motion.prior.nonzeros(),
        lr_n_iter: motion.n_iter,
        lr_converged: motion.converged,
        train_seconds: start.elapsed().as_secs_f64(),
    };
    Ok(Prior {
        pose: gmm.mixture,
        motion: motion.prior,
        training: TrainingInfo {
            data: data.source.clone(),
            n_segments: data.segments.len(),
            n_frames: data.n_frames(),
            gmm: gmm_opts,
            motion: motion_opts,
            selection,
            trainer: format!("acinonyx-prior {}", env!("CARGO_PKG_VERSION")),
        },
        metrics,
    })
}
