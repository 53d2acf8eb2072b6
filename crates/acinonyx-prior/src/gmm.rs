//! Gaussian mixture with full covariances: exact evaluation and EM training.
//!
//! Density: `p(x) = Σ_j w_j N(x; μ_j, Σ_j)`. Each component is stored with the upper-triangular factor
//! `U_j` of its precision (`Σ_j⁻¹ = U_jᵀ U_j`) and the constant `c_j = −ln w_j + ½ ln det(2π Σ_j)`, so that
//! `−ln(w_j N(x; μ_j, Σ_j)) = c_j + ½‖r_j‖²` with the whitened residual `r_j = U_j (x − μ_j)`.
//!
//! [`GaussianMixture::nll`] is the exact `−ln p(x)` via log-sum-exp. Unlike the reference code
//! (monocular-reference.md §5), which writes the densities out directly and adds 1e−12 inside the log,
//! it neither saturates at 27.63 far from every component nor loses its gradient there: the cost keeps
//! growing quadratically, pulling the pose back towards the nearest component.
//!
//! Training ([`fit_gmm`]) follows scikit-learn's `GaussianMixture(covariance_type="full")`: k-means
//! (k-means++ seeding, Lloyd iterations) hard labels → first M-step; then E/M iterations until the mean
//! log-likelihood per sample changes by less than `tol`; `reg_covar` added to every covariance diagonal;
//! several restarts from one seeded random stream, keeping the best final log-likelihood.

use crate::linalg::{cholesky_lower, log_sum_exp, precision_cholesky_upper, upper_apply, Mat};
use crate::POSE_DIM;
use rand::{Rng, SeedableRng};

/// The pose prior: a mixture over the 22 pose coordinates `x[6..28]`.
pub type PosePrior = GaussianMixture<POSE_DIM>;

/// Errors building or fitting a mixture.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GmmError {
    /// Parameters of the wrong shape or out of range.
    #[error("invalid mixture parameters: {0}")]
    Invalid(String),
    /// A covariance (after regularisation) is not positive definite.
    #[error("covariance of component {component} is not positive definite (increase reg_covar or reduce the number of components)")]
    NotPositiveDefinite {
        /// Component index.
        component: usize,
    },
    /// Not enough samples for the requested number of components.
    #[error("{n} samples are too few for {k} components")]
    TooFewSamples {
        /// Number of samples.
        n: usize,
        /// Number of components.
        k: usize,
    },
}

/// A Gaussian mixture in `D` dimensions with precomputed precision factors.
#[derive(Debug, Clone, PartialEq)]
pub struct GaussianMixture<const D: usize> {
    weights: Vec<f64>,
    means: Vec<[f64; D]>,
    covariances: Vec<Mat<D>>,
    prec_chol: Vec<Mat<D>>,
    precisions: Vec<Mat<D>>,
    constants: Vec<f64>,
}

impl<const D: usize> GaussianMixture<D> {
    /// Builds a mixture from weights (positive, summing to 1 within 1e−6), means and covariances
    /// (symmetric positive definite).
    pub fn from_parts(
        weights: Vec<f64>,
        means: Vec<[f64; D]>,
        covariances: Vec<[[f64; D]; D]>,
    ) -> Result<Self, GmmError> {
        let k = weights.len();
        if k == 0 || means.len() != k || covariances.len() != k {
            return Err(GmmError::Invalid(format!(
                "{} weights, {} means and {} covariances (need the same positive number)",
                k,
                means.len(),
                covariances.len()
            )));
        }
        if weights.iter().any(|w| !(*w > 0.0 && w.is_finite())) {
            return Err(GmmError::Invalid("weights must be positive".into()));
        }
        let sum: f64 = weights.iter().sum();
        if (sum - 1.0).abs() > 1e-6 {
            return Err(GmmError::Invalid(format!("weights sum to {sum}, not 1")));
        }
        if means.iter().flatten().any(|v| !v.is_finite()) {
            return Err(GmmError::Invalid("means must be finite".into()));
        }
        let mut prec_chol = Vec::with_capacity(k);
        let mut constants = Vec::with_capacity(k);
        for (j, c) in covariances.iter().enumerate() {
            for a in 0..D {
                for b in 0..a {
                    let (x, y) = (c[a][b], c[b][a]);
                    if (x - y).abs() > 1e-9 * (x.abs() + y.abs()).max(1e-300) {
                        return Err(GmmError::Invalid(format!(
                            "covariance of component {j} is not symmetric at ({a}, {b})"
                        )));
                    }
                }
            }
            let (u, log_det) = precision_cholesky_upper(c)
                .ok_or(GmmError::NotPositiveDefinite { component: j })?;
            prec_chol.push(u);
            constants.push(
                -weights[j].ln() + 0.5 * (D as f64 * (2.0 * std::f64::consts::PI).ln() + log_det),
            );
        }
        // Λ_j = U_jᵀ U_j.
        let precisions = prec_chol
            .iter()
            .map(|u| {
                let mut p = [[0.0; D]; D];
                for (a, pa) in p.iter_mut().enumerate() {
                    for (b, pab) in pa.iter_mut().enumerate() {
                        *pab = (0..=a.min(b)).map(|i| u[i][a] * u[i][b]).sum();
                    }
                }
                p
            })
            .collect();
        Ok(GaussianMixture {
            weights,
            means,
            covariances,
            prec_chol,
            precisions,
            constants,
        })
    }

