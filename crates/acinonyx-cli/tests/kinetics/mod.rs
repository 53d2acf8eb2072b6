//! Shared by the physics real-data tests: reading output files, Newton's law checked on the outputs,
//! correlation and scale of two series.

use std::collections::BTreeMap;
use std::path::Path;

/// A JSON file.
pub fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// Rows of a CSV file with a header: (header, rows of fields).
pub fn read_csv(p: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(p).unwrap();
    let mut lines = text.lines();
    let header = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// RMS over the frames of grf.csv of ‖m·a_COM − ΣF − m·g‖ / (m g), a_COM by central differences of com.csv.
pub fn newton_rms_bw(out: &Path, mass: f64, fps: f64) -> f64 {
    let g = 9.81;
    let (h, com) = read_csv(&out.join("com.csv"));
    assert_eq!(h, ["frame", "x", "y", "z", "vx", "vy", "vz"]);
    let pos: BTreeMap<i64, [f64; 3]> = com
        .iter()
        .map(|r| {
            (
                r[0].parse().unwrap(),
                [1, 2, 3].map(|i| r[i].parse::<f64>().unwrap()),
            )
        })
        .collect();
    let (h, grf) = read_csv(&out.join("grf.csv"));
    assert_eq!(h, ["frame", "foot", "fx", "fy", "fz", "in_contact"]);
    let mut sum: BTreeMap<i64, [f64; 3]> = BTreeMap::new();
    for r in &grf {
        let f: i64 = r[0].parse().unwrap();
        let e = sum.entry(f).or_insert([0.0; 3]);
        for c in 0..3 {
            e[c] += r[2 + c].parse::<f64>().unwrap();
        }
        if r[5] == "0" {
            assert!(
                (2..5).all(|c| r[c].parse::<f64>().unwrap() == 0.0),
                "a force in flight: {r:?}"
            );
        }
    }
    let mut ss = 0.0;
    for (f, fs) in &sum {
        let (a, b, c) = (pos[&(f - 1)], pos[f], pos[&(f + 1)]);
        let mut n2 = 0.0;
        for k in 0..3 {
            let acc = (a[k] - 2.0 * b[k] + c[k]) * fps * fps;
            let gk = if k == 2 { -g } else { 0.0 };
            n2 += (mass * acc - fs[k] - mass * gk).powi(2);
        }
        ss += n2 / (mass * g).powi(2);
    }
    (ss / sum.len() as f64).sqrt()
}

/// Pearson correlation and least-squares scale (ours ≈ scale·paper) of two series.
pub fn corr_scale(ours: &[f64], paper: &[f64]) -> (f64, f64) {
    let n = ours.len() as f64;
    let (ma, mb) = (ours.iter().sum::<f64>() / n, paper.iter().sum::<f64>() / n);
    let (mut sab, mut saa, mut sbb, mut pb) = (0.0, 0.0, 0.0, 0.0);
    for (a, b) in ours.iter().zip(paper) {
        sab += (a - ma) * (b - mb);
        saa += (a - ma).powi(2);
        sbb += (b - mb).powi(2);
        pb += b * b;
    }
    let scale = ours.iter().zip(paper).map(|(a, b)| a * b).sum::<f64>() / pb.max(1e-300);
    (sab / (saa * sbb).sqrt().max(1e-300), scale)
}
