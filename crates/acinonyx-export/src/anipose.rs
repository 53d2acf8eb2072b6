//! Anipose's pose-3d CSV, as `anipose triangulate` writes it: per marker `<marker>_x, _y, _z, _error,
//! _ncams, _score`, then the alignment matrix `M_00 … M_22` (identity: the coordinates are already in
//! the world frame), `center_0 … center_2` (zero) and `fnum` (the video frame).
//!
//! `_error` is the mean reprojection error (px) over the cameras whose observation the reconstruction
//! used, `_ncams` their number, `_score` the mean of their likelihoods (empty where the input had none).
//! A missing value is an empty field, as pandas writes NaN. Without reprojection.csv in the folder,
//! error and score are empty and ncams is 0.

use crate::Units;
use acinonyx_report::Results;
use std::fmt::Write as _;

/// The pose-3d CSV text of `r`.
pub fn pose3d_csv(r: &Results, units: Units) -> String {
    let (nf, nm) = (r.frames.len(), r.markers.len());
    // Per frame and marker: Σ error, count, Σ likelihood, count with likelihood.
    let mut acc = vec![(0.0, 0usize, 0.0, 0usize); nf * nm];
    for o in r.observations.iter().flatten() {
        if let Ok(fi) = r.frames.binary_search(&o.frame) {
            let a = &mut acc[fi * nm + o.marker];
            a.0 += o.error_px;
            a.1 += 1;
            if let Some(l) = o.likelihood {
                a.2 += l;
                a.3 += 1;
            }
        }
    }
    let csv_name = |m: &str| {
        if m.contains([',', '"', '\n', '\r']) {
            format!("\"{}\"", m.replace('"', "\"\""))
        } else {
            m.to_string()
        }
    };
    let mut cols: Vec<String> = vec![];
    for m in &r.markers {
        for s in ["x", "y", "z", "error", "ncams", "score"] {
            cols.push(csv_name(&format!("{m}_{s}")));
        }
    }
    for i in 0..3 {
        for j in 0..3 {
            cols.push(format!("M_{i}{j}"));
        }
    }
    cols.extend(["center_0", "center_1", "center_2", "fnum"].map(String::from));
    let mut t = cols.join(",");
    t.push('\n');
    let s = units.scale();
    for (fi, (f, row)) in r.frames.iter().zip(&r.positions).enumerate() {
        for (m, p) in row.iter().enumerate() {
            let a = acc[fi * nm + m];
            match p {
                Some(p) => write!(t, "{},{},{},", p[0] * s, p[1] * s, p[2] * s).unwrap(),
                None => t.push_str(",,,"),
            }
            if a.1 > 0 {
                write!(t, "{},", a.0 / a.1 as f64).unwrap();
            } else {
                t.push(',');
            }
            write!(t, "{},", a.1).unwrap();
            if a.3 > 0 {
                write!(t, "{},", a.2 / a.3 as f64).unwrap();
            } else {
                t.push(',');
            }
        }
        writeln!(t, "1,0,0,0,1,0,0,0,1,0,0,0,{f}").unwrap();
    }
    t
}
