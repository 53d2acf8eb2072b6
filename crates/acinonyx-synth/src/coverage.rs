//! Calibration of a reconstruction's uncertainty: the fraction of true marker positions inside the
//! 95 % ellipsoid of their covariance (`dᵀ C⁻¹ d ≤ χ²₃(0.95)`, d = estimate − truth), and the factor
//! the covariances would need for exactly 95 % (the 95th percentile of `dᵀ C⁻¹ d` over χ²₃(0.95)).

use serde::Serialize;

/// χ² quantile at 0.95 with 3 degrees of freedom.
pub const CHI2_3_95: f64 = 7.814_727_903_251_178;

/// Coverage of one or more reconstructions.
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct Coverage {
    /// (frame, marker) pairs with an estimate, a covariance and a truth.
    pub n: usize,
    /// Of those, inside the 95 % ellipsoid.
    pub inside: usize,
    /// `inside / n` (NaN when n = 0).
    pub fraction: f64,
    /// Factor on every covariance that would give 95 % exactly.
    pub scale_for_95: f64,
    /// Median of `dᵀ C⁻¹ d` (χ²₃'s median is 2.366).
    pub median_m2: f64,
}

/// `dᵀ C⁻¹ d` for the packed covariance `[cxx, cxy, cxz, cyy, cyz, czz]` (None when C is not
/// positive definite).
pub fn mahalanobis2(c: &[f64; 6], d: [f64; 3]) -> Option<f64> {
    // Cholesky of the 3 × 3.
    let l00 = c[0].sqrt();
    if l00.is_nan() || l00 <= 0.0 {
        return None;
    }
    let l10 = c[1] / l00;
    let l20 = c[2] / l00;
    let l11 = (c[3] - l10 * l10).sqrt();
    if l11.is_nan() || l11 <= 0.0 {
        return None;
    }
    let l21 = (c[4] - l20 * l10) / l11;
    let l22 = (c[5] - l20 * l20 - l21 * l21).sqrt();
    if l22.is_nan() || l22 <= 0.0 {
        return None;
    }
    let y0 = d[0] / l00;
    let y1 = (d[1] - l10 * y0) / l11;
    let y2 = (d[2] - l20 * y0 - l21 * y1) / l22;
    let m = y0 * y0 + y1 * y1 + y2 * y2;
    m.is_finite().then_some(m)
}

/// Mahalanobis² of every (frame, marker) pair with an estimate and a covariance, frames matched by
/// number (`truth_frames` against `frames`).
pub fn mahalanobis_values(
    truth_frames: &[i64],
    truth: &[Vec<[f64; 3]>],
    frames: &[i64],
    estimate: &[Vec<Option<[f64; 3]>>],
    covariance: &[Vec<Option<[f64; 6]>>],
) -> Vec<f64> {
    let mut out = vec![];
    for (k, f) in frames.iter().enumerate() {
        let Ok(t) = truth_frames.binary_search(f) else {
            continue;
        };
        for ((x, c), y) in estimate[k].iter().zip(&covariance[k]).zip(&truth[t]) {
            let (Some(x), Some(c)) = (x, c) else { continue };
            let d = [x[0] - y[0], x[1] - y[1], x[2] - y[2]];
            // A singular covariance claims certainty: outside unless exact.
            out.push(mahalanobis2(c, d).unwrap_or(f64::INFINITY));
        }
    }
    out
}

/// The coverage of a set of Mahalanobis² values.
pub fn coverage(mut m2: Vec<f64>) -> Coverage {
    let n = m2.len();
    if n == 0 {
        return Coverage {
            fraction: f64::NAN,
            scale_for_95: f64::NAN,
            median_m2: f64::NAN,
            ..Default::default()
        };
    }
    m2.sort_by(f64::total_cmp);
    let inside = m2.iter().filter(|&&v| v <= CHI2_3_95).count();
    let q = |p: f64| m2[((p * n as f64).ceil() as usize).clamp(1, n) - 1];
    Coverage {
        n,
        inside,
        fraction: inside as f64 / n as f64,
        scale_for_95: q(0.95) / CHI2_3_95,
        median_m2: q(0.5),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};

    #[test]
    fn gaussian_errors_with_their_own_covariance_cover_95_percent() {
        // C = L Lᵀ with a correlated L; errors d = L z.
        let l = [[0.02, 0.0, 0.0], [0.01, 0.03, 0.0], [-0.005, 0.02, 0.05]];
        let c = [
            l[0][0] * l[0][0],
            l[0][0] * l[1][0],
            l[0][0] * l[2][0],
            l[1][0] * l[1][0] + l[1][1] * l[1][1],
            l[1][0] * l[2][0] + l[1][1] * l[2][1],
            l[2][0] * l[2][0] + l[2][1] * l[2][1] + l[2][2] * l[2][2],
        ];
        let mut rng = rand::rngs::StdRng::seed_from_u64(1);
        let m2: Vec<f64> = (0..20000)
            .map(|_| {
                let z: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
                let d = [0, 1, 2].map(|i| (0..3).map(|j| l[i][j] * z[j]).sum::<f64>());
                mahalanobis2(&c, d).unwrap()
            })
            .collect();
        let cov = coverage(m2.clone());
        assert!((cov.fraction - 0.95).abs() < 0.006, "{cov:?}");
        assert!((cov.scale_for_95 - 1.0).abs() < 0.05, "{cov:?}");
        // Errors twice as large: the covariance would need ×4.
        let cov4 = coverage(m2.iter().map(|v| 4.0 * v).collect());
        assert!(
            (cov4.scale_for_95 - 4.0).abs() < 0.2 && cov4.fraction < 0.6,
            "{cov4:?}"
        );
        assert_eq!(mahalanobis2(&[0.0; 6], [1.0, 0.0, 0.0]), None);
    }
}
