//! The skeleton file format (TOML or JSON) and its validation into a [`Skeleton`].
//!
//! A skeleton is a kinematic tree of *links*. Each link has a parent (or none, for the single root), an
//! origin given in the parent's frame relative to the parent's origin, and a joint that says how the link's
//! rotation follows from the generalised coordinates. *Markers* are points fixed in a link's frame.
//! Coordinates carry the model standard deviation of the constant-acceleration model and optional hard
//! bounds (joint limits).
//!
//! Two conventions for rotations exist in the cheetah literature and both are data here:
//!
//! * `relative` (AcinoSet): `world_from_link = world_from_parent · R(a₁, ±q) · R(a₂, ±q) · …`, active
//!   elementary rotations applied in the listed order (intrinsic). The root's parent is the world.
//! * `euler-difference` (the monocular paper's 24-marker cheetah): every link has *absolute* Euler angles
//!   (φ, θ, ψ) with `world_from_link = Rz(ψ)·Ry(θ)·Rx(φ)`; the coordinates are differences of those angles
//!   between a link and its parent. Joint kinds: `root` (absolute angles), `free` (child = parent ± q per
//!   angle), `revolute-y` (θ given, φ and ψ solved so the child's y axis equals the parent's), `hinge-y`
//!   (a hinge about the parent's y axis given by its hinge angle: `world_from_link = world_from_parent ·
//!   Ry(±q)`; the link's absolute angles are those of that rotation), `hooke-yz` (θ and ψ given, φ solved
//!   so that the child's z axis is orthogonal to the parent's y axis).
//!
//! `revolute-y` and `hinge-y` describe the same joint in two coordinates. The Euler difference of
//! `revolute-y` does not determine the pose: for a given child pitch θ two hinge angles satisfy the
//! constraint (the link's x axis is then at the same height on either side of its lowest point), so a
//! rule must pick one, and where the hinge axis is tilted (a rolled parent) the pitch folds back before
//! ±π/2, so no Euler difference reaches the poses past it smoothly. The hinge angle of `hinge-y` is one
//! number per pose and moves the link smoothly all the way round.
//!
//! A coordinate reference is its name, optionally prefixed by `-` to enter with the opposite sign.

use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// How link rotations are composed; see the module documentation.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum Convention {
    /// AcinoSet: chained elementary rotations relative to the parent.
    Relative,
    /// Absolute z-y-x Euler angles per link; coordinates are angle differences.
    EulerDifference,
}

/// Coordinate axis of an elementary rotation.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Roll axis.
    X,
    /// Pitch axis.
    Y,
    /// Yaw axis.
    Z,
}

/// One generalised coordinate.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CoordinateSpec {
    /// Column name in `states.csv`.
    pub name: String,
    /// Standard deviation of the constant-acceleration model (units per s², per frame step); 0 = unmodelled.
    pub sigma: f64,
    /// Lower joint limit (hard bound), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lower: Option<f64>,
    /// Upper joint limit (hard bound), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub upper: Option<f64>,
}

/// One elementary rotation of a `relative` joint.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RotationSpec {
    /// Axis of the active rotation.
    pub axis: Axis,
    /// Coordinate name, `-name` for the negated coordinate.
    pub coordinate: String,
}

/// Joint kinds of the `euler-difference` convention.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum EulerJointKind {
    /// Absolute angles (the root link).
    Root,
    /// Three independent angle differences (missing ones copy the parent's angle).
    Free,
    /// Hinge about the parent's y axis: θ given, φ and ψ follow (two branches; see the module docs).
    RevoluteY,
    /// Hinge about the parent's y axis given by its hinge angle: R_link = R_parent·Ry(±q). Its children
    /// must be `hinge-y` links too (none of them needs this link's Euler angles).
    HingeY,
    /// Universal joint: θ and ψ given, φ follows from (R_p e_y)·(R_c e_z) = 0.
    HookeYz,
}

/// An `euler-difference` joint.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct EulerJointSpec {
    /// Joint kind.
    pub kind: EulerJointKind,
    /// Roll coordinate (root, free).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phi: Option<String>,
    /// Pitch coordinate.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub theta: Option<String>,
    /// Yaw coordinate (root, free, hooke-yz).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub psi: Option<String>,
}

