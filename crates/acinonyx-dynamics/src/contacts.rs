//! Contact detection of the monocular paper (`acinoset_misc.contact_detection`, monocular-reference.md §9):
//! from a trajectory's foot heights, foot vertical velocities and mean COM speed, one stance window per
//! foot-strike.
//!
//! 1. Stance duration T = 0.144 − 0.006·v̄ s (the line through (9 m/s, 0.09 s) and (14 m/s, 0.06 s));
//!    n = round(T·fps) (Python's round: ties to even), half = ⌊n/2⌋.
//! 2. Per foot: frames whose height above the ground is below the threshold (0.05 m), grouped into runs
//!    of consecutive frames.
//! 3. Positive zero crossings (− → +) of the foot's vertical velocity, ±2 frames around each.
//! 4. Per run: the argmin of the height from just after the previous run up to the next run; the run is a
//!    contact if one of argmin−2..argmin+2 is in (run ∩ crossings); the stance window is
//!    [argmin − half, argmin + half] (start + 1 if n is even), shifted inside the trial.
//! 5. Within the fore pair (feet 0, 1) and the hind pair (feet 2, 3) the foot whose first contact starts
//!    later is "leading", the other "trailing" (only with four feet; other contacts stay "TBD").
//!
//! With [`ContactOptions::paper_quirks`] the code's quirks are reproduced, so that the paper's schedules
//! come out exactly: the crossing positions index the velocity series *after* its exact zeros were
//! removed; the last run's argmin search stops one frame before the end; a window past the last frame is
//! moved by (end − N − 1) instead of (end − N + 1), which shortens it by two frames. Without them each of
//! these is done as intended.
//!
//! The ground plane height counts once (height − ground < 0.05 m). With the ground heights the paper's
//! physics results imply for the four development trials (0.10, 0.08, −0.05, −0.08 m: stored foot height =
//! foot z − ground), this reproduces all four published schedules exactly; counting the ground twice
//! (height − ground < ground + 0.05 m) adds contacts the paper does not have.

use std::fmt::Write as _;

/// Options of [`detect_contacts`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactOptions {
    /// Reproduce the paper's code exactly, quirks included (see the module documentation).
    pub paper_quirks: bool,
    /// Height threshold above the ground (m); the paper's 0.05.
    pub height_threshold: f64,
    /// Ground plane height (m, world z).
    pub ground_height: f64,
}

impl Default for ContactOptions {
    fn default() -> Self {
        ContactOptions {
            paper_quirks: true,
            height_threshold: 0.05,
            ground_height: 0.0,
        }
    }
}

/// Foot heights and vertical velocities over a trajectory.
#[derive(Clone, Debug, PartialEq)]
pub struct FootTracks {
    /// Foot names, in output order.
    pub names: Vec<String>,
    /// World z of each foot per frame (m): `height[foot][frame]`.
    pub height: Vec<Vec<f64>>,
    /// Vertical velocity (J_foot q̇)_z per frame (m/s): `vz[foot][frame]`.
    pub vz: Vec<Vec<f64>>,
}

/// A foot's role in its pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// Its first contact starts later than its partner's.
    Leading,
    /// Its first contact starts first (or at the same frame).
    Trailing,
    /// Not labelled (not a first contact, or the partner has none).
    Tbd,
}

impl Role {
    fn as_str(self) -> &'static str {
        match self {
            Role::Leading => "leading",
            Role::Trailing => "trailing",
            Role::Tbd => "TBD",
        }
    }
}

/// One stance: video frames `start..=end` (inclusive).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Contact {
    /// First stance frame (absolute video frame).
    pub start: i64,
    /// Last stance frame (inclusive).
    pub end: i64,
    /// Foot number (0-based, foot order).
    pub foot: usize,
    /// Leading / trailing.
    pub role: Role,
}

/// The contact schedule of a trial, in the paper's `autogen-contact.json` layout.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactSchedule {
    /// First video frame of the trajectory.
    pub start_frame: i64,
    /// One past the last video frame.
    pub end_frame: i64,
    /// Per foot (in foot order): its name and contacts (`None`: no contact found).
    pub contacts: Vec<(String, Option<Vec<Contact>>)>,
    /// Stance window length n (frames) used.
    pub stance_frames: i64,
}

