//! Robust losses ρ(s), applied to each scalar residual of a residual block.

/// Value of a loss at `s = r²`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LossValue {
    /// ρ(s).
    pub rho: f64,
    /// ρ′(s), exact (used for the gradient).
    pub d_rho: f64,
    /// A non-negative curvature weight for the Gauss–Newton model (ρ′(s) where that is positive and
    /// well-behaved).
    pub weight: f64,
}

/// A robust loss applied to each scalar residual.
pub trait LossFunction: Send + Sync {
    /// Loss at `s = r²`.
    fn evaluate(&self, s: f64) -> LossValue;
}

/// AcinoSet's redescending loss (fte-reference.md §4.3) in units of the residual: a sigmoid blend of a
/// quadratic (to ≈a), a linear part (to ≈b), a taper, and the constant plateau `ab − a²/2 + a(c−b)/2`.
/// Its quirks are kept on purpose so objectives compare with the reference: ρ(0) ≈ −0.2141 and a cusp at 0.
///
/// The loss is evaluated for every scalar residual at every iteration, so its constants (e^a, e^b,
/// e^c and the curvature weight near 0) are computed once, in [`RedescendingLoss::new`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RedescendingLoss {
    /// End of the quadratic part.
    a: f64,
    /// End of the linear part.
    b: f64,
    /// Start of the plateau.
    c: f64,
    /// e^a, e^b, e^c.
    exp_k: [f64; 3],
    /// The curvature weight used below e = 0.5 (ρ_e′(0.5), floored at 0).
    weight_near_zero: f64,
}

impl Default for RedescendingLoss {
    fn default() -> Self {
        RedescendingLoss::new(3.0, 10.0, 20.0)
    }
}

impl RedescendingLoss {
    /// The loss with its quadratic part ending at ≈`a`, its linear part at ≈`b` and its plateau from
    /// ≈`c` (residual units; AcinoSet's 3, 10, 20).
    pub fn new(a: f64, b: f64, c: f64) -> Self {
        let mut l = RedescendingLoss {
            a,
            b,
            c,
            exp_k: [a.exp(), b.exp(), c.exp()],
            weight_near_zero: 0.0,
        };
        l.weight_near_zero = l.rho_e(0.5).1.max(0.0);
        l
    }

    /// ρ(e) and dρ/de for e = |r| ≥ 0.
    pub fn rho_e(&self, e: f64) -> (f64, f64) {
        let (a, b, c) = (self.a, self.b, self.c);
        // S(e − k) = 1/(1 + e^{k−e}) = 1/(1 + e^k·e^{−e}); one exponential serves all three sigmoids.
        let x = (-e).exp();
        let sig = |exp_k: f64| {
            let z = exp_k * x;
            if z.is_finite() {
                1.0 / (1.0 + z)
            } else {
                0.0
            }
        };
        let [ea, eb, ec] = self.exp_k;
        let (sa, sb, sc) = (sig(ea), sig(eb), sig(ec));
        let (dsa, dsb, dsc) = (sa * (1.0 - sa), sb * (1.0 - sb), sc * (1.0 - sc));
        let quad = e * e / 2.0;
        let lin = a * e - a * a / 2.0;
        let u = (c - e) / (c - b);
        let taper = a * b - a * a / 2.0 + 0.5 * a * (c - b) * (1.0 - u * u);
        let plateau = a * b - a * a / 2.0 + 0.5 * a * (c - b);
        let rho = (1.0 - sa) * quad + (sa - sb) * lin + (sb - sc) * taper + sc * plateau;
        let d_taper = a * u; // d/de of ½a(c−b)(1 − u²) with du/de = −1/(c−b)
        let d = -dsa * quad
            + (1.0 - sa) * e
            + (dsa - dsb) * lin
            + (sa - sb) * a
            + (dsb - dsc) * taper
            + (sb - sc) * d_taper
            + dsc * plateau;
        (rho, d)
    }
    /// ρ(0): the constant every residual contributes at least (≈ −0.2141 for the default constants).
    pub fn rho_zero(&self) -> f64 {
        self.rho_e(0.0).0
    }
}

impl LossFunction for RedescendingLoss {
    fn evaluate(&self, s: f64) -> LossValue {
        let e = s.max(0.0).sqrt();
        let (rho, de) = self.rho_e(e);
        // ρ(s) = ρ_e(√s): ρ′(s) = ρ_e′(e)/(2e). Near 0 the cusp makes this unbounded; the gradient uses
        // ρ_e′(e)·sign(r) (bounded), the curvature weight uses the value at e = 0.5 for smaller e.
        let d_rho = if e > 1e-12 { de / (2.0 * e) } else { 0.0 };
        let weight = if e >= 0.5 {
            d_rho.max(0.0)
        } else {
            self.weight_near_zero
        };
        LossValue { rho, d_rho, weight }
    }
}

/// Plain least squares with a Cauchy loss `ρ(s) = k² ln(1 + s/k²)` (Ceres' CauchyLoss scaled to ρ(s) ≈ s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CauchyLoss {
    /// Scale k (residual units).
    pub scale: f64,
}

impl LossFunction for CauchyLoss {
    fn evaluate(&self, s: f64) -> LossValue {
        let k2 = self.scale * self.scale;
        let d = 1.0 / (1.0 + s / k2);
        LossValue {
            rho: k2 * (1.0 + s / k2).ln(),
            d_rho: d,
            weight: d,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn redescending_loss_matches_reference_table() {
        let l = RedescendingLoss::default();
        let table = [
            (0.0, -0.2141),
            (0.5, -0.1131),
            (1.0, 0.2601),
            (2.0, 1.862),
            (3.0, 4.493),
            (5.0, 10.713),
            (10.0, 25.523),
            (15.0, 36.801),
            (20.0, 40.5007),
            (25.0, 40.4749),
            (50.0, 40.500),
        ];
        for (e, want) in table {
            let got = l.rho_e(e).0;
            assert!(
                (got - want).abs() < 6e-4,
                "ρ({e}) = {got}, reference {want}"
            );
        }
        // Derivative against finite differences, and the loss interface against ρ_e.
        for e in [0.3, 1.0, 2.9, 7.0, 12.0, 19.0, 30.0] {
            let h = 1e-6;
            let fd = (l.rho_e(e + h).0 - l.rho_e(e - h).0) / (2.0 * h);
            assert!((fd - l.rho_e(e).1).abs() < 1e-7);
            let v = l.evaluate(e * e);
            assert!((v.rho - l.rho_e(e).0).abs() < 1e-15);
            let fds = (l.evaluate(e * e + h).rho - l.evaluate(e * e - h).rho) / (2.0 * h);
            assert!((fds - v.d_rho).abs() < 1e-6);
            assert!(v.weight >= 0.0);
        }
    }
}
