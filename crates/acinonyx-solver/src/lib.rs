//! # acinonyx-solver
//!
//! A sparse, bound-constrained Levenberg–Marquardt solver for robust nonlinear least squares, with the
//! vocabulary of Ceres:
//!
//! * **parameter blocks** — contiguous groups of unknowns (here: one frame's generalised coordinates),
//!   each with optional lower/upper bounds per entry;
//! * **residual blocks** — a [`CostFunction`] (residuals and their Jacobians with respect to the blocks
//!   it reads), an optional [`LossFunction`], and a `term` label used to report the cost per term;
//! * the objective `F(x) = Σ_blocks Σ_i ρ(r_i²)`, with `ρ(s) = s` when a block has no loss. The loss is
//!   applied to each scalar residual (AcinoSet applies its redescending loss per pixel coordinate).
//!
//! Each iteration assembles the Gauss–Newton normal equations `H δ = −g` (robust losses enter through
//! their curvature weight — iteratively reweighted least squares with the exact gradient) into a sparse
//! matrix whose pattern follows from which parameter blocks share a residual block. The pattern, and
//! therefore faer's symbolic Cholesky factorisation, is computed once and reused; only the numeric
//! factorisation runs per iteration. Bounds are handled inside the step by an active set (variables at a
//! bound whose gradient points outwards are held) plus projection of the trial point onto the box; the
//! step is accepted on the true objective (trust-region ratio), so the robust weights never make the
//! solver accept an increase. Residual blocks are evaluated in parallel (rayon) but assembled
//! sequentially in block order, so results are bit-identical run to run. Linear blocks without a loss
//! ([`CostFunction::is_linear`]) contribute a constant `JᵀJ`, assembled once per solve.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, MatRef, Par, Side};
use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Instant;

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

/// Value of a loss at `s = r²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossValue {
    /// ρ(s).
    pub rho: f64,
    /// ρ′(s), exact (used for the gradient).
    pub d_rho: f64,
    /// A non-negative curvature weight for the Gauss–Newton model (ρ′(s) where that is positive and
    /// well-behaved).
    pub weight: f64,
}

/// A robust loss applied to each scalar residual.
pub trait LossFunction: Send + Sync {
    /// Loss at `s = r²`.
    fn evaluate(&self, s: f64) -> LossValue;
}

/// AcinoSet's redescending loss (fte-reference.md §4.3) in units of the residual: a sigmoid blend of a
/// quadratic (to ≈a), a linear part (to ≈b), a taper, and the constant plateau `ab − a²/2 + a(c−b)/2`.
/// Its quirks are kept on purpose so objectives compare with the reference: ρ(0) ≈ −0.2141 and a cusp at 0.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RedescendingLoss {
    /// End of the quadratic part.
    pub a: f64,
    /// End of the linear part.
    pub b: f64,
    /// Start of the plateau.
    pub c: f64,
}

impl Default for RedescendingLoss {
    fn default() -> Self {
        RedescendingLoss {
            a: 3.0,
            b: 10.0,
            c: 20.0,
        }
    }
}

impl RedescendingLoss {
    /// ρ(e) and dρ/de for e = |r| ≥ 0.
    pub fn rho_e(&self, e: f64) -> (f64, f64) {
        let (a, b, c) = (self.a, self.b, self.c);
        // S(e − k) = 1/(1 + e^{k−e}); one exponential serves all three sigmoids.
        let x = (-e).exp();
        let sig = |k: f64| {
            let z = k.exp() * x;
            if z.is_finite() {
                1.0 / (1.0 + z)
            } else {
                0.0
            }
        };
        let (sa, sb, sc) = (sig(a), sig(b), sig(c));
        let (dsa, dsb, dsc) = (sa * (1.0 - sa), sb * (1.0 - sb), sc * (1.0 - sc));
        let quad = e * e / 2.0;
        let lin = a * e - a * a / 2.0;
        let u = (c - e) / (c - b);
        let taper = a * b - a * a / 2.0 + 0.5 * a * (c - b) * (1.0 - u * u);
        let plateau = a * b - a * a / 2.0 + 0.5 * a * (c - b);
        let rho = (1.0 - sa) * quad + (sa - sb) * lin + (sb - sc) * taper + sc * plateau;
        let d_taper = a * u; // d/de of ½a(c−b)(1 − u²) with du/de = −1/(c−b)
        let d = -dsa * quad
            + (1.0 - sa) * e
            + (dsa - dsb) * lin
            + (sa - sb) * a
            + (dsb - dsc) * taper
            + (sb - sc) * d_taper
            + dsc * plateau;
        (rho, d)
    }
    /// ρ(0): the constant every residual contributes at least (≈ −0.2141 for the default constants).
    pub fn rho_zero(&self) -> f64 {
        self.rho_e(0.0).0
    }
}

impl LossFunction for RedescendingLoss {
    fn evaluate(&self, s: f64) -> LossValue {
        let e = s.max(0.0).sqrt();
        let (rho, de) = self.rho_e(e);
        // ρ(s) = ρ_e(√s): ρ′(s) = ρ_e′(e)/(2e). Near 0 the cusp makes this unbounded; the gradient uses
        // ρ_e′(e)·sign(r) (bounded), the curvature weight uses the value at e = 0.5 for smaller e.
        let d_rho = if e > 1e-12 { de / (2.0 * e) } else { 0.0 };
        let weight = if e >= 0.5 {
            d_rho.max(0.0)
        } else {
            (self.rho_e(0.5).1 / 1.0).max(0.0)
        };
        LossValue { rho, d_rho, weight }
    }
}

/// Plain least squares with a Cauchy loss `ρ(s) = k² ln(1 + s/k²)` (Ceres' CauchyLoss scaled to ρ(s) ≈ s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CauchyLoss {
    /// Scale k (residual units).
    pub scale: f64,
}

impl LossFunction for CauchyLoss {
    fn evaluate(&self, s: f64) -> LossValue {
        let k2 = self.scale * self.scale;
        let d = 1.0 / (1.0 + s / k2);
        LossValue {
            rho: k2 * (1.0 + s / k2).ln(),
            d_rho: d,
            weight: d,
        }
    }
}

/// One parameter block.
#[derive(Clone, Debug)]
pub struct ParameterBlock {
    /// Offset into the parameter vector.
    pub offset: usize,
    /// Number of entries.
    pub size: usize,
}

