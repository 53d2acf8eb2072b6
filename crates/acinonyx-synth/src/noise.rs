//! The detection noise model: per marker a Gaussian core, a heavy tail of outliers and missing points,
//! each of the last two a two-state Markov chain over frames (so they come in episodes), and how a
//! synthetic trial draws from it.
//!
//! A point of marker `l` in frame `k` is missing with the missing chain in its "missing" state;
//! otherwise it is the true reprojection plus an offset drawn from an isotropic 2-D Gaussian of
//! standard deviation `sigma_px` per axis (outlier chain in its "good" state) or `outlier_sigma_px`
//! ("outlier" state). Each chain is given by its stationary rate `r` (the fraction of frames in the
//! state) and its persistence `s` = P(state at k+1 | state at k): it enters the state from the other
//! with probability `r(1 − s)/(1 − r)`, and starts (first frame) in it with probability `r`.

use anyhow::{bail, Context, Result};
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The noise model fitted to the development trials (`acinonyx synth fit-noise`), compiled in.
pub const DEFAULT_NOISE_JSON: &str = include_str!("../noise-default.json");

/// Format name in the noise file.
pub const FORMAT: &str = "acinonyx-noise";

/// The noise of one marker (pixels, rates in [0, 1)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarkerNoise {
    /// Standard deviation per image axis of the Gaussian core (px).
    pub sigma_px: f64,
    /// Stationary fraction of outlier points among the present ones.
    pub outlier_rate: f64,
    /// Standard deviation per image axis of an outlier's offset (px).
    pub outlier_sigma_px: f64,
    /// P(outlier in frame k+1 | outlier in frame k).
    pub outlier_persistence: f64,
    /// Stationary fraction of missing points.
    pub missing_rate: f64,
    /// P(missing in frame k+1 | missing in frame k).
    pub missing_persistence: f64,
    /// Points the fit used (0 for a hand-written model).
    #[serde(default)]
    pub n_points: usize,
}

impl MarkerNoise {
    /// No noise at all: points are the exact reprojections, none missing.
    pub fn zero() -> Self {
        MarkerNoise {
            sigma_px: 0.0,
            outlier_rate: 0.0,
            outlier_sigma_px: 0.0,
            outlier_persistence: 0.0,
            missing_rate: 0.0,
            missing_persistence: 0.0,
            n_points: 0,
        }
    }

    fn validate(&self, what: &str) -> Result<()> {
        let fields = [
            ("sigma_px", self.sigma_px, f64::INFINITY),
            ("outlier_sigma_px", self.outlier_sigma_px, f64::INFINITY),
            ("outlier_rate", self.outlier_rate, 1.0),
            ("outlier_persistence", self.outlier_persistence, 1.0),
            ("missing_rate", self.missing_rate, 1.0),
            ("missing_persistence", self.missing_persistence, 1.0),
        ];
        for (name, v, hi) in fields {
            let ok = if hi.is_finite() {
                v.is_finite() && (0.0..hi).contains(&v)
            } else {
                v.is_finite() && (0.0..=1e4).contains(&v)
            };
            if !ok {
                let want = if hi.is_finite() {
                    "a rate in [0, 1)"
                } else {
                    "a standard deviation in [0, 10000] px"
                };
                bail!("{what}: field `{name}` = {v}: expected {want}");
            }
        }
        for (rate, pers, name) in [
            (self.outlier_rate, self.outlier_persistence, "outlier"),
            (self.missing_rate, self.missing_persistence, "missing"),
        ] {
            if rate > 0.0 && enter_probability(rate, pers) > 1.0 {
                bail!(
                    "{what}: {name}_rate {rate} with {name}_persistence {pers} is no Markov chain (entry probability r(1 − s)/(1 − r) > 1)"
                );
            }
        }
        Ok(())
    }
}

/// P(enter the state | not in it) of a two-state chain with stationary rate `r` and persistence `s`.
pub fn enter_probability(r: f64, s: f64) -> f64 {
    if r <= 0.0 {
        0.0
    } else {
        r * (1.0 - s) / (1.0 - r)
    }
}

