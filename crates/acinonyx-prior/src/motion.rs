//! Linear-regression motion prior: `x_t ≈ W·[x_{t−w}; …; x_{t−1}] + b` (oldest first).
//!
//! `W` is 28 × 28·w (row = predicted coordinate, column `28·lag + i` = coordinate `i` of the state
//! `w − lag` frames back), `b` has 28 entries. Training windows are built inside each segment only.
//!
//! Fits:
//! * **Multi-task Lasso**, scikit-learn's `MultiTaskLasso` objective
//!   `(1/(2n))‖Y − XW − 1bᵀ‖²_F + α Σ_i ‖W_{:,i}‖₂` (an input is used by all outputs or by none), with the
//!   intercept fitted by centring X and Y and no standardisation. Block coordinate descent over inputs on
//!   the Gram matrix `XᵀX` (so one update costs O(inputs · outputs) instead of O(samples · outputs)),
//!   stopped like scikit-learn: when the largest coefficient change relative to the largest coefficient
//!   drops below `tol` and the duality gap is below `tol·‖Y_c‖²_F`.
//! * **OLS**: least squares on the centred data by column-pivoted QR (faer).
//!
//! σ²_p is the (population) variance of the training residuals of output p; the prior's weight is 1/σ²_p.

use crate::{State, N_COORDS};
use faer::linalg::solvers::SolveLstsq;

/// Smallest σ² stored: keeps the weight 1/σ² finite when an output is predicted exactly.
pub const MIN_VARIANCE: f64 = 1e-12;

/// Indices of the base position (x, y, z) and yaw ψ in the 28-coordinate state.
pub const BASE_X: usize = 0;
/// Base y.
pub const BASE_Y: usize = 1;
/// Base z.
pub const BASE_Z: usize = 2;
/// Base yaw ψ.
pub const BASE_PSI: usize = 5;

/// The frame the regression works in.
///
/// * `Absolute` (the paper's): the 28 coordinates as they are, world frame. The fit then learns where
///   the training trials happened and which way the animals ran: with the paper's data the Lasso's
///   base-x coefficients sum to 0.988 with an intercept of 0.105 m, a pull towards x ≈ 8.8 m, and the
///   yaw's towards ψ ≈ 2.7 rad — a bias for every trial filmed elsewhere or in another direction.
/// * `Heading`: every state of a window (and the target) is expressed relative to the window's last
///   state `x_{t−1}`: the base position as its offset from the last one, turned into the last heading
///   (`Rz(−ψ_{t−1})`: forward and sideways), the base height and yaw as differences; roll, pitch and the
///   joint angles unchanged. The model is then the same wherever the animal is, whichever way it runs
///   and whatever the ground's height in world coordinates.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum MotionFrame {
    /// World coordinates (the paper's).
    #[default]
    Absolute,
    /// Relative to the window's last state, in its heading.
    Heading,
}

impl std::fmt::Display for MotionFrame {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            MotionFrame::Absolute => "absolute",
            MotionFrame::Heading => "heading",
        })
    }
}

/// `s` relative to the reference state `r` (see [`MotionFrame::Heading`]).
pub fn relative_to(s: &State, r: &State) -> State {
    let (sn, cs) = r[BASE_PSI].sin_cos();
    let (dx, dy) = (s[BASE_X] - r[BASE_X], s[BASE_Y] - r[BASE_Y]);
    let mut o = *s;
    o[BASE_X] = cs * dx + sn * dy;
    o[BASE_Y] = -sn * dx + cs * dy;
    o[BASE_Z] = s[BASE_Z] - r[BASE_Z];
    o[BASE_PSI] = s[BASE_PSI] - r[BASE_PSI];
    o
}

/// The inverse of [`relative_to`]: the world state whose offset from `r` is `o`.
pub fn absolute_from(o: &State, r: &State) -> State {
    let (sn, cs) = r[BASE_PSI].sin_cos();
    let mut s = *o;
    s[BASE_X] = r[BASE_X] + cs * o[BASE_X] - sn * o[BASE_Y];
    s[BASE_Y] = r[BASE_Y] + sn * o[BASE_X] + cs * o[BASE_Y];
    s[BASE_Z] = r[BASE_Z] + o[BASE_Z];
    s[BASE_PSI] = r[BASE_PSI] + o[BASE_PSI];
    s
}

