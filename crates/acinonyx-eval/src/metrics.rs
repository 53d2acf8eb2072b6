//! Trajectory metrics exactly as the monocular cheetah paper codes them (`monocular-reference.md` §11):
//! MPE, root-relative MPJPE, centre-of-mass velocity error (CVE) and smoothness error, plus a PCK-style
//! fraction of marker positions within 50 mm.
//!
//! Frames are matched by video frame number and markers by name. A marker position or centre of mass
//! with a non-finite coordinate is *missing*: it is skipped consistently (the paper's plain means become
//! nanmeans over the valid pairs; with complete data they are identical). A metric that cannot be computed
//! is `None`, with the reason in [`Metrics::unavailable`] — never NaN.

use crate::error::{EvalError, Result};
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};

/// Distance threshold of [`Metrics::pck50`], metres.
pub const PCK_THRESHOLD_M: f64 = 0.05;

/// Marker trajectories (and optionally the centre of mass) of one reconstruction.
///
/// `positions[k][l]` is marker `marker_names[l]` at video frame `frames[k]`, metres, world frame. A
/// position (or COM) with any non-finite coordinate marks that marker (or COM) as missing in that frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    /// Video frame numbers, strictly increasing.
    pub frames: Vec<i64>,
    /// Marker names, unique.
    pub marker_names: Vec<String>,
    /// `frames.len()` rows of `marker_names.len()` positions (m).
    pub positions: Vec<Vec<[f64; 3]>>,
    /// Mass-weighted centre of mass per frame (m), if known.
    pub com: Option<Vec<[f64; 3]>>,
    /// Frame rate (Hz), if known; needed for the CVE.
    pub fps: Option<f64>,
    /// Where the trajectory came from (file path or a label), for messages.
    pub source: String,
    /// How the centre of mass was obtained, or why it is absent.
    pub com_note: String,
}

impl Trajectory {
    /// A trajectory without COM or fps, labelled `"trajectory"`.
    pub fn new(frames: Vec<i64>, marker_names: Vec<String>, positions: Vec<Vec<[f64; 3]>>) -> Self {
        Trajectory {
            frames,
            marker_names,
            positions,
            com: None,
            fps: None,
            source: "trajectory".into(),
            com_note: "no centre of mass given".into(),
        }
    }

    /// With a centre-of-mass trajectory (one entry per frame).
    pub fn with_com(mut self, com: Vec<[f64; 3]>) -> Self {
        self.com = Some(com);
        self.com_note = "centre of mass given".into();
        self
    }

    /// With a frame rate (Hz).
    pub fn with_fps(mut self, fps: f64) -> Self {
        self.fps = Some(fps);
        self
    }

    /// With a source label used in messages.
    pub fn with_source(mut self, source: impl Into<String>) -> Self {
        self.source = source.into();
        self
    }

    /// Frame range as text, e.g. `53..=82 (30 frames)`.
    pub fn frame_range(&self) -> String {
        match (self.frames.first(), self.frames.last()) {
            (Some(a), Some(b)) => format!("{a}..={b} ({} frames)", self.frames.len()),
            _ => "none".into(),
        }
    }

    /// Checks the shape invariants documented on the fields.
    pub fn validate(&self) -> Result<()> {
        let bad = |msg: String| {
            Err(EvalError::Invalid {
                what: self.source.clone(),
                msg,
            })
        };
        if self.frames.is_empty() {
            return bad("no frames".into());
        }
        if self.marker_names.is_empty() {
            return bad("no markers".into());
        }
        if self.positions.len() != self.frames.len() {
            return bad(format!(
                "{} position rows for {} frames",
                self.positions.len(),
                self.frames.len()
            ));
        }
        if let Some(k) = self.frames.windows(2).position(|w| w[1] <= w[0]) {
            return bad(format!(
                "frames must be strictly increasing: frame {} follows {} (index {})",
                self.frames[k + 1],
                self.frames[k],
                k + 1
            ));
        }
        let mut seen = BTreeSet::new();
        for name in &self.marker_names {
            if name.is_empty() || !seen.insert(name.as_str()) {
                return bad(format!("marker name {name:?} is empty or repeated"));
            }
        }
        if let Some(k) = self
            .positions
            .iter()
            .position(|row| row.len() != self.marker_names.len())
        {
            return bad(format!(
                "frame {} has {} positions for {} markers",
                self.frames[k],
                self.positions[k].len(),
                self.marker_names.len()
            ));
        }
        if let Some(c) = &self.com {
            if c.len() != self.frames.len() {
                return bad(format!(
                    "{} centre-of-mass rows for {} frames",
                    c.len(),
                    self.frames.len()
                ));
            }
        }
        if let Some(f) = self.fps {
            if !(f.is_finite() && f > 0.0) {
                return bad(format!("fps must be a positive number, got {f}"));
            }
        }
        Ok(())
    }
}

