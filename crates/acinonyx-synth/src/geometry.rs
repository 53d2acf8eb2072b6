//! Synthetic camera placements relative to a trajectory: a real camera's intrinsics, a pose chosen by
//! the direction the animal runs in relative to the camera, the distance and the camera's height.
//!
//! With `c_k` the centroid of the markers in frame k, `v` the horizontal unit vector from the first
//! centroid to the last (the direction of travel) and `n` the horizontal unit vector to its left:
//!
//! * `across`: the camera at `c_mid + d·n` (`c_mid` the middle frame's centroid): the animal runs across
//!   the image, nearest to the camera (distance `d`) in the middle of the trial;
//! * `towards`: the camera at `c_last + d·v`: the animal runs straight at it and ends `d` away;
//! * `oblique`: the camera at `c_last + d·(v + n)/√2`: the animal comes in at 45° and ends `d` away;
//!
//! all at height `h` above the ground plane, looking at the mean centroid (for `across` at `c_mid`).
//! Distances are horizontal.

use anyhow::{bail, Result};
use std::fmt;
use std::str::FromStr;

/// How the animal moves relative to the camera.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum Direction {
    /// Parallel to the image plane.
    Across,
    /// At 45° towards the camera.
    Oblique,
    /// Straight towards the camera.
    Towards,
}

impl Direction {
    /// The name on the command line and in tables.
    pub fn name(self) -> &'static str {
        match self {
            Direction::Across => "across",
            Direction::Oblique => "oblique",
            Direction::Towards => "towards",
        }
    }
}

/// A synthetic camera placement.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Geometry {
    /// Direction of travel relative to the camera.
    pub direction: Direction,
    /// Horizontal distance (m) from the camera to the nearest centroid of its placement rule.
    pub distance_m: f64,
    /// Height (m) of the camera above the ground plane.
    pub height_m: f64,
}

impl Geometry {
    /// Checks the ranges: distance in (0.5, 100] m, height in [0, 50] m.
    pub fn validate(&self) -> Result<()> {
        if !(self.distance_m.is_finite() && self.distance_m > 0.5 && self.distance_m <= 100.0) {
            bail!(
                "--distance must be in (0.5, 100] m, got {}",
                self.distance_m
            );
        }
        if !(self.height_m.is_finite() && (0.0..=50.0).contains(&self.height_m)) {
            bail!("--height must be in [0, 50] m, got {}", self.height_m);
        }
        Ok(())
    }

    /// A short label, e.g. `oblique-6m-h0.5`.
    pub fn label(&self) -> String {
        format!(
            "{}-{}m-h{}",
            self.direction.name(),
            self.distance_m,
            self.height_m
        )
    }
}

impl fmt::Display for Geometry {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.label())
    }
}

impl FromStr for Geometry {
    type Err = anyhow::Error;
    /// `DIRECTION:DISTANCE:HEIGHT`, e.g. `oblique:6:0.5`.
    fn from_str(s: &str) -> Result<Self> {
        let parts: Vec<&str> = s.split(':').collect();
        let bad = || {
            anyhow::anyhow!(
                "geometry {s:?}: expected DIRECTION:DISTANCE:HEIGHT (e.g. oblique:6:0.5; directions across, oblique, towards)"
            )
        };
        if parts.len() != 3 {
            return Err(bad());
        }
        let direction = match parts[0] {
            "across" => Direction::Across,
            "oblique" => Direction::Oblique,
            "towards" => Direction::Towards,
            _ => return Err(bad()),
        };
        let g = Geometry {
            direction,
            distance_m: parts[1].parse().map_err(|_| bad())?,
            height_m: parts[2].parse().map_err(|_| bad())?,
        };
        g.validate()?;
        Ok(g)
    }
}