    /// Number of components K.
    pub fn n_components(&self) -> usize {
        self.weights.len()
    }
    /// Mixture weights `w_j`.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// Component means `μ_j`.
    pub fn means(&self) -> &[[f64; D]] {
        &self.means
    }
    /// Component covariances `Σ_j` (including the training regularisation).
    pub fn covariances(&self) -> &[[[f64; D]; D]] {
        &self.covariances
    }
    /// Upper-triangular `U_j` with `Σ_j⁻¹ = U_jᵀ U_j` (row-major; entries below the diagonal are zero).
    pub fn precision_cholesky(&self, j: usize) -> &[[f64; D]; D] {
        &self.prec_chol[j]
    }
    /// `c_j = −ln w_j + ½ ln det(2π Σ_j)`, so that `−ln(w_j N(x)) = c_j + ½‖r_j‖²`.
    pub fn component_constant(&self, j: usize) -> f64 {
        self.constants[j]
    }
    /// Whitened residual `r_j = U_j (x − μ_j)`; its Jacobian with respect to `x` is `U_j`.
    pub fn whitened_residual(&self, j: usize, x: &[f64; D]) -> [f64; D] {
        upper_apply(&self.prec_chol[j], x, &self.means[j])
    }
    /// `−ln(w_j N(x; μ_j, Σ_j)) = c_j + ½‖r_j‖²`.
    pub fn component_nll(&self, j: usize, x: &[f64; D]) -> f64 {
        let r = self.whitened_residual(j, x);
        self.constants[j] + 0.5 * r.iter().map(|v| v * v).sum::<f64>()
    }
    /// The component with the smallest [`component_nll`](Self::component_nll) (the max-mixture
    /// surrogate) and that value; `nll(x) ≤` this value `≤ nll(x) + ln K`.
    pub fn best_component(&self, x: &[f64; D]) -> (usize, f64) {
        (0..self.n_components())
            .map(|j| (j, self.component_nll(j, x)))
            .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a })
    }

    /// Exact negative log-likelihood `−ln Σ_j w_j N(x; μ_j, Σ_j)` (stable log-sum-exp).
    pub fn nll(&self, x: &[f64; D]) -> f64 {
        let a: Vec<f64> = (0..self.n_components())
            .map(|j| -self.component_nll(j, x))
            .collect();
        -log_sum_exp(&a)
    }

    /// [`nll`](Self::nll) and its gradient `Σ_j γ_j U_jᵀ r_j` (γ_j: posterior responsibilities).
    pub fn nll_and_grad(&self, x: &[f64; D]) -> (f64, [f64; D]) {
        let (nll, g, _) = self.nll_grad_responsibilities(x);
        (nll, g)
    }

    /// [`nll_and_grad`](Self::nll_and_grad) and the lower Cholesky factor `L` of the
    /// responsibility-weighted precision `C = Σ_j γ_j Σ_j⁻¹ = L Lᵀ` — the Gauss–Newton curvature of the
    /// NLL (positive definite: a convex combination of precisions); `None` for `L` if rounding made `C`
    /// numerically indefinite.
    pub fn nll_grad_curvature(&self, x: &[f64; D]) -> (f64, [f64; D], Option<[[f64; D]; D]>) {
        let (nll, g, gamma) = self.nll_grad_responsibilities(x);
        let mut c = [[0.0; D]; D];
        for (&gj, p) in gamma.iter().zip(&self.precisions) {
            if gj == 0.0 {
                continue;
            }
            for (ca, pa) in c.iter_mut().zip(p) {
                for (cab, pab) in ca.iter_mut().zip(pa) {
                    *cab += gj * pab;
                }
            }
        }
        (nll, g, cholesky_lower(&c))
    }

    /// The NLL, its gradient and the responsibilities γ_j, from one pass over the components.
    fn nll_grad_responsibilities(&self, x: &[f64; D]) -> (f64, [f64; D], Vec<f64>) {
        let k = self.n_components();
        let res: Vec<[f64; D]> = (0..k).map(|j| self.whitened_residual(j, x)).collect();
        let a: Vec<f64> = (0..k)
            .map(|j| -(self.constants[j] + 0.5 * res[j].iter().map(|v| v * v).sum::<f64>()))
            .collect();
        let lse = log_sum_exp(&a);
        let gamma: Vec<f64> = a.iter().map(|aj| (aj - lse).exp()).collect();
        let mut g = [0.0; D];
        for j in 0..k {
            let u = &self.prec_chol[j];
            for (i, ri) in res[j].iter().enumerate() {
                let s = gamma[j] * ri;
                for (gc, uc) in g.iter_mut().zip(&u[i]).skip(i) {
                    *gc += s * uc;
                }
            }
        }
        (-lse, g, gamma)
    }

    /// Posterior responsibilities `γ_j(x)`, summing to 1.
    pub fn responsibilities(&self, x: &[f64; D]) -> Vec<f64> {
        let a: Vec<f64> = (0..self.n_components())
            .map(|j| -self.component_nll(j, x))
            .collect();
        let lse = log_sum_exp(&a);
        a.iter().map(|v| (v - lse).exp()).collect()
    }

    /// Mean log-likelihood per sample `(1/n) Σ_i ln p(x_i)` (scikit-learn's `score`).
    pub fn mean_log_likelihood(&self, data: &[[f64; D]]) -> f64 {
        -data.iter().map(|x| self.nll(x)).sum::<f64>() / data.len() as f64
    }

    /// `n` samples drawn from the mixture (for tests and synthetic data).
    pub fn sample<R: Rng>(&self, rng: &mut R, n: usize) -> Vec<[f64; D]> {
        let chol: Vec<Mat<D>> = self
            .covariances
            .iter()
            .map(|c| cholesky_lower(c).expect("checked positive definite in from_parts"))
            .collect();
        (0..n)
            .map(|_| {
                let u: f64 = rng.random();
                let mut acc = 0.0;
                let j = self
                    .weights
                    .iter()
                    .position(|w| {
                        acc += w;
                        u < acc
                    })
                    .unwrap_or(self.n_components() - 1);
                let z: [f64; D] = std::array::from_fn(|_| standard_normal(rng));
                std::array::from_fn(|a| {
                    self.means[j][a] + (0..=a).map(|b| chol[j][a][b] * z[b]).sum::<f64>()
                })
            })
            .collect()
    }
}