/// Per-marker errors.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MarkerMetrics {
    /// Marker name.
    pub name: String,
    /// Mean unaligned position error over the frames where the marker is valid in both (mm).
    pub mpe_mm: Option<f64>,
    /// Mean root-relative error (mm).
    pub mpjpe_mm: Option<f64>,
    /// Number of common frames where the marker is valid in both trajectories.
    pub frames: usize,
}

/// The metrics of an estimate against a reference. `None` = not computable; see [`Metrics::unavailable`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Metrics {
    /// Mean position error: mean over markers of the mean over frames of ‖p̂ − p‖, no alignment (mm).
    pub mpe_mm: Option<f64>,
    /// Root-relative MPJPE: as MPE after subtracting from each skeleton its per-frame marker centroid (mm).
    pub mpjpe_mm: Option<f64>,
    /// COM velocity error: √(mean over frames and x, y, z of (v̂ − v)²), v = fps·(c_{k+1} − c_k) (m/s).
    pub cve_mps: Option<f64>,
    /// Smoothness error: mean over (k, l) of |‖p̂_{k+1,l} − p̂_{k,l}‖ − ‖p_{k+1,l} − p_{k,l}‖| (mm).
    pub smoothness_mm: Option<f64>,
    /// Fraction of valid (frame, marker) pairs whose unaligned error is ≤ 50 mm.
    pub pck50: Option<f64>,
    /// Number of common video frames.
    pub n_frames: usize,
    /// First common video frame.
    pub first_frame: i64,
    /// Last common video frame.
    pub last_frame: i64,
    /// Number of markers compared (the reference's).
    pub n_markers: usize,
    /// Frame rate used for the CVE (Hz).
    pub fps: Option<f64>,
    /// Reason for each metric that is `None`, keyed by its field name.
    pub unavailable: BTreeMap<String, String>,
    /// Things worth knowing (ignored frames or markers, skipped missing values).
    pub notes: Vec<String>,
    /// Per-marker MPE and MPJPE, in reference marker order.
    pub per_marker: Vec<MarkerMetrics>,
}

