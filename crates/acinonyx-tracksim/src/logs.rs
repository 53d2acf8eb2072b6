//! Parsers for the rig's Jetson logs (tracker-reference §10) and encoder-to-frame synchronisation.
//!
//! Formats (all stamps on the Jetson clock):
//! * `encoder_vals-…`: `ticks, sec.nsec` — published ticks (−1 × firmware count, Int16) and receive time;
//! * `kf_vals-…`: `[x0, x1, x2, x3, x4, x5], time` — EKF state each control step;
//! * `yolo_cmds-…`: `diff, time` — `640 − c_x` per detection;
//! * `N_timestamps-…`: `count-<sec><nsec>` — frame counter and capture time; the first 10 digits are
//!   seconds and the nanoseconds are **not zero-padded** (repaired by left-padding to 9 digits);
//! * `terminal_logs-…`: a line containing `skipping` marks a dropped frame whose counter is the last
//!   space-separated token of the following line (as the public post-processing script reads it).
//!
//! Times accept `sec.frac` decimals or plain integers of 10 (s), 13 (ms), 16 (µs) or 19 (ns) digits;
//! separators may be commas, tabs or spaces. Every malformed line is an error naming the file and line.
//!
//! [`sync_frames`] drops skipped frames and gives each frame the encoder angle at `stamp + offset`,
//! either from the nearest sample (the original procedure) or linearly interpolated. Angles are
//! reported in both signs: published (θ_pub = ticks·2π/102000, the FTE convention) and firmware
//! (θ_fw = −θ_pub, the tracker convention).

use std::path::Path;

/// Log parsing / synchronisation errors.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// A malformed line.
    #[error("{file}:{line}: {msg}")]
    Parse {
        /// File name.
        file: String,
        /// 1-based line number.
        line: usize,
        /// What was wrong and what was expected.
        msg: String,
    },
    /// The file could not be read.
    #[error("reading {file}: {source}")]
    Io {
        /// File name.
        file: String,
        /// Underlying error.
        source: std::io::Error,
    },
    /// Synchronisation impossible.
    #[error("synchronisation: {0}")]
    Sync(String),
}

/// One published encoder sample.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EncoderSample {
    /// Receive time (ns).
    pub t_ns: i64,
    /// Published ticks (−1 × firmware count), unwrapped across Int16 overflow.
    pub ticks: i64,
}

/// One EKF state line.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct KfSample {
    /// Time (ns).
    pub t_ns: i64,
    /// State `[θ̈, φ̈, θ̇, φ̇, θ, φ]`.
    pub x: [f64; 6],
}

/// One detector command.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct YoloCmd {
    /// Time (ns).
    pub t_ns: i64,
    /// `640 − c_x` (px).
    pub diff: i32,
}

/// One frame stamp.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameStamp {
    /// Frame counter.
    pub count: u64,
    /// Capture time (ns), repaired.
    pub t_ns: i64,
}

fn perr(file: &str, line: usize, msg: impl Into<String>) -> LogError {
    LogError::Parse {
        file: file.into(),
        line,
        msg: msg.into(),
    }
}

/// Parse a time field: `sec.frac` or an integer of 10/13/16/19 digits. Returns ns.
pub fn parse_time(s: &str) -> Result<i64, String> {
    let s = s.trim();
    let bad = || format!("expected a time `sec.nsec` or 10/13/16/19-digit integer, found {s:?}");
    if let Some((sec, frac)) = s.split_once('.') {
        if sec.is_empty()
            || frac.is_empty()
            || frac.len() > 9
            || !sec.bytes().all(|b| b.is_ascii_digit())
            || !frac.bytes().all(|b| b.is_ascii_digit())
        {
            return Err(bad());
        }
        let sec: i64 = sec.parse().map_err(|_| bad())?;
        let frac: i64 = format!("{frac:0<9}").parse().map_err(|_| bad())?;
        return sec
            .checked_mul(1_000_000_000)
            .and_then(|v| v.checked_add(frac))
            .ok_or_else(bad);
    }
    if !s.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let v: i64 = s.parse().map_err(|_| bad())?;
    let scale = match s.len() {
        10 => 1_000_000_000,
        13 => 1_000_000,
        16 => 1_000,
        19 => 1,
        _ => return Err(bad()),
    };
    v.checked_mul(scale).ok_or_else(bad)
}

