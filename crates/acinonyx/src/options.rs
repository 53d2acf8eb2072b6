//! What a reconstruction can be asked to do, with the defaults the CLI documents.

use anyhow::{bail, Result};
use std::path::PathBuf;

/// Reconstruction method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// Full trajectory estimation: the skeleton fitted to every keypoint of every frame at once.
    #[default]
    Fte,
    /// AcinoSet's pairwise triangulation baseline (no skeleton fit, no states).
    Tri,
    /// The kinematic FTE (data-driven with a prior), then contacts, then the physics stage: equations of
    /// motion, joint torques and ground reaction forces (needs a skeleton with inertias, motors, feet).
    Physics,
}

impl Method {
    /// The name used in `summary.json` and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Fte => "fte",
            Method::Tri => "tri",
            Method::Physics => "physics",
        }
    }
}

/// Options of [`crate::load_trial`] and [`crate::reconstruct`] (the CLI's `reconstruct` options).
#[derive(Clone, Debug)]
pub struct ReconstructOptions {
    /// First video frame (inclusive); default the first frame with data. Clamped to the data.
    pub start: Option<i64>,
    /// Last video frame (inclusive); default the last frame with data. Clamped to the data.
    pub end: Option<i64>,
    /// Cameras to use by name (one = monocular); default all.
    pub cameras: Option<Vec<String>>,
    /// Skeleton: built-in name or file; default metadata.json's, else `acinoset`.
    pub skeleton: Option<String>,
    /// Animal whose link parameters the skeleton uses; default metadata.json's.
    pub animal: Option<String>,
    /// Method.
    pub method: Method,
    /// Frame rate (Hz) when metadata.json has none.
    pub fps: Option<f64>,
    /// Likelihood threshold: points at or below it are ignored (points without likelihood are kept).
    pub likelihood: f64,
    /// Iteration cap of the main solve; default [`acinonyx_fte::default_max_iterations`] (the solve
    /// stops on convergence well before it).
    pub max_iterations: Option<usize>,
    /// For points without likelihood: after a first solve, drop those reprojecting farther (px) and
    /// solve again.
    pub outlier_px: Option<f64>,
    /// With one camera: σ (m/s) of the no-side-slip term; 0 = off.
    pub side_slip: f64,
    /// Data-driven prior file (`acinonyx prior train`).
    pub prior: Option<PathBuf>,
    /// With a prior: leave its pose term out.
    pub no_pose_prior: bool,
    /// With a prior: leave its motion term out.
    pub no_motion_prior: bool,
    /// Warm start from a states.csv instead of the data-driven initialisation.
    pub init_states: Option<PathBuf>,
    /// With one camera: the apparent lengths that place the initialisation in depth.
    pub mono_depth: acinonyx_fte::MonocularDepth,
    /// With one camera: solve the full problem for a few iterations from every start of the
    /// initialisation (the image motion's path, its mirror image, the paths at the depths of eight
    /// headings around the line of sight) and continue from the lowest objective. `None` (the default): on without a prior, off
    /// with one unless that one start's solve stops at the iteration cap (then the race runs too and the
    /// lower objective is kept; BENCHMARKS.md, "Monocular heading starts").
    pub mono_headings: Option<bool>,
    /// With one camera: the ground term's σ below and above the ground plane (m; an infinite σ above
    /// makes it a floor: feet never below the plane, free above it); None = off. Default: the floor,
    /// σ [`acinonyx_fte::DEFAULT_GROUND_FLOOR_SIGMA`].
    pub ground: Option<(f64, f64)>,
    /// The track of SLEAP analysis files to read (0 = the first, the default).
    pub track: Option<usize>,
    /// The unit of a calibration.toml's translations (default mm, Anipose's convention; Pose2Sim writes m).
    pub calibration_units: acinonyx_io::CalibrationUnits,
    /// `--method physics`: the contact schedule (the paper's contact JSON) instead of detecting it.
    pub contacts: Option<PathBuf>,
    /// `--method physics`: the ground plane's height (m, world z); default metadata.json's
    /// `ground_plane_height`, else estimated from the kinematic solution's feet.
    pub ground_height: Option<f64>,
    /// `--method physics`: iteration budget of the physics solve (default
    /// [`acinonyx_physics::PhysicsOptions`]'s).
    pub physics_iterations: Option<usize>,
    /// `--method physics`: half-width (m) of the band around the ground plane that a foot in stance stays
    /// in (default [`acinonyx_physics::PhysicsOptions`]'s 0.10, the paper's; its force-plate runs 0.03).
    pub stance_band: Option<f64>,
    /// `--method physics`: the largest horizontal force (body weights) along each direction of the
    /// friction pyramid (default [`acinonyx_physics::PhysicsOptions`]'s 5, the paper's; its force-plate
    /// runs 3).
    pub grf_xy_max: Option<f64>,
    /// `--refine-encoder`: the encoder angle of each frame of each camera on a motor becomes a parameter
    /// block of the FTE problem, tied to the logged angle and smoothed by a constant-acceleration model
    /// ([`acinonyx_fte::encoder`]); `None`: the logged angles are used as they are.
    pub refine_encoder: Option<acinonyx_fte::encoder::EncoderRefinement>,
}

