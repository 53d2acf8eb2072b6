//! Command-line hook for `acinonyx prior train` (the binary wires [`PriorTrainArgs`] as a subcommand).

use crate::gmm::GmmOptions;
use crate::motion::{LrMethod, MotionFrame, MotionOptions};
use crate::select::SelectOptions;
use crate::train::{train, TrainOptions};
use crate::Dataset;
use anyhow::Context;
use std::path::PathBuf;

/// Arguments of `prior train`.
#[derive(clap::Args, Debug, Clone)]
pub struct PriorTrainArgs {
    /// Training trajectories: a pose-dataset CSV (`segment,frame,<28 coordinates>…`) or a folder whose
    /// `states.csv` files (`frame,<28 coordinates>`) are one segment each.
    #[arg(long, value_name = "FILE|DIR")]
    pub data: PathBuf,
    /// Output prior file (JSON, format `acinonyx-prior` version 1).
    #[arg(long, value_name = "PRIOR")]
    pub out: PathBuf,
    /// Number of GMM components K (ignored with --select).
    #[arg(long, value_name = "K", default_value_t = 5)]
    pub components: usize,
    /// Motion window: number of past frames (ignored with --select).
    #[arg(long, value_name = "W", default_value_t = 4)]
    pub window: usize,
    /// Choose K (1..=8) and the window (1..=8) by 5-fold cross-validation over segments.
    #[arg(long)]
    pub select: bool,
    /// Motion regression: multi-task Lasso or ordinary least squares.
    #[arg(long, value_enum, default_value_t = LrMethod::Lasso)]
    pub method: LrMethod,
    /// Lasso penalty α.
    #[arg(long, default_value_t = 1e-2)]
    pub alpha: f64,
    /// Frame of the motion model: `heading` — each state relative to the previous frame's position
    /// and heading, so the model does not depend on where the training animals ran or which way —
    /// or `absolute`, the paper's world coordinates (which carry the training trials' positions and
    /// directions into every reconstruction).
    #[arg(long, value_enum, default_value_t = MotionFrame::Heading)]
    pub motion_frame: MotionFrame,
    /// Random seed (k-means++ initialisation).
    #[arg(long, default_value_t = 42)]
    pub seed: u64,
    /// Number of EM restarts (best log-likelihood kept).
    #[arg(long, default_value_t = 4)]
    pub restarts: usize,
    /// What the training coordinates are. `paper`: the monocular paper's reduced coordinates (Euler
    /// differences for the legs, as in its `dataset_full_pose.csv`), converted into cheetah-24's (hinge
    /// angles for the legs) before training; `skeleton`: already cheetah-24's (the `states.csv` of
    /// reconstructions). `auto`: `paper` for a pose-dataset CSV, `skeleton` for a folder.
    #[arg(long, value_enum, default_value_t = Coordinates::Auto)]
    pub coordinates: Coordinates,
    /// Leave out the segment with this name (the `segment` value of a pose-dataset CSV, or a
    /// `states.csv`'s folder relative to `--data`; the pieces a frame gap split it into go with it).
    /// Repeat for several. For leave-one-segment-out studies.
    #[arg(long, value_name = "NAME")]
    pub exclude_segment: Vec<String>,
}

/// `data` without the segments named in `exclude` (a segment and the pieces `NAME#2`, `NAME#3`, … a
/// frame gap split it into). A name that matches no segment is an error naming the data and listing
/// the segments.
pub fn exclude_segments(mut data: Dataset, exclude: &[String]) -> anyhow::Result<Dataset> {
    let base = |name: &str| name.split('#').next().unwrap_or(name).to_string();
    for e in exclude {
        if !data.segments.iter().any(|s| base(&s.name) == *e) {
            let mut names: Vec<String> = data.segments.iter().map(|s| base(&s.name)).collect();
            names.dedup();
            anyhow::bail!(
                "--exclude-segment {e}: {} has no segment named `{e}` (its segments: {})",
                data.source,
                names.join(", ")
            );
        }
    }
    data.segments.retain(|s| !exclude.contains(&base(&s.name)));
    if data.segments.is_empty() {
        anyhow::bail!(
            "--exclude-segment leaves no segment of {} to train on",
            data.source
        );
    }
    Ok(data)
}

/// The coordinates of the training data (see [`PriorTrainArgs::coordinates`]).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum Coordinates {
    /// `paper` for a file, `skeleton` for a folder.
    Auto,
    /// The monocular paper's reduced coordinates (converted).
    Paper,
    /// cheetah-24's own coordinates (used as they are).
    Skeleton,
}

impl PriorTrainArgs {
    /// The training options these arguments stand for.
    pub fn options(&self) -> TrainOptions {
        TrainOptions {
            gmm: GmmOptions {
                n_components: self.components,
                restarts: self.restarts,
                seed: self.seed,
                ..GmmOptions::default()
            },
            motion: MotionOptions {
                window: self.window,
                method: self.method,
                alpha: self.alpha,
                frame: self.motion_frame,
                ..MotionOptions::default()
            },
            select: self.select.then(SelectOptions::default),
        }
    }
}

/// Reads `--data` (without the `--exclude-segment` segments), converts the paper's coordinates where
/// `--coordinates` says so and trains a prior with these arguments' options; writes and prints nothing
/// (`--out` is not used). What `acinonyx prior train`, the benchmark and the Python package's
/// `train_prior` run. Returns the prior and the seconds spent reading the data.
pub fn train_from_args(args: &PriorTrainArgs) -> anyhow::Result<(crate::Prior, f64)> {
    let start = std::time::Instant::now();
    let mut data = exclude_segments(Dataset::load(&args.data)?, &args.exclude_segment)?;
    let paper = match args.coordinates {
        Coordinates::Auto => !args.data.is_dir(),
        Coordinates::Paper => true,
        Coordinates::Skeleton => false,
    };
    if paper {
        // The paper's leg Euler differences do not determine the pose; the prior is trained on the
        // hinge angles the solver uses (acinonyx_model::builtin::cheetah24_from_paper_coords).
        for seg in &mut data.segments {
            for x in &mut seg.states {
                *x = acinonyx_model::builtin::cheetah24_from_paper_coords(x);
            }
        }
    }
    let load_s = start.elapsed().as_secs_f64();
    Ok((train(&data, &args.options())?, load_s))
}

