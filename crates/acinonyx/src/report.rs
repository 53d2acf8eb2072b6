//! What the report page needs of a run beyond positions and summary: the scene (cameras as used, the
//! stick figure, the ground) and every used observation's reprojection error by frame; and the page's
//! [`Results`] built from the files a run writes.

use crate::run::Reconstruction;
use acinonyx_camera::{Camera, Pose};
use acinonyx_fte::Input;
use acinonyx_report::{Observation, Results, Scene};
use std::path::Path;

/// The cameras as this reconstruction used them (moving cameras' poses cut to its frames), the
/// skeleton's stick figure and the ground plane's height.
pub fn scene(input: &Input) -> Scene {
    let (first, last) = (
        input.frames.first().copied().unwrap_or(0),
        input.frames.last().copied().unwrap_or(-1),
    );
    let cameras: Vec<Camera> = input
        .cameras
        .iter()
        .map(|c| {
            let mut c = c.clone();
            if let Pose::PerFrame { frames, extrinsics } = &mut c.pose {
                let keep: Vec<usize> = (0..frames.len())
                    .filter(|&i| (first..=last).contains(&frames[i]))
                    .collect();
                *extrinsics = keep.iter().map(|&i| extrinsics[i]).collect();
                *frames = keep.iter().map(|&i| frames[i]).collect();
            }
            c
        })
        .collect();
    Scene {
        cameras,
        markers: input
            .skeleton
            .marker_names()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        links: acinonyx_report::skeleton_links(&input.skeleton),
        ground_z: input.ground_z,
    }
}

/// Every observation above the likelihood threshold whose marker has a position, with the distance
/// (px) to that position's projection.
pub fn observations(
    input: &Input,
    positions: &[Vec<Option<[f64; 3]>>],
    threshold: f64,
) -> Vec<Observation> {
    let mut out = vec![];
    for (f, row) in positions.iter().enumerate() {
        let frame = input.frames[f];
        for (c, cam) in input.cameras.iter().enumerate() {
            let Some(ext) = cam.extrinsics_at(frame) else {
                continue;
            };
            for (m, x) in row.iter().enumerate() {
                let Some(x) = x else { continue };
                let pt = &input.points[c][f][m];
                let (Some(uv), Some(p)) = (Input::usable(pt, threshold), cam.project(ext, *x))
                else {
                    continue;
                };
                let e = ((p[0] - uv[0]).powi(2) + (p[1] - uv[1]).powi(2)).sqrt();
                if e.is_finite() {
                    out.push(Observation {
                        frame,
                        camera: c,
                        marker: m,
                        likelihood: pt.as_ref().and_then(|p| p.likelihood),
                        error_px: e,
                    });
                }
            }
        }
    }
    out
}

impl Reconstruction {
    /// What the report shows of this run; `files` are the other output files as rendered (torques.csv
    /// and grf.csv are taken from them when present).
    pub fn results(&self, files: &[(String, Vec<u8>)]) -> Results {
        let table = |name: &str| {
            files.iter().find(|(n, _)| n == name).map(|(_, b)| {
                acinonyx_report::parse_table(Path::new(name), b.clone())
                    .map_err(|e| format!("{e:#}"))
            })
        };
        let name = self.summary["trial"]
            .as_str()
            .and_then(|t| Path::new(t).file_name())
            .map_or_else(|| "trial".into(), |n| n.to_string_lossy().into_owned());
        Results {
            name,
            fps: self.summary["fps"].as_f64(),
            frames: self.frames.clone(),
            markers: self.markers.clone(),
            positions: self.positions.clone(),
            uncertainty: self.uncertainty.clone(),
            cameras: self.cameras.clone(),
            observations: Some(self.observations.clone()),
            scene: Some(self.scene.clone()),
            summary: self.summary.clone(),
            torques: table("torques.csv"),
            grf: table("grf.csv"),
        }
    }
}