/// One partial derivative: `(row, column, value)`.
pub type Partial = (usize, usize, f64);

/// Non-identity partial derivatives of [`relative_to`]: `(row, column, ∂o_row/∂s_column)` with respect
/// to `s` and `(row, column, ∂o_row/∂r_column)` with respect to `r`. Every other entry of `∂o/∂s` is the
/// identity's and of `∂o/∂r` zero.
pub fn relative_to_jacobian(s: &State, r: &State) -> ([Partial; 4], [Partial; 8]) {
    let (sn, cs) = r[BASE_PSI].sin_cos();
    let o = relative_to(s, r);
    let ds = [
        (BASE_X, BASE_X, cs),
        (BASE_X, BASE_Y, sn),
        (BASE_Y, BASE_X, -sn),
        (BASE_Y, BASE_Y, cs),
    ];
    let dr = [
        (BASE_X, BASE_X, -cs),
        (BASE_X, BASE_Y, -sn),
        (BASE_X, BASE_PSI, o[BASE_Y]),
        (BASE_Y, BASE_X, sn),
        (BASE_Y, BASE_Y, -cs),
        (BASE_Y, BASE_PSI, -o[BASE_X]),
        (BASE_Z, BASE_Z, -1.0),
        (BASE_PSI, BASE_PSI, -1.0),
    ];
    (ds, dr)
}

/// Regression method.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum LrMethod {
    /// Multi-task Lasso (row-group L1 penalty).
    Lasso,
    /// Ordinary least squares.
    Ols,
}

impl std::fmt::Display for LrMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            LrMethod::Lasso => "lasso",
            LrMethod::Ols => "ols",
        })
    }
}

/// Errors of the motion model.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MotionError {
    /// Bad settings or parameter shapes.
    #[error("invalid motion prior: {0}")]
    Invalid(String),
    /// No segment is longer than the window.
    #[error("no training sample: every segment has at most {window} frames (window {window})")]
    NoSamples {
        /// The window length.
        window: usize,
    },
    /// The least-squares solution is not finite (a rank-deficient design).
    #[error("OLS produced non-finite coefficients (rank-deficient design); use --method lasso")]
    Singular,
}

/// A fitted motion prior.
#[derive(Debug, Clone, PartialEq)]
pub struct MotionPrior {
    window: usize,
    coef: Vec<f64>,
    intercept: State,
    sigma: State,
    frame: MotionFrame,
}

impl MotionPrior {
    /// Builds a prior from `coef` (28 rows of 28·`window` entries, row-major), the intercept and the
    /// per-output residual standard deviations σ (floored at √[`MIN_VARIANCE`]).
    pub fn from_parts(
        window: usize,
        coef: Vec<f64>,
        intercept: State,
        sigma: State,
    ) -> Result<Self, MotionError> {
        if window == 0 || coef.len() != N_COORDS * N_COORDS * window {
            return Err(MotionError::Invalid(format!(
                "window {window} needs a 28 × {} coefficient matrix, got {} entries",
                N_COORDS * window,
                coef.len()
            )));
        }
        if coef
            .iter()
            .chain(&intercept)
            .chain(&sigma)
            .any(|v| !v.is_finite())
            || sigma.iter().any(|s| *s < 0.0)
        {
            return Err(MotionError::Invalid(
                "coefficients, intercept and σ must be finite, σ ≥ 0".into(),
            ));
        }
        let sigma = sigma.map(|s| s.max(MIN_VARIANCE.sqrt()));
        Ok(MotionPrior {
            window,
            coef,
            intercept,
            sigma,
            frame: MotionFrame::Absolute,
        })
    }

    /// The same model working in `frame` (its coefficients must have been fitted in that frame).
    pub fn with_frame(mut self, frame: MotionFrame) -> Self {
        self.frame = frame;
        self
    }

    /// The frame the regression works in.
    pub fn frame(&self) -> MotionFrame {
        self.frame
    }

