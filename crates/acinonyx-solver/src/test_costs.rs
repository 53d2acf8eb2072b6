//! Small cost functions the unit tests share.

use crate::CostFunction;

/// r = (x − t) for a 1-block problem.
pub(crate) struct Target(pub(crate) Vec<f64>);
impl CostFunction for Target {
    fn num_residuals(&self) -> usize {
        self.0.len()
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
        for i in 0..self.0.len() {
            r[i] = p[0][i] - self.0[i];
        }
        if let Some(j) = j {
            j[0].fill(0.0);
            for i in 0..self.0.len() {
                j[0][i * self.0.len() + i] = 1.0;
            }
        }
        true
    }
}

/// Rosenbrock-like coupling between two blocks: r = [10(y − x²), 1 − x].
pub(crate) struct Rosen;
impl CostFunction for Rosen {
    fn num_residuals(&self) -> usize {
        2
    }
    fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
        let (x, y) = (p[0][0], p[1][0]);
        r[0] = 10.0 * (y - x * x);
        r[1] = 1.0 - x;
        if let Some(j) = j {
            j[0][0] = -20.0 * x;
            j[0][1] = -1.0;
            j[1][0] = 10.0;
            j[1][1] = 0.0;
        }
        true
    }
}
