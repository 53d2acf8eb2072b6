//! Fitting the noise model to real trials: each trial's 2-D points against the reprojections of its
//! ground truth (`reference/gt_multiview.json` by default), per marker over all trials and cameras.
//!
//! A marker-view is *in view* when its true position reprojects inside the image
//! ([`crate::trial::view`]); in view, it is *missing* when the trial has no point for it, otherwise its
//! residual is `e = point − reprojection`. Per marker, the residuals are fitted by EM as a mixture of
//! two zero-mean isotropic 2-D Gaussians, the core (σ) and the outliers (σ_out, rate r); a residual
//! whose outlier responsibility exceeds ½ counts as an outlier for the persistence, the fraction of
//! consecutive frame pairs whose first is an outlier (missing) that is one too. The `default` entry is
//! the same fit over all markers pooled.
//!
//! The ground truth is itself an estimate (the paper's multi-view FTE), so σ includes its error as
//! seen in the image: the model describes the points relative to the best available 3-D answer, which
//! is what a reconstruction is scored against.

use crate::noise::{MarkerNoise, NoiseModel, FORMAT};
use crate::trial::{trial_cameras, view};
use anyhow::{bail, Context, Result};
use std::collections::BTreeMap;
use std::path::Path;

/// One in-view marker-view over time: `None` missing, else the residual (px).
pub type Track = Vec<Option<[f64; 2]>>;

/// What the fit saw of one trial.
#[derive(Clone, Debug, Default)]
pub struct TrialResiduals {
    /// Per marker name, one track per camera (runs of consecutive in-view frames).
    pub tracks: BTreeMap<String, Vec<Track>>,
    /// Median distance (m) from the cameras to the true markers.
    pub median_depth_m: f64,
}

/// Collects the residuals of a trial folder against a reference (positions in a file
/// `acinonyx evaluate` reads).
pub fn trial_residuals(dir: &Path, reference: &Path) -> Result<TrialResiduals> {
    let truth = acinonyx_eval::read_trajectory(reference, &Default::default())
        .with_context(|| format!("{}: reading the reference", reference.display()))?;
    let trial = acinonyx_io::load_trial(dir, &Default::default())?;
    let (cams, _) = trial_cameras(dir, None)?;
    let mut out = TrialResiduals::default();
    let mut depths = vec![];
    for (c, cam) in cams.iter().enumerate() {
        let model = cam.model()?;
        let ext = *model.extrinsics_at(0).expect("fixed pose");
        let det = &trial.detections[c];
        for (l, name) in truth.marker_names.iter().enumerate() {
            let mut run: Track = vec![];
            let mut runs = vec![];
            for (k, f) in truth.frames.iter().enumerate() {
                let x = truth.positions[k][l];
                let uv = x
                    .iter()
                    .all(|v| v.is_finite())
                    .then(|| view(&model, &ext, x))
                    .flatten();
                let Some(uv) = uv else {
                    if !run.is_empty() {
                        runs.push(std::mem::take(&mut run));
                    }
                    continue;
                };
                let o = cam.centre();
                depths.push(
                    ((x[0] - o[0]).powi(2) + (x[1] - o[1]).powi(2) + (x[2] - o[2]).powi(2)).sqrt(),
                );
                let p = det
                    .get(*f, name)
                    .filter(|p| p.x.is_finite() && p.y.is_finite());
                run.push(p.map(|p| [p.x - uv[0], p.y - uv[1]]));
            }
            if !run.is_empty() {
                runs.push(run);
            }
            out.tracks.entry(name.clone()).or_default().extend(runs);
        }
    }
    depths.sort_by(f64::total_cmp);
    out.median_depth_m = depths.get(depths.len() / 2).copied().unwrap_or(f64::NAN);
    Ok(out)
}

