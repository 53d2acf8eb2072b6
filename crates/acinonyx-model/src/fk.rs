//! Forward kinematics, generic over the scalar so the same code yields values (`f64`) and exact
//! Jacobians (forward-mode dual numbers from `num-dual`). [`Skeleton::markers_with_jacobian`] is the fast
//! path the solvers use: analytic from the joint axes (relative convention), or from dual numbers over
//! the absolute-angle logic only plus per-link angular-velocity Jacobians (euler-difference convention).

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

/// Rz(ψ)·Ry(θ)·Rx(φ), active (body → world) for absolute Euler angles. Closed form; the entries are
/// those of the two matrix products (same operations, so the same values).
pub fn euler_zyx<T: Real>(phi: T, theta: T, psi: T) -> Mat3<T> {
    zyx_from_sin_cos(phi.sin_cos(), theta.sin_cos(), psi.sin_cos())
}

/// [`euler_zyx`] from the (sin, cos) pairs of φ, θ and ψ.
fn zyx_from_sin_cos<T: Real>((sf, cf): (T, T), (st, ct): (T, T), (sp, cp): (T, T)) -> Mat3<T> {
    let (cpst, spst) = (cp * st, sp * st);
    let y = y_axis_from_sin_cos((sf, cf), (st, ct), (sp, cp));
    [
        [cp * ct, y[0], sp * sf + cpst * cf],
        [sp * ct, y[1], -(cp * sf) + spst * cf],
        [-st, y[2], ct * cf],
    ]
}

/// The rotated y axis R·e_y = Rz(ψ)·(sθ sφ, cφ, cθ sφ) from the (sin, cos) of (φ, θ, ψ): column 1 of
/// [`euler_zyx`], computed the same way.
fn y_axis_from_sin_cos<T: Real>((sf, cf): (T, T), (st, ct): (T, T), (sp, cp): (T, T)) -> [T; 3] {
    [-sp * cf + (cp * st) * sf, cp * cf + (sp * st) * sf, ct * sf]
}

/// Ry(a) in `f64`, the same operations as [`rot`].
fn rot_y(a: f64) -> Mat3<f64> {
    rot(Axis::Y, a)
}

/// The z-y-x Euler angles (φ, θ, ψ) of a rotation, in the chart nearest `near` = (φ, θ, ψ) of reference:
/// of the two triples (φ₀, θ₀, ψ₀) with θ₀ = asin(−R₂₀) ∈ [−π/2, π/2] and (φ₀ + π, π − θ₀, ψ₀ + π), the
/// one whose θ (shifted by a multiple of 2π) is nearest `near[1]`, with φ and ψ shifted by multiples of
/// 2π to lie nearest `near[0]` and `near[2]`. For a hinge link `near` is its parent's roll and yaw and
/// its parent's pitch plus the hinge angle, so that a leg swinging past horizontal keeps a continuous
/// pitch beyond ±π/2, as the monocular paper's absolute angles do. Values only (no derivatives).
pub fn euler_of_rotation(r: &Mat3<f64>, near: [f64; 3]) -> [f64; 3] {
    use std::f64::consts::{PI, TAU};
    let th0 = (-r[2][0]).clamp(-1.0, 1.0).asin();
    let (ph0, ps0) = (r[2][1].atan2(r[2][2]), r[1][0].atan2(r[0][0]));
    let shift = |v: f64, to: f64| v + ((to - v) / TAU).round() * TAU;
    let (a, b) = (shift(th0, near[1]), shift(PI - th0, near[1]));
    let (ph, th, ps) = if (a - near[1]).abs() <= (b - near[1]).abs() {
        (ph0, a, ps0)
    } else {
        (ph0 + PI, b, ps0 + PI)
    };
    [shift(ph, near[0]), th, shift(ps, near[2])]
}

/// `x.sin_cos()` of a dual number whose real part's (sin, cos) is known.
fn dual_sin_cos<const B: usize>(
    x: DualSVec64<B>,
    (s, c): (f64, f64),
) -> (DualSVec64<B>, DualSVec64<B>) {
    (
        DualSVec64::new(s, x.eps * c),
        DualSVec64::new(c, x.eps * -s),
    )
}