/// Repair a frame stamp `<sec><nsec>`: the first 10 digits are seconds, the rest the unpadded nanoseconds.
pub fn repair_frame_stamp(digits: &str) -> Result<i64, String> {
    let bad =
        || format!("expected 11..=19 digits `<10-digit sec><nsec, unpadded>`, found {digits:?}");
    if !(11..=19).contains(&digits.len()) || !digits.bytes().all(|b| b.is_ascii_digit()) {
        return Err(bad());
    }
    let (sec, nsec) = digits.split_at(10);
    let sec: i64 = sec.parse().map_err(|_| bad())?;
    let nsec: i64 = nsec.parse().map_err(|_| bad())?;
    Ok(sec * 1_000_000_000 + nsec)
}

fn split_fields(line: &str) -> Vec<&str> {
    line.split([',', '\t', ' '])
        .filter(|f| !f.is_empty())
        .collect()
}

fn lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty())
}

/// Parse an encoder log (`ticks, time`), unwrapping Int16 overflow; stamps must not go backwards.
pub fn parse_encoder(text: &str, file: &str) -> Result<Vec<EncoderSample>, LogError> {
    let mut out: Vec<EncoderSample> = Vec::new();
    let mut last_raw: Option<i64> = None;
    let mut offset = 0i64;
    for (n, line) in lines(text) {
        let f = split_fields(line);
        if f.len() != 2 {
            return Err(perr(
                file,
                n,
                format!("expected `ticks, time`, found {line:?}"),
            ));
        }
        let raw: i64 = f[0]
            .parse::<i16>()
            .map_err(|_| perr(file, n, format!("expected Int16 ticks, found {:?}", f[0])))?
            .into();
        let t_ns = parse_time(f[1]).map_err(|m| perr(file, n, m))?;
        if let Some(prev) = last_raw {
            let d = raw - prev;
            if d > 32768 {
                offset -= 65536;
            } else if d < -32768 {
                offset += 65536;
            }
        }
        last_raw = Some(raw);
        if out.last().is_some_and(|p| t_ns < p.t_ns) {
            return Err(perr(file, n, "timestamp goes backwards"));
        }
        out.push(EncoderSample {
            t_ns,
            ticks: raw + offset,
        });
    }
    Ok(out)
}

/// Parse a KF state log (`[x0, …, x5], time`).
pub fn parse_kf(text: &str, file: &str) -> Result<Vec<KfSample>, LogError> {
    let mut out = Vec::new();
    for (n, line) in lines(text) {
        let (vec, rest) = line
            .strip_prefix('[')
            .and_then(|l| l.split_once(']'))
            .ok_or_else(|| {
                perr(
                    file,
                    n,
                    format!("expected `[x0, ..., x5], time`, found {line:?}"),
                )
            })?;
        let vals: Vec<&str> = vec.split(',').map(str::trim).collect();
        if vals.len() != 6 {
            return Err(perr(
                file,
                n,
                format!("expected 6 state values, found {}", vals.len()),
            ));
        }
        let mut x = [0.0; 6];
        for (xi, v) in x.iter_mut().zip(&vals) {
            *xi = v
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| perr(file, n, format!("expected a finite number, found {v:?}")))?;
        }
        let t = rest.trim_start_matches([',', ' ', '\t']);
        let t_ns = parse_time(t).map_err(|m| perr(file, n, m))?;
        out.push(KfSample { t_ns, x });
    }
    Ok(out)
}

/// Parse a detector command log (`diff, time`).
pub fn parse_yolo(text: &str, file: &str) -> Result<Vec<YoloCmd>, LogError> {
    let mut out = Vec::new();
    for (n, line) in lines(text) {
        let f = split_fields(line);
        if f.len() != 2 {
            return Err(perr(
                file,
                n,
                format!("expected `diff, time`, found {line:?}"),
            ));
        }
        let diff: i32 = f[0].parse().map_err(|_| {
            perr(
                file,
                n,
                format!("expected an integer diff, found {:?}", f[0]),
            )
        })?;
        let t_ns = parse_time(f[1]).map_err(|m| perr(file, n, m))?;
        out.push(YoloCmd { t_ns, diff });
    }
    Ok(out)
}