    /// Number of past frames used.
    pub fn window(&self) -> usize {
        self.window
    }
    /// `W`, 28 rows × 28·window columns, row-major; column `28·lag + i` multiplies coordinate `i` of
    /// the `lag`-th input frame (lag 0 = oldest, `t − window`).
    pub fn coef(&self) -> &[f64] {
        &self.coef
    }
    /// `∂ x̂_t[out] / ∂ x_{t−window+lag}[input]`.
    pub fn coef_at(&self, out: usize, lag: usize, input: usize) -> f64 {
        self.coef[out * N_COORDS * self.window + lag * N_COORDS + input]
    }
    /// The intercept `b`.
    pub fn intercept(&self) -> &State {
        &self.intercept
    }
    /// Residual standard deviation σ_p of each output (the prior weights the squared error by 1/σ²_p).
    pub fn sigma(&self) -> &State {
        &self.sigma
    }
    /// Number of non-zero coefficients of `W`.
    pub fn nonzeros(&self) -> usize {
        self.coef.iter().filter(|c| **c != 0.0).count()
    }

    /// The regression's own output `W·[inputs] + b` for `inputs` already in the model's frame.
    pub fn regress(&self, inputs: &[State]) -> State {
        let n_in = N_COORDS * self.window;
        std::array::from_fn(|o| {
            let row = &self.coef[o * n_in..(o + 1) * n_in];
            self.intercept[o]
                + inputs
                    .iter()
                    .flatten()
                    .zip(row)
                    .map(|(x, w)| x * w)
                    .sum::<f64>()
        })
    }

    /// Prediction of `x_t` (world coordinates) from the `window` previous states `past` (oldest first).
    ///
    /// # Panics
    /// If `past.len() != self.window()`.
    pub fn predict(&self, past: &[State]) -> State {
        assert_eq!(
            past.len(),
            self.window,
            "MotionPrior::predict needs exactly `window` past states"
        );
        match self.frame {
            MotionFrame::Absolute => self.regress(past),
            MotionFrame::Heading => {
                let r = past[self.window - 1];
                let rel: Vec<State> = past.iter().map(|s| relative_to(s, &r)).collect();
                absolute_from(&self.regress(&rel), &r)
            }
        }
    }
}

/// Motion-model training settings.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MotionOptions {
    /// Number of past frames.
    pub window: usize,
    /// Lasso or OLS.
    pub method: LrMethod,
    /// Lasso penalty α (ignored by OLS).
    pub alpha: f64,
    /// Lasso tolerance (scikit-learn's `tol`, 1e−4).
    pub tol: f64,
    /// Maximum Lasso sweeps over all inputs.
    pub max_iter: usize,
    /// The frame the regression works in (files written before this setting existed: absolute).
    #[serde(default)]
    pub frame: MotionFrame,
}

impl Default for MotionOptions {
    fn default() -> Self {
        MotionOptions {
            window: 4,
            method: LrMethod::Lasso,
            alpha: 1e-2,
            tol: 1e-4,
            max_iter: 20000,
            frame: MotionFrame::Absolute,
        }
    }
}

/// Result of [`fit_motion`].
#[derive(Debug, Clone)]
pub struct MotionFit {
    /// The fitted prior.
    pub prior: MotionPrior,
    /// Number of training windows.
    pub n_samples: usize,
    /// Root mean squared training residual over all outputs.
    pub train_rmse: f64,
    /// Coordinate-descent sweeps (0 for OLS).
    pub n_iter: usize,
    /// Final duality gap of the Lasso problem, scaled like scikit-learn (0 for OLS).
    pub duality_gap: f64,
    /// Whether the Lasso met its tolerance (always true for OLS).
    pub converged: bool,
}

/// Regression design built from segments: `x` is n × 28·window, `y` is n × 28, both row-major.
#[derive(Debug, Clone, Default)]
pub struct Windows {
    /// Inputs (oldest frame first).
    pub x: Vec<f64>,
    /// Targets.
    pub y: Vec<f64>,
    /// Number of samples n.
    pub n: usize,
}

/// Builds the regression samples of `window` frames in `frame`; in each segment the targets are the
/// frames with index ≥ `first_target.max(window)`, so windows never cross a segment border.
pub fn build_windows<'a>(
    segments: impl IntoIterator<Item = &'a [State]>,
    window: usize,
    first_target: usize,
    frame: MotionFrame,
) -> Windows {
    let mut w = Windows::default();
    for s in segments {
        for t in first_target.max(window)..s.len() {
            match frame {
                MotionFrame::Absolute => {
                    w.x.extend(s[t - window..t].iter().flatten());
                    w.y.extend(&s[t]);
                }
                MotionFrame::Heading => {
                    let r = &s[t - 1];
                    for past in &s[t - window..t] {
                        w.x.extend(relative_to(past, r));
                    }
                    w.y.extend(relative_to(&s[t], r));
                }
            }
            w.n += 1;
        }
    }
    w
}

