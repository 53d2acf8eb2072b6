//! The force-plate trials (`kinetic/` of the shared data, 200 fps, 4 cameras): `acinonyx import kinetic`
//! then multi-view `reconstruct --method physics` solved to convergence (run by `.ci/run` with
//! `-- --ignored`). Two trials by default — 2009_09_07__arabia__trial06 (whose calibration is recovered)
//! and 2009_09_11__shiraz__trial02 (cameras fitted by the converter); `ACINONYX_KINETIC_TRIALS=all` runs
//! all five (what BENCHMARKS.md's table is). Asserted:
//!
//! * the converter's camera fit: every fitted camera reprojects the published positions onto the
//!   published reprojections within 1e−3 px RMS, and on arabia_trial06 (fitted with `--refit-cameras`)
//!   agrees with calibration_recovered.json within 1e−3 px RMS;
//! * Newton's second law of the whole body in the outputs (com.csv, grf.csv; checked independently of
//!   the solver): RMS ≤ 0.15 body weights;
//! * a sane vertical force: every foot's peak Fz within 0.5–5.1 BW (measured 1.38–5.01: most feet reach the
//!   5 BW limit, which is a penalty; the publication's kinetic stage peaks at 1.2–3.0 BW).
//!
//! With `ACINONYX_KINETIC_TRIALS=all` the test fails on 2009_09_11__shiraz__trial01 (Newton RMS 0.55 BW;
//! BENCHMARKS.md), a known problem, not a regression.
//!
//! Printed per trial (BENCHMARKS.md): wall time, MPJPE against the publication's kinematic positions,
//! peak Fz and stance impulse per foot against its kinetic and GRF stages, torque correlation and scale
//! per DOF against its kinetic stage.

mod kinetics;
mod shared_data;

use kinetics::{corr_scale, newton_rms_bw, read_csv, read_json};
use shared_data::{data, run};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

const TRIALS: [&str; 5] = [
    "2009_09_07__arabia__trial06",
    "2009_09_07__shiraz__trial04",
    "2009_09_08__shiraz__trial04",
    "2009_09_11__shiraz__trial01",
    "2009_09_11__shiraz__trial02",
];

/// Fitted cameras' RMS (px) in the converter's printout: `RMS <x> px`, and `against … RMS <y> px`.
fn fit_rms(stdout: &str) -> Vec<(f64, Option<f64>)> {
    stdout
        .lines()
        .filter(|l| l.contains("fitted ("))
        .map(|l| {
            let num = |key: &str| {
                l.split(key)
                    .nth(1)
                    .and_then(|s| s.split_whitespace().next())
                    .map(|s| s.parse::<f64>().unwrap())
            };
            (
                num("pairs, RMS ").unwrap(),
                num("calibration_recovered.json RMS "),
            )
        })
        .collect()
}

/// Per foot, from grf.csv (N → body weights): (frame, Fz).
fn our_fz(out: &Path, bw: f64) -> BTreeMap<String, Vec<(i64, f64)>> {
    let (_, rows) = read_csv(&out.join("grf.csv"));
    let mut m: BTreeMap<String, Vec<(i64, f64)>> = BTreeMap::new();
    for r in rows {
        m.entry(r[1].clone())
            .or_default()
            .push((r[0].parse().unwrap(), r[4].parse::<f64>().unwrap() / bw));
    }
    m
}