fn standard_normal<R: Rng>(rng: &mut R) -> f64 {
    // Box–Muller; 1 − u keeps the logarithm finite.
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// EM settings (defaults follow scikit-learn, with restarts and a fixed seed).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GmmOptions {
    /// Number of components K.
    pub n_components: usize,
    /// Added to every covariance diagonal (scikit-learn `reg_covar`, 1e−6).
    pub reg_covar: f64,
    /// Convergence: change of the mean log-likelihood per sample below this (1e−3).
    pub tol: f64,
    /// Maximum EM iterations per restart.
    pub max_iter: usize,
    /// Number of independent k-means++ initialisations; the best final log-likelihood is kept.
    pub restarts: usize,
    /// Seed of the random stream shared by all restarts.
    pub seed: u64,
}

impl Default for GmmOptions {
    fn default() -> Self {
        GmmOptions {
            n_components: 5,
            reg_covar: 1e-6,
            tol: 1e-3,
            max_iter: 1000,
            restarts: 4,
            seed: 42,
        }
    }
}

/// Result of [`fit_gmm`].
#[derive(Debug, Clone)]
pub struct GmmFit<const D: usize> {
    /// The best mixture over all restarts.
    pub mixture: GaussianMixture<D>,
    /// Its mean log-likelihood per training sample.
    pub mean_log_likelihood: f64,
    /// EM iterations of the best restart.
    pub n_iter: usize,
    /// Whether the best restart met the tolerance before `max_iter`.
    pub converged: bool,
    /// Mean log-likelihood before each M-step of the best restart (non-decreasing up to rounding and the
    /// tiny effect of `reg_covar`).
    pub history: Vec<f64>,
    /// Final mean log-likelihood of every restart, in order.
    pub restart_log_likelihoods: Vec<f64>,
}

