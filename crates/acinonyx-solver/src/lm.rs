//! The bounded Levenberg–Marquardt loop: options, termination, the per-iteration log and the summary.

use crate::normal_equations::ConstantPart;
use crate::pattern::analyse;
use crate::problem::Problem;
use crate::step::{predicted_decrease, Clamped, DampedSystem, StepWorkspace};
use faer::sparse::SymbolicSparseColMatRef;
use std::time::Instant;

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
        self.linearise(&pat, &mut h, &mut g, None, None);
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
                self.linearise(&pat, &mut h, &mut g, Some(&constant), None);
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
            // Damped, active-set-reduced normal equations. A variable at its bound whose step points
            // outwards (the coupling in H pushes it there although its own gradient does not) is held
            // too and the system solved again, so that the projection does not cut the step of the
            // variables it is coupled with (a projected-Newton active set); at most a few rounds.
            let mut held = active.clone();
            let tf = Instant::now();
            let mut step = None;
            for _round in 0..4 {
                let system = DampedSystem {
                    symbolic,
                    llt: &sym_llt,
                    pat: &pat,
                    upper: &upper,
                    diag_pos: &diag_pos,
                    g: &g,
                    active: &held,
                };
                timing.factorisations += 1;
                step = system.solve(&mut ws, lambda, &mut h);
                let Some(delta) = &step else { break };
                let mut more = false;
                for k in 0..n {
                    if !held[k]
                        && ((self.x[k] <= self.lower[k] && delta[k] < 0.0)
                            || (self.x[k] >= self.upper[k] && delta[k] > 0.0))
                    {
                        held[k] = true;
                        more = true;
                    }
                }
                if !more {
                    break;
                }
            }
            timing.linear_solver += tf.elapsed().as_secs_f64();
            let active_bounds = held.iter().filter(|&&a| a).count();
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::loss::{CauchyLoss, RedescendingLoss};
    use crate::test_costs::{Rosen, Target};
    use crate::CostFunction;
    use std::sync::Arc;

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
    fn results_are_bit_identical_across_thread_counts() {
        // Sequential (set_threads(1)) against parallel evaluation on rayon pools of 1, 2, 3 and 8
        // threads: parameters, costs per term and iteration counts must agree to the bit.
        let run = |threads: usize, pool: usize| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(pool)
                .build()
                .unwrap();
            pool.install(|| {
                let mut p = Problem::new();
                p.set_threads(threads);
                let blocks: Vec<usize> = (0..300)
                    .map(|i| {
                        p.add_parameter_block(&[(i as f64 * 0.37).sin(), 1.0 + 1e-3 * i as f64])
                    })
                    .collect();
                for w in blocks.windows(2) {
                    p.add_residual_block(
                        "rosen",
                        Box::new(Rosen),
                        Some(Arc::new(CauchyLoss { scale: 2.0 })),
                        &[w[0], w[1]],
                    );
                }
                for w in blocks.windows(3).step_by(7) {
                    p.add_residual_block("skip", Box::new(Rosen), None, &[w[2], w[0]]);
                }
                let s = p.solve(&SolverOptions::default());
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<u64>>();
                let terms: Vec<f64> = s.term_costs.iter().map(|t| t.1).collect();
                (
                    bits(p.parameters()),
                    s.final_cost.to_bits(),
                    bits(&terms),
                    s.iterations,
                )
            })
        };
        let sequential = run(1, 1);
        assert!(sequential.3 > 3, "{} iterations", sequential.3);
        for pool in [1, 2, 3, 8] {
            assert!(
                run(pool.max(2), pool) == sequential,
                "{pool} threads differ from a sequential solve"
            );
        }
    }
}
