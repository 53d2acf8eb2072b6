//! [`Dynamics`]: a skeleton validated for rigid-body dynamics (every link has mass, COM and inertia), with
//! the derivative slots of its tree and its motors and feet.

use crate::error::{DynamicsError, Result};
use acinonyx_model::spec::{Axis, Convention, Joint};
use acinonyx_model::Skeleton;

/// Standard gravity (m/s²), acting along world −z.
pub const GRAVITY: f64 = 9.81;

/// Largest number of coordinates on one root-to-link path the derivative types support.
pub const MAX_PATH_COORDS: usize = 32;

/// How a motor torque enters the equations of motion.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TorqueModel {
    /// Physical: the world-frame torque `τ·(R_parent e_axis)` on the parent and its opposite on the child;
    /// generalised force `(J_ω,parent − J_ω,child)ᵀ R_parent e_axis · τ` (world-frame angular velocities).
    #[default]
    Physical,
    /// As the monocular paper's code (physical_education's `Motor3D`) writes it: the world-frame torque
    /// vector dotted with the *body-frame* angular velocities, power `τ (R_p e)·(R_pᵀω_p − R_cᵀω_c)`. It
    /// equals [`TorqueModel::Physical`] only when the parent's rotation maps its axis onto itself (e.g. a
    /// cheetah running along −x); running along +x (yaw π) it flips the sign of x and y torques.
    PaperBodyFrame,
}

/// How the derivatives of the link kinematics are computed (the results agree to rounding).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Derivatives {
    /// `euler-difference` skeletons only: dual numbers on the joint-angle logic, closed forms for the
    /// rotations and points (several times faster; the default where it applies).
    Analytic,
    /// The skeleton's whole forward kinematics in dual numbers (any skeleton).
    DualNumbers,
}

/// Inertial parameters of one link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Body {
    pub mass: f64,
    /// COM in the link frame.
    pub com: [f64; 3],
    /// Principal moments about the COM along the link axes.
    pub inertia: [f64; 3],
}

/// One torque degree of freedom.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct TorqueDof {
    pub parent: usize,
    pub child: usize,
    /// Unit axis in the parent frame.
    pub axis: [f64; 3],
}

/// A skeleton ready for rigid-body dynamics in its own generalised coordinates.
///
/// Built by [`Dynamics::new`], which checks that every link carries `mass` and `inertia` (the COM defaults
/// to the link origin). Motors and feet come from the skeleton file's optional `[[motors]]` and `[[feet]]`
/// tables. Gravity is [`GRAVITY`] along world −z unless changed with [`Dynamics::with_gravity`].
#[derive(Clone, Debug)]
pub struct Dynamics {
    pub(crate) skeleton: Skeleton,
    pub(crate) bodies: Vec<Body>,
    /// Per link: the coordinates on its root path with their derivative slots.
    pub(crate) paths: Vec<Vec<(usize, usize)>>,
    /// Per coordinate: its derivative slot (coordinates that never move the same link share slots).
    pub(crate) slot_of: Vec<usize>,
    /// Number of slots (the longest root path).
    pub(crate) n_slots: usize,
    pub(crate) dofs: Vec<TorqueDof>,
    pub(crate) gravity: f64,
    pub(crate) torque_model: TorqueModel,
    pub(crate) derivatives: Derivatives,
    pub(crate) total_mass: f64,
}