struct ResidualBlock {
    cost: Box<dyn CostFunction>,
    loss: Option<Arc<dyn LossFunction>>,
    blocks: Vec<usize>,
    term: usize,
}

/// A robust nonlinear least-squares problem.
pub struct Problem {
    x: Vec<f64>,
    lower: Vec<f64>,
    upper: Vec<f64>,
    blocks: Vec<ParameterBlock>,
    residuals: Vec<ResidualBlock>,
    terms: Vec<String>,
    threads: usize,
}

impl Default for Problem {
    fn default() -> Self {
        Self::new()
    }
}

/// Options of [`Problem::solve`].
#[derive(Clone, Debug)]
pub struct SolverOptions {
    /// Maximum number of iterations (accepted or rejected steps).
    pub max_iterations: usize,
    /// Stop when an accepted step reduces the objective by less than `function_tolerance · |F|`.
    pub function_tolerance: f64,
    /// Stop when the projected gradient's max-norm is below this.
    pub gradient_tolerance: f64,
    /// Stop when ‖δ‖ < `parameter_tolerance · (‖x‖ + parameter_tolerance)`.
    pub parameter_tolerance: f64,
    /// Initial damping λ (relative to the diagonal of H).
    pub initial_damping: f64,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            max_iterations: 200,
            function_tolerance: 1e-9,
            gradient_tolerance: 1e-8,
            parameter_tolerance: 1e-10,
            initial_damping: 1e-4,
        }
    }
}

/// Why the solver stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Termination {
    /// Relative decrease below `function_tolerance`.
    FunctionTolerance,
    /// Projected gradient below `gradient_tolerance`.
    GradientTolerance,
    /// Step below `parameter_tolerance`.
    ParameterTolerance,
    /// `max_iterations` reached.
    MaxIterations,
    /// Damping grew without finding a decrease (at a local minimum to numerical precision).
    NoProgress,
    /// The starting point is outside a cost function's domain.
    InvalidStart,
    /// A Jacobian or gradient was not finite.
    NumericalFailure,
}

/// One iteration of the log.
#[derive(Clone, Debug, serde::Serialize)]
pub struct IterationInfo {
    /// Iteration index.
    pub iteration: usize,
    /// Objective after the iteration.
    pub cost: f64,
    /// Damping used.
    pub damping: f64,
    /// Whether the step was accepted.
    pub accepted: bool,
    /// Number of variables held at a bound.
    pub active_bounds: usize,
}

/// What the solver did.
#[derive(Clone, Debug, serde::Serialize)]
pub struct Summary {
    /// Objective at the start.
    pub initial_cost: f64,
    /// Objective at the end.
    pub final_cost: f64,
    /// Reported cost per term at the end (term label, cost).
    pub term_costs: Vec<(String, f64)>,
    /// Iterations taken.
    pub iterations: usize,
    /// Accepted steps.
    pub accepted_steps: usize,
    /// Why it stopped.
    pub termination: Termination,
    /// Wall time of `solve` (s).
    pub seconds: f64,
    /// Number of unknowns.
    pub num_parameters: usize,
    /// Number of scalar residuals.
    pub num_residuals: usize,
    /// Non-zeros of the lower triangle of the normal matrix.
    pub normal_nonzeros: usize,
    /// Where the time of `solve` went (as Ceres' summary reports it).
    pub timing: Timing,
    /// Per-iteration log.
    pub log: Vec<IterationInfo>,
}

/// Wall time of the parts of a solve (s); the rest of `total` is the symbolic analysis, the constant
/// blocks' assembly and the step arithmetic.
#[derive(Clone, Copy, Debug, Default, serde::Serialize)]
pub struct Timing {
    /// The whole solve (= [`Summary::seconds`]).
    pub total: f64,
    /// Residual-only evaluations (the cost at trial points).
    pub residual_evaluation: f64,
    /// Residual and Jacobian evaluation with the assembly of the gradient and JᵀJ.
    pub jacobian_evaluation: f64,
    /// Numeric Cholesky factorisations and triangular solves.
    pub linear_solver: f64,
    /// Numeric factorisations (one per iteration).
    pub factorisations: usize,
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