impl Default for ReconstructOptions {
    fn default() -> Self {
        ReconstructOptions {
            start: None,
            end: None,
            cameras: None,
            skeleton: None,
            animal: None,
            method: Method::Fte,
            fps: None,
            likelihood: 0.5,
            max_iterations: None,
            outlier_px: None,
            side_slip: acinonyx_fte::DEFAULT_SIDE_SLIP_SIGMA,
            prior: None,
            no_pose_prior: false,
            no_motion_prior: false,
            init_states: None,
            mono_depth: acinonyx_fte::MonocularDepth::default(),
            mono_headings: None,
            ground: GroundSigma::default().0,
            track: None,
            calibration_units: acinonyx_io::CalibrationUnits::Mm,
            contacts: None,
            ground_height: None,
            physics_iterations: None,
            stance_band: None,
            grf_xy_max: None,
            refine_encoder: None,
        }
    }
}

impl ReconstructOptions {
    /// Reject option values that cannot mean anything, naming the option and what it expects.
    pub fn validate(&self) -> Result<()> {
        if let (Some(s), Some(e)) = (self.start, self.end) {
            if s > e {
                bail!("--start {s} is after --end {e}");
            }
        }
        if let Some(cams) = &self.cameras {
            if cams.is_empty() || cams.iter().any(|c| c.trim().is_empty()) {
                bail!("--cameras: expected camera names separated by commas (e.g. cam1,cam3), got an empty name");
            }
            for (i, c) in cams.iter().enumerate() {
                if cams[..i].contains(c) {
                    bail!("--cameras: camera '{c}' is listed twice");
                }
            }
        }
        if !(self.likelihood.is_finite() && (0.0..1.0).contains(&self.likelihood)) {
            bail!(
                "--likelihood must be a threshold in [0, 1) (points at or below it are ignored), got {}",
                self.likelihood
            );
        }
        if let Some(fps) = self.fps {
            if !(fps.is_finite() && fps > 0.0 && fps <= 100_000.0) {
                bail!("--fps must be a frame rate in (0, 100000] Hz, got {fps}");
            }
        }
        if let Some(px) = self.outlier_px {
            if !(px.is_finite() && px > 0.0) {
                bail!("--outlier-px must be a distance > 0 (px), got {px}");
            }
        }
        if !(self.side_slip.is_finite() && self.side_slip >= 0.0) {
            bail!(
                "--side-slip must be a finite σ ≥ 0 (m/s), got {}",
                self.side_slip
            );
        }
        if let Some((below, above)) = self.ground {
            if !(below.is_finite() && below > 0.0 && above > 0.0) {
                bail!("--ground-sigma: expected σ > 0 (m) below the ground plane and σ > 0 or none above it, got {below},{above}");
            }
        }
        if self.method == Method::Tri {
            let fte_only = [
                (self.prior.is_some(), "--prior"),
                (self.init_states.is_some(), "--init-states"),
                (self.max_iterations.is_some(), "--max-iterations"),
                (self.outlier_px.is_some(), "--outlier-px"),
            ];
            if let Some((_, name)) = fte_only.iter().find(|(set, _)| *set) {
                bail!(
                    "{name} applies to --method fte only (tri triangulates each frame on its own)"
                );
            }
        }
        if self.method != Method::Physics {
            let physics_only = [
                (self.contacts.is_some(), "--contacts"),
                (self.ground_height.is_some(), "--ground-height"),
                (self.physics_iterations.is_some(), "--physics-iterations"),
                (self.stance_band.is_some(), "--stance-band"),
                (self.grf_xy_max.is_some(), "--grf-xy-max"),
            ];
            if let Some((_, name)) = physics_only.iter().find(|(set, _)| *set) {
                bail!("{name} applies to --method physics only");
            }
        }
        if let Some(g) = self.ground_height {
            if !(g.is_finite() && g.abs() <= 1000.0) {
                bail!("--ground-height must be a finite height (m), got {g}");
            }
        }
        if let Some(b) = self.stance_band {
            if !(b.is_finite() && b > 0.0 && b <= 10.0) {
                bail!("--stance-band must be a half-width in m, above 0 and at most 10, got {b}");
            }
        }
        if let Some(f) = self.grf_xy_max {
            if !(f.is_finite() && f > 0.0 && f <= 100.0) {
                bail!("--grf-xy-max must be a force in body weights, above 0 and at most 100, got {f}");
            }
        }
        if let Some(r) = &self.refine_encoder {
            if self.method != Method::Fte {
                bail!("--refine-encoder applies to --method fte only");
            }
            if !(r.sd_rad.is_finite() && r.sd_rad > 0.0) {
                bail!(
                    "--encoder-sd-mrad must be a σ > 0 (mrad), got {}",
                    r.sd_rad * 1e3
                );
            }
            if !(r.accel_sd.is_finite() && r.accel_sd > 0.0) {
                bail!(
                    "--encoder-accel-sd must be a σ > 0 (rad/s²), got {}",
                    r.accel_sd
                );
            }
        }
        if self.physics_iterations == Some(0) {
            bail!("--physics-iterations must be at least 1");
        }
        if self.prior.is_none() && (self.no_pose_prior || self.no_motion_prior) {
            bail!("--no-pose-prior and --no-motion-prior need --prior");
        }
        Ok(())
    }
}

