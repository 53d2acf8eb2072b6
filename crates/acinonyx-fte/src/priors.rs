//! Data-driven prior terms of monocular FTE (monocular-reference.md §5–§7) as residual blocks.
//!
//! * [`ExactPosePriorBlock`] (the default) — one per frame: the exact Gaussian-mixture negative
//!   log-likelihood of the 22 pose coordinates `x[6..28]` in a least-squares form whose objective and
//!   gradient equal the NLL's and whose curvature is the responsibility-weighted precision.
//! * [`PosePriorBlock`] — the alternative: the solver sees the **max-mixture** least-squares surrogate
//!   `min_j (c_j + ½‖U_j(x − μ_j)‖²)`, the component re-chosen at every evaluation, and reports the exact
//!   NLL `−ln Σ_j w_j N(x; μ_j, Σ_j)` (log-sum-exp) as the term's cost. The surrogate is an upper bound
//!   of the NLL, tight to within `ln K`, and equal to it wherever one component dominates.
//! * [`MotionPriorBlock`] — one per frame `k ≥ W`: the linear-regression prediction error
//!   `s = x_k − (W·[x_{k−W}; …; x_{k−1}] + b)`, residual `s_p/σ_p`, so that its squares sum to the
//!   paper's `Σ_p s_p²/σ_p²`. Every frame of the window is a decision variable (Jacobians with respect to
//!   all `W + 1` frames), as in the paper.
//!
//! Relative weights follow the paper (§7: measurement, constant-acceleration model, pose and motion all
//! at weight 1, the common factor 1e−3 dropped since only ratios matter): our solver minimises
//! `Σ r²` without the ½, so the pose residuals are `U_j(x − μ_j)/√2` and the motion residuals `s/σ`.
//! [`PriorTerms`] scales either term (`weight = 1` is the paper's).

use crate::{FteError, FteProblem};
use acinonyx_model::Skeleton;
use acinonyx_prior::motion::{relative_to, relative_to_jacobian, MotionFrame, BASE_X, BASE_Y};
use acinonyx_prior::{MotionPrior, PosePrior, Prior, COORD_NAMES, N_COORDS, POSE_DIM, POSE_OFFSET};
use acinonyx_solver::CostFunction;
use std::sync::Arc;

/// Max-mixture surrogate of the GMM pose prior for one frame (parameter block: that frame's 28
/// reduced coordinates).
///
/// Residuals (23): `r[0..22] = √(w/2)·U_j*(x[6..28] − μ_j*)` and `r[22] = √(w·(c_j* + K))` with zero
/// Jacobian, where `j*` minimises `c_j + ½‖U_j(x − μ_j)‖²` at the current point (the most likely
/// component, re-chosen every evaluation), `c_j = −ln w_j + ½ ln det(2πΣ_j)` and
/// `K = −min_j c_j`, so that every `c_j + K ≥ 0`. Hence
/// `Σ r² = w·(min_j [c_j + ½‖U_j(x − μ_j)‖²] + K)`: the max-mixture NLL plus the constant `w·K`, which
/// keeps the component constants in the objective (switching to a broader component costs its
/// `c_j`) without being a negative square. [`CostFunction::reported_cost`] is the exact `w·NLL(x)`
/// (without `K`).
pub struct PosePriorBlock {
    pose: Arc<PosePrior>,
    weight: f64,
    offset: f64,
}

impl PosePriorBlock {
    /// A block with weight `weight` (1 = the paper's).
    pub fn new(pose: Arc<PosePrior>, weight: f64) -> Self {
        let offset = -(0..pose.n_components())
            .map(|j| pose.component_constant(j))
            .fold(f64::INFINITY, f64::min);
        PosePriorBlock {
            pose,
            weight,
            offset,
        }
    }
    /// The constant `K = −min_j c_j` added to the surrogate (before the weight).
    pub fn offset(&self) -> f64 {
        self.offset
    }
    fn pose_of(params: &[&[f64]]) -> [f64; POSE_DIM] {
        let mut x = [0.0; POSE_DIM];
        x.copy_from_slice(&params[0][POSE_OFFSET..N_COORDS]);
        x
    }
}