    fn params_of<'a>(&self, x: &'a [f64], rb: &ResidualBlock) -> Vec<&'a [f64]> {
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

    /// Sparsity pattern of the lower triangle at block level → scalar CSC, plus per block pair the
    /// position of each column's first row of that block.
    fn pattern(&self) -> Pattern {
        let nb = self.blocks.len();
        let mut pairs: Vec<BTreeSet<usize>> = vec![BTreeSet::new(); nb]; // column block → row blocks (≥)
        for (b, set) in pairs.iter_mut().enumerate() {
            set.insert(b);
        }
        for rb in &self.residuals {
            for &i in &rb.blocks {
                for &j in &rb.blocks {
                    if i >= j {
                        pairs[j].insert(i);
                    }
                }
            }
        }
        let n = self.x.len();
        let mut col_ptr = Vec::with_capacity(n + 1);
        let mut row_idx = Vec::new();
        let mut start = vec![Vec::new(); nb]; // start[j][k] = (row block, first value index per column)
        col_ptr.push(0usize);
        for j in 0..nb {
            let bj = &self.blocks[j];
            let mut per_row_block: Vec<(usize, Vec<usize>)> = pairs[j]
                .iter()
                .map(|&i| (i, Vec::with_capacity(bj.size)))
                .collect();
            for cc in 0..bj.size {
                for (i, starts) in per_row_block.iter_mut() {
                    let bi = &self.blocks[*i];
                    starts.push(row_idx.len());
                    let first = if *i == j { cc } else { 0 };
                    row_idx.extend(bi.offset + first..bi.offset + bi.size);
                }
                col_ptr.push(row_idx.len());
            }
            start[j] = per_row_block;
        }
        // Per residual block, per block pair (a, b) with a ≥ b by block index: the entry of
        // start[b] for row block a (looked up once here instead of at every linearisation).
        let pair_start = self
            .residuals
            .iter()
            .map(|rb| {
                rb.blocks
                    .iter()
                    .flat_map(|&ba| {
                        let start = &start;
                        rb.blocks.iter().map(move |&bb| {
                            (ba >= bb).then(|| {
                                start[bb]
                                    .iter()
                                    .position(|(i, _)| *i == ba)
                                    .expect("pattern covers every pair")
                            })
                        })
                    })
                    .collect()
            })
            .collect();
        Pattern {
            col_ptr,
            row_idx,
            start,
            pair_start,
        }
    }

    /// Minimise the objective from the current parameters.
    pub fn solve(&mut self, opts: &SolverOptions) -> Summary {
        self.solve_with_callback(opts, |_| {})
    }

    /// As [`Problem::solve`], calling `callback` after every iteration (e.g. for a progress bar).
    pub fn solve_with_callback(
        &mut self,
        opts: &SolverOptions,
        mut callback: impl FnMut(&IterationInfo),
    ) -> Summary {
        let t0 = Instant::now();
        let n = self.x.len();
        let num_residuals = self.residuals.iter().map(|r| r.cost.num_residuals()).sum();
        let pat = self.pattern();
        let nnz = pat.row_idx.len();
        let mut summary = Summary {
            initial_cost: f64::NAN,
            final_cost: f64::NAN,
            term_costs: vec![],
            iterations: 0,
            accepted_steps: 0,
            termination: Termination::InvalidStart,
            seconds: 0.0,
            num_parameters: n,
            num_residuals,
            normal_nonzeros: nnz,
            timing: Timing::default(),
            log: vec![],
        };
        let mut timing = Timing::default();
        let Some((mut cost, _)) = self.evaluate_cost(&self.x) else {
            summary.seconds = t0.elapsed().as_secs_f64();
            return summary;
        };
        summary.initial_cost = cost;
        // H's lower triangle as faer sees it: a view of the pattern, not a copy.
        let symbolic =
            SymbolicSparseColMatRef::<usize>::new_checked(n, n, &pat.col_ptr, None, &pat.row_idx);
        let (upper, sym_llt) = analyse(&pat, symbolic);
        let mut ws = StepWorkspace::new(&sym_llt);
        let mut h = vec![0.0; nnz];
        let mut g = vec![0.0; n];
        // JᵀJ of the constant blocks, assembled once (in h, which every linearisation overwrites) and
        // kept as its non-zeros (a motion model on coordinates fills a small part of its block pairs).
        self.linearise(&pat, &mut h, &mut g, None);
        let constant = ConstantPart::new(&pat, &h, &g, &self.x);
        let mut lambda = opts.initial_damping;
        let mut nu = 2.0f64;
        let mut need_linearise = true;
        let mut diag_pos = vec![0usize; n];
        for (c, d) in diag_pos.iter_mut().enumerate() {
            *d = pat.col_ptr[c]; // the diagonal is the first row of each column (lower triangle)
        }
        let mut termination = Termination::MaxIterations;
        let mut active = vec![false; n];
        let mut clamped = Clamped::new(n);
        for it in 0..opts.max_iterations {
            summary.iterations = it + 1;
            if need_linearise {
                let tl = Instant::now();
                self.linearise(&pat, &mut h, &mut g, Some(&constant));
                timing.jacobian_evaluation += tl.elapsed().as_secs_f64();
                need_linearise = false;
                // Active set: at a bound with the gradient pushing outwards.
                for k in 0..n {
                    active[k] = (self.x[k] <= self.lower[k] && g[k] > 0.0)
                        || (self.x[k] >= self.upper[k] && g[k] < 0.0);
                }
                if g.iter().any(|v| !v.is_finite()) {
                    termination = Termination::NumericalFailure;
                    break;
                }
                let pg = (0..n)
                    .filter(|&k| !active[k])
                    .map(|k| g[k].abs())
                    .fold(0.0, f64::max);
                if pg < opts.gradient_tolerance {
                    termination = Termination::GradientTolerance;
                    break;
                }
            }
            // Damped, active-set-reduced normal equations.
            let system = DampedSystem {
                symbolic,
                llt: &sym_llt,
                pat: &pat,
                upper: &upper,
                diag_pos: &diag_pos,
                g: &g,
                active: &active,
            };
            let tf = Instant::now();
            timing.factorisations += 1;
            let step = system.solve(&mut ws, lambda, &mut h);
            timing.linear_solver += tf.elapsed().as_secs_f64();
            let active_bounds = active.iter().filter(|&&a| a).count();
            let Some(delta) = step else {
                lambda *= 10.0;
                let info = IterationInfo {
                    iteration: it,
                    cost,
                    damping: lambda,
                    accepted: false,
                    active_bounds,
                };
                callback(&info);
                summary.log.push(info);
                continue;
            };
            // Projected trial point.
            let trial: Vec<f64> = (0..n)
                .map(|k| (self.x[k] + delta[k]).clamp(self.lower[k], self.upper[k]))
                .collect();
            let step: Vec<f64> = (0..n).map(|k| trial[k] - self.x[k]).collect();
            let step_norm = step.iter().map(|v| v * v).sum::<f64>().sqrt();
            let x_norm = self.x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let predicted = predicted_decrease(
                &pat,
                &h,
                &g,
                &diag_pos,
                lambda,
                &delta,
                &step,
                |k| {
                    let v = self.x[k] + delta[k];
                    v < self.lower[k] || v > self.upper[k]
                },
                &mut clamped,
            );
            let te = Instant::now();
            let new_cost = self.evaluate_cost(&trial).map(|c| c.0);
            timing.residual_evaluation += te.elapsed().as_secs_f64();
            let accepted = match new_cost {
                Some(c) if c < cost => {
                    let ratio = (cost - c) / predicted.max(1e-300);
                    let rel = (cost - c) / cost.abs().max(1e-300);
                    self.x = trial;
                    cost = c;
                    need_linearise = true;
                    summary.accepted_steps += 1;
                    // Nielsen's update: shrink smoothly with the gain ratio, reset the growth factor.
                    lambda =
                        (lambda * (1.0f64 / 3.0).max(1.0 - (2.0 * ratio - 1.0).powi(3))).max(1e-12);
                    nu = 2.0;
                    if rel < opts.function_tolerance {
                        termination = Termination::FunctionTolerance;
                    }
                    true
                }
                _ => {
                    lambda *= nu;
                    nu *= 2.0;
                    false
                }
            };
            let info = IterationInfo {
                iteration: it,
                cost,
                damping: lambda,
                accepted,
                active_bounds,
            };
            callback(&info);
            summary.log.push(info);
            if accepted && termination == Termination::FunctionTolerance {
                break;
            }
            if step_norm < opts.parameter_tolerance * (x_norm + opts.parameter_tolerance) {
                termination = Termination::ParameterTolerance;
                break;
            }
            if lambda > 1e16 {
                termination = Termination::NoProgress;
                break;
            }
        }
        let (final_cost, terms) = self
            .evaluate_cost(&self.x)
            .expect("accepted points are in the domain");
        summary.final_cost = final_cost;
        summary.term_costs = self.terms.iter().cloned().zip(terms).collect();
        summary.termination = termination;
        summary.seconds = t0.elapsed().as_secs_f64();
        timing.total = summary.seconds;
        summary.timing = timing;
        summary
    }

    /// Gradient g and Gauss–Newton matrix H (lower triangle, pattern order) at the current point.
    ///
    /// `constant`: the part of the constant blocks (linear, no loss; see [`CostFunction::is_linear`]),
    /// which are then not evaluated at all: their H_c = Σ 2JᵀJ, which H starts from, and b_c, with their
    /// gradient 2Jᵀr = H_c·x + b_c because r = J·x + r₀. None: assemble the constant blocks only (once
    /// per solve, to compute H_c and their gradient at the current point).
    fn linearise(
        &self,
        pat: &Pattern,
        h: &mut [f64],
        g: &mut [f64],
        constant: Option<&ConstantPart>,
    ) {
        match constant {
            Some(c) => {
                h.fill(0.0);
                for &(v, _, _, x) in &c.nz {
                    h[v] = x;
                }
                let hx = c.times(&self.x);
                for ((gv, a), b) in g.iter_mut().zip(&hx).zip(&c.b) {
                    *gv = a + b;
                }
            }
            None => {
                h.fill(0.0);
                g.fill(0.0);
            }
        }
        let is_constant = |rb: &ResidualBlock| rb.loss.is_none() && rb.cost.is_linear();
        let evaluated = par_map(self.residuals.len(), self.threads, |k| {
            let rb = &self.residuals[k];
            if constant.is_none() != is_constant(rb) {
                return None;
            }
            let m = rb.cost.num_residuals();
            let p = self.params_of(&self.x, rb);
            let mut r = vec![0.0; m];
            let mut jac: Vec<Vec<f64>> = rb
                .blocks
                .iter()
                .map(|&b| vec![0.0; m * self.blocks[b].size])
                .collect();
            rb.cost
                .evaluate(&p, &mut r, Some(&mut jac))
                .then_some((r, jac))
        });
        let mut w = Vec::new();
        let mut wg = Vec::new();
        let mut wj: Vec<f64> = Vec::new();
        let mut prod: Vec<f64> = Vec::new();
        let mut nzs: Vec<(usize, usize, f64)> = Vec::new();
        for (k, (rb, ev)) in self.residuals.iter().zip(evaluated).enumerate() {
            let Some((r, jac)) = ev else {
                continue; // skipped (see `constant`), or outside the domain: not at an accepted point
            };
            let m = r.len();
            // Per residual: gradient weight 2ρ′ and curvature weight 2w.
            w.clear();
            wg.clear();
            for &ri in r.iter() {
                match &rb.loss {
                    Some(l) => {
                        let v = l.evaluate(ri * ri);
                        wg.push(2.0 * v.d_rho * ri);
                        w.push(2.0 * v.weight);
                    }
                    None => {
                        wg.push(2.0 * ri);
                        w.push(2.0);
                    }
                }
            }
            // Gradient g += Jᵀ (2ρ′r).
            for (a, &ba) in rb.blocks.iter().enumerate() {
                let pa = &self.blocks[ba];
                let ja = &jac[a];
                for i in 0..m {
                    if wg[i] != 0.0 {
                        let row = &ja[i * pa.size..(i + 1) * pa.size];
                        for (c, v) in row.iter().enumerate() {
                            g[pa.offset + c] += wg[i] * v;
                        }
                    }
                }
            }
            // Pattern positions of this block's block pairs (a ≥ b by block index): starts(a, b)[cc] is
            // where column cc of block b meets block a's first stored row.
            let nbk = rb.blocks.len();
            let starts = |a: usize, b: usize| -> Option<&[usize]> {
                pat.pair_start[k][a * nbk + b].map(|i| pat.start[rb.blocks[b]][i].1.as_slice())
            };
            // Sparse Jacobian rows (a motion model's rows touch a few coordinates of each frame, a marker
            // only its kinematic chain): H += w_i J_iᵀ J_i over the non-zeros of each row. Dense blocks:
            // J_aᵀ diag(w) J_b by matrix products.
            let mut sparse_work = 0usize;
            for i in 0..m {
                let nz: usize = rb
                    .blocks
                    .iter()
                    .enumerate()
                    .map(|(a, &ba)| {
                        let sz = self.blocks[ba].size;
                        jac[a][i * sz..(i + 1) * sz]
                            .iter()
                            .filter(|v| **v != 0.0)
                            .count()
                    })
                    .sum();
                sparse_work += nz * (nz + 1) / 2;
            }
            let dense_work: usize = rb
                .blocks
                .iter()
                .enumerate()
                .flat_map(|(a, &ba)| rb.blocks[..=a].iter().map(move |&bb| (ba, bb)))
                .map(|(ba, bb)| self.blocks[ba].size * self.blocks[bb].size * m)
                .sum();
            // Sparse scattering costs ≈ 30 dense product flops per entry (measured on lily and the test set).
            if 32 * sparse_work < dense_work {
                for i in 0..m {
                    if w[i] == 0.0 {
                        continue;
                    }
                    nzs.clear();
                    for (a, &ba) in rb.blocks.iter().enumerate() {
                        let sz = self.blocks[ba].size;
                        for (c, &v) in jac[a][i * sz..(i + 1) * sz].iter().enumerate() {
                            if v != 0.0 {
                                nzs.push((a, c, v));
                            }
                        }
                    }
                    for &(a, r, va) in &nzs {
                        let ba = rb.blocks[a];
                        let wv = w[i] * va;
                        for &(b, cc, vb) in &nzs {
                            let Some(st) = starts(a, b) else { continue };
                            let bb = rb.blocks[b];
                            let first = if ba == bb {
                                if r < cc {
                                    continue;
                                }
                                cc
                            } else {
                                0
                            };
                            h[st[cc] + r - first] += wv * vb;
                        }
                    }
                }
                continue;
            }
            for (a, &ba) in rb.blocks.iter().enumerate() {
                let pa = &self.blocks[ba];
                let ja = &jac[a];
                // H_ab += J_aᵀ diag(w) J_b, by a dense product, scattered into the lower triangle.
                for (b, &bb) in rb.blocks.iter().enumerate() {
                    if ba < bb {
                        continue;
                    }
                    let pb = &self.blocks[bb];
                    wj.clear();
                    for i in 0..m {
                        let wi = w[i];
                        wj.extend(
                            jac[b][i * pb.size..(i + 1) * pb.size]
                                .iter()
                                .map(|v| v * wi),
                        );
                    }
                    let ja_m = MatRef::from_row_major_slice(ja, m, pa.size);
                    let wjb = MatRef::from_row_major_slice(&wj, m, pb.size);
                    prod.resize(pa.size * pb.size, 0.0);
                    let mut pm = MatMut::from_column_major_slice_mut(&mut prod, pa.size, pb.size);
                    faer::linalg::matmul::matmul(
                        pm.as_mut(),
                        faer::Accum::Replace,
                        ja_m.transpose(),
                        wjb,
                        1.0,
                        Par::Seq,
                    );
                    let st = starts(a, b).expect("a ≥ b");
                    for cc in 0..pb.size {
                        let first = if ba == bb { cc } else { 0 };
                        let dst = &mut h[st[cc]..st[cc] + pa.size - first];
                        for (d, v) in dst
                            .iter_mut()
                            .zip(&prod[cc * pa.size + first..(cc + 1) * pa.size])
                        {
                            *d += v;
                        }
                    }
                }
            }
        }
    }
}

