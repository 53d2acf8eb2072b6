//! The link kinematics of an `euler-difference` skeleton (every link has absolute z-y-x Euler angles, the
//! coordinates are angle differences, hinge angles are constraint-solved) with dual numbers on the angle
//! logic only and everything else in closed form: the same quantities as [`crate::kinematics`], several
//! times faster because the rotations, origins and centres of mass are no longer carried in dual numbers.
//!
//! With e the link's absolute angles (from the dual pass: e, ∂e/∂q, ė, ∂ė/∂q, ë, ∂ë/∂q and ∂²e/∂q²) and
//! E(e) = [Rz Ry e_x, Rz e_y, e_z] the Euler-rate matrix (ω = E ė, world frame):
//!
//! * J_ω = E ∂e/∂q, ω = E ė, α = E ë + Ė ė, with ∂/∂q of each and J̇_ω from the derivatives of E;
//! * a point P = o_root + Σ R_a w_a over the link chain moves with the chain's rotations:
//!   ∂(R w)/∂q_s = J_ω[:, s] × R w, and its velocity, acceleration and Hessian follow term by term.

use crate::kinematics::{LinkHess, LinkKin, PointKin, Rows, SecondOrder};
use crate::model::Dynamics;
use acinonyx_model::fk::{euler_zyx, matvec_f};
use num_dual::{Dual2, Dual2SVec64, DualSVec64};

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
fn sc(s: f64, a: [f64; 3]) -> [f64; 3] {
    [s * a[0], s * a[1], s * a[2]]
}
#[inline]
fn col<const N: usize>(r: &Rows<N>, s: usize) -> [f64; 3] {
    [r[0][s], r[1][s], r[2][s]]
}
#[inline]
fn set<const N: usize>(r: &mut Rows<N>, s: usize, v: [f64; 3]) {
    r[0][s] = v[0];
    r[1][s] = v[1];
    r[2][s] = v[2];
}
#[inline]
fn acc<const N: usize>(r: &mut Rows<N>, s: usize, v: [f64; 3]) {
    r[0][s] += v[0];
    r[1][s] += v[1];
    r[2][s] += v[2];
}

/// The Euler-rate matrix E(θ, ψ) and its first and second derivatives, applied to vectors.
struct Rates {
    e: [[f64; 3]; 3], // columns E_φ, E_θ, E_ψ
    st: f64,
    ct: f64,
    sp: f64,
    cp: f64,
}

impl Rates {
    fn new(th: f64, ps: f64) -> Self {
        let (st, ct) = th.sin_cos();
        let (sp, cp) = ps.sin_cos();
        Rates {
            e: [[cp * ct, sp * ct, -st], [-sp, cp, 0.0], [0.0, 0.0, 1.0]],
            st,
            ct,
            sp,
            cp,
        }
    }
    /// E v.
    fn apply(&self, v: [f64; 3]) -> [f64; 3] {
        add(
            add(sc(v[0], self.e[0]), sc(v[1], self.e[1])),
            sc(v[2], self.e[2]),
        )
    }
    /// (∂E/∂e_k) v.
    fn d(&self, k: usize, v: [f64; 3]) -> [f64; 3] {
        let (st, ct, sp, cp) = (self.st, self.ct, self.sp, self.cp);
        match k {
            1 => sc(v[0], [-cp * st, -sp * st, -ct]),
            2 => add(
                sc(v[0], [-sp * ct, cp * ct, 0.0]),
                sc(v[1], [-cp, -sp, 0.0]),
            ),
            _ => [0.0; 3],
        }
    }
    /// (∂²E/∂e_k∂e_j) v.
    fn d2(&self, k: usize, j: usize, v: [f64; 3]) -> [f64; 3] {
        let (st, ct, sp, cp) = (self.st, self.ct, self.sp, self.cp);
        match (k.min(j), k.max(j)) {
            (1, 1) => sc(v[0], [-cp * ct, -sp * ct, st]),
            (1, 2) => sc(v[0], [sp * st, -cp * st, 0.0]),
            (2, 2) => add(
                sc(v[0], [-cp * ct, -sp * ct, 0.0]),
                sc(v[1], [sp, -cp, 0.0]),
            ),
            _ => [0.0; 3],
        }
    }
}

