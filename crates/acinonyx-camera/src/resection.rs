//! Camera resection by the direct linear transform: a pinhole camera (K, R, t) from pairs of world
//! points and their pixels, the start of a calibration fit.
//!
//! The points are normalised (Hartley: centroid at the origin, mean distance √3 in the world, √2 in the
//! image), each pair gives two rows of A p = 0 for the 12 entries of P = [M | p₄], and P is the right
//! singular vector of A for the smallest singular value (faer's SVD). P is then split as K[R | t]:
//! K Kᵀ = M Mᵀ (K upper triangular with a positive diagonal, a Cholesky factor of the flipped matrix),
//! R = K⁻¹M, t = K⁻¹p₄, with the sign of P chosen so that det M > 0 (then the points lie in front of the
//! camera). Lens distortion is not modelled; the skew the DLT finds is reported and left to the caller.

use crate::camera::Mat3;
use faer::Mat;

/// A pinhole camera from [`dlt_resection`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Resection {
    /// Intrinsic matrix (upper triangular, K[2][2] = 1; K[0][1] is the DLT's skew).
    pub k: Mat3,
    /// World → camera rotation, orthonormal with det +1.
    pub r: Mat3,
    /// World → camera translation (the world's units).
    pub t: [f64; 3],
}

fn det3(m: &Mat3) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Similarity normalisation of `D`-dimensional points: (scale, centroid) so that (x − c)·s has mean
/// distance √D from the origin; `None` if the points coincide.
fn normalisation<const D: usize>(
    points: impl Iterator<Item = [f64; D]> + Clone,
) -> Option<(f64, [f64; D])> {
    let n = points.clone().count() as f64;
    let mut c = [0.0; D];
    for p in points.clone() {
        for k in 0..D {
            c[k] += p[k] / n;
        }
    }
    let mean = points
        .map(|p| (0..D).map(|k| (p[k] - c[k]).powi(2)).sum::<f64>().sqrt())
        .sum::<f64>()
        / n;
    (mean > 0.0 && mean.is_finite()).then(|| ((D as f64).sqrt() / mean, c))
}

/// The DLT camera of ≥ 6 world–pixel pairs in general position (not all on one plane). `None` with fewer
/// pairs, non-finite input, a degenerate configuration (the two smallest singular values of A within
/// 1e−12 of each other relative to the largest, or M singular) or a failed SVD.
pub fn dlt_resection(pairs: &[([f64; 3], [f64; 2])]) -> Option<Resection> {
    if pairs.len() < 6
        || pairs
            .iter()
            .any(|(x, u)| x.iter().chain(u).any(|v| !v.is_finite()))
    {
        return None;
    }
    let (sx, cx) = normalisation(pairs.iter().map(|p| p.0))?;
    let (su, cu) = normalisation(pairs.iter().map(|p| p.1))?;
    let mut a = Mat::<f64>::zeros(2 * pairs.len(), 12);
    for (i, (x, u)) in pairs.iter().enumerate() {
        let xh = [
            (x[0] - cx[0]) * sx,
            (x[1] - cx[1]) * sx,
            (x[2] - cx[2]) * sx,
            1.0,
        ];
        let uh = [(u[0] - cu[0]) * su, (u[1] - cu[1]) * su];
        for c in 0..4 {
            // u·(P₃·X) − P₁·X = 0 and v·(P₃·X) − P₂·X = 0.
            a[(2 * i, c)] = -xh[c];
            a[(2 * i, 8 + c)] = uh[0] * xh[c];
            a[(2 * i + 1, 4 + c)] = -xh[c];
            a[(2 * i + 1, 8 + c)] = uh[1] * xh[c];
        }
    }
    let svd = a.thin_svd().ok()?;
    let s = svd.S().column_vector();
    let mut order: Vec<usize> = (0..12).collect();
    order.sort_by(|&i, &j| s[i].total_cmp(&s[j]));
    if s[order[1]].is_nan() || s[order[1]] <= 1e-12 * s[order[11]] {
        return None;
    }
    let v = svd.V().col(order[0]);
    let pn: [[f64; 4]; 3] = std::array::from_fn(|r| std::array::from_fn(|c| v[4 * r + c]));
    // Undo the normalisations: P = T_u⁻¹ · Pn · T_x.
    let tx: [[f64; 4]; 4] = [
        [sx, 0.0, 0.0, -sx * cx[0]],
        [0.0, sx, 0.0, -sx * cx[1]],
        [0.0, 0.0, sx, -sx * cx[2]],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let tu_inv: Mat3 = [
        [1.0 / su, 0.0, cu[0]],
        [0.0, 1.0 / su, cu[1]],
        [0.0, 0.0, 1.0],
    ];
    let mut pt = [[0.0; 4]; 3];
    for r in 0..3 {
        for c in 0..4 {
            pt[r][c] = (0..4).map(|k| pn[r][k] * tx[k][c]).sum();
        }
    }
    let mut p = [[0.0; 4]; 3];
    for r in 0..3 {
        for c in 0..4 {
            p[r][c] = (0..3).map(|k| tu_inv[r][k] * pt[k][c]).sum();
        }
    }
    let mut m: Mat3 = std::array::from_fn(|r| [p[r][0], p[r][1], p[r][2]]);
    let mut p4 = [p[0][3], p[1][3], p[2][3]];
    let d = det3(&m);
    if d == 0.0 || !d.is_finite() {
        return None;
    }
    if d < 0.0 {
        m = m.map(|row| row.map(|x| -x));
        p4 = p4.map(|x| -x);
    }
    // K Kᵀ = M Mᵀ = A. With J the flip, J A J = L Lᵀ (Cholesky, L lower) and K = J L J.
    let aa: Mat3 =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| m[i][k] * m[j][k]).sum()));
    let f: Mat3 = std::array::from_fn(|i| std::array::from_fn(|j| aa[2 - i][2 - j]));
    let mut l = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..=i {
            let s: f64 = f[i][j] - (0..j).map(|k| l[i][k] * l[j][k]).sum::<f64>();
            if i == j {
                if s.is_nan() || s <= 0.0 {
                    return None;
                }
                l[i][i] = s.sqrt();
            } else {
                l[i][j] = s / l[j][j];
            }
        }
    }
    let mut k: Mat3 = std::array::from_fn(|i| std::array::from_fn(|j| l[2 - i][2 - j]));
    let scale = k[2][2];
    k = k.map(|row| row.map(|x| x / scale));
    // K⁻¹ of the upper-triangular K (unit K[2][2]).
    let ki: Mat3 = [
        [
            1.0 / k[0][0],
            -k[0][1] / (k[0][0] * k[1][1]),
            (k[0][1] * k[1][2] - k[0][2] * k[1][1]) / (k[0][0] * k[1][1]),
        ],
        [0.0, 1.0 / k[1][1], -k[1][2] / k[1][1]],
        [0.0, 0.0, 1.0],
    ];
    let mm: Mat3 = m.map(|row| row.map(|x| x / scale));
    let r: Mat3 =
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|q| ki[i][q] * mm[q][j]).sum()));
    let t: [f64; 3] = std::array::from_fn(|i| (0..3).map(|q| ki[i][q] * p4[q] / scale).sum());
    let r = nearest_rotation(&r)?;
    let all = k.iter().flatten().chain(r.iter().flatten()).chain(&t);
    all.into_iter()
        .all(|x| x.is_finite())
        .then_some(Resection { k, r, t })
}