/// A noise model: per marker name, and a default for markers it does not name (other skeletons).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NoiseModel {
    /// Always [`FORMAT`].
    pub format: String,
    /// Format version (1).
    pub version: u32,
    /// What the model was fitted to.
    #[serde(default)]
    pub source: String,
    /// How the fit was made (free text).
    #[serde(default)]
    pub notes: Vec<String>,
    /// Noise of markers not in `markers` (the fit pooled over all markers).
    pub default: MarkerNoise,
    /// Noise per marker name.
    pub markers: BTreeMap<String, MarkerNoise>,
}

impl NoiseModel {
    /// A model without any noise (exact reprojections, nothing missing).
    pub fn zero() -> Self {
        NoiseModel {
            format: FORMAT.into(),
            version: 1,
            source: "no noise".into(),
            notes: vec![],
            default: MarkerNoise::zero(),
            markers: BTreeMap::new(),
        }
    }

    /// The compiled-in model fitted to the development trials.
    pub fn builtin() -> Self {
        Self::parse(
            Path::new("<built-in noise-default.json>"),
            DEFAULT_NOISE_JSON,
        )
        .expect("the compiled-in noise model is valid")
    }

    /// Reads a noise file.
    pub fn read(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read the noise model", path.display()))?;
        Self::parse(path, &text)
    }

    /// Parses a noise file's text (`path` names it in errors).
    pub fn parse(path: &Path, text: &str) -> Result<Self> {
        let m: NoiseModel = serde_json::from_str(text)
            .with_context(|| format!("{}: not a noise model ({FORMAT} JSON)", path.display()))?;
        if m.format != FORMAT || m.version != 1 {
            bail!(
                "{}: field `format`/`version` = {:?}/{}: expected {FORMAT:?} version 1",
                path.display(),
                m.format,
                m.version
            );
        }
        m.default
            .validate(&format!("{}: `default`", path.display()))?;
        for (name, n) in &m.markers {
            n.validate(&format!("{}: `markers.{name}`", path.display()))?;
        }
        Ok(m)
    }

    /// The model as pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).expect("serialisable") + "\n"
    }

    /// The noise of a marker (its own, else the default).
    pub fn marker(&self, name: &str) -> &MarkerNoise {
        self.markers.get(name).unwrap_or(&self.default)
    }
}

/// One marker's track of noisy observations: for each frame `None` (missing) or the true point plus
/// noise. `truth[k]` is `None` where the true point is not in view (then the point is missing and the
/// chains still advance). Draws come from `rng` in frame order.
pub fn corrupt_track<R: Rng>(
    noise: &MarkerNoise,
    truth: &[Option<[f64; 2]>],
    rng: &mut R,
) -> Vec<Option<[f64; 2]>> {
    let mut missing = false;
    let mut outlier = false;
    let step = |state: bool, rate: f64, pers: f64, rng: &mut R, first: bool| -> bool {
        if rate <= 0.0 {
            return false;
        }
        let p = if first {
            rate
        } else if state {
            pers
        } else {
            enter_probability(rate, pers)
        };
        rng.random::<f64>() < p
    };
    truth
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let first = k == 0;
            missing = step(
                missing,
                noise.missing_rate,
                noise.missing_persistence,
                rng,
                first,
            );
            outlier = step(
                outlier,
                noise.outlier_rate,
                noise.outlier_persistence,
                rng,
                first,
            );
            let s = if outlier {
                noise.outlier_sigma_px
            } else {
                noise.sigma_px
            };
            let dx: f64 = rng.sample(StandardNormal);
            let dy: f64 = rng.sample(StandardNormal);
            let t = (*t)?;
            if missing {
                return None;
            }
            Some([t[0] + s * dx, t[1] + s * dy])
        })
        .collect()
}

/// A deterministic generator for one (seed, stream) pair: independent streams per camera and marker,
/// so that adding a camera or a marker does not change the others' draws.
pub fn stream_rng(seed: u64, stream: &[u64]) -> rand::rngs::StdRng {
    // SplitMix64 over the stream's words: a fixed, documented mixing (not Hash, whose output may change).
    let mut h = seed ^ 0x9E37_79B9_7F4A_7C15;
    for &w in stream {
        h = splitmix(h ^ w.wrapping_mul(0xBF58_476D_1CE4_E5B9));
    }
    rand::rngs::StdRng::seed_from_u64(h)
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