/// Run `f` on every residual block, in parallel on rayon's pool when `threads` > 1, returning results
/// in block order (so everything downstream is summed in a fixed order and stays bit-identical).
fn par_map<T: Send>(n: usize, threads: usize, f: impl Fn(usize) -> T + Sync) -> Vec<T> {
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

/// The transposed pattern and the symbolic Cholesky factorisation of H (lower triangle `symbolic`,
/// pattern `pat`), computed once per solve. Frames are added in time order, so the natural order of a
/// block-banded matrix has no fill-in beyond the band and spares faer a permutation of H on every
/// refactorisation (its symbolic analysis in natural order reads the upper triangle: the transposed
/// pattern, same structure). AMD is kept when it fills much less (blocks added out of order, global
/// parameters).
fn analyse(
    pat: &Pattern,
    symbolic: SymbolicSparseColMatRef<'_, usize>,
) -> (
    Transposed,
    faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
) {
    let n = pat.col_ptr.len() - 1;
    let nnz = pat.row_idx.len();
    // The upper triangle: column k lists the entries whose row is k. Its row indices serve only this
    // analysis (the damped solves use its column pointers and positions): moved, not copied.
    let (upper, upper_rows) = transpose_pattern(pat, n);
    let natural =
        SymbolicSparseColMat::<usize>::new_checked(n, n, upper.col_ptr.clone(), None, upper_rows);
    let nat = factorize_symbolic_cholesky(
        natural.as_ref(),
        Side::Upper,
        SymmetricOrdering::Identity,
        Default::default(),
    )
    .expect("symbolic Cholesky of a valid pattern");
    // Natural order fills (almost) nothing: no need to compare with AMD.
    if nat.len_val() as f64 <= 1.2 * nnz as f64 {
        return (upper, nat);
    }
    let amd = factorize_symbolic_cholesky(
        symbolic,
        Side::Lower,
        SymmetricOrdering::Amd,
        Default::default(),
    )
    .expect("symbolic Cholesky of a valid pattern");
    if nat.len_val() as f64 <= 1.5 * amd.len_val() as f64 {
        (upper, nat)
    } else {
        (upper, amd)
    }
}

/// Buffers of one damped solve: the entries of H it changed, the factor's values and faer's scratch.
struct StepWorkspace {
    /// (position, value) of the entries of H a damped solve changed, to restore them.
    saved: Vec<(usize, f64)>,
    l_values: Vec<f64>,
    scratch: MemBuffer,
}

impl StepWorkspace {
    fn new(llt: &faer::sparse::linalg::cholesky::SymbolicCholesky<usize>) -> Self {
        StepWorkspace {
            saved: Vec::new(),
            l_values: vec![0.0; llt.len_val()],
            scratch: MemBuffer::new(StackReq::any_of(&[
                llt.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
                llt.solve_in_place_scratch::<f64>(1, Par::Seq),
            ])),
        }
    }
}

/// The Gauss–Newton system of one linearisation, to be damped and solved.
struct DampedSystem<'a> {
    symbolic: SymbolicSparseColMatRef<'a, usize>,
    llt: &'a faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
    pat: &'a Pattern,
    upper: &'a Transposed,
    diag_pos: &'a [usize],
    g: &'a [f64],
    active: &'a [bool],
}

