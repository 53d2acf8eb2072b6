//! Trial folders: metadata, scene and one 2D detections file per camera, validated against each other.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::detections::Detections2d;
use crate::error::{IoError, Result};
use crate::scene::{find_scene, kind, read_json, read_scene, Json, Scene, SceneCamera};

/// `metadata.json` of a trial. Every field is optional; unknown fields are kept in `extra`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrialMetadata {
    /// Trial identifier, e.g. `2019_03_09/jules/flick1`.
    pub trial: Option<String>,
    /// Kind of trial (free text, e.g. `manoeuvre`).
    pub kind: Option<String>,
    /// Frame rate, Hz (> 0).
    pub fps: Option<f64>,
    /// First video frame of the trial.
    pub start_frame: Option<i64>,
    /// Last video frame, inclusive (AcinoSet monocular metadata).
    pub end_frame: Option<i64>,
    /// Number of frames (≥ 1); consistent with `end_frame − start_frame + 1` when all three are given.
    pub n_frames: Option<usize>,
    /// Animal name (selects link parameters).
    pub animal: Option<String>,
    /// Skeleton name, e.g. `acinoset`, `cheetah-24`.
    pub skeleton: Option<String>,
    /// Cameras of the trial, e.g. `["cam1", …]`; each must have a detections file.
    pub cameras: Option<Vec<String>>,
    /// Camera used for monocular estimation; must be in `cameras` if both are given.
    pub monocular_camera: Option<String>,
    /// Image size `[width, height]`, px; must equal the scene's `camera_resolution`.
    pub image_size: Option<[u32; 2]>,
    /// Height of the ground plane, m.
    pub ground_plane_height: Option<f64>,
    /// All other fields, by name.
    pub extra: BTreeMap<String, Value>,
}

impl TrialMetadata {
    /// The trial's frames `[start, end]` (inclusive) if `start_frame` and `end_frame` or `n_frames` are given.
    pub fn frame_range(&self) -> Option<(i64, i64)> {
        let start = self.start_frame?;
        match (self.end_frame, self.n_frames) {
            (Some(end), _) => Some((start, end)),
            (None, Some(n)) => Some((start, start + n as i64 - 1)),
            _ => None,
        }
    }
}

/// Reads and validates a trial's `metadata.json` (field errors name the field).
pub fn read_metadata(path: impl AsRef<Path>) -> Result<TrialMetadata> {
    let path = path.as_ref();
    let doc = read_json(path)?;
    let j = Json { path };
    let Value::Object(obj) = doc else {
        return Err(j.err(
            "<document>",
            format!("expected an object, found {}", kind(&doc)),
        ));
    };
    let mut m = TrialMetadata::default();
    let string = |v: &Value, f: &str| -> Result<String> {
        v.as_str()
            .map(str::to_string)
            .ok_or_else(|| j.err(f, format!("expected a string, found {}", kind(v))))
    };
    let int = |v: &Value, f: &str| -> Result<i64> {
        v.as_i64()
            .ok_or_else(|| j.err(f, format!("expected an integer, found {v}")))
    };
    for (key, v) in &obj {
        let f = key.as_str();
        match f {
            "trial" => m.trial = Some(string(v, f)?),
            "kind" => m.kind = Some(string(v, f)?),
            "animal" => m.animal = Some(string(v, f)?),
            "skeleton" => m.skeleton = Some(string(v, f)?),
            "monocular_camera" => m.monocular_camera = Some(string(v, f)?),
            "fps" => {
                let fps = j.number(v, f)?;
                if fps <= 0.0 {
                    return Err(j.err(f, format!("must be positive, found {fps}")));
                }
                m.fps = Some(fps);
            }
            "start_frame" => m.start_frame = Some(int(v, f)?),
            "end_frame" => m.end_frame = Some(int(v, f)?),
            "n_frames" => {
                let n = int(v, f)?;
                if n < 1 {
                    return Err(j.err(f, format!("must be at least 1, found {n}")));
                }
                m.n_frames = Some(n as usize);
            }
            "cameras" => {
                let names = j
                    .array(v, f)?
                    .iter()
                    .enumerate()
                    .map(|(i, c)| string(c, &format!("cameras[{i}]")))
                    .collect::<Result<Vec<_>>>()?;
                if let Some(d) = names
                    .iter()
                    .enumerate()
                    .find(|(i, n)| names[..*i].contains(n))
                {
                    return Err(j.err(f, format!("camera `{}` listed twice", d.1)));
                }
                m.cameras = Some(names);
            }
            "image_size" => m.image_size = Some(j.size2(v, f)?),
            "ground_plane_height" => m.ground_plane_height = Some(j.number(v, f)?),
            _ => {
                m.extra.insert(key.clone(), v.clone());
            }
        }
    }
    if let (Some(s), Some(e)) = (m.start_frame, m.end_frame) {
        if e < s {
            return Err(j.err(
                "end_frame",
                format!("end_frame {e} is before start_frame {s}"),
            ));
        }
        if let Some(n) = m.n_frames {
            if (e - s + 1) as u64 != n as u64 {
                return Err(j.err(
                    "n_frames",
                    format!(
                        "n_frames {n} disagrees with end_frame − start_frame + 1 = {}",
                        e - s + 1
                    ),
                ));
            }
        }
    }
    if let (Some(mono), Some(cams)) = (&m.monocular_camera, &m.cameras) {
        if !cams.contains(mono) {
            return Err(j.err(
                "monocular_camera",
                format!("`{mono}` is not in `cameras` [{}]", cams.join(", ")),
            ));
        }
    }
    Ok(m)
}