fn valid(p: &[f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

fn dist(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
}

fn sub(a: &[f64; 3], b: &[f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// Running mean that is `None` when empty or non-finite.
#[derive(Default, Clone, Copy)]
struct Mean {
    sum: f64,
    n: usize,
}

impl Mean {
    fn add(&mut self, v: f64) {
        self.sum += v;
        self.n += 1;
    }
    fn get(&self) -> Option<f64> {
        let m = self.sum / self.n as f64;
        (self.n > 0 && m.is_finite()).then_some(m)
    }
}

/// Mean over the markers that have a value (the paper's "mean over markers of the mean over frames").
fn mean_of_means(per_marker: &[Mean]) -> Option<f64> {
    let mut m = Mean::default();
    per_marker
        .iter()
        .filter_map(Mean::get)
        .for_each(|v| m.add(v));
    m.get()
}

/// The frame rate both trajectories agree on (either may be unknown).
fn common_fps(reference: &Trajectory, estimate: &Trajectory) -> Result<Option<f64>> {
    match (reference.fps, estimate.fps) {
        (Some(a), Some(b)) if (a - b).abs() > 1e-9 * a.abs().max(b.abs()) => {
            Err(EvalError::Invalid {
                what: format!("{} vs {}", reference.source, estimate.source),
                msg: format!("frame rates differ ({a} Hz vs {b} Hz); pass --fps to override both"),
            })
        }
        (a, b) => Ok(a.or(b)),
    }
}

/// All metrics of `estimate` against `reference`, over their common video frames and the reference's markers.
///
/// Errors: an invalid trajectory, no common frame, an estimate lacking some reference marker, or
/// different frame rates. Markers the estimate has beyond the reference's are ignored (noted).
pub fn metrics(reference: &Trajectory, estimate: &Trajectory) -> Result<Metrics> {
    reference.validate()?;
    estimate.validate()?;
    let fps = common_fps(reference, estimate)?;

    let est_index: BTreeMap<i64, usize> = estimate
        .frames
        .iter()
        .enumerate()
        .map(|(j, &f)| (f, j))
        .collect();
    // (video frame, reference row, estimate row)
    let common: Vec<(i64, usize, usize)> = reference
        .frames
        .iter()
        .enumerate()
        .filter_map(|(i, f)| est_index.get(f).map(|&j| (*f, i, j)))
        .collect();
    if common.is_empty() {
        return Err(EvalError::NoOverlap {
            reference: reference.source.clone(),
            estimate: estimate.source.clone(),
            reference_frames: reference.frame_range(),
            estimate_frames: estimate.frame_range(),
        });
    }
    let est_marker: BTreeMap<&str, usize> = estimate
        .marker_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.as_str(), j))
        .collect();
    let missing: Vec<String> = reference
        .marker_names
        .iter()
        .filter(|n| !est_marker.contains_key(n.as_str()))
        .cloned()
        .collect();
    if !missing.is_empty() {
        return Err(EvalError::MissingMarkers {
            reference: reference.source.clone(),
            estimate: estimate.source.clone(),
            missing,
            present: estimate.marker_names.clone(),
        });
    }
    // (reference column, estimate column) per compared marker
    let markers: Vec<(usize, usize)> = reference
        .marker_names
        .iter()
        .enumerate()
        .map(|(i, n)| (i, est_marker[n.as_str()]))
        .collect();

    let mut notes = Vec::new();
    let ref_set: BTreeSet<&str> = reference.marker_names.iter().map(String::as_str).collect();
    let extra: Vec<&str> = estimate
        .marker_names
        .iter()
        .map(String::as_str)
        .filter(|n| !ref_set.contains(n))
        .collect();
    if !extra.is_empty() {
        notes.push(format!(
            "estimate markers not in the reference, ignored: {}",
            extra.join(", ")
        ));
    }
    for (t, label) in [(reference, "reference"), (estimate, "estimate")] {
        let outside = t.frames.len() - common.len();
        if outside > 0 {
            notes.push(format!(
                "{outside} {label} frame(s) have no counterpart in the other trajectory, ignored"
            ));
        }
    }

    // Pairs (reference position, estimate position) per common frame and marker; None when either is missing.
    let pair = |k: usize, m: usize| -> Option<(&[f64; 3], &[f64; 3])> {
        let (_, i, j) = common[k];
        let (p, q) = (
            &reference.positions[i][markers[m].0],
            &estimate.positions[j][markers[m].1],
        );
        (valid(p) && valid(q)).then_some((p, q))
    };
    let nm = markers.len();
    let mut mpe = vec![Mean::default(); nm];
    let mut mpjpe = vec![Mean::default(); nm];
    let (mut within, mut total, mut skipped) = (0usize, 0usize, 0usize);
    for k in 0..common.len() {
        let present: Vec<usize> = (0..nm).filter(|&m| pair(k, m).is_some()).collect();
        skipped += nm - present.len();
        if present.is_empty() {
            continue;
        }
        // Centroid of the markers valid in both, per skeleton (root-relative MPJPE).
        let mut cr = [0.0; 3];
        let mut ce = [0.0; 3];
        for &m in &present {
            let (p, q) = pair(k, m).expect("present");
            for a in 0..3 {
                cr[a] += p[a] / present.len() as f64;
                ce[a] += q[a] / present.len() as f64;
            }
        }
        for &m in &present {
            let (p, q) = pair(k, m).expect("present");
            let d = dist(q, p);
            mpe[m].add(d);
            mpjpe[m].add(dist(&sub(q, &ce), &sub(p, &cr)));
            total += 1;
            if d <= PCK_THRESHOLD_M {
                within += 1;
            }
        }
    }
    if skipped > 0 {
        notes.push(format!(
            "{skipped} (frame, marker) position(s) missing in either trajectory, skipped"
        ));
    }

    // Consecutive video frames among the common ones (forward differences).
    let steps: Vec<usize> = (0..common.len().saturating_sub(1))
        .filter(|&k| common[k + 1].0 == common[k].0 + 1)
        .collect();
    let mut smooth = Mean::default();
    for &k in &steps {
        for m in 0..nm {
            if let (Some((p0, q0)), Some((p1, q1))) = (pair(k, m), pair(k + 1, m)) {
                smooth.add((dist(q1, q0) - dist(p1, p0)).abs());
            }
        }
    }

    let mut unavailable = BTreeMap::new();
    let mut need = |name: &str, v: Option<f64>, why: &str| {
        if v.is_none() {
            unavailable.insert(name.to_string(), why.to_string());
        }
        v
    };
    let no_pairs = "no (frame, marker) with a valid position in both trajectories";
    let mpe_mm = need("mpe_mm", mean_of_means(&mpe).map(|v| v * 1000.0), no_pairs);
    let mpjpe_mm = need(
        "mpjpe_mm",
        mean_of_means(&mpjpe).map(|v| v * 1000.0),
        no_pairs,
    );
    let pck = (total > 0).then(|| within as f64 / total as f64);
    let pck50 = need("pck50", pck, no_pairs);
    let smoothness_mm = need(
        "smoothness_mm",
        smooth.get().map(|v| v * 1000.0),
        "no two consecutive common video frames with a marker valid in both trajectories",
    );
    let (cve, why) = cve(reference, estimate, &common, &steps, fps);
    let cve_mps = need("cve_mps", cve, &why);

    let per_marker = markers
        .iter()
        .enumerate()
        .map(|(m, &(i, _))| MarkerMetrics {
            name: reference.marker_names[i].clone(),
            mpe_mm: mpe[m].get().map(|v| v * 1000.0),
            mpjpe_mm: mpjpe[m].get().map(|v| v * 1000.0),
            frames: mpe[m].n,
        })
        .collect();
    Ok(Metrics {
        mpe_mm,
        mpjpe_mm,
        cve_mps,
        smoothness_mm,
        pck50,
        n_frames: common.len(),
        first_frame: common[0].0,
        last_frame: common[common.len() - 1].0,
        n_markers: nm,
        fps,
        unavailable,
        notes,
        per_marker,
    })
}

/// CVE, or the reason it is not computable.
fn cve(
    reference: &Trajectory,
    estimate: &Trajectory,
    common: &[(i64, usize, usize)],
    steps: &[usize],
    fps: Option<f64>,
) -> (Option<f64>, String) {
    let (cr, ce) = match (&reference.com, &estimate.com) {
        (Some(a), Some(b)) => (a, b),
        (None, _) => {
            return (
                None,
                format!(
                    "the reference {} has no centre of mass: {}",
                    reference.source, reference.com_note
                ),
            )
        }
        (_, None) => {
            return (
                None,
                format!(
                    "the estimate {} has no centre of mass: {}",
                    estimate.source, estimate.com_note
                ),
            )
        }
    };
    let Some(fps) = fps else {
        return (
            None,
            "frame rate unknown (neither file gives it; pass --fps)".into(),
        );
    };
    let mut sq = Mean::default();
    for &k in steps {
        let ((_, i0, j0), (_, i1, j1)) = (common[k], common[k + 1]);
        let (r0, r1, e0, e1) = (&cr[i0], &cr[i1], &ce[j0], &ce[j1]);
        if [r0, r1, e0, e1].iter().all(|c| valid(c)) {
            for a in 0..3 {
                let dv = fps * (e1[a] - e0[a]) - fps * (r1[a] - r0[a]);
                sq.add(dv * dv);
            }
        }
    }
    match sq.get() {
        Some(v) => (Some(v.sqrt()), String::new()),
        None => (
            None,
            "no two consecutive common video frames with a valid centre of mass in both".into(),
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A synthetic gallop-like motion: `n` frames of 4 markers moving and wobbling.
    fn synthetic(n: usize, first: i64) -> Trajectory {
        let names = ["a", "b", "c", "d"].map(String::from).to_vec();
        let pos = (0..n)
            .map(|k| {
                let t = k as f64 / 100.0;
                (0..4)
                    .map(|l| {
                        let l = l as f64;
                        [
                            10.0 * t + 0.3 * l,
                            0.1 * (7.0 * t + l).sin(),
                            0.5 + 0.05 * (11.0 * t * (l + 1.0)).cos(),
                        ]
                    })
                    .collect()
            })
            .collect();
        let com = (0..n)
            .map(|k| [10.0 * k as f64 / 100.0, 0.01 * k as f64, 0.5])
            .collect();
        Trajectory::new((first..first + n as i64).collect(), names, pos)
            .with_com(com)
            .with_fps(100.0)
    }

    fn shifted(t: &Trajectory, d: [f64; 3]) -> Trajectory {
        let mut e = t.clone();
        e.positions
            .iter_mut()
            .flatten()
            .for_each(|p| (0..3).for_each(|a| p[a] += d[a]));
        e
    }

    fn close(a: Option<f64>, b: f64, tol: f64) {
        let a = a.expect("metric computed");
        assert!((a - b).abs() <= tol, "{a} vs {b}");
    }

    #[test]
    fn identical_trajectories_have_zero_error() {
        let r = synthetic(30, 53);
        let m = metrics(&r, &r).unwrap();
        for v in [m.mpe_mm, m.mpjpe_mm, m.cve_mps, m.smoothness_mm] {
            close(v, 0.0, 1e-12);
        }
        close(m.pck50, 1.0, 0.0);
        assert_eq!(
            (m.n_frames, m.first_frame, m.last_frame, m.n_markers),
            (30, 53, 82, 4)
        );
        assert!(m.unavailable.is_empty() && m.notes.is_empty());
    }

    #[test]
    fn constant_offset_gives_mpe_offset_and_zero_mpjpe() {
        let r = synthetic(40, 0);
        let e = shifted(&r, [0.03, -0.04, 0.12]); // |d| = 0.13 m
        let m = metrics(&r, &e).unwrap();
        close(m.mpe_mm, 130.0, 1e-9);
        close(m.mpjpe_mm, 0.0, 1e-9);
        close(m.smoothness_mm, 0.0, 1e-9);
        close(m.pck50, 0.0, 0.0);
        for pm in &m.per_marker {
            close(pm.mpe_mm, 130.0, 1e-9);
            assert_eq!(pm.frames, 40);
        }
    }

    #[test]
    fn offset_on_one_marker_is_averaged_over_markers() {
        let r = synthetic(10, 0);
        let mut e = r.clone();
        e.positions.iter_mut().for_each(|row| row[2][0] += 0.04);
        let m = metrics(&r, &e).unwrap();
        close(m.mpe_mm, 10.0, 1e-9); // 40 mm on 1 of 4 markers
                                     // Centroid moves by 10 mm in x: marker c is 30 mm off, the others 10 mm → (30 + 3·10)/4 = 15 mm.
        close(m.mpjpe_mm, 15.0, 1e-9);
        close(m.pck50, 1.0, 0.0);
    }

    #[test]
    fn constant_com_velocity_error_is_the_cve() {
        let r = synthetic(25, 7);
        let mut e = r.clone();
        let dv = [0.3, -0.4, 1.2]; // m/s; RMSE over components = sqrt((0.09 + 0.16 + 1.44) / 3)
        let fps = r.fps.unwrap();
        for (k, c) in e.com.as_mut().unwrap().iter_mut().enumerate() {
            (0..3).for_each(|a| c[a] += dv[a] * k as f64 / fps);
        }
        let m = metrics(&r, &e).unwrap();
        close(m.cve_mps, (1.69f64 / 3.0).sqrt(), 1e-9);
        close(m.mpe_mm, 0.0, 0.0);
    }

    #[test]
    fn smoothness_measures_jitter_not_offset() {
        // A standing reference and an estimate jittering ±5 mm in z: every step is 10 mm too long.
        let mut r = synthetic(20, 0);
        let still = r.positions[0].clone();
        r.positions.iter_mut().for_each(|row| *row = still.clone());
        let mut e = shifted(&r, [0.02, 0.0, 0.0]);
        e.positions.iter_mut().enumerate().for_each(|(k, row)| {
            row.iter_mut()
                .for_each(|p| p[2] += if k % 2 == 0 { 0.005 } else { -0.005 })
        });
        let m = metrics(&r, &e).unwrap();
        close(m.smoothness_mm, 10.0, 1e-9);
        close(m.mpe_mm, (20.0f64.powi(2) + 5.0f64.powi(2)).sqrt(), 1e-9);
        close(
            metrics(&r, &shifted(&r, [0.02, 0.0, 0.0]))
                .unwrap()
                .smoothness_mm,
            0.0,
            1e-12,
        );
    }

    #[test]
    fn frames_are_matched_by_number_and_markers_by_name() {
        // Reference: frames 100..=129; estimate: frames 110..=139 of the same motion, 20 mm higher, with the
        // markers in another order and one extra marker.
        let base = synthetic(50, 90);
        let r = Trajectory {
            frames: base.frames[10..40].to_vec(),
            positions: base.positions[10..40].to_vec(),
            com: Some(base.com.as_ref().unwrap()[10..40].to_vec()),
            ..base.clone()
        };
        let full = shifted(&base, [0.0, 0.0, 0.02]);
        let order = [3usize, 1, 0, 2];
        let mut e = Trajectory::new(
            full.frames[20..50].to_vec(),
            order
                .iter()
                .map(|&i| full.marker_names[i].clone())
                .chain(["lure".to_string()])
                .collect(),
            full.positions[20..50]
                .iter()
                .map(|row| order.iter().map(|&i| row[i]).chain([[9.0; 3]]).collect())
                .collect(),
        )
        .with_fps(100.0);
        e.com = Some(full.com.as_ref().unwrap()[20..50].to_vec());
        let m = metrics(&r, &e).unwrap();
        assert_eq!((m.n_frames, m.first_frame, m.last_frame), (20, 110, 129));
        close(m.mpe_mm, 20.0, 1e-9);
        close(m.mpjpe_mm, 0.0, 1e-9);
        assert_eq!(
            m.per_marker
                .iter()
                .map(|p| p.name.as_str())
                .collect::<Vec<_>>(),
            ["a", "b", "c", "d"]
        );
        assert!(m.notes.iter().any(|n| n.contains("lure")), "{:?}", m.notes);
        assert!(
            m.notes.iter().any(|n| n.contains("10 reference frame(s)")),
            "{:?}",
            m.notes
        );
    }

    #[test]
    fn missing_values_are_skipped_consistently() {
        let r = synthetic(12, 0);
        let mut e = shifted(&r, [0.0, 0.01, 0.0]);
        e.positions[3][1] = [f64::NAN; 3];
        e.positions[4] = vec![[f64::NAN, 0.0, 0.0]; 4];
        e.com.as_mut().unwrap()[5] = [f64::INFINITY, 0.0, 0.0];
        let m = metrics(&r, &e).unwrap();
        close(m.mpe_mm, 10.0, 1e-9);
        close(m.mpjpe_mm, 0.0, 1e-9);
        close(m.cve_mps, 0.0, 1e-12);
        assert_eq!(m.per_marker[1].frames, 10);
        assert_eq!(m.per_marker[0].frames, 11);
        assert!(
            m.notes.iter().any(|n| n.starts_with("5 (frame, marker)")),
            "{:?}",
            m.notes
        );
        // All missing → n/a with reasons, never NaN.
        let mut e = r.clone();
        e.positions
            .iter_mut()
            .flatten()
            .for_each(|p| p[0] = f64::NAN);
        e.com = None;
        e.com_note = "states.csv not found".into();
        let m = metrics(&r, &e).unwrap();
        assert_eq!(
            (m.mpe_mm, m.mpjpe_mm, m.cve_mps, m.smoothness_mm, m.pck50),
            (None, None, None, None, None)
        );
        assert!(
            m.unavailable["cve_mps"].contains("states.csv not found"),
            "{:?}",
            m.unavailable
        );
        assert!(m.unavailable["mpe_mm"].contains("no (frame, marker)"));
        let json = serde_json::to_string(&m).unwrap();
        assert!(
            json.contains("\"mpe_mm\":null") && !json.contains("NaN"),
            "{json}"
        );
    }

    #[test]
    fn uneven_missing_data_gives_the_mean_of_per_marker_means() {
        // Markers a, b, c, d are 10, 20, 30, 60 mm off in y; marker a is missing in 8 of 10 frames, so a
        // flat mean over (frame, marker) pairs weights it less than the others and differs from the mean of
        // per-marker means (MPE 35 mm against 30 mm, MPJPE 15.42 mm against 16.33 mm).
        let r = synthetic(10, 0);
        let off = [0.010, 0.020, 0.030, 0.060];
        let mut e = r.clone();
        for (k, row) in e.positions.iter_mut().enumerate() {
            for (l, p) in row.iter_mut().enumerate() {
                p[1] += off[l];
                if l == 0 && k >= 2 {
                    *p = [f64::NAN; 3];
                }
            }
        }
        let m = metrics(&r, &e).unwrap();
        close(m.mpe_mm, (10.0 + 20.0 + 30.0 + 60.0) / 4.0, 1e-9);
        // MPJPE: with all four markers present (2 frames) the centroid is 30 mm off, so the root-relative
        // errors are 20, 10, 0, 30 mm; with a missing (8 frames) it is 110/3 mm off: 50/3, 20/3, 70/3 mm.
        let (all, three) = (
            [20.0, 10.0, 0.0, 30.0],
            [50.0 / 3.0, 20.0 / 3.0, 70.0 / 3.0],
        );
        let per = [
            all[0],
            (2.0 * all[1] + 8.0 * three[0]) / 10.0,
            (2.0 * all[2] + 8.0 * three[1]) / 10.0,
            (2.0 * all[3] + 8.0 * three[2]) / 10.0,
        ];
        close(m.mpjpe_mm, per.iter().sum::<f64>() / 4.0, 1e-9);
        for (pm, want) in m.per_marker.iter().zip(per) {
            close(pm.mpjpe_mm, want, 1e-9);
        }
        let frames: Vec<usize> = m.per_marker.iter().map(|p| p.frames).collect();
        assert_eq!(frames, [2, 10, 10, 10]);
        // PCK50 is a fraction of (frame, marker) pairs: 22 of the 32 valid pairs are within 50 mm (a
        // per-marker mean would give 3/4).
        close(m.pck50, 22.0 / 32.0, 1e-15);
    }

    #[test]
    fn cve_needs_fps_and_consecutive_frames() {
        let r = synthetic(10, 0);
        let mut e = r.clone();
        e.fps = None;
        let mut r2 = r.clone();
        r2.fps = None;
        let m = metrics(&r2, &e).unwrap();
        assert!(m.cve_mps.is_none() && m.unavailable["cve_mps"].contains("--fps"));
        // Only every other frame in the estimate: frames overlap but are never consecutive.
        let keep: Vec<usize> = (0..10).step_by(2).collect();
        let e = Trajectory {
            frames: keep.iter().map(|&k| r.frames[k]).collect(),
            positions: keep.iter().map(|&k| r.positions[k].clone()).collect(),
            com: Some(keep.iter().map(|&k| r.com.as_ref().unwrap()[k]).collect()),
            ..r.clone()
        };
        let m = metrics(&r, &e).unwrap();
        assert_eq!(m.n_frames, 5);
        close(m.mpe_mm, 0.0, 0.0);
        assert!(m.cve_mps.is_none() && m.smoothness_mm.is_none());
        assert!(m.unavailable["smoothness_mm"].contains("consecutive"));
    }

    #[test]
    fn errors_name_the_problem() {
        let r = synthetic(10, 0).with_source("ref.json");
        let e = synthetic(10, 50).with_source("est/");
        let err = metrics(&r, &e).unwrap_err().to_string();
        assert!(
            err.contains("no video frames in common")
                && err.contains("0..=9")
                && err.contains("50..=59"),
            "{err}"
        );

        let mut e = r.clone().with_source("est/");
        e.marker_names[1] = "B".into();
        let err = metrics(&r, &e).unwrap_err().to_string();
        assert!(
            err.contains("lacks 1 marker") && err.contains(": b (") && err.contains("est/"),
            "{err}"
        );

        let e = r.clone().with_fps(90.0);
        assert!(metrics(&r, &e)
            .unwrap_err()
            .to_string()
            .contains("frame rates differ"));

        let mut e = r.clone();
        e.frames.swap(2, 3);
        assert!(metrics(&r, &e)
            .unwrap_err()
            .to_string()
            .contains("strictly increasing"));
        let mut e = r.clone();
        e.positions[4].pop();
        assert!(metrics(&r, &e)
            .unwrap_err()
            .to_string()
            .contains("frame 4 has 3 positions for 4 markers"));
        let mut e = r.clone();
        e.com.as_mut().unwrap().pop();
        assert!(metrics(&r, &e)
            .unwrap_err()
            .to_string()
            .contains("centre-of-mass rows"));
        let mut e = r.clone();
        e.marker_names[3] = "a".into();
        assert!(metrics(&r, &e)
            .unwrap_err()
            .to_string()
            .contains("repeated"));
    }
}
