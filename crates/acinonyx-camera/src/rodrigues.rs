//! Rodrigues rotation vectors (axis·angle, OpenCV `cv2.Rodrigues` convention) ↔ rotation matrices.

use crate::camera::Mat3;

/// Rotation matrix of a rotation vector: R = cos θ·I + (1 − cos θ)·k kᵀ + sin θ·`[k]×`.
pub fn rvec_to_matrix(r: [f64; 3]) -> Mat3 {
    let th = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    if th < 1e-12 {
        // first order: I + [r]×
        return [[1.0, -r[2], r[1]], [r[2], 1.0, -r[0]], [-r[1], r[0], 1.0]];
    }
    let k = [r[0] / th, r[1] / th, r[2] / th];
    let (s, c) = th.sin_cos();
    let v = 1.0 - c;
    [
        [
            c + v * k[0] * k[0],
            v * k[0] * k[1] - s * k[2],
            v * k[0] * k[2] + s * k[1],
        ],
        [
            v * k[1] * k[0] + s * k[2],
            c + v * k[1] * k[1],
            v * k[1] * k[2] - s * k[0],
        ],
        [
            v * k[2] * k[0] - s * k[1],
            v * k[2] * k[1] + s * k[0],
            c + v * k[2] * k[2],
        ],
    ]
}

/// Rotation vector of a rotation matrix (angle in [0, π]); R is assumed orthonormal.
pub fn matrix_to_rvec(m: &Mat3) -> [f64; 3] {
    // sin θ · k from the antisymmetric part, cos θ from the trace
    let v = [
        0.5 * (m[2][1] - m[1][2]),
        0.5 * (m[0][2] - m[2][0]),
        0.5 * (m[1][0] - m[0][1]),
    ];
    let s = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let c = ((m[0][0] + m[1][1] + m[2][2] - 1.0) * 0.5).clamp(-1.0, 1.0);
    let th = s.atan2(c);
    if c >= 0.0 {
        if s < 1e-15 {
            return v; // identity (θ ≈ s)
        }
        return v.map(|x| x * th / s);
    }
    // θ > π/2: the symmetric part (R + Rᵀ)/2 − c·I = (1 − c)·k kᵀ is well conditioned.
    let b: [[f64; 3]; 3] = std::array::from_fn(|i| {
        std::array::from_fn(|j| 0.5 * (m[i][j] + m[j][i]) - if i == j { c } else { 0.0 })
    });
    let col = (0..3)
        .max_by(|&i, &j| b[i][i].total_cmp(&b[j][j]))
        .unwrap_or(0);
    let norm = (b[col][col] * (1.0 - c)).sqrt();
    let mut k = [b[0][col] / norm, b[1][col] / norm, b[2][col] / norm];
    if k[0] * v[0] + k[1] * v[1] + k[2] * v[2] < 0.0 {
        k = k.map(|x| -x);
    }
    k.map(|x| x * th)
}