impl DampedSystem<'_> {
    /// The step of (H + λ·diag(H)) δ = −g with the held variables fixed; None if the factorisation
    /// fails or the step is not finite. The damped matrix is formed in `h` itself and `h` restored
    /// exactly afterwards (no copy of H per factorisation).
    fn solve(&self, ws: &mut StepWorkspace, lambda: f64, h: &mut [f64]) -> Option<Vec<f64>> {
        let n = self.g.len();
        // Every entry changed below, with its value: restored after the numeric factorisation.
        let saved = &mut ws.saved;
        saved.clear();
        for k in 0..n {
            let d = h[self.diag_pos[k]];
            saved.push((self.diag_pos[k], d));
            h[self.diag_pos[k]] = d + lambda * d.max(1e-9);
        }
        let mut rhs: Vec<f64> = self.g.iter().map(|v| -v).collect();
        // A variable held at its bound: its row and column become the identity's.
        for k in (0..n).filter(|&k| self.active[k]) {
            let below = self.pat.col_ptr[k] + 1..self.pat.col_ptr[k + 1];
            for (v, x) in below.clone().zip(&mut h[below]) {
                saved.push((v, *x));
                *x = 0.0;
            }
            for &v in &self.upper.pos[self.upper.col_ptr[k]..self.upper.col_ptr[k + 1]] {
                if v != self.diag_pos[k] {
                    saved.push((v, h[v]));
                    h[v] = 0.0;
                }
            }
            h[self.diag_pos[k]] = 1.0;
            rhs[k] = 0.0;
        }
        let factor = {
            let mat = SparseColMatRef::new(self.symbolic, &*h);
            self.llt.factorize_numeric_llt::<f64>(
                &mut ws.l_values,
                mat,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut ws.scratch),
                Default::default(),
            )
        };
        // Undo in reverse order, so an entry changed twice gets its original value back.
        for &(v, x) in saved.iter().rev() {
            h[v] = x;
        }
        let llt = factor.ok()?;
        llt.solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut rhs, n, 1),
            Par::Seq,
            MemStack::new(&mut ws.scratch),
        );
        rhs.iter().all(|v| v.is_finite()).then_some(rhs)
    }
}

