//! Inverse dynamics and the equations-of-motion residual in the skeleton's own generalised coordinates.
//!
//! The projected Newton–Euler (virtual-work) form: with J_v,i, J_ω,i the Jacobians of link i's COM
//! position and world angular velocity with respect to the coordinates,
//!
//! ```text
//! Q(q, q̇, q̈) = Σ_i J_v,iᵀ m_i (a_i − g) + J_ω,iᵀ (I_i α_i + ω_i × I_i ω_i)  =  M(q) q̈ + C(q, q̇) + G(q)
//! ```
//!
//! (I_i the world-frame inertia about the COM, g = (0, 0, −9.81)). It is Lagrange's equations for any
//! holonomic coordinates, constraint-solved joint angles included, because it only needs the map
//! q → link poses and its derivatives. The residual of one frame is
//!
//! ```text
//! r(q, q̇, q̈, τ, F) = M q̈ + C + G − B(q) τ − Σ_feet J_footᵀ F_foot
//! ```
//!
//! with B the motors' generalised-force map ([`crate::TorqueModel`]) and F the world-frame foot forces.
//! [`Dynamics::eom_jacobian`] gives r with its exact derivatives with respect to every argument.

use crate::kinematics::{link_kinematics, with_width, LinkKin};
use crate::model::{check, Dynamics, TorqueModel};
use crate::Result;

/// The EOM residual of one frame and its derivatives. Matrices are row-major with P rows (one per
/// generalised coordinate): `d_q[i * P + j] = ∂r_i/∂q_j`.
#[derive(Clone, Debug, PartialEq)]
pub struct EomJacobian {
    /// r (P), N·m or N per coordinate.
    pub residual: Vec<f64>,
    /// ∂r/∂q (P × P).
    pub d_q: Vec<f64>,
    /// ∂r/∂q̇ (P × P).
    pub d_dq: Vec<f64>,
    /// ∂r/∂q̈ = M(q) (P × P).
    pub d_ddq: Vec<f64>,
    /// ∂r/∂τ = −B(q) (P × K).
    pub d_tau: Vec<f64>,
    /// ∂r/∂F = −[J_foot,1ᵀ … J_foot,Fᵀ] (P × 3F), forces in foot order, (x, y, z) each.
    pub d_force: Vec<f64>,
}

/// Position and velocity of one foot with their derivatives. Matrices are row-major 3 × P.
#[derive(Clone, Debug, PartialEq)]
pub struct FootState {
    /// World position (m).
    pub position: [f64; 3],
    /// World velocity J q̇ (m/s).
    pub velocity: [f64; 3],
    /// J = ∂position/∂q = ∂velocity/∂q̇ (3 × P).
    pub jacobian: Vec<f64>,
    /// ∂velocity/∂q with q̇ held (3 × P).
    pub dvelocity_dq: Vec<f64>,
}

#[inline]
fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
#[inline]
fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}
#[inline]
fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}
#[inline]
fn scale(s: f64, a: [f64; 3]) -> [f64; 3] {
    [s * a[0], s * a[1], s * a[2]]
}
#[inline]
fn mv(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [dot(m[0], v), dot(m[1], v), dot(m[2], v)]
}
#[inline]
fn col<const N: usize>(r: &[[f64; N]; 3], s: usize) -> [f64; 3] {
    [r[0][s], r[1][s], r[2][s]]
}

/// World-frame inertia R diag(I) Rᵀ.
fn world_inertia(r: &[[f64; 3]; 3], i: [f64; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|a| std::array::from_fn(|b| (0..3).map(|k| r[a][k] * i[k] * r[b][k]).sum()))
}

/// A world torque applied to a link's rotational equation, with its derivative with respect to the
/// coordinates (sparse: `(coordinate, ∂n/∂q_j)`).
struct TorqueTerm {
    link: usize,
    n: [f64; 3],
    dn: Vec<(usize, [f64; 3])>,
}

impl Dynamics {
    fn check_args(&self, q: &[f64], dq: &[f64], ddq: &[f64]) -> Result<()> {
        let p = self.n_coords();
        check("q", q, p)?;
        check("dq", dq, p)?;
        check("ddq", ddq, p)
    }

    fn check_loads(&self, tau: &[f64], forces: &[f64]) -> Result<()> {
        check("tau", tau, self.n_torques())?;
        check("forces", forces, 3 * self.n_feet())
    }

    /// Generalised forces Q = M(q) q̈ + C(q, q̇) + G(q) that produce the motion (q, q̇, q̈).
    pub fn inverse_dynamics(&self, q: &[f64], dq: &[f64], ddq: &[f64]) -> Result<Vec<f64>> {
        self.check_args(q, dq, ddq)?;
        Ok(with_width!(self, N => self.eval::<N>(q, dq, ddq, &[], &[], false).0))
    }

