//! Forward kinematics, generic over the scalar so the same code yields values (`f64`) and exact
//! Jacobians (forward-mode dual numbers from `num-dual`).

use crate::spec::{Axis, CoordRef, EulerJointKind, Joint, Skeleton};
use num_dual::{DualNum, DualSVec64};

/// Scalars the kinematics can be evaluated in: `f64` and the `num-dual` dual numbers.
pub trait Real: DualNum<Primitive = f64> + Copy {}
impl<T: DualNum<Primitive = f64> + Copy> Real for T {}

/// 3×3 matrix, row-major.
pub type Mat3<T> = [[T; 3]; 3];

fn c<T: Real>(v: f64) -> T {
    T::from(v)
}

/// Active elementary rotation about `axis` by `a`.
pub fn rot<T: Real>(axis: Axis, a: T) -> Mat3<T> {
    let (s, co) = a.sin_cos();
    let (o, z) = (c::<T>(1.0), c::<T>(0.0));
    match axis {
        Axis::X => [[o, z, z], [z, co, -s], [z, s, co]],
        Axis::Y => [[co, z, s], [z, o, z], [-s, z, co]],
        Axis::Z => [[co, -s, z], [s, co, z], [z, z, o]],
    }
}

/// Matrix product.
pub fn matmul<T: Real>(a: &Mat3<T>, b: &Mat3<T>) -> Mat3<T> {
    let mut r = [[c::<T>(0.0); 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            r[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    r
}

/// Matrix times a constant vector.
pub fn matvec_f<T: Real>(a: &Mat3<T>, v: &[f64; 3]) -> [T; 3] {
    [
        a[0][0] * v[0] + a[0][1] * v[1] + a[0][2] * v[2],
        a[1][0] * v[0] + a[1][1] * v[1] + a[1][2] * v[2],
        a[2][0] * v[0] + a[2][1] * v[1] + a[2][2] * v[2],
    ]
}

fn add3<T: Real>(a: [T; 3], b: [T; 3]) -> [T; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

/// Rz(ψ)·Ry(θ)·Rx(φ), active (body → world) for absolute Euler angles.
pub fn euler_zyx<T: Real>(phi: T, theta: T, psi: T) -> Mat3<T> {
    matmul(
        &matmul(&rot(Axis::Z, psi), &rot(Axis::Y, theta)),
        &rot(Axis::X, phi),
    )
}

/// Link frames of one pose: world-from-link rotation, origin, and (for the Euler convention) the absolute
/// angles (φ, θ, ψ) of every link.
#[derive(Clone, Debug)]
pub struct Frames<T> {
    /// World-from-link rotation per link.
    pub rotation: Vec<Mat3<T>>,
    /// Link origin in the world.
    pub origin: Vec<[T; 3]>,
    /// Absolute Euler angles (φ, θ, ψ) per link (euler-difference convention only; zeros otherwise).
    pub euler: Vec<[T; 3]>,
}

/// atan2 whose derivative is finite wherever (x, y) ≠ 0: the angle of the real point plus the small
/// rotation from it (num-dual's atan2 goes through y/x and yields NaN derivatives at x = 0).
fn atan2<T: Real>(y: T, x: T) -> T {
    let (x0, y0) = (x.re(), y.re());
    c::<T>(y0.atan2(x0)) + ((y * x0 - x * y0) / (x * x0 + y * y0)).atan()
}

fn get<T: Real>(q: &[T], r: CoordRef) -> T {
    q[r.index] * r.sign
}

impl Skeleton {
    /// Link frames for the coordinates `q` (length [`Skeleton::n_coords`]).
    pub fn frames<T: Real>(&self, q: &[T]) -> Frames<T> {
        assert_eq!(q.len(), self.n_coords(), "coordinate vector length");
        let n = self.links.len();
        let z = c::<T>(0.0);
        let mut f = Frames {
            rotation: Vec::with_capacity(n),
            origin: Vec::with_capacity(n),
            euler: Vec::with_capacity(n),
        };
        for link in &self.links {
            let (rotation, euler) = match &link.joint {
                Joint::Relative(rots) => {
                    let mut r = match link.parent {
                        Some(p) => f.rotation[p],
                        None => rot(Axis::X, z),
                    };
                    for &(axis, cr) in rots {
                        r = matmul(&r, &rot(axis, get(q, cr)));
                    }
                    (r, [z; 3])
                }
                Joint::Euler {
                    kind,
                    phi,
                    theta,
                    psi,
                } => {
                    let parent = link.parent.map(|p| (f.euler[p], f.rotation[p]));
                    let e = euler_angles(*kind, parent, q, *phi, *theta, *psi);
                    (euler_zyx(e[0], e[1], e[2]), e)
                }
            };
            let origin = match link.parent {
                None => {
                    let p = link.position.expect("validated root position");
                    add3(
                        [get(q, p[0]), get(q, p[1]), get(q, p[2])],
                        [c(link.origin[0]), c(link.origin[1]), c(link.origin[2])],
                    )
                }
                Some(p) => add3(f.origin[p], matvec_f(&f.rotation[p], &link.origin)),
            };
            f.rotation.push(rotation);
            f.origin.push(origin);
            f.euler.push(euler);
        }
        f
    }

    /// World positions of all markers, in marker order.
    pub fn markers<T: Real>(&self, q: &[T]) -> Vec<[T; 3]> {
        let f = self.frames(q);
        self.markers_from_frames(&f)
    }

    /// Frames from absolute coordinates of the euler-difference convention: the root position followed by
    /// the absolute (φ, θ, ψ) of every link in link order (the monocular paper's 54-vector `q`).
    /// Unlike the reduced coordinates this representation is unambiguous near θ = ±π/2.
    pub fn frames_from_absolute(&self, q_abs: &[f64]) -> Option<Frames<f64>> {
        if q_abs.len() != 3 + 3 * self.links.len()
            || self.spec.convention != crate::spec::Convention::EulerDifference
        {
            return None;
        }
        let n = self.links.len();
        let mut f = Frames {
            rotation: Vec::with_capacity(n),
            origin: Vec::with_capacity(n),
            euler: Vec::with_capacity(n),
        };
        for (i, link) in self.links.iter().enumerate() {
            let e = [q_abs[3 + 3 * i], q_abs[4 + 3 * i], q_abs[5 + 3 * i]];
            let origin = match link.parent {
                None => add3([q_abs[0], q_abs[1], q_abs[2]], link.origin),
                Some(p) => add3(f.origin[p], matvec_f(&f.rotation[p], &link.origin)),
            };
            f.rotation.push(euler_zyx(e[0], e[1], e[2]));
            f.origin.push(origin);
            f.euler.push(e);
        }
        Some(f)
    }

    /// Marker positions from precomputed frames.
    pub fn markers_from_frames<T: Real>(&self, f: &Frames<T>) -> Vec<[T; 3]> {
        self.markers
            .iter()
            .map(|m| add3(f.origin[m.link], matvec_f(&f.rotation[m.link], &m.offset)))
            .collect()
    }

    /// Mass-weighted centre of mass; None if a link has no mass.
    pub fn centre_of_mass(&self, q: &[f64]) -> Option<[f64; 3]> {
        self.centre_of_mass_from_frames(&self.frames(q))
    }

    /// Mass-weighted centre of mass from precomputed frames.
    pub fn centre_of_mass_from_frames(&self, f: &Frames<f64>) -> Option<[f64; 3]> {
        let total = self.total_mass()?;
        let mut com = [0.0; 3];
        for (i, l) in self.links.iter().enumerate() {
            let p = add3(f.origin[i], matvec_f(&f.rotation[i], &l.com));
            let m = l.mass.unwrap_or(0.0);
            for k in 0..3 {
                com[k] += m * p[k] / total;
            }
        }
        Some(com)
    }

    /// Absolute Euler angles (φ, θ, ψ) of every link (euler-difference convention), e.g. to rebuild the
    /// 54 absolute coordinates of the monocular paper from its 28 reduced ones.
    pub fn absolute_euler(&self, q: &[f64]) -> Vec<[f64; 3]> {
        self.frames(q).euler
    }

    /// The quantities the constant-acceleration model acts on, as a linear map of the coordinates:
    /// `(rows, sigma)` with quantity i = Σ_p rows[i][p]·q_p and model σ_i > 0. For the relative convention
    /// these are the coordinates with σ > 0. For the euler-difference convention with link `angle_sigma`,
    /// the root position coordinates and the modelled absolute link angles — linear in q because every
    /// modelled angle is a sum of coordinate differences (checked; angles that follow from joint
    /// constraints must have σ = 0).
    pub fn model_map(&self) -> Result<(Vec<Vec<f64>>, Vec<f64>), crate::spec::SkeletonError> {
        let p = self.n_coords();
        let abs = self.spec.convention == crate::spec::Convention::EulerDifference
            && self.spec.links.iter().any(|l| l.angle_sigma.is_some());
        if !abs {
            let sig = self.sigmas();
            let rows = (0..p)
                .filter(|&i| sig[i] > 0.0)
                .map(|i| (0..p).map(|j| if i == j { 1.0 } else { 0.0 }).collect())
                .collect();
            return Ok((rows, sig.into_iter().filter(|&s| s > 0.0).collect()));
        }
        let mut rows = vec![];
        let mut sigma = vec![];
        let sig = self.sigmas();
        for r in self.root_position() {
            if sig[r.index] > 0.0 {
                let mut row = vec![0.0; p];
                row[r.index] = r.sign;
                rows.push(row);
                sigma.push(sig[r.index]);
            }
        }
        // Jacobian of the absolute angles at two points: equal iff linear.
        let jac_at = |q: &[f64]| -> Vec<[Vec<f64>; 3]> {
            (0..p)
                .map(|j| {
                    let h = 1e-6;
                    let mut a = q.to_vec();
                    let mut b = q.to_vec();
                    a[j] += h;
                    b[j] -= h;
                    let (ea, eb) = (self.absolute_euler(&a), self.absolute_euler(&b));
                    [0, 1, 2].map(|k| {
                        ea.iter()
                            .zip(&eb)
                            .map(|(x, y)| (x[k] - y[k]) / (2.0 * h))
                            .collect()
                    })
                })
                .collect()
        };
        let mut q0 = vec![0.0; p];
        let mut q1 = vec![0.1; p];
        for r in self.root_position() {
            q0[r.index] = 0.0;
            q1[r.index] = 0.0;
        }
        let (j0, j1) = (jac_at(&q0), jac_at(&q1));
        for (l, link) in self.spec.links.iter().enumerate() {
            let Some(s) = link.angle_sigma else { continue };
            for k in 0..3 {
                if s[k] <= 0.0 {
                    continue;
                }
                let row: Vec<f64> = (0..p).map(|j| j0[j][k][l].round()).collect();
                let linear = (0..p).all(|j| {
                    (j0[j][k][l] - row[j]).abs() < 1e-6 && (j1[j][k][l] - row[j]).abs() < 1e-6
                });
                if !linear {
                    return Err(crate::spec::SkeletonError::Invalid {
                        context: self.name().to_string(),
                        field: format!("links[{l}].angle_sigma[{k}]"),
                        message: "this absolute angle follows from a joint constraint (not a sum of coordinates); give it σ = 0".into(),
                    });
                }
                rows.push(row);
                sigma.push(s[k]);
            }
        }
        Ok((rows, sigma))
    }

    /// Marker positions and their Jacobian with respect to `q`: `jac[(3·l + k)·P + p] = ∂x_{l,k}/∂q_p`.
    /// Exact (forward-mode automatic differentiation).
    pub fn markers_with_jacobian(&self, q: &[f64], pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let p = self.n_coords();
        assert_eq!(pos.len(), self.n_markers());
        assert_eq!(jac.len(), 3 * self.n_markers() * p);
        if self.spec.convention == crate::spec::Convention::Relative {
            return self.jac_relative(q, pos, jac);
        }
        macro_rules! fixed {
            ($($n:literal)*) => {
                match p {
                    $($n => return self.jac_fixed::<$n>(q, pos, jac),)*
                    _ => {}
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40);
        // Larger skeletons: blocks of 16 columns per pass.
        const B: usize = 16;
        for block in (0..p).step_by(B) {
            let qd: Vec<DualSVec64<B>> = (0..p)
                .map(|i| {
                    let d = DualSVec64::<B>::from_re(q[i]);
                    if (block..block + B).contains(&i) {
                        d.derivative(i - block)
                    } else {
                        d
                    }
                })
                .collect();
            for (l, m) in self.markers(&qd).iter().enumerate() {
                for k in 0..3 {
                    pos[l][k] = m[k].re;
                    for j in block..(block + B).min(p) {
                        jac[(3 * l + k) * p + j] =
                            m[k].eps.0.as_ref().map_or(0.0, |e| e[j - block]);
                    }
                }
            }
        }
    }

    /// Relative convention: every coordinate is an elementary rotation about a world axis ω through its
    /// link's origin o (or a root translation), so ∂p/∂q = ±ω × (p − o) for every point p downstream.
    fn jac_relative(&self, q: &[f64], pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let p = self.n_coords();
        let n = self.links.len();
        let mut rot_l: Vec<Mat3<f64>> = Vec::with_capacity(n);
        let mut org: Vec<[f64; 3]> = Vec::with_capacity(n);
        // Per link: (coordinate, sign, world axis) of its own joint rotations.
        let mut axes: Vec<Vec<(usize, f64, [f64; 3])>> = Vec::with_capacity(n);
        for link in &self.links {
            let mut r = match link.parent {
                Some(pi) => rot_l[pi],
                None => [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            };
            let mut own = vec![];
            if let Joint::Relative(rots) = &link.joint {
                for &(axis, cr) in rots {
                    let k = match axis {
                        Axis::X => 0,
                        Axis::Y => 1,
                        Axis::Z => 2,
                    };
                    own.push((cr.index, cr.sign, [r[0][k], r[1][k], r[2][k]]));
                    r = matmul(&r, &rot(axis, q[cr.index] * cr.sign));
                }
            }
            let o = match link.parent {
                None => {
                    let rp = link.position.expect("validated root position");
                    add3(
                        [
                            q[rp[0].index] * rp[0].sign,
                            q[rp[1].index] * rp[1].sign,
                            q[rp[2].index] * rp[2].sign,
                        ],
                        link.origin,
                    )
                }
                Some(pi) => add3(org[pi], matvec_f(&rot_l[pi], &link.origin)),
            };
            rot_l.push(r);
            org.push(o);
            axes.push(own);
        }
        jac.fill(0.0);
        let root = self.links[0].position.expect("validated root position");
        for (l, m) in self.markers.iter().enumerate() {
            let x = add3(org[m.link], matvec_f(&rot_l[m.link], &m.offset));
            pos[l] = x;
            for (k, rp) in root.iter().enumerate() {
                jac[(3 * l + k) * p + rp.index] = rp.sign;
            }
            let mut li = Some(m.link);
            while let Some(i) = li {
                let o = org[i];
                let d = [x[0] - o[0], x[1] - o[1], x[2] - o[2]];
                for &(c, s, w) in &axes[i] {
                    let cr = [
                        w[1] * d[2] - w[2] * d[1],
                        w[2] * d[0] - w[0] * d[2],
                        w[0] * d[1] - w[1] * d[0],
                    ];
                    for k in 0..3 {
                        jac[(3 * l + k) * p + c] += s * cr[k];
                    }
                }
                li = self.links[i].parent;
            }
        }
    }

    fn jac_fixed<const N: usize>(&self, q: &[f64], pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let qd: Vec<DualSVec64<N>> = (0..N)
            .map(|i| DualSVec64::<N>::from_re(q[i]).derivative(i))
            .collect();
        for (l, m) in self.markers(&qd).iter().enumerate() {
            for k in 0..3 {
                pos[l][k] = m[k].re;
                let row = &mut jac[(3 * l + k) * N..(3 * l + k + 1) * N];
                match &m[k].eps.0 {
                    Some(e) => row.iter_mut().enumerate().for_each(|(i, v)| *v = e[i]),
                    None => row.fill(0.0),
                }
            }
        }
    }
}

/// Absolute Euler angles of a link from its parent's and its joint coordinates.
fn euler_angles<T: Real>(
    kind: EulerJointKind,
    parent: Option<([T; 3], Mat3<T>)>,
    q: &[T],
    phi: Option<CoordRef>,
    theta: Option<CoordRef>,
    psi: Option<CoordRef>,
) -> [T; 3] {
    let val = |r: Option<CoordRef>| r.map(|r| get(q, r));
    match (kind, parent) {
        (EulerJointKind::Root, _) | (_, None) => {
            let z = c::<T>(0.0);
            [
                val(phi).unwrap_or(z),
                val(theta).unwrap_or(z),
                val(psi).unwrap_or(z),
            ]
        }
        (EulerJointKind::Free, Some((pe, _))) => [
            val(phi).map_or(pe[0], |v| pe[0] + v),
            val(theta).map_or(pe[1], |v| pe[1] + v),
            val(psi).map_or(pe[2], |v| pe[2] + v),
        ],
        (EulerJointKind::RevoluteY, Some((pe, pr))) => {
            // Child y axis must equal the parent's: v = R_p e_y = Rz(ψ)·(sθ sφ, cφ, cθ sφ).
            let th = pe[1] + val(theta).expect("validated");
            let v = [pr[0][1], pr[1][1], pr[2][1]];
            // Two (φ, ψ) solve this for a given θ (cos φ ≥ 0 or ≤ 0); they are different hinge angles.
            // Take the one whose hinge angle α (R_pᵀ R_c = Ry(α)) is nearest the Euler difference
            // θ_c − θ_p, which keeps the leg continuous through θ = ±π/2.
            let (sth, cth) = th.sin_cos();
            // No exact solution when |v_z| > |cos θ|: saturate rather than produce NaN.
            let s = v[2] / cth;
            let lim = 1.0 - 1e-12;
            let s = if s.re() > lim {
                c::<T>(lim)
            } else if s.re() < -lim {
                c::<T>(-lim)
            } else {
                s
            };
            let ph1 = s.asin();
            let pi = c::<T>(std::f64::consts::PI);
            let candidates = [ph1, pi - ph1].map(|ph| {
                let (sph, cph) = ph.sin_cos();
                let ps = atan2(v[1], v[0]) - atan2(cph, sth * sph);
                [ph, th, ps]
            });
            let dtheta = (th - pe[1]).re();
            let miss = |e: &[T; 3]| {
                let rc = euler_zyx(e[0], e[1], e[2]);
                // (R_pᵀ R_c)[0][2] and [0][0]: column 2 / 0 of R_c dotted with the parent's x axis.
                let m02 = pr[0][0].re() * rc[0][2].re()
                    + pr[1][0].re() * rc[1][2].re()
                    + pr[2][0].re() * rc[2][2].re();
                let m00 = pr[0][0].re() * rc[0][0].re()
                    + pr[1][0].re() * rc[1][0].re()
                    + pr[2][0].re() * rc[2][0].re();
                let d = m02.atan2(m00) - dtheta;
                d.sin().atan2(d.cos()).abs()
            };
            if miss(&candidates[1]) < miss(&candidates[0]) {
                candidates[1]
            } else {
                candidates[0]
            }
        }
        (EulerJointKind::HookeYz, Some((pe, pr))) => {
            // (R_p e_y)·(R_c e_z) = 0 with R_c e_z = Rz(ψ)·(sθ cφ, −sφ, cθ cφ):
            // cφ·(w_x cψ sθ + w_y sψ sθ + w_z cθ) + sφ·(w_x sψ − w_y cψ) = 0.
            let th = pe[1] + val(theta).expect("validated");
            let ps = pe[2] + val(psi).expect("validated");
            let w = [pr[0][1], pr[1][1], pr[2][1]];
            let (sth, cth) = th.sin_cos();
            let (sps, cps) = ps.sin_cos();
            let a = w[0] * cps * sth + w[1] * sps * sth + w[2] * cth;
            let b = w[0] * sps - w[1] * cps;
            let ph = (-(a / b)).atan();
            [ph, th, ps]
        }
    }
}
