//! `rig sync`: from the rig's Jetson logs (tracker-reference.md §10) to a trial's per-frame encoder angles
//! `TRIAL/encoder/<camera>.csv` (docs/rig-format.md) and a report of the matching.
//!
//! Log folder (one recording): for camera N (1-based, the N-th of the trial's cameras)
//! * `N_timestamps-…` — `count-<sec><nsec>` per captured frame (nanoseconds not zero-padded: repaired);
//! * `N_encoder_vals-…` — its own encoder (`ticks, sec.nsec`, published Int16 ticks), or one shared
//!   `encoder_vals-…` for every camera (the earlier single-motor recordings);
//! * `N_terminal_logs-…` or a shared `terminal_logs-…` (optional) — the `skipping` lines of dropped frames.
//!
//! `kf_vals-…` and `yolo_cmds-…` are not needed. Per camera: the dropped frames are removed, the remaining
//! frames in stamp order are the video frames 0, 1, 2, …; each gets the published encoder angle linearly
//! interpolated at its stamp + the latency offset (ticks unwrapped across the Int16 overflow first). Frames
//! farther than `max_gap` from any encoder sample get no angle and are listed in the report.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use acinonyx_tracksim::logs::{
    parse_encoder, parse_skipped, parse_timestamps, read_with, sync_frames, EncoderSample,
    SyncOptions,
};
use anyhow::{bail, Context, Result};
use serde::Serialize;

/// Settings of a synchronisation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SyncSettings {
    /// Encoder angle taken at frame stamp + this (ms); positive when the encoder's stamps lag the frames'.
    pub latency_ms: f64,
    /// Frames farther than this from any encoder sample get no angle (ms).
    pub max_gap_ms: f64,
}

impl Default for SyncSettings {
    fn default() -> Self {
        Self {
            latency_ms: 0.0,
            max_gap_ms: 50.0,
        }
    }
}

/// The matching of one camera.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct CameraSync {
    /// Trial camera name (the file written is `encoder/<camera>.csv`).
    pub camera: String,
    /// 1-based camera number of the log files.
    pub log_number: usize,
    /// Frame-stamp log read.
    pub timestamps_file: PathBuf,
    /// Encoder log read.
    pub encoder_file: PathBuf,
    /// Terminal log read for dropped frames, if any.
    pub terminal_file: Option<PathBuf>,
    /// Frames in the stamp log.
    pub frames_logged: usize,
    /// Frames reported as `skipping` and removed.
    pub frames_dropped: usize,
    /// Video frames (logged − dropped).
    pub video_frames: usize,
    /// Video frames with an angle (rows written).
    pub frames_written: usize,
    /// Video frames without an encoder sample within the maximum gap (no row written).
    pub frames_without_encoder: Vec<i64>,
    /// Encoder samples read.
    pub encoder_samples: usize,
    /// Int16 wraps of the published ticks unwrapped.
    pub tick_wraps: usize,
    /// Median interval between consecutive video frames' stamps (ms).
    pub median_frame_interval_ms: f64,
    /// Largest interval between consecutive video frames' stamps (ms).
    pub largest_frame_interval_ms: f64,
    /// Stamp gaps: consecutive video frames more than 1.5 median intervals apart.
    pub stamp_gaps: usize,
    /// Largest span between the two encoder samples an angle was interpolated between (ms).
    pub largest_interpolation_interval_ms: f64,
    /// Largest distance from a frame's query time to its nearest encoder sample (ms).
    pub largest_nearest_sample_ms: f64,
    /// Smallest and largest angle written (rad, published convention).
    pub angle_range_rad: [f64; 2],
}

/// The report of `rig sync` (also written as JSON).
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct SyncReport {
    /// Log folder.
    pub logdir: PathBuf,
    /// Trial folder.
    pub trial: PathBuf,
    /// Latency offset applied (ms).
    pub latency_ms: f64,
    /// Maximum distance to an encoder sample (ms).
    pub max_gap_ms: f64,
    /// One entry per camera with frame stamps.
    pub cameras: Vec<CameraSync>,
}