/// One link of the tree.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LinkSpec {
    /// Unique name.
    pub name: String,
    /// Parent link; exactly one link (the root, listed first) has none. Parents precede children.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub parent: Option<String>,
    /// Origin in the parent's frame, relative to the parent's origin (metres).
    #[serde(default)]
    pub origin: [f64; 3],
    /// Root only: the three coordinates giving the root origin in the world frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position: Option<[String; 3]>,
    /// `relative` convention: elementary rotations applied in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub rotations: Vec<RotationSpec>,
    /// `euler-difference` convention: the joint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint: Option<EulerJointSpec>,
    /// Mass in kg (needed for the centre of mass and physics).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass: Option<f64>,
    /// Centre of mass in the link frame, relative to the link origin.
    #[serde(default)]
    pub com: [f64; 3],
    /// Principal moments of inertia about the COM along the link axes (kg m²).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<[f64; 3]>,
    /// `euler-difference` convention: model σ of the link's absolute (φ, θ, ψ) for the constant-acceleration
    /// model (0 = unmodelled). When any link has it, the model acts on these absolute angles (as the
    /// monocular paper does) instead of on the angle coordinates.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle_sigma: Option<[f64; 3]>,
}

/// A marker (keypoint) fixed in a link frame.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MarkerSpec {
    /// Name, matched against the body-part names of the 2D detections.
    pub name: String,
    /// Link the marker is attached to.
    pub link: String,
    /// Offset in the link frame relative to the link origin (metres).
    #[serde(default)]
    pub offset: [f64; 3],
    /// Measurement standard deviation in pixels (the weight of its reprojection residual is 1/σ).
    pub sigma_px: f64,
}

/// A motor: torques between two links about axes of the first one (for physics).
///
/// A torque τ about axis `a` acts as the world-frame torque `τ·(R_parent e_a)` on `parent` and its opposite on
/// `child`; each axis is one torque degree of freedom, named `{name}_{axis}`. `parent` is the link whose axes
/// the torques are about (it need not be the child's parent in the tree).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Unique name.
    pub name: String,
    /// Link whose axes the torques are about and which receives +τ.
    pub parent: String,
    /// Link that receives −τ.
    pub child: String,
    /// Axes of `parent`, e.g. `"xyz"`, `"yz"`, `"y"` (each once).
    pub axes: String,
}

/// A foot: a contact point fixed in a link (for physics and contact detection).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FootSpec {
    /// Unique name (e.g. `HFL_foot`).
    pub name: String,
    /// Link the contact point is fixed to.
    pub link: String,
    /// Offset in the link frame relative to the link origin (metres).
    #[serde(default)]
    pub offset: [f64; 3],
}

/// The file format: a whole skeleton.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SkeletonSpec {
    /// Skeleton name.
    pub name: String,
    /// Free text.
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
    /// Rotation convention.
    pub convention: Convention,
    /// Generalised coordinates, in `states.csv` column order.
    pub coordinates: Vec<CoordinateSpec>,
    /// Links, parents first.
    pub links: Vec<LinkSpec>,
    /// Markers, in output order.
    pub markers: Vec<MarkerSpec>,
    /// Optional motors (torque degrees of freedom), in output order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub motors: Vec<MotorSpec>,
    /// Optional feet (contact points), in output order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub feet: Vec<FootSpec>,
}

/// Why a skeleton file was rejected.
#[derive(Debug, thiserror::Error)]
pub enum SkeletonError {
    /// File could not be read.
    #[error("{path}: cannot read skeleton file: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// File is not valid TOML/JSON of the skeleton schema.
    #[error("{path}: not a valid skeleton file: {message}")]
    Parse {
        /// File.
        path: String,
        /// Parser message (includes line and column).
        message: String,
    },
    /// File parsed but is inconsistent.
    #[error("{context}: {field}: {message}")]
    Invalid {
        /// File or skeleton name.
        context: String,
        /// Offending field, e.g. `links[3].parent`.
        field: String,
        /// What was expected.
        message: String,
    },
}