/// Which DeepLabCut file to use when both `<stem>.h5` and `<stem>.csv` exist in `dlc/`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum DlcPreference {
    /// The HDF5 file (DeepLabCut's primary output, full precision). Default.
    #[default]
    H5,
    /// The CSV file.
    Csv,
}

/// Options of [`load_trial`].
#[derive(Debug, Clone, Default)]
pub struct TrialOptions {
    /// Use this scene file instead of the [`find_scene`] lookup.
    pub scene: Option<PathBuf>,
    /// Use these cameras (names `cam<k>`) instead of `metadata.cameras` / all found.
    pub cameras: Option<Vec<String>>,
    /// h5 or csv when both exist.
    pub prefer: DlcPreference,
}

/// A loaded, validated trial.
#[derive(Debug, Clone)]
pub struct Trial {
    /// Trial folder.
    pub dir: PathBuf,
    /// `metadata.json` (all `None` when the file is absent).
    pub metadata: TrialMetadata,
    /// The scene, as read (all its cameras, also those not used).
    pub scene: Scene,
    /// Camera names (`cam1`, …), ascending camera number.
    pub cameras: Vec<String>,
    /// For each camera, its index in `scene.cameras` (`cam<k>` → k − 1).
    pub scene_index: Vec<usize>,
    /// For each camera, its detections.
    pub detections: Vec<Detections2d>,
}

impl Trial {
    /// The scene camera of trial camera `i`.
    pub fn scene_camera(&self, i: usize) -> &SceneCamera {
        &self.scene.cameras[self.scene_index[i]]
    }

    /// First and last frame present in any camera (inclusive).
    pub fn frame_range(&self) -> (i64, i64) {
        frame_range(self)
    }

    /// The trial restricted to frames `[start, end]` (inclusive); error if no camera has a detected point there.
    pub fn cut(&self, start: i64, end: i64) -> Result<Trial> {
        cut_trial(self, start, end)
    }
}

/// First and last frame present in any camera of the trial (inclusive). A loaded trial always has frames.
pub fn frame_range(trial: &Trial) -> (i64, i64) {
    let ranges = trial
        .detections
        .iter()
        .filter_map(Detections2d::frame_range);
    ranges.fold((i64::MAX, i64::MIN), |(a, b), (s, e)| (a.min(s), b.max(e)))
}

/// Cuts a trial to frames `[start, end]` (inclusive). Error if `start > end` or the range holds no detected point.
pub fn cut_trial(trial: &Trial, start: i64, end: i64) -> Result<Trial> {
    let (a, b) = frame_range(trial);
    if start > end {
        return Err(IoError::trial(
            &trial.dir,
            format!("empty frame range [{start}, {end}]"),
        ));
    }
    let detections: Vec<Detections2d> =
        trial.detections.iter().map(|d| d.cut(start, end)).collect();
    if detections.iter().all(|d| d.n_present() == 0) {
        return Err(IoError::trial(
            &trial.dir,
            format!("no detections in frames [{start}, {end}] (the trial has frames {a}..={b})"),
        ));
    }
    Ok(Trial {
        detections,
        ..trial.clone()
    })
}

/// Natural-order key: digit runs compare as numbers (`cam2` < `cam10`).
fn natural_key(s: &str) -> Vec<(u8, usize, String)> {
    let mut out = Vec::new();
    let b = s.as_bytes();
    let mut i = 0;
    while i < b.len() {
        let digit = b[i].is_ascii_digit();
        let j = (i..b.len())
            .find(|&j| b[j].is_ascii_digit() != digit)
            .unwrap_or(b.len());
        let chunk = &s[i..j];
        if digit {
            let t = chunk.trim_start_matches('0');
            out.push((0, t.len(), t.to_string()));
        } else {
            out.push((1, 0, chunk.to_string()));
        }
        i = j;
    }
    out
}

/// `cam<k>…` → k (k ≥ 1).
fn camera_number(stem: &str) -> Option<usize> {
    let rest = stem.strip_prefix("cam")?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    digits.parse().ok().filter(|&k| k >= 1)
}