/// Rotational kinematics of one link in slot space.
struct Rot<const N: usize> {
    r: [[f64; 3]; 3],
    w: [f64; 3],
    al: [f64; 3],
    jw: Rows<N>,
    jw_dot: Rows<N>,
    dw: Rows<N>,
    dal: Rows<N>,
    /// ∂J_ω[:, s]/∂q_t (only with Hessians).
    djw: Option<Box<[[[f64; 3]; N]; N]>>,
}

/// Kinematics of a point, accumulated over the chain.
#[derive(Clone)]
struct Point<const N: usize> {
    p: [f64; 3],
    v: [f64; 3],
    a: [f64; 3],
    j: Rows<N>,
    dv: Rows<N>,
    da: Rows<N>,
    h: Option<Box<[[[f64; 3]; N]; N]>>,
}

impl<const N: usize> Point<N> {
    /// Adds the vector s = R_a w rotating with link `a` (whose path has `n` slots).
    fn add_rotating(&mut self, s: [f64; 3], rot: &Rot<N>, n: usize) {
        let (w, al) = (rot.w, rot.al);
        let ws = cross(w, s);
        self.p = add(self.p, s);
        self.v = add(self.v, ws);
        self.a = add(self.a, add(cross(al, s), cross(w, ws)));
        let mut ds = [[0.0; 3]; N];
        for t in 0..n {
            let jwt = col(&rot.jw, t);
            let dwt = col(&rot.dw, t);
            ds[t] = cross(jwt, s);
            acc(&mut self.j, t, ds[t]);
            let dv = add(cross(dwt, s), cross(w, ds[t]));
            acc(&mut self.dv, t, dv);
            let da = add(
                add(cross(col(&rot.dal, t), s), cross(al, ds[t])),
                add(
                    cross(dwt, ws),
                    cross(w, add(cross(dwt, s), cross(w, ds[t]))),
                ),
            );
            acc(&mut self.da, t, da);
        }
        if let (Some(h), Some(djw)) = (self.h.as_mut(), rot.djw.as_ref()) {
            for a in 0..n {
                let jwa = col(&rot.jw, a);
                for b in 0..n {
                    h[a][b] = add(h[a][b], add(cross(djw[a][b], s), cross(jwa, ds[b])));
                }
            }
        }
    }
}

/// Most inputs of one joint's angle logic: the parent's three angles and three own coordinates.
const M: usize = 6;
type La = Dual2<DualSVec64<M>>;
type Lb = Dual2SVec64<M>;

fn eps<const K: usize>(x: &DualSVec64<K>) -> [f64; K] {
    match &x.eps.0 {
        Some(v) => std::array::from_fn(|i| v[i]),
        None => [0.0; K],
    }
}

fn is_hinge(link: &acinonyx_model::spec::Link) -> bool {
    matches!(
        link.joint,
        acinonyx_model::spec::Joint::Euler {
            kind: acinonyx_model::spec::EulerJointKind::HingeY,
            ..
        }
    )
}

/// A hinge about the parent's y axis, R = R_parent·Ry(±q): its rotational kinematics from the parent's.
fn hinge<const N: usize>(
    dy: &Dynamics,
    l: usize,
    rp: &Rot<N>,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
) -> Rot<N> {
    let link = &dy.skeleton.links[l];
    let acinonyx_model::spec::Joint::Euler { theta: Some(t), .. } = &link.joint else {
        unreachable!("validated: a hinge has an angle")
    };
    let (c, sg) = (t.index, t.sign);
    let sl = dy.slot_of[c];
    let n = dy.paths[l].len();
    let ax = [rp.r[0][1], rp.r[1][1], rp.r[2][1]];
    let (u, ud) = (sg * dq[c], sg * ddq[c]);
    let r = acinonyx_model::fk::matmul(
        &rp.r,
        &acinonyx_model::fk::rot(acinonyx_model::spec::Axis::Y, sg * q[c]),
    );
    let mut rot = Rot {
        r,
        w: add(rp.w, sc(u, ax)),
        al: add(add(rp.al, sc(ud, ax)), sc(u, cross(rp.w, ax))),
        jw: rp.jw,
        jw_dot: rp.jw_dot,
        dw: rp.dw,
        dal: rp.dal,
        djw: None,
    };
    let mut da = [[0.0; 3]; N];
    for s in 0..n {
        da[s] = cross(col(&rp.jw, s), ax);
        acc(&mut rot.dw, s, sc(u, da[s]));
        acc(
            &mut rot.dal,
            s,
            add(
                sc(ud, da[s]),
                sc(u, add(cross(col(&rp.dw, s), ax), cross(rp.w, da[s]))),
            ),
        );
    }
    acc(&mut rot.jw, sl, sc(sg, ax));
    acc(&mut rot.jw_dot, sl, sc(sg, cross(rp.w, ax)));
    if let Some(pd) = &rp.djw {
        let mut djw = pd.clone();
        for t in 0..n {
            djw[sl][t] = add(djw[sl][t], sc(sg, da[t]));
        }
        rot.djw = Some(djw);
    }
    rot
}

