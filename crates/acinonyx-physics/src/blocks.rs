//! The physics residual blocks. Every block's Jacobian is exact (tests compare them with central
//! finite differences).

use crate::grf::{edges, EDGES};
use acinonyx_dynamics::{Dynamics, Stencil};
use acinonyx_model::Skeleton;
use acinonyx_solver::CostFunction;
use std::sync::Arc;

/// Equations of motion of frame n: residual `weight·r(q_n, q̇_n, q̈_n, m g τ, F)/(m g)` with q̇, q̈ from
/// the three frames of the stencil, τ in body weights and, for every foot in stance at n, the force
/// `m g Σ λ_i e_i` of its pyramid-edge coefficients ([`crate::grf`]). Parameter blocks: the three
/// frames' coordinates (oldest first), the frame's torques, then one edge-coefficient block per stance
/// foot in `stance_feet` order. Feet not listed carry no force (flight).
pub struct EomBlock {
    /// The dynamics (skeleton with inertias, motors, feet).
    pub dynamics: Arc<Dynamics>,
    /// Finite-difference stencil of the states.
    pub stencil: Stencil,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Weight on r/(m g): the paper's √10⁴ = 100.
    pub weight: f64,
    /// Friction coefficient of the pyramid.
    pub mu: f64,
    /// Feet in stance at this frame (indices into the skeleton's feet).
    pub stance_feet: Vec<usize>,
}