impl CostFunction for PosePriorBlock {
    fn num_residuals(&self) -> usize {
        POSE_DIM + 1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let x = Self::pose_of(params);
        let (j, _) = self.pose.best_component(&x);
        let s = (0.5 * self.weight).sqrt();
        let w = self.pose.whitened_residual(j, &x);
        for (ri, wi) in r.iter_mut().zip(&w) {
            *ri = s * wi;
        }
        r[POSE_DIM] =
            (self.weight * (self.pose.component_constant(j) + self.offset).max(0.0)).sqrt();
        if let Some(jac) = jac {
            let jb = &mut jac[0];
            jb.fill(0.0);
            let u = self.pose.precision_cholesky(j);
            for a in 0..POSE_DIM {
                for b in a..POSE_DIM {
                    jb[a * N_COORDS + POSE_OFFSET + b] = s * u[a][b];
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
    fn reported_cost(&self, params: &[&[f64]]) -> Option<f64> {
        Some(self.weight * self.pose.nll(&Self::pose_of(params)))
    }
}

/// The GMM pose prior as its **exact** negative log-likelihood, in a least-squares form whose objective,
/// gradient and Gauss–Newton curvature are those of the mixture (parameter block: one frame's 28
/// coordinates).
///
/// With the responsibilities `γ_j(x)` at the current point, the Gauss–Newton curvature of `w·NLL` is
/// `M = (w/2)·C`, `C = Σ_j γ_j Σ_j⁻¹ = L Lᵀ` (positive definite), and its gradient `w ∇NLL`. The block
/// has 23 residuals: `r_a = √(w/2)·L⁻¹ ∇NLL` (22) with Jacobian `√(w/2)·Lᵀ` on `x[6..28]`, and one
/// zero-Jacobian residual `r_c = √(w (NLL + K) − ‖r_a‖²)`, `K = −min_j c_j + ln K_comp`. Hence
/// `Σ r² = w·(NLL(x) + K)` exactly, `2 Jᵀr = w ∇NLL` exactly and `2 JᵀJ = w C`. `r_c² ≥ 0`:
/// `‖r_a‖² = (w/2) ∇NLLᵀ C⁻¹ ∇NLL ≤ (w/2) Σ_j γ_j ‖U_j(x − μ_j)‖²` (a projection of the stacked whitened
/// residuals) and `NLL + K − ½ Σ_j γ_j ‖U_j(x − μ_j)‖² = K + Σ_j γ_j c_j − H(γ) ≥ 0`. It is the same
/// model as the 22·K responsibility-weighted whitened residuals `√(w γ_j/2)·U_j(x − μ_j)` (same value,
/// gradient and curvature) with a fifth of the rows to assemble. The per-residual Jacobians are not
/// those of each residual taken alone (a residual-wise finite-difference check does not apply; the
/// tests check the objective, its gradient and the curvature). Use it without a loss function.
pub struct ExactPosePriorBlock {
    pose: Arc<PosePrior>,
    weight: f64,
    offset: f64,
}

impl ExactPosePriorBlock {
    /// A block with weight `weight` (1 = the paper's).
    pub fn new(pose: Arc<PosePrior>, weight: f64) -> Self {
        let k = pose.n_components();
        let offset = -(0..k)
            .map(|j| pose.component_constant(j))
            .fold(f64::INFINITY, f64::min)
            + (k as f64).ln();
        ExactPosePriorBlock {
            pose,
            weight,
            offset,
        }
    }
    /// The constant `K` added to the NLL (before the weight).
    pub fn offset(&self) -> f64 {
        self.offset
    }
}

impl CostFunction for ExactPosePriorBlock {
    fn num_residuals(&self) -> usize {
        POSE_DIM + 1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let x = PosePriorBlock::pose_of(params);
        let (nll, grad, chol) = self.pose.nll_grad_curvature(&x);
        let s = (0.5 * self.weight).sqrt();
        let total = self.weight * (nll + self.offset);
        // r_a = s·L⁻¹ ∇NLL by forward substitution; no factor (an indefinite rounding): r_a = 0.
        let mut ra = [0.0; POSE_DIM];
        if let Some(l) = &chol {
            for i in 0..POSE_DIM {
                let acc: f64 = (0..i).map(|k| l[i][k] * ra[k]).sum();
                ra[i] = (s * grad[i] - acc) / l[i][i];
            }
        }
        r[..POSE_DIM].copy_from_slice(&ra);
        let sq: f64 = ra.iter().map(|v| v * v).sum();
        r[POSE_DIM] = (total - sq).max(0.0).sqrt();
        if let Some(jac) = jac {
            let jb = &mut jac[0];
            jb.fill(0.0);
            if let Some(l) = &chol {
                for a in 0..POSE_DIM {
                    for b in a..POSE_DIM {
                        jb[a * N_COORDS + POSE_OFFSET + b] = s * l[b][a];
                    }
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
    fn reported_cost(&self, params: &[&[f64]]) -> Option<f64> {
        Some(self.weight * self.pose.nll(&PosePriorBlock::pose_of(params)))
    }
}

fn state_of(p: &[f64]) -> acinonyx_prior::State {
    std::array::from_fn(|i| p[i])
}

/// Linear-regression motion prior for frame `k` (parameter blocks: frames `k−W, …, k−1, k`, 28
/// coordinates each). Residual `√w·s_p/σ_p`, `s = x'_k − (Σ_lag W_lag x'_{k−W+lag} + b)`, where `x'` is
/// the state in the model's frame ([`MotionFrame`]): the state itself (absolute; the block is then
/// linear), or relative to frame `k−1`'s position and heading.
///
/// A block may hold a subset of the 28 residual rows ([`MotionPriorBlock::split`]): in the heading frame
/// most rows are affine in the states, and a block of affine rows tells the solver so, which assembles
/// its JᵀJ once per solve instead of at every iteration.
#[derive(Clone)]
pub struct MotionPriorBlock {
    motion: Arc<MotionPrior>,
    weight: f64,
    /// The residual rows this block holds (coordinates of the predicted state), ascending, each with
    /// its regression's non-zero coefficients (a Lasso fit leaves most of them zero).
    rows: Arc<[SparseRow]>,
    /// Whether those rows are affine in the parameters.
    linear: bool,
}

/// One output of the motion regression: coordinate `p` of the predicted state and the non-zero entries
/// of its row of `W` as `(column, coefficient)`, in column order (so that the sum runs in the dense
/// product's order: skipping the zero terms leaves every value as it was).
#[derive(Debug)]
struct SparseRow {
    p: usize,
    terms: Vec<(usize, f64)>,
}

impl SparseRow {
    fn new(motion: &MotionPrior, p: usize) -> Self {
        let n_in = N_COORDS * motion.window();
        let terms = motion.coef()[p * n_in..(p + 1) * n_in]
            .iter()
            .enumerate()
            .filter(|(_, w)| **w != 0.0)
            .map(|(j, &w)| (j, w))
            .collect();
        SparseRow { p, terms }
    }
}

impl MotionPriorBlock {
    /// A block of all 28 rows with weight `weight` (1 = the paper's).
    pub fn new(motion: Arc<MotionPrior>, weight: f64) -> Self {
        let linear = motion.frame() == MotionFrame::Absolute;
        Self::of_rows(motion, weight, (0..N_COORDS).collect(), linear)
    }

    fn of_rows(motion: Arc<MotionPrior>, weight: f64, rows: Vec<usize>, linear: bool) -> Self {
        let rows = rows.iter().map(|&p| SparseRow::new(&motion, p)).collect();
        MotionPriorBlock {
            motion,
            weight,
            rows,
            linear,
        }
    }

    /// Whether residual row `p` is affine in the states. Every row is in the absolute frame. In the
    /// heading frame the offsets in x and y are turned by the reference frame's heading: the rows of
    /// the target's x and y are not affine, nor is any row whose regression reads a past frame's x or y
    /// offset. The others (height and heading as differences, roll, pitch and joint angles as they are)
    /// are.
    pub fn row_is_affine(motion: &MotionPrior, p: usize) -> bool {
        motion.frame() == MotionFrame::Absolute
            || (p != BASE_X
                && p != BASE_Y
                && (0..motion.window()).all(|lag| {
                    motion.coef_at(p, lag, BASE_X) == 0.0 && motion.coef_at(p, lag, BASE_Y) == 0.0
                }))
    }

    /// The same term as [`MotionPriorBlock::new`]'s, as one block of the affine rows and one of the
    /// others (either omitted when empty).
    pub fn split(motion: Arc<MotionPrior>, weight: f64) -> Vec<Self> {
        let (affine, other): (Vec<usize>, Vec<usize>) =
            (0..N_COORDS).partition(|&p| Self::row_is_affine(&motion, p));
        [(affine, true), (other, false)]
            .into_iter()
            .filter(|(rows, _)| !rows.is_empty())
            .map(|(rows, linear)| Self::of_rows(motion.clone(), weight, rows, linear))
            .collect()
    }
}

impl CostFunction for MotionPriorBlock {
    fn num_residuals(&self) -> usize {
        self.rows.len()
    }
    fn is_linear(&self) -> bool {
        self.linear
    }
    /// The block's rows only: row `k` of the residual and of every Jacobian is predicted coordinate
    /// `rows[k].p`, computed as it would be among all 28.
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let m = &self.motion;
        let win = m.window();
        let n_in = N_COORDS * win;
        let coef = m.coef();
        let sw = self.weight.sqrt();
        let heading = m.frame() == MotionFrame::Heading;
        // The states in the model's frame (oldest first, the target last).
        let reference = state_of(params[win - 1]);
        let states: Vec<acinonyx_prior::State> = params
            .iter()
            .map(|p| {
                let x = state_of(p);
                if heading {
                    relative_to(&x, &reference)
                } else {
                    x
                }
            })
            .collect();
        let inputs = states[..win].as_flattened();
        let f = |p: usize| sw / m.sigma()[p];
        for (k, row) in self.rows.iter().enumerate() {
            let p = row.p;
            let pred =
                m.intercept()[p] + row.terms.iter().map(|&(j, w)| inputs[j] * w).sum::<f64>();
            r[k] = sw * (states[win][p] - pred) / m.sigma()[p];
        }
        if let Some(jac) = jac {
            // ∂r_p/∂x'_lag[i] = f_p·(δ_{lag,win} δ_{pi} − W_p[lag][i]); then through the frame's map.
            let dr_dstate = |p: usize, lag: usize, i: usize| -> f64 {
                if lag == win {
                    if p == i {
                        f(p)
                    } else {
                        0.0
                    }
                } else {
                    -f(p) * coef[p * n_in + lag * N_COORDS + i]
                }
            };
            for (lag, jb) in jac.iter_mut().enumerate() {
                for (k, row) in self.rows.iter().enumerate() {
                    for i in 0..N_COORDS {
                        jb[k * N_COORDS + i] = dr_dstate(row.p, lag, i);
                    }
                }
            }
            if heading {
                // x'_lag depends on x_lag through a rotation of (x, y), and on the reference x_{k−1}:
                // every block's own part first (the identity on (x, y) replaced by the rotation), then
                // every lag's part through the reference, added to block k−1.
                let parts: Vec<_> = (0..=win)
                    .map(|lag| relative_to_jacobian(&state_of(params[lag]), &reference))
                    .collect();
                for (lag, (ds, _)) in parts.iter().enumerate() {
                    for (k, row) in self.rows.iter().enumerate() {
                        let jrow = &mut jac[lag][k * N_COORDS..(k + 1) * N_COORDS];
                        jrow[BASE_X] = 0.0;
                        jrow[BASE_Y] = 0.0;
                        for &(o, c, v) in ds {
                            jrow[c] += dr_dstate(row.p, lag, o) * v;
                        }
                    }
                }
                for (lag, (_, dref)) in parts.iter().enumerate() {
                    for (k, row) in self.rows.iter().enumerate() {
                        let jrow = &mut jac[win - 1][k * N_COORDS..(k + 1) * N_COORDS];
                        for &(o, c, v) in dref {
                            jrow[c] += dr_dstate(row.p, lag, o) * v;
                        }
                    }
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

/// Which prior terms to add, and their weights (1 = the paper's relative weight, §7).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PriorTerms {
    /// Add the GMM pose prior (one block per frame).
    pub pose: bool,
    /// Add the linear motion prior (one block per frame from the window-th on).
    pub motion: bool,
    /// Weight of the pose term.
    pub pose_weight: f64,
    /// Weight of the motion term.
    pub motion_weight: f64,
    /// Pose term form: false = max-mixture surrogate ([`PosePriorBlock`]), true = exact NLL
    /// ([`ExactPosePriorBlock`]).
    pub exact_pose: bool,
}

impl Default for PriorTerms {
    /// Both terms at the paper's weight 1, the pose term as the exact NLL.
    fn default() -> Self {
        PriorTerms {
            pose: true,
            motion: true,
            pose_weight: 1.0,
            motion_weight: 1.0,
            exact_pose: true,
        }
    }
}

/// The coordinates [`seed_pose`] sets: neck, tail and legs (`x[9..28]`), which the monocular
/// initialisation leaves at the zero pose. The trunk (`x[0..9]`: base pose and the front torso relative
/// to it) stays as the initialisation placed it from the image.
pub const SEEDED_COORDS: std::ops::Range<usize> = 9..N_COORDS;

/// Starts every frame's neck, tail and legs ([`SEEDED_COORDS`]) at the mean of the pose prior's most
/// probable component (largest mixture weight) instead of the zero pose — for a monocular
/// reconstruction with the pose prior, whose initialisation cannot see the limbs. Started in the
/// prior's mode the solve settles sooner (BENCHMARKS.md: on the test set's dev trials the metrics
/// barely move between 18 and 25 iterations, while from the zero pose they still change by 15 mm MPE).
/// The skeleton must have the prior's 28 coordinates, as for [`add_priors`].
pub fn seed_pose(q: &mut [Vec<f64>], skeleton: &Skeleton, prior: &Prior) -> Result<(), FteError> {
    check_coordinates(skeleton)?;
    let w = prior.pose.weights();
    let best = (0..w.len())
        .max_by(|&a, &b| w[a].total_cmp(&w[b]))
        .expect("a mixture has components");
    let mean = &prior.pose.means()[best];
    if let Some(qf) = q.iter().find(|qf| qf.len() != N_COORDS) {
        return Err(FteError::Input(format!(
            "seed_pose: a frame has {} coordinates, the prior {N_COORDS}",
            qf.len()
        )));
    }
    for qf in q.iter_mut() {
        for c in SEEDED_COORDS {
            qf[c] = mean[c - POSE_OFFSET];
        }
    }
    Ok(())
}

/// Error unless the skeleton has exactly the prior's 28 reduced coordinates, in order.
fn check_coordinates(skeleton: &Skeleton) -> Result<(), FteError> {
    let coord_names = skeleton.coord_names();
    if coord_names != COORD_NAMES.as_slice() {
        let first_diff = (0..coord_names.len().max(N_COORDS))
            .find(|&i| coord_names.get(i) != COORD_NAMES.get(i))
            .unwrap_or(0);
        return Err(FteError::Input(format!(
            "the priors need the 28 reduced coordinates of the cheetah-24 skeleton in order; skeleton '{}' has {} \
             coordinates and differs at index {first_diff} ({} vs the prior's {})",
            skeleton.name(),
            coord_names.len(),
            coord_names.get(first_diff).map_or("none".into(), |c| format!("'{c}'")),
            COORD_NAMES.get(first_diff).map_or("none".into(), |c| format!("'{c}'"))
        )));
    }
    Ok(())
}

/// Adds the prior terms to a built FTE problem (labels `"pose_prior"` and `"motion_prior"`).
///
/// `skeleton` is the problem's skeleton; it must have exactly the prior's 28 reduced coordinates in
/// the prior's order (`cheetah-24`), else an error names the first difference.
pub fn add_priors(
    fp: &mut FteProblem,
    skeleton: &Skeleton,
    prior: &Prior,
    terms: &PriorTerms,
) -> Result<(), FteError> {
    check_coordinates(skeleton)?;
    for (name, w) in [
        ("pose_weight", terms.pose_weight),
        ("motion_weight", terms.motion_weight),
    ] {
        if !(w.is_finite() && w >= 0.0) {
            return Err(FteError::Input(format!(
                "prior {name} must be a finite number ≥ 0, got {w}"
            )));
        }
    }
    if terms.pose {
        let pose = Arc::new(prior.pose.clone());
        for &b in &fp.blocks {
            let block: Box<dyn CostFunction> = if terms.exact_pose {
                Box::new(ExactPosePriorBlock::new(pose.clone(), terms.pose_weight))
            } else {
                Box::new(PosePriorBlock::new(pose.clone(), terms.pose_weight))
            };
            fp.problem
                .add_residual_block("pose_prior", block, None, &[b]);
        }
    }
    if terms.motion {
        let motion = Arc::new(prior.motion.clone());
        let win = motion.window();
        // The rows' partition is the model's, the same for every frame.
        let parts = MotionPriorBlock::split(motion, terms.motion_weight);
        for k in win..fp.blocks.len() {
            for block in &parts {
                fp.problem.add_residual_block(
                    "motion_prior",
                    Box::new(block.clone()),
                    None,
                    &fp.blocks[k - win..=k],
                );
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use acinonyx_prior::{
        GaussianMixture, GmmOptions, MotionOptions, TrainingInfo, TrainingMetrics,
    };
    use acinonyx_solver::{check_jacobians, Problem};

    /// Deterministic pseudo-random numbers in (−1, 1).
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((self.0 >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        }
    }

    fn mixture(rng: &mut Lcg, k: usize) -> PosePrior {
        let mut weights: Vec<f64> = (0..k).map(|_| 1.0 + rng.next().abs()).collect();
        let sum: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= sum);
        let means = (0..k)
            .map(|_| std::array::from_fn(|_| 0.3 * rng.next()))
            .collect();
        let covs = (0..k)
            .map(|_| {
                // A Aᵀ + 0.01 I, A with entries ~ 0.1.
                let a: [[f64; POSE_DIM]; POSE_DIM] =
                    std::array::from_fn(|_| std::array::from_fn(|_| 0.1 * rng.next()));
                std::array::from_fn(|i| {
                    std::array::from_fn(|j| {
                        (0..POSE_DIM).map(|l| a[i][l] * a[j][l]).sum::<f64>()
                            + if i == j { 0.01 } else { 0.0 }
                    })
                })
            })
            .collect();
        GaussianMixture::from_parts(weights, means, covs).unwrap()
    }

    fn motion(rng: &mut Lcg, window: usize) -> MotionPrior {
        let coef = (0..N_COORDS * N_COORDS * window)
            .map(|_| 0.2 * rng.next())
            .collect();
        MotionPrior::from_parts(
            window,
            coef,
            std::array::from_fn(|_| rng.next()),
            std::array::from_fn(|_| 0.05 + rng.next().abs()),
        )
        .unwrap()
    }

    fn state(rng: &mut Lcg) -> Vec<f64> {
        (0..N_COORDS).map(|_| 0.4 * rng.next()).collect()
    }

    #[test]
    fn pose_block_jacobian_cost_and_reported_nll() {
        let mut rng = Lcg(7);
        let pose = Arc::new(mixture(&mut rng, 4));
        let block = PosePriorBlock::new(pose.clone(), 1.0);
        for _ in 0..5 {
            let x = state(&mut rng);
            assert!(check_jacobians(&block, &[&x], 1e-6) < 1e-6);
            let mut r = vec![0.0; block.num_residuals()];
            assert!(block.evaluate(&[&x], &mut r, None));
            let xp: [f64; POSE_DIM] = std::array::from_fn(|i| x[POSE_OFFSET + i]);
            // Σ r² = max-mixture NLL + K; reported = exact NLL; NLL ≤ surrogate ≤ NLL + ln K.
            let sq: f64 = r.iter().map(|v| v * v).sum();
            let (_, best) = pose.best_component(&xp);
            assert!(
                (sq - (best + block.offset())).abs() < 1e-9 * sq.max(1.0),
                "{sq} vs {best}"
            );
            let nll = pose.nll(&xp);
            assert_eq!(block.reported_cost(&[&x]), Some(nll));
            assert!(nll <= best + 1e-12 && best <= nll + (4f64).ln() + 1e-12);
        }
        // The weight scales both.
        let x = state(&mut rng);
        let b2 = PosePriorBlock::new(pose.clone(), 2.5);
        let xp: [f64; POSE_DIM] = std::array::from_fn(|i| x[POSE_OFFSET + i]);
        assert!((b2.reported_cost(&[&x]).unwrap() - 2.5 * pose.nll(&xp)).abs() < 1e-12);
    }

    #[test]
    fn exact_pose_block_objective_and_gradient_are_the_nll() {
        let mut rng = Lcg(13);
        let pose = Arc::new(mixture(&mut rng, 4));
        let w = 1.7;
        let block = ExactPosePriorBlock::new(pose.clone(), w);
        for _ in 0..5 {
            let x = state(&mut rng);
            let xp: [f64; POSE_DIM] = std::array::from_fn(|i| x[POSE_OFFSET + i]);
            let m = block.num_residuals();
            let mut r = vec![0.0; m];
            let mut jac = vec![vec![0.0; m * N_COORDS]];
            assert!(block.evaluate(&[&x], &mut r, Some(&mut jac)));
            // Σ r² = w (NLL + K).
            let (nll, grad) = pose.nll_and_grad(&xp);
            let sq: f64 = r.iter().map(|v| v * v).sum();
            assert!(
                (sq - w * (nll + block.offset())).abs() < 1e-9 * sq.max(1.0),
                "{sq} vs {nll}"
            );
            assert_eq!(block.reported_cost(&[&x]), Some(w * nll));
            // 2 JᵀJ = w Σ_j γ_j Σ_j⁻¹ (Σ_j⁻¹ = U_jᵀ U_j), directly from the components.
            let gamma = pose.responsibilities(&xp);
            for a in 0..POSE_DIM {
                for b in 0..POSE_DIM {
                    let jtj: f64 = 2.0
                        * (0..m)
                            .map(|i| {
                                jac[0][i * N_COORDS + POSE_OFFSET + a]
                                    * jac[0][i * N_COORDS + POSE_OFFSET + b]
                            })
                            .sum::<f64>();
                    let want: f64 = w
                        * (0..gamma.len())
                            .map(|j| {
                                let u = pose.precision_cholesky(j);
                                gamma[j] * (0..POSE_DIM).map(|i| u[i][a] * u[i][b]).sum::<f64>()
                            })
                            .sum::<f64>();
                    assert!(
                        (jtj - want).abs() < 1e-9 * want.abs().max(1.0),
                        "curvature ({a}, {b}): {jtj} vs {want}"
                    );
                }
            }
            // The base pose has no curvature.
            for c in 0..POSE_OFFSET {
                assert!((0..m).all(|i| jac[0][i * N_COORDS + c] == 0.0));
            }
            // 2 Jᵀ r = w ∇NLL, against the analytic gradient and central differences of the NLL.
            for c in 0..N_COORDS {
                let g: f64 = 2.0 * (0..m).map(|i| jac[0][i * N_COORDS + c] * r[i]).sum::<f64>();
                let want = if c >= POSE_OFFSET {
                    w * grad[c - POSE_OFFSET]
                } else {
                    0.0
                };
                assert!(
                    (g - want).abs() < 1e-9 * want.abs().max(1.0),
                    "coordinate {c}: {g} vs {want}"
                );
                if c >= POSE_OFFSET {
                    let h = 1e-6;
                    let (mut a, mut b) = (xp, xp);
                    a[c - POSE_OFFSET] += h;
                    b[c - POSE_OFFSET] -= h;
                    let fd = w * (pose.nll(&a) - pose.nll(&b)) / (2.0 * h);
                    assert!(
                        (g - fd).abs() < 1e-5 * fd.abs().max(1.0),
                        "coordinate {c}: {g} vs FD {fd}"
                    );
                }
            }
        }
    }

    #[test]
    fn motion_block_jacobian_and_residual() {
        let mut rng = Lcg(11);
        let m = Arc::new(motion(&mut rng, 3));
        let block = MotionPriorBlock::new(m.clone(), 2.0);
        let xs: Vec<Vec<f64>> = (0..4).map(|_| state(&mut rng)).collect();
        let p: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
        assert!(check_jacobians(&block, &p, 1e-6) < 1e-7);
        let mut r = vec![0.0; N_COORDS];
        assert!(block.evaluate(&p, &mut r, None));
        let past: Vec<[f64; N_COORDS]> = xs[..3]
            .iter()
            .map(|v| std::array::from_fn(|i| v[i]))
            .collect();
        let pred = m.predict(&past);
        for i in 0..N_COORDS {
            let want = 2f64.sqrt() * (xs[3][i] - pred[i]) / m.sigma()[i];
            assert!((r[i] - want).abs() < 1e-12);
        }
    }

    #[test]
    fn heading_frame_motion_block_is_exact_and_invariant() {
        let mut rng = Lcg(5);
        let m = Arc::new(motion(&mut rng, 3).with_frame(MotionFrame::Heading));
        let block = MotionPriorBlock::new(m.clone(), 2.0);
        assert!(!block.is_linear());
        let xs: Vec<Vec<f64>> = (0..4).map(|_| state(&mut rng)).collect();
        let p: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
        assert!(check_jacobians(&block, &p, 1e-6) < 1e-7);
        let mut r = vec![0.0; N_COORDS];
        assert!(block.evaluate(&p, &mut r, None));
        let past: Vec<[f64; N_COORDS]> = xs[..3].iter().map(|v| state_of(v)).collect();
        let pred = m.predict(&past);
        // In the heading frame the residual is the relative error, turned by −ψ_{k−1}.
        let rel = relative_to(&state_of(&xs[3]), &past[2]);
        let rel_pred = relative_to(&pred, &past[2]);
        for i in 0..N_COORDS {
            let want = 2f64.sqrt() * (rel[i] - rel_pred[i]) / m.sigma()[i];
            assert!((r[i] - want).abs() < 1e-9, "{i}: {} vs {want}", r[i]);
        }
        // Moving and turning the whole trajectory (and the ground) changes nothing.
        let (a, dx, dy, dz) = (1.3f64, 7.0, -4.0, 0.2);
        let moved: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| {
                let mut y = x.clone();
                y[BASE_X] = a.cos() * x[BASE_X] - a.sin() * x[BASE_Y] + dx;
                y[BASE_Y] = a.sin() * x[BASE_X] + a.cos() * x[BASE_Y] + dy;
                y[2] += dz;
                y[5] += a;
                y
            })
            .collect();
        let pm: Vec<&[f64]> = moved.iter().map(|v| v.as_slice()).collect();
        let mut r2 = vec![0.0; N_COORDS];
        assert!(block.evaluate(&pm, &mut r2, None));
        for i in 0..N_COORDS {
            assert!((r[i] - r2[i]).abs() < 1e-9, "{i}: {} vs {}", r[i], r2[i]);
        }
    }

    #[test]
    fn split_motion_blocks_are_the_whole_block_and_the_affine_one_is_affine() {
        let mut rng = Lcg(9);
        let win = 3;
        let n_in = N_COORDS * win;
        // A heading-frame model whose rows 6.. read no past x or y offset (as the Lasso fits do):
        // those rows and the height and heading rows are affine, x, y and rows 3..6 are not.
        let dense = motion(&mut rng, win);
        let mut coef = dense.coef().to_vec();
        for p in 6..N_COORDS {
            for lag in 0..win {
                coef[p * n_in + lag * N_COORDS + BASE_X] = 0.0;
                coef[p * n_in + lag * N_COORDS + BASE_Y] = 0.0;
            }
        }
        coef[2 * n_in + BASE_X] = 0.0;
        coef[2 * n_in + BASE_Y] = 0.0;
        coef[2 * n_in + N_COORDS + BASE_X] = 0.0;
        coef[2 * n_in + N_COORDS + BASE_Y] = 0.0;
        coef[2 * n_in + 2 * N_COORDS + BASE_X] = 0.0;
        coef[2 * n_in + 2 * N_COORDS + BASE_Y] = 0.0;
        let m = Arc::new(
            MotionPrior::from_parts(win, coef, *dense.intercept(), *dense.sigma())
                .unwrap()
                .with_frame(MotionFrame::Heading),
        );
        let whole = MotionPriorBlock::new(m.clone(), 2.0);
        let parts = MotionPriorBlock::split(m.clone(), 2.0);
        assert_eq!(parts.len(), 2);
        let affine: Vec<usize> = std::iter::once(2).chain(6..N_COORDS).collect();
        let rows_of = |b: &MotionPriorBlock| b.rows.iter().map(|r| r.p).collect::<Vec<_>>();
        assert_eq!(rows_of(&parts[0]), affine);
        assert_eq!(rows_of(&parts[1]), vec![0, 1, 3, 4, 5]);
        assert!(parts[0].is_linear() && !parts[1].is_linear() && !whole.is_linear());
        let eval = |b: &MotionPriorBlock, xs: &[Vec<f64>]| {
            let p: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
            let mut r = vec![0.0; b.num_residuals()];
            let mut j = vec![vec![0.0; b.num_residuals() * N_COORDS]; win + 1];
            assert!(b.evaluate(&p, &mut r, Some(&mut j)));
            (r, j)
        };
        let xs: Vec<Vec<f64>> = (0..=win).map(|_| state(&mut rng)).collect();
        let ys: Vec<Vec<f64>> = (0..=win).map(|_| state(&mut rng)).collect();
        let (rw, jw) = eval(&whole, &xs);
        // The block's sparse sums are the dense regression's, bit for bit.
        let reference = state_of(&xs[win - 1]);
        let rel: Vec<_> = xs
            .iter()
            .map(|x| relative_to(&state_of(x), &reference))
            .collect();
        let pred = m.regress(&rel[..win]);
        for p in 0..N_COORDS {
            assert_eq!(rw[p], 2f64.sqrt() * (rel[win][p] - pred[p]) / m.sigma()[p]);
        }
        for part in &parts {
            let p: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
            assert!(check_jacobians(part, &p, 1e-6) < 1e-7);
            let (r, j) = eval(part, &xs);
            for (k, row) in rows_of(part).into_iter().enumerate() {
                assert_eq!(r[k], rw[row]);
                for b in 0..=win {
                    assert_eq!(
                        j[b][k * N_COORDS..(k + 1) * N_COORDS],
                        jw[b][row * N_COORDS..(row + 1) * N_COORDS]
                    );
                }
            }
        }
        // The affine rows' Jacobian is the same anywhere; the others' is not.
        let (_, ja) = eval(&parts[0], &xs);
        let (_, jb) = eval(&parts[0], &ys);
        assert_eq!(ja, jb);
        let (_, na) = eval(&parts[1], &xs);
        let (_, nb) = eval(&parts[1], &ys);
        assert_ne!(na, nb);
        // The absolute frame: one block of every row, affine.
        let abs = MotionPriorBlock::split(Arc::new(dense), 1.0);
        assert_eq!(abs.len(), 1);
        assert!(abs[0].is_linear() && rows_of(&abs[0]) == (0..N_COORDS).collect::<Vec<_>>());
    }

    /// The motion term's past frames are decision variables: the checker must catch a Jacobian that
    /// drops them, and with the current frame pinned, the solver must satisfy the prior by moving the
    /// past frames (impossible if their Jacobians were missing).
    #[test]
    fn motion_jacobian_wrt_past_frames_is_needed() {
        /// The real block with the past frames' Jacobians zeroed (fixed-target form).
        struct Dropped(MotionPriorBlock);
        impl CostFunction for Dropped {
            fn num_residuals(&self) -> usize {
                N_COORDS
            }
            fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
                match jac {
                    Some(j) => {
                        let ok = self.0.evaluate(p, r, Some(j));
                        let n = j.len();
                        j.iter_mut().take(n - 1).for_each(|b| b.fill(0.0));
                        ok
                    }
                    None => self.0.evaluate(p, r, None),
                }
            }
        }
        /// r = 100·(x − target).
        struct Pin(Vec<f64>);
        impl CostFunction for Pin {
            fn num_residuals(&self) -> usize {
                self.0.len()
            }
            fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
                let n = self.0.len();
                for i in 0..n {
                    r[i] = 100.0 * (p[0][i] - self.0[i]);
                }
                if let Some(j) = jac {
                    j[0].fill(0.0);
                    (0..n).for_each(|i| j[0][i * n + i] = 100.0);
                }
                true
            }
        }
        let mut rng = Lcg(3);
        let m = Arc::new(motion(&mut rng, 2));
        let xs: Vec<Vec<f64>> = (0..3).map(|_| state(&mut rng)).collect();
        let p: Vec<&[f64]> = xs.iter().map(|v| v.as_slice()).collect();
        assert!(check_jacobians(&MotionPriorBlock::new(m.clone(), 1.0), &p, 1e-6) < 1e-7);
        assert!(check_jacobians(&Dropped(MotionPriorBlock::new(m.clone(), 1.0)), &p, 1e-6) > 1e-3);
        let solve = |cost: Box<dyn CostFunction>| {
            let mut prob = Problem::new();
            let blocks: Vec<usize> = xs.iter().map(|x| prob.add_parameter_block(x)).collect();
            prob.add_residual_block("motion", cost, None, &blocks);
            prob.add_residual_block("pin", Box::new(Pin(xs[2].clone())), None, &[blocks[2]]);
            let s = prob.solve(&Default::default());
            (
                s.term_costs.iter().find(|t| t.0 == "motion").unwrap().1,
                prob.block(blocks[0]).to_vec(),
            )
        };
        let initial: f64 = {
            let mut r = vec![0.0; N_COORDS];
            MotionPriorBlock::new(m.clone(), 1.0).evaluate(&p, &mut r, None);
            r.iter().map(|v| v * v).sum()
        };
        let (good, moved) = solve(Box::new(MotionPriorBlock::new(m.clone(), 1.0)));
        let (bad, stuck) = solve(Box::new(Dropped(MotionPriorBlock::new(m.clone(), 1.0))));
        assert!(good < 1e-6 * initial, "{good} vs {initial}");
        assert!(moved != xs[0]);
        assert!(bad > 0.1 * initial, "{bad} vs {initial}");
        assert_eq!(stuck, xs[0]);
    }

    fn prior(rng: &mut Lcg) -> Prior {
        let metrics = TrainingMetrics {
            gmm_mean_loglik_train: 0.0,
            gmm_n_iter: 0,
            gmm_converged: true,
            gmm_restart_logliks: vec![],
            lr_train_samples: 0,
            lr_train_rmse: 0.0,
            lr_nonzeros: 0,
            lr_n_iter: 0,
            lr_converged: true,
            train_seconds: 0.0,
        };
        let training = TrainingInfo {
            data: "synthetic".into(),
            n_segments: 0,
            n_frames: 0,
            gmm: GmmOptions::default(),
            motion: MotionOptions::default(),
            selection: None,
            trainer: "test".into(),
        };
        Prior {
            pose: mixture(rng, 3),
            motion: motion(rng, 2),
            training,
            metrics,
        }
    }

    #[test]
    fn seed_pose_starts_the_limbs_in_the_most_probable_component() {
        let mut rng = Lcg(17);
        let pr = prior(&mut rng);
        let w = pr.pose.weights();
        let best = (0..w.len()).fold(0, |b, j| if w[j] > w[b] { j } else { b });
        let q0: Vec<Vec<f64>> = (0..3).map(|_| state(&mut rng)).collect();
        let mut q = q0.clone();
        let sk = acinonyx_model::cheetah24("jules");
        seed_pose(&mut q, &sk, &pr).unwrap();
        for (a, b) in q.iter().zip(&q0) {
            // Base pose and front torso as initialised; neck, tail and legs at the component's mean.
            assert_eq!(a[..SEEDED_COORDS.start], b[..SEEDED_COORDS.start]);
            for c in SEEDED_COORDS {
                assert_eq!(a[c], pr.pose.means()[best][c - POSE_OFFSET]);
            }
        }
        // Another skeleton, or frames of the wrong length: an error, q untouched.
        let mut q2 = q0.clone();
        assert!(seed_pose(&mut q2, &acinonyx_model::acinoset(), &pr).is_err());
        assert_eq!(q2, q0);
        let mut short = vec![vec![0.0; 5]];
        assert!(seed_pose(&mut short, &sk, &pr).is_err());
    }

    #[test]
    fn add_priors_adds_blocks_and_checks_coordinates() {
        let mut rng = Lcg(5);
        let pr = prior(&mut rng);
        let mut problem = Problem::new();
        let blocks: Vec<usize> = (0..6)
            .map(|_| problem.add_parameter_block(&state(&mut rng)))
            .collect();
        let mut fp = FteProblem {
            problem,
            blocks,
            used: 0,
            dropped: 0,
        };
        let sk = acinonyx_model::cheetah24("jules");
        add_priors(&mut fp, &sk, &pr, &PriorTerms::default()).unwrap();
        let s = fp.problem.solve(&acinonyx_solver::SolverOptions {
            max_iterations: 1,
            ..Default::default()
        });
        // 6 exact pose blocks × (22 + 1) residuals + 4 motion blocks × 28.
        assert_eq!(s.num_residuals, 6 * 23 + 4 * 28);
        let reported: f64 = s.term_costs.iter().find(|t| t.0 == "pose_prior").unwrap().1;
        let exact: f64 = fp
            .blocks
            .iter()
            .map(|&b| {
                pr.pose.nll(&std::array::from_fn(|i| {
                    fp.problem.block(b)[POSE_OFFSET + i]
                }))
            })
            .sum();
        assert!((reported - exact).abs() < 1e-9 * exact.abs().max(1.0));
        // The max-mixture form: 23 residuals per frame, the same reported (exact) cost.
        let mut fp2 = FteProblem {
            problem: Problem::new(),
            blocks: vec![],
            used: 0,
            dropped: 0,
        };
        fp2.blocks = fp
            .blocks
            .iter()
            .map(|&b| fp2.problem.add_parameter_block(fp.problem.block(b)))
            .collect();
        let mm = PriorTerms {
            motion: false,
            exact_pose: false,
            ..Default::default()
        };
        add_priors(&mut fp2, &sk, &pr, &mm).unwrap();
        let s2 = fp2.problem.solve(&acinonyx_solver::SolverOptions {
            max_iterations: 0,
            ..Default::default()
        });
        assert_eq!(s2.num_residuals, 6 * 23);
        let reported2 = s2
            .term_costs
            .iter()
            .find(|t| t.0 == "pose_prior")
            .unwrap()
            .1;
        assert!((reported2 - exact).abs() < 1e-9 * exact.abs().max(1.0));
        let err = add_priors(
            &mut fp,
            &acinonyx_model::acinoset(),
            &pr,
            &PriorTerms::default(),
        )
        .unwrap_err();
        assert!(err.to_string().contains("differs at index"), "{err}");
        let bad = PriorTerms {
            pose_weight: f64::NAN,
            ..Default::default()
        };
        assert!(add_priors(&mut fp, &sk, &pr, &bad).is_err());
    }
}
