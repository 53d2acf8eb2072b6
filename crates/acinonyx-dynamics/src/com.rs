//! Total mass, the mass-weighted centre of mass (COM) and its velocity, per frame and over a trajectory.

use crate::kinematics::{link_kinematics, with_width};
use crate::model::{check, Dynamics};
use crate::{DynamicsError, Result};

/// The COM over a trajectory: positions per frame and velocities by forward differences
/// `v_k = fps·(c_{k+1} − c_k)` (the monocular paper's convention, the one its CVE uses), so the last
/// frame has none.
#[derive(Clone, Debug, PartialEq)]
pub struct ComTrajectory {
    /// COM per frame (m, world).
    pub position: Vec<[f64; 3]>,
    /// COM velocity per frame (m/s); `None` for the last frame.
    pub velocity: Vec<Option<[f64; 3]>>,
}

impl ComTrajectory {
    /// The COM trajectory of given positions, with forward-difference velocities.
    pub fn from_positions(position: Vec<[f64; 3]>, fps: f64) -> Self {
        let n = position.len();
        let velocity = (0..n)
            .map(|k| {
                (k + 1 < n).then(|| {
                    let (a, b) = (position[k], position[k + 1]);
                    [
                        (b[0] - a[0]) * fps,
                        (b[1] - a[1]) * fps,
                        (b[2] - a[2]) * fps,
                    ]
                })
            })
            .collect();
        ComTrajectory { position, velocity }
    }

    /// Mean over frames of the COM speed ‖v‖ (the paper's v̄ of contact detection); `None` with fewer
    /// than two frames.
    pub fn mean_speed(&self) -> Option<f64> {
        let s: Vec<f64> = self
            .velocity
            .iter()
            .flatten()
            .map(|v| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt())
            .collect();
        (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64)
    }
}

impl Dynamics {
    /// Mass-weighted centre of mass (m).
    pub fn centre_of_mass(&self, q: &[f64]) -> Result<[f64; 3]> {
        check("q", q, self.n_coords())?;
        let f = self.skeleton.frames(q);
        Ok(self.com_from_frames(&f))
    }

    /// COM from precomputed frames (e.g. from the paper's absolute coordinates).
    pub fn com_from_frames(&self, f: &acinonyx_model::Frames<f64>) -> [f64; 3] {
        let mut c = [0.0; 3];
        for (l, b) in self.bodies.iter().enumerate() {
            let r = &f.rotation[l];
            for k in 0..3 {
                let p =
                    f.origin[l][k] + r[k][0] * b.com[0] + r[k][1] * b.com[1] + r[k][2] * b.com[2];
                c[k] += b.mass * p;
            }
        }
        c.map(|v| v / self.total_mass)
    }

    /// Exact COM velocity Σ m_i J_v,i q̇ / m (m/s).
    pub fn com_velocity(&self, q: &[f64], dq: &[f64]) -> Result<[f64; 3]> {
        let p = self.n_coords();
        check("q", q, p)?;
        check("dq", dq, p)?;
        let z = vec![0.0; p];
        let v = with_width!(self, N => {
            let (kin, _, _) = link_kinematics::<N>(self, q, dq, &z, false);
            let mut v = [0.0; 3];
            for (k, b) in kin.iter().zip(&self.bodies) {
                for a in 0..3 {
                    v[a] += b.mass * k.v[a];
                }
            }
            v
        });
        Ok(v.map(|x| x / self.total_mass))
    }

    /// COM positions of a trajectory (one coordinate vector per frame) and its forward-difference
    /// velocities at `fps` (see [`ComTrajectory`]).
    pub fn com_trajectory(&self, q: &[Vec<f64>], fps: f64) -> Result<ComTrajectory> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(DynamicsError::NotFinite {
                what: "fps",
                index: 0,
                value: fps,
            });
        }
        let c = q
            .iter()
            .map(|row| self.centre_of_mass(row))
            .collect::<Result<Vec<_>>>()?;
        Ok(ComTrajectory::from_positions(c, fps))
    }
}
