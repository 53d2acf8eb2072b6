//! OpenSim's TRC marker file.
//!
//! Tab-separated; header lines 1–3 (`PathFileType 4 (X/Y/Z)`, the rate/count/unit line and its values),
//! line 4 the marker names (each followed by three tabs: one column each for X, Y, Z), line 5
//! `X1 Y1 Z1 X2 …`, line 6 empty, then one row per frame: `Frame#` (1, 2, …), `Time` (s from the first
//! frame), X, Y, Z per marker, empty where a marker has no estimate (OpenSim reads NaN).
//!
//! Axes: OpenSim's ground frame is Y up, acinonyx's world is z up, so TRC's (X, Y, Z) = (x, z, −y)
//! (a rotation of −90° about x: heights become Y, the figure stands upright in OpenSim).

use crate::Units;
use acinonyx_report::Results;
use anyhow::{bail, Result};
use std::fmt::Write as _;

/// acinonyx's world (z up) → OpenSim's (Y up): (x, y, z) ↦ (x, z, −y).
pub fn to_y_up(p: [f64; 3]) -> [f64; 3] {
    [p[0], p[2], -p[1]]
}

/// The TRC text of `r`.
pub fn trc(r: &Results, units: Units) -> Result<String> {
    let Some(fps) = r.fps.filter(|f| f.is_finite() && *f > 0.0) else {
        bail!(
            "{}: summary.json has no frame rate (`fps`); TRC needs one",
            r.name
        );
    };
    for m in &r.markers {
        if m.contains(['\t', '\n', '\r']) || m.is_empty() {
            bail!(
                "marker `{}`: a TRC marker name cannot be empty or hold a tab or line break",
                m.escape_debug()
            );
        }
    }
    let (nf, nm) = (r.frames.len(), r.markers.len());
    let s = units.scale();
    let mut t = String::new();
    writeln!(
        t,
        "PathFileType\t4\t(X/Y/Z)\t{}.trc",
        r.name.replace(['\t', '\n', '\r'], " ")
    )
    .unwrap();
    writeln!(t, "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames").unwrap();
    writeln!(
        t,
        "{fps}\t{fps}\t{nf}\t{nm}\t{}\t{fps}\t{}\t{nf}",
        units.symbol(),
        r.frames[0]
    )
    .unwrap();
    t.push_str("Frame#\tTime");
    for m in &r.markers {
        write!(t, "\t{m}\t\t").unwrap();
    }
    t.push_str("\n\t");
    for i in 1..=nm {
        write!(t, "\tX{i}\tY{i}\tZ{i}").unwrap();
    }
    t.push_str("\n\n");
    for (i, (f, row)) in r.frames.iter().zip(&r.positions).enumerate() {
        write!(t, "{}\t{}", i + 1, (f - r.frames[0]) as f64 / fps).unwrap();
        for p in row {
            match p {
                Some(p) => {
                    let q = to_y_up(*p);
                    write!(t, "\t{}\t{}\t{}", q[0] * s, q[1] * s, q[2] * s).unwrap()
                }
                None => t.push_str("\t\t\t"),
            }
        }
        t.push('\n');
    }
    Ok(t)
}