/// Fits a K-component full-covariance mixture by EM (see the module documentation).
pub fn fit_gmm<const D: usize>(
    data: &[[f64; D]],
    opts: &GmmOptions,
) -> Result<GmmFit<D>, GmmError> {
    check_fit_input(data.len(), opts)?;
    let k = opts.n_components;
    let mut rng = rand::rngs::StdRng::seed_from_u64(opts.seed);
    let mut best: Option<GmmFit<D>> = None;
    let mut finals = Vec::with_capacity(opts.restarts);
    let mut resp = vec![0.0; data.len() * k];
    for _ in 0..opts.restarts {
        let labels = kmeans(data, k, &mut rng);
        let fit = em_from_labels(data, &labels, &mut resp, opts)?;
        finals.push(fit.mean_log_likelihood);
        if best
            .as_ref()
            .is_none_or(|b| fit.mean_log_likelihood > b.mean_log_likelihood)
        {
            best = Some(fit);
        }
    }
    let mut best = best.expect("restarts > 0");
    best.restart_log_likelihoods = finals;
    Ok(best)
}

/// EM started from a given mixture (scikit-learn's `warm_start`): the first E-step uses `init`'s
/// parameters, then E/M iterations run as in [`fit_gmm`] with `opts.tol`, `opts.max_iter` and
/// `opts.reg_covar`; `opts.n_components` must equal `init`'s, and `opts.restarts` and `opts.seed` are not
/// used. For refining a mixture on new data, or checking that a known fit is a fixed point of this EM.
pub fn fit_gmm_from<const D: usize>(
    data: &[[f64; D]],
    init: &GaussianMixture<D>,
    opts: &GmmOptions,
) -> Result<GmmFit<D>, GmmError> {
    check_fit_input(
        data.len(),
        &GmmOptions {
            restarts: 1,
            ..opts.clone()
        },
    )?;
    if init.n_components() != opts.n_components {
        return Err(GmmError::Invalid(format!(
            "the initial mixture has {} components but n_components = {}",
            init.n_components(),
            opts.n_components
        )));
    }
    let mut resp = vec![0.0; data.len() * opts.n_components];
    let mut fit = em(data, init.clone(), &mut resp, opts)?;
    fit.restart_log_likelihoods = vec![fit.mean_log_likelihood];
    Ok(fit)
}

fn check_fit_input(n: usize, opts: &GmmOptions) -> Result<(), GmmError> {
    let k = opts.n_components;
    if k == 0 || opts.restarts == 0 || opts.max_iter == 0 {
        return Err(GmmError::Invalid(
            "n_components, restarts and max_iter must be positive".into(),
        ));
    }
    if !(opts.reg_covar >= 0.0 && opts.tol > 0.0) {
        return Err(GmmError::Invalid(
            "reg_covar must be ≥ 0 and tol > 0".into(),
        ));
    }
    if n < k.max(2) {
        return Err(GmmError::TooFewSamples { n, k });
    }
    Ok(())
}

/// EM from hard labels: their M-step, then [`em`]; `resp` is n × k scratch.
fn em_from_labels<const D: usize>(
    data: &[[f64; D]],
    labels: &[usize],
    resp: &mut [f64],
    opts: &GmmOptions,
) -> Result<GmmFit<D>, GmmError> {
    let k = opts.n_components;
    resp.iter_mut().for_each(|r| *r = 0.0);
    for (i, &l) in labels.iter().enumerate() {
        resp[i * k + l] = 1.0;
    }
    let gmm = m_step(data, resp, k, opts.reg_covar)?;
    em(data, gmm, resp, opts)
}