/// The constant blocks' part of the normal equations: the non-zeros of H_c (pattern position, row,
/// column, value; lower triangle) and b_c, so that their gradient is H_c·x + b_c.
struct ConstantPart {
    nz: Vec<(usize, usize, usize, f64)>,
    b: Vec<f64>,
}

impl ConstantPart {
    /// From the constant blocks' assembled H_c (`hc`, pattern order) and gradient `g` at `x`:
    /// b_c = g − H_c·x.
    fn new(pat: &Pattern, hc: &[f64], g: &[f64], x: &[f64]) -> Self {
        let n = g.len();
        let mut nz = vec![];
        for j in 0..n {
            let range = pat.col_ptr[j]..pat.col_ptr[j + 1];
            for (v, (&h, &i)) in range
                .clone()
                .zip(hc[range.clone()].iter().zip(&pat.row_idx[range]))
            {
                if h != 0.0 {
                    nz.push((v, i, j, h));
                }
            }
        }
        let mut c = ConstantPart { nz, b: Vec::new() };
        let hx = c.times(x);
        c.b = g.iter().zip(&hx).map(|(a, b)| a - b).collect();
        c
    }
    /// H_c·x (symmetric, from the lower triangle).
    fn times(&self, x: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; x.len()];
        for &(_, i, j, v) in &self.nz {
            y[i] += v * x[j];
            if i != j {
                y[j] += v * x[i];
            }
        }
        y
    }
}

struct Pattern {
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    start: Vec<Vec<(usize, Vec<usize>)>>,
    /// Per residual block, row-major over its blocks' pairs (a, b): index into `start[b]` of row block
    /// a, for a ≥ b.
    pair_start: Vec<Vec<Option<usize>>>,
}

/// The pattern's transpose (the upper triangle in CSC, rows sorted) as the damped solves use it: column
/// pointers and each entry's position in the lower triangle's value array.
struct Transposed {
    col_ptr: Vec<usize>,
    pos: Vec<usize>,
}