/// A link's absolute angles and their derivatives in slot space.
struct Angles<const N: usize> {
    e: [f64; 3],
    ed: [f64; 3],
    edd: [f64; 3],
    je: Rows<N>,
    ded: Rows<N>,
    dedd: Rows<N>,
    /// `he[k][s][t]` = ∂²e_k/∂q_s∂q_t.
    he: Option<Box<[[[f64; N]; N]; 3]>>,
}

/// The absolute angles of every link with their derivatives: the joint's angle logic in small local dual
/// numbers (inputs: the parent's angles and the joint's own coordinates), chained along the tree in
/// closed form (first and second derivatives, and the Taylor terms ė, ë with their q-derivatives).
fn angles<const N: usize>(
    dy: &Dynamics,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
    hess: bool,
) -> Vec<Angles<N>> {
    let sk = &dy.skeleton;
    let mut qa: Vec<La> = (0..q.len())
        .map(|i| {
            Dual2::new(
                DualSVec64::from_re(q[i]),
                DualSVec64::from_re(dq[i]),
                DualSVec64::from_re(ddq[i]),
            )
        })
        .collect();
    let mut qb: Vec<Lb> = q.iter().map(|&v| Lb::from_re(v)).collect();
    let mut out: Vec<Angles<N>> = Vec::with_capacity(sk.links.len());
    for (l, link) in sk.links.iter().enumerate() {
        let n = dy.paths[l].len();
        if is_hinge(link) {
            // A hinge's rotation follows from its parent's (see `kinematics`); its children are hinges.
            out.push(Angles {
                e: [0.0; 3],
                ed: [0.0; 3],
                edd: [0.0; 3],
                je: [[0.0; N]; 3],
                ded: [[0.0; N]; 3],
                dedd: [[0.0; N]; 3],
                he: None,
            });
            continue;
        }
        let own: Vec<usize> = match &link.joint {
            acinonyx_model::spec::Joint::Euler {
                phi, theta, psi, ..
            } => [phi, theta, psi]
                .into_iter()
                .flatten()
                .map(|c| c.index)
                .collect(),
            acinonyx_model::spec::Joint::Relative(_) => unreachable!("euler-difference skeleton"),
        };
        let np = if link.parent.is_some() { 3 } else { 0 };
        let m = np + own.len();
        assert!(m <= M, "a joint reads at most {M} inputs");
        // Inputs z_i: their slot-space Jacobian, rates and rate derivatives.
        let mut jz = [[0.0; N]; M];
        let mut dzd = [[0.0; N]; M];
        let mut dzdd = [[0.0; N]; M];
        if let Some(pi) = link.parent {
            let pa = &out[pi];
            jz[..3].copy_from_slice(&pa.je);
            dzd[..3].copy_from_slice(&pa.ded);
            dzdd[..3].copy_from_slice(&pa.dedd);
        }
        for (j, &c) in own.iter().enumerate() {
            jz[np + j][dy.slot_of[c]] = 1.0;
        }
        // Local Taylor pass.
        let pe_a: Option<[La; 3]> = link.parent.map(|pi| {
            let pa = &out[pi];
            std::array::from_fn(|k| {
                Dual2::new(
                    DualSVec64::from_re(pa.e[k]).derivative(k),
                    DualSVec64::from_re(pa.ed[k]),
                    DualSVec64::from_re(pa.edd[k]),
                )
            })
        });
        for (j, &c) in own.iter().enumerate() {
            qa[c].re = DualSVec64::from_re(q[c]).derivative(np + j);
        }
        let ea = sk.link_euler_angles(l, pe_a, &qa);
        for &c in &own {
            qa[c].re = DualSVec64::from_re(q[c]);
        }
        let mut a = Angles {
            e: ea.map(|x| x.re.re),
            ed: ea.map(|x| x.v1.re),
            edd: ea.map(|x| x.v2.re),
            je: [[0.0; N]; 3],
            ded: [[0.0; N]; 3],
            dedd: [[0.0; N]; 3],
            he: None,
        };
        let mut df = [[0.0; M]; 3];
        for k in 0..3 {
            df[k] = eps(&ea[k].re);
            let a1 = eps(&ea[k].v1);
            let a2 = eps(&ea[k].v2);
            for i in 0..m {
                let (d, d1, d2) = (df[k][i], a1[i], a2[i]);
                if d == 0.0 && d1 == 0.0 && d2 == 0.0 {
                    continue;
                }
                for s in 0..n {
                    a.je[k][s] += d * jz[i][s];
                    a.ded[k][s] += d1 * jz[i][s] + d * dzd[i][s];
                    a.dedd[k][s] += d2 * jz[i][s] + 2.0 * d1 * dzd[i][s] + d * dzdd[i][s];
                }
            }
        }
        if hess {
            let pe_b: Option<[Lb; 3]> = link
                .parent
                .map(|pi| std::array::from_fn(|k| Lb::from_re(out[pi].e[k]).derivative(k)));
            for (j, &c) in own.iter().enumerate() {
                qb[c] = Lb::from_re(q[c]).derivative(np + j);
            }
            let eb = sk.link_euler_angles(l, pe_b, &qb);
            for &c in &own {
                qb[c] = Lb::from_re(q[c]);
            }
            let mut he = Box::new([[[0.0; N]; N]; 3]);
            for k in 0..3 {
                if let Some(pi) = link.parent {
                    let ph = out[pi].he.as_ref().expect("hess");
                    for i in 0..3 {
                        let d = df[k][i];
                        if d == 0.0 {
                            continue;
                        }
                        for s in 0..n {
                            for t in 0..n {
                                he[k][s][t] += d * ph[i][s][t];
                            }
                        }
                    }
                }
                let Some(d2) = &eb[k].v2.0 else { continue };
                // J_zᵀ D²f J_z.
                let mut w = [[0.0; N]; M];
                for i in 0..m {
                    for j in 0..m {
                        let h = d2[(i, j)];
                        if h != 0.0 {
                            for t in 0..n {
                                w[i][t] += h * jz[j][t];
                            }
                        }
                    }
                }
                for i in 0..m {
                    for s in 0..n {
                        let z = jz[i][s];
                        if z != 0.0 {
                            for t in 0..n {
                                he[k][s][t] += z * w[i][t];
                            }
                        }
                    }
                }
            }
            a.he = Some(he);
        }
        out.push(a);
    }
    out
}