/// The synchronised angles of one camera: video frames and published angles (rad).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraAngles {
    /// Trial camera name.
    pub camera: String,
    /// Video frame numbers.
    pub frames: Vec<i64>,
    /// Published encoder angle at each frame (rad).
    pub angles: Vec<f64>,
}

/// Log files of one role, by camera number (`None`: the unnumbered shared file).
#[derive(Default)]
struct Found {
    numbered: HashMap<usize, PathBuf>,
    shared: Option<PathBuf>,
}

impl Found {
    fn add(&mut self, n: Option<usize>, p: PathBuf, role: &str) -> Result<()> {
        let slot = match n {
            Some(n) => self.numbered.entry(n).or_default(),
            None => self.shared.get_or_insert_with(PathBuf::new),
        };
        if !slot.as_os_str().is_empty() {
            bail!(
                "two {role} logs for the same camera: {} and {} (one recording per log folder)",
                slot.display(),
                p.display()
            );
        }
        *slot = p;
        Ok(())
    }
}

/// Which role a log file name has, and its camera number: `N_<role>-…` or `<role>-…`.
fn classify(name: &str) -> Option<(&'static str, Option<usize>)> {
    const ROLES: [&str; 3] = ["timestamps", "encoder_vals", "terminal_logs"];
    let (num, rest) = match name.split_once('_') {
        Some((n, rest)) if !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()) => {
            (n.parse::<usize>().ok(), rest)
        }
        _ => (None, name),
    };
    ROLES
        .into_iter()
        .find(|r| rest.starts_with(&format!("{r}-")))
        .map(|r| (r, num))
}

/// The trial's camera names in order (metadata.json's `cameras`, else `cam1`, `cam2`, …).
fn camera_names(trial: &Path) -> Result<Option<Vec<String>>> {
    if !trial.is_dir() {
        bail!(
            "{}: the trial folder does not exist (rig sync adds `encoder/` to an existing trial)",
            trial.display()
        );
    }
    let meta = trial.join("metadata.json");
    if !meta.is_file() {
        return Ok(None);
    }
    Ok(acinonyx_io::read_metadata(&meta)?.cameras)
}

