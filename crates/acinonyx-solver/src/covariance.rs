//! Covariance of the parameter blocks at a solution, as Ceres' `Covariance` gives it: the inverse of the
//! Gauss–Newton approximation of the objective's Hessian, with the robust weights at the point.
//!
//! The objective is `F = Σ ρ(r²)`; for whitened residuals (unit variance) the negative log-likelihood is
//! `F/2`, its Gauss–Newton Hessian `H/2` with the solver's normal matrix `H = 2 Σ Jᵀ w J`, and the
//! covariance `Σ = (H/2)⁻¹ = 2 H⁻¹`. A term whose residuals are not whitened to unit variance can be
//! rescaled ([`CovarianceOptions::term_scale`]: each block's contribution to `H` multiplied by, e.g.,
//! `1/s²` for a term whose residuals have variance `s²`). Bounds are ignored (the covariance is the
//! unconstrained Laplace approximation at the point).
//!
//! Only the diagonal blocks of `Σ` that are asked for are returned, but they need the band of `H⁻¹`
//! around them: `H` is factorised as a dense band in the natural order (`H = L Lᵀ`) and the band of
//! `Z = H⁻¹` follows from Takahashi's recurrence `Z = L⁻ᵀ L⁻¹`, column by column from the last,
//! `Z_ij = (δ_ij / L_jj − Σ_{k>j} L_kj Z_ik) / L_jj` for `j ≤ i ≤ j + b`, which reads only entries of `Z`
//! inside the band. For a trajectory problem (bandwidth b ≈ a few frames' coordinates, n unknowns) that
//! is O(n b²) work and O(n b) memory, against O(n²) for the whole inverse. No crate offers this selected
//! inversion for a band (faer's sparse Cholesky exposes no selected inverse), hence written here.

use crate::normal_equations::ConstantPart;
use crate::problem::Problem;

/// Settings of [`Problem::covariance_blocks`].
#[derive(Clone, Debug, Default)]
pub struct CovarianceOptions {
    /// `(term label, factor)`: multiply the named term's contribution to `H` by the factor (a term not
    /// listed keeps factor 1).
    pub term_scale: Vec<(String, f64)>,
    /// Largest band half-width accepted (entries); 0 = no limit. The work grows as n·b².
    pub max_bandwidth: usize,
}

/// Why a covariance could not be computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CovarianceError {
    /// The normal matrix is not positive definite at the point (some direction is not determined).
    #[error("the normal matrix is singular at the solution (unknown {0} is not determined by the residuals)")]
    Singular(usize),
    /// A residual block cannot be evaluated at the point.
    #[error("the objective cannot be evaluated at the solution")]
    NotEvaluable,
    /// The band is wider than allowed.
    #[error("the normal matrix's band half-width {0} exceeds the limit {1}")]
    TooWide(usize, usize),
    /// A block index is out of range.
    #[error("no parameter block {0}")]
    NoBlock(usize),
}