impl ContactSchedule {
    /// The paper's JSON: `{"start_frame":…,"end_frame":…,"contacts":{"HFL_foot":[[start,end,foot,"leading"]],…}}`
    /// (compact, feet in foot order, `null` for a foot without contact).
    pub fn to_json(&self) -> String {
        let mut s = format!(
            "{{\"start_frame\":{},\"end_frame\":{},\"contacts\":{{",
            self.start_frame, self.end_frame
        );
        for (i, (name, c)) in self.contacts.iter().enumerate() {
            if i > 0 {
                s.push(',');
            }
            s.push_str(&serde_json::to_string(name).expect("a string serialises"));
            s.push(':');
            match c {
                None => s.push_str("null"),
                Some(list) => {
                    s.push('[');
                    for (k, c) in list.iter().enumerate() {
                        if k > 0 {
                            s.push(',');
                        }
                        write!(
                            s,
                            "[{},{},{},\"{}\"]",
                            c.start,
                            c.end,
                            c.foot,
                            c.role.as_str()
                        )
                        .expect("writing to a String");
                    }
                    s.push(']');
                }
            }
        }
        s.push_str("}}");
        s
    }
}

/// Stance window length n = round((0.144 − 0.006·v̄)·fps), Python's rounding (ties to even).
pub fn stance_frames(mean_speed: f64, fps: f64) -> i64 {
    let (x0, y0, x1, y1) = (9.0, 0.09, 14.0, 0.06);
    let m = (y1 - y0) / (x1 - x0);
    let c = y0 - m * x0;
    ((m * mean_speed + c) * fps).round_ties_even() as i64
}

/// Runs of consecutive indices.
fn runs(idx: &[usize]) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = Vec::new();
    for &i in idx {
        match out.last_mut() {
            Some(r) if *r.last().expect("non-empty") + 1 == i => r.push(i),
            _ => out.push(vec![i]),
        }
    }
    out
}

/// Frame indices within ±2 of every positive zero crossing of `v` (exact zeros dropped first). With
/// `quirk`, positions in the series without its zeros (as the paper's code), else frame indices.
fn crossings(v: &[f64], quirk: bool) -> Vec<i64> {
    let kept: Vec<usize> = (0..v.len()).filter(|&i| v[i] != 0.0).collect();
    let mut out = Vec::new();
    for i in 1..kept.len() {
        if v[kept[i - 1]] < 0.0 && v[kept[i]] > 0.0 {
            let c = if quirk { i as i64 } else { kept[i] as i64 };
            out.extend([c + 2, c + 1, c, c - 1, c - 2]);
        }
    }
    out
}

/// First index of the minimum of `x[a..b]` (numpy's argmin), as an index into `x`.
fn argmin(x: &[f64], a: usize, b: usize) -> Option<usize> {
    let mut best: Option<usize> = None;
    for i in a..b.min(x.len()) {
        if best.is_none_or(|j| x[i] < x[j]) {
            best = Some(i);
        }
    }
    best
}

/// The paper's contact detection (see the module documentation) on a trajectory of `n` frames starting at
/// video frame `start_frame`.
pub fn detect_contacts(
    tracks: &FootTracks,
    mean_speed: f64,
    fps: f64,
    start_frame: i64,
    opts: &ContactOptions,
) -> ContactSchedule {
    let n_st = stance_frames(mean_speed, fps);
    let mid = n_st.div_euclid(2);
    let even = n_st.rem_euclid(2) == 0;
    let quirk = opts.paper_quirks;
    let g = opts.ground_height;
    let limit = opts.height_threshold;
    let mut contacts: Vec<(String, Option<Vec<Contact>>)> = Vec::new();
    let mut n_frames = 0usize;
    for (foot, name) in tracks.names.iter().enumerate() {
        let h: Vec<f64> = tracks.height[foot].iter().map(|z| z - g).collect();
        let n = h.len();
        n_frames = n_frames.max(n);
        let low: Vec<usize> = (0..n).filter(|&i| h[i] < limit).collect();
        let groups = runs(&low);
        let cross = crossings(&tracks.vz[foot], quirk);
        let mut found = Vec::new();
        let mut arg_min: i64 = -1;
        for (j, run) in groups.iter().enumerate() {
            let start_search = (arg_min + 1) as usize;
            let end_search = match groups.get(j + 1) {
                Some(next) => next[0],
                None if quirk => n.saturating_sub(1),
                None => n,
            };
            let Some(am) = argmin(&h, start_search, end_search) else {
                arg_min = *run.last().expect("non-empty") as i64;
                continue;
            };
            let am = am as i64;
            let possible: Vec<i64> = run
                .iter()
                .map(|&f| f as i64)
                .filter(|f| cross.contains(f))
                .collect();
            let hit = (-2..=2).any(|k| possible.contains(&(am + k)));
            let last = *run.last().expect("non-empty") as i64;
            if !hit {
                arg_min = last;
                continue;
            }
            let (mut s, mut e) = (am - mid, am + mid);
            arg_min = last;
            if even {
                s += 1;
            }
            if s < 0 {
                e -= s;
                s = 0;
            }
            let nn = n as i64;
            if e >= nn {
                if quirk {
                    s -= e - nn - 1;
                } else {
                    s = (s - (e - (nn - 1))).max(0);
                }
                e = nn - 1;
            }
            found.push(Contact {
                start: start_frame + s,
                end: start_frame + e,
                foot,
                role: Role::Tbd,
            });
        }
        contacts.push((name.clone(), (!found.is_empty()).then_some(found)));
    }
    if contacts.len() == 4 {
        for (a, b) in [(0, 1), (2, 3)] {
            let (sa, sb) = match (&contacts[a].1, &contacts[b].1) {
                (Some(x), Some(y)) => (x[0].start, y[0].start),
                _ => continue,
            };
            let (ra, rb) = if sa > sb {
                (Role::Leading, Role::Trailing)
            } else {
                (Role::Trailing, Role::Leading)
            };
            contacts[a].1.as_mut().expect("checked")[0].role = ra;
            contacts[b].1.as_mut().expect("checked")[0].role = rb;
        }
    }
    ContactSchedule {
        start_frame,
        end_frame: start_frame + n_frames as i64,
        contacts,
        stance_frames: n_st,
    }
}

