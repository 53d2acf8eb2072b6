//! The skeleton's zero pose as the initialisation uses it: marker offsets, forward direction, trunk
//! marker and root yaw, and the zero pose placed at a heading and position.

use crate::FteError;
use acinonyx_model::Skeleton;

/// Geometry of the skeleton's zero pose that initialisation needs.
pub(crate) struct ZeroPose {
    /// Marker offsets from the root origin at q = 0 (except root position).
    pub(crate) offsets: Vec<[f64; 3]>,
    /// Forward direction angle in the xy plane at q = 0 (towards the nose).
    pub(crate) forward: f64,
    /// Index of the trunk marker (nearest the centroid).
    pub(crate) trunk: usize,
    /// Yaw coordinate of the root and its sign.
    pub(crate) yaw: (usize, f64),
}

pub(crate) fn zero_pose(sk: &Skeleton) -> Result<ZeroPose, FteError> {
    let q0 = vec![0.0; sk.n_coords()];
    let m: Vec<[f64; 3]> = sk.markers(&q0);
    let n = m.len() as f64;
    let c = [0, 1, 2].map(|k| m.iter().map(|p| p[k]).sum::<f64>() / n);
    let nose = sk.marker_index("nose").unwrap_or(0);
    let forward = (m[nose][1] - c[1]).atan2(m[nose][0] - c[0]);
    let trunk = (0..m.len())
        .min_by(|&a, &b| {
            let d = |p: &[f64; 3]| {
                (p[0] - c[0]).powi(2) + (p[1] - c[1]).powi(2) + (p[2] - c[2]).powi(2)
            };
            d(&m[a]).total_cmp(&d(&m[b]))
        })
        .expect("skeleton has markers");
    // The root's yaw: the coordinate whose change rotates the zero pose about world z.
    let yaw = find_yaw(sk).ok_or_else(|| {
        FteError::Input(format!(
            "skeleton '{}': cannot find a root yaw coordinate",
            sk.name()
        ))
    })?;
    Ok(ZeroPose {
        offsets: m,
        forward,
        trunk,
        yaw,
    })
}

/// Index of the trunk marker (the one nearest the zero pose's marker centroid): the body velocity the
/// no-side-slip term ([`crate::problem::SideSlip`]) uses.
pub fn trunk_marker(sk: &Skeleton) -> Result<usize, FteError> {
    Ok(zero_pose(sk)?.trunk)
}

fn find_yaw(sk: &Skeleton) -> Option<(usize, f64)> {
    let q0 = vec![0.0; sk.n_coords()];
    let base: Vec<[f64; 3]> = sk.markers(&q0);
    let nose = sk.marker_index("nose").unwrap_or(0);
    let root = sk.root_position();
    let centroid =
        |m: &[[f64; 3]]| [0, 1].map(|k| m.iter().map(|p| p[k]).sum::<f64>() / m.len() as f64);
    let angle = |m: &[[f64; 3]]| {
        let c = centroid(m);
        (m[nose][1] - c[1]).atan2(m[nose][0] - c[0])
    };
    (0..sk.n_coords())
        .filter(|i| !root.iter().any(|r| r.index == *i))
        .find_map(|i| {
            let mut q = q0.clone();
            q[i] = 0.1;
            let m: Vec<[f64; 3]> = sk.markers(&q);
            // Pure yaw of the whole body: every marker keeps its height while the body turns.
            let heights_kept = m.iter().zip(&base).all(|(a, b)| (a[2] - b[2]).abs() < 1e-9);
            let turn = angle(&m) - angle(&base);
            (heights_kept && turn.abs() > 1e-3).then(|| (i, turn.signum()))
        })
}

pub(crate) fn rotz(a: f64, v: [f64; 3]) -> [f64; 3] {
    let (s, c) = a.sin_cos();
    [c * v[0] - s * v[1], s * v[0] + c * v[1], v[2]]
}

/// Coordinates of the zero pose turned to world heading `heading` with the trunk marker at `x`.
pub(crate) fn placed(sk: &Skeleton, zp: &ZeroPose, heading: f64, x: [f64; 3]) -> Vec<f64> {
    let mut q = vec![0.0; sk.n_coords()];
    q[zp.yaw.0] = (heading - zp.forward) * zp.yaw.1;
    let o = rotz(heading - zp.forward, zp.offsets[zp.trunk]);
    for (k, r) in sk.root_position().iter().enumerate() {
        q[r.index] = (x[k] - o[k]) * r.sign;
    }
    q
}