impl Problem {
    /// The covariance of each requested parameter block at the current point (row-major
    /// `size × size` per block); see the module documentation.
    pub fn covariance_blocks(
        &self,
        blocks: &[usize],
        opts: &CovarianceOptions,
    ) -> Result<Vec<Vec<f64>>, CovarianceError> {
        if let Some(&b) = blocks.iter().find(|&&b| b >= self.blocks.len()) {
            return Err(CovarianceError::NoBlock(b));
        }
        let n = self.x.len();
        self.evaluate_cost(&self.x)
            .ok_or(CovarianceError::NotEvaluable)?;
        let scale: Vec<f64> = self
            .terms
            .iter()
            .map(|t| {
                opts.term_scale
                    .iter()
                    .find(|(name, _)| name == t)
                    .map_or(1.0, |(_, s)| *s)
            })
            .collect();
        let pat = self.pattern();
        let mut h = vec![0.0; pat.row_idx.len()];
        let mut g = vec![0.0; n];
        self.linearise(&pat, &mut h, &mut g, None, Some(&scale));
        let constant = ConstantPart::new(&pat, &h, &g, &self.x);
        self.linearise(&pat, &mut h, &mut g, Some(&constant), Some(&scale));
        if h.iter().any(|v| !v.is_finite()) {
            return Err(CovarianceError::NotEvaluable);
        }
        // The band of H (lower triangle), row-major: band[i][k] = H[i][i − b + k], k = 0..=b.
        let mut bw = 0usize;
        for j in 0..n {
            for &i in &pat.row_idx[pat.col_ptr[j]..pat.col_ptr[j + 1]] {
                bw = bw.max(i - j);
            }
        }
        if opts.max_bandwidth > 0 && bw > opts.max_bandwidth {
            return Err(CovarianceError::TooWide(bw, opts.max_bandwidth));
        }
        let mut band = Band::new(n, bw);
        for j in 0..n {
            let range = pat.col_ptr[j]..pat.col_ptr[j + 1];
            for (&i, &v) in pat.row_idx[range.clone()].iter().zip(&h[range]) {
                *band.at_mut(i, j) += v;
            }
        }
        band.cholesky()?;
        // Which requested block (and position in it) each unknown belongs to.
        let mut owner = vec![None; n];
        for (r, &b) in blocks.iter().enumerate() {
            let pb = &self.blocks[b];
            for k in 0..pb.size {
                owner[pb.offset + k] = Some((r, k));
            }
        }
        let mut out: Vec<Vec<f64>> = blocks
            .iter()
            .map(|&b| vec![0.0; self.blocks[b].size * self.blocks[b].size])
            .collect();
        band.selected_inverse(|i, j, z| {
            if let (Some((ri, ki)), Some((rj, kj))) = (owner[i], owner[j]) {
                if ri == rj {
                    let sz = self.blocks[blocks[ri]].size;
                    out[ri][ki * sz + kj] = 2.0 * z;
                    out[ri][kj * sz + ki] = 2.0 * z;
                }
            }
        });
        Ok(out)
    }
}