    /// The mass matrix M(q) (P × P, row-major, symmetric positive semi-definite).
    pub fn mass_matrix(&self, q: &[f64]) -> Result<Vec<f64>> {
        let z = vec![0.0; self.n_coords()];
        self.check_args(q, &z, &z)?;
        Ok(with_width!(self, N => self.mass_only::<N>(q)))
    }

    /// Gravity G(q) = ∂E_p/∂q (P).
    pub fn gravity_forces(&self, q: &[f64]) -> Result<Vec<f64>> {
        let z = vec![0.0; self.n_coords()];
        self.inverse_dynamics(q, &z, &z)
    }

    /// Velocity product terms C(q, q̇) (Coriolis and centrifugal, P): Q − M q̈ − G at q̈ = 0.
    pub fn bias(&self, q: &[f64], dq: &[f64]) -> Result<Vec<f64>> {
        let z = vec![0.0; self.n_coords()];
        let qc = self.inverse_dynamics(q, dq, &z)?;
        let g = self.gravity_forces(q)?;
        Ok(qc.iter().zip(&g).map(|(a, b)| a - b).collect())
    }

    /// The motors' generalised-force map B(q) (P × K, row-major): Q_motors = B τ.
    pub fn motor_map(&self, q: &[f64]) -> Result<Vec<f64>> {
        let z = vec![0.0; self.n_coords()];
        self.check_args(q, &z, &z)?;
        let j = with_width!(self, N => self.eval::<N>(q, &z, &z, &vec![0.0; self.n_torques()], &vec![0.0; 3 * self.n_feet()], true).1);
        Ok(j.expect("asked for").d_tau.iter().map(|v| -v).collect())
    }

    /// The EOM residual r = M q̈ + C + G − B τ − Σ J_footᵀ F (P). `tau` has K entries (N·m), `forces` 3
    /// per foot (world x, y, z in N).
    pub fn eom_residual(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        tau: &[f64],
        forces: &[f64],
    ) -> Result<Vec<f64>> {
        self.check_args(q, dq, ddq)?;
        self.check_loads(tau, forces)?;
        Ok(with_width!(self, N => self.eval::<N>(q, dq, ddq, tau, forces, false).0))
    }

    /// The EOM residual with its exact derivatives with respect to q, q̇, q̈, τ and the foot forces.
    pub fn eom_jacobian(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        tau: &[f64],
        forces: &[f64],
    ) -> Result<EomJacobian> {
        self.check_args(q, dq, ddq)?;
        self.check_loads(tau, forces)?;
        let j = with_width!(self, N => self.eval::<N>(q, dq, ddq, tau, forces, true).1);
        Ok(j.expect("asked for"))
    }

    /// Position, velocity and Jacobians of every foot (errors if the skeleton has none).
    pub fn feet(&self, q: &[f64], dq: &[f64]) -> Result<Vec<FootState>> {
        self.require_feet()?;
        let z = vec![0.0; self.n_coords()];
        self.check_args(q, dq, &z)?;
        Ok(with_width!(self, N => self.feet_only::<N>(q, dq)))
    }

    fn feet_only<const N: usize>(&self, q: &[f64], dq: &[f64]) -> Vec<FootState> {
        let p = self.n_coords();
        let z = vec![0.0; p];
        let (_, pts, _) = link_kinematics::<N>(self, q, dq, &z, false);
        pts.iter()
            .zip(&self.skeleton.feet)
            .map(|(pk, ft)| {
                let mut jacobian = vec![0.0; 3 * p];
                let mut dvelocity_dq = vec![0.0; 3 * p];
                for &(j, s) in &self.paths[ft.link] {
                    for k in 0..3 {
                        jacobian[k * p + j] = pk.jp[k][s];
                        dvelocity_dq[k * p + j] = pk.dv[k][s];
                    }
                }
                FootState {
                    position: pk.p,
                    velocity: pk.v,
                    jacobian,
                    dvelocity_dq,
                }
            })
            .collect()
    }

    fn mass_only<const N: usize>(&self, q: &[f64]) -> Vec<f64> {
        let p = self.n_coords();
        let z = vec![0.0; p];
        let (kin, _, _) = link_kinematics::<N>(self, q, &z, &z, false);
        let mut m = vec![0.0; p * p];
        for (l, k) in kin.iter().enumerate() {
            let b = &self.bodies[l];
            let iw = world_inertia(&k.rot, b.inertia);
            let path = &self.paths[l];
            for &(i, s) in path {
                let (jvs, jws) = (col(&k.jv, s), col(&k.jw, s));
                for &(j, t) in path {
                    m[i * p + j] +=
                        b.mass * dot(jvs, col(&k.jv, t)) + dot(jws, mv(&iw, col(&k.jw, t)));
                }
            }
        }
        m
    }