/// Fits the motion prior on all windows of `segments`.
pub fn fit_motion(segments: &[&[State]], opts: &MotionOptions) -> Result<MotionFit, MotionError> {
    if opts.window == 0 || !(opts.alpha >= 0.0 && opts.tol > 0.0) || opts.max_iter == 0 {
        return Err(MotionError::Invalid(
            "window and max_iter must be positive, alpha ≥ 0, tol > 0".into(),
        ));
    }
    let w = build_windows(segments.iter().copied(), opts.window, 0, opts.frame);
    if w.n == 0 {
        return Err(MotionError::NoSamples {
            window: opts.window,
        });
    }
    let (n, p, t) = (w.n, N_COORDS * opts.window, N_COORDS);
    let x_mean = column_means(&w.x, n, p);
    let y_mean = column_means(&w.y, n, t);
    let xc = centred(&w.x, &x_mean, p);
    let yc = centred(&w.y, &y_mean, t);
    // beta: p × t (row = input)
    let (beta, n_iter, gap, converged) = match opts.method {
        LrMethod::Lasso => multitask_lasso(&xc, &yc, n, p, t, opts.alpha, opts.tol, opts.max_iter),
        LrMethod::Ols => (ols(&xc, &yc, n, p, t)?, 0, 0.0, true),
    };
    let mut coef = vec![0.0; t * p];
    for i in 0..p {
        for o in 0..t {
            coef[o * p + i] = beta[i * t + o];
        }
    }
    let intercept: State = std::array::from_fn(|o| {
        y_mean[o] - (0..p).map(|i| x_mean[i] * beta[i * t + o]).sum::<f64>()
    });
    // residuals
    let mut sum = [0.0; N_COORDS];
    let mut sum_sq = [0.0; N_COORDS];
    for s in 0..n {
        let xs = &w.x[s * p..(s + 1) * p];
        for o in 0..t {
            let pred = intercept[o]
                + coef[o * p..(o + 1) * p]
                    .iter()
                    .zip(xs)
                    .map(|(c, x)| c * x)
                    .sum::<f64>();
            let r = w.y[s * t + o] - pred;
            sum[o] += r;
            sum_sq[o] += r * r;
        }
    }
    let nf = n as f64;
    let variance: State = std::array::from_fn(|o| sum_sq[o] / nf - (sum[o] / nf).powi(2));
    let train_rmse = (sum_sq.iter().sum::<f64>() / (nf * t as f64)).sqrt();
    let sigma = variance.map(|v| v.max(MIN_VARIANCE).sqrt());
    let prior =
        MotionPrior::from_parts(opts.window, coef, intercept, sigma)?.with_frame(opts.frame);
    Ok(MotionFit {
        prior,
        n_samples: n,
        train_rmse,
        n_iter,
        duality_gap: gap,
        converged,
    })
}

/// Root mean squared prediction error of `prior` over all windows of `segments` whose target index is
/// ≥ `first_target` (and ≥ the window), with the number of windows.
pub fn rmse(prior: &MotionPrior, segments: &[&[State]], first_target: usize) -> (f64, usize) {
    let mut sq = 0.0;
    let mut n = 0;
    for s in segments {
        for t in first_target.max(prior.window)..s.len() {
            let pred = prior.predict(&s[t - prior.window..t]);
            sq += pred
                .iter()
                .zip(&s[t])
                .map(|(a, b)| (a - b).powi(2))
                .sum::<f64>();
            n += 1;
        }
    }
    ((sq / (n * N_COORDS) as f64).sqrt(), n)
}

fn column_means(a: &[f64], n: usize, p: usize) -> Vec<f64> {
    let mut m = vec![0.0; p];
    for row in a.chunks_exact(p) {
        m.iter_mut().zip(row).for_each(|(m, v)| *m += v);
    }
    m.iter_mut().for_each(|v| *v /= n as f64);
    m
}

fn centred(a: &[f64], mean: &[f64], p: usize) -> Vec<f64> {
    a.chunks_exact(p)
        .flat_map(|row| row.iter().zip(mean).map(|(v, m)| v - m))
        .collect()
}