/// The per-camera 2D files of a trial: `(camera number, file)`, sorted by camera number.
fn detection_files(dir: &Path, prefer: DlcPreference) -> Result<Vec<(usize, PathBuf)>> {
    let list = |sub: &Path, exts: &[&str]| -> Result<Vec<(String, String, PathBuf)>> {
        let rd = std::fs::read_dir(sub).map_err(|e| IoError::io(sub, e))?;
        let mut v = Vec::new();
        for e in rd {
            let p = e.map_err(|e| IoError::io(sub, e))?.path();
            let (Some(stem), Some(ext)) = (p.file_stem(), p.extension()) else {
                continue;
            };
            let ext = ext.to_string_lossy().to_ascii_lowercase();
            if p.is_file() && exts.contains(&ext.as_str()) {
                v.push((stem.to_string_lossy().into_owned(), ext, p));
            }
        }
        Ok(v)
    };
    let dlc = dir.join("dlc");
    let pts = dir.join("points2d");
    let mut files: Vec<(String, PathBuf)> = if dlc.is_dir() {
        // One file per stem: the preferred extension when both exist.
        let mut by_stem: BTreeMap<String, Vec<(String, PathBuf)>> = BTreeMap::new();
        for (stem, ext, p) in list(&dlc, &["h5", "csv"])? {
            by_stem.entry(stem).or_default().push((ext, p));
        }
        let want = match prefer {
            DlcPreference::H5 => "h5",
            DlcPreference::Csv => "csv",
        };
        by_stem
            .into_iter()
            .map(|(stem, mut v)| {
                v.sort_by_key(|(ext, _)| ext != want);
                (stem, v.swap_remove(0).1)
            })
            .collect()
    } else if pts.is_dir() {
        list(&pts, &["csv"])?
            .into_iter()
            .map(|(s, _, p)| (s, p))
            .collect()
    } else {
        return Err(IoError::trial(
            dir,
            "no 2D detections: expected a `dlc/` or `points2d/` folder",
        ));
    };
    if files.is_empty() {
        let sub = if dlc.is_dir() { dlc } else { pts };
        return Err(IoError::trial(&sub, "no detection files (*.h5 / *.csv)"));
    }
    files.sort_by_key(|(stem, _)| natural_key(stem));
    let numbers: Vec<Option<usize>> = files.iter().map(|(s, _)| camera_number(s)).collect();
    let named = numbers.iter().all(Option::is_some);
    let mut out: Vec<(usize, PathBuf)> = if named {
        files
            .into_iter()
            .zip(numbers)
            .map(|((_, p), k)| (k.unwrap_or(0), p))
            .collect()
    } else {
        // AcinoSet rule: the i-th file in sorted order is camera i (1-based).
        files
            .into_iter()
            .enumerate()
            .map(|(i, (_, p))| (i + 1, p))
            .collect()
    };
    out.sort_by_key(|(k, _)| *k);
    for w in out.windows(2) {
        if w[0].0 == w[1].0 {
            return Err(IoError::trial(
                dir,
                format!(
                    "two files for cam{}: {} and {}",
                    w[0].0,
                    w[0].1.display(),
                    w[1].1.display()
                ),
            ));
        }
    }
    Ok(out)
}

/// Reads the detections file of one camera, by extension and content (see [`crate::read_detections`]).
fn read_camera(path: &Path) -> Result<Detections2d> {
    crate::read_detections(path)
}

