//! Small dense helpers on fixed-size matrices (`[[f64; D]; D]`, row-major).

pub(crate) type Mat<const D: usize> = [[f64; D]; D];

/// Lower Cholesky factor `L` with `a = L Lᵀ`, or `None` if `a` is not (numerically) positive definite.
pub(crate) fn cholesky_lower<const D: usize>(a: &Mat<D>) -> Option<Mat<D>> {
    let mut l = [[0.0; D]; D];
    for i in 0..D {
        for j in 0..=i {
            let s: f64 = (0..j).map(|k| l[i][k] * l[j][k]).sum();
            if i == j {
                let d = a[i][i] - s;
                if !(d > 0.0 && d.is_finite()) {
                    return None;
                }
                l[i][i] = d.sqrt();
            } else {
                l[i][j] = (a[i][j] - s) / l[j][j];
            }
        }
    }
    Some(l)
}

/// Upper-triangular `U` with `cov⁻¹ = Uᵀ U`, and `ln det cov`.
///
/// Computed without forming the inverse: `cov = V Vᵀ` with `V` upper triangular (the Cholesky factor of
/// the index-reversed matrix, reversed back), then `U = V⁻¹`.
pub(crate) fn precision_cholesky_upper<const D: usize>(cov: &Mat<D>) -> Option<(Mat<D>, f64)> {
    let mut rev = [[0.0; D]; D];
    for (a, row) in rev.iter_mut().enumerate() {
        for (b, v) in row.iter_mut().enumerate() {
            *v = cov[D - 1 - a][D - 1 - b];
        }
    }
    let lr = cholesky_lower(&rev)?;
    let mut v = [[0.0; D]; D];
    for (a, row) in v.iter_mut().enumerate() {
        for (b, x) in row.iter_mut().enumerate() {
            *x = lr[D - 1 - a][D - 1 - b];
        }
    }
    let mut u = [[0.0; D]; D];
    for c in 0..D {
        u[c][c] = 1.0 / v[c][c];
        for i in (0..c).rev() {
            let s: f64 = (i + 1..=c).map(|k| v[i][k] * u[k][c]).sum();
            u[i][c] = -s / v[i][i];
        }
    }
    let log_det = 2.0 * (0..D).map(|i| v[i][i].ln()).sum::<f64>();
    Some((u, log_det))
}

/// `U (x − μ)` for upper-triangular `U`.
#[inline]
pub(crate) fn upper_apply<const D: usize>(u: &Mat<D>, x: &[f64; D], mu: &[f64; D]) -> [f64; D] {
    let mut d = [0.0; D];
    for k in 0..D {
        d[k] = x[k] - mu[k];
    }
    let mut r = [0.0; D];
    for i in 0..D {
        let row = &u[i];
        let mut s = 0.0;
        for k in i..D {
            s += row[k] * d[k];
        }
        r[i] = s;
    }
    r
}

/// `ln Σ exp(a_j)` without overflow; `-inf` for an empty slice or all `-inf`.
pub(crate) fn log_sum_exp(a: &[f64]) -> f64 {
    let m = a.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + a.iter().map(|&v| (v - m).exp()).sum::<f64>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn precision_factor_inverts_covariance() {
        let cov = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.2], [0.5, -0.2, 2.0]];
        let (u, log_det) = precision_cholesky_upper(&cov).unwrap();
        // Uᵀ U cov = I
        for i in 0..3 {
            for j in 0..3 {
                let mut s = 0.0;
                for k in 0..3 {
                    let p: f64 = (0..3).map(|m| u[m][i] * u[m][k]).sum();
                    s += p * cov[k][j];
                }
                assert!((s - f64::from(u8::from(i == j))).abs() < 1e-12);
                if i > j {
                    assert_eq!(u[i][j], 0.0);
                }
            }
        }
        let det = 4.0 * (3.0 * 2.0 - 0.04) - 1.0 * (2.0 + 0.1) + 0.5 * (-0.2 - 1.5);
        assert!((log_det - f64::ln(det)).abs() < 1e-12);
        assert!(precision_cholesky_upper(&[[1.0, 2.0], [2.0, 1.0]]).is_none());
    }

    #[test]
    fn log_sum_exp_is_stable() {
        assert!((log_sum_exp(&[-1000.0, -1000.0]) - (-1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
    }
}
