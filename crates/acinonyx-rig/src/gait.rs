//! The simulated subject's skeleton along a scenario's path: a galloping `cheetah-24`, a running 14-keypoint
//! human (`examples/skeletons/human-14.toml`, compiled in as [`HUMAN14_TOML`]) or the poses of a states
//! file, placed on the path.
//!
//! A path sample gives the root's ground position (x, y), heading (rad, 0 = +x) and time. The gaits are
//! every joint oscillating at the stride frequency with its own amplitude and phase, within the joint
//! limits (the demo's gallop, on cheetah-24's coordinates); the root height is then set so that the lowest
//! marker of the whole run touches the ground z = 0.

use acinonyx_model::Skeleton;
use anyhow::{bail, Result};
use std::f64::consts::PI;

/// The 14-keypoint human skeleton shipped as `examples/skeletons/human-14.toml`.
pub const HUMAN14_TOML: &str = include_str!("../../../examples/skeletons/human-14.toml");

/// Stride frequency of the cheetah's gallop (Hz): the demo's, 10 m per stride at 25 m/s.
pub const CHEETAH_STRIDE_HZ: f64 = 2.5;
/// Stride frequency of the human's run (Hz).
pub const HUMAN_STRIDE_HZ: f64 = 1.45;

/// One sample of the subject's path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathSample {
    /// Time (s).
    pub t: f64,
    /// Ground position (m).
    pub x: f64,
    /// Ground position (m).
    pub y: f64,
    /// Heading (rad, 0 = +x, positive towards +y).
    pub heading: f64,
}

/// The subject's motion.
#[derive(Clone, Debug)]
pub enum Gait {
    /// cheetah-24 galloping.
    Gallop,
    /// human-14 running.
    Run,
    /// The poses of a states file (frame order), repeated when the path is longer: root x, y replaced by
    /// the path's, the root's yaw turned by the path's heading minus the file's first yaw.
    States(Vec<Vec<f64>>),
}

/// The human-14 skeleton.
pub fn human14() -> Skeleton {
    Skeleton::parse(HUMAN14_TOML, false, "examples/skeletons/human-14.toml")
        .expect("the shipped human-14 skeleton is valid")
}

/// cheetah-24's 28 coordinates galloping at stride phase `w` (rad) at (x, y) with the given heading
/// (the body's head is its −x axis, so the yaw is the heading + π), root height before the ground shift.
pub fn cheetah_gallop(w: f64, x: f64, y: f64, heading: f64) -> Vec<f64> {
    let s = |amp: f64, phase: f64| amp * (w + phase).sin();
    vec![
        x,
        y,
        s(0.04, 0.0),            // base_z (bounding)
        s(0.05, 0.3),            // base_phi
        s(0.10, 1.0),            // base_theta
        heading + PI,            // base_psi
        s(0.05, 0.5),            // bodyF_phi
        s(0.25, 0.0),            // bodyF_theta (spine flexion)
        s(0.05, 1.2),            // bodyF_psi
        s(0.05, 2.0),            // neck_phi
        s(0.20, 0.4),            // neck_theta
        s(0.08, 0.9),            // neck_psi
        -0.3 + s(0.4, 1.5),      // tail0_theta
        s(0.3, 0.7),             // tail0_psi
        s(0.5, 2.1),             // tail1_theta
        s(0.4, 1.1),             // tail1_psi
        s(0.9, 0.0),             // ufl_theta
        -0.9 + s(0.6, 1.0),      // lfl_theta
        0.5 + s(0.4, 1.5),       // hfl_theta
        s(0.9, 0.5),             // ufr_theta
        -0.9 + s(0.6, 1.5),      // lfr_theta
        0.5 + s(0.4, 2.0),       // hfr_theta
        s(0.9, PI),              // ubl_theta
        0.9 + s(0.6, PI + 1.0),  // lbl_theta
        s(0.9, PI + 0.5),        // ubr_theta
        0.9 + s(0.6, PI + 1.5),  // lbr_theta
        -0.6 + s(0.4, PI + 1.5), // hbl_theta
        -0.6 + s(0.4, PI + 2.0), // hbr_theta
    ]
}

/// human-14's 14 coordinates running at stride phase `w` (rad) at (x, y) with the given heading, root
/// height before the ground shift.
pub fn human_run(w: f64, x: f64, y: f64, heading: f64) -> Vec<f64> {
    let s = |amp: f64, phase: f64| amp * (w + phase).sin();
    vec![
        x,
        y,
        s(0.04, 0.0) + 0.04 * (2.0 * w).sin(), // z (two flight phases per stride)
        heading + s(0.05, 0.5),                // yaw
        0.15 + s(0.03, 1.0),                   // pitch (forward lean)
        s(0.04, 0.0),                          // roll
        0.2 + s(0.6, 0.0),                     // r_hip (flexion)
        0.9 + s(0.7, -1.2),                    // r_knee
        0.2 + s(0.6, PI),                      // l_hip
        0.9 + s(0.7, PI - 1.2),                // l_knee
        s(0.6, PI),                            // r_shoulder (opposite the leg)
        1.4 + s(0.2, PI + 0.5),                // r_elbow
        s(0.6, 0.0),                           // l_shoulder
        1.4 + s(0.2, 0.5),                     // l_elbow
    ]
}