/// A signed reference to a coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CoordRef {
    /// Index into the coordinate vector.
    pub index: usize,
    /// +1 or −1.
    pub sign: f64,
}

/// A compiled joint.
#[derive(Clone, Debug, PartialEq)]
pub enum Joint {
    /// Chained elementary rotations (relative convention).
    Relative(Vec<(Axis, CoordRef)>),
    /// Euler-difference joint with (φ, θ, ψ) references.
    Euler {
        /// Kind.
        kind: EulerJointKind,
        /// Roll.
        phi: Option<CoordRef>,
        /// Pitch.
        theta: Option<CoordRef>,
        /// Yaw.
        psi: Option<CoordRef>,
    },
}

/// A compiled link.
#[derive(Clone, Debug, PartialEq)]
pub struct Link {
    /// Name.
    pub name: String,
    /// Parent index (always smaller than this link's index), None for the root.
    pub parent: Option<usize>,
    /// Origin offset in the parent frame.
    pub origin: [f64; 3],
    /// Root position coordinates.
    pub position: Option<[CoordRef; 3]>,
    /// Joint.
    pub joint: Joint,
    /// Mass (kg).
    pub mass: Option<f64>,
    /// COM in the link frame.
    pub com: [f64; 3],
    /// Principal moments of inertia about the COM along the link axes (kg m²).
    pub inertia: Option<[f64; 3]>,
}

/// A compiled marker.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    /// Name.
    pub name: String,
    /// Link index.
    pub link: usize,
    /// Offset in the link frame.
    pub offset: [f64; 3],
    /// Pixel σ.
    pub sigma_px: f64,
}

/// A compiled motor.
#[derive(Clone, Debug, PartialEq)]
pub struct Motor {
    /// Name.
    pub name: String,
    /// Link whose axes the torques are about (receives +τ).
    pub parent: usize,
    /// Link receiving −τ.
    pub child: usize,
    /// Axes, one torque degree of freedom each.
    pub axes: Vec<Axis>,
}

/// A compiled foot.
#[derive(Clone, Debug, PartialEq)]
pub struct Foot {
    /// Name.
    pub name: String,
    /// Link index.
    pub link: usize,
    /// Offset in the link frame.
    pub offset: [f64; 3],
}

/// A validated skeleton, ready for forward kinematics.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    /// The specification it was built from (kept for writing it back out).
    pub spec: SkeletonSpec,
    /// Links, parents first.
    pub links: Vec<Link>,
    /// Markers.
    pub markers: Vec<Marker>,
    /// Motors (empty if the file has none).
    pub motors: Vec<Motor>,
    /// Feet (empty if the file has none).
    pub feet: Vec<Foot>,
}

fn invalid(ctx: &str, field: impl Into<String>, message: impl Into<String>) -> SkeletonError {
    SkeletonError::Invalid {
        context: ctx.to_string(),
        field: field.into(),
        message: message.into(),
    }
}

fn finite3(ctx: &str, field: &str, v: &[f64; 3]) -> Result<(), SkeletonError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(invalid(ctx, field, "expected three finite numbers"))
    }
}

