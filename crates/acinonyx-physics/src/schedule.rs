//! The contact schedule of the physics stage: which foot is in stance at which frame, from contact
//! detection or from a contact file in the paper's format; and the ground height it refers to.

use crate::{PhysicsError, Result};
use acinonyx_dynamics::contacts::{Contact, ContactSchedule, Role};
use acinonyx_dynamics::Dynamics;
use std::path::Path;

/// A contact schedule over the frames of a trial.
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// The schedule in the paper's layout (written as contacts.json).
    pub contacts: ContactSchedule,
    /// `stance[foot][frame index]`.
    pub stance: Vec<Vec<bool>>,
}

impl Schedule {
    /// The stance matrix of a contact schedule over the trial's video frames `frames` (consecutive);
    /// errors name a foot the skeleton does not have or a contact outside the frames.
    pub fn new(
        contacts: ContactSchedule,
        feet: &[String],
        frames: &[i64],
        what: &str,
    ) -> Result<Self> {
        let (first, last) = match (frames.first(), frames.last()) {
            (Some(a), Some(b)) => (*a, *b),
            _ => {
                return Err(PhysicsError::Invalid(format!(
                    "{what}: the trial has no frames"
                )))
            }
        };
        let mut stance = vec![vec![false; frames.len()]; feet.len()];
        for (name, list) in &contacts.contacts {
            let Some(f) = feet.iter().position(|n| n == name) else {
                return Err(PhysicsError::Invalid(format!(
                    "{what}: unknown foot `{name}` (the skeleton's feet: {})",
                    feet.join(", ")
                )));
            };
            for c in list.iter().flatten() {
                if c.start > c.end {
                    return Err(PhysicsError::Invalid(format!(
                        "{what}: foot `{name}`: contact [{}, {}] ends before it starts",
                        c.start, c.end
                    )));
                }
                if c.start < first || c.end > last {
                    return Err(PhysicsError::Invalid(format!(
                        "{what}: foot `{name}`: contact frames {}..={} lie outside the trial's frames {first}..={last}",
                        c.start, c.end
                    )));
                }
                for fr in c.start..=c.end {
                    stance[f][(fr - first) as usize] = true;
                }
            }
        }
        Ok(Schedule { contacts, stance })
    }

    /// Number of stance frames of every foot.
    pub fn stance_counts(&self) -> Vec<usize> {
        self.stance
            .iter()
            .map(|s| s.iter().filter(|&&b| b).count())
            .collect()
    }
}

/// Reads a contact file in the paper's format (`{"start_frame":…,"end_frame":…,"contacts":{"HFL_foot":
/// [[start, end, foot, "leading"]], …}}`, inclusive video frames; `null` for a foot without contact)
/// and checks it against the skeleton's feet and the trial's frames.
pub fn read_contacts(path: &Path, feet: &[String], frames: &[i64]) -> Result<Schedule> {
    let what = path.display().to_string();
    let text = std::fs::read_to_string(path)
        .map_err(|e| PhysicsError::Invalid(format!("{what}: cannot read: {e}")))?;
    parse_contacts(&text, feet, frames, &what)
}