fn peak(x: impl Iterator<Item = f64>) -> f64 {
    x.fold(0.0, f64::max)
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn force_plate_trials_convert_and_their_physics_obeys_newton_with_sane_forces() {
    let tmp = std::env::temp_dir().join(format!("acinonyx-real-kinetic-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let all = std::env::var("ACINONYX_KINETIC_TRIALS").is_ok_and(|v| v == "all");
    let trials: Vec<&str> = if all {
        TRIALS.to_vec()
    } else {
        vec![TRIALS[0], TRIALS[4]]
    };
    let mut failures = Vec::new();
    for name in trials {
        let src = data().join("kinetic").join(name);
        let trial = tmp.join(name);
        // The converter's own fit of arabia_trial06's cameras against its recovered calibration.
        if name == TRIALS[0] {
            let refit = run(&[
                "import",
                "kinetic",
                src.to_str().unwrap(),
                "--out",
                tmp.join("refit").to_str().unwrap(),
                "--refit-cameras",
            ]);
            eprintln!("{refit}");
            let fits = fit_rms(&refit);
            assert_eq!(fits.len(), 4, "{refit}");
            for (rms, versus) in fits {
                if !(rms <= 1e-3 && versus.is_some_and(|v| v <= 1e-3)) {
                    failures.push(format!(
                        "{name}: refit RMS {rms} px, against recovered {versus:?}"
                    ));
                }
            }
        }
        let conv = run(&[
            "import",
            "kinetic",
            src.to_str().unwrap(),
            "--out",
            trial.to_str().unwrap(),
        ]);
        eprint!("{conv}");
        for (rms, _) in fit_rms(&conv) {
            if rms.is_nan() || rms > 1e-3 {
                failures.push(format!("{name}: a fitted camera's RMS {rms} px > 1e-3"));
            }
        }
        let out = tmp.join(format!("{name}-out"));
        let t0 = Instant::now();
        // Solved to convergence: at the default budget (500) the solve stops early on these 200 fps
        // trials (BENCHMARKS.md).
        run(&[
            "reconstruct",
            trial.to_str().unwrap(),
            "--method",
            "physics",
            "--physics-iterations",
            "3000",
            "--out",
            out.to_str().unwrap(),
            "--no-plots",
        ]);
        let wall = t0.elapsed().as_secs_f64();
        let s = read_json(&out.join("summary.json"));
        let (mass, fps) = (
            s["total_mass_kg"].as_f64().unwrap(),
            s["fps"].as_f64().unwrap(),
        );
        let bw = mass * 9.81;
        let newton = newton_rms_bw(&out, mass, fps);
        let animal = s["animal"].as_str().unwrap();
        let m = read_json_str(&run(&[
            "evaluate",
            "--reference",
            src.join("kinematic_multiview.json").to_str().unwrap(),
            "--estimate",
            out.to_str().unwrap(),
            "--animal",
            animal,
            "--json",
        ]));
        eprintln!(
            "{name}: wall {wall:.1} s, physics iterations {} ({}), Newton RMS {newton:.4} BW, EOM RMS {:.4} BW, MPJPE {:.1} mm, MPE {:.1} mm vs the kinematic stage",
            s["physics"]["iterations"],
            s["physics"]["stop_reason"],
            s["eom_residual_rms_bw"].as_f64().unwrap(),
            m["mpjpe_mm"].as_f64().unwrap(),
            m["mpe_mm"].as_f64().unwrap()
        );
        if newton.is_nan() || newton > 0.15 {
            failures.push(format!("{name}: Newton RMS {newton} BW > 0.15"));
        }
        // Vertical forces: peaks and stance impulses against the kinetic and GRF stages.
        let ours = our_fz(&out, bw);
        let kinetic = read_json(&src.join("kinetic_multiview.json"));
        let grf = read_json(&src.join("grf_multiview.json"));
        let start = kinetic["start_frame"].as_i64().unwrap();
        let paper_fz = |j: &serde_json::Value, foot: &str| -> Vec<f64> {
            j["feet_body_weight_units"][foot]["GRFz"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_f64().unwrap())
                .collect()
        };
        let mut line = Vec::new();
        for (foot, series) in &ours {
            let (k, g) = (paper_fz(&kinetic, foot), paper_fz(&grf, foot));
            let p = peak(series.iter().map(|x| x.1));
            let imp = series.iter().map(|x| x.1).sum::<f64>() / fps;
            line.push(format!(
                "{foot}: peak {p:.2} / {:.2} / {:.2} BW, impulse {imp:.3} / {:.3} / {:.3} BW·s",
                peak(k.iter().copied()),
                peak(g.iter().copied()),
                k.iter().sum::<f64>() / fps,
                g.iter().sum::<f64>() / fps
            ));
            // Measured on the five trials: 1.38–5.01 BW (the limit is 5 BW, a penalty).
            if !(0.5..=5.1).contains(&p) {
                failures.push(format!("{name}: {foot} peak Fz {p} BW outside 0.5–5.1"));
            }
        }
        eprintln!(
            "{name} Fz (ours / kinetic / GRF stage): {}",
            line.join("; ")
        );
        // Torques against the kinetic stage, per DOF.
        let (h, rows) = read_csv(&out.join("torques.csv"));
        let idx: Vec<usize> = rows
            .iter()
            .map(|r| (r[0].parse::<i64>().unwrap() - start) as usize)
            .collect();
        let taus = kinetic["tau_body_weight_units"].as_object().unwrap();
        let mut line = Vec::new();
        let mut rs = Vec::new();
        for (c, col) in h.iter().enumerate().skip(1) {
            let (motor, axis) = col.rsplit_once('_').unwrap();
            let Some(t) = taus.get(motor) else { continue };
            let axes = match t[0].as_array().map_or(1, Vec::len) {
                3 => "xyz",
                2 => "yz",
                _ => "y",
            };
            let a = axes.find(axis).unwrap();
            let p: Vec<f64> = idx
                .iter()
                .map(|&i| {
                    let v = &t[i];
                    v.as_array()
                        .map_or_else(|| v.as_f64(), |x| x[a].as_f64())
                        .unwrap()
                })
                .collect();
            let o: Vec<f64> = rows
                .iter()
                .map(|r| r[c].parse::<f64>().unwrap() / bw)
                .collect();
            let (r, sc) = corr_scale(&o, &p);
            rs.push((r, sc));
            line.push(format!("{col}: r {r:.2} scale {sc:.2}"));
        }
        let mut r: Vec<f64> = rs.iter().map(|x| x.0).collect();
        let mut sc: Vec<f64> = rs.iter().map(|x| x.1).collect();
        r.sort_by(f64::total_cmp);
        sc.sort_by(f64::total_cmp);
        eprintln!(
            "{name} torques vs kinetic stage ({} DOF): median r {:.2}, median scale {:.2}; {}",
            r.len(),
            r[r.len() / 2],
            sc[sc.len() / 2],
            line.join("; ")
        );
    }
    std::fs::remove_dir_all(&tmp).ok();
    assert!(failures.is_empty(), "{failures:#?}");
}

fn read_json_str(s: &str) -> serde_json::Value {
    serde_json::from_str(s).unwrap()
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn a_broken_kinetic_trial_is_an_error_naming_file_and_line_and_writes_nothing() {
    let tmp =
        std::env::temp_dir().join(format!("acinonyx-real-kinetic-bad-{}", std::process::id()));
    let src = data().join("kinetic").join(TRIALS[4]);
    let bad = tmp.join("src");
    std::fs::create_dir_all(&bad).unwrap();
    for f in ["meta.json", "kinematic_multiview.json"] {
        std::fs::copy(src.join(f), bad.join(f)).unwrap();
    }
    let csv = std::fs::read_to_string(src.join("meas2d_recovered.csv")).unwrap();
    // Line 3's video frame one off: a wrong sync offset.
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut f: Vec<String> = lines[2].split(',').map(String::from).collect();
    f[2] = (f[2].parse::<i64>().unwrap() + 1).to_string();
    lines[2] = f.join(",");
    std::fs::write(bad.join("meas2d_recovered.csv"), lines.join("\n")).unwrap();
    let out = tmp.join("out");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_acinonyx"))
        .args([
            "import",
            "kinetic",
            bad.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{e}");
    assert!(
        e.contains("meas2d_recovered.csv: line 3") && e.contains("sync offset"),
        "{e}"
    );
    assert!(!out.exists(), "output written on bad input");
    std::fs::remove_dir_all(&tmp).ok();
}