impl Dynamics {
    /// Validates `skeleton` for dynamics: every link needs `mass` and `inertia`, the total mass must be
    /// positive, and no root path may have more than [`MAX_PATH_COORDS`] coordinates.
    pub fn new(skeleton: &Skeleton) -> Result<Self> {
        let name = skeleton.name().to_string();
        let mut bodies = Vec::with_capacity(skeleton.links.len());
        for (index, l) in skeleton.links.iter().enumerate() {
            let missing = |field| DynamicsError::MissingInertial {
                skeleton: name.clone(),
                index,
                link: l.name.clone(),
                field,
            };
            bodies.push(Body {
                mass: l.mass.ok_or_else(|| missing("mass"))?,
                com: l.com,
                inertia: l.inertia.ok_or_else(|| missing("inertia"))?,
            });
        }
        let total_mass: f64 = bodies.iter().map(|b| b.mass).sum();
        if total_mass <= 0.0 {
            return Err(DynamicsError::ZeroMass(name));
        }
        // Derivative slots: a link's joint coordinates get slots after its parent's, so the coordinates of
        // every root path have distinct slots (each coordinate belongs to exactly one joint: validated by
        // the model).
        let p = skeleton.n_coords();
        let mut slot_of = vec![usize::MAX; p];
        let mut paths: Vec<Vec<(usize, usize)>> = Vec::with_capacity(skeleton.links.len());
        for link in &skeleton.links {
            let mut path = link.parent.map_or_else(Vec::new, |pi| paths[pi].clone());
            let mut own: Vec<usize> = Vec::new();
            if let Some(pos) = link.position {
                own.extend(pos.iter().map(|c| c.index));
            }
            match &link.joint {
                Joint::Relative(rots) => own.extend(rots.iter().map(|(_, c)| c.index)),
                Joint::Euler {
                    phi, theta, psi, ..
                } => own.extend([phi, theta, psi].into_iter().flatten().map(|c| c.index)),
            }
            for (next, c) in (path.len()..).zip(own) {
                slot_of[c] = next;
                path.push((c, next));
            }
            paths.push(path);
        }
        debug_assert!(slot_of.iter().all(|&s| s != usize::MAX));
        let (longest, n_slots) = paths
            .iter()
            .enumerate()
            .map(|(l, p)| (l, p.len()))
            .max_by_key(|&(_, n)| n)
            .unwrap_or((0, 0));
        if n_slots > MAX_PATH_COORDS {
            return Err(DynamicsError::PathTooLong {
                skeleton: name,
                link: skeleton.links[longest].name.clone(),
                n: n_slots,
                max: MAX_PATH_COORDS,
            });
        }
        let dofs = skeleton
            .motors
            .iter()
            .flat_map(|m| {
                m.axes.iter().map(move |a| TorqueDof {
                    parent: m.parent,
                    child: m.child,
                    axis: match a {
                        Axis::X => [1.0, 0.0, 0.0],
                        Axis::Y => [0.0, 1.0, 0.0],
                        Axis::Z => [0.0, 0.0, 1.0],
                    },
                })
            })
            .collect();
        Ok(Dynamics {
            skeleton: skeleton.clone(),
            bodies,
            paths,
            slot_of,
            n_slots,
            dofs,
            gravity: GRAVITY,
            torque_model: TorqueModel::Physical,
            derivatives: if skeleton.spec.convention == Convention::EulerDifference {
                Derivatives::Analytic
            } else {
                Derivatives::DualNumbers
            },
            total_mass,
        })
    }

    /// The same dynamics under gravity `g` (m/s², along world −z).
    pub fn with_gravity(mut self, g: f64) -> Self {
        self.gravity = g;
        self
    }

    /// The same dynamics with another motor model.
    pub fn with_torque_model(mut self, m: TorqueModel) -> Self {
        self.torque_model = m;
        self
    }

    /// The same dynamics with another derivative method ([`Derivatives::Analytic`] needs an
    /// `euler-difference` skeleton; for others the request is ignored).
    pub fn with_derivatives(mut self, d: Derivatives) -> Self {
        if d == Derivatives::DualNumbers
            || self.skeleton.spec.convention == Convention::EulerDifference
        {
            self.derivatives = d;
        }
        self
    }

    /// The derivative method in use.
    pub fn derivatives(&self) -> Derivatives {
        self.derivatives
    }

    /// The skeleton.
    pub fn skeleton(&self) -> &Skeleton {
        &self.skeleton
    }
    /// Number of generalised coordinates P.
    pub fn n_coords(&self) -> usize {
        self.skeleton.n_coords()
    }
    /// Number of torque degrees of freedom K (one per motor axis).
    pub fn n_torques(&self) -> usize {
        self.dofs.len()
    }
    /// Number of feet F (each with a 3-D force).
    pub fn n_feet(&self) -> usize {
        self.skeleton.feet.len()
    }
    /// Total mass (kg).
    pub fn total_mass(&self) -> f64 {
        self.total_mass
    }
    /// Gravity (m/s²).
    pub fn gravity(&self) -> f64 {
        self.gravity
    }
    /// Body weight m·g (N): the unit of the monocular paper's torques (N·m per body weight) and forces.
    pub fn body_weight(&self) -> f64 {
        self.total_mass * self.gravity
    }
    /// The motor model.
    pub fn torque_model(&self) -> TorqueModel {
        self.torque_model
    }
    /// Number of coordinates on the longest root path (the width of the derivative types).
    pub fn path_width(&self) -> usize {
        self.n_slots
    }
    /// Fails unless the skeleton has feet.
    pub fn require_feet(&self) -> Result<()> {
        if self.n_feet() == 0 {
            return Err(DynamicsError::NoFeet(self.skeleton.name().into()));
        }
        Ok(())
    }
}

/// Checks the length and finiteness of an argument.
pub(crate) fn check(what: &'static str, v: &[f64], expected: usize) -> Result<()> {
    if v.len() != expected {
        return Err(DynamicsError::Length {
            what,
            expected,
            got: v.len(),
        });
    }
    if let Some(index) = v.iter().position(|x| !x.is_finite()) {
        return Err(DynamicsError::NotFinite {
            what,
            index,
            value: v[index],
        });
    }
    Ok(())
}
