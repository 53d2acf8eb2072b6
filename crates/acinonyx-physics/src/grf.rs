//! Ground reaction forces as non-negative coefficients of the friction pyramid's edges.
//!
//! The paper writes a foot's force as L = Dᵀ·GRFxy + [0, 0, GRFz] with D = {+x, +y, −x, −y},
//! GRFxy ≥ 0 and friction μ·GRFz ≥ Σ GRFxy. Its feasible set is the pyramid |Fx| + |Fy| ≤ μ Fz, whose
//! four edges are e_i = (μ d_i, 1). Writing F = m g · Σ_i λ_i e_i with λ_i ≥ 0 spans exactly that
//! pyramid, so friction needs no constraint: only the bounds λ_i ≥ 0. Fz = m g Σ λ_i, and with
//! GRFxy_i = μ λ_i m g the paper's variables are recovered.

/// Number of pyramid edges (the paper's four directions +x, +y, −x, −y).
pub const EDGES: usize = 4;

/// Horizontal directions of the edges, the paper's D.
pub const DIRECTIONS: [[f64; 2]; EDGES] = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]];

/// The edge vectors (μ d_i, 1), per unit of body weight.
pub fn edges(mu: f64) -> [[f64; 3]; EDGES] {
    DIRECTIONS.map(|d| [mu * d[0], mu * d[1], 1.0])
}

/// The force (in body weights) of edge coefficients `lambda`.
pub fn force(mu: f64, lambda: &[f64]) -> [f64; 3] {
    let e = edges(mu);
    let mut f = [0.0; 3];
    for (l, ei) in lambda.iter().zip(&e) {
        for c in 0..3 {
            f[c] += l * ei[c];
        }
    }
    f
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edge_coefficients_span_the_friction_pyramid() {
        let mu = 0.8;
        // Every non-negative combination lies inside |Fx| + |Fy| ≤ μ Fz.
        for l in [
            [0.1, 0.0, 0.3, 0.2],
            [1.0, 0.0, 0.0, 0.0],
            [0.2, 0.2, 0.2, 0.2],
        ] {
            let f = force(mu, &l);
            assert!(f[0].abs() + f[1].abs() <= mu * f[2] + 1e-12);
        }
        // A corner of the pyramid is reached.
        let f = force(mu, &[0.0, 1.0, 0.0, 0.0]);
        assert!((f[1] - mu).abs() < 1e-15 && (f[2] - 1.0).abs() < 1e-15);
    }
}
