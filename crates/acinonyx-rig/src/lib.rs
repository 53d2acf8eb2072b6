//! # acinonyx-rig — the rotating-camera rig's workflows
//!
//! * [`sync`]: `rig sync` — the rig's Jetson logs (tracker-reference.md §10) to a trial's per-frame encoder
//!   angles `encoder/<camera>.csv` (docs/rig-format.md), with a report of the matching;
//! * [`calibrate`]: `rig calibrate` — the camera-on-motor transform (R_CM, c_CM) and per-frame encoder
//!   errors from a static checkerboard seen while the motor turns (§9), by robust least squares on
//!   `acinonyx-solver`, written as `mount.json`;
//! * [`simulate`]: `rig simulate` — synthetic recordings for both: the closed loop of `acinonyx-tracksim`
//!   with its logs given a real recording's quirks (clock jitter, dropped frames) and the true angles, the
//!   subject's skeleton along the scenario's path ([`gait`]) filmed by the rotating and the static pair
//!   ([`capture`]: trials, truth and capture metrics), or a calibration scene with a known mount.
//!
//! The CLI wires [`cli::RigArgs`] and calls [`cli::run`].

pub mod calibrate;
pub mod capture;
pub mod cli;
pub mod gait;
pub mod simulate;
pub mod sync;
