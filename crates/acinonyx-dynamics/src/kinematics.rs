//! Link kinematics for the dynamics, from the skeleton's own forward kinematics evaluated in two kinds of
//! dual numbers (so any skeleton file works, whatever its joints):
//!
//! * **Taylor pass** — `Dual2<DualSVec64<N>>`: the coordinates move along `q(t) = q + q̇t + ½q̈t²` (second
//!   order in t) and each carries a first-order derivative slot. Per link this yields the COM position,
//!   velocity and acceleration and the rotation with its first and second time derivatives, each with its
//!   derivative along every slot: the Jacobians J_v, J_ω, ∂v/∂q, ∂a/∂q, ∂ω/∂q, ∂α/∂q and J̇_ω.
//! * **Hessian pass** — `Dual2SVec64<N>`: second derivatives in the slots, for the derivative of the
//!   projections J_vᵀf and J_ωᵀn with respect to q.
//!
//! Slots are the coordinates of a root path (see [`Dynamics`]): coordinates on different branches share a
//! slot, so N is the longest path (12 for cheetah-24) rather than the number of coordinates.

use crate::model::Dynamics;
use acinonyx_model::fk::{matvec_f, Mat3};
use acinonyx_model::Real;
use num_dual::{Dual2, Dual2SVec64, DualSVec64};

/// Slot-space row vectors: `[component][slot]`.
pub(crate) type Rows<const N: usize> = [[f64; N]; 3];

/// One link (or a point on it) from the Taylor pass, in the link's slot space.
#[derive(Clone, Debug)]
pub(crate) struct LinkKin<const N: usize> {
    /// World-from-link rotation.
    pub rot: [[f64; 3]; 3],
    /// COM velocity and acceleration (world).
    pub v: [f64; 3],
    pub a: [f64; 3],
    /// ∂c/∂q = J_v, ∂v/∂q (= J̇_v), ∂a/∂q.
    pub jv: Rows<N>,
    pub dv: Rows<N>,
    pub da: Rows<N>,
    /// Angular velocity and acceleration (world).
    pub w: [f64; 3],
    pub al: [f64; 3],
    /// J_ω, J̇_ω, ∂ω/∂q, ∂α/∂q.
    pub jw: Rows<N>,
    pub jw_dot: Rows<N>,
    pub dw: Rows<N>,
    pub dal: Rows<N>,
}

/// A point fixed on a link (a foot) from the Taylor pass.
#[derive(Clone, Debug)]
pub(crate) struct PointKin<const N: usize> {
    pub p: [f64; 3],
    pub v: [f64; 3],
    pub jp: Rows<N>,
    pub dv: Rows<N>,
}

/// Second derivatives of every link and foot (feet: position Hessians).
pub(crate) type SecondOrder<const N: usize> = (Vec<LinkHess<N>>, Vec<[[[f64; 3]; N]; N]>);

/// Second slot derivatives of one link: `hc[s][t]` = ∂²c/∂q_s∂q_t and `djw[s][t]` = ∂J_ω[:, s]/∂q_t.
#[derive(Clone, Debug)]
pub(crate) struct LinkHess<const N: usize> {
    pub hc: [[[f64; 3]; N]; N],
    pub djw: [[[f64; 3]; N]; N],
}

/// `vee` of the skew part of a 3×3 matrix.
#[inline]
pub(crate) fn vee(m: &[[f64; 3]; 3]) -> [f64; 3] {
    [
        0.5 * (m[2][1] - m[1][2]),
        0.5 * (m[0][2] - m[2][0]),
        0.5 * (m[1][0] - m[0][1]),
    ]
}

fn vee_t<T: Real>(m: &Mat3<T>) -> [T; 3] {
    [
        (m[2][1] - m[1][2]) * 0.5,
        (m[0][2] - m[2][0]) * 0.5,
        (m[1][0] - m[0][1]) * 0.5,
    ]
}

/// `a · bᵀ` for 3×3 matrices.
fn mul_t<T: Real>(a: &Mat3<T>, b: &Mat3<T>) -> Mat3<T> {
    let mut r = [[T::from(0.0); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[j][0] + a[i][1] * b[j][1] + a[i][2] * b[j][2];
        }
    }
    r
}

fn mul_t_f(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let mut r = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[j][0] + a[i][1] * b[j][1] + a[i][2] * b[j][2];
        }
    }
    r
}

fn add3<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Rotations, COMs and feet of every link for coordinates `q` in any scalar type.
/// Rotations, COMs and feet.
type Poses<T> = (Vec<Mat3<T>>, Vec<[T; 3]>, Vec<[T; 3]>);