impl CostFunction for EomBlock {
    fn num_residuals(&self) -> usize {
        self.dynamics.n_coords()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let dy = &self.dynamics;
        let (p, k, nf) = (dy.n_coords(), dy.n_torques(), dy.n_feet());
        let bw = dy.body_weight();
        let [q, dq, ddq] = self
            .stencil
            .states([params[0], params[1], params[2]], self.fps);
        let tau: Vec<f64> = params[3].iter().map(|t| t * bw).collect();
        let mut forces = vec![0.0; 3 * nf];
        for (s, &foot) in self.stance_feet.iter().enumerate() {
            let f = crate::grf::force(self.mu, params[4 + s]);
            for c in 0..3 {
                forces[3 * foot + c] = f[c] * bw;
            }
        }
        let scale = self.weight / bw;
        match jac {
            None => match dy.eom_residual(&q, &dq, &ddq, &tau, &forces) {
                Ok(res) => {
                    for (o, v) in r.iter_mut().zip(res) {
                        *o = scale * v;
                    }
                }
                Err(_) => return false,
            },
            Some(j) => {
                let Ok(e) = dy.eom_jacobian(&q, &dq, &ddq, &tau, &forces) else {
                    return false;
                };
                for (o, v) in r.iter_mut().zip(&e.residual) {
                    *o = scale * v;
                }
                let w = self.stencil.window_jacobians(&e, self.fps);
                for b in 0..3 {
                    for (o, v) in j[b].iter_mut().zip(&w[b]) {
                        *o = scale * v;
                    }
                }
                for (o, v) in j[3].iter_mut().zip(&e.d_tau) {
                    *o = scale * bw * v;
                }
                let ed = edges(self.mu);
                for (s, &foot) in self.stance_feet.iter().enumerate() {
                    let jb = &mut j[4 + s];
                    for i in 0..p {
                        for (l, ei) in ed.iter().enumerate() {
                            let mut v = 0.0;
                            for c in 0..3 {
                                v += e.d_force[i * 3 * nf + 3 * foot + c] * ei[c];
                            }
                            jb[i * EDGES + l] = scale * bw * v;
                        }
                    }
                }
                let _ = k;
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

/// Joint-torque magnitude: residual `√weight·τ` (τ in body weights; the paper's Σ Tc² at weight 1).
/// Parameter block: one frame's torques. Linear.
pub struct TorqueBlock {
    /// Number of torques.
    pub n: usize,
    /// √weight.
    pub sqrt_weight: f64,
}

impl CostFunction for TorqueBlock {
    fn num_residuals(&self) -> usize {
        self.n
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        for (o, t) in r.iter_mut().zip(params[0]) {
            *o = self.sqrt_weight * t;
        }
        if let Some(j) = jac {
            j[0].fill(0.0);
            for i in 0..self.n {
                j[0][i * self.n + i] = self.sqrt_weight;
            }
        }
        r.iter().all(|v| v.is_finite())
    }
    fn is_linear(&self) -> bool {
        true
    }
}

/// Marker smoothness over three consecutive frames: residual `√weight·fps²·(p_{n+2} − 2p_{n+1} + p_n)`
/// for every marker and axis (m/s² scaled), so that the block's cost is the paper's
/// `0.1·fps⁻²·‖fps²Δ²p‖²` with weight 0.1·fps⁻². Parameter blocks: the three frames' coordinates.
pub struct SmoothnessBlock {
    /// The skeleton (its markers).
    pub skeleton: Arc<Skeleton>,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Weight of ‖fps²Δ²p‖² (the paper: 0.1·fps⁻²).
    pub weight: f64,
}

impl CostFunction for SmoothnessBlock {
    fn num_residuals(&self) -> usize {
        3 * self.skeleton.n_markers()
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let sk = &self.skeleton;
        let (l, p) = (sk.n_markers(), sk.n_coords());
        let s = self.weight.sqrt() * self.fps * self.fps;
        let c = [s, -2.0 * s, s];
        r.fill(0.0);
        match jac {
            None => {
                for b in 0..3 {
                    let m: Vec<[f64; 3]> = sk.markers(params[b]);
                    for (i, mp) in m.iter().enumerate() {
                        for a in 0..3 {
                            r[3 * i + a] += c[b] * mp[a];
                        }
                    }
                }
            }
            Some(j) => {
                let mut pos = vec![[0.0; 3]; l];
                let mut fk = vec![0.0; 3 * l * p];
                for b in 0..3 {
                    sk.markers_with_jacobian(params[b], &mut pos, &mut fk);
                    for (i, mp) in pos.iter().enumerate() {
                        for a in 0..3 {
                            r[3 * i + a] += c[b] * mp[a];
                        }
                    }
                    for (o, v) in j[b].iter_mut().zip(&fk) {
                        *o = c[b] * v;
                    }
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

// The stance inequalities below are written with a slack: an inequality lo ≤ g(x) ≤ hi becomes the
// residual weight·(g(x) − s) with s its own parameter block, bounded to [lo, hi]. Minimised over s this is
// weight·dist(g, [lo, hi]), the one-sided quadratic penalty; but the residual is smooth in (x, s) and the
// kink of the penalty is left to the solver's bounds (its active set), so the Gauss–Newton model stays
// exact across the boundary. See `slack_start` for the slack's starting value.

/// The slack's starting value for a constraint value g: g clamped to [lo, hi] (where the residual, and so
/// the penalty, starts at weight·dist(g, [lo, hi])).
pub fn slack_start(g: f64, lo: f64, hi: f64) -> f64 {
    g.clamp(lo, hi)
}

/// In stance: the foot within a band of the ground, |z − ground| ≤ band, as the residual
/// `weight·(z − ground − s)` with the slack s ∈ [−band, band]. Parameter blocks: the frame's coordinates
/// and the slack (1).
pub struct FootBandBlock {
    /// The dynamics (its feet).
    pub dynamics: Arc<Dynamics>,
    /// Foot index.
    pub foot: usize,
    /// Ground height (world z, m).
    pub ground: f64,
    /// Penalty weight (per metre of violation).
    pub weight: f64,
}

impl FootBandBlock {
    /// The constraint value z − ground at coordinates q.
    pub fn height(&self, q: &[f64]) -> Option<f64> {
        let feet = self.dynamics.feet(q, &vec![0.0; q.len()]).ok()?;
        Some(feet[self.foot].position[2] - self.ground)
    }
}

impl CostFunction for FootBandBlock {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let q = params[0];
        let p = q.len();
        let Ok(feet) = self.dynamics.feet(q, &vec![0.0; p]) else {
            return false;
        };
        let f = &feet[self.foot];
        r[0] = self.weight * (f.position[2] - self.ground - params[1][0]);
        if let Some(j) = jac {
            for c in 0..p {
                j[0][c] = self.weight * f.jacobian[2 * p + c];
            }
            j[1][0] = -self.weight;
        }
        r[0].is_finite()
    }
}

/// In stance: no slip, the foot's horizontal speed (L∞, as the paper's γ ≥ D_i·v_xy) at most a limit,
/// as the residuals `weight·(v_x − s_x)`, `weight·(v_y − s_y)` with v = J_foot(q_n) q̇_n,
/// q̇_n = (q_{n+1} − q_{n−1})·fps/2, and the slacks s ∈ [−max, max]². Parameter blocks: frames n−1, n,
/// n+1 and the slacks (2).
pub struct NoSlipBlock {
    /// The dynamics (its feet).
    pub dynamics: Arc<Dynamics>,
    /// Foot index.
    pub foot: usize,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Penalty weight (per m/s of violation).
    pub weight: f64,
}

impl NoSlipBlock {
    /// The constraint values (v_x, v_y) at frames n−1, n, n+1.
    pub fn velocity(&self, q: [&[f64]; 3]) -> Option<[f64; 2]> {
        let h = 0.5 * self.fps;
        let dq: Vec<f64> = (0..q[1].len()).map(|i| h * (q[2][i] - q[0][i])).collect();
        let feet = self.dynamics.feet(q[1], &dq).ok()?;
        Some([feet[self.foot].velocity[0], feet[self.foot].velocity[1]])
    }
}

impl CostFunction for NoSlipBlock {
    fn num_residuals(&self) -> usize {
        2
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let q = params[1];
        let p = q.len();
        let h = 0.5 * self.fps;
        let dq: Vec<f64> = (0..p).map(|i| h * (params[2][i] - params[0][i])).collect();
        let Ok(feet) = self.dynamics.feet(q, &dq) else {
            return false;
        };
        let f = &feet[self.foot];
        let mut jac = jac;
        if let Some(j) = jac.as_deref_mut() {
            for b in j.iter_mut() {
                b.fill(0.0);
            }
        }
        let w = self.weight;
        for a in 0..2 {
            r[a] = w * (f.velocity[a] - params[3][a]);
            if let Some(j) = jac.as_deref_mut() {
                for c in 0..p {
                    let jv = f.jacobian[a * p + c];
                    j[0][a * p + c] = -w * h * jv;
                    j[1][a * p + c] = w * f.dvelocity_dq[a * p + c];
                    j[2][a * p + c] = w * h * jv;
                }
                j[3][a * 2 + a] = -w;
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}

/// The vertical limit Fz ≤ max body weights of one foot at one frame, Fz = Σ λ_i, as the residual
/// `weight·(Σλ − s)` with the slack s ∈ [0, max]. Parameter blocks: the foot's edge coefficients and the
/// slack (1).
pub struct GrfLimitBlock {
    /// Penalty weight (per body weight of violation).
    pub weight: f64,
}

impl CostFunction for GrfLimitBlock {
    fn num_residuals(&self) -> usize {
        1
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let fz: f64 = params[0].iter().sum();
        r[0] = self.weight * (fz - params[1][0]);
        if let Some(j) = jac {
            j[0].fill(self.weight);
            j[1][0] = -self.weight;
        }
        r[0].is_finite()
    }
}

/// The link centres of mass as the markers of a skeleton (one per link, `com_<link>`), so that the
/// model's analytic marker Jacobians give the COM's Jacobian; with the link masses.
#[derive(Clone, Debug)]
pub struct ComPoints {
    /// The skeleton whose markers are the link centres of mass.
    pub skeleton: Skeleton,
    /// Mass of each link (kg).
    pub masses: Vec<f64>,
    /// Total mass (kg).
    pub total: f64,
}

impl ComPoints {
    /// The COM points of `dynamics`' skeleton.
    pub fn new(dynamics: &Dynamics) -> crate::Result<Self> {
        let sk = dynamics.skeleton();
        let mut spec = sk.spec.clone();
        spec.markers = sk
            .links
            .iter()
            .map(|l| acinonyx_model::MarkerSpec {
                name: format!("com_{}", l.name),
                link: l.name.clone(),
                offset: l.com,
                sigma_px: 1.0,
            })
            .collect();
        let skeleton = Skeleton::from_spec(spec, "the link centres of mass")
            .map_err(|e| crate::PhysicsError::Invalid(e.to_string()))?;
        let masses: Vec<f64> = sk.links.iter().map(|l| l.mass.unwrap_or(0.0)).collect();
        Ok(ComPoints {
            skeleton,
            total: dynamics.total_mass(),
            masses,
        })
    }

    /// The COM (m) and, with `jac`, its 3 × P Jacobian (row-major).
    pub fn com(&self, q: &[f64], jac: Option<&mut [f64]>) -> [f64; 3] {
        let (l, p) = (self.skeleton.n_markers(), self.skeleton.n_coords());
        let mut c = [0.0; 3];
        match jac {
            None => {
                for (pt, m) in self.skeleton.markers(q).iter().zip(&self.masses) {
                    for k in 0..3 {
                        c[k] += m * pt[k] / self.total;
                    }
                }
            }
            Some(j) => {
                let mut pos = vec![[0.0; 3]; l];
                let mut fk = vec![0.0; 3 * l * p];
                self.skeleton.markers_with_jacobian(q, &mut pos, &mut fk);
                j.fill(0.0);
                for (i, (pt, m)) in pos.iter().zip(&self.masses).enumerate() {
                    let w = m / self.total;
                    for k in 0..3 {
                        c[k] += w * pt[k];
                        let row = &fk[(3 * i + k) * p..(3 * i + k + 1) * p];
                        for (o, v) in j[k * p..(k + 1) * p].iter_mut().zip(row) {
                            *o += w * v;
                        }
                    }
                }
            }
        }
        c
    }
}

/// Newton's second law of the whole body at frame n, with the COM acceleration as the central
/// difference of the COM positions of frames n−1, n, n+1 (the discrete law the outputs are checked
/// against): residual `weight·(m·fps²·Δ²c − Σ F − m g)/(m g)` (3). The EOM's translation rows say the
/// same with the acceleration from the coordinates' differences, which differs from Δ²c by terms of
/// order (h·ω)² in fast rotations. Parameter blocks: the three frames' coordinates, then one
/// edge-coefficient block per stance foot.
pub struct NewtonBlock {
    /// The link centres of mass.
    pub com: Arc<ComPoints>,
    /// Gravity (m/s²).
    pub gravity: f64,
    /// Frame rate (Hz).
    pub fps: f64,
    /// Weight on the residual in body weights (the EOM's 100).
    pub weight: f64,
    /// Friction coefficient of the pyramid.
    pub mu: f64,
    /// Number of stance feet (edge-coefficient blocks after the three frames).
    pub n_stance: usize,
}

impl CostFunction for NewtonBlock {
    fn num_residuals(&self) -> usize {
        3
    }
    fn evaluate(&self, params: &[&[f64]], r: &mut [f64], jac: Option<&mut [Vec<f64>]>) -> bool {
        let p = params[0].len();
        let h2 = self.fps * self.fps;
        let coef = [1.0, -2.0, 1.0];
        // In body weights: m·a/(m g) = a/g.
        let s = self.weight * h2 / self.gravity;
        let mut f = [0.0; 3];
        for b in 0..self.n_stance {
            let fb = crate::grf::force(self.mu, params[3 + b]);
            for k in 0..3 {
                f[k] += fb[k];
            }
        }
        r[0] = 0.0;
        r[1] = 0.0;
        r[2] = self.weight;
        for k in 0..3 {
            r[k] -= self.weight * f[k];
        }
        match jac {
            None => {
                for b in 0..3 {
                    let c = self.com.com(params[b], None);
                    for k in 0..3 {
                        r[k] += s * coef[b] * c[k];
                    }
                }
            }
            Some(j) => {
                let mut jc = vec![0.0; 3 * p];
                for b in 0..3 {
                    let c = self.com.com(params[b], Some(&mut jc));
                    for k in 0..3 {
                        r[k] += s * coef[b] * c[k];
                    }
                    for (o, v) in j[b].iter_mut().zip(&jc) {
                        *o = s * coef[b] * v;
                    }
                }
                let ed = edges(self.mu);
                for b in 0..self.n_stance {
                    for k in 0..3 {
                        for (l, e) in ed.iter().enumerate() {
                            j[3 + b][k * EDGES + l] = -self.weight * e[k];
                        }
                    }
                }
            }
        }
        r.iter().all(|v| v.is_finite())
    }
}