/// Parse a frame-stamp log (`count-<sec><nsec>`, nsec unpadded). Counters must increase and the repaired
/// stamps must not go backwards (an error names the line).
pub fn parse_timestamps(text: &str, file: &str) -> Result<Vec<FrameStamp>, LogError> {
    let mut out: Vec<FrameStamp> = Vec::new();
    for (n, line) in lines(text) {
        let (c, d) = line.split_once('-').ok_or_else(|| {
            perr(
                file,
                n,
                format!("expected `count-<sec><nsec>`, found {line:?}"),
            )
        })?;
        let count: u64 = c
            .trim()
            .parse()
            .map_err(|_| perr(file, n, format!("expected a frame counter, found {c:?}")))?;
        let t_ns = repair_frame_stamp(d.trim()).map_err(|m| perr(file, n, m))?;
        if let Some(p) = out.last() {
            if count <= p.count {
                return Err(perr(
                    file,
                    n,
                    format!(
                        "frame counter {count} after {}: counters must increase",
                        p.count
                    ),
                ));
            }
            if t_ns < p.t_ns {
                return Err(perr(
                    file,
                    n,
                    format!(
                        "timestamp goes backwards: frame {count} is stamped {:.3} ms before frame {}",
                        (p.t_ns - t_ns) as f64 / 1e6,
                        p.count
                    ),
                ));
            }
        }
        out.push(FrameStamp { count, t_ns });
    }
    Ok(out)
}

/// Dropped frames from a terminal log: after each line containing `skipping`, the last space-separated
/// token of the next line is the frame counter.
pub fn parse_skipped(text: &str, file: &str) -> Result<Vec<u64>, LogError> {
    let all: Vec<&str> = text.lines().collect();
    let mut out = Vec::new();
    for (i, l) in all.iter().enumerate() {
        if l.contains("skipping") {
            let next = all.get(i + 1).ok_or_else(|| {
                perr(
                    file,
                    i + 1,
                    "`skipping` line without the following frame-counter line",
                )
            })?;
            let tok = next.split(' ').next_back().unwrap_or("").trim();
            let v = tok.parse().map_err(|_| {
                perr(
                    file,
                    i + 2,
                    format!("expected a frame counter as the last token, found {tok:?}"),
                )
            })?;
            out.push(v);
        }
    }
    Ok(out)
}

/// Read a file and apply a parser, naming the file in errors.
pub fn read_with<T>(
    path: &Path,
    parse: fn(&str, &str) -> Result<T, LogError>,
) -> Result<T, LogError> {
    let file = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| LogError::Io {
        file: file.clone(),
        source,
    })?;
    parse(&text, &file)
}

/// How encoder angles are matched to frames.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SyncOptions {
    /// The encoder sample for a frame is taken at `frame stamp + latency_offset_ns` (ns); positive when
    /// encoder stamps lag frame stamps.
    pub latency_offset_ns: i64,
    /// Interpolate linearly between the neighbouring samples (otherwise nearest sample).
    pub interpolate: bool,
    /// Frames farther than this from any encoder sample are left out (ns).
    pub max_gap_ns: i64,
}

impl Default for SyncOptions {
    fn default() -> Self {
        Self {
            latency_offset_ns: 0,
            interpolate: true,
            max_gap_ns: 50_000_000,
        }
    }
}

/// Encoder angle for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameAngle {
    /// Frame counter.
    pub count: u64,
    /// Frame stamp (ns).
    pub t_ns: i64,
    /// Angle in the published convention (ticks·2π/102000), as the rotating FTE uses it (rad).
    pub theta_published: f64,
    /// Angle in the firmware/tracker convention (−θ_published) (rad).
    pub theta_firmware: f64,
    /// Distance from the query time to the nearest encoder sample (ns).
    pub nearest_gap_ns: i64,
    /// Span between the two encoder samples the angle was interpolated between (ns); 0 when the nearest
    /// sample was taken (nearest matching, or a query time outside the encoder's span).
    pub interval_ns: i64,
}