fn poses<T: Real>(dy: &Dynamics, q: &[T]) -> Poses<T> {
    let sk = &dy.skeleton;
    let f = sk.frames(q);
    let coms = dy
        .bodies
        .iter()
        .enumerate()
        .map(|(l, b)| add3(f.origin[l], matvec_f(&f.rotation[l], &b.com)))
        .collect();
    let feet = sk
        .feet
        .iter()
        .map(|ft| {
            add3(
                f.origin[ft.link],
                matvec_f(&f.rotation[ft.link], &ft.offset),
            )
        })
        .collect();
    (f.rotation, coms, feet)
}

type Td<const N: usize> = DualSVec64<N>;

fn eps<const N: usize>(x: &Td<N>) -> [f64; N] {
    match &x.eps.0 {
        Some(v) => std::array::from_fn(|i| v[i]),
        None => [0.0; N],
    }
}

fn rows<const N: usize>(v: &[Td<N>; 3]) -> Rows<N> {
    [eps(&v[0]), eps(&v[1]), eps(&v[2])]
}

fn re3<const N: usize>(v: &[Td<N>; 3]) -> [f64; 3] {
    [v[0].re, v[1].re, v[2].re]
}

/// Per-slot 3×3 matrices of the slot derivatives of a matrix of first-order duals.
fn slot_mats<const N: usize>(m: &Mat3<Td<N>>) -> [[[f64; 3]; 3]; N] {
    let mut out = [[[0.0; 3]; 3]; N];
    for i in 0..3 {
        for j in 0..3 {
            if let Some(v) = &m[i][j].eps.0 {
                for s in 0..N {
                    out[s][i][j] = v[s];
                }
            }
        }
    }
    out
}

fn mat_re<const N: usize>(m: &Mat3<Td<N>>) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| m[i][j].re))
}

