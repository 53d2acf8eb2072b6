//! The cost function of a residual block: its residuals and their Jacobians.

/// Residuals and Jacobians of one residual block.
pub trait CostFunction: Send + Sync {
    /// Number of scalar residuals.
    fn num_residuals(&self) -> usize;
    /// Evaluate residuals, and if `jacobians` is given, `jacobians[b]` = ∂r/∂(block b), row-major
    /// (`num_residuals × block size`). Return false if the point is outside the function's domain.
    fn evaluate(
        &self,
        params: &[&[f64]],
        residuals: &mut [f64],
        jacobians: Option<&mut [Vec<f64>]>,
    ) -> bool;
    /// The cost to report for this block instead of `Σ ρ(r²)`, when the least-squares form is a surrogate
    /// (e.g. the max-mixture form of a Gaussian-mixture negative log-likelihood). None: use `Σ ρ(r²)`.
    fn reported_cost(&self, _params: &[&[f64]]) -> Option<f64> {
        None
    }
    /// Whether the residuals are affine in the parameters (constant Jacobian, e.g. a finite-difference
    /// motion model). Without a loss function such a block's Gauss–Newton term JᵀJ never changes, and
    /// the solver assembles it once per solve instead of every iteration.
    fn is_linear(&self) -> bool {
        false
    }
}