/// Least squares `min ‖Y − X B‖` by column-pivoted QR; returns B (p × t, row-major).
fn ols(x: &[f64], y: &[f64], n: usize, p: usize, t: usize) -> Result<Vec<f64>, MotionError> {
    if n < p {
        return Err(MotionError::Invalid(format!(
            "OLS needs at least as many samples as inputs ({n} < {p}); use --method lasso or a shorter window"
        )));
    }
    let xm = faer::Mat::<f64>::from_fn(n, p, |i, j| x[i * p + j]);
    let ym = faer::Mat::<f64>::from_fn(n, t, |i, j| y[i * t + j]);
    let b = xm.col_piv_qr().solve_lstsq(&ym);
    let out: Vec<f64> = (0..p)
        .flat_map(|i| (0..t).map(move |o| (i, o)))
        .map(|(i, o)| b[(i, o)])
        .collect();
    if out.iter().any(|v| !v.is_finite()) {
        return Err(MotionError::Singular);
    }
    Ok(out)
}

/// Block coordinate descent for `½‖Y − XB‖²_F + α n Σ_i ‖B_i‖₂` on centred data (B: p × t, row i = input i).
///
/// Works on the Gram matrix `G = XᵀX` and keeps `H = Xᵀ(Y − XB)` up to date. Returns
/// (B, sweeps, duality gap, converged).
#[allow(clippy::too_many_arguments)]
pub(crate) fn multitask_lasso(
    x: &[f64],
    y: &[f64],
    n: usize,
    p: usize,
    t: usize,
    alpha: f64,
    tol: f64,
    max_iter: usize,
) -> (Vec<f64>, usize, f64, bool) {
    // G = XᵀX (p × p), C = XᵀY (p × t)
    let mut g = vec![0.0; p * p];
    let mut c = vec![0.0; p * t];
    for s in 0..n {
        let xs = &x[s * p..(s + 1) * p];
        let ys = &y[s * t..(s + 1) * t];
        for i in 0..p {
            let xi = xs[i];
            if xi == 0.0 {
                continue;
            }
            for (gij, xj) in g[i * p..(i + 1) * p].iter_mut().zip(xs).skip(i) {
                *gij += xi * xj;
            }
            for (cio, yo) in c[i * t..(i + 1) * t].iter_mut().zip(ys) {
                *cio += xi * yo;
            }
        }
    }
    for i in 0..p {
        for j in 0..i {
            g[i * p + j] = g[j * p + i];
        }
    }
    let y_norm2: f64 = y.iter().map(|v| v * v).sum();
    let l1 = alpha * n as f64;
    let gap_tol = tol * y_norm2;
    let mut b = vec![0.0; p * t];
    let mut h = c.clone();
    let mut gap = f64::INFINITY;
    let mut tmp = vec![0.0; t];
    let mut delta = vec![0.0; t];
    for sweep in 1..=max_iter {
        let mut w_max = 0.0f64;
        let mut d_w_max = 0.0f64;
        for j in 0..p {
            let gjj = g[j * p + j];
            if gjj == 0.0 {
                continue;
            }
            let bj = &b[j * t..(j + 1) * t];
            for o in 0..t {
                tmp[o] = h[j * t + o] + gjj * bj[o];
            }
            let norm = tmp.iter().map(|v| v * v).sum::<f64>().sqrt();
            let scale = if norm > l1 {
                (1.0 - l1 / norm) / gjj
            } else {
                0.0
            };
            let mut changed = false;
            for o in 0..t {
                let new = tmp[o] * scale;
                delta[o] = new - bj[o];
                changed |= delta[o] != 0.0;
                d_w_max = d_w_max.max(delta[o].abs());
                w_max = w_max.max(new.abs());
            }
            if changed {
                for (o, d) in delta.iter().enumerate() {
                    b[j * t + o] += d;
                }
                for k in 0..p {
                    let gkj = g[k * p + j];
                    if gkj != 0.0 {
                        for (hk, d) in h[k * t..(k + 1) * t].iter_mut().zip(&delta) {
                            *hk -= gkj * d;
                        }
                    }
                }
            }
        }
        if w_max == 0.0 || d_w_max / w_max < tol || sweep == max_iter {
            gap = duality_gap(&b, &c, &h, y_norm2, l1, p, t);
            if gap < gap_tol {
                return (b, sweep, gap, true);
            }
        }
        if sweep == max_iter {
            return (b, sweep, gap, false);
        }
    }
    (b, max_iter, gap, false)
}