/// The Taylor pass: per link, and per foot.
pub(crate) fn taylor<const N: usize>(
    dy: &Dynamics,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> (Vec<LinkKin<N>>, Vec<PointKin<N>>) {
    let qt: Vec<Dual2<Td<N>>> = (0..q.len())
        .map(|i| {
            Dual2::new(
                Td::<N>::from_re(q[i]).derivative(dy.slot_of[i]),
                Td::<N>::from_re(dq[i]),
                Td::<N>::from_re(ddq[i]),
            )
        })
        .collect();
    let (rots, coms, feet) = poses(dy, &qt);
    let part = |m: &Mat3<Dual2<Td<N>>>, k: usize| -> Mat3<Td<N>> {
        std::array::from_fn(|i| {
            std::array::from_fn(|j| match k {
                0 => m[i][j].re,
                1 => m[i][j].v1,
                _ => m[i][j].v2,
            })
        })
    };
    let vec_part = |v: &[Dual2<Td<N>>; 3], k: usize| -> [Td<N>; 3] {
        std::array::from_fn(|i| match k {
            0 => v[i].re,
            1 => v[i].v1,
            _ => v[i].v2,
        })
    };
    let links = rots
        .iter()
        .zip(&coms)
        .map(|(rm, cm)| {
            let (r, rt, rtt) = (part(rm, 0), part(rm, 1), part(rm, 2));
            let r0 = mat_re(&r);
            let rt0 = mat_re(&rt);
            // ω̂ = Ṙ Rᵀ and α̂ = R̈ Rᵀ + Ṙ Ṙᵀ, with their slot derivatives (q̇, q̈ held).
            let w = vee_t(&mul_t(&rt, &r));
            let rtt_r = mul_t(&rtt, &r);
            let rt_rt = mul_t(&rt, &rt);
            let al_m: Mat3<Td<N>> =
                std::array::from_fn(|i| std::array::from_fn(|j| rtt_r[i][j] + rt_rt[i][j]));
            let al = vee_t(&al_m);
            // J_ω[:, s] = vee(R_s Rᵀ), J̇_ω[:, s] = vee(Ṙ_s Rᵀ + R_s Ṙᵀ).
            let rs = slot_mats(&r);
            let rts = slot_mats(&rt);
            let mut jw = [[0.0; N]; 3];
            let mut jw_dot = [[0.0; N]; 3];
            for s in 0..N {
                let a = vee(&mul_t_f(&rs[s], &r0));
                let m1 = mul_t_f(&rts[s], &r0);
                let m2 = mul_t_f(&rs[s], &rt0);
                let b = vee(&std::array::from_fn(|i| {
                    std::array::from_fn(|j| m1[i][j] + m2[i][j])
                }));
                for k in 0..3 {
                    jw[k][s] = a[k];
                    jw_dot[k][s] = b[k];
                }
            }
            let (c, v, a) = (vec_part(cm, 0), vec_part(cm, 1), vec_part(cm, 2));
            LinkKin {
                rot: r0,
                v: re3(&v),
                a: re3(&a),
                jv: rows(&c),
                dv: rows(&v),
                da: rows(&a),
                w: re3(&w),
                al: re3(&al),
                jw,
                jw_dot,
                dw: rows(&w),
                dal: rows(&al),
            }
        })
        .collect();
    let points = feet
        .iter()
        .map(|pm| {
            let (p, v) = (vec_part(pm, 0), vec_part(pm, 1));
            PointKin {
                p: re3(&p),
                v: re3(&v),
                jp: rows(&p),
                dv: rows(&v),
            }
        })
        .collect();
    (links, points)
}

type Th<const N: usize> = Dual2SVec64<N>;

fn hess3<const N: usize>(v: &[Th<N>; 3]) -> [[[f64; 3]; N]; N] {
    let mut out = [[[0.0; 3]; N]; N];
    for (k, x) in v.iter().enumerate() {
        if let Some(h) = &x.v2.0 {
            for s in 0..N {
                for t in 0..N {
                    out[s][t][k] = h[(s, t)];
                }
            }
        }
    }
    out
}

/// The Hessian pass: per link, and per foot (`hc` only).
pub(crate) fn hessians<const N: usize>(dy: &Dynamics, q: &[f64]) -> SecondOrder<N> {
    let qt: Vec<Th<N>> = (0..q.len())
        .map(|i| Th::<N>::from_re(q[i]).derivative(dy.slot_of[i]))
        .collect();
    let (rots, coms, feet) = poses(dy, &qt);
    let links = rots
        .iter()
        .zip(&coms)
        .map(|(rm, cm)| {
            let r0: [[f64; 3]; 3] = std::array::from_fn(|i| std::array::from_fn(|j| rm[i][j].re));
            // R_s and R_st per entry.
            let mut rs = [[[0.0; 3]; 3]; N];
            let mut rst = vec![[[[0.0; 3]; 3]; N]; N];
            for i in 0..3 {
                for j in 0..3 {
                    let x = &rm[i][j];
                    if let Some(g) = &x.v1.0 {
                        for s in 0..N {
                            rs[s][i][j] = g[(0, s)];
                        }
                    }
                    if let Some(h) = &x.v2.0 {
                        for s in 0..N {
                            for t in 0..N {
                                rst[s][t][i][j] = h[(s, t)];
                            }
                        }
                    }
                }
            }
            let mut djw = [[[0.0; 3]; N]; N];
            for s in 0..N {
                for t in 0..N {
                    let m1 = mul_t_f(&rst[s][t], &r0);
                    let m2 = mul_t_f(&rs[s], &rs[t]);
                    djw[s][t] = vee(&std::array::from_fn(|i| {
                        std::array::from_fn(|j| m1[i][j] + m2[i][j])
                    }));
                }
            }
            LinkHess { hc: hess3(cm), djw }
        })
        .collect();
    let points = feet.iter().map(hess3).collect();
    (links, points)
}

/// Link and foot kinematics by the dynamics' [`crate::Derivatives`] method; with `hess`, also the second
/// derivatives.
#[allow(clippy::type_complexity)]
pub(crate) fn link_kinematics<const N: usize>(
    dy: &Dynamics,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
    hess: bool,
) -> (Vec<LinkKin<N>>, Vec<PointKin<N>>, Option<SecondOrder<N>>) {
    match dy.derivatives {
        crate::Derivatives::Analytic => crate::analytic::kinematics::<N>(dy, q, dq, ddq, hess),
        crate::Derivatives::DualNumbers => {
            let (k, p) = taylor::<N>(dy, q, dq, ddq);
            (k, p, hess.then(|| hessians::<N>(dy, q)))
        }
    }
}

/// Calls `$body` with the const `N` of the smallest supported width ≥ the skeleton's path width.
macro_rules! with_width {
    ($dy:expr, $n:ident => $body:expr) => {{
        match $dy.n_slots {
            0..=8 => {
                const $n: usize = 8;
                $body
            }
            9..=12 => {
                const $n: usize = 12;
                $body
            }
            13..=16 => {
                const $n: usize = 16;
                $body
            }
            17..=24 => {
                const $n: usize = 24;
                $body
            }
            _ => {
                const $n: usize = 32;
                $body
            }
        }
    }};
}
pub(crate) use with_width;
