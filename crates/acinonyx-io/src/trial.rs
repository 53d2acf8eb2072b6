//! Trial folders: metadata, scene and one 2D detections file per camera, validated against each other.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::calibration::{
    find_calibration, is_calibration_toml, read_calibration, CalibrationUnits,
};
use crate::detections::Detections2d;
use crate::encoder::{read_encoder_csv, read_mounts, EncoderAngles, MountSpec};
use crate::error::{IoError, Result};
use crate::limits::{MAX_FPS, MAX_FRAME_GAP, MAX_HEIGHT_M};
use crate::scene::{find_scene, kind, parse_json, read_json, read_scene, Json, Scene, SceneCamera};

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
    /// The scene's cameras in order, by name, e.g. `["cam1", "cam2", "cam3", "cam6"]`: detections files and
    /// requested cameras are matched by these names; each listed camera must have a detections file unless
    /// the cameras to use are chosen ([`TrialOptions::cameras`]).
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
            (None, Some(n)) => Some((start, start.checked_add(i64::try_from(n).ok()? - 1)?)),
            _ => None,
        }
    }
}

/// Reads and validates a trial's `metadata.json` (field errors name the field).
pub fn read_metadata(path: impl AsRef<Path>) -> Result<TrialMetadata> {
    let path = path.as_ref();
    metadata_from_json(path, read_json(path)?)
}

/// [`read_metadata`] of a file's text (`path` names it in errors).
pub fn parse_metadata(path: &Path, text: &str) -> Result<TrialMetadata> {
    metadata_from_json(path, parse_json(path, text)?)
}