    /// The motor torques as torque terms on links (residual sign: −B τ), with their q-derivatives.
    fn torque_terms<const N: usize>(
        &self,
        kin: &[LinkKin<N>],
        tau: &[f64],
    ) -> Vec<(usize, TorqueTerm)> {
        let mut out = Vec::with_capacity(2 * tau.len());
        for (k, d) in self.dofs.iter().enumerate() {
            let (kp, kc) = (&kin[d.parent], &kin[d.child]);
            let u = mv(&kp.rot, d.axis);
            // ∂u/∂q_j = J_ω,P[:, j] × u on the parent's path.
            let du: Vec<(usize, [f64; 3])> = self.paths[d.parent]
                .iter()
                .map(|&(j, s)| (j, cross(col(&kp.jw, s), u)))
                .collect();
            let t = tau[k];
            match self.torque_model {
                TorqueModel::Physical => {
                    out.push((
                        k,
                        TorqueTerm {
                            link: d.parent,
                            n: scale(-t, u),
                            dn: du.iter().map(|&(j, v)| (j, scale(-t, v))).collect(),
                        },
                    ));
                    out.push((
                        k,
                        TorqueTerm {
                            link: d.child,
                            n: scale(t, u),
                            dn: du.iter().map(|&(j, v)| (j, scale(t, v))).collect(),
                        },
                    ));
                }
                TorqueModel::PaperBodyFrame => {
                    // Power (R_p u)·ω_p − (R_c u)·ω_c in world angular velocities.
                    let up = mv(&kp.rot, u);
                    let uc = mv(&kc.rot, u);
                    let mut dp = Vec::new();
                    for (&(j, s), &(_, duj)) in self.paths[d.parent].iter().zip(&du) {
                        let v = add(cross(col(&kp.jw, s), up), mv(&kp.rot, duj));
                        dp.push((j, scale(-t, v)));
                    }
                    let mut dc: Vec<(usize, [f64; 3])> = self.paths[d.child]
                        .iter()
                        .map(|&(j, s)| (j, scale(t, cross(col(&kc.jw, s), uc))))
                        .collect();
                    for &(j, duj) in &du {
                        let v = scale(t, mv(&kc.rot, duj));
                        match dc.iter_mut().find(|e| e.0 == j) {
                            Some(e) => e.1 = add(e.1, v),
                            None => dc.push((j, v)),
                        }
                    }
                    out.push((
                        k,
                        TorqueTerm {
                            link: d.parent,
                            n: scale(-t, up),
                            dn: dp,
                        },
                    ));
                    out.push((
                        k,
                        TorqueTerm {
                            link: d.child,
                            n: scale(t, uc),
                            dn: dc,
                        },
                    ));
                }
            }
        }
        out
    }

    /// The torque direction of each DOF on (parent, child) for τ = 1 (residual sign), for ∂r/∂τ.
    fn torque_directions<const N: usize>(
        &self,
        kin: &[LinkKin<N>],
        k: usize,
    ) -> ([f64; 3], [f64; 3]) {
        let d = &self.dofs[k];
        let u = mv(&kin[d.parent].rot, d.axis);
        match self.torque_model {
            TorqueModel::Physical => (scale(-1.0, u), u),
            TorqueModel::PaperBodyFrame => (
                scale(-1.0, mv(&kin[d.parent].rot, u)),
                mv(&kin[d.child].rot, u),
            ),
        }
    }