/// Backward-difference rates `(q_n − q_{n−1})·fps` (the paper's implicit-Euler convention); the first
/// frame, which has no predecessor, takes the second frame's rate. Needs at least two frames.
pub fn backward_rates(q: &[Vec<f64>], fps: f64) -> Vec<Vec<f64>> {
    let n = q.len();
    let rate = |k: usize| -> Vec<f64> {
        q[k].iter()
            .zip(&q[k - 1])
            .map(|(a, b)| (a - b) * fps)
            .collect()
    };
    (0..n).map(|k| rate(k.max(1))).collect()
}

/// Foot positions and velocities from the monocular paper's absolute coordinates (root position, then
/// (φ, θ, ψ) of every link, z-y-x) and their rates, for an `euler-difference` skeleton; `None` if the
/// vector lengths do not fit. Link angular velocities ω = e_z ψ̇ + Rz(ψ)e_y θ̇ + Rz(ψ)Ry(θ)e_x φ̇.
pub fn feet_from_absolute(
    sk: &acinonyx_model::Skeleton,
    q: &[f64],
    dq: &[f64],
) -> Option<Vec<([f64; 3], [f64; 3])>> {
    if dq.len() != q.len() {
        return None;
    }
    let f = sk.frames_from_absolute(q)?;
    let nl = sk.links.len();
    let mut w = Vec::with_capacity(nl);
    for l in 0..nl {
        let (th, ps) = (q[4 + 3 * l], q[5 + 3 * l]);
        let (dphi, dth, dps) = (dq[3 + 3 * l], dq[4 + 3 * l], dq[5 + 3 * l]);
        let (st, ct) = th.sin_cos();
        let (sp, cp) = ps.sin_cos();
        w.push([
            -sp * dth + cp * ct * dphi,
            cp * dth + sp * ct * dphi,
            dps - st * dphi,
        ]);
    }
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let add = |a: [f64; 3], b: [f64; 3]| [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
    let mut vo: Vec<[f64; 3]> = Vec::with_capacity(nl);
    for (l, link) in sk.links.iter().enumerate() {
        let v = match link.parent {
            None => add(
                [dq[0], dq[1], dq[2]],
                cross(w[l], sub(f.origin[l], [q[0], q[1], q[2]])),
            ),
            Some(p) => add(vo[p], cross(w[p], sub(f.origin[l], f.origin[p]))),
        };
        vo.push(v);
    }
    Some(
        sk.feet
            .iter()
            .map(|ft| {
                let r = &f.rotation[ft.link];
                let o = f.origin[ft.link];
                let d = [0, 1, 2].map(|k| {
                    r[k][0] * ft.offset[0] + r[k][1] * ft.offset[1] + r[k][2] * ft.offset[2]
                });
                (add(o, d), add(vo[ft.link], cross(w[ft.link], d)))
            })
            .collect(),
    )
}