/// Result of [`sync_frames`].
#[derive(Clone, Debug, PartialEq)]
pub struct SyncResult {
    /// Frames with an angle, in stamp order.
    pub frames: Vec<FrameAngle>,
    /// Frames dropped as `skipping`.
    pub skipped: usize,
    /// Frames without an encoder sample within `max_gap_ns`.
    pub out_of_range: usize,
}

/// Index of the sample nearest to `t` in sorted stamps.
pub fn nearest_index(sorted: &[i64], t: i64) -> Option<usize> {
    if sorted.is_empty() {
        return None;
    }
    let i = sorted.partition_point(|&s| s < t);
    if i == 0 {
        return Some(0);
    }
    if i == sorted.len() {
        return Some(i - 1);
    }
    Some(if t - sorted[i - 1] <= sorted[i] - t {
        i - 1
    } else {
        i
    })
}

/// Match each stamp of `a` to the nearest stamp of `b` (e.g. camera-2 frames to camera-1 frames):
/// `(index in b, b − a in ns)`.
pub fn match_nearest(a: &[i64], b: &[i64]) -> Vec<Option<(usize, i64)>> {
    a.iter()
        .map(|&t| nearest_index(b, t).map(|j| (j, b[j] - t)))
        .collect()
}

/// Per-frame encoder angle for one camera.
pub fn sync_frames(
    frames: &[FrameStamp],
    skipped: &[u64],
    enc: &[EncoderSample],
    opts: SyncOptions,
) -> Result<SyncResult, LogError> {
    if enc.is_empty() {
        return Err(LogError::Sync("no encoder samples".into()));
    }
    let stamps: Vec<i64> = enc.iter().map(|e| e.t_ns).collect();
    let rad = 2.0 * std::f64::consts::PI / acinonyx_track::COUNTS_PER_REV;
    let mut res = SyncResult {
        frames: Vec::new(),
        skipped: 0,
        out_of_range: 0,
    };
    let mut sorted: Vec<FrameStamp> = frames.to_vec();
    sorted.sort_by_key(|f| f.t_ns);
    for f in sorted {
        if skipped.contains(&f.count) {
            res.skipped += 1;
            continue;
        }
        let q = f.t_ns + opts.latency_offset_ns;
        let j = nearest_index(&stamps, q).expect("non-empty");
        let gap = (stamps[j] - q).abs();
        if gap > opts.max_gap_ns {
            res.out_of_range += 1;
            continue;
        }
        let (ticks, interval_ns) = if opts.interpolate {
            let i = stamps.partition_point(|&s| s <= q);
            if i == 0 || i == stamps.len() {
                (enc[j].ticks as f64, 0)
            } else {
                let (a, b) = (&enc[i - 1], &enc[i]);
                let span = (b.t_ns - a.t_ns) as f64;
                let w = if span > 0.0 {
                    (q - a.t_ns) as f64 / span
                } else {
                    0.0
                };
                (
                    a.ticks as f64 + w * (b.ticks - a.ticks) as f64,
                    b.t_ns - a.t_ns,
                )
            }
        } else {
            (enc[j].ticks as f64, 0)
        };
        let theta_published = ticks * rad;
        res.frames.push(FrameAngle {
            count: f.count,
            t_ns: f.t_ns,
            theta_published,
            theta_firmware: -theta_published,
            nearest_gap_ns: gap,
            interval_ns,
        });
    }
    Ok(res)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_stamp_repair() {
        assert_eq!(
            parse_time("1663825560.5").unwrap(),
            1_663_825_560_500_000_000
        );
        assert_eq!(
            parse_time("1663825560123").unwrap(),
            1_663_825_560_123_000_000
        );
        assert!(
            parse_time("12.3.4").is_err()
                && parse_time("abc").is_err()
                && parse_time("123").is_err()
        );
        // nsec 5000000 (5 ms) written unpadded as "5000000".
        assert_eq!(
            repair_frame_stamp("16638255605000000").unwrap(),
            1_663_825_560_005_000_000
        );
        assert_eq!(
            repair_frame_stamp("16638255607").unwrap(),
            1_663_825_560_000_000_007
        );
        assert!(repair_frame_stamp("123").is_err());
    }

    #[test]
    fn malformed_lines_name_file_and_line() {
        let e = parse_encoder("10, 1663825560.0\nxx, 1663825560.1\n", "enc.txt").unwrap_err();
        assert_eq!(
            e.to_string().split(':').take(2).collect::<Vec<_>>(),
            ["enc.txt", "2"]
        );
        let e = parse_kf("[1, 2, 3], 1663825560.0\n", "kf.txt").unwrap_err();
        assert!(e.to_string().starts_with("kf.txt:1:"), "{e}");
        let e = parse_timestamps("1-16638255605\n2-x\n", "ts.txt").unwrap_err();
        assert!(e.to_string().starts_with("ts.txt:2:"), "{e}");
        let e = parse_yolo("12 1663825560.0 7\n", "y.txt").unwrap_err();
        assert!(e.to_string().starts_with("y.txt:1:"), "{e}");
        let e = parse_encoder("1, 1663825560.2\n2, 1663825560.1\n", "e.txt").unwrap_err();
        assert!(e.to_string().contains("backwards"), "{e}");
        let e = parse_skipped("a\nskipping frame\n", "t.txt").unwrap_err();
        assert!(e.to_string().starts_with("t.txt:2:"), "{e}");
    }

    #[test]
    fn parses_all_formats() {
        let enc = parse_encoder(
            "32000, 1663825560.000000000\n32767\t1663825560.005\n-32768, 1663825560.010\n",
            "e",
        )
        .unwrap();
        // Int16 wrap: 32767 → −32768 continues upwards.
        assert_eq!(
            enc.iter().map(|e| e.ticks).collect::<Vec<_>>(),
            [32000, 32767, 32768]
        );
        let kf = parse_kf("[0.1, -2e-3, 0, 0.5, 0.01, -0.2], 1663825560.02\n", "k").unwrap();
        assert_eq!(kf[0].x[5], -0.2);
        let y = parse_yolo("-120, 1663825560.1\n", "y").unwrap();
        assert_eq!(y[0].diff, -120);
        let sk = parse_skipped("ok\nwarning: skipping\n[gst] frame 17\nmore\n", "t").unwrap();
        assert_eq!(sk, [17]);
    }

    #[test]
    fn sync_interpolates_and_applies_offset() {
        // Encoder ramps 1 tick per ms, 200 Hz; frames every 10 ms starting at 2.5 ms.
        let t0 = 1_663_825_560_000_000_000i64;
        let enc: Vec<EncoderSample> = (0..100)
            .map(|k| EncoderSample {
                t_ns: t0 + k * 5_000_000,
                ticks: k * 5,
            })
            .collect();
        let frames: Vec<FrameStamp> = (0..20)
            .map(|k| FrameStamp {
                count: k as u64 + 1,
                t_ns: t0 + 2_500_000 + k * 10_000_000,
            })
            .collect();
        let rad = 2.0 * std::f64::consts::PI / 102000.0;
        let r = sync_frames(&frames, &[3], &enc, SyncOptions::default()).unwrap();
        assert_eq!((r.frames.len(), r.skipped), (19, 1));
        for fa in &r.frames {
            let want = ((fa.t_ns - t0) as f64 / 1e6) * rad;
            assert!((fa.theta_published - want).abs() < 1e-12);
            assert_eq!(fa.theta_firmware, -fa.theta_published);
        }
        let nearest = sync_frames(
            &frames,
            &[],
            &enc,
            SyncOptions {
                interpolate: false,
                latency_offset_ns: 1_000_000,
                ..Default::default()
            },
        )
        .unwrap();
        // 2.5 ms + 1 ms → nearest sample 5 ms.
        assert!((nearest.frames[0].theta_published - 5.0 * rad).abs() < 1e-12);
        assert!(sync_frames(&frames, &[], &[], SyncOptions::default()).is_err());
        let m = match_nearest(&[t0, t0 + 7_000_000], &[t0 + 1_000_000, t0 + 9_000_000]);
        assert_eq!(m, [Some((0, 1_000_000)), Some((1, 2_000_000))]);
    }
}
