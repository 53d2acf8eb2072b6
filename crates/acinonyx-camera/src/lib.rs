//! Camera models for acinonyx.
//!
//! The FTE engine and the solvers need to project 3D points into calibrated cameras thousands of times per
//! iteration, with derivatives, and the baselines need undistortion and triangulation. This crate provides
//! exactly that, standalone (no other acinonyx crate):
//!
//! * [`Camera`]: intrinsics ([`Intrinsics`]), lens model ([`Distortion`]: OpenCV fisheye / Kannala–Brandt
//!   k1..k4, OpenCV radial–tangential k1, k2, p1, p2, k3, or none) and pose ([`Pose`]: fixed [`Extrinsics`]
//!   X_c = R·X_w + t, or per-frame extrinsics for rotating cameras, see
//!   [`Extrinsics::rotated_about_camera_y`]); a camera on a motor ([`MotorMount`]: the camera-to-motor
//!   rotation R_CM and offset c_CM) gives each frame's extrinsics from its encoder angle;
//! * projection ([`Camera::project`]) with an analytic Jacobian ([`Camera::project_with_jacobian`],
//!   allocation-free) and a generic-scalar version for dual numbers ([`Camera::project_generic`]);
//!   formulas of fte-reference.md §3, checked against OpenCV values in the tests;
//! * undistortion to normalised coordinates ([`Camera::undistort`], Newton with a convergence check);
//! * triangulation: multi-view DLT ([`triangulate_dlt`]) and the AcinoSet TRI pairwise baseline
//!   ([`triangulate_pairwise`]);
//! * resection: a pinhole camera from world–pixel pairs by the DLT ([`dlt_resection`]), the start of a
//!   calibration fit;
//! * construction from OpenCV-style K, d, R, t with validation ([`Camera::from_kdrt`]); Rodrigues vectors
//!   ([`rodrigues`]). Calibration files (AcinoSet scene JSON, Anipose `calibration.toml`) are read by
//!   `acinonyx-io`.
//!
//! Conventions (fte-reference.md §1): world → camera extrinsics, camera centre C = −Rᵀt, pixel origin at
//! the top-left pixel with x right and y down, on the raw (distorted) image.

#![warn(missing_docs)]

mod camera;
mod lens;
mod mount;
mod resection;
pub mod rodrigues;
mod triangulate;

pub use camera::{
    ry_passive, Camera, CameraError, Extrinsics, Mat3, ModelHint, Pose, MIN_DEPTH, ORTHONORMAL_TOL,
};
pub use lens::{Distortion, Intrinsics, Mat2, FISHEYE_R_EPS2};
pub use mount::{published_angle, r_cm_from_angles, turn_camera_point, MotorMount, COUNTS_PER_REV};
pub use resection::{dlt_resection, Resection};
pub use triangulate::{triangulate_dlt, triangulate_normalised, triangulate_pairwise};
