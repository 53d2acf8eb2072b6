//! One damped, bound-constrained step: the damped system's solve and the model's predicted decrease.

use crate::pattern::{Pattern, Transposed};
use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, MatMut, Par, Side};

/// Buffers of one damped solve: the entries of H it changed, the factor's values and faer's scratch.
pub(crate) struct StepWorkspace {
    /// (position, value) of the entries of H a damped solve changed, to restore them.
    saved: Vec<(usize, f64)>,
    l_values: Vec<f64>,
    scratch: MemBuffer,
}

impl StepWorkspace {
    pub(crate) fn new(llt: &faer::sparse::linalg::cholesky::SymbolicCholesky<usize>) -> Self {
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
pub(crate) struct DampedSystem<'a> {
    pub(crate) symbolic: SymbolicSparseColMatRef<'a, usize>,
    pub(crate) llt: &'a faer::sparse::linalg::cholesky::SymbolicCholesky<usize>,
    pub(crate) pat: &'a Pattern,
    pub(crate) upper: &'a Transposed,
    pub(crate) diag_pos: &'a [usize],
    pub(crate) g: &'a [f64],
    pub(crate) active: &'a [bool],
}

impl DampedSystem<'_> {
    /// The step of (H + λ·diag(H)) δ = −g with the held variables fixed; None if the factorisation
    /// fails or the step is not finite. The damped matrix is formed in `h` itself and `h` restored
    /// exactly afterwards (no copy of H per factorisation).
    pub(crate) fn solve(
        &self,
        ws: &mut StepWorkspace,
        lambda: f64,
        h: &mut [f64],
    ) -> Option<Vec<f64>> {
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

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The variables a projection clamped, as a list and a mask (buffers reused across iterations).
pub(crate) struct Clamped {
    list: Vec<usize>,
    mask: Vec<bool>,
}

impl Clamped {
    pub(crate) fn new(n: usize) -> Self {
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
pub(crate) fn predicted_decrease(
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pattern::analyse;
    use crate::test_costs::{Rosen, Target};
    use crate::Problem;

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
