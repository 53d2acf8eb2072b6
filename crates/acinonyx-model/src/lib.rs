//! # acinonyx-model
//!
//! Skeletons as data. A [`Skeleton`] is a kinematic tree (links, parents, joints, marker offsets, joint
//! limits, per-coordinate model σ, optional masses) read from a documented TOML/JSON file
//! ([`spec`]) or built in ([`builtin`]: `acinoset`, `cheetah-24`). Forward kinematics ([`fk`]) is generic
//! over the scalar type, so the same code gives positions in `f64` and exact Jacobians through the
//! dual numbers of `num-dual` — the solver never sees finite differences. Marker Jacobians
//! ([`Skeleton::markers_with_jacobian`]) are analytic, with dual numbers only where the joint
//! constraints make the absolute link angles nonlinear in the coordinates.

pub mod builtin;
pub mod fk;
pub mod spec;

pub use builtin::{
    acinoset, builtin, check_animal, cheetah24, cheetah_params, skeleton_named, CheetahParams,
    BUILTIN_NAMES, CHEETAH24_COORDS, CHEETAH_ANIMALS,
};
pub use fk::{Frames, Real};
pub use spec::{
    Foot, FootSpec, MarkerSpec, Motor, MotorSpec, Skeleton, SkeletonError, SkeletonSpec,
};