/// Link kinematics (and, with `hess`, second derivatives) of an euler-difference skeleton.
#[allow(clippy::type_complexity)]
pub(crate) fn kinematics<const N: usize>(
    dy: &Dynamics,
    q: &[f64],
    dq: &[f64],
    ddq: &[f64],
    hess: bool,
) -> (Vec<LinkKin<N>>, Vec<PointKin<N>>, Option<SecondOrder<N>>) {
    let sk = &dy.skeleton;
    let angs = angles::<N>(dy, q, dq, ddq, hess);
    let nl = sk.links.len();
    let mut rots: Vec<Rot<N>> = Vec::with_capacity(nl);
    for (l, an) in angs.iter().enumerate() {
        if is_hinge(&sk.links[l]) {
            let pi = sk.links[l].parent.expect("validated: a hinge has a parent");
            let r = hinge::<N>(dy, l, &rots[pi], q, dq, ddq);
            rots.push(r);
            continue;
        }
        let n = dy.paths[l].len();
        let (e, ed, edd) = (an.e, an.ed, an.edd);
        let (je, ded, dedd) = (&an.je, &an.ded, &an.dedd);
        let rates = Rates::new(e[1], e[2]);
        let w = rates.apply(ed);
        let edot_ed = (0..3).fold([0.0; 3], |acc, k| add(acc, sc(ed[k], rates.d(k, ed))));
        let al = add(rates.apply(edd), edot_ed);
        let mut rot = Rot {
            r: euler_zyx(e[0], e[1], e[2]),
            w,
            al,
            jw: [[0.0; N]; 3],
            jw_dot: [[0.0; N]; 3],
            dw: [[0.0; N]; 3],
            dal: [[0.0; N]; 3],
            djw: None,
        };
        for s in 0..n {
            let jes = [je[0][s], je[1][s], je[2][s]];
            let deds = [ded[0][s], ded[1][s], ded[2][s]];
            let dedds = [dedd[0][s], dedd[1][s], dedd[2][s]];
            set(&mut rot.jw, s, rates.apply(jes));
            let mut dw = rates.apply(deds);
            let mut jwd = rates.apply(deds);
            let mut dal = rates.apply(dedds);
            for k in 1..3 {
                dw = add(dw, sc(jes[k], rates.d(k, ed)));
                jwd = add(jwd, sc(ed[k], rates.d(k, jes)));
                dal = add(dal, sc(jes[k], rates.d(k, edd)));
                dal = add(dal, sc(ed[k], rates.d(k, deds)));
                dal = add(dal, sc(deds[k], rates.d(k, ed)));
                for j in 1..3 {
                    dal = add(dal, sc(ed[k] * jes[j], rates.d2(k, j, ed)));
                }
            }
            set(&mut rot.dw, s, dw);
            set(&mut rot.jw_dot, s, jwd);
            set(&mut rot.dal, s, dal);
        }
        if let Some(he) = &an.he {
            let mut djw = Box::new([[[0.0; 3]; N]; N]);
            for s in 0..n {
                let jes = [je[0][s], je[1][s], je[2][s]];
                for t in 0..n {
                    let het = [he[0][s][t], he[1][s][t], he[2][s][t]];
                    let mut v = rates.apply(het);
                    for k in 1..3 {
                        v = add(v, sc(je[k][t], rates.d(k, jes)));
                    }
                    djw[s][t] = v;
                }
            }
            rot.djw = Some(djw);
        }
        rots.push(rot);
    }
    // Points: link origins recursively, then each link's COM and the feet.
    let root = sk.links[0].position.expect("validated root position");
    let mut origin0 = Point::<N> {
        p: sk.links[0].origin,
        v: [0.0; 3],
        a: [0.0; 3],
        j: [[0.0; N]; 3],
        dv: [[0.0; N]; 3],
        da: [[0.0; N]; 3],
        h: hess.then(|| Box::new([[[0.0; 3]; N]; N])),
    };
    for (k, c) in root.iter().enumerate() {
        origin0.p[k] += c.sign * q[c.index];
        origin0.v[k] += c.sign * dq[c.index];
        origin0.a[k] += c.sign * ddq[c.index];
        origin0.j[k][dy.slot_of[c.index]] = c.sign;
    }
    let mut origins: Vec<Point<N>> = Vec::with_capacity(nl);
    for (l, link) in sk.links.iter().enumerate() {
        let o = match link.parent {
            None => origin0.clone(),
            Some(pi) => {
                let mut o = origins[pi].clone();
                let s = matvec_f(&rots[pi].r, &link.origin);
                o.add_rotating(s, &rots[pi], dy.paths[pi].len());
                o
            }
        };
        let _ = l;
        origins.push(o);
    }
    let at = |link: usize, offset: &[f64; 3]| {
        let mut pt = origins[link].clone();
        let s = matvec_f(&rots[link].r, offset);
        pt.add_rotating(s, &rots[link], dy.paths[link].len());
        pt
    };
    let coms: Vec<Point<N>> = dy
        .bodies
        .iter()
        .enumerate()
        .map(|(l, b)| at(l, &b.com))
        .collect();
    let feet: Vec<Point<N>> = sk.feet.iter().map(|f| at(f.link, &f.offset)).collect();
    let links: Vec<LinkKin<N>> = coms
        .iter()
        .zip(&rots)
        .map(|(c, r)| LinkKin {
            rot: r.r,
            v: c.v,
            a: c.a,
            jv: c.j,
            dv: c.dv,
            da: c.da,
            w: r.w,
            al: r.al,
            jw: r.jw,
            jw_dot: r.jw_dot,
            dw: r.dw,
            dal: r.dal,
        })
        .collect();
    let points: Vec<PointKin<N>> = feet
        .iter()
        .map(|f| PointKin {
            p: f.p,
            v: f.v,
            jp: f.j,
            dv: f.dv,
        })
        .collect();
    let hs = hess.then(|| {
        let lh = coms
            .into_iter()
            .zip(rots)
            .map(|(c, r)| LinkHess {
                hc: *c.h.expect("hess"),
                djw: *r.djw.expect("hess"),
            })
            .collect();
        let fh = feet.into_iter().map(|f| *f.h.expect("hess")).collect();
        (lh, fh)
    });
    (links, points, hs)
}
