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

/// [`rvec_to_matrix`] over generic scalars (dual numbers, for a rotation that is a variable). Below
/// θ = 1e−6 rad it is the second-order series I + [r]× + [r]×²/2, whose derivatives at r = 0 are exact
/// (the closed form divides by θ).
pub fn rvec_to_matrix_generic<T: num_dual::DualNum<Primitive = f64> + Copy>(
    r: [T; 3],
) -> [[T; 3]; 3] {
    let th2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
    let (a, b) = if th2.re() < 1e-12 {
        (T::one(), T::from(0.5))
    } else {
        let th = th2.sqrt();
        (th.sin() / th, (T::one() - th.cos()) / th2)
    };
    // R = I + a·[r]× + b·[r]×², [r]×² = r rᵀ − θ² I.
    let w = [
        [T::zero(), -r[2], r[1]],
        [r[2], T::zero(), -r[0]],
        [-r[1], r[0], T::zero()],
    ];
    std::array::from_fn(|i| {
        std::array::from_fn(|j| {
            let id = if i == j { T::one() } else { T::zero() };
            let w2 = r[i] * r[j] - if i == j { th2 } else { T::zero() };
            id + w[i][j] * a + w2 * b
        })
    })
}

#[cfg(test)]
mod generic_tests {
    use super::*;

    #[test]
    fn the_generic_map_equals_the_plain_one_and_is_smooth_at_zero() {
        for r in [[0.3, -1.2, 2.0], [1e-8, 0.0, -2e-8], [0.0; 3]] {
            let a = rvec_to_matrix(r);
            let b = rvec_to_matrix_generic(r);
            for i in 0..3 {
                for j in 0..3 {
                    assert!((a[i][j] - b[i][j]).abs() < 1e-14);
                }
            }
        }
        // dR/dr_z at 0 is [e_z]×.
        use num_dual::Dual64;
        let r = [
            Dual64::from(0.0),
            Dual64::from(0.0),
            Dual64::from(0.0).derivative(),
        ];
        let m = rvec_to_matrix_generic(r);
        assert_eq!((m[1][0].eps, m[0][1].eps, m[2][2].eps), (1.0, -1.0, 0.0));
        assert!(m[0][0].re.is_finite());
    }
}