/// Σ aᵢbᵢ over the shorter length, with four independent partial sums (the compiler cannot reorder a
/// floating-point reduction itself, so a plain sum runs one add at a time); the order is fixed, so the
/// result is the same on every run.
fn dot4(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let tail: f64 = ra.iter().zip(rb).map(|(x, y)| x * y).sum();
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// A symmetric band matrix by its lower triangle, rows stored contiguously: `v[i·(b+1) + k]` is entry
/// `(i, i − b + k)`; entries before column 0 are zero padding.
struct Band {
    n: usize,
    b: usize,
    v: Vec<f64>,
}

impl Band {
    fn new(n: usize, b: usize) -> Self {
        Band {
            n,
            b,
            v: vec![0.0; n * (b + 1)],
        }
    }
    /// Entry (i, j) for j ≤ i ≤ j + b.
    fn at_mut(&mut self, i: usize, j: usize) -> &mut f64 {
        &mut self.v[i * (self.b + 1) + self.b + j - i]
    }
    /// Entry (i, j) of the symmetric matrix, zero outside the band.
    fn get(&self, i: usize, j: usize) -> f64 {
        let (i, j) = if i >= j { (i, j) } else { (j, i) };
        if i - j > self.b {
            0.0
        } else {
            self.v[i * (self.b + 1) + self.b + j - i]
        }
    }
    /// Row i's stored entries for columns lo..i (lo ≥ i − b).
    fn row(&self, i: usize, lo: usize) -> &[f64] {
        let start = i * (self.b + 1) + self.b + lo - i;
        &self.v[start..i * (self.b + 1) + self.b]
    }

    /// In place: the lower band becomes L with H = L Lᵀ (left-looking, row by row: each entry is a dot
    /// product of two contiguous row pieces).
    fn cholesky(&mut self) -> Result<(), CovarianceError> {
        let b = self.b;
        for i in 0..self.n {
            let lo_i = i.saturating_sub(b);
            for j in lo_i..=i {
                let lo = lo_i.max(j.saturating_sub(b));
                let dot = dot4(self.row(i, lo), &self.row(j, lo)[..j - lo]);
                let hij = self.get(i, j);
                if i == j {
                    let d = hij - dot;
                    // A pivot lost to rounding (relative to the diagonal it came from) is a direction
                    // the residuals do not determine.
                    if !(d > 1e-12 * hij.abs() && d.is_finite()) {
                        return Err(CovarianceError::Singular(i));
                    }
                    *self.at_mut(i, i) = d.sqrt();
                } else {
                    let ljj = self.get(j, j);
                    *self.at_mut(i, j) = (hij - dot) / ljj;
                }
            }
        }
        Ok(())
    }

    /// The band of Z = H⁻¹ from the factor L in `self` by Takahashi's recurrence, last column first;
    /// `visit(i, j, Z_ij)` receives every entry of the band (i ≥ j) once. Column j needs the band of
    /// columns j+1..j+b only, `Z_col = −Z_window·l / L_jj` with `l` column j of L below the diagonal
    /// and `Z_window` the dense b×b block of Z just below-right of it, kept in a circular buffer (row
    /// and column of index i at slot i mod (b + 1)), so memory is O(b²) and every product runs over
    /// contiguous memory.
    fn selected_inverse(&self, mut visit: impl FnMut(usize, usize, f64)) {
        use faer::{Accum, MatMut, MatRef, Par};
        let (n, b) = (self.n, self.b);
        // b + 1 slots: the window's b indices and index j, whose slot is that of index j + b + 1.
        let ws = b + 1;
        let mut w = vec![0.0; ws * ws];
        let mut l = vec![0.0; ws]; // column j of L below the diagonal, by slot (0 in j's own slot)
        let mut y = vec![0.0; ws];
        let mut z = vec![0.0; b + 1];
        for j in (0..n).rev() {
            let hi = (j + b).min(n - 1);
            let m = hi - j;
            l.fill(0.0);
            for k in 0..m {
                l[(j + 1 + k) % ws] = self.get(j + 1 + k, j);
            }
            let ljj = self.get(j, j);
            // y = W·l over the slots: the rows of the window's indices are Σ_k Z_ik L_kj; the row of
            // j's slot (stale) is not used, and its column meets l's zero.
            faer::linalg::matmul::matmul(
                MatMut::from_column_major_slice_mut(&mut y, ws, 1),
                Accum::Replace,
                MatRef::from_column_major_slice(&w, ws, ws),
                MatRef::from_column_major_slice(&l, ws, 1),
                1.0,
                Par::Seq,
            );
            let mut diag = 0.0;
            for (k, zk) in z[..=m].iter_mut().enumerate().skip(1) {
                let sk = (j + k) % ws;
                *zk = -y[sk] / ljj;
                diag += l[sk] * *zk;
            }
            z[0] = (1.0 / ljj - diag) / ljj;
            let sj = j % ws;
            w[sj * ws + sj] = z[0];
            for (k, &zk) in z[..=m].iter().enumerate().skip(1) {
                let sk = (j + k) % ws;
                w[sj * ws + sk] = zk;
                w[sk * ws + sj] = zk;
            }
            for (k, &zk) in z[..=m].iter().enumerate() {
                visit(j + k, j, zk);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::CostFunction;

    /// Linear residuals r = (A x − y)/σ on one block: the covariance is (AᵀA/σ²)⁻¹ exactly.
    struct Linear {
        a: Vec<Vec<f64>>,
        y: Vec<f64>,
        sigma: f64,
    }
    impl CostFunction for Linear {
        fn num_residuals(&self) -> usize {
            self.a.len()
        }
        fn evaluate(&self, p: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
            let x: Vec<f64> = p.iter().flat_map(|b| b.iter().copied()).collect();
            for (i, row) in self.a.iter().enumerate() {
                r[i] =
                    (row.iter().zip(&x).map(|(a, x)| a * x).sum::<f64>() - self.y[i]) / self.sigma;
            }
            if let Some(j) = jac {
                let mut off = 0;
                for (bk, jb) in j.iter_mut().enumerate() {
                    let sz = p[bk].len();
                    for (i, row) in self.a.iter().enumerate() {
                        for c in 0..sz {
                            jb[i * sz + c] = row[off + c] / self.sigma;
                        }
                    }
                    off += sz;
                }
            }
            true
        }
    }

    fn inverse(m: &[Vec<f64>]) -> Vec<Vec<f64>> {
        let n = m.len();
        let mut a: Vec<Vec<f64>> = m
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let mut row = r.clone();
                row.extend((0..n).map(|k| if k == i { 1.0 } else { 0.0 }));
                row
            })
            .collect();
        for c in 0..n {
            let p = (c..n)
                .max_by(|&x, &y| a[x][c].abs().total_cmp(&a[y][c].abs()))
                .unwrap();
            a.swap(c, p);
            let d = a[c][c];
            a[c].iter_mut().for_each(|v| *v /= d);
            for r in 0..n {
                if r != c {
                    let f = a[r][c];
                    let rc = a[c].clone();
                    a[r].iter_mut().zip(&rc).for_each(|(v, w)| *v -= f * w);
                }
            }
        }
        a.into_iter().map(|r| r[n..].to_vec()).collect()
    }

    #[test]
    fn linear_problem_covariance_is_the_analytic_one() {
        // A chain of 5 blocks of 2 unknowns, each residual block reading two neighbours (a band), plus
        // one reading only the first block.
        let mut p = Problem::new();
        let blocks: Vec<usize> = (0..5)
            .map(|k| p.add_parameter_block(&[k as f64, 1.0]))
            .collect();
        let sigma = 0.7;
        let mut full: Vec<Vec<f64>> = vec![vec![0.0; 10]; 10];
        let mut add = |p: &mut Problem, bs: &[usize], a: Vec<Vec<f64>>| {
            let y = vec![0.3; a.len()];
            for row in &a {
                let cols: Vec<usize> = bs.iter().flat_map(|&b| [2 * b, 2 * b + 1]).collect();
                for (ia, &ci) in cols.iter().enumerate() {
                    for (ib, &cj) in cols.iter().enumerate() {
                        full[ci][cj] += row[ia] * row[ib] / (sigma * sigma);
                    }
                }
            }
            p.add_residual_block("lin", Box::new(Linear { a, y, sigma }), None, bs);
        };
        add(&mut p, &[blocks[0]], vec![vec![1.0, 0.5], vec![-0.2, 2.0]]);
        for k in 0..4 {
            let f = 1.0 + k as f64;
            add(
                &mut p,
                &[blocks[k], blocks[k + 1]],
                vec![
                    vec![1.0, 0.0, -f, 0.3],
                    vec![0.0, 1.0, 0.2, -1.0],
                    vec![0.5, -0.4, 1.0, f],
                ],
            );
        }
        let want = inverse(&full);
        let got = p
            .covariance_blocks(&blocks, &CovarianceOptions::default())
            .unwrap();
        for (k, c) in got.iter().enumerate() {
            for r in 0..2 {
                for s in 0..2 {
                    let w = want[2 * k + r][2 * k + s];
                    assert!(
                        (c[r * 2 + s] - w).abs() < 1e-10 * w.abs().max(1.0),
                        "block {k} ({r},{s}): {} vs {w}",
                        c[r * 2 + s]
                    );
                }
            }
        }
        // A term scale of 4 is a residual σ halved: the covariance quarters.
        let opts = CovarianceOptions {
            term_scale: vec![("lin".into(), 4.0)],
            ..Default::default()
        };
        let q = p.covariance_blocks(&[blocks[2]], &opts).unwrap();
        assert!((q[0][0] - got[2][0] / 4.0).abs() < 1e-12);
        // An undetermined direction is reported, not inverted.
        let mut s = Problem::new();
        let b = s.add_parameter_block(&[0.0, 0.0]);
        s.add_residual_block(
            "lin",
            Box::new(Linear {
                a: vec![vec![1.0, 1.0]],
                y: vec![0.0],
                sigma: 1.0,
            }),
            None,
            &[b],
        );
        assert!(matches!(
            s.covariance_blocks(&[b], &CovarianceOptions::default()),
            Err(CovarianceError::Singular(_))
        ));
    }
}