/// EM fit of the two-Gaussian mixture to 2-D residuals: (σ, σ_out, outlier rate, responsibilities).
pub fn fit_mixture(e: &[[f64; 2]]) -> Result<(f64, f64, f64, Vec<f64>)> {
    if e.len() < 10 {
        bail!("{} residuals: too few to fit the noise (need 10)", e.len());
    }
    let r2: Vec<f64> = e.iter().map(|v| v[0] * v[0] + v[1] * v[1]).collect();
    let mut abs: Vec<f64> = e.iter().flat_map(|v| [v[0].abs(), v[1].abs()]).collect();
    abs.sort_by(f64::total_cmp);
    let mut sc: f64 = (1.4826 * abs[abs.len() / 2]).max(1e-3);
    let mut so = 8.0 * sc;
    let mut rate: f64 = 0.05;
    let mut gamma = vec![0.0; e.len()];
    for _ in 0..500 {
        let (mut w0, mut s0, mut w1, mut s1) = (0.0, 0.0, 0.0, 0.0);
        for (g, &r) in gamma.iter_mut().zip(&r2) {
            // Log-densities of a 2-D isotropic Gaussian, −log(2πσ²) − r²/(2σ²), without the 2π.
            let lc = (1.0 - rate).ln() - 2.0 * sc.ln() - r / (2.0 * sc * sc);
            let lo = rate.ln() - 2.0 * so.ln() - r / (2.0 * so * so);
            *g = 1.0 / (1.0 + (lc - lo).exp());
            w0 += 1.0 - *g;
            s0 += (1.0 - *g) * r;
            w1 += *g;
            s1 += *g * r;
        }
        let (sc_new, so_new) = (
            (s0 / (2.0 * w0)).sqrt(),
            (s1 / (2.0 * w1.max(1e-12))).sqrt(),
        );
        let rate_new = (w1 / e.len() as f64).clamp(1e-6, 0.5);
        let done = (sc_new - sc).abs() < 1e-9 * sc && (rate_new - rate).abs() < 1e-9;
        sc = sc_new.max(1e-3);
        // The tail is the wider component by definition.
        so = so_new.max(2.0 * sc);
        rate = rate_new;
        if done {
            break;
        }
    }
    Ok((sc, so, rate, gamma))
}

/// P(state at k+1 | state at k) over consecutive pairs of `tracks` (`state(k)` says whether frame k is
/// in the state); `fallback` (the rate) when no frame is.
fn persistence(tracks: &[Vec<bool>], fallback: f64) -> f64 {
    let (mut n, mut stay) = (0usize, 0usize);
    for t in tracks {
        for w in t.windows(2) {
            if w[0] {
                n += 1;
                stay += w[1] as usize;
            }
        }
    }
    if n == 0 {
        fallback
    } else {
        (stay as f64 / n as f64).min(0.99)
    }
}

/// Fits one marker's noise to its tracks.
pub fn fit_marker(tracks: &[Track]) -> Result<MarkerNoise> {
    let present: Vec<[f64; 2]> = tracks.iter().flatten().flatten().copied().collect();
    let (sigma, outlier_sigma, outlier_rate, gamma) = fit_mixture(&present)?;
    let n_views: usize = tracks.iter().map(Vec::len).sum();
    let missing_rate = (n_views - present.len()) as f64 / n_views as f64;
    let mut g = gamma.iter();
    let outlier_tracks: Vec<Vec<bool>> = tracks
        .iter()
        .map(|t| {
            t.iter()
                .filter(|p| p.is_some())
                .map(|_| *g.next().expect("one responsibility per point") > 0.5)
                .collect()
        })
        .collect();
    let missing_tracks: Vec<Vec<bool>> = tracks
        .iter()
        .map(|t| t.iter().map(Option::is_none).collect())
        .collect();
    let round = |v: f64, d: i32| (v * 10f64.powi(d)).round() / 10f64.powi(d);
    let m = MarkerNoise {
        sigma_px: round(sigma, 3),
        outlier_rate: round(outlier_rate, 5),
        outlier_sigma_px: round(outlier_sigma, 2),
        outlier_persistence: round(persistence(&outlier_tracks, outlier_rate), 4),
        missing_rate: round(missing_rate.min(0.99), 5),
        missing_persistence: round(persistence(&missing_tracks, missing_rate), 4),
        n_points: present.len(),
    };
    Ok(m)
}