/// World → camera rotation (rows: image right, image down, optical axis) and translation of a camera
/// at `centre` looking at `target`, image rows horizontal.
pub fn look_at(centre: [f64; 3], target: [f64; 3]) -> Result<([[f64; 3]; 3], [f64; 3])> {
    let f = unit(sub(target, centre)).ok_or_else(|| anyhow::anyhow!("camera at its target"))?;
    let right = unit(cross(f, [0.0, 0.0, 1.0]))
        .ok_or_else(|| anyhow::anyhow!("camera looking straight up or down"))?;
    let down = cross(f, right);
    let r = [right, down, f];
    let t = [0, 1, 2].map(|i| -(r[i][0] * centre[0] + r[i][1] * centre[1] + r[i][2] * centre[2]));
    Ok((r, t))
}

/// The camera centre and look-at target of `geometry` for a trajectory whose per-frame marker
/// centroids are `centroids`, over a ground plane at height `ground`.
pub fn place(
    geometry: &Geometry,
    centroids: &[[f64; 3]],
    ground: f64,
) -> Result<([f64; 3], [f64; 3])> {
    geometry.validate()?;
    let (Some(first), Some(last)) = (centroids.first(), centroids.last()) else {
        bail!("no frames to place a camera for");
    };
    let mid = centroids[centroids.len() / 2];
    let travel = [last[0] - first[0], last[1] - first[1], 0.0];
    let v = unit(travel).unwrap_or([1.0, 0.0, 0.0]);
    let n = [-v[1], v[0], 0.0];
    let d = geometry.distance_m;
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let (anchor, dir) = match geometry.direction {
        Direction::Across => (mid, n),
        Direction::Towards => (*last, v),
        Direction::Oblique => (*last, [s * (v[0] + n[0]), s * (v[1] + n[1]), 0.0]),
    };
    let centre = [
        anchor[0] + d * dir[0],
        anchor[1] + d * dir[1],
        ground + geometry.height_m,
    ];
    let nc = centroids.len() as f64;
    let mean = [0, 1, 2].map(|a| centroids.iter().map(|c| c[a]).sum::<f64>() / nc);
    let target = match geometry.direction {
        Direction::Across => mid,
        _ => mean,
    };
    Ok((centre, target))
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

fn unit(a: [f64; 3]) -> Option<[f64; 3]> {
    let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    (n > 1e-9).then(|| [a[0] / n, a[1] / n, a[2] / n])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placements_are_where_the_rules_say() {
        // Running along +x from (0,0) to (10,0) at 0.6 m.
        let c: Vec<[f64; 3]> = (0..=10).map(|i| [i as f64, 0.0, 0.6]).collect();
        let g = |direction, d, h| Geometry {
            direction,
            distance_m: d,
            height_m: h,
        };
        let (cen, tgt) = place(&g(Direction::Across, 6.0, 1.0), &c, 0.0).unwrap();
        assert_eq!((cen, tgt), ([5.0, 6.0, 1.0], [5.0, 0.0, 0.6]));
        let (cen, _) = place(&g(Direction::Towards, 4.0, 0.5), &c, 0.2).unwrap();
        assert_eq!(cen, [14.0, 0.0, 0.7]);
        let (cen, _) = place(&g(Direction::Oblique, 4.0, 0.5), &c, 0.0).unwrap();
        let h = ((cen[0] - 10.0).powi(2) + cen[1].powi(2)).sqrt();
        assert!((h - 4.0).abs() < 1e-12 && cen[1] > 0.0 && cen[0] > 10.0);
        // The look-at rotation puts the target on the optical axis.
        let (r, t) = look_at(cen, [5.0, 0.0, 0.6]).unwrap();
        let x = [0, 1, 2].map(|i| r[i][0] * 5.0 + r[i][1] * 0.0 + r[i][2] * 0.6 + t[i]);
        assert!(x[0].abs() < 1e-12 && x[1].abs() < 1e-12 && x[2] > 0.0);
        assert!("sideways:4:1".parse::<Geometry>().is_err());
        assert!("across:0.1:1".parse::<Geometry>().is_err());
        assert_eq!(
            "towards:8:1.5".parse::<Geometry>().unwrap(),
            g(Direction::Towards, 8.0, 1.5)
        );
    }
}
