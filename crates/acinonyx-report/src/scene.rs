//! `scene.json`: what the report needs of the trial that the other output files do not hold — the
//! cameras as the reconstruction used them (moving cameras' poses for the reconstructed frames only)
//! and the skeleton's stick figure.

use acinonyx_camera::Camera;
use acinonyx_model::Skeleton;
use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Cameras and stick figure of one reconstruction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The cameras used, in the order of summary.json's `cameras`.
    pub cameras: Vec<Camera>,
    /// Marker names, in skeleton order (the indices of `links`).
    pub markers: Vec<String>,
    /// Pairs of marker indices joined by a stick in the drawing.
    pub links: Vec<[usize; 2]>,
    /// Height of the ground plane (world z, m), where the page draws its grid.
    #[serde(default)]
    pub ground_z: f64,
}

impl Scene {
    /// Read `scene.json`; errors name the file (and serde's line and column).
    pub fn read(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("{}: cannot read", path.display()))?;
        let s: Scene = serde_json::from_str(&text)
            .with_context(|| format!("{}: not a scene", path.display()))?;
        for (i, l) in s.links.iter().enumerate() {
            if l.iter().any(|&m| m >= s.markers.len()) {
                anyhow::bail!(
                    "{}: links[{i}] = {l:?} names a marker index beyond the {} markers",
                    path.display(),
                    s.markers.len()
                );
            }
        }
        if !s.ground_z.is_finite() {
            anyhow::bail!("{}: ground_z is not a finite number", path.display());
        }
        for c in &s.cameras {
            c.validate()
                .with_context(|| format!("{}: camera `{}`", path.display(), c.name))?;
        }
        Ok(s)
    }

    /// `scene.json`'s text.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a scene serialises")
    }
}

/// The stick figure of a skeleton: on every link, the marker nearest the link's origin (its anchor) is
/// joined to the link's other markers, and to the marker of the nearest ancestor link that has markers
/// (of the parent, the marker nearest the child's origin; of a farther ancestor, its anchor).
pub fn skeleton_links(skeleton: &Skeleton) -> Vec<[usize; 2]> {
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let on_link = |l: usize| -> Vec<usize> {
        (0..skeleton.markers.len())
            .filter(|&m| skeleton.markers[m].link == l)
            .collect()
    };
    let nearest = |ms: &[usize], p: [f64; 3]| -> Option<usize> {
        ms.iter().copied().min_by(|&a, &b| {
            let da = skeleton.markers[a].offset;
            let db = skeleton.markers[b].offset;
            let d = |o: [f64; 3]| norm(&[o[0] - p[0], o[1] - p[1], o[2] - p[2]]);
            d(da).total_cmp(&d(db)).then(a.cmp(&b))
        })
    };
    let mut links = vec![];
    for (l, link) in skeleton.links.iter().enumerate() {
        let ms = on_link(l);
        let Some(anchor) = nearest(&ms, [0.0; 3]) else {
            continue;
        };
        for &m in &ms {
            if m != anchor {
                links.push([anchor, m]);
            }
        }
        // The nearest ancestor with markers.
        let mut child_origin = Some(link.origin);
        let mut parent = link.parent;
        while let Some(p) = parent {
            let pm = on_link(p);
            if let Some(to) = nearest(&pm, child_origin.unwrap_or([0.0; 3])) {
                links.push([to, anchor]);
                break;
            }
            child_origin = None;
            parent = skeleton.links[p].parent;
        }
    }
    links
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_marker_of_the_builtin_skeletons_is_in_one_connected_figure() {
        for name in ["acinoset", "cheetah-24"] {
            let s = acinonyx_model::skeleton_named(name, None).unwrap();
            let links = skeleton_links(&s);
            let n = s.markers.len();
            // Union–find over the sticks: one component holding every marker.
            let mut root: Vec<usize> = (0..n).collect();
            fn find(r: &mut [usize], i: usize) -> usize {
                if r[i] == i {
                    i
                } else {
                    let p = find(r, r[i]);
                    r[i] = p;
                    p
                }
            }
            for [a, b] in &links {
                let (ra, rb) = (find(&mut root, *a), find(&mut root, *b));
                root[ra] = rb;
            }
            let r0 = find(&mut root, 0);
            assert!(
                (0..n).all(|i| find(&mut root, i) == r0),
                "{name}: {links:?}"
            );
            // A tree: n − 1 sticks, none twice.
            assert_eq!(links.len(), n - 1, "{name}");
        }
    }
}