/// `--ground-sigma`'s value: the ground term's σ's below and above the plane (above: infinite for a
/// floor), or none (`off`). Parsed by [`parse_ground_sigma`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GroundSigma(pub Option<(f64, f64)>);

impl Default for GroundSigma {
    /// The floor with σ [`acinonyx_fte::DEFAULT_GROUND_FLOOR_SIGMA`] below the plane.
    fn default() -> Self {
        GroundSigma(Some((
            acinonyx_fte::DEFAULT_GROUND_FLOOR_SIGMA,
            f64::INFINITY,
        )))
    }
}

/// As `--ground-sigma` is written: `off`, `BELOW` (a floor) or `BELOW,ABOVE`.
impl std::fmt::Display for GroundSigma {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            None => f.write_str("off"),
            Some((below, above)) if above == f64::INFINITY => write!(f, "{below}"),
            Some((below, above)) => write!(f, "{below},{above}"),
        }
    }
}

impl std::str::FromStr for GroundSigma {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        parse_ground_sigma(s).map(GroundSigma)
    }
}

/// The ground term's σ's from `--ground-sigma`'s text: `off` (none), `BELOW` (a floor: σ below the
/// plane, none above) or `BELOW,ABOVE`, σ's in m.
pub fn parse_ground_sigma(s: &str) -> Result<Option<(f64, f64)>, String> {
    if s.trim() == "off" {
        return Ok(None);
    }
    let num = |x: &str| {
        x.trim()
            .parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| format!("expected a σ > 0 in m, got `{x}`"))
    };
    match s.split(',').collect::<Vec<_>>().as_slice() {
        [a] => Ok(Some((num(a)?, f64::INFINITY))),
        [a, b] => Ok(Some((num(a)?, num(b)?))),
        _ => Err(format!(
            "expected BELOW, BELOW,ABOVE (σ's in m) or `off`, got `{s}`"
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bad(f: impl FnOnce(&mut ReconstructOptions), expect: &str) {
        let mut o = ReconstructOptions::default();
        f(&mut o);
        let e = o.validate().expect_err(expect).to_string();
        assert!(e.contains(expect), "{e}");
    }

    #[test]
    fn defaults_are_valid() {
        ReconstructOptions::default().validate().unwrap();
    }

    #[test]
    fn meaningless_values_are_rejected_by_name() {
        bad(|o| o.outlier_px = Some(-5.0), "--outlier-px");
        bad(|o| o.outlier_px = Some(f64::NAN), "--outlier-px");
        bad(|o| o.likelihood = f64::NAN, "--likelihood");
        bad(|o| o.likelihood = 2.0, "--likelihood");
        bad(|o| o.likelihood = 1.0, "--likelihood");
        bad(
            |o| o.cameras = Some(vec!["cam1".into(), "cam1".into()]),
            "listed twice",
        );
        bad(|o| o.cameras = Some(vec![String::new()]), "--cameras");
        bad(|o| o.cameras = Some(vec![]), "--cameras");
        bad(|o| o.side_slip = -1.0, "--side-slip");
        bad(|o| o.fps = Some(0.0), "--fps");
        bad(
            |o| {
                o.start = Some(10);
                o.end = Some(5)
            },
            "after --end",
        );
        bad(
            |o| {
                o.method = Method::Tri;
                o.prior = Some("p.json".into())
            },
            "--prior applies to --method fte",
        );
        bad(|o| o.no_pose_prior = true, "need --prior");
        bad(
            |o| o.contacts = Some("c.json".into()),
            "--contacts applies to --method physics",
        );
        bad(
            |o| {
                o.method = Method::Physics;
                o.ground_height = Some(f64::NAN)
            },
            "--ground-height",
        );
        bad(
            |o| o.stance_band = Some(0.03),
            "--stance-band applies to --method physics",
        );
        bad(
            |o| {
                o.method = Method::Physics;
                o.stance_band = Some(0.0)
            },
            "--stance-band must be a half-width",
        );
    }

    #[test]
    fn ground_sigma_text_is_off_a_floor_or_a_pair() {
        assert_eq!(parse_ground_sigma("off"), Ok(None));
        assert_eq!(parse_ground_sigma("0.02"), Ok(Some((0.02, f64::INFINITY))));
        assert_eq!(parse_ground_sigma("0.03,0.15"), Ok(Some((0.03, 0.15))));
        for text in ["off", "0.02", "0.03,0.15"] {
            let g: GroundSigma = text.parse().unwrap();
            assert_eq!(g.to_string(), text);
        }
        assert_eq!(GroundSigma::default().to_string(), "0.02");
        for bad in ["", "0", "-1", "a", "0.1,0", "0.1,0.2,0.3", "inf", "nan"] {
            assert!(parse_ground_sigma(bad).is_err(), "{bad}");
        }
    }
}