/// Loads a trial folder: optional `metadata.json`, one 2D file per camera from `dlc/` (`.h5` preferred over a
/// `.csv` of the same stem, see [`TrialOptions::prefer`]) or `points2d/cam<k>.csv`, and the scene (see
/// [`find_scene`]). Cameras are named `cam<k>` after the file stem when every stem starts with `cam<k>`, else
/// the i-th file in natural sort order is `cam<i>`; `cam<k>` is scene camera k − 1.
///
/// Validation: listed cameras (options, else metadata) must have files; without a list the camera numbers
/// must be contiguous from `cam1`; the scene must have every camera; `image_size` must equal the scene's
/// resolution; each camera's frame range must overlap another camera's; the metadata frame range, if given,
/// must overlap the data.
pub fn load_trial(dir: impl AsRef<Path>, opts: &TrialOptions) -> Result<Trial> {
    let dir = dir.as_ref();
    if !dir.is_dir() {
        return Err(IoError::trial(dir, "not a folder"));
    }
    let meta_path = dir.join("metadata.json");
    let metadata = if meta_path.is_file() {
        read_metadata(&meta_path)?
    } else {
        TrialMetadata::default()
    };
    let files = detection_files(dir, opts.prefer)?;
    let found: Vec<String> = files.iter().map(|(k, _)| format!("cam{k}")).collect();
    let requested = opts.cameras.as_ref().or(metadata.cameras.as_ref());
    let selected: Vec<(usize, PathBuf)> = match requested {
        Some(list) => {
            let missing: Vec<&String> = list.iter().filter(|c| !found.contains(c)).collect();
            if !missing.is_empty() {
                let src = if opts.cameras.is_some() {
                    "requested"
                } else {
                    "listed in metadata.json"
                };
                return Err(IoError::trial(
                    dir,
                    format!(
                        "camera file missing for {} ({src}); found: {}",
                        missing
                            .iter()
                            .map(|s| s.as_str())
                            .collect::<Vec<_>>()
                            .join(", "),
                        found.join(", ")
                    ),
                ));
            }
            files
                .iter()
                .filter(|(k, _)| list.contains(&format!("cam{k}")))
                .cloned()
                .collect()
        }
        None => {
            let gaps: Vec<String> = (1..files.last().map_or(1, |f| f.0))
                .filter(|k| !files.iter().any(|f| f.0 == *k))
                .map(|k| format!("cam{k}"))
                .collect();
            if !gaps.is_empty() {
                return Err(IoError::trial(
                    dir,
                    format!(
                        "camera file missing for {} (found: {}); list the cameras to use in metadata.json `cameras`",
                        gaps.join(", "),
                        found.join(", ")
                    ),
                ));
            }
            files.clone()
        }
    };

    let scene_path = match &opts.scene {
        Some(p) => p.clone(),
        None => find_scene(dir, files.last().map(|f| f.0))?,
    };
    let scene = read_scene(&scene_path)?;
    for (k, p) in &selected {
        if *k > scene.cameras.len() {
            return Err(IoError::trial(
                dir,
                format!(
                    "scene {} has {} cameras, but there is a detections file for cam{k}: {}",
                    scene_path.display(),
                    scene.cameras.len(),
                    p.display()
                ),
            ));
        }
    }
    if let Some(size) = metadata.image_size {
        if size != scene.resolution {
            return Err(IoError::trial(
                dir,
                format!(
                    "metadata.json image_size {size:?} differs from camera_resolution {:?} of {}",
                    scene.resolution,
                    scene_path.display()
                ),
            ));
        }
    }

    let detections = selected
        .iter()
        .map(|(_, p)| read_camera(p))
        .collect::<Result<Vec<_>>>()?;
    let cameras: Vec<String> = selected.iter().map(|(k, _)| format!("cam{k}")).collect();
    check_overlap(dir, &cameras, &detections)?;
    let trial = Trial {
        dir: dir.to_path_buf(),
        metadata,
        scene,
        cameras,
        scene_index: selected.iter().map(|(k, _)| k - 1).collect(),
        detections,
    };
    if let Some((s, e)) = trial.metadata.frame_range() {
        let (a, b) = trial.frame_range();
        if e < a || s > b {
            return Err(IoError::trial(
                dir,
                format!(
                    "metadata.json frames {s}..={e} lie outside the detections' frames {a}..={b}"
                ),
            ));
        }
    }
    Ok(trial)
}

/// Every camera's frame range must overlap the range of at least one other camera.
fn check_overlap(dir: &Path, cameras: &[String], dets: &[Detections2d]) -> Result<()> {
    let ranges: Vec<(i64, i64)> = dets
        .iter()
        .map(|d| d.frame_range().unwrap_or((0, -1)))
        .collect();
    if ranges.len() < 2 {
        return Ok(());
    }
    for (i, &(s, e)) in ranges.iter().enumerate() {
        let overlaps = ranges
            .iter()
            .enumerate()
            .any(|(j, &(s2, e2))| j != i && s <= e2 && s2 <= e);
        if !overlaps {
            let others: Vec<String> = ranges
                .iter()
                .enumerate()
                .filter(|(j, _)| *j != i)
                .map(|(j, (a, b))| format!("{} {a}..={b}", cameras[j]))
                .collect();
            return Err(IoError::trial(
                dir,
                format!(
                    "frames of {} ({}: {s}..={e}) overlap no other camera ({})",
                    cameras[i],
                    dets[i].source.display(),
                    others.join(", ")
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_order_and_camera_numbers() {
        let mut v = vec!["cam10", "cam2", "cam1"];
        v.sort_by_key(|s| natural_key(s));
        assert_eq!(v, ["cam1", "cam2", "cam10"]);
        assert_eq!(camera_number("cam3DLC_resnet50_x"), Some(3));
        assert_eq!(camera_number("cam0"), None);
        assert_eq!(camera_number("video1"), None);
    }

    #[test]
    fn metadata_range() {
        let m = TrialMetadata {
            start_frame: Some(80),
            n_frames: Some(100),
            ..Default::default()
        };
        assert_eq!(m.frame_range(), Some((80, 179)));
    }
}
