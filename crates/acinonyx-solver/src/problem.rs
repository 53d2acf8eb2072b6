//! The problem: parameter blocks with their bounds, residual blocks, and the objective.

use crate::cost_function::CostFunction;
use crate::loss::LossFunction;
use std::sync::Arc;

/// One parameter block.
#[derive(Clone, Debug)]
pub struct ParameterBlock {
    /// Offset into the parameter vector.
    pub offset: usize,
    /// Number of entries.
    pub size: usize,
}

pub(crate) struct ResidualBlock {
    pub(crate) cost: Box<dyn CostFunction>,
    pub(crate) loss: Option<Arc<dyn LossFunction>>,
    pub(crate) blocks: Vec<usize>,
    pub(crate) term: usize,
}

/// A robust nonlinear least-squares problem.
pub struct Problem {
    pub(crate) x: Vec<f64>,
    pub(crate) lower: Vec<f64>,
    pub(crate) upper: Vec<f64>,
    pub(crate) blocks: Vec<ParameterBlock>,
    pub(crate) residuals: Vec<ResidualBlock>,
    pub(crate) terms: Vec<String>,
    pub(crate) threads: usize,
}

impl Default for Problem {
    fn default() -> Self {
        Self::new()
    }
}

impl Problem {
    /// An empty problem.
    pub fn new() -> Self {
        Problem {
            x: vec![],
            lower: vec![],
            upper: vec![],
            blocks: vec![],
            residuals: vec![],
            terms: vec![],
            threads: default_threads(),
        }
    }

    /// Parallel evaluation of residual blocks: 1 = sequential, more = on rayon's thread pool (sized by
    /// `RAYON_NUM_THREADS`, default: the cores). Results do not depend on it.
    pub fn set_threads(&mut self, threads: usize) {
        self.threads = threads.max(1);
    }

    /// Add a parameter block with initial values; returns its index.
    pub fn add_parameter_block(&mut self, init: &[f64]) -> usize {
        let offset = self.x.len();
        self.x.extend_from_slice(init);
        self.lower
            .extend(std::iter::repeat_n(f64::NEG_INFINITY, init.len()));
        self.upper
            .extend(std::iter::repeat_n(f64::INFINITY, init.len()));
        self.blocks.push(ParameterBlock {
            offset,
            size: init.len(),
        });
        self.blocks.len() - 1
    }

    /// Set bounds of a parameter block (±∞ for free entries). Initial values are projected into them.
    pub fn set_bounds(&mut self, block: usize, lower: &[f64], upper: &[f64]) {
        let b = &self.blocks[block];
        for i in 0..b.size {
            let k = b.offset + i;
            self.lower[k] = lower[i];
            self.upper[k] = upper[i];
            self.x[k] = self.x[k].clamp(lower[i], upper[i]);
        }
    }

    /// Add a residual block reading the given parameter blocks; `term` labels it in the cost report.
    pub fn add_residual_block(
        &mut self,
        term: &str,
        cost: Box<dyn CostFunction>,
        loss: Option<Arc<dyn LossFunction>>,
        blocks: &[usize],
    ) {
        let term = match self.terms.iter().position(|t| t == term) {
            Some(i) => i,
            None => {
                self.terms.push(term.to_string());
                self.terms.len() - 1
            }
        };
        self.residuals.push(ResidualBlock {
            cost,
            loss,
            blocks: blocks.to_vec(),
            term,
        });
    }

    /// Current values of a parameter block.
    pub fn block(&self, block: usize) -> &[f64] {
        let b = &self.blocks[block];
        &self.x[b.offset..b.offset + b.size]
    }

    /// All parameters.
    pub fn parameters(&self) -> &[f64] {
        &self.x
    }

    pub(crate) fn params_of<'a>(&self, x: &'a [f64], rb: &ResidualBlock) -> Vec<&'a [f64]> {
        rb.blocks
            .iter()
            .map(|&b| &x[self.blocks[b].offset..self.blocks[b].offset + self.blocks[b].size])
            .collect()
    }

    /// Objective and per-term reported costs at `x`; None outside the domain.
    pub fn evaluate_cost(&self, x: &[f64]) -> Option<(f64, Vec<f64>)> {
        let per_block = par_map(self.residuals.len(), self.threads, |k| {
            let rb = &self.residuals[k];
            let p = self.params_of(x, rb);
            let mut r = vec![0.0; rb.cost.num_residuals()];
            if !rb.cost.evaluate(&p, &mut r, None) {
                return None;
            }
            let c: f64 = match &rb.loss {
                Some(l) => r.iter().map(|v| l.evaluate(v * v).rho).sum(),
                None => r.iter().map(|v| v * v).sum(),
            };
            c.is_finite()
                .then(|| (c, rb.cost.reported_cost(&p).unwrap_or(c)))
        });
        let mut total = 0.0;
        let mut terms = vec![0.0; self.terms.len()];
        for (rb, v) in self.residuals.iter().zip(per_block) {
            let (c, reported) = v?;
            total += c;
            terms[rb.term] += reported;
        }
        Some((total, terms))
    }
}

/// Run `f` on every residual block, in parallel on rayon's pool when `threads` > 1, returning results
/// in block order (so everything downstream is summed in a fixed order and stays bit-identical).
pub(crate) fn par_map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
    use rayon::prelude::*;
    if threads <= 1 || n < 2 {
        return (0..n).map(f).collect();
    }
    let f = &f;
    (0..n).into_par_iter().map(f).collect()
}

fn default_threads() -> usize {
    std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(8)
}