impl Skeleton {
    /// Validate a specification. `ctx` names the source (file path or built-in name) in errors.
    pub fn from_spec(spec: SkeletonSpec, ctx: &str) -> Result<Self, SkeletonError> {
        let mut coord_index = BTreeMap::new();
        for (i, c) in spec.coordinates.iter().enumerate() {
            let f = format!("coordinates[{i}]");
            if c.name.is_empty() || c.name.starts_with('-') {
                return Err(invalid(
                    ctx,
                    f,
                    "a coordinate needs a name not starting with '-'",
                ));
            }
            if coord_index.insert(c.name.clone(), i).is_some() {
                return Err(invalid(
                    ctx,
                    f,
                    format!("duplicate coordinate name '{}'", c.name),
                ));
            }
            if !(c.sigma.is_finite() && c.sigma >= 0.0) {
                return Err(invalid(ctx, f + ".sigma", "expected a finite number ≥ 0"));
            }
            let (lo, hi) = (
                c.lower.unwrap_or(f64::NEG_INFINITY),
                c.upper.unwrap_or(f64::INFINITY),
            );
            if lo.is_nan() || hi.is_nan() || lo > hi {
                return Err(invalid(
                    ctx,
                    f,
                    format!("bounds [{lo}, {hi}] are not an interval"),
                ));
            }
        }
        let mut used = vec![0usize; spec.coordinates.len()];
        let mut resolve = |field: &str, s: &str| -> Result<CoordRef, SkeletonError> {
            let (sign, name) = match s.strip_prefix('-') {
                Some(n) => (-1.0, n),
                None => (1.0, s),
            };
            match coord_index.get(name) {
                Some(&index) => {
                    used[index] += 1;
                    Ok(CoordRef { index, sign })
                }
                None => Err(invalid(ctx, field, format!("unknown coordinate '{name}'"))),
            }
        };
        let mut link_index = BTreeMap::new();
        let mut links = Vec::with_capacity(spec.links.len());
        for (i, l) in spec.links.iter().enumerate() {
            let f = format!("links[{i}]");
            if link_index.insert(l.name.clone(), i).is_some() {
                return Err(invalid(ctx, f, format!("duplicate link name '{}'", l.name)));
            }
            finite3(ctx, &format!("{f}.origin"), &l.origin)?;
            finite3(ctx, &format!("{f}.com"), &l.com)?;
            let parent = match &l.parent {
                None if i == 0 => None,
                None => {
                    return Err(invalid(
                        ctx,
                        f + ".parent",
                        "only the first link (the root) may have no parent",
                    ))
                }
                Some(p) => match link_index.get(p) {
                    Some(&pi) if pi < i => Some(pi),
                    _ => {
                        return Err(invalid(
                            ctx,
                            f + ".parent",
                            format!("parent '{p}' must be a link listed before '{}'", l.name),
                        ))
                    }
                },
            };
            let position = match (&l.position, parent) {
                (Some(p), None) => Some([
                    resolve(&format!("{f}.position[0]"), &p[0])?,
                    resolve(&format!("{f}.position[1]"), &p[1])?,
                    resolve(&format!("{f}.position[2]"), &p[2])?,
                ]),
                (None, None) => {
                    return Err(invalid(
                        ctx,
                        f + ".position",
                        "the root link needs three position coordinates",
                    ))
                }
                (Some(_), Some(_)) => {
                    return Err(invalid(
                        ctx,
                        f + ".position",
                        "only the root link has a position",
                    ))
                }
                (None, Some(_)) => None,
            };
            let joint = match spec.convention {
                Convention::Relative => {
                    if l.joint.is_some() {
                        return Err(invalid(
                            ctx,
                            f + ".joint",
                            "`joint` belongs to the euler-difference convention; use `rotations`",
                        ));
                    }
                    let mut rots = Vec::new();
                    for (k, r) in l.rotations.iter().enumerate() {
                        rots.push((
                            r.axis,
                            resolve(&format!("{f}.rotations[{k}].coordinate"), &r.coordinate)?,
                        ));
                    }
                    Joint::Relative(rots)
                }
                Convention::EulerDifference => {
                    if !l.rotations.is_empty() {
                        return Err(invalid(
                            ctx,
                            f + ".rotations",
                            "`rotations` belongs to the relative convention; use `joint`",
                        ));
                    }
                    let j = l
                        .joint
                        .as_ref()
                        .ok_or_else(|| invalid(ctx, format!("{f}.joint"), "missing joint"))?;
                    let need = |name: &str,
                                o: &Option<String>,
                                required: bool,
                                allowed: bool|
                     -> Result<(), SkeletonError> {
                        if o.is_some() && !allowed {
                            return Err(invalid(
                                ctx,
                                format!("{f}.joint.{name}"),
                                format!("not allowed for a {:?} joint", j.kind),
                            ));
                        }
                        if o.is_none() && required {
                            return Err(invalid(
                                ctx,
                                format!("{f}.joint.{name}"),
                                format!("required for a {:?} joint", j.kind),
                            ));
                        }
                        Ok(())
                    };
                    if let Some(pi) = parent {
                        let parent_hinge = matches!(
                            links.get(pi),
                            Some(Link {
                                joint: Joint::Euler {
                                    kind: EulerJointKind::HingeY,
                                    ..
                                },
                                ..
                            })
                        );
                        if parent_hinge && j.kind != EulerJointKind::HingeY {
                            return Err(invalid(
                                ctx,
                                f + ".joint.kind",
                                "the child of a hinge-y link must be a hinge-y link too",
                            ));
                        }
                    }
                    match (j.kind, parent) {
                        (EulerJointKind::Root, None) => {
                            need("phi", &j.phi, true, true)?;
                            need("theta", &j.theta, true, true)?;
                            need("psi", &j.psi, true, true)?;
                        }
                        (EulerJointKind::Root, Some(_)) => {
                            return Err(invalid(
                                ctx,
                                f + ".joint.kind",
                                "only the root link has a root joint",
                            ))
                        }
                        (_, None) => {
                            return Err(invalid(
                                ctx,
                                f + ".joint.kind",
                                "the root link needs a root joint",
                            ))
                        }
                        (EulerJointKind::Free, _) => {}
                        (EulerJointKind::RevoluteY | EulerJointKind::HingeY, _) => {
                            need("phi", &j.phi, false, false)?;
                            need("theta", &j.theta, true, true)?;
                            need("psi", &j.psi, false, false)?;
                        }
                        (EulerJointKind::HookeYz, _) => {
                            need("phi", &j.phi, false, false)?;
                            need("theta", &j.theta, true, true)?;
                            need("psi", &j.psi, true, true)?;
                        }
                    }
                    let mut r = |name: &str,
                                 o: &Option<String>|
                     -> Result<Option<CoordRef>, SkeletonError> {
                        o.as_ref()
                            .map(|s| resolve(&format!("{f}.joint.{name}"), s))
                            .transpose()
                    };
                    Joint::Euler {
                        kind: j.kind,
                        phi: r("phi", &j.phi)?,
                        theta: r("theta", &j.theta)?,
                        psi: r("psi", &j.psi)?,
                    }
                }
            };
            if let Some(m) = l.mass {
                if !(m.is_finite() && m >= 0.0) {
                    return Err(invalid(ctx, f + ".mass", "expected a finite mass ≥ 0 (kg)"));
                }
            }
            if let Some(inertia) = l.inertia {
                if !inertia.iter().all(|v| v.is_finite() && *v >= 0.0) {
                    return Err(invalid(
                        ctx,
                        f + ".inertia",
                        "expected three finite principal moments ≥ 0 (kg m²)",
                    ));
                }
            }
            links.push(Link {
                name: l.name.clone(),
                parent,
                origin: l.origin,
                position,
                joint,
                mass: l.mass,
                com: l.com,
                inertia: l.inertia,
            });
        }
        if links.is_empty() {
            return Err(invalid(ctx, "links", "a skeleton needs at least one link"));
        }
        if let Some(i) = used.iter().position(|&u| u == 0) {
            return Err(invalid(
                ctx,
                format!("coordinates[{i}]"),
                format!(
                    "coordinate '{}' is not used by any link",
                    spec.coordinates[i].name
                ),
            ));
        }
        if let Some(i) = used.iter().position(|&u| u > 1) {
            return Err(invalid(
                ctx,
                format!("coordinates[{i}]"),
                format!(
                    "coordinate '{}' is used by more than one joint",
                    spec.coordinates[i].name
                ),
            ));
        }
        let mut markers = Vec::with_capacity(spec.markers.len());
        let mut marker_names = BTreeMap::new();
        for (i, m) in spec.markers.iter().enumerate() {
            let f = format!("markers[{i}]");
            if marker_names.insert(m.name.clone(), i).is_some() {
                return Err(invalid(
                    ctx,
                    f,
                    format!("duplicate marker name '{}'", m.name),
                ));
            }
            let link = *link_index.get(&m.link).ok_or_else(|| {
                invalid(
                    ctx,
                    format!("{f}.link"),
                    format!("unknown link '{}'", m.link),
                )
            })?;
            finite3(ctx, &format!("{f}.offset"), &m.offset)?;
            if !(m.sigma_px.is_finite() && m.sigma_px > 0.0) {
                return Err(invalid(
                    ctx,
                    f + ".sigma_px",
                    "expected a finite σ > 0 (pixels)",
                ));
            }
            markers.push(Marker {
                name: m.name.clone(),
                link,
                offset: m.offset,
                sigma_px: m.sigma_px,
            });
        }
        if markers.is_empty() {
            return Err(invalid(
                ctx,
                "markers",
                "a skeleton needs at least one marker",
            ));
        }
        let mut motors = Vec::with_capacity(spec.motors.len());
        let mut motor_names = BTreeMap::new();
        for (i, m) in spec.motors.iter().enumerate() {
            let f = format!("motors[{i}]");
            if m.name.is_empty() || motor_names.insert(m.name.clone(), i).is_some() {
                return Err(invalid(
                    ctx,
                    f + ".name",
                    format!("motor name '{}' is empty or repeated", m.name),
                ));
            }
            let find = |field: &str, name: &str| {
                link_index.get(name).copied().ok_or_else(|| {
                    invalid(
                        ctx,
                        format!("{f}.{field}"),
                        format!("unknown link '{name}'"),
                    )
                })
            };
            let (parent, child) = (find("parent", &m.parent)?, find("child", &m.child)?);
            if parent == child {
                return Err(invalid(
                    ctx,
                    f + ".child",
                    "a motor acts between two different links",
                ));
            }
            let mut axes = Vec::new();
            for ch in m.axes.chars() {
                let a = match ch {
                    'x' => Axis::X,
                    'y' => Axis::Y,
                    'z' => Axis::Z,
                    _ => {
                        return Err(invalid(
                            ctx,
                            f + ".axes",
                            format!("'{}': expected letters of \"xyz\"", m.axes),
                        ))
                    }
                };
                if axes.contains(&a) {
                    return Err(invalid(
                        ctx,
                        f + ".axes",
                        format!("'{}' names an axis twice", m.axes),
                    ));
                }
                axes.push(a);
            }
            if axes.is_empty() {
                return Err(invalid(
                    ctx,
                    f + ".axes",
                    "expected at least one axis of \"xyz\"",
                ));
            }
            motors.push(Motor {
                name: m.name.clone(),
                parent,
                child,
                axes,
            });
        }
        let mut feet = Vec::with_capacity(spec.feet.len());
        let mut foot_names = BTreeMap::new();
        for (i, ft) in spec.feet.iter().enumerate() {
            let f = format!("feet[{i}]");
            if ft.name.is_empty() || foot_names.insert(ft.name.clone(), i).is_some() {
                return Err(invalid(
                    ctx,
                    f + ".name",
                    format!("foot name '{}' is empty or repeated", ft.name),
                ));
            }
            let link = *link_index.get(&ft.link).ok_or_else(|| {
                invalid(
                    ctx,
                    format!("{f}.link"),
                    format!("unknown link '{}'", ft.link),
                )
            })?;
            finite3(ctx, &format!("{f}.offset"), &ft.offset)?;
            feet.push(Foot {
                name: ft.name.clone(),
                link,
                offset: ft.offset,
            });
        }
        Ok(Skeleton {
            spec,
            links,
            markers,
            motors,
            feet,
        })
    }