/// E/M iterations from `gmm` until the mean log-likelihood changes by less than `opts.tol` or
/// `opts.max_iter` E-steps; `resp` is n × k scratch. `restart_log_likelihoods` is left empty.
fn em<const D: usize>(
    data: &[[f64; D]],
    mut gmm: GaussianMixture<D>,
    resp: &mut [f64],
    opts: &GmmOptions,
) -> Result<GmmFit<D>, GmmError> {
    let k = opts.n_components;
    let mut history = Vec::new();
    let mut converged = false;
    let mut prev = f64::NEG_INFINITY;
    for _ in 0..opts.max_iter {
        let ll = e_step(&gmm, data, resp);
        history.push(ll);
        gmm = m_step(data, resp, k, opts.reg_covar)?;
        if (ll - prev).abs() < opts.tol {
            converged = true;
            break;
        }
        prev = ll;
    }
    let ll = gmm.mean_log_likelihood(data);
    Ok(GmmFit {
        mixture: gmm,
        mean_log_likelihood: ll,
        n_iter: history.len(),
        converged,
        history,
        restart_log_likelihoods: Vec::new(),
    })
}

/// E-step: fills `resp` (n × k, row-major) and returns the mean log-likelihood.
fn e_step<const D: usize>(gmm: &GaussianMixture<D>, data: &[[f64; D]], resp: &mut [f64]) -> f64 {
    let k = gmm.n_components();
    let mut total = 0.0;
    for (x, row) in data.iter().zip(resp.chunks_exact_mut(k)) {
        for (j, r) in row.iter_mut().enumerate() {
            *r = -gmm.component_nll(j, x);
        }
        let lse = log_sum_exp(row);
        row.iter_mut().for_each(|r| *r = (*r - lse).exp());
        total += lse;
    }
    total / data.len() as f64
}

/// M-step from responsibilities (n × k); `10 ε` is added to each component mass as in scikit-learn.
fn m_step<const D: usize>(
    data: &[[f64; D]],
    resp: &[f64],
    k: usize,
    reg: f64,
) -> Result<GaussianMixture<D>, GmmError> {
    let n = data.len();
    let mut nk = vec![10.0 * f64::EPSILON; k];
    let mut means = vec![[0.0; D]; k];
    for (x, row) in data.iter().zip(resp.chunks_exact(k)) {
        for j in 0..k {
            nk[j] += row[j];
            for a in 0..D {
                means[j][a] += row[j] * x[a];
            }
        }
    }
    for j in 0..k {
        means[j].iter_mut().for_each(|m| *m /= nk[j]);
    }
    let mut covs = vec![[[0.0; D]; D]; k];
    for (x, row) in data.iter().zip(resp.chunks_exact(k)) {
        for j in 0..k {
            let r = row[j];
            if r == 0.0 {
                continue;
            }
            let d: [f64; D] = std::array::from_fn(|a| x[a] - means[j][a]);
            let c = &mut covs[j];
            for a in 0..D {
                let ra = r * d[a];
                for b in a..D {
                    c[a][b] += ra * d[b];
                }
            }
        }
    }
    for j in 0..k {
        let c = &mut covs[j];
        for a in 0..D {
            for b in a..D {
                c[a][b] /= nk[j];
                c[b][a] = c[a][b];
            }
            c[a][a] += reg;
        }
    }
    let weights: Vec<f64> = nk.iter().map(|v| v / n as f64).collect();
    let sum: f64 = weights.iter().sum();
    let weights = weights.iter().map(|w| w / sum).collect();
    GaussianMixture::from_parts(weights, means, covs)
}

