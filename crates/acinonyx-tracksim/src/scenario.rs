//! Subject scenarios: planar paths around the rig.
//!
//! Geometry: the rig is at the origin; its home direction (θ = 0) is +y; +x is image right, so the
//! azimuth of a subject at (x, y) is φ = atan2(x, y) (positive to the right, the tracker's sign
//! convention). Straight passes run in +x along the line y = d. Every scenario starts and ends outside
//! the static camera's field of view (checked by a test), so the rotating/static ratio compares whole passes.

use serde::Serialize;

/// One phase of the subject's motion: from the end of the previous phase until `until` (s).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Phase {
    /// End time of the phase (s since the scenario start).
    pub until: f64,
    /// Longitudinal acceleration (m/s²); speed is kept within [`Phase::v_min`, `Phase::v_max`].
    pub accel: f64,
    /// Heading rate (rad/s); positive turns from +x towards +y (away from the rig).
    pub yaw_rate: f64,
    /// Lower speed bound (m/s).
    pub v_min: f64,
    /// Upper speed bound (m/s).
    pub v_max: f64,
}

/// A named scenario.
#[derive(Clone, Debug, Serialize)]
pub struct Scenario {
    /// Name used on the command line.
    pub name: String,
    /// One-line description of geometry and kinematics.
    pub description: String,
    /// Start position (m).
    pub start: (f64, f64),
    /// Initial heading (rad, 0 = +x).
    pub heading: f64,
    /// Initial speed (m/s).
    pub speed: f64,
    /// Motion phases; after the last one the subject keeps its speed and heading.
    pub phases: Vec<Phase>,
    /// Scenario duration (s).
    pub duration: f64,
}

/// Names of the built-in scenarios.
pub const SCENARIOS: [&str; 5] = [
    "cheetah-25ms-8m",
    "cheetah-25ms-10m",
    "cheetah-25ms-12m",
    "human-5ms-6m",
    "cheetah-curve-decel",
];

fn straight(name: &str, v: f64, d: f64, half_len: f64) -> Scenario {
    Scenario {
        name: name.into(),
        description: format!(
            "straight pass at {v} m/s along y = {d} m from x = -{half_len} m to x = +{half_len} m"
        ),
        start: (-half_len, d),
        heading: 0.0,
        speed: v,
        phases: vec![],
        duration: 2.0 * half_len / v,
    }
}

impl Scenario {
    /// Built-in scenario by name.
    pub fn by_name(name: &str) -> anyhow::Result<Self> {
        Ok(match name {
            "cheetah-25ms-8m" => straight(name, 25.0, 8.0, 30.0),
            "cheetah-25ms-10m" => straight(name, 25.0, 10.0, 30.0),
            "cheetah-25ms-12m" => Scenario {
                name: name.into(),
                description: "pass along y = 12 m from x = -30 m to +30 m: starts at 5 m/s, accelerates at \
                              8 m/s² to 25 m/s (reached after 2.5 s at x = +7.5 m), then 25 m/s"
                    .into(),
                start: (-30.0, 12.0),
                heading: 0.0,
                speed: 5.0,
                phases: vec![Phase {
                    until: f64::INFINITY,
                    accel: 8.0,
                    yaw_rate: 0.0,
                    v_min: 0.0,
                    v_max: 25.0,
                }],
                duration: 3.4,
            },
            "human-5ms-6m" => straight(name, 5.0, 6.0, 15.0),
            "cheetah-curve-decel" => Scenario {
                name: name.into(),
                description: "25 m/s along y = 10 m from x = -30 m; from t = 1.2 s (x = 0) decelerates at \
                              6 m/s² (to >= 8 m/s) while curving away from the rig at 0.5 rad/s; 4.0 s"
                    .into(),
                start: (-30.0, 10.0),
                heading: 0.0,
                speed: 25.0,
                phases: vec![
                    Phase {
                        until: 1.2,
                        accel: 0.0,
                        yaw_rate: 0.0,
                        v_min: 0.0,
                        v_max: 25.0,
                    },
                    Phase {
                        until: f64::INFINITY,
                        accel: -6.0,
                        yaw_rate: 0.5,
                        v_min: 8.0,
                        v_max: 25.0,
                    },
                ],
                duration: 4.0,
            },
            other => anyhow::bail!(
                "unknown scenario {other:?}; expected one of {}",
                SCENARIOS.join(", ")
            ),
        })
    }
}

/// Subject state integrated along a scenario.
#[derive(Clone, Copy, Debug)]
pub struct Subject {
    /// Time (s).
    pub t: f64,
    /// Position x (m).
    pub x: f64,
    /// Position y (m).
    pub y: f64,
    /// Heading (rad).
    pub heading: f64,
    /// Speed (m/s).
    pub v: f64,
}

impl Subject {
    /// Subject at the scenario start.
    pub fn start(s: &Scenario) -> Self {
        Self {
            t: 0.0,
            x: s.start.0,
            y: s.start.1,
            heading: s.heading,
            v: s.speed,
        }
    }

    /// Azimuth φ = atan2(x, y) (rad).
    pub fn azimuth(&self) -> f64 {
        self.x.atan2(self.y)
    }

    /// Advance by `dt` (midpoint rule for heading and speed).
    pub fn advance(&mut self, s: &Scenario, dt: f64) {
        let phase = s.phases.iter().find(|p| self.t < p.until);
        let (a, w, lo, hi) = phase.map_or((0.0, 0.0, 0.0, f64::INFINITY), |p| {
            (p.accel, p.yaw_rate, p.v_min, p.v_max)
        });
        let v1 = (self.v + a * dt).clamp(lo, hi);
        let h1 = self.heading + w * dt;
        let vm = 0.5 * (self.v + v1);
        let hm = 0.5 * (self.heading + h1);
        self.x += vm * hm.cos() * dt;
        self.y += vm * hm.sin() * dt;
        self.v = v1;
        self.heading = h1;
        self.t += dt;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_start_and_end_outside_static_view() {
        let half_fov = (640.0f64 / acinonyx_track::F_WEBCAM_PX).atan();
        for name in SCENARIOS {
            let s = Scenario::by_name(name).unwrap();
            let mut sub = Subject::start(&s);
            assert!(sub.azimuth().abs() > half_fov, "{name} starts in view");
            let dt = 1e-3;
            let mut seen = false;
            while sub.t < s.duration {
                sub.advance(&s, dt);
                seen |= sub.azimuth().abs() < half_fov;
            }
            assert!(seen, "{name} never crosses the static view");
            assert!(
                sub.azimuth().abs() > half_fov,
                "{name} ends in view: φ = {}",
                sub.azimuth()
            );
        }
    }

    #[test]
    fn straight_pass_matches_closed_form() {
        let s = Scenario::by_name("cheetah-25ms-10m").unwrap();
        let mut sub = Subject::start(&s);
        while sub.t < 1.2 - 1e-9 {
            sub.advance(&s, 1e-3);
        }
        assert!(sub.x.abs() < 1e-6 && (sub.y - 10.0).abs() < 1e-9);
        assert!(Scenario::by_name("nope").is_err());
    }

    #[test]
    fn acceleration_phase_reaches_top_speed() {
        let s = Scenario::by_name("cheetah-25ms-12m").unwrap();
        let mut sub = Subject::start(&s);
        while sub.t < s.duration - 1e-9 {
            sub.advance(&s, 1e-3);
        }
        assert!((sub.v - 25.0).abs() < 1e-9);
        assert!((sub.x - 30.0).abs() < 0.1, "x = {}", sub.x);
    }
}