    #[allow(clippy::too_many_arguments)]
    fn eval<const N: usize>(
        &self,
        q: &[f64],
        dq: &[f64],
        ddq: &[f64],
        tau: &[f64],
        forces: &[f64],
        jac: bool,
    ) -> (Vec<f64>, Option<EomJacobian>) {
        let p = self.n_coords();
        let (kin, pts, hess) = link_kinematics::<N>(self, q, dq, ddq, jac);
        let mut r = vec![0.0; p];
        let mut jm = jac.then(|| EomJacobian {
            residual: Vec::new(),
            d_q: vec![0.0; p * p],
            d_dq: vec![0.0; p * p],
            d_ddq: vec![0.0; p * p],
            d_tau: vec![0.0; p * tau.len()],
            d_force: vec![0.0; p * forces.len()],
        });
        let g = self.gravity;
        for (l, k) in kin.iter().enumerate() {
            let b = &self.bodies[l];
            let path = &self.paths[l];
            let iw = world_inertia(&k.rot, b.inertia);
            let f = scale(b.mass, [k.a[0], k.a[1], k.a[2] + g]);
            let iww = mv(&iw, k.w);
            let n = add(mv(&iw, k.al), cross(k.w, iww));
            for &(i, s) in path {
                r[i] += dot(col(&k.jv, s), f) + dot(col(&k.jw, s), n);
            }
            let (Some(jm), Some((lh, _))) = (jm.as_mut(), hess.as_ref()) else {
                continue;
            };
            let h = &lh[l];
            // Per column t: ∂n/∂q̇_t, ∂n/∂q_t.
            let mut dn_dqd = [[0.0; 3]; N];
            let mut dn_dq = [[0.0; 3]; N];
            for &(_, t) in path {
                let jwt = col(&k.jw, t);
                let dwt = col(&k.dw, t);
                dn_dqd[t] = add(
                    add(mv(&iw, add(col(&k.jw_dot, t), dwt)), cross(jwt, iww)),
                    cross(k.w, mv(&iw, jwt)),
                );
                // ∂I/∂q_t x = a_t × (I x) − I (a_t × x), a_t = J_ω[:, t].
                let di =
                    |x: [f64; 3]| add(cross(jwt, mv(&iw, x)), scale(-1.0, mv(&iw, cross(jwt, x))));
                dn_dq[t] = add(
                    add(di(k.al), mv(&iw, col(&k.dal, t))),
                    add(cross(dwt, iww), cross(k.w, add(di(k.w), mv(&iw, dwt)))),
                );
            }
            for &(i, s) in path {
                let (jvs, jws) = (col(&k.jv, s), col(&k.jw, s));
                let row = i * p;
                for &(j, t) in path {
                    let jvt = col(&k.jv, t);
                    jm.d_ddq[row + j] += b.mass * dot(jvs, jvt) + dot(jws, mv(&iw, col(&k.jw, t)));
                    jm.d_dq[row + j] +=
                        2.0 * b.mass * dot(jvs, col(&k.dv, t)) + dot(jws, dn_dqd[t]);
                    jm.d_q[row + j] += dot(h.hc[s][t], f)
                        + b.mass * dot(jvs, col(&k.da, t))
                        + dot(h.djw[s][t], n)
                        + dot(jws, dn_dq[t]);
                }
            }
        }
        // Motors (none for plain inverse dynamics, called with empty loads).
        let terms = if tau.is_empty() {
            Vec::new()
        } else {
            self.torque_terms(&kin, tau)
        };
        for (k, term) in terms {
            let lk = &kin[term.link];
            let path = &self.paths[term.link];
            for &(i, s) in path {
                r[i] += dot(col(&lk.jw, s), term.n);
            }
            let (Some(jm), Some((lh, _))) = (jm.as_mut(), hess.as_ref()) else {
                continue;
            };
            let h = &lh[term.link];
            for &(i, s) in path {
                let jws = col(&lk.jw, s);
                for &(j, t) in path {
                    jm.d_q[i * p + j] += dot(h.djw[s][t], term.n);
                }
                for &(j, dn) in &term.dn {
                    jm.d_q[i * p + j] += dot(jws, dn);
                }
            }
            let _ = k;
        }
        if let Some(jm) = jm.as_mut() {
            for k in 0..tau.len() {
                let (np, nc) = self.torque_directions(&kin, k);
                let d = self.dofs[k];
                for (link, n) in [(d.parent, np), (d.child, nc)] {
                    for &(i, s) in &self.paths[link] {
                        jm.d_tau[i * tau.len() + k] += dot(col(&kin[link].jw, s), n);
                    }
                }
            }
        }
        // Feet.
        let nf = forces.len();
        for (fi, (pk, ft)) in pts.iter().zip(&self.skeleton.feet).enumerate() {
            if forces.is_empty() {
                break;
            }
            let fv = [forces[3 * fi], forces[3 * fi + 1], forces[3 * fi + 2]];
            let path = &self.paths[ft.link];
            for &(i, s) in path {
                r[i] -= dot(col(&pk.jp, s), fv);
            }
            let (Some(jm), Some((_, ph))) = (jm.as_mut(), hess.as_ref()) else {
                continue;
            };
            let hp = &ph[fi];
            for &(i, s) in path {
                for c in 0..3 {
                    jm.d_force[i * nf + 3 * fi + c] = -pk.jp[c][s];
                }
                for &(j, t) in path {
                    jm.d_q[i * p + j] -= dot(hp[s][t], fv);
                }
            }
        }
        if let Some(jm) = jm.as_mut() {
            jm.residual = r.clone();
        }
        (r, jm)
    }
}
