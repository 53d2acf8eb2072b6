//! # acinonyx-synth
//!
//! Synthetic trials with known truth, and the generalisation benchmark built on them.
//!
//! * [`noise`]: the detection noise model (per marker a Gaussian core, a heavy tail of outliers and
//!   missing points, both in episodes) and its file format; the default is fitted to the development
//!   trials and compiled in ([`noise::DEFAULT_NOISE_JSON`]).
//! * [`fit`]: fitting that model to real 2-D points against the reprojections of their ground truth
//!   (`acinonyx synth fit-noise`).
//! * [`geometry`]: synthetic cameras placed relative to a trajectory (across, oblique, towards; a
//!   distance and a height above the ground) with a real camera's intrinsics.
//! * [`trial`]: a state trajectory of any skeleton seen through cameras, written as an ordinary trial
//!   folder with its truth in the output-folder format (`acinonyx synth`).
//! * [`coverage`]: the fraction of true markers inside a reconstruction's 95 % uncertainty ellipsoids.
//! * [`bench`]: the leave-one-segment-out study (`acinonyx synth benchmark`).
//! * [`cli`]: the `synth` subcommand's arguments.

pub mod bench;
pub mod cli;
pub mod coverage;
pub mod fit;
pub mod geometry;
pub mod noise;
pub mod trial;

pub use cli::{run, SynthCommand};
pub use noise::{MarkerNoise, NoiseModel};
pub use trial::{synthesise, SynthOptions, SynthTrial};