fn sq_dist<const D: usize>(a: &[f64; D], b: &[f64; D]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// k-means labels: greedy k-means++ seeding (2 + ln k candidates per centre), then Lloyd iterations
/// until the labels stop changing (at most 300). An emptied cluster takes the point farthest from its centre.
fn kmeans<const D: usize, R: Rng>(data: &[[f64; D]], k: usize, rng: &mut R) -> Vec<usize> {
    let n = data.len();
    let mut centers = vec![data[rng.random_range(0..n)]];
    let mut closest: Vec<f64> = data.iter().map(|x| sq_dist(x, &centers[0])).collect();
    let trials = 2 + (k as f64).ln() as usize;
    while centers.len() < k {
        let pot: f64 = closest.iter().sum();
        let mut best: Option<(f64, usize, Vec<f64>)> = None;
        for _ in 0..trials {
            let target = rng.random::<f64>() * pot;
            let mut acc = 0.0;
            let cand = closest
                .iter()
                .position(|d| {
                    acc += d;
                    acc > target
                })
                .unwrap_or(n - 1);
            let dists: Vec<f64> = data
                .iter()
                .zip(&closest)
                .map(|(x, &c)| c.min(sq_dist(x, &data[cand])))
                .collect();
            let p: f64 = dists.iter().sum();
            if best.as_ref().is_none_or(|b| p < b.0) {
                best = Some((p, cand, dists));
            }
        }
        let (_, cand, dists) = best.expect("trials > 0");
        centers.push(data[cand]);
        closest = dists;
    }
    let mut labels = vec![usize::MAX; n];
    for _ in 0..300 {
        let mut changed = false;
        for (x, l) in data.iter().zip(labels.iter_mut()) {
            let (j, _) = centers
                .iter()
                .enumerate()
                .map(|(j, c)| (j, sq_dist(x, c)))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            if *l != j {
                *l = j;
                changed = true;
            }
        }
        if !changed {
            break;
        }
        let mut sums = vec![[0.0; D]; k];
        let mut counts = vec![0usize; k];
        for (x, &l) in data.iter().zip(&labels) {
            counts[l] += 1;
            for a in 0..D {
                sums[l][a] += x[a];
            }
        }
        for j in 0..k {
            if counts[j] == 0 {
                let far = (0..n)
                    .max_by(|&a, &b| {
                        let da = sq_dist(&data[a], &centers[labels[a]]);
                        let db = sq_dist(&data[b], &centers[labels[b]]);
                        da.total_cmp(&db)
                    })
                    .expect("n > 0");
                counts[labels[far]] -= 1;
                for a in 0..D {
                    sums[labels[far]][a] -= data[far][a];
                }
                labels[far] = j;
                counts[j] = 1;
                sums[j] = data[far];
            }
        }
        for j in 0..k {
            centers[j] = std::array::from_fn(|a| sums[j][a] / counts[j] as f64);
        }
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toy() -> GaussianMixture<3> {
        GaussianMixture::from_parts(
            vec![0.2, 0.5, 0.3],
            vec![[0.0, 0.0, 0.0], [1.0, -1.0, 0.5], [-1.0, 2.0, 0.0]],
            vec![
                [[0.5, 0.1, 0.0], [0.1, 0.4, 0.05], [0.0, 0.05, 0.3]],
                [[0.2, -0.05, 0.0], [-0.05, 0.3, 0.0], [0.0, 0.0, 0.6]],
                [[1.0, 0.3, 0.2], [0.3, 0.8, 0.1], [0.2, 0.1, 0.5]],
            ],
        )
        .unwrap()
    }

    /// Direct density: w (2π)^{-D/2} det Σ^{-1/2} exp(−½ dᵀ Σ⁻¹ d), with Σ⁻¹ from cofactors.
    fn naive_density(g: &GaussianMixture<3>, x: &[f64; 3]) -> f64 {
        let mut p = 0.0;
        for j in 0..3 {
            let s = g.covariances()[j];
            let det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1])
                - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0])
                + s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
            let mut inv = [[0.0; 3]; 3];
            for a in 0..3 {
                for b in 0..3 {
                    let (r0, r1) = ((b + 1) % 3, (b + 2) % 3);
                    let (c0, c1) = ((a + 1) % 3, (a + 2) % 3);
                    inv[a][b] = (s[r0][c0] * s[r1][c1] - s[r0][c1] * s[r1][c0]) / det;
                }
            }
            let d: Vec<f64> = (0..3).map(|a| x[a] - g.means()[j][a]).collect();
            let q: f64 = (0..3)
                .flat_map(|a| (0..3).map(move |b| (a, b)))
                .map(|(a, b)| d[a] * inv[a][b] * d[b])
                .sum();
            p += g.weights()[j] * (2.0 * std::f64::consts::PI).powf(-1.5) / det.sqrt()
                * (-0.5 * q).exp();
        }
        p
    }

    #[test]
    fn nll_matches_direct_density() {
        let g = toy();
        for x in [
            [0.1, 0.2, -0.3],
            [1.0, -0.5, 0.4],
            [-2.0, 1.0, 1.0],
            [0.0; 3],
        ] {
            let direct = -naive_density(&g, &x).ln();
            assert!(
                (g.nll(&x) - direct).abs() < 1e-12,
                "{} vs {direct}",
                g.nll(&x)
            );
            let (best_j, best) = g.best_component(&x);
            assert!(best >= g.nll(&x) && best <= g.nll(&x) + 3f64.ln());
            assert!((best - g.component_nll(best_j, &x)).abs() < 1e-15);
        }
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let g = toy();
        for x in [[0.1, 0.2, -0.3], [0.5, 0.5, 0.25], [30.0, -20.0, 10.0]] {
            let (f, grad) = g.nll_and_grad(&x);
            assert!((f - g.nll(&x)).abs() < 1e-12);
            for a in 0..3 {
                let h = 1e-6 * (1.0 + x[a].abs());
                let mut xp = x;
                let mut xm = x;
                xp[a] += h;
                xm[a] -= h;
                let fd = (g.nll(&xp) - g.nll(&xm)) / (2.0 * h);
                assert!(
                    (fd - grad[a]).abs() < 1e-6 * (1.0 + fd.abs()),
                    "x {x:?} dim {a}: fd {fd} grad {}",
                    grad[a]
                );
            }
        }
        // far away every density underflows, but the NLL stays finite and keeps a gradient
        let (f, grad) = g.nll_and_grad(&[1e3, 0.0, 0.0]);
        assert!(f.is_finite() && f > 1e5 && grad[0] > 0.0);
    }

    #[test]
    fn surrogate_residuals_reproduce_component_nll() {
        let g = toy();
        let x = [0.3, -0.7, 0.2];
        for j in 0..3 {
            let r = g.whitened_residual(j, &x);
            let u = g.precision_cholesky(j);
            assert_eq!(u[2][0], 0.0);
            let lhs = g.component_constant(j) + 0.5 * r.iter().map(|v| v * v).sum::<f64>();
            assert!((lhs - g.component_nll(j, &x)).abs() < 1e-14);
        }
        let resp = g.responsibilities(&x);
        assert!((resp.iter().sum::<f64>() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn rejects_bad_parameters() {
        let c = [[1.0, 0.0], [0.0, 1.0]];
        assert!(GaussianMixture::<2>::from_parts(vec![0.5], vec![[0.0; 2]], vec![c]).is_err());
        assert!(GaussianMixture::<2>::from_parts(vec![], vec![], vec![]).is_err());
        let bad = [[1.0, 2.0], [2.0, 1.0]];
        assert_eq!(
            GaussianMixture::<2>::from_parts(vec![1.0], vec![[0.0; 2]], vec![bad]),
            Err(GmmError::NotPositiveDefinite { component: 0 })
        );
    }

    #[test]
    fn em_increases_likelihood_monotonically() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        let data = toy().sample(&mut rng, 600);
        for reg_covar in [0.0, 1e-6] {
            let opts = GmmOptions {
                n_components: 4, // one more than the truth: slow, long EM path
                reg_covar,
                tol: 1e-10,
                max_iter: 300,
                restarts: 1,
                seed: 1,
            };
            let fit = fit_gmm(&data, &opts).unwrap();
            assert!(fit.history.len() > 10, "{}", fit.history.len());
            for w in fit.history.windows(2) {
                assert!(w[1] >= w[0] - 1e-12, "EM decreased: {} -> {}", w[0], w[1]);
            }
            assert!(fit.mean_log_likelihood >= *fit.history.last().unwrap() - 1e-12);
        }
    }

    #[test]
    fn em_recovers_a_known_mixture() {
        let truth = GaussianMixture::<3>::from_parts(
            vec![0.25, 0.45, 0.3],
            vec![[0.0, 0.0, 0.0], [4.0, -3.0, 1.0], [-4.0, 3.0, 2.0]],
            toy().covariances().to_vec(),
        )
        .unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let data = truth.sample(&mut rng, 6000);
        let fit = fit_gmm(
            &data,
            &GmmOptions {
                n_components: 3,
                ..Default::default()
            },
        )
        .unwrap();
        assert!(fit.converged);
        assert_eq!(fit.restart_log_likelihoods.len(), 4);
        for j in 0..3 {
            // match by nearest mean
            let (m, _) = (0..3)
                .map(|m| (m, sq_dist(&fit.mixture.means()[m], &truth.means()[j])))
                .fold((0, f64::INFINITY), |a, b| if b.1 < a.1 { b } else { a });
            assert!(sq_dist(&fit.mixture.means()[m], &truth.means()[j]).sqrt() < 0.05);
            assert!((fit.mixture.weights()[m] - truth.weights()[j]).abs() < 0.02);
            for a in 0..3 {
                for b in 0..3 {
                    let d = fit.mixture.covariances()[m][a][b] - truth.covariances()[j][a][b];
                    assert!(d.abs() < 0.06, "cov {j} ({a},{b}) off by {d}");
                }
            }
        }
        // the fit is at least as likely as the truth on its own training data
        assert!(fit.mean_log_likelihood >= truth.mean_log_likelihood(&data));
    }

    #[test]
    fn one_component_m_step_is_the_sample_mean_and_covariance_plus_reg_covar() {
        // With K = 1 every responsibility is 1, so one EM iteration from any start gives the sample mean
        // and the sample covariance (divided by n, as scikit-learn) plus reg_covar on the diagonal only.
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let data = toy().sample(&mut rng, 500);
        let n = data.len() as f64;
        let mean: [f64; 3] = std::array::from_fn(|a| data.iter().map(|x| x[a]).sum::<f64>() / n);
        let start = GaussianMixture::from_parts(
            vec![1.0],
            vec![[5.0, -5.0, 5.0]],
            vec![[[2.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 2.0]]],
        )
        .unwrap();
        for reg_covar in [0.0, 1e-6, 0.25] {
            let opts = GmmOptions {
                n_components: 1,
                reg_covar,
                max_iter: 1,
                ..Default::default()
            };
            let fit = fit_gmm_from(&data, &start, &opts).unwrap();
            let g = &fit.mixture;
            assert_eq!(g.weights(), [1.0]);
            for a in 0..3 {
                assert!((g.means()[0][a] - mean[a]).abs() < 1e-13);
                for b in 0..3 {
                    let s = data
                        .iter()
                        .map(|x| (x[a] - mean[a]) * (x[b] - mean[b]))
                        .sum::<f64>()
                        / n;
                    let want = s + if a == b { reg_covar } else { 0.0 };
                    let got = g.covariances()[0][a][b];
                    assert!(
                        (got - want).abs() < 1e-13,
                        "reg {reg_covar} ({a},{b}): {got} vs {want}"
                    );
                }
            }
        }
    }

    #[test]
    fn reg_covar_adds_exactly_to_the_covariance_diagonals() {
        // One EM iteration from the same mixture has the same responsibilities whatever reg_covar is:
        // the results differ by exactly reg_covar on every covariance diagonal and nowhere else.
        let mut rng = rand::rngs::StdRng::seed_from_u64(12);
        let data = toy().sample(&mut rng, 400);
        let step = |reg_covar| {
            let opts = GmmOptions {
                n_components: 3,
                reg_covar,
                max_iter: 1,
                ..Default::default()
            };
            fit_gmm_from(&data, &toy(), &opts).unwrap().mixture
        };
        let (a, b) = (step(0.0), step(1e-3));
        assert_eq!((a.weights(), a.means()), (b.weights(), b.means()));
        for j in 0..3 {
            for u in 0..3 {
                for v in 0..3 {
                    let d = b.covariances()[j][u][v] - a.covariances()[j][u][v];
                    let want = if u == v { 1e-3 } else { 0.0 };
                    assert!((d - want).abs() < 1e-15, "component {j} ({u},{v}): {d}");
                }
            }
        }
    }

    #[test]
    fn warm_start_checks_its_input() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(13);
        let data = toy().sample(&mut rng, 50);
        let opts = GmmOptions::default(); // 5 components, toy() has 3
        assert!(matches!(
            fit_gmm_from(&data, &toy(), &opts),
            Err(GmmError::Invalid(m)) if m.contains("3 components")
        ));
        let fit = fit_gmm_from(
            &data,
            &toy(),
            &GmmOptions {
                n_components: 3,
                ..opts
            },
        )
        .unwrap();
        assert_eq!(fit.restart_log_likelihoods, [fit.mean_log_likelihood]);
        assert!((fit.history[0] - toy().mean_log_likelihood(&data)).abs() < 1e-12);
    }

    #[test]
    fn fit_is_deterministic_and_checks_input() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let data = toy().sample(&mut rng, 200);
        let opts = GmmOptions {
            n_components: 3,
            ..Default::default()
        };
        let a = fit_gmm(&data, &opts).unwrap();
        let b = fit_gmm(&data, &opts).unwrap();
        assert_eq!(a.mixture, b.mixture);
        assert!(matches!(
            fit_gmm(&data[..2], &opts),
            Err(GmmError::TooFewSamples { .. })
        ));
    }
}