fn tick_wraps(enc: &[EncoderSample]) -> usize {
    let band = |t: i64| (t + 32768).div_euclid(65536);
    enc.windows(2)
        .filter(|w| band(w[0].ticks) != band(w[1].ticks))
        .count()
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Synchronise the logs of `logdir` to the cameras of `trial`: the report and each camera's angles.
/// Nothing is written.
pub fn sync_logs(
    logdir: &Path,
    trial: &Path,
    settings: SyncSettings,
) -> Result<(SyncReport, Vec<CameraAngles>)> {
    if !(settings.latency_ms.is_finite() && settings.latency_ms.abs() <= 10_000.0) {
        bail!(
            "--latency-ms {}: expected a finite offset within ±10000 ms",
            settings.latency_ms
        );
    }
    if !(settings.max_gap_ms.is_finite() && settings.max_gap_ms > 0.0) {
        bail!(
            "maximum gap {} ms: expected a positive number",
            settings.max_gap_ms
        );
    }
    let names = camera_names(trial)?;
    let mut stamps = Found::default();
    let mut encoders = Found::default();
    let mut terminals = Found::default();
    let rd = std::fs::read_dir(logdir)
        .with_context(|| format!("{}: cannot read the log folder", logdir.display()))?;
    let mut entries: Vec<PathBuf> = rd
        .map(|e| e.map(|e| e.path()))
        .collect::<std::io::Result<_>>()
        .with_context(|| format!("{}: cannot read the log folder", logdir.display()))?;
    entries.sort();
    for p in entries {
        let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        let Some((role, n)) = classify(name) else {
            continue;
        };
        if n == Some(0) {
            bail!("{}: camera numbers of the logs start at 1", p.display());
        }
        match role {
            "timestamps" => {
                let Some(n) = n else {
                    bail!(
                        "{}: frame-stamp logs are numbered by camera, `N_timestamps-…`",
                        p.display()
                    );
                };
                stamps.add(Some(n), p, "frame-stamp")?
            }
            "encoder_vals" => encoders.add(n, p, "encoder")?,
            _ => terminals.add(n, p, "terminal")?,
        }
    }
    if stamps.numbered.is_empty() {
        bail!(
            "{}: no frame-stamp log `N_timestamps-…` (tracker-reference §10 formats)",
            logdir.display()
        );
    }
    let mut numbers: Vec<usize> = stamps.numbered.keys().copied().collect();
    numbers.sort_unstable();
    for n in encoders.numbered.keys().chain(terminals.numbered.keys()) {
        if !stamps.numbered.contains_key(n) {
            bail!(
                "{}: logs of camera {n}, but no frame-stamp log `{n}_timestamps-…`",
                logdir.display()
            );
        }
    }
    let opts = SyncOptions {
        latency_offset_ns: (settings.latency_ms * 1e6).round() as i64,
        interpolate: true,
        max_gap_ns: (settings.max_gap_ms * 1e6).round() as i64,
    };
    let mut report = SyncReport {
        logdir: logdir.to_path_buf(),
        trial: trial.to_path_buf(),
        latency_ms: settings.latency_ms,
        max_gap_ms: settings.max_gap_ms,
        cameras: vec![],
    };
    let mut out = vec![];
    for n in numbers {
        let camera = match &names {
            Some(list) => list.get(n - 1).cloned().with_context(|| {
                format!(
                    "{}: frame stamps of camera {n}, but {} lists {} cameras [{}]",
                    stamps.numbered[&n].display(),
                    trial.join("metadata.json").display(),
                    list.len(),
                    list.join(", ")
                )
            })?,
            None => format!("cam{n}"),
        };
        let ts_file = stamps.numbered[&n].clone();
        let Some(enc_file) = encoders
            .numbered
            .get(&n)
            .or(encoders.shared.as_ref())
            .cloned()
        else {
            bail!(
                "{}: camera {n} ({camera}) has frame stamps but no encoder log (`{n}_encoder_vals-…` or a \
                 shared `encoder_vals-…`)",
                ts_file.display()
            );
        };
        let term_file = terminals
            .numbered
            .get(&n)
            .or(terminals.shared.as_ref())
            .cloned();
        let frames = read_with(&ts_file, parse_timestamps)?;
        if frames.is_empty() {
            bail!("{}: no frame stamps", ts_file.display());
        }
        let enc = read_with(&enc_file, parse_encoder)?;
        if enc.is_empty() {
            bail!("{}: no encoder samples", enc_file.display());
        }
        let skipped = match &term_file {
            Some(p) => read_with(p, parse_skipped)?,
            None => vec![],
        };
        // Video frame numbers: the frames that were not dropped, in stamp order (the stamps are checked
        // to be in order by the parser).
        let mut video: HashMap<u64, i64> = HashMap::new();
        let mut video_stamps = vec![];
        for f in &frames {
            if !skipped.contains(&f.count) {
                video.insert(f.count, video.len() as i64);
                video_stamps.push(f.t_ns);
            }
        }
        let res = sync_frames(&frames, &skipped, &enc, opts)?;
        let with_angle: std::collections::HashSet<u64> =
            res.frames.iter().map(|f| f.count).collect();
        let mut without: Vec<i64> = frames
            .iter()
            .filter(|f| video.contains_key(&f.count) && !with_angle.contains(&f.count))
            .map(|f| video[&f.count])
            .collect();
        without.sort_unstable();
        let mut ca = CameraAngles {
            camera: camera.clone(),
            frames: vec![],
            angles: vec![],
        };
        for fa in &res.frames {
            ca.frames.push(video[&fa.count]);
            ca.angles.push(fa.theta_published);
        }
        let intervals: Vec<f64> = video_stamps
            .windows(2)
            .map(|w| (w[1] - w[0]) as f64 / 1e6)
            .collect();
        let med = median(intervals.clone());
        let ms = |ns: i64| ns as f64 / 1e6;
        report.cameras.push(CameraSync {
            camera,
            log_number: n,
            timestamps_file: ts_file,
            encoder_file: enc_file,
            terminal_file: term_file,
            frames_logged: frames.len(),
            frames_dropped: frames.len() - video.len(),
            video_frames: video.len(),
            frames_written: ca.frames.len(),
            frames_without_encoder: without,
            encoder_samples: enc.len(),
            tick_wraps: tick_wraps(&enc),
            median_frame_interval_ms: med,
            largest_frame_interval_ms: intervals.iter().copied().fold(0.0, f64::max),
            stamp_gaps: intervals.iter().filter(|&&d| d > 1.5 * med).count(),
            largest_interpolation_interval_ms: res
                .frames
                .iter()
                .map(|f| ms(f.interval_ns))
                .fold(0.0, f64::max),
            largest_nearest_sample_ms: res
                .frames
                .iter()
                .map(|f| ms(f.nearest_gap_ns))
                .fold(0.0, f64::max),
            angle_range_rad: if ca.angles.is_empty() {
                [0.0, 0.0]
            } else {
                [
                    ca.angles.iter().copied().fold(f64::INFINITY, f64::min),
                    ca.angles.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                ]
            },
        });
        out.push(ca);
    }
    Ok((report, out))
}

/// `frame,angle_rad` text of one camera (docs/rig-format.md).
pub fn encoder_csv(a: &CameraAngles) -> String {
    let mut s = String::from("frame,angle_rad\n");
    for (f, v) in a.frames.iter().zip(&a.angles) {
        s.push_str(&format!("{f},{v:.12}\n"));
    }
    s
}

/// The report as lines for the terminal.
pub fn report_lines(r: &SyncReport) -> Vec<String> {
    r.cameras
        .iter()
        .map(|c| {
            format!(
                "{}: {} frames logged, {} dropped, {} written to encoder/{}.csv ({} without an encoder sample); \
                 frame interval median {:.2} ms, largest {:.2} ms, {} stamp gaps; largest interpolation \
                 interval {:.2} ms, nearest sample within {:.2} ms; {} encoder samples, {} Int16 wraps; \
                 angles {:.4}..{:.4} rad",
                c.camera,
                c.frames_logged,
                c.frames_dropped,
                c.frames_written,
                c.camera,
                c.frames_without_encoder.len(),
                c.median_frame_interval_ms,
                c.largest_frame_interval_ms,
                c.stamp_gaps,
                c.largest_interpolation_interval_ms,
                c.largest_nearest_sample_ms,
                c.encoder_samples,
                c.tick_wraps,
                c.angle_range_rad[0],
                c.angle_range_rad[1]
            )
        })
        .collect()
}

/// Name of the report written into the trial's `encoder/` folder.
pub const REPORT_FILE: &str = "encoder/sync_report.json";

/// Synchronise and write `TRIAL/encoder/<camera>.csv` for every camera and the report
/// `TRIAL/encoder/sync_report.json`, all or nothing. Returns the report.
pub fn run_sync(logdir: &Path, trial: &Path, settings: SyncSettings) -> Result<SyncReport> {
    let (report, angles) = sync_logs(logdir, trial, settings)?;
    let json = serde_json::to_string_pretty(&report)? + "\n";
    let mut files: Vec<(String, Vec<u8>)> = angles
        .iter()
        .map(|a| {
            (
                format!("encoder/{}.csv", a.camera),
                encoder_csv(a).into_bytes(),
            )
        })
        .collect();
    files.push((REPORT_FILE.into(), json.into_bytes()));
    acinonyx::output::write_folder(trial, &files)?;
    Ok(report)
}