/// Trains a prior, writes it atomically to `--out` and prints the training metrics.
pub fn run_train(args: &PriorTrainArgs) -> anyhow::Result<()> {
    let (prior, load_s) = train_from_args(args)?;
    prior
        .write(&args.out)
        .with_context(|| format!("writing the prior to {}", args.out.display()))?;
    let t = &prior.training;
    let m = &prior.metrics;
    if let Some(sel) = &t.selection {
        println!("model selection ({}-fold over segments):", sel.folds);
        for s in &sel.gmm {
            println!(
                "  K = {}: held-out log-lik/frame {:.3}, train {:.3}",
                s.n_components, s.heldout_loglik, s.train_loglik
            );
        }
        for s in &sel.motion {
            println!(
                "  window {}: held-out RMSE {:.5}, train {:.5}",
                s.window, s.heldout_rmse, s.train_rmse
            );
        }
        println!(
            "  chosen: K = {}, window {}",
            sel.chosen_components, sel.chosen_window
        );
    }
    println!(
        "data: {} segments, {} frames ({load_s:.3} s to read)",
        t.n_segments, t.n_frames
    );
    println!(
        "GMM K = {}: train log-lik/frame {:.4} ({} EM iterations, {}; restarts {:?})",
        t.gmm.n_components,
        m.gmm_mean_loglik_train,
        m.gmm_n_iter,
        if m.gmm_converged {
            "converged"
        } else {
            "NOT converged"
        },
        m.gmm_restart_logliks
            .iter()
            .map(|v| (v * 1e4).round() / 1e4)
            .collect::<Vec<_>>()
    );
    println!(
        "motion {} window {} ({} frame): train RMSE {:.5} on {} samples, {} non-zero coefficients{}",
        t.motion.method,
        t.motion.window,
        t.motion.frame,
        m.lr_train_rmse,
        m.lr_train_samples,
        m.lr_nonzeros,
        if t.motion.method == LrMethod::Lasso {
            format!(
                " ({} sweeps, {})",
                m.lr_n_iter,
                if m.lr_converged {
                    "converged"
                } else {
                    "NOT converged"
                }
            )
        } else {
            String::new()
        }
    );
    println!(
        "trained in {:.3} s; wrote {}",
        m.train_seconds,
        args.out.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Prior, COORD_NAMES};
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: PriorTrainArgs,
    }

    fn write_folder(dir: &std::path::Path) {
        let data = crate::file::tests::synthetic();
        for s in &data.segments {
            let d = dir.join(format!("trial{}", s.name));
            std::fs::create_dir_all(&d).unwrap();
            let mut text = format!("frame,{}\n", COORD_NAMES.join(","));
            for (f, x) in s.frames.iter().zip(&s.states) {
                let row: Vec<String> = x.iter().map(|v| v.to_string()).collect();
                text += &format!("{f},{}\n", row.join(","));
            }
            std::fs::write(d.join("states.csv"), text).unwrap();
        }
    }

    #[test]
    fn trains_from_a_reconstruction_folder_with_selection() {
        let dir = tempfile::tempdir().unwrap();
        write_folder(dir.path());
        let out = dir.path().join("prior.json");
        let cli = Cli::parse_from([
            "x",
            "--data",
            dir.path().to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--select",
            "--restarts",
            "2",
        ]);
        assert_eq!(cli.args.components, 5);
        run_train(&cli.args).unwrap();
        let p = Prior::read(&out).unwrap();
        let sel = p.training.selection.as_ref().unwrap();
        assert_eq!(sel.folds, 3);
        assert_eq!(sel.gmm.len(), 8);
        assert_eq!(p.pose.n_components(), sel.chosen_components);
        assert_eq!(p.motion.window(), sel.chosen_window);
        assert_eq!(p.training.n_segments, 3);
        assert!(
            p.metrics.lr_train_rmse < 0.05,
            "{}",
            p.metrics.lr_train_rmse
        );
    }

    #[test]
    fn exclude_segment_drops_it_and_names_unknown_ones() {
        let data = crate::file::tests::synthetic();
        let names: Vec<String> = data.segments.iter().map(|s| s.name.clone()).collect();
        let kept = exclude_segments(data.clone(), &[names[1].clone()]).unwrap();
        assert_eq!(kept.segments.len(), data.segments.len() - 1);
        assert!(kept.segments.iter().all(|s| s.name != names[1]));
        let e = exclude_segments(data.clone(), &["nope".into()])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("no segment named `nope`") && e.contains(&names[0]),
            "{e}"
        );
        let e = exclude_segments(data, &names).unwrap_err().to_string();
        assert!(e.contains("leaves no segment"), "{e}");
    }

    #[test]
    fn bad_data_is_an_error_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let data = dir.path().join("d.csv");
        std::fs::write(&data, "segment,frame,base_x\n0,0,1\n").unwrap();
        let out = dir.path().join("prior.json");
        let cli = Cli::parse_from([
            "x",
            "--data",
            data.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        let e = run_train(&cli.args).unwrap_err().to_string();
        assert!(e.contains("missing column `base_y`"), "{e}");
        assert!(!out.exists());
    }
}