fn col<T: Copy>(m: &Mat3<T>, j: usize) -> [T; 3] {
    [m[0][j], m[1][j], m[2][j]]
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
    /// For `hinge-y` links the angles of their rotation in the chart of [`euler_of_rotation`], as values
    /// only (their dual parts are zero: nothing downstream needs them).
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
        self.frames_masked(q, None)
    }

    /// [`Skeleton::frames`] of the links on the chains `rows` (see `link_rows`; all links without);
    /// the frames of the others are zero placeholders.
    fn frames_masked<T: Real>(&self, q: &[T], rows: Option<&[Option<usize>]>) -> Frames<T> {
        assert_eq!(q.len(), self.n_coords(), "coordinate vector length");
        let n = self.links.len();
        let z = c::<T>(0.0);
        let mut f = Frames {
            rotation: Vec::with_capacity(n),
            origin: Vec::with_capacity(n),
            euler: Vec::with_capacity(n),
        };
        for (l, link) in self.links.iter().enumerate() {
            if skipped(rows, l) {
                f.rotation.push([[z; 3]; 3]);
                f.origin.push([z; 3]);
                f.euler.push([z; 3]);
                continue;
            }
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
                    kind: EulerJointKind::HingeY,
                    theta,
                    ..
                } => {
                    let pi = link.parent.expect("validated: a hinge has a parent");
                    let a = get(q, theta.expect("validated: a hinge has an angle"));
                    let r = matmul(&f.rotation[pi], &rot(Axis::Y, a));
                    let pe = f.euler[pi];
                    let near = [pe[0].re(), pe[1].re() + a.re(), pe[2].re()];
                    let e = euler_of_rotation(&r.map(|row| row.map(|v| v.re())), near);
                    (r, e.map(c::<T>))
                }
                Joint::Euler {
                    kind,
                    phi,
                    theta,
                    psi,
                } => {
                    let parent = link.parent.map(|p| {
                        let r = &f.rotation[p];
                        (f.euler[p], move || (col(r, 1), col(r, 0).map(|v| v.re())))
                    });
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

    /// Positions of the listed markers only (`markers` may repeat indices), evaluating only the links on
    /// their kinematic chains; equal bit for bit to the same entries of [`Skeleton::markers`].
    /// Panics if a marker index is out of range.
    pub fn markers_subset(&self, q: &[f64], markers: &[usize]) -> Vec<[f64; 3]> {
        let (rows, _) = self.link_rows(markers);
        let f = self.frames_masked(q, Some(&rows));
        markers
            .iter()
            .map(|&i| {
                let m = &self.markers[i];
                add3(f.origin[m.link], matvec_f(&f.rotation[m.link], &m.offset))
            })
            .collect()
    }

    /// The links on the kinematic chains of `markers` (their links and all ancestors): per link its
    /// row among those links in link order (None off the chains), and their number.
    fn link_rows(&self, markers: &[usize]) -> (Vec<Option<usize>>, usize) {
        let mut on = vec![false; self.links.len()];
        for &i in markers {
            assert!(i < self.n_markers(), "marker index {i} out of range");
            let mut l = Some(self.markers[i].link);
            while let Some(li) = l.filter(|&li| !on[li]) {
                on[li] = true;
                l = self.links[li].parent;
            }
        }
        let mut n = 0;
        let rows = on
            .iter()
            .map(|&o| {
                let r = o.then_some(n);
                n += usize::from(o);
                r
            })
            .collect();
        (rows, n)
    }

    /// Frames from absolute coordinates of the euler-difference convention: the root position followed by
    /// the absolute (φ, θ, ψ) of every link in link order (the monocular paper's 54-vector `q`).
    /// [`Skeleton::coords_from_absolute`] gives the skeleton's own coordinates of the same pose.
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

    /// The skeleton's coordinates of the pose given by absolute coordinates (the layout of
    /// [`Skeleton::frames_from_absolute`]; euler-difference convention only): root position and angles,
    /// the angle differences of free, revolute-y and hooke-yz joints, and the hinge angle of each hinge-y
    /// link, α with R_parentᵀ·R_link = Ry(α) (the nearest such rotation where the absolute angles satisfy
    /// the hinge constraint only approximately: α = atan2(M₀₂ − M₂₀, M₀₀ + M₂₂) of M = R_parentᵀ R_link).
    /// Forward kinematics of the result reproduces the pose wherever the absolute angles satisfy the
    /// joint constraints.
    pub fn coords_from_absolute(&self, q_abs: &[f64]) -> Option<Vec<f64>> {
        let f = self.frames_from_absolute(q_abs)?;
        let mut q = vec![0.0; self.n_coords()];
        for (k, r) in self.root_position().iter().enumerate() {
            q[r.index] = q_abs[k] * r.sign;
        }
        for (l, link) in self.links.iter().enumerate() {
            let Joint::Euler {
                kind,
                phi,
                theta,
                psi,
            } = link.joint
            else {
                return None;
            };
            let e = f.euler[l];
            match (kind, link.parent) {
                (EulerJointKind::HingeY, Some(pi)) => {
                    let (rp, rc) = (&f.rotation[pi], &f.rotation[l]);
                    let m = |i: usize, j: usize| (0..3).map(|k| rp[k][i] * rc[k][j]).sum::<f64>();
                    let a = (m(0, 2) - m(2, 0)).atan2(m(0, 0) + m(2, 2));
                    let t = theta.expect("validated: a hinge has an angle");
                    q[t.index] = a * t.sign;
                }
                _ => {
                    let pe = link.parent.map_or([0.0; 3], |pi| f.euler[pi]);
                    for (k, r) in [phi, theta, psi].into_iter().enumerate() {
                        if let Some(r) = r {
                            q[r.index] = (e[k] - pe[k]) * r.sign;
                        }
                    }
                }
            }
        }
        Some(q)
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

    /// The absolute Euler angles (φ, θ, ψ) of every link in any scalar type, from the angle logic alone
    /// (no rotation matrices or origins): equal to [`Frames::euler`] of [`Skeleton::frames`]. `None` for
    /// the relative convention and for skeletons with `hinge-y` joints (their angles follow from the
    /// rotation, see [`Skeleton::link_euler_angles`]).
    pub fn euler_angles<T: Real>(&self, q: &[T]) -> Option<Vec<[T; 3]>> {
        if self.spec.convention != crate::spec::Convention::EulerDifference
            || self.links.iter().any(|l| {
                matches!(
                    l.joint,
                    Joint::Euler {
                        kind: EulerJointKind::HingeY,
                        ..
                    }
                )
            })
        {
            return None;
        }
        assert_eq!(q.len(), self.n_coords(), "coordinate vector length");
        let mut eul: Vec<[T; 3]> = Vec::with_capacity(self.links.len());
        for (l, link) in self.links.iter().enumerate() {
            let e = self.link_euler_angles(l, link.parent.map(|p| eul[p]), q);
            eul.push(e);
        }
        Some(eul)
    }

    /// The absolute Euler angles of link `l` (euler-difference convention) from its parent's absolute
    /// angles and the coordinates `q` (only the link's own joint coordinates are read), in any scalar
    /// type: one step of [`Skeleton::euler_angles`]. Panics for a relative-convention or `hinge-y` link
    /// (a hinge's rotation is its parent's times Ry(±q), see [`Skeleton::frames`]).
    pub fn link_euler_angles<T: Real>(&self, l: usize, parent: Option<[T; 3]>, q: &[T]) -> [T; 3] {
        let Joint::Euler {
            kind,
            phi,
            theta,
            psi,
        } = &self.links[l].joint
        else {
            panic!("link_euler_angles needs an euler-difference skeleton")
        };
        let parent = parent.map(|pe| {
            let axes = move || {
                let [f, t, s] = pe.map(|a| a.sin_cos());
                let (th, ps) = (pe[1].re(), pe[2].re());
                let px = [ps.cos() * th.cos(), ps.sin() * th.cos(), -th.sin()];
                (y_axis_from_sin_cos(f, t, s), px)
            };
            (pe, axes)
        });
        euler_angles(*kind, parent, q, *phi, *theta, *psi)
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
        // Each link angle as a linear map of the coordinates where it is one (None where a joint
        // constraint makes it nonlinear): root angles are coordinates, a free joint adds its coordinates
        // to the parent's angles, revolute-y and hooke-yz add theirs to the parent's pitch (and yaw), and a
        // hinge's modelled pitch is its parent's plus its hinge angle (the pitch in the hinge's plane: the
        // absolute Euler pitch wherever the hinge axis is horizontal).
        let unit = |r: CoordRef| {
            let mut row = vec![0.0; p];
            row[r.index] = r.sign;
            row
        };
        let plus = |a: &Option<Vec<f64>>, r: Option<CoordRef>| -> Option<Vec<f64>> {
            let mut row = a.clone()?;
            if let Some(r) = r {
                row[r.index] += r.sign;
            }
            Some(row)
        };
        let mut lin: Vec<[Option<Vec<f64>>; 3]> = Vec::with_capacity(self.links.len());
        for link in &self.links {
            let Joint::Euler {
                kind,
                phi,
                theta,
                psi,
            } = link.joint
            else {
                unreachable!("validated: euler-difference skeletons have euler joints only")
            };
            let pa = link.parent.map_or([None, None, None], |pi| lin[pi].clone());
            let zero = Some(vec![0.0; p]);
            let row = match (kind, link.parent) {
                (EulerJointKind::Root, _) | (_, None) => {
                    [phi, theta, psi].map(|r| r.map(unit).or_else(|| zero.clone()))
                }
                (EulerJointKind::Free, _) => {
                    [plus(&pa[0], phi), plus(&pa[1], theta), plus(&pa[2], psi)]
                }
                (EulerJointKind::RevoluteY | EulerJointKind::HingeY, _) => {
                    [None, plus(&pa[1], theta), None]
                }
                (EulerJointKind::HookeYz, _) => [None, plus(&pa[1], theta), plus(&pa[2], psi)],
            };
            lin.push(row);
        }
        for (l, link) in self.spec.links.iter().enumerate() {
            let Some(s) = link.angle_sigma else { continue };
            for k in 0..3 {
                if s[k] <= 0.0 {
                    continue;
                }
                let Some(row) = lin[l][k].clone() else {
                    return Err(crate::spec::SkeletonError::Invalid {
                        context: self.name().to_string(),
                        field: format!("links[{l}].angle_sigma[{k}]"),
                        message: "this absolute angle follows from a joint constraint (not a sum of coordinates); give it σ = 0".into(),
                    });
                };
                rows.push(row);
                sigma.push(s[k]);
            }
        }
        Ok((rows, sigma))
    }

    /// Marker positions and their Jacobian with respect to `q`: `jac[(3·l + k)·P + p] = ∂x_{l,k}/∂q_p`.
    /// Exact and analytic: for the relative convention from the joint axes, for the euler-difference
    /// convention from the derivatives of the absolute link angles (forward-mode dual numbers over the
    /// angle logic only) and the links' angular-velocity Jacobians. Positions equal [`Skeleton::markers`].
    pub fn markers_with_jacobian(&self, q: &[f64], pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let p = self.n_coords();
        assert_eq!(q.len(), p, "coordinate vector length");
        assert_eq!(pos.len(), self.n_markers());
        assert_eq!(jac.len(), 3 * self.n_markers() * p);
        match self.spec.convention {
            crate::spec::Convention::Relative => self.jac_relative(q, None, pos, jac),
            crate::spec::Convention::EulerDifference => self.jac_euler(q, None, pos, jac),
        }
    }

    /// Positions and Jacobians of the listed markers only (`markers` may repeat indices): `pos[i]` and
    /// `jac[(3·i + k)·P + p] = ∂x_{markers[i],k}/∂q_p`. Evaluates only the links on the kinematic chains
    /// of those markers (e.g. the trunk of cheetah-24 without its legs); the results equal bit for bit
    /// the matching rows of [`Skeleton::markers_with_jacobian`]. Panics on wrong lengths or an
    /// out-of-range marker index.
    pub fn markers_subset_with_jacobian(
        &self,
        q: &[f64],
        markers: &[usize],
        pos: &mut [[f64; 3]],
        jac: &mut [f64],
    ) {
        let p = self.n_coords();
        assert_eq!(q.len(), p, "coordinate vector length");
        assert_eq!(pos.len(), markers.len());
        assert_eq!(jac.len(), 3 * markers.len() * p);
        let (rows, n_rows) = self.link_rows(markers);
        let sub = Some(Subset {
            markers,
            rows: &rows,
            n_rows,
        });
        match self.spec.convention {
            crate::spec::Convention::Relative => self.jac_relative(q, sub, pos, jac),
            crate::spec::Convention::EulerDifference => self.jac_euler(q, sub, pos, jac),
        }
    }

    /// The same as [`Skeleton::markers_with_jacobian`] by running the whole forward kinematics in dual
    /// numbers (euler-difference convention); kept as the reference for tests and benchmarks.
    #[doc(hidden)]
    pub fn markers_with_jacobian_ad(&self, q: &[f64], pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let p = self.n_coords();
        assert_eq!(pos.len(), self.n_markers());
        assert_eq!(jac.len(), 3 * self.n_markers() * p);
        if self.spec.convention == crate::spec::Convention::Relative {
            return self.jac_relative(q, None, pos, jac);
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
    /// With a subset, only its links and markers (see [`Subset`]).
    fn jac_relative(&self, q: &[f64], sub: Option<Subset>, pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let p = self.n_coords();
        let n = self.links.len();
        let mask = sub.map(|s| s.rows);
        let mut rot_l: Vec<Mat3<f64>> = Vec::with_capacity(n);
        let mut org: Vec<[f64; 3]> = Vec::with_capacity(n);
        // Per link: (coordinate, sign, world axis) of its own joint rotations.
        let mut axes: Vec<Vec<(usize, f64, [f64; 3])>> = Vec::with_capacity(n);
        for (l, link) in self.links.iter().enumerate() {
            if skipped(mask, l) {
                rot_l.push([[0.0; 3]; 3]);
                org.push([0.0; 3]);
                axes.push(vec![]);
                continue;
            }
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
        for l in 0..sub.map_or(self.markers.len(), |s| s.markers.len()) {
            let m = &self.markers[sub.map_or(l, |s| s.markers[l])];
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

    /// Euler-difference convention, analytic. With e_l the absolute angles of link l (from a dual-number
    /// pass over the angle logic only), R_l = Rz(ψ)Ry(θ)Rx(φ) has dR_l = [ω_l]× R_l with the world-frame
    /// angular-velocity Jacobian ω_l = e_z ∂ψ + Rz(ψ)e_y ∂θ + Rz(ψ)Ry(θ)e_x ∂φ. A link origin then moves
    /// as ∂o_l = ∂o_parent + ω_parent × (o_l − o_parent) and a marker x on link L as ∂o_L + ω_L × (x − o_L).
    ///
    /// With a subset, only its links and markers (see [`Subset`]); the 3 × P blocks below then exist for
    /// the subset's links only, at their rows.
    fn jac_euler(&self, q: &[f64], sub: Option<Subset>, pos: &mut [[f64; 3]], jac: &mut [f64]) {
        let p = self.n_coords();
        let n = self.links.len();
        let (mask, nr) = (sub.map(|s| s.rows), sub.map_or(n, |s| s.n_rows));
        // Per link: rotation and the (sin, cos) of its angles; de[(3·r + k)·P + j] = ∂e_{l,k}/∂q_j at
        // link l's row r (= l for the whole skeleton).
        let mut rot = vec![([[0.0; 3]; 3], [(0.0, 0.0); 3]); n];
        let mut de = vec![0.0; 3 * nr * p];
        let slots = self.angle_slots();
        macro_rules! fixed {
            ($($n:literal)*) => {
                match slots.n {
                    $($n => self.euler_block::<$n>(q, &slots, 0, mask, &mut rot, &mut de),)*
                    _ => {
                        for start in (0..slots.n).step_by(16) {
                            self.euler_block::<16>(q, &slots, start, mask, &mut rot, &mut de);
                        }
                    }
                }
            };
        }
        fixed!(1 2 3 4 5 6 7 8 9 10 11 12 13 14 15 16 17 18 19 20 21 22 23 24 25 26 27 28 29 30 31 32 33 34 35 36 37 38 39 40);
        let mut org: Vec<[f64; 3]> = Vec::with_capacity(n);
        // om / jo: 3 × P blocks per row, the angular-velocity and origin Jacobians.
        let mut om = vec![0.0; 3 * nr * p];
        let mut jo = vec![0.0; 3 * nr * p];
        for (l, link) in self.links.iter().enumerate() {
            if skipped(mask, l) {
                org.push([0.0; 3]);
                continue;
            }
            let rl = row(sub, l);
            let (r, [_, _, (sp, cp)]) = rot[l];
            let o = match link.parent {
                None => {
                    let rp = link.position.expect("validated root position");
                    for (k, c) in rp.iter().enumerate() {
                        jo[3 * rl * p + k * p + c.index] += c.sign;
                    }
                    add3([get(q, rp[0]), get(q, rp[1]), get(q, rp[2])], link.origin)
                }
                Some(pi) => {
                    let o = add3(org[pi], matvec_f(&rot[pi].0, &link.origin));
                    let d = [o[0] - org[pi][0], o[1] - org[pi][1], o[2] - org[pi][2]];
                    let rpi = row(sub, pi);
                    let (head, tail) = jo.split_at_mut(3 * rl * p);
                    cross_acc(
                        &mut tail[..3 * p],
                        &head[3 * rpi * p..3 * (rpi + 1) * p],
                        &om[3 * rpi * p..3 * (rpi + 1) * p],
                        d,
                    );
                    o
                }
            };
            if let Joint::Euler {
                kind: EulerJointKind::HingeY,
                theta: Some(t),
                ..
            } = link.joint
            {
                // ω_l = ω_parent + (R_parent e_y)·∂(±q).
                let pi = link.parent.expect("validated: a hinge has a parent");
                let (v, rpi) = (col(&rot[pi].0, 1), row(sub, pi));
                let (head, tail) = om.split_at_mut(3 * rl * p);
                let w = &mut tail[..3 * p];
                w.copy_from_slice(&head[3 * rpi * p..3 * (rpi + 1) * p]);
                for k in 0..3 {
                    w[k * p + t.index] += t.sign * v[k];
                }
                org.push(o);
                continue;
            }
            let (a_theta, a_phi) = ([-sp, cp, 0.0], col(&r, 0));
            let d = &de[3 * rl * p..3 * (rl + 1) * p];
            let (dphi, dtheta, dpsi) = (&d[..p], &d[p..2 * p], &d[2 * p..]);
            for k in 0..3 {
                let w = &mut om[(3 * rl + k) * p..(3 * rl + k + 1) * p];
                for j in 0..p {
                    w[j] = a_theta[k] * dtheta[j] + a_phi[k] * dphi[j];
                    if k == 2 {
                        w[j] += dpsi[j];
                    }
                }
            }
            org.push(o);
        }
        for l in 0..sub.map_or(self.markers.len(), |s| s.markers.len()) {
            let m = &self.markers[sub.map_or(l, |s| s.markers[l])];
            let (o, i) = (org[m.link], m.link);
            let x = add3(o, matvec_f(&rot[i].0, &m.offset));
            pos[l] = x;
            let ri = row(sub, i);
            cross_acc(
                &mut jac[3 * l * p..3 * (l + 1) * p],
                &jo[3 * ri * p..3 * (ri + 1) * p],
                &om[3 * ri * p..3 * (ri + 1) * p],
                [x[0] - o[0], x[1] - o[1], x[2] - o[2]],
            );
        }
    }

    /// Derivative slots for the dual-number pass over the absolute angles.
    fn angle_slots(&self) -> Slots {
        let p = self.n_coords();
        let mut slot = vec![None; p];
        let mut end = vec![0; self.links.len()];
        let (mut n, mut tree) = (0, true);
        for (l, link) in self.links.iter().enumerate() {
            let mut e = link.parent.map_or(0, |pi| end[pi]);
            for r in joint_coords(link) {
                tree &= slot[r.index].is_none();
                slot[r.index] = Some(e);
                e += 1;
            }
            end[l] = e;
            n = n.max(e);
        }
        if !tree {
            return Slots {
                slot: (0..p).map(Some).collect(),
                n: p,
                tree,
            };
        }
        Slots { slot, n, tree }
    }

    /// Absolute link angles (as the rotation R_l and the angles' (sin, cos), into `rot`) and their
    /// derivatives with respect to the coordinates whose slots are `start..start + B` (into the matching
    /// columns of `de`, layout as in `jac_euler`). Links off the chains `mask` are skipped (`rot` left
    /// as it is), and `de` is indexed by the rows of `mask`.
    fn euler_block<const B: usize>(
        &self,
        q: &[f64],
        slots: &Slots,
        start: usize,
        mask: Option<&[Option<usize>]>,
        rot: &mut [LinkRot],
        de: &mut [f64],
    ) {
        let p = q.len();
        let block = start..start + B;
        let qd: Vec<DualSVec64<B>> = (0..p)
            .map(|i| {
                let d = DualSVec64::<B>::from_re(q[i]);
                match slots.slot[i] {
                    Some(s) if block.contains(&s) => d.derivative(s - start),
                    _ => d,
                }
            })
            .collect();
        let mut eul: Vec<[DualSVec64<B>; 3]> = Vec::with_capacity(self.links.len());
        for (l, link) in self.links.iter().enumerate() {
            if skipped(mask, l) {
                eul.push([DualSVec64::from_re(0.0); 3]);
                continue;
            }
            let Joint::Euler {
                kind,
                phi,
                theta,
                psi,
            } = &link.joint
            else {
                unreachable!("validated: euler-difference skeletons have euler joints only")
            };
            if *kind == EulerJointKind::HingeY {
                // R = R_parent·Ry(±q): no angle derivatives (its ω comes from the hinge axis in
                // `jac_euler`), and no child needs its Euler angles (children of hinges are hinges).
                let pi = link.parent.expect("validated: a hinge has a parent");
                let a = get(q, theta.expect("validated: a hinge has an angle"));
                rot[l] = (matmul(&rot[pi].0, &rot_y(a)), [(0.0, 1.0); 3]);
                eul.push([DualSVec64::from_re(0.0); 3]);
                continue;
            }
            let parent = link.parent.map(|pi| {
                let (pe, px, sc) = (eul[pi], col(&rot[pi].0, 0), rot[pi].1);
                let axes = move || {
                    let [f, t, p] = [0, 1, 2].map(|k| dual_sin_cos(pe[k], sc[k]));
                    (y_axis_from_sin_cos(f, t, p), px)
                };
                (pe, axes)
            });
            let el = euler_angles(*kind, parent, &qd, *phi, *theta, *psi);
            let sc = el.map(|v| v.re.sin_cos());
            rot[l] = (zyx_from_sin_cos(sc[0], sc[1], sc[2]), sc);
            let rl = mask.map_or(l, |m| m[l].expect("on a chain"));
            for k in 0..3 {
                let Some(v) = &el[k].eps.0 else { continue };
                let row = &mut de[(3 * rl + k) * p..(3 * rl + k + 1) * p];
                if slots.tree {
                    // The angles move only with the joint coordinates of the root path (distinct slots).
                    let mut a = Some(l);
                    while let Some(ai) = a {
                        for r in joint_coords(&self.links[ai]) {
                            match slots.slot[r.index] {
                                Some(s) if block.contains(&s) => row[r.index] = v[s - start],
                                _ => {}
                            }
                        }
                        a = self.links[ai].parent;
                    }
                } else {
                    for j in start..(start + B).min(p) {
                        row[j] = v[j - start];
                    }
                }
            }
            eul.push(el);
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

/// The markers a Jacobian is wanted for, and the links on their chains (closed under `parent`).
#[derive(Clone, Copy)]
struct Subset<'a> {
    /// Marker indices, in output order.
    markers: &'a [usize],
    /// Per link: its row among the chain links, in link order (None: on no chain of `markers`).
    rows: &'a [Option<usize>],
    /// Number of chain links.
    n_rows: usize,
}

/// Whether link `l` is off the chains `rows` (never without a subset).
#[inline]
fn skipped(rows: Option<&[Option<usize>]>, l: usize) -> bool {
    rows.is_some_and(|r| r[l].is_none())
}

/// Row of chain link `l` in the per-link scratch blocks: `l` itself without a subset.
#[inline]
fn row(sub: Option<Subset>, l: usize) -> usize {
    sub.map_or(l, |s| s.rows[l].expect("on a chain"))
}

/// A link's world-from-link rotation and the (sin, cos) of its absolute angles (φ, θ, ψ).
type LinkRot = (Mat3<f64>, [(f64, f64); 3]);

/// Jacobian compression of the dual-number angle pass: coordinates that never move the same link's
/// angles share a derivative slot. In tree mode (every coordinate in at most one joint) a link's joint
/// coordinates get slots after its parent's, so the coordinates of any root path have distinct slots;
/// otherwise every coordinate has its own slot.
struct Slots {
    /// Slot per coordinate (None: moves no angle).
    slot: Vec<Option<usize>>,
    /// Number of slots.
    n: usize,
    /// Tree mode (see above).
    tree: bool,
}

/// The coordinates of a link's euler-difference joint that move Euler angles in the dual-number pass
/// (a hinge's angle moves only hinges, whose angular velocity is analytic).
fn joint_coords(link: &crate::spec::Link) -> impl Iterator<Item = CoordRef> {
    match &link.joint {
        Joint::Euler {
            kind: EulerJointKind::HingeY,
            ..
        } => [None; 3],
        Joint::Euler {
            phi, theta, psi, ..
        } => [*phi, *theta, *psi],
        Joint::Relative(_) => [None; 3],
    }
    .into_iter()
    .flatten()
}

/// `out = base + ω × d` for 3 × P row blocks `base` and `om` (rows x, y, z of P columns each).
fn cross_acc(out: &mut [f64], base: &[f64], om: &[f64], d: [f64; 3]) {
    let p = out.len() / 3;
    let (w0, w1, w2) = (&om[..p], &om[p..2 * p], &om[2 * p..3 * p]);
    let (o0, rest) = out.split_at_mut(p);
    let (o1, o2) = rest.split_at_mut(p);
    for j in 0..p {
        o0[j] = base[j] + (w1[j] * d[2] - w2[j] * d[1]);
        o1[j] = base[p + j] + (w2[j] * d[0] - w0[j] * d[2]);
        o2[j] = base[2 * p + j] + (w0[j] * d[1] - w1[j] * d[0]);
    }
}

/// Absolute Euler angles of a link from its parent's and its joint coordinates. `parent` is the parent's
/// absolute angles and a function giving what the constrained joints need besides: the parent's rotated
/// y axis R_p·e_y (in `T`) and its x axis R_p·e_x (real parts only; it just picks a branch).
fn euler_angles<T: Real, A: FnOnce() -> ([T; 3], [f64; 3])>(
    kind: EulerJointKind,
    parent: Option<([T; 3], A)>,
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
        (EulerJointKind::RevoluteY, Some((pe, axes))) => {
            // Child y axis must equal the parent's: v = R_p e_y = Rz(ψ)·(sθ sφ, cφ, cθ sφ).
            let th = pe[1] + val(theta).expect("validated");
            let (v, px) = axes();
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
            let a_v = atan2(v[1], v[0]);
            let solve = |ph: T| {
                let (sph, cph) = ph.sin_cos();
                [ph, th, a_v - atan2(cph, sth * sph)]
            };
            // Pick the branch on real parts (plain f64), then evaluate only that one in `T`.
            let (ph1_re, sth_re, a_v_re) = (ph1.re(), sth.re(), a_v.re());
            let (sc_th, dtheta) = ((sth_re, cth.re()), (th - pe[1]).re());
            let miss = |ph: f64| {
                let (sph, cph) = ph.sin_cos();
                let ps = a_v_re - cph.atan2(sth_re * sph);
                let rc = zyx_from_sin_cos((sph, cph), sc_th, ps.sin_cos());
                // (R_pᵀ R_c)[0][2] and [0][0]: column 2 / 0 of R_c dotted with the parent's x axis.
                let m02 = px[0] * rc[0][2] + px[1] * rc[1][2] + px[2] * rc[2][2];
                let m00 = px[0] * rc[0][0] + px[1] * rc[1][0] + px[2] * rc[2][0];
                let d = m02.atan2(m00) - dtheta;
                d.sin().atan2(d.cos()).abs()
            };
            if miss(std::f64::consts::PI - ph1_re) < miss(ph1_re) {
                solve(c::<T>(std::f64::consts::PI) - ph1)
            } else {
                solve(ph1)
            }
        }
        (EulerJointKind::HingeY, _) => unreachable!("hinges are evaluated from their rotation"),
        (EulerJointKind::HookeYz, Some((pe, axes))) => {
            // (R_p e_y)·(R_c e_z) = 0 with R_c e_z = Rz(ψ)·(sθ cφ, −sφ, cθ cφ):
            // cφ·(w_x cψ sθ + w_y sψ sθ + w_z cθ) + sφ·(w_x sψ − w_y cψ) = 0.
            let th = pe[1] + val(theta).expect("validated");
            let ps = pe[2] + val(psi).expect("validated");
            let (w, _) = axes();
            let (sth, cth) = th.sin_cos();
            let (sps, cps) = ps.sin_cos();
            let a = w[0] * cps * sth + w[1] * sps * sth + w[2] * cth;
            let b = w[0] * sps - w[1] * cps;
            let ph = (-(a / b)).atan();
            [ph, th, ps]
        }
    }
}
