//! Ceres' gradient checker: a cost function's Jacobians against finite differences.

use crate::cost_function::CostFunction;

/// Check a cost function's Jacobians against central finite differences (Ceres' gradient checker):
/// returns the largest absolute difference, relative to max(1, |analytic|).
pub fn check_jacobians(cost: &dyn CostFunction, params: &[&[f64]], step: f64) -> f64 {
    let m = cost.num_residuals();
    let mut r = vec![0.0; m];
    let mut jac: Vec<Vec<f64>> = params.iter().map(|p| vec![0.0; m * p.len()]).collect();
    assert!(
        cost.evaluate(params, &mut r, Some(&mut jac)),
        "point outside the domain"
    );
    let mut worst = 0.0f64;
    for (b, p) in params.iter().enumerate() {
        for k in 0..p.len() {
            let mut plus: Vec<Vec<f64>> = params.iter().map(|v| v.to_vec()).collect();
            let mut minus = plus.clone();
            plus[b][k] += step;
            minus[b][k] -= step;
            let (mut rp, mut rm) = (vec![0.0; m], vec![0.0; m]);
            let pp: Vec<&[f64]> = plus.iter().map(|v| v.as_slice()).collect();
            let pm: Vec<&[f64]> = minus.iter().map(|v| v.as_slice()).collect();
            assert!(cost.evaluate(&pp, &mut rp, None) && cost.evaluate(&pm, &mut rm, None));
            for i in 0..m {
                let fd = (rp[i] - rm[i]) / (2.0 * step);
                let an = jac[b][i * p.len() + k];
                worst = worst.max((fd - an).abs() / an.abs().max(1.0));
            }
        }
    }
    worst
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_costs::Rosen;

    #[test]
    fn gradient_checker_detects_a_wrong_jacobian() {
        struct Wrong;
        impl CostFunction for Wrong {
            fn num_residuals(&self) -> usize {
                1
            }
            fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
                r[0] = p[0][0].sin();
                if let Some(j) = j {
                    j[0][0] = p[0][0].sin(); // should be cos
                }
                true
            }
        }
        assert!(check_jacobians(&Wrong, &[&[0.3]], 1e-6) > 0.1);
        assert!(check_jacobians(&Rosen, &[&[0.3], &[0.7]], 1e-6) < 1e-6);
    }
}