/// The states of the subject along `path`, the lowest marker of the run on the ground z = 0.
pub fn path_states(skeleton: &Skeleton, gait: &Gait, path: &[PathSample]) -> Result<Vec<Vec<f64>>> {
    let nc = skeleton.n_coords();
    let mut states: Vec<Vec<f64>> = match gait {
        Gait::Gallop => path
            .iter()
            .map(|p| cheetah_gallop(2.0 * PI * CHEETAH_STRIDE_HZ * p.t, p.x, p.y, p.heading))
            .collect(),
        Gait::Run => path
            .iter()
            .map(|p| human_run(2.0 * PI * HUMAN_STRIDE_HZ * p.t, p.x, p.y, p.heading))
            .collect(),
        Gait::States(poses) => {
            if poses.is_empty() {
                bail!("the trajectory has no states");
            }
            if let Some(q) = poses.iter().find(|q| q.len() != nc) {
                bail!(
                    "the trajectory's states have {} coordinates, skeleton '{}' has {nc}",
                    q.len(),
                    skeleton.name()
                );
            }
            let [rx, ry, _] = skeleton.root_position();
            let yaw = yaw_index(skeleton);
            let yaw0 = poses[0][yaw];
            path.iter()
                .enumerate()
                .map(|(k, p)| {
                    let mut q = poses[k % poses.len()].clone();
                    q[rx.index] = rx.sign * p.x;
                    q[ry.index] = ry.sign * p.y;
                    q[yaw] += p.heading - yaw0 + heading_offset(skeleton);
                    q
                })
                .collect()
        }
    };
    if let Some(q) = states.iter().find(|q| q.len() != nc) {
        bail!(
            "the subject's states have {} coordinates, skeleton '{}' has {nc}",
            q.len(),
            skeleton.name()
        );
    }
    let lowest = states
        .iter()
        .flat_map(|q| skeleton.markers(q))
        .map(|p| p[2])
        .fold(f64::INFINITY, f64::min);
    if !lowest.is_finite() {
        bail!("the subject's markers are not finite");
    }
    let rz = skeleton.root_position()[2];
    for q in &mut states {
        q[rz.index] -= rz.sign * lowest;
    }
    Ok(states)
}

/// The root yaw's coordinate: `base_psi` (cheetah-24), `psi_0` (acinoset), `yaw` (human-14), else the
/// sixth coordinate.
fn yaw_index(skeleton: &Skeleton) -> usize {
    let names = skeleton.coord_names();
    names
        .iter()
        .position(|n| matches!(*n, "base_psi" | "psi_0" | "yaw"))
        .unwrap_or(5.min(names.len().saturating_sub(1)))
}

/// A states file's poses keep their own orientation relative to their first frame's yaw; the path's
/// heading is added (cheetah-24 faces its −x axis: +π, as in [`cheetah_gallop`]).
fn heading_offset(skeleton: &Skeleton) -> f64 {
    if skeleton.coord_index("base_psi").is_some() {
        PI
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn path(n: usize, v: f64) -> Vec<PathSample> {
        (0..n)
            .map(|k| {
                let t = k as f64 / 60.0;
                PathSample {
                    t,
                    x: -5.0 + v * t,
                    y: 8.0,
                    heading: 0.0,
                }
            })
            .collect()
    }

    #[test]
    fn gaits_stay_within_the_joint_limits_and_touch_the_ground() {
        for (sk, gait) in [
            (acinonyx_model::cheetah24("acinoset"), Gait::Gallop),
            (human14(), Gait::Run),
        ] {
            let p = path(120, 10.0);
            let q = path_states(&sk, &gait, &p).unwrap();
            let (lo, hi) = sk.bounds();
            for row in &q {
                for (i, v) in row.iter().enumerate() {
                    assert!(
                        lo[i] <= *v && *v <= hi[i],
                        "{}: coordinate {i} = {v}",
                        sk.name()
                    );
                }
            }
            let m: Vec<Vec<[f64; 3]>> = q.iter().map(|r| sk.markers(r)).collect();
            let lowest = m
                .iter()
                .flatten()
                .map(|p| p[2])
                .fold(f64::INFINITY, f64::min);
            assert!(lowest.abs() < 1e-12, "{lowest}");
            // The body faces along the path: the nose ahead of the centroid in +x.
            let nose = sk.marker_index("nose").unwrap();
            for row in &m {
                let cx = row.iter().map(|p| p[0]).sum::<f64>() / row.len() as f64;
                assert!(row[nose][0] > cx, "{}: nose behind the centroid", sk.name());
            }
            assert_eq!(
                sk.n_markers(),
                if sk.name() == "human-14" { 14 } else { 24 }
            );
        }
    }

    #[test]
    fn states_files_run_the_path() {
        let sk = acinonyx_model::cheetah24("acinoset");
        let p = path(30, 20.0);
        let own = path_states(&sk, &Gait::Gallop, &path(10, 0.0)).unwrap();
        let q = path_states(&sk, &Gait::States(own.clone()), &p).unwrap();
        assert_eq!(q.len(), 30);
        assert!((q[25][0] - p[25].x).abs() < 1e-12 && (q[25][1] - 8.0).abs() < 1e-12);
        assert_eq!(q[13][7], own[3][7], "poses repeat");
        let bad = Gait::States(vec![vec![0.0; 3]]);
        assert!(path_states(&sk, &bad, &p).is_err());
    }
}
