//! The Gauss–Newton normal equations H δ = −g at a point, and the constant blocks' part of them.

use crate::pattern::Pattern;
use crate::problem::{par_map, Problem, ResidualBlock};
use faer::{MatMut, MatRef, Par};

impl Problem {
    /// Gradient g and Gauss–Newton matrix H (lower triangle, pattern order) at the current point.
    ///
    /// `constant`: the part of the constant blocks (linear, no loss; see
    /// [`CostFunction::is_linear`](crate::CostFunction::is_linear)),
    /// which are then not evaluated at all: their H_c = Σ 2JᵀJ, which H starts from, and b_c, with their
    /// gradient 2Jᵀr = H_c·x + b_c because r = J·x + r₀. None: assemble the constant blocks only (once
    /// per solve, to compute H_c and their gradient at the current point).
    ///
    /// `term_scale`: None, or a factor per term (by term index) that multiplies each residual block's
    /// contribution (for the covariance, which may rescale a term by its estimated noise).
    pub(crate) fn linearise(
        &self,
        pat: &Pattern,
        h: &mut [f64],
        g: &mut [f64],
        constant: Option<&ConstantPart>,
        term_scale: Option<&[f64]>,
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
            let scale = term_scale.map_or(1.0, |s| s[rb.term]);
            // Per residual: gradient weight 2ρ′ and curvature weight 2w.
            w.clear();
            wg.clear();
            for &ri in r.iter() {
                match &rb.loss {
                    Some(l) => {
                        let v = l.evaluate(ri * ri);
                        wg.push(2.0 * scale * v.d_rho * ri);
                        w.push(2.0 * scale * v.weight);
                    }
                    None => {
                        wg.push(2.0 * scale * ri);
                        w.push(2.0 * scale);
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

/// The constant blocks' part of the normal equations: the non-zeros of H_c (pattern position, row,
/// column, value; lower triangle) and b_c, so that their gradient is H_c·x + b_c.
pub(crate) struct ConstantPart {
    nz: Vec<(usize, usize, usize, f64)>,
    b: Vec<f64>,
}

impl ConstantPart {
    /// From the constant blocks' assembled H_c (`hc`, pattern order) and gradient `g` at `x`:
    /// b_c = g − H_c·x.
    pub(crate) fn new(pat: &Pattern, hc: &[f64], g: &[f64], x: &[f64]) -> Self {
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
