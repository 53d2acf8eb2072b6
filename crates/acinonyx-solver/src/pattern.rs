//! The sparsity pattern of the normal matrix, its transpose and its symbolic Cholesky factorisation.

use crate::problem::Problem;
use faer::sparse::linalg::cholesky::{factorize_symbolic_cholesky, SymmetricOrdering};
use faer::sparse::{SymbolicSparseColMat, SymbolicSparseColMatRef};
use faer::Side;
use std::collections::BTreeSet;

pub(crate) struct Pattern {
    pub(crate) col_ptr: Vec<usize>,
    pub(crate) row_idx: Vec<usize>,
    pub(crate) start: Vec<Vec<(usize, Vec<usize>)>>,
    /// Per residual block, row-major over its blocks' pairs (a, b): index into `start[b]` of row block
    /// a, for a ≥ b.
    pub(crate) pair_start: Vec<Vec<Option<usize>>>,
}

/// The pattern's transpose (the upper triangle in CSC, rows sorted) as the damped solves use it: column
/// pointers and each entry's position in the lower triangle's value array.
pub(crate) struct Transposed {
    pub(crate) col_ptr: Vec<usize>,
    pub(crate) pos: Vec<usize>,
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

impl Problem {
    /// Sparsity pattern of the lower triangle at block level → scalar CSC, plus per block pair the
    /// position of each column's first row of that block.
    pub(crate) fn pattern(&self) -> Pattern {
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
}

/// The transposed pattern and the symbolic Cholesky factorisation of H (lower triangle `symbolic`,
/// pattern `pat`), computed once per solve. Frames are added in time order, so the natural order of a
/// block-banded matrix has no fill-in beyond the band and spares faer a permutation of H on every
/// refactorisation (its symbolic analysis in natural order reads the upper triangle: the transposed
/// pattern, same structure). AMD is kept when it fills much less (blocks added out of order, global
/// parameters).
pub(crate) fn analyse(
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