fn metadata_from_json(path: &Path, doc: Value) -> Result<TrialMetadata> {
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
    let frame = |v: &Value, f: &str| -> Result<i64> {
        let n = int(v, f)?;
        if n < 0 {
            return Err(j.err(
                f,
                format!("negative frame number {n} (video frames count from 0)"),
            ));
        }
        Ok(n)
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
                if !(fps > 0.0 && fps <= MAX_FPS) {
                    return Err(j.err(
                        f,
                        format!("must be positive and at most {MAX_FPS} Hz, found {fps}"),
                    ));
                }
                m.fps = Some(fps);
            }
            "start_frame" => m.start_frame = Some(frame(v, f)?),
            "end_frame" => m.end_frame = Some(frame(v, f)?),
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
            "ground_plane_height" => {
                let h = j.number(v, f)?;
                if h.abs() > MAX_HEIGHT_M {
                    return Err(j.err(f, format!("{h} m is outside ±{MAX_HEIGHT_M} m")));
                }
                m.ground_plane_height = Some(h);
            }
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
            let span = e as i128 - s as i128 + 1;
            if span != n as i128 {
                return Err(j.err(
                    "n_frames",
                    format!("n_frames {n} disagrees with end_frame − start_frame + 1 = {span}"),
                ));
            }
        }
    }
    if let (Some(s), Some(n)) = (m.start_frame, m.n_frames) {
        if (s as i128) + (n as i128) - 1 > i64::MAX as i128 {
            return Err(j.err(
                "n_frames",
                format!(
                    "start_frame {s} + n_frames {n} − 1 is beyond the largest frame number {}",
                    i64::MAX
                ),
            ));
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
    /// Use this scene file (AcinoSet JSON, or a calibration.toml by its `.toml` extension) instead of the lookup.
    pub scene: Option<PathBuf>,
    /// Use these cameras (by name: the metadata's `cameras` list, else `cam<k>`) instead of every camera.
    pub cameras: Option<Vec<String>>,
    /// h5 or csv when both exist.
    pub prefer: DlcPreference,
    /// The track of a SLEAP file to read (0 = the first, the default).
    pub track: Option<usize>,
    /// The unit of a calibration.toml's translations (default mm, Anipose's convention).
    pub calibration_units: CalibrationUnits,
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
    /// For each camera, its per-frame encoder angles (`encoder/<camera>.csv`) if it is on a motor.
    pub encoders: Vec<Option<EncoderAngles>>,
    /// Camera-on-motor mounts by camera name (`encoder/mount.json`; empty without the file).
    pub mounts: BTreeMap<String, MountSpec>,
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

    /// The consecutive frames a reconstruction spans, `(first, last)` inclusive: `start`/`end` (either may be
    /// `None`: the data's first/last frame) clamped to the frames present, then narrowed to the first and last
    /// frame that has a row in some camera. Error if nothing is left, or if more than [`MAX_FRAME_GAP`] frames
    /// in a row have no row in any camera (the error names the two frames around the gap). Memory and time are
    /// bounded by the frames present: at most `MAX_FRAME_GAP + 1` frames per frame present.
    pub fn reconstruction_frames(
        &self,
        start: Option<i64>,
        end: Option<i64>,
    ) -> Result<(i64, i64)> {
        let (a, b) = self.frame_range();
        let s = start.unwrap_or(a).max(a);
        let e = end.unwrap_or(b).min(b);
        if s > e {
            return Err(IoError::trial(
                &self.dir,
                format!(
                    "no 2-D points in the requested frames [{}, {}]: the data has frames {a}..={b}",
                    start.map_or(a.to_string(), |v| v.to_string()),
                    end.map_or(b.to_string(), |v| v.to_string()),
                ),
            ));
        }
        let present = self.frames_present(s, e);
        let (Some(&first), Some(&last)) = (present.first(), present.last()) else {
            return Err(IoError::trial(
                &self.dir,
                format!("no frames to reconstruct in [{s}, {e}]: no camera has a row there"),
            ));
        };
        for w in present.windows(2) {
            let missing = w[1] - w[0] - 1;
            if missing > MAX_FRAME_GAP {
                return Err(IoError::trial(
                    &self.dir,
                    format!(
                        "frames {} and {} are {missing} frames apart with no data between them (at most {MAX_FRAME_GAP} \
                         in a row): a stray frame number? Reconstruct the frames on one side with --start/--end \
                         (the data has frames {a}..={b})",
                        w[0], w[1]
                    ),
                ));
            }
        }
        Ok((first, last))
    }

    /// The frames in `[start, end]` that have a row in some camera, ascending, each once.
    pub fn frames_present(&self, start: i64, end: i64) -> Vec<i64> {
        let mut v: Vec<i64> = self
            .detections
            .iter()
            .flat_map(|d| {
                let lo = d.frames.partition_point(|&f| f < start);
                let hi = d.frames.partition_point(|&f| f <= end).max(lo);
                d.frames[lo..hi].iter().copied()
            })
            .collect();
        v.sort_unstable();
        v.dedup();
        v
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

/// Whether a file stem belongs to camera `name`: the stem is the name, or starts with it and does not go on
/// with a digit where the name ends in one (`cam1DLC_resnet50` is `cam1`, `cam10` is not).
/// An Anipose-style stem `<trial>-<camera>` (or `_`, `.`, space before the name) matches too.
fn stem_matches(stem: &str, name: &str) -> bool {
    if let Some(head) = stem.strip_suffix(name) {
        if head.ends_with(['-', '_', '.', ' ']) {
            return true;
        }
    }
    match stem.strip_prefix(name) {
        Some("") => true,
        Some(rest) => {
            !(name.ends_with(|c: char| c.is_ascii_digit())
                && rest.starts_with(|c: char| c.is_ascii_digit()))
        }
        None => false,
    }
}

/// The per-camera 2D files of a trial, `(stem, file)`, in natural order of the stems.
fn detection_files(dir: &Path, prefer: DlcPreference) -> Result<Vec<(String, PathBuf)>> {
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
    let sleap = dir.join("sleap");
    let pose = dir.join("pose-2d");
    // One file per stem: the preferred extension when both exist.
    let one_per_stem = |sub: &Path| -> Result<Vec<(String, PathBuf)>> {
        let mut by_stem: BTreeMap<String, Vec<(String, PathBuf)>> = BTreeMap::new();
        for (stem, ext, p) in list(sub, &["h5", "csv"])? {
            by_stem.entry(stem).or_default().push((ext, p));
        }
        let want = match prefer {
            DlcPreference::H5 => "h5",
            DlcPreference::Csv => "csv",
        };
        Ok(by_stem
            .into_iter()
            .map(|(stem, mut v)| {
                v.sort_by_key(|(ext, _)| ext != want);
                (stem, v.swap_remove(0).1)
            })
            .collect())
    };
    let (sub, mut files): (PathBuf, Vec<(String, PathBuf)>) = if dlc.is_dir() {
        (dlc.clone(), one_per_stem(&dlc)?)
    } else if sleap.is_dir() {
        // `<camera>.analysis.h5`: the camera is the stem without `.analysis`.
        let files = list(&sleap, &["h5"])?
            .into_iter()
            .map(|(s, _, p)| (s.strip_suffix(".analysis").unwrap_or(&s).to_string(), p))
            .collect();
        (sleap, files)
    } else if pose.is_dir() {
        (pose.clone(), one_per_stem(&pose)?)
    } else if pts.is_dir() {
        let files = list(&pts, &["csv"])?
            .into_iter()
            .map(|(s, _, p)| (s, p))
            .collect();
        (pts, files)
    } else {
        return Err(IoError::trial(
            dir,
            "no 2D detections: expected a `dlc/`, `sleap/`, `pose-2d/` or `points2d/` folder",
        ));
    };
    if files.is_empty() {
        return Err(IoError::trial(&sub, "no detection files (*.h5 / *.csv)"));
    }
    files.sort_by_key(|(stem, _)| natural_key(stem));
    Ok(files)
}

/// One camera's detections file: the camera's name and its index in the scene.
#[derive(Debug, Clone)]
struct CameraFile {
    name: String,
    scene_index: usize,
    path: PathBuf,
}

/// Names the files by the metadata's `cameras` list (the scene's cameras in order): each file belongs to the
/// listed name its stem matches (the longest, see [`stem_matches`]); a file that matches none is an error.
fn files_by_list(
    dir: &Path,
    files: Vec<(String, PathBuf)>,
    list: &[String],
) -> Result<Vec<CameraFile>> {
    let mut out: Vec<CameraFile> = Vec::new();
    for (stem, path) in files {
        let Some((i, name)) = list
            .iter()
            .enumerate()
            .filter(|(_, n)| stem_matches(&stem, n))
            .max_by_key(|(_, n)| n.len())
        else {
            return Err(IoError::trial(
                &path,
                format!(
                    "`{stem}` is none of the cameras that {} lists in `cameras` [{}]: name each detections file after its camera",
                    dir.join("metadata.json").display(),
                    list.join(", ")
                ),
            ));
        };
        if let Some(other) = out.iter().find(|c| c.scene_index == i) {
            return Err(IoError::trial(
                dir,
                format!(
                    "two files for {name}: {} and {}",
                    other.path.display(),
                    path.display()
                ),
            ));
        }
        out.push(CameraFile {
            name: name.clone(),
            scene_index: i,
            path,
        });
    }
    out.sort_by_key(|c| c.scene_index);
    Ok(out)
}

/// Names the files without a list: `cam<k>` after the stem when every stem starts with `cam<k>`, else the
/// i-th file in natural order is `cam<i>`; `cam<k>` is scene camera k − 1.
fn files_by_number(dir: &Path, files: Vec<(String, PathBuf)>) -> Result<Vec<CameraFile>> {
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
    Ok(out
        .into_iter()
        .map(|(k, path)| CameraFile {
            name: format!("cam{k}"),
            scene_index: k - 1,
            path,
        })
        .collect())
}

/// Reads the detections file of one camera, by extension and content (see [`crate::read_detections`]), its
/// points held to the image.
fn read_camera(path: &Path, image_size: [u32; 2], track: usize) -> Result<Detections2d> {
    let bytes = crate::csv_formats::read_bytes(path)?;
    crate::parse_detections_track(path, bytes, Some(image_size), track)
}

/// The calibration.toml of a trial without a scene file given: an Anipose trial (`pose-2d/`) must have one
/// ([`find_calibration`]: in the folder or a parent); any other trial uses one in the folder itself
/// (`calibration.toml` or `calibration/calibration.toml`), else its AcinoSet scene ([`find_scene`]).
fn calibration_here(dir: &Path) -> Result<Option<PathBuf>> {
    if dir.join("pose-2d").is_dir() {
        return find_calibration(dir).map(Some).ok_or_else(|| {
            IoError::trial(
                dir,
                "an Anipose trial (pose-2d/) needs a calibration.toml (or calibration/calibration.toml) here or in a parent folder",
            )
        });
    }
    Ok([
        dir.join("calibration.toml"),
        dir.join("calibration").join("calibration.toml"),
    ]
    .into_iter()
    .find(|p| p.is_file()))
}

/// Loads a trial folder: optional `metadata.json`, one 2D file per camera from `dlc/` (`.h5` preferred over a
/// `.csv` of the same stem, see [`TrialOptions::prefer`]), `sleap/` (`<camera>.analysis.h5`, track
/// [`TrialOptions::track`]), `pose-2d/` (Anipose) or `points2d/`, and the calibration: [`TrialOptions::scene`]
/// when given (a `.toml` is read as a calibration.toml), else a calibration.toml (an Anipose trial's by
/// [`find_calibration`]; any other trial's only in its own folder), else the AcinoSet scene ([`find_scene`]).
/// A calibration.toml's translations are in [`TrialOptions::calibration_units`], and its camera names name
/// the cameras as metadata.json's `cameras` list does (the two must agree when both are given).
///
/// Camera names: when metadata.json lists `cameras`, the list names the scene's cameras in order (a 4-camera
/// scene listed as `cam1, cam2, cam3, cam6` has `cam6` as its fourth camera), each file belongs to the listed
/// name its stem is, or starts with (`cam6DLC_resnet50….h5` is `cam6`), and a file named after no listed camera
/// is an error. Without a list, cameras are named `cam<k>` after the file stem when every stem starts with
/// `cam<k>`, else the i-th file in natural sort order is `cam<i>`; `cam<k>` is scene camera k − 1.
/// [`TrialOptions::cameras`] picks cameras by those names.
///
/// Validation: the requested cameras (options, else the metadata list) must have files; without a list the
/// camera numbers must be contiguous from `cam1`; the scene must have every camera (with a list: exactly the
/// listed cameras); `image_size` must equal the scene's resolution; points must lie within
/// [`crate::PixelBounds::for_image`]; each camera's frame range must overlap another camera's; the metadata frame
/// range, if given, must overlap the data.
pub fn load_trial(dir: impl AsRef<Path>, opts: &TrialOptions) -> Result<Trial> {
    let dir = dir.as_ref();
    if !dir.is_dir() {
        return Err(IoError::trial(dir, "not a folder"));
    }
    let meta_path = dir.join("metadata.json");
    let metadata = if meta_path.is_file() {
        read_metadata(&meta_path)?
    } else if meta_path.exists() {
        return Err(IoError::trial(
            &meta_path,
            "is not a file (a folder?): expected the trial's metadata JSON",
        ));
    } else {
        TrialMetadata::default()
    };
    let files = detection_files(dir, opts.prefer)?;
    // A calibration.toml is read before the files are named: its cameras' names name them.
    let toml_path = match &opts.scene {
        Some(p) if is_calibration_toml(p) => Some(p.clone()),
        Some(_) => None,
        None => calibration_here(dir)?,
    };
    let toml_scene = match &toml_path {
        Some(p) => Some(read_calibration(p, opts.calibration_units)?),
        None => None,
    };
    let toml_names = toml_scene.as_ref().and_then(|s| s.names.clone());
    if let (Some(list), Some(names), Some(p)) = (&metadata.cameras, &toml_names, &toml_path) {
        if list != names {
            return Err(IoError::trial(
                &meta_path,
                format!(
                    "field `cameras` [{}] differs from the camera names [{}] of {}: list the calibration's cameras in its order, or leave the field out",
                    list.join(", "),
                    names.join(", "),
                    p.display()
                ),
            ));
        }
    }
    let listed = metadata.cameras.as_deref().or(toml_names.as_deref());
    let files = match listed {
        Some(list) => files_by_list(dir, files, list)?,
        None => files_by_number(dir, files)?,
    };
    let found: Vec<&str> = files.iter().map(|c| c.name.as_str()).collect();
    let selected: Vec<CameraFile> = match &opts.cameras {
        Some(req) => {
            if req.is_empty() {
                return Err(IoError::trial(dir, "no cameras requested (empty list)"));
            }
            if let Some((_, d)) = req.iter().enumerate().find(|(i, c)| req[..*i].contains(c)) {
                return Err(IoError::trial(dir, format!("camera `{d}` requested twice")));
            }
            if let Some(list) = listed {
                if let Some(c) = req.iter().find(|c| !list.contains(c)) {
                    return Err(IoError::trial(
                        dir,
                        format!(
                            "requested camera `{c}` is not in the `cameras` list of {} [{}]",
                            meta_path.display(),
                            list.join(", ")
                        ),
                    ));
                }
            }
            let missing: Vec<&str> = req
                .iter()
                .map(String::as_str)
                .filter(|c| !found.contains(c))
                .collect();
            if !missing.is_empty() {
                return Err(IoError::trial(
                    dir,
                    format!(
                        "no detections file for requested camera(s) {}; the files are for: {}",
                        missing.join(", "),
                        found.join(", ")
                    ),
                ));
            }
            files
                .iter()
                .filter(|c| req.contains(&c.name))
                .cloned()
                .collect()
        }
        None => {
            let missing: Vec<String> = match listed {
                Some(list) => list
                    .iter()
                    .filter(|c| !found.contains(&c.as_str()))
                    .cloned()
                    .collect(),
                None => (0..files.last().map_or(0, |f| f.scene_index))
                    .filter(|k| !files.iter().any(|f| f.scene_index == *k))
                    .map(|k| format!("cam{}", k + 1))
                    .collect(),
            };
            if !missing.is_empty() {
                let how = if listed.is_some() {
                    "listed in metadata.json; pick the cameras to use with the cameras option"
                } else {
                    "list the cameras to use in metadata.json `cameras`"
                };
                return Err(IoError::trial(
                    dir,
                    format!(
                        "camera file missing for {} (found: {}); {how}",
                        missing.join(", "),
                        found.join(", ")
                    ),
                ));
            }
            files.clone()
        }
    };

    let n_wanted = match listed {
        Some(list) => list.len(),
        None => files.last().map_or(1, |f| f.scene_index + 1),
    };
    let scene = match toml_scene {
        Some(s) => s,
        None => {
            let scene_path = match &opts.scene {
                Some(p) => p.clone(),
                None => find_scene(dir, Some(n_wanted))?,
            };
            read_scene(&scene_path)?
        }
    };
    let scene_path = scene.path.clone();
    match listed {
        Some(list) if list.len() != scene.cameras.len() => {
            return Err(IoError::trial(
                &meta_path,
                format!(
                    "field `cameras` lists {} cameras [{}], but the scene {} has {}: the list names the scene's cameras in order",
                    list.len(),
                    list.join(", "),
                    scene_path.display(),
                    scene.cameras.len()
                ),
            ));
        }
        Some(_) => {}
        None => {
            for c in &selected {
                if c.scene_index >= scene.cameras.len() {
                    return Err(IoError::trial(
                        dir,
                        format!(
                            "scene {} has {} cameras, but there is a detections file for {}: {}",
                            scene_path.display(),
                            scene.cameras.len(),
                            c.name,
                            c.path.display()
                        ),
                    ));
                }
            }
        }
    }
    if let Some(size) = metadata.image_size {
        for c in &selected {
            let res = scene.cameras[c.scene_index].resolution;
            if size != res {
                return Err(IoError::trial(
                    dir,
                    format!(
                        "metadata.json image_size {size:?} differs from the resolution {res:?} of camera {} in {}",
                        c.name,
                        scene_path.display()
                    ),
                ));
            }
        }
    }

    let track = opts.track.unwrap_or(0);
    let detections = selected
        .iter()
        .map(|c| read_camera(&c.path, scene.cameras[c.scene_index].resolution, track))
        .collect::<Result<Vec<_>>>()?;
    let cameras: Vec<String> = selected.iter().map(|c| c.name.clone()).collect();
    check_overlap(dir, &cameras, &detections)?;
    let known: Vec<&str> = match listed {
        Some(list) => list.iter().map(String::as_str).collect(),
        None => found.clone(),
    };
    let (encoders, mounts) = read_rig_files(dir, &cameras, &known)?;
    let trial = Trial {
        dir: dir.to_path_buf(),
        metadata,
        scene,
        cameras,
        scene_index: selected.iter().map(|c| c.scene_index).collect(),
        detections,
        encoders,
        mounts,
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

/// The rig files of a trial (docs/rig-format.md): `encoder/<camera>.csv` for each camera on a motor and
/// the optional `encoder/mount.json`. A CSV file or a mount named after no camera of the trial is an error.
/// Each camera's encoder angles (if on a motor) and the mounts by camera name.
type RigFiles = (Vec<Option<EncoderAngles>>, BTreeMap<String, MountSpec>);

fn read_rig_files(dir: &Path, cameras: &[String], known: &[&str]) -> Result<RigFiles> {
    let enc = dir.join("encoder");
    if !enc.is_dir() {
        if enc.exists() {
            return Err(IoError::trial(
                &enc,
                "is not a folder: expected `encoder/<camera>.csv` files",
            ));
        }
        return Ok((vec![None; cameras.len()], BTreeMap::new()));
    }
    let rd = std::fs::read_dir(&enc).map_err(|e| IoError::io(&enc, e))?;
    for e in rd {
        let p = e.map_err(|e| IoError::io(&enc, e))?.path();
        let is_csv = p.extension().is_some_and(|x| x.eq_ignore_ascii_case("csv"));
        let stem = p.file_stem().map(|s| s.to_string_lossy().into_owned());
        if let (true, Some(stem)) = (is_csv, stem) {
            if !known.contains(&stem.as_str()) {
                return Err(IoError::trial(
                    &p,
                    format!(
                        "encoder angles for `{stem}`, which is none of the trial's cameras [{}]: name the file <camera>.csv",
                        known.join(", ")
                    ),
                ));
            }
        }
    }
    let encoders = cameras
        .iter()
        .map(|c| {
            let p = enc.join(format!("{c}.csv"));
            p.is_file().then(|| read_encoder_csv(&p)).transpose()
        })
        .collect::<Result<Vec<_>>>()?;
    let mp = enc.join("mount.json");
    let mounts = if mp.is_file() {
        read_mounts(&mp)?
    } else {
        BTreeMap::new()
    };
    if let Some(name) = mounts.keys().find(|n| !known.contains(&n.as_str())) {
        return Err(IoError::field(
            &mp,
            name,
            format!(
                "a mount for `{name}`, which is none of the trial's cameras [{}]",
                known.join(", ")
            ),
        ));
    }
    if let Some(name) = mounts
        .keys()
        .find(|n| cameras.contains(n) && !enc.join(format!("{n}.csv")).is_file())
    {
        return Err(IoError::field(
            &mp,
            name,
            format!("a mount for `{name}`, but no encoder angles `encoder/{name}.csv` for it"),
        ));
    }
    Ok((encoders, mounts))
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
