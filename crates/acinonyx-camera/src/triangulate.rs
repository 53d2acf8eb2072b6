//! Linear (DLT) triangulation and the AcinoSet TRI baseline (fte-reference.md §7).
//!
//! Observations are undistorted to normalised camera coordinates (x, y) and triangulated with the
//! projection matrices P = [R | t]: each view contributes the rows x·P₃ − P₁ and y·P₃ − P₂ of A, and the
//! homogeneous point is the right singular vector of A for the smallest singular value. The SVD of A
//! (faer) is used rather than an eigen-decomposition of AᵀA: it does not square the condition number and
//! is what the reference (`np.linalg.svd`) does. Triangulation is not on the solver's hot path.

use crate::camera::{Camera, Extrinsics};
use faer::Mat;

/// DLT of one point from ≥ 2 views given in normalised camera coordinates. `None` with fewer than two
/// views, non-finite input, a failed SVD, a rank-deficient system (coincident rays: second-smallest
/// singular value ≤ 1e−10 × largest), or a solution at infinity (|w| ≤ 1e−12·|X|).
pub fn triangulate_normalised(views: &[(&Extrinsics, [f64; 2])]) -> Option<[f64; 3]> {
    if views.len() < 2 {
        return None;
    }
    let mut a = Mat::<f64>::zeros(2 * views.len(), 4);
    for (v, (ext, [x, y])) in views.iter().enumerate() {
        if !(x.is_finite() && y.is_finite()) {
            return None;
        }
        let p = |row: usize, col: usize| if col < 3 { ext.r[row][col] } else { ext.t[row] };
        for c in 0..4 {
            a[(2 * v, c)] = x * p(2, c) - p(0, c);
            a[(2 * v + 1, c)] = y * p(2, c) - p(1, c);
        }
    }
    let svd = a.thin_svd().ok()?;
    let s = svd.S().column_vector();
    let mut order = [0usize, 1, 2, 3];
    order.sort_by(|&i, &j| s[i].total_cmp(&s[j]));
    let k = order[0];
    // A second (near-)zero singular value: the rays coincide, the point is not determined.
    if s[order[1]].is_nan() || s[order[1]] <= 1e-10 * s[order[3]] {
        return None;
    }
    let vcol = svd.V().col(k);
    let (x, y, z, w) = (vcol[0], vcol[1], vcol[2], vcol[3]);
    let n = (x * x + y * y + z * z).sqrt();
    if w.is_nan() || w.abs() <= 1e-12 * n {
        return None;
    }
    let p = [x / w, y / w, z / w];
    p.iter().all(|c| c.is_finite()).then_some(p)
}

/// Multi-view DLT from pixel observations: undistort each with its camera, then
/// [`triangulate_normalised`]. `None` if fewer than two views, any undistortion fails, or the DLT fails.
pub fn triangulate_dlt(views: &[(&Camera, &Extrinsics, [f64; 2])]) -> Option<[f64; 3]> {
    if views.len() < 2 {
        return None;
    }
    let mut norm = Vec::with_capacity(views.len());
    for (cam, ext, uv) in views {
        norm.push((*ext, cam.undistort(*uv)?));
    }
    triangulate_normalised(&norm)
}

/// AcinoSet TRI baseline for one point: for each camera pair (i, (i+1) mod C) whose two observations are
/// both present (`Some`; apply the likelihood threshold before calling), two-view DLT; the result is the
/// mean over the successful pairs, `None` if there is none. With C = 2 the pair (0, 1) is counted twice,
/// exactly as the reference loop does (the mean is unaffected); with C = 1 there is no pair.
/// `obs[i]` belongs to `cams[i]`; mismatched lengths give `None`.
pub fn triangulate_pairwise(
    cams: &[(&Camera, &Extrinsics)],
    obs: &[Option<[f64; 2]>],
) -> Option<[f64; 3]> {
    let c = cams.len();
    if c < 2 || obs.len() != c {
        return None;
    }
    let mut sum = [0.0; 3];
    let mut n = 0usize;
    for i in 0..c {
        let j = (i + 1) % c;
        let (Some(oi), Some(oj)) = (obs[i], obs[j]) else {
            continue;
        };
        let views = [(cams[i].0, cams[i].1, oi), (cams[j].0, cams[j].1, oj)];
        if let Some(p) = triangulate_dlt(&views) {
            for k in 0..3 {
                sum[k] += p[k];
            }
            n += 1;
        }
    }
    (n > 0).then(|| sum.map(|s| s / n as f64))
}