    /// Read a skeleton file: `.json` as JSON, anything else as TOML (UTF-8, with or without a byte-order
    /// mark; parse errors give the physical line).
    pub fn from_file(path: &Path) -> Result<Self, SkeletonError> {
        let p = path.display().to_string();
        let text = acinonyx_text::read_text(path).map_err(|e| match e {
            acinonyx_text::TextError::Io { source, .. } => SkeletonError::Io {
                path: p.clone(),
                source,
            },
            other => SkeletonError::Parse {
                path: p.clone(),
                message: other
                    .to_string()
                    .trim_start_matches(&format!("{p}: "))
                    .to_string(),
            },
        })?;
        let json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        Self::parse(&text, json, &p)
    }

    /// Parse a skeleton file's text: JSON if `json`, else TOML; `ctx` (the file name) prefixes errors.
    pub fn parse(text: &str, json: bool, ctx: &str) -> Result<Self, SkeletonError> {
        let text = text.strip_prefix(acinonyx_text::BOM).unwrap_or(text);
        let index = acinonyx_text::LineIndex::new(text.as_bytes());
        let spec: SkeletonSpec = if json {
            serde_json::from_str(text).map_err(|e| {
                let (line, column) = acinonyx_text::json_line(text, &index, e.line(), e.column());
                let what = e.to_string();
                let what = what.split(" at line ").next().unwrap_or(&what).to_string();
                SkeletonError::Parse {
                    path: ctx.to_string(),
                    message: format!("line {line}, column {column}: {what}"),
                }
            })?
        } else {
            toml::from_str(text).map_err(|e| {
                let at = e.span().map_or(String::new(), |s| {
                    let (line, column) = index.line_column(text, s.start);
                    format!("line {line}, column {column}: ")
                });
                SkeletonError::Parse {
                    path: ctx.to_string(),
                    message: format!("{at}{}", e.message()),
                }
            })?
        };
        Self::from_spec(spec, ctx)
    }