/// [`read_contacts`] from text; `what` names the source in errors.
pub fn parse_contacts(text: &str, feet: &[String], frames: &[i64], what: &str) -> Result<Schedule> {
    let bad = |m: String| PhysicsError::Invalid(format!("{what}: {m}"));
    let v: serde_json::Value =
        serde_json::from_str(text).map_err(|e| bad(format!("not JSON: {e}")))?;
    let int = |key: &str| -> Result<Option<i64>> {
        match v.get(key) {
            None => Ok(None),
            Some(x) => x
                .as_i64()
                .map(Some)
                .ok_or_else(|| bad(format!("field `{key}` must be an integer frame"))),
        }
    };
    let start_frame = int("start_frame")?.unwrap_or(frames.first().copied().unwrap_or(0));
    let end_frame = int("end_frame")?.unwrap_or(frames.last().map_or(0, |f| f + 1));
    let obj = v
        .get("contacts")
        .and_then(|c| c.as_object())
        .ok_or_else(|| {
            bad("expected an object field `contacts` mapping foot names to contact lists".into())
        })?;
    let mut contacts = Vec::new();
    for (name, list) in obj {
        let foot = feet.iter().position(|n| n == name).ok_or_else(|| {
            bad(format!(
                "unknown foot `{name}` (the skeleton's feet: {})",
                feet.join(", ")
            ))
        })?;
        if list.is_null() {
            contacts.push((name.clone(), None));
            continue;
        }
        let arr = list.as_array().ok_or_else(|| {
            bad(format!(
                "foot `{name}`: expected a list of [start, end, foot, role] or null"
            ))
        })?;
        let mut out = Vec::new();
        for (i, c) in arr.iter().enumerate() {
            let e = || {
                bad(format!("foot `{name}`, contact {i}: expected [start, end, foot, \"leading\"|\"trailing\"|\"TBD\"] with integer frames"))
            };
            let a = c.as_array().ok_or_else(e)?;
            if a.len() < 2 {
                return Err(e());
            }
            let start = a[0].as_i64().ok_or_else(e)?;
            let end = a[1].as_i64().ok_or_else(e)?;
            let role = match a.get(3).and_then(|r| r.as_str()) {
                Some("leading") => Role::Leading,
                Some("trailing") => Role::Trailing,
                _ => Role::Tbd,
            };
            out.push(Contact {
                start,
                end,
                foot,
                role,
            });
        }
        contacts.push((name.clone(), (!out.is_empty()).then_some(out)));
    }
    // Feet in skeleton order; feet the file leaves out have no contact.
    let mut ordered = Vec::new();
    for n in feet {
        ordered.push(
            contacts
                .iter()
                .find(|(k, _)| k == n)
                .cloned()
                .unwrap_or((n.clone(), None)),
        );
    }
    let schedule = ContactSchedule {
        start_frame,
        end_frame,
        contacts: ordered,
        stance_frames: 0,
    };
    Schedule::new(schedule, feet, frames, what)
}

/// Ground height (world z) from a kinematic trajectory: the median over feet of each foot's lowest
/// height (a running animal's feet touch the ground at their lowest points; the median ignores a foot
/// that never comes down).
pub fn estimate_ground(dynamics: &Dynamics, q: &[Vec<f64>]) -> Result<f64> {
    dynamics.require_feet()?;
    let nf = dynamics.n_feet();
    let mut low = vec![f64::INFINITY; nf];
    let z = vec![0.0; dynamics.n_coords()];
    for qf in q {
        for (f, s) in dynamics.feet(qf, &z)?.iter().enumerate() {
            low[f] = low[f].min(s.position[2]);
        }
    }
    low.sort_by(|a, b| a.total_cmp(b));
    let m = if nf % 2 == 1 {
        low[nf / 2]
    } else {
        0.5 * (low[nf / 2 - 1] + low[nf / 2])
    };
    if !m.is_finite() {
        return Err(PhysicsError::Invalid(
            "no frames to estimate the ground from".into(),
        ));
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feet() -> Vec<String> {
        ["HFL_foot", "HFR_foot", "HBL_foot", "HBR_foot"]
            .map(String::from)
            .to_vec()
    }

    #[test]
    fn the_papers_contact_file_is_read_and_bad_ones_are_named() {
        let frames: Vec<i64> = (135..192).collect();
        let text = r#"{"start_frame":135,"end_frame":192,"contacts":{"HFL_foot":[[168,180,0,"leading"]],"HFR_foot":[[157,169,1,"trailing"]],"HBL_foot":[[155,167,2,"leading"]],"HBR_foot":[[144,156,3,"trailing"]]}}"#;
        let s = parse_contacts(text, &feet(), &frames, "c.json").unwrap();
        assert_eq!(s.stance_counts(), [13, 13, 13, 13]);
        assert!(s.stance[3][144 - 135] && !s.stance[3][143 - 135]);
        assert_eq!(s.contacts.to_json(), text);
        let e = parse_contacts(
            &text.replace("HBR_foot", "tail_foot"),
            &feet(),
            &frames,
            "c.json",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("c.json") && e.contains("unknown foot `tail_foot`"),
            "{e}"
        );
        let e = parse_contacts(&text.replace("180", "200"), &feet(), &frames, "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("outside the trial"), "{e}");
        let e = parse_contacts("{\"contacts\": 3}", &feet(), &frames, "c.json")
            .unwrap_err()
            .to_string();
        assert!(e.contains("`contacts`"), "{e}");
        assert!(parse_contacts("[", &feet(), &frames, "c.json").is_err());
    }
}
