//! The crate's error type: every variant names the skeleton and the link, motor, foot or argument at fault.

use thiserror::Error;

/// Why a skeleton cannot be simulated, or an argument does not fit it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DynamicsError {
    /// A link lacks an inertial parameter the dynamics needs.
    #[error(
        "skeleton '{skeleton}': links[{index}] '{link}' has no `{field}`; rigid-body dynamics needs \
         `mass`, `com` and `inertia` on every link (see docs/skeleton-format.md)"
    )]
    MissingInertial {
        /// Skeleton name.
        skeleton: String,
        /// Link index.
        index: usize,
        /// Link name.
        link: String,
        /// `mass` or `inertia`.
        field: &'static str,
    },
    /// The skeleton's total mass is zero.
    #[error("skeleton '{0}': the total mass is zero (every link has `mass = 0`)")]
    ZeroMass(String),
    /// The skeleton has no feet but contact points were asked for.
    #[error(
        "skeleton '{0}': no feet (contact points); add a `[[feet]]` table (link + offset) to the \
         skeleton file (see docs/skeleton-format.md)"
    )]
    NoFeet(String),
    /// Too many coordinates on one root-to-link path for the derivative types.
    #[error(
        "skeleton '{skeleton}': link '{link}' depends on {n} coordinates (root path), more than the {max} \
         the dynamics supports"
    )]
    PathTooLong {
        /// Skeleton name.
        skeleton: String,
        /// The link with the longest path.
        link: String,
        /// Its number of coordinates.
        n: usize,
        /// The limit.
        max: usize,
    },
    /// An argument has the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        /// Which argument (`q`, `dq`, `tau`, ...).
        what: &'static str,
        /// Expected length.
        expected: usize,
        /// Actual length.
        got: usize,
    },
    /// An argument is not finite.
    #[error("{what}[{index}] is not finite ({value})")]
    NotFinite {
        /// Which argument.
        what: &'static str,
        /// Index of the first bad value.
        index: usize,
        /// The value.
        value: f64,
    },
}

/// Result with [`DynamicsError`].
pub type Result<T, E = DynamicsError> = std::result::Result<T, E>;