    /// The specification as TOML text (the documented file format).
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.spec).expect("a validated skeleton always serialises")
    }

    /// Skeleton name.
    pub fn name(&self) -> &str {
        &self.spec.name
    }
    /// Number of generalised coordinates.
    pub fn n_coords(&self) -> usize {
        self.spec.coordinates.len()
    }
    /// Number of markers.
    pub fn n_markers(&self) -> usize {
        self.markers.len()
    }
    /// Coordinate names in order.
    pub fn coord_names(&self) -> Vec<&str> {
        self.spec
            .coordinates
            .iter()
            .map(|c| c.name.as_str())
            .collect()
    }
    /// Marker names in order.
    pub fn marker_names(&self) -> Vec<&str> {
        self.markers.iter().map(|m| m.name.as_str()).collect()
    }
    /// Index of a coordinate by name.
    pub fn coord_index(&self, name: &str) -> Option<usize> {
        self.spec.coordinates.iter().position(|c| c.name == name)
    }
    /// Index of a marker by name.
    pub fn marker_index(&self, name: &str) -> Option<usize> {
        self.markers.iter().position(|m| m.name == name)
    }
    /// Lower and upper bounds of every coordinate (±∞ where free).
    pub fn bounds(&self) -> (Vec<f64>, Vec<f64>) {
        let lo = self
            .spec
            .coordinates
            .iter()
            .map(|c| c.lower.unwrap_or(f64::NEG_INFINITY))
            .collect();
        let hi = self
            .spec
            .coordinates
            .iter()
            .map(|c| c.upper.unwrap_or(f64::INFINITY))
            .collect();
        (lo, hi)
    }
    /// Model σ of every coordinate.
    pub fn sigmas(&self) -> Vec<f64> {
        self.spec.coordinates.iter().map(|c| c.sigma).collect()
    }
    /// Names of the torque degrees of freedom, `{motor}_{axis}`, in order.
    pub fn motor_dof_names(&self) -> Vec<String> {
        self.motors
            .iter()
            .flat_map(|m| {
                m.axes.iter().map(move |a| {
                    let c = match a {
                        Axis::X => 'x',
                        Axis::Y => 'y',
                        Axis::Z => 'z',
                    };
                    format!("{}_{c}", m.name)
                })
            })
            .collect()
    }
    /// Number of torque degrees of freedom (one per motor axis).
    pub fn n_motor_dofs(&self) -> usize {
        self.motors.iter().map(|m| m.axes.len()).sum()
    }
    /// Index of a link by name.
    pub fn link_index(&self, name: &str) -> Option<usize> {
        self.links.iter().position(|l| l.name == name)
    }
    /// Total mass if every link has one.
    pub fn total_mass(&self) -> Option<f64> {
        self.links.iter().map(|l| l.mass).sum()
    }
    /// Coordinates giving the root position.
    pub fn root_position(&self) -> [CoordRef; 3] {
        self.links[0]
            .position
            .expect("validated: root has a position")
    }
}