/// Fits the noise model to trials (folders with `reference_rel`, e.g. `reference/gt_multiview.json`).
pub fn fit_trials(trials: &[impl AsRef<Path>], reference_rel: &Path) -> Result<NoiseModel> {
    if trials.is_empty() {
        bail!("no trials to fit the noise model to");
    }
    let mut by_marker: BTreeMap<String, Vec<Track>> = BTreeMap::new();
    let mut notes = vec![];
    let mut names = vec![];
    for t in trials {
        let t = t.as_ref();
        let r = trial_residuals(t, &t.join(reference_rel))?;
        notes.push(format!(
            "{}: median camera–marker distance {:.1} m",
            t.display(),
            r.median_depth_m
        ));
        names.push(t.file_name().map_or(t.display().to_string(), |n| {
            n.to_string_lossy().into_owned()
        }));
        for (m, tr) in r.tracks {
            by_marker.entry(m).or_default().extend(tr);
        }
    }
    let mut markers = BTreeMap::new();
    for (m, tr) in &by_marker {
        markers.insert(
            m.clone(),
            fit_marker(tr).with_context(|| format!("marker {m}"))?,
        );
    }
    let pooled: Vec<Track> = by_marker.values().flatten().cloned().collect();
    let default = fit_marker(&pooled)?;
    let mut radii: Vec<f64> = pooled
        .iter()
        .flatten()
        .flatten()
        .map(|e| (e[0] * e[0] + e[1] * e[1]).sqrt())
        .collect();
    radii.sort_by(f64::total_cmp);
    let q = |p: f64| radii[((p * radii.len() as f64) as usize).min(radii.len() - 1)];
    notes.push(format!(
        "measured radial residual |e| (px): median {:.1}, p90 {:.1}, p95 {:.1}, p99 {:.1}; beyond 50 px {:.1} %, beyond 100 px {:.1} %",
        q(0.5),
        q(0.9),
        q(0.95),
        q(0.99),
        100.0 * radii.iter().filter(|&&r| r > 50.0).count() as f64 / radii.len() as f64,
        100.0 * radii.iter().filter(|&&r| r > 100.0).count() as f64 / radii.len() as f64
    ));
    notes.insert(
        0,
        format!(
            "acinonyx synth fit-noise: 2-D points minus the reprojection of {} (in view: inside the image), per marker over all cameras; EM fit of a 2-component isotropic Gaussian mixture (core, outliers); persistences over consecutive frames",
            reference_rel.display()
        ),
    );
    Ok(NoiseModel {
        format: FORMAT.into(),
        version: 1,
        source: names.join(", "),
        notes,
        default,
        markers,
    })
}

/// The model as a Markdown table (one row per marker, then the pooled default).
pub fn markdown_table(m: &NoiseModel) -> String {
    let mut s = String::from(
        "| marker | σ core (px) | outliers (%) | σ outliers (px) | outlier persistence | missing (%) | missing persistence | points |\n|---|---|---|---|---|---|---|---|\n",
    );
    let row = |s: &mut String, name: &str, n: &MarkerNoise| {
        s.push_str(&format!(
            "| {name} | {:.1} | {:.1} | {:.0} | {:.2} | {:.2} | {:.2} | {} |\n",
            n.sigma_px,
            100.0 * n.outlier_rate,
            n.outlier_sigma_px,
            n.outlier_persistence,
            100.0 * n.missing_rate,
            n.missing_persistence,
            n.n_points
        ))
    };
    for (name, n) in &m.markers {
        row(&mut s, name, n);
    }
    row(&mut s, "**all markers**", &m.default);
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::noise::corrupt_track;
    use rand::SeedableRng;

    #[test]
    fn the_fit_recovers_the_noise_it_is_given() {
        let truth = MarkerNoise {
            sigma_px: 6.0,
            outlier_rate: 0.06,
            outlier_sigma_px: 80.0,
            outlier_persistence: 0.6,
            missing_rate: 0.03,
            missing_persistence: 0.5,
            n_points: 0,
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let tracks: Vec<Track> = (0..200)
            .map(|_| corrupt_track(&truth, &vec![Some([0.0, 0.0]); 100], &mut rng))
            .collect();
        let f = fit_marker(&tracks).unwrap();
        println!("{f:?}");
        assert!((f.sigma_px - 6.0).abs() < 0.2, "{f:?}");
        assert!((f.outlier_rate - 0.06).abs() < 0.01, "{f:?}");
        assert!((f.outlier_sigma_px - 80.0).abs() < 6.0, "{f:?}");
        assert!((f.outlier_persistence - 0.6).abs() < 0.06, "{f:?}");
        assert!((f.missing_rate - 0.03).abs() < 0.005, "{f:?}");
        assert!((f.missing_persistence - 0.5).abs() < 0.06, "{f:?}");
        // Pure Gaussian noise: next to no outliers.
        let g = MarkerNoise {
            outlier_rate: 0.0,
            missing_rate: 0.0,
            ..truth
        };
        let tracks: Vec<Track> = (0..50)
            .map(|_| corrupt_track(&g, &vec![Some([0.0, 0.0]); 100], &mut rng))
            .collect();
        let f = fit_marker(&tracks).unwrap();
        assert!(
            (f.sigma_px - 6.0).abs() < 0.3 && f.outlier_rate < 0.02,
            "{f:?}"
        );
        assert!(fit_mixture(&[[0.0, 1.0]; 3]).is_err());
    }
}