/// Duality gap of the group-Lasso problem from Gram quantities: with R = Y − XB,
/// ‖R‖² = ‖Y‖² − ⟨B, C⟩ − ⟨B, H⟩, tr(RᵀY) = ‖Y‖² − ⟨B, C⟩, XᵀR = H.
fn duality_gap(b: &[f64], c: &[f64], h: &[f64], y_norm2: f64, l1: f64, p: usize, t: usize) -> f64 {
    let bc: f64 = b.iter().zip(c).map(|(x, y)| x * y).sum();
    let bh: f64 = b.iter().zip(h).map(|(x, y)| x * y).sum();
    let r_norm2 = (y_norm2 - bc - bh).max(0.0);
    let r_dot_y = y_norm2 - bc;
    let dual_norm = (0..p)
        .map(|i| {
            h[i * t..(i + 1) * t]
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    let (konst, mut gap) = if dual_norm > l1 {
        let k = l1 / dual_norm;
        (k, 0.5 * r_norm2 * (1.0 + k * k))
    } else {
        (1.0, r_norm2)
    };
    let l21: f64 = (0..p)
        .map(|i| {
            b[i * t..(i + 1) * t]
                .iter()
                .map(|v| v * v)
                .sum::<f64>()
                .sqrt()
        })
        .sum();
    gap += l1 * l21 - konst * r_dot_y;
    gap
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// With an orthogonal design XᵀX = n I (centred columns), the group-Lasso minimiser is the
    /// group soft-threshold of the OLS solution: B_i = (1 − α/‖β_i‖)₊ β_i, β = XᵀY / n.
    #[test]
    fn lasso_matches_group_soft_threshold_on_orthogonal_design() {
        let n = 8;
        // columns of a Hadamard matrix (without the constant one): orthogonal, zero mean, ±1
        let h = |i: usize, j: usize| {
            if (i & j).count_ones() % 2 == 0 {
                1.0
            } else {
                -1.0
            }
        };
        let p = 3;
        let t = 2;
        let x: Vec<f64> = (0..n).flat_map(|s| (1..=p).map(move |j| h(s, j))).collect();
        let y: Vec<f64> = (0..n)
            .flat_map(|s| {
                [
                    0.9 * h(s, 1) + 0.3 * h(s, 2) - 0.05 * h(s, 3),
                    -0.4 * h(s, 1) + 0.2 * h(s, 2),
                ]
            })
            .collect();
        let alpha = 0.3;
        let (b, _, _, conv) = multitask_lasso(&x, &y, n, p, t, alpha, 1e-12, 1000);
        assert!(conv);
        for i in 0..p {
            let beta: Vec<f64> = (0..t)
                .map(|o| (0..n).map(|s| x[s * p + i] * y[s * t + o]).sum::<f64>() / n as f64)
                .collect();
            let norm = beta.iter().map(|v| v * v).sum::<f64>().sqrt();
            for o in 0..t {
                let expect = (1.0 - alpha / norm).max(0.0) * beta[o];
                assert!(
                    (b[i * t + o] - expect).abs() < 1e-12,
                    "{i},{o}: {} vs {expect}",
                    b[i * t + o]
                );
            }
        }
        // row 2 (‖β‖ ≈ 0.36 > 0.3) survives shrunk, row 3 (0.05) is exactly zero
        assert!(b[2] != 0.0 && b[4] == 0.0 && b[5] == 0.0);
    }

    fn random_walks(seed: u64) -> Vec<Vec<State>> {
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed);
        (0..3)
            .map(|_| {
                let mut x = [0.0; N_COORDS];
                (0..60)
                    .map(|_| {
                        for v in x.iter_mut() {
                            *v = 0.9 * *v + rng.random::<f64>() - 0.5;
                        }
                        x
                    })
                    .collect()
            })
            .collect()
    }

    #[test]
    fn ols_recovers_an_exact_linear_system_and_lasso_shrinks() {
        // x_t = A x_{t−1} + c exactly, so OLS (window 1) must find A and c with zero residual.
        let a = |o: usize, i: usize| {
            if o == i {
                0.8
            } else if i == (o + 1) % N_COORDS {
                0.1
            } else {
                0.0
            }
        };
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let segs: Vec<Vec<State>> = (0..40)
            .map(|_| {
                let mut x: State = std::array::from_fn(|_| rng.random::<f64>() * 4.0 - 2.0);
                (0..3)
                    .map(|_| {
                        let cur = x;
                        x = std::array::from_fn(|o| {
                            0.5 + (0..N_COORDS).map(|i| a(o, i) * cur[i]).sum::<f64>()
                        });
                        cur
                    })
                    .collect()
            })
            .collect();
        let refs: Vec<&[State]> = segs.iter().map(|s| s.as_slice()).collect();
        let opts = MotionOptions {
            window: 1,
            method: LrMethod::Ols,
            ..Default::default()
        };
        let fit = fit_motion(&refs, &opts).unwrap();
        assert_eq!(fit.n_samples, 80);
        assert!(fit.train_rmse < 1e-10, "{}", fit.train_rmse);
        for o in 0..N_COORDS {
            assert!((fit.prior.intercept()[o] - 0.5).abs() < 1e-9);
            for i in 0..N_COORDS {
                assert!((fit.prior.coef_at(o, 0, i) - a(o, i)).abs() < 1e-9);
            }
        }
        let lasso = fit_motion(
            &refs,
            &MotionOptions {
                window: 1,
                alpha: 1e-2,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(lasso.converged && lasso.train_rmse > fit.train_rmse);
        assert!(lasso.prior.nonzeros() <= 28 * 28 && lasso.prior.nonzeros() % 28 == 0);
    }

    #[test]
    fn windows_never_cross_segments() {
        let segs = random_walks(2);
        let refs: Vec<&[State]> = segs.iter().map(|s| s.as_slice()).collect();
        let w = build_windows(refs.iter().copied(), 4, 0, MotionFrame::Absolute);
        assert_eq!(w.n, 3 * (60 - 4));
        // sample 56 is the first of segment 1: its inputs are segment 1's frames 0..4
        assert_eq!(&w.x[56 * 112..56 * 112 + 28], &segs[1][0][..]);
        assert_eq!(&w.y[56 * 28..57 * 28], &segs[1][4][..]);
        let fit = fit_motion(&refs, &MotionOptions::default()).unwrap();
        // predict reproduces the training residual RMSE
        let (r, n) = rmse(&fit.prior, &refs, 0);
        assert_eq!(n, w.n);
        assert!((r - fit.train_rmse).abs() < 1e-12);
        assert!(fit_motion(
            &refs,
            &MotionOptions {
                window: 60,
                ..Default::default()
            }
        )
        .is_err());
    }

    #[test]
    fn lasso_solution_is_optimal() {
        // KKT conditions: for active rows, XᵀR_i / n = α B_i/‖B_i‖; for inactive rows ‖XᵀR_i‖/n ≤ α.
        let segs = random_walks(5);
        let refs: Vec<&[State]> = segs.iter().map(|s| s.as_slice()).collect();
        let w = build_windows(refs.iter().copied(), 2, 0, MotionFrame::Absolute);
        let (n, p, t) = (w.n, 56, 28);
        let xm = column_means(&w.x, n, p);
        let ym = column_means(&w.y, n, t);
        let (xc, yc) = (centred(&w.x, &xm, p), centred(&w.y, &ym, t));
        let alpha = 0.1;
        let (b, _, _, conv) = multitask_lasso(&xc, &yc, n, p, t, alpha, 1e-10, 20000);
        assert!(conv);
        let mut r = yc.clone();
        for s in 0..n {
            for o in 0..t {
                r[s * t + o] -= (0..p).map(|i| xc[s * p + i] * b[i * t + o]).sum::<f64>();
            }
        }
        let mut active = 0;
        for i in 0..p {
            let g: Vec<f64> = (0..t)
                .map(|o| (0..n).map(|s| xc[s * p + i] * r[s * t + o]).sum::<f64>() / n as f64)
                .collect();
            let gn = g.iter().map(|v| v * v).sum::<f64>().sqrt();
            let bn = (0..t).map(|o| b[i * t + o].powi(2)).sum::<f64>().sqrt();
            if bn > 0.0 {
                active += 1;
                for o in 0..t {
                    assert!((g[o] - alpha * b[i * t + o] / bn).abs() < 1e-4 * alpha);
                }
            } else {
                assert!(gn <= alpha * (1.0 + 1e-4));
            }
        }
        assert!(active > 0 && active < p, "{active}");
    }
}