/// The transposed pattern and its row indices (which only the symbolic analysis needs).
fn transpose_pattern(pat: &Pattern, n: usize) -> (Transposed, Vec<usize>) {
    let mut count = vec![0usize; n + 1];
    for &i in &pat.row_idx {
        count[i + 1] += 1;
    }
    for k in 0..n {
        count[k + 1] += count[k];
    }
    let mut next = count.clone();
    let mut rows = vec![0usize; pat.row_idx.len()];
    let mut pos = vec![0usize; pat.row_idx.len()];
    for j in 0..n {
        for v in pat.col_ptr[j]..pat.col_ptr[j + 1] {
            let i = pat.row_idx[v];
            rows[next[i]] = j;
            pos[next[i]] = v;
            next[i] += 1;
        }
    }
    (
        Transposed {
            col_ptr: count,
            pos,
        },
        rows,
    )
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The variables a projection clamped, as a list and a mask (buffers reused across iterations).
struct Clamped {
    list: Vec<usize>,
    mask: Vec<bool>,
}

impl Clamped {
    fn new(n: usize) -> Self {
        Clamped {
            list: Vec::new(),
            mask: vec![false; n],
        }
    }
}

/// Predicted decrease −(gᵀs + ½ sᵀHs) of the Gauss–Newton model for the projected step `step` of the
/// damped step `delta` ((H + λD)δ = −g on the free variables, D = diag(H) floored at 1e−9; δ = 0 on
/// the held ones), without a product with H: on the free variables (Hδ)_k = −g_k − λD_kδ_k, so
/// δᵀHδ = −gᵀδ − λδᵀDδ; where the projection clamped (`is_clamped`, free variables only), s = δ + e
/// with e non-zero there alone, and sᵀHs = δᵀHδ + 2eᵀHδ + eᵀHe (eᵀHe from H's entries among them).
#[allow(clippy::too_many_arguments)]
fn predicted_decrease(
    pat: &Pattern,
    h: &[f64],
    g: &[f64],
    diag_pos: &[usize],
    lambda: f64,
    delta: &[f64],
    step: &[f64],
    is_clamped: impl Fn(usize) -> bool,
    clamped: &mut Clamped,
) -> f64 {
    let n = g.len();
    let damp = |k: usize| h[diag_pos[k]].max(1e-9);
    let dsd = (0..n).map(|k| damp(k) * delta[k] * delta[k]).sum::<f64>();
    let unprojected = 0.5 * (lambda * dsd - dot(g, delta));
    clamped.list.clear();
    clamped.list.extend((0..n).filter(|&k| is_clamped(k)));
    if clamped.list.is_empty() {
        return unprojected;
    }
    let e = |k: usize| step[k] - delta[k];
    let (mut g_e, mut e_h_delta) = (0.0, 0.0);
    for &k in &clamped.list {
        clamped.mask[k] = true;
        g_e += g[k] * e(k);
        e_h_delta += e(k) * (-g[k] - lambda * damp(k) * delta[k]);
    }
    let mut e_h_e = 0.0;
    for &j in &clamped.list {
        let range = pat.col_ptr[j]..pat.col_ptr[j + 1];
        for (&i, &v) in pat.row_idx[range.clone()].iter().zip(&h[range]) {
            if clamped.mask[i] {
                let both = if i == j { 1.0 } else { 2.0 };
                e_h_e += both * v * e(i) * e(j);
            }
        }
    }
    for &k in &clamped.list {
        clamped.mask[k] = false;
    }
    unprojected - (g_e + e_h_delta + 0.5 * e_h_e)
}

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

    /// r = (x − t) for a 1-block problem.
    struct Target(Vec<f64>);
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
    struct Rosen;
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

    #[test]
    fn redescending_loss_matches_reference_table() {
        let l = RedescendingLoss::default();
        let table = [
            (0.0, -0.2141),
            (0.5, -0.1131),
            (1.0, 0.2601),
            (2.0, 1.862),
            (3.0, 4.493),
            (5.0, 10.713),
            (10.0, 25.523),
            (15.0, 36.801),
            (20.0, 40.5007),
            (25.0, 40.4749),
            (50.0, 40.500),
        ];
        for (e, want) in table {
            let got = l.rho_e(e).0;
            assert!(
                (got - want).abs() < 6e-4,
                "ρ({e}) = {got}, reference {want}"
            );
        }
        // Derivative against finite differences, and the loss interface against ρ_e.
        for e in [0.3, 1.0, 2.9, 7.0, 12.0, 19.0, 30.0] {
            let h = 1e-6;
            let fd = (l.rho_e(e + h).0 - l.rho_e(e - h).0) / (2.0 * h);
            assert!((fd - l.rho_e(e).1).abs() < 1e-7);
            let v = l.evaluate(e * e);
            assert!((v.rho - l.rho_e(e).0).abs() < 1e-15);
            let fds = (l.evaluate(e * e + h).rho - l.evaluate(e * e - h).rho) / (2.0 * h);
            assert!((fds - v.d_rho).abs() < 1e-6);
            assert!(v.weight >= 0.0);
        }
    }

    /// A chain of blocks tied by second differences r = (x₀ − 2x₁ + x₂)·c + offset: linear, declared
    /// so or not.
    struct SecondDiff {
        linear: bool,
        offset: f64,
    }
    impl CostFunction for SecondDiff {
        fn num_residuals(&self) -> usize {
            2
        }
        fn evaluate(&self, p: &[&[f64]], r: &mut [f64], j: Option<&mut [Vec<f64>]>) -> bool {
            let c = [1.0, -2.0, 1.0];
            for k in 0..2 {
                r[k] = (0..3).map(|b| c[b] * p[b][k]).sum::<f64>() * 3.0 + self.offset;
            }
            if let Some(j) = j {
                for (b, jb) in j.iter_mut().enumerate() {
                    jb.fill(0.0);
                    jb[0] = 3.0 * c[b];
                    jb[3] = 3.0 * c[b];
                }
            }
            true
        }
        fn is_linear(&self) -> bool {
            self.linear
        }
    }

    #[test]
    fn constant_blocks_assembled_once_give_the_same_solution() {
        // Nonlinear data terms (Rosenbrock-like, on a robust loss) plus linear smoothing blocks: the
        // solution must not depend on whether the smoothing blocks declare themselves linear.
        let solve = |linear: bool| {
            let mut p = Problem::new();
            let blocks: Vec<usize> = (0..8)
                .map(|i| p.add_parameter_block(&[0.1 * i as f64, -0.2]))
                .collect();
            for (i, &b) in blocks.iter().enumerate() {
                let t = vec![(i as f64 * 0.7).sin(), (i as f64 * 0.3).cos()];
                p.add_residual_block(
                    "data",
                    Box::new(Target(t)),
                    Some(Arc::new(CauchyLoss { scale: 0.5 })),
                    &[b],
                );
            }
            for w in blocks.windows(3) {
                p.add_residual_block(
                    "smooth",
                    Box::new(SecondDiff {
                        linear,
                        offset: 0.05,
                    }),
                    None,
                    w,
                );
            }
            let s = p.solve(&SolverOptions::default());
            (s, p.parameters().to_vec())
        };
        let (sa, xa) = solve(false);
        let (sb, xb) = solve(true);
        assert!(sa.final_cost < sa.initial_cost);
        assert!((sa.final_cost - sb.final_cost).abs() < 1e-9 * sa.final_cost.max(1.0));
        for (a, b) in xa.iter().zip(&xb) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    }

    #[test]
    fn solves_coupled_rosenbrock_and_respects_bounds() {
        let mut p = Problem::new();
        let a = p.add_parameter_block(&[-1.2]);
        let b = p.add_parameter_block(&[1.0]);
        p.add_residual_block("rosen", Box::new(Rosen), None, &[a, b]);
        let s = p.solve(&SolverOptions {
            max_iterations: 500,
            ..Default::default()
        });
        assert!(s.final_cost < 1e-16, "{s:?}");
        assert!((p.block(a)[0] - 1.0).abs() < 1e-6 && (p.block(b)[0] - 1.0).abs() < 1e-6);
        // The time breakdown: one factorisation per logged iteration, parts within the whole.
        let t = s.timing;
        assert_eq!(t.factorisations, s.log.len());
        assert_eq!(t.total, s.seconds);
        assert!(t.residual_evaluation + t.jacobian_evaluation + t.linear_solver <= t.total);

        // With x ≤ 0.5 the constrained optimum is x = 0.5, y = 0.25.
        let mut p = Problem::new();
        let a = p.add_parameter_block(&[-1.2]);
        let b = p.add_parameter_block(&[1.0]);
        p.set_bounds(a, &[f64::NEG_INFINITY], &[0.5]);
        p.add_residual_block("rosen", Box::new(Rosen), None, &[a, b]);
        let s = p.solve(&SolverOptions {
            max_iterations: 500,
            ..Default::default()
        });
        assert!((p.block(a)[0] - 0.5).abs() < 1e-9, "{s:?}");
        assert!((p.block(b)[0] - 0.25).abs() < 1e-6);
        assert!(s.log.iter().any(|i| i.active_bounds > 0));
    }

    #[test]
    fn robust_loss_rejects_an_outlier() {
        // Five observations of the same value, one gross outlier: the robust fit stays with the inliers.
        let obs = [1.0, 1.1, 0.9, 1.05, 0.95, 40.0];
        let mut p = Problem::new();
        let a = p.add_parameter_block(&[1.5]);
        for o in obs {
            p.add_residual_block(
                "m",
                Box::new(Target(vec![o])),
                Some(Arc::new(RedescendingLoss::default())),
                &[a],
            );
        }
        let s = p.solve(&SolverOptions::default());
        assert!(
            (p.block(a)[0] - 1.0).abs() < 0.05,
            "{} {s:?}",
            p.block(a)[0]
        );
        // Term costs are reported and add up.
        let sum: f64 = s.term_costs.iter().map(|t| t.1).sum();
        assert!((sum - s.final_cost).abs() < 1e-12);
    }

    #[test]
    fn results_are_bit_identical_across_runs() {
        let run = || {
            let mut p = Problem::new();
            let blocks: Vec<usize> = (0..20)
                .map(|i| p.add_parameter_block(&[i as f64 * 0.1, 1.0]))
                .collect();
            for w in blocks.windows(2) {
                p.add_residual_block(
                    "rosen",
                    Box::new(Rosen),
                    Some(Arc::new(CauchyLoss { scale: 2.0 })),
                    &[w[0], w[1]],
                );
            }
            p.solve(&SolverOptions::default());
            p.parameters().to_vec()
        };
        assert_eq!(run(), run());
    }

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

    /// Blocks of 3, 2 and 3 unknowns, the first two coupled, the last alone: H's pattern (with a zero
    /// block pair), its size and SPD values [`test_entry`] on it. Only the pattern of the problem is
    /// used: its cost functions are never evaluated.
    fn banded_test_system() -> (Pattern, usize, Vec<f64>) {
        let mut p = Problem::new();
        let b: Vec<usize> = [3, 2, 3]
            .iter()
            .map(|&m| p.add_parameter_block(&vec![0.0; m]))
            .collect();
        p.add_residual_block("t", Box::new(Rosen), None, &[b[0], b[1]]);
        p.add_residual_block("t", Box::new(Target(vec![0.0; 3])), None, &[b[2]]);
        let pat = p.pattern();
        let n = 8;
        let h: Vec<f64> = (0..n)
            .flat_map(|j| {
                let rows = &pat.row_idx[pat.col_ptr[j]..pat.col_ptr[j + 1]];
                rows.iter().map(move |&i| test_entry(i, j))
            })
            .collect();
        (pat, n, h)
    }

    /// Entry (i, j) of [`banded_test_system`]'s H (diagonally dominant, zero across the blocks).
    fn test_entry(i: usize, j: usize) -> f64 {
        match (i < 5) == (j < 5) {
            true => 1.0 / (1.0 + (i as f64 - j as f64).abs()) + if i == j { 2.0 } else { 0.0 },
            false => 0.0,
        }
    }

    #[test]
    fn predicted_decrease_of_a_clamped_step_equals_the_model_with_h() {
        // H: SPD values on a pattern with a zero block pair; a held variable (1), then δ from the
        // damped system.
        let (pat, n, h) = banded_test_system();
        let entry = test_entry;
        let dense: Vec<Vec<f64>> = (0..n)
            .map(|i| (0..n).map(|j| entry(i, j)).collect())
            .collect();
        let diag_pos: Vec<usize> = (0..n).map(|c| pat.col_ptr[c]).collect();
        let g: Vec<f64> = (0..n).map(|k| (k as f64 * 0.7).sin() - 0.2).collect();
        let (lambda, held) = (0.3, 1);
        // Solve (H + λD)δ = −g on the free variables by Gauss–Jordan elimination.
        let free: Vec<usize> = (0..n).filter(|&k| k != held).collect();
        let m = free.len();
        let mut a: Vec<Vec<f64>> = free
            .iter()
            .map(|&i| {
                let mut row: Vec<f64> = free.iter().map(|&j| dense[i][j]).collect();
                row.push(-g[i]);
                row
            })
            .collect();
        for (r, &i) in free.iter().enumerate() {
            a[r][r] += lambda * dense[i][i];
        }
        for c in 0..m {
            let piv = a[c][c];
            let pivot_row = a[c].clone();
            for (r, row) in a.iter_mut().enumerate() {
                if r != c {
                    let f = row[c] / piv;
                    for (x, y) in row.iter_mut().zip(&pivot_row) {
                        *x -= f * y;
                    }
                }
            }
        }
        let mut delta = vec![0.0; n];
        for (r, &i) in free.iter().enumerate() {
            delta[i] = a[r][m] / a[r][r];
        }
        // Clamp three free variables (two coupled, one in the lone block) part of the way.
        let clamp = [0usize, 3, 6];
        let step: Vec<f64> = (0..n)
            .map(|k| {
                if clamp.contains(&k) {
                    0.4 * delta[k]
                } else {
                    delta[k]
                }
            })
            .collect();
        // The model value −(gᵀs + ½sᵀHs) with the dense H, and the function under test.
        let direct = |s: &[f64]| {
            let hs: Vec<f64> = (0..n)
                .map(|i| (0..n).map(|j| dense[i][j] * s[j]).sum())
                .collect();
            -(dot(&g, s) + 0.5 * dot(s, &hs))
        };
        let mut scratch = Clamped::new(n);
        let mut fast = |s: &[f64], is_clamped: &dyn Fn(usize) -> bool| {
            predicted_decrease(
                &pat,
                &h,
                &g,
                &diag_pos,
                lambda,
                &delta,
                s,
                is_clamped,
                &mut scratch,
            )
        };
        // Clamped, and unclamped (s = δ: the same formula without the correction).
        for (s, want, got) in [
            (
                "clamped",
                direct(&step),
                fast(&step, &|k| clamp.contains(&k)),
            ),
            ("unclamped", direct(&delta), fast(&delta, &|_| false)),
        ] {
            assert!(
                (got - want).abs() < 1e-12 * want.abs().max(1.0),
                "{s}: {got} vs {want}"
            );
        }
        assert!(scratch.mask.iter().all(|m| !m), "mask left clean");
    }

    #[test]
    fn damped_solve_holds_active_variables_and_leaves_h_as_it_was() {
        let (pat, n, mut h) = banded_test_system();
        let entry = test_entry;
        let before = h.clone();
        let symbolic =
            SymbolicSparseColMatRef::<usize>::new_checked(n, n, &pat.col_ptr, None, &pat.row_idx);
        let (upper, llt) = analyse(&pat, symbolic);
        let mut ws = StepWorkspace::new(&llt);
        let diag_pos: Vec<usize> = (0..n).map(|c| pat.col_ptr[c]).collect();
        let g: Vec<f64> = (0..n).map(|k| (k as f64 * 0.7).sin() - 0.2).collect();
        // Two held variables in the coupled block (their entries with each other are zeroed twice).
        let active: Vec<bool> = (0..n).map(|k| k == 1 || k == 3).collect();
        let lambda = 0.3;
        let system = DampedSystem {
            symbolic,
            llt: &llt,
            pat: &pat,
            upper: &upper,
            diag_pos: &diag_pos,
            g: &g,
            active: &active,
        };
        let delta = system.solve(&mut ws, lambda, &mut h).expect("SPD");
        assert_eq!(h, before, "H restored bit for bit");
        for i in 0..n {
            if active[i] {
                assert_eq!(delta[i], 0.0, "held variable {i} moved");
                continue;
            }
            // Row i of (H + λ·diag(H)) δ + g over the free variables.
            let r: f64 = (0..n)
                .filter(|&j| !active[j])
                .map(|j| entry(i, j) * delta[j])
                .sum::<f64>()
                + lambda * entry(i, i) * delta[i]
                + g[i];
            assert!(r.abs() < 1e-12, "row {i}: residual {r}");
        }
    }
}