/// The rotation nearest to `m` in the Frobenius norm (U Vᵀ of its SVD, det +1).
fn nearest_rotation(m: &Mat3) -> Option<Mat3> {
    let a = Mat::<f64>::from_fn(3, 3, |i, j| m[i][j]);
    let svd = a.thin_svd().ok()?;
    let (u, v) = (svd.U(), svd.V());
    let mut r: Mat3 = std::array::from_fn(|i| {
        std::array::from_fn(|j| (0..3).map(|k| u[(i, k)] * v[(j, k)]).sum())
    });
    if det3(&r) < 0.0 {
        let s = svd.S().column_vector();
        let kmin = (0..3).min_by(|&i, &j| s[i].total_cmp(&s[j])).unwrap_or(2);
        r = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                (0..3)
                    .map(|k| u[(i, k)] * v[(j, k)] * if k == kmin { -1.0 } else { 1.0 })
                    .sum()
            })
        });
    }
    Some(r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rodrigues::rvec_to_matrix;

    fn project(k: &Mat3, r: &Mat3, t: &[f64; 3], x: [f64; 3]) -> [f64; 2] {
        let xc: [f64; 3] =
            std::array::from_fn(|i| (0..3).map(|j| r[i][j] * x[j]).sum::<f64>() + t[i]);
        [
            k[0][0] * xc[0] / xc[2] + k[0][1] * xc[1] / xc[2] + k[0][2],
            k[1][1] * xc[1] / xc[2] + k[1][2],
        ]
    }

    #[test]
    fn recovers_a_pinhole_camera_from_exact_pixels() {
        let k = [[1100.0, 0.0, 630.0], [0.0, 1080.0, 290.0], [0.0, 0.0, 1.0]];
        let r = rvec_to_matrix([1.9, -0.4, 0.3]);
        let t = [0.8, 0.3, 5.0];
        // A slab of points a running animal spans: 3 m long, 0.6 m high, 0.4 m deep.
        let pairs: Vec<_> = (0..60)
            .map(|i| {
                let f = i as f64;
                let x = [
                    3.0 * (f * 0.37).sin(),
                    0.2 * (f * 1.3).cos(),
                    0.3 + 0.3 * (f * 0.71).sin(),
                ];
                (x, project(&k, &r, &t, x))
            })
            .collect();
        let c = dlt_resection(&pairs).unwrap();
        for i in 0..3 {
            for j in 0..3 {
                assert!((c.k[i][j] - k[i][j]).abs() < 1e-6, "K {:?}", c.k);
                assert!((c.r[i][j] - r[i][j]).abs() < 1e-9, "R {:?}", c.r);
            }
            assert!((c.t[i] - t[i]).abs() < 1e-8, "t {:?}", c.t);
        }
    }

    #[test]
    fn degenerate_input_is_none() {
        let x = ([1.0, 2.0, 3.0], [10.0, 20.0]);
        assert!(dlt_resection(&[x; 5]).is_none());
        assert!(dlt_resection(&[x; 10]).is_none());
        let mut v: Vec<_> = (0..8)
            .map(|i| {
                (
                    [i as f64, (i * i) as f64, 1.0 + i as f64 * 0.1],
                    [i as f64, 2.0 * i as f64],
                )
            })
            .collect();
        v[3].1[0] = f64::NAN;
        assert!(dlt_resection(&v).is_none());
    }
}
