//! Contact detection: the paper's schedules from its data-driven solutions (real data), the quirks on
//! synthetic series, and the command's errors.

use acinonyx_dynamics::contacts::{
    detect_contacts, stance_frames, ContactOptions, FootTracks, Role,
};
use acinonyx_dynamics::{run_contacts, ContactsArgs};
use std::path::{Path, PathBuf};

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

fn args(estimate: PathBuf, trial: PathBuf, out: PathBuf) -> ContactsArgs {
    ContactsArgs {
        estimate,
        trial,
        out,
        paper_quirks: false,
        no_paper_quirks: false,
        skeleton: None,
        ground_height: None,
    }
}

/// The ground plane height the paper used for a trial: its physics result stores foot heights above the
/// ground, so ground = foot z (from its q) − stored foot height.
fn paper_ground_height(trial: &Path) -> f64 {
    let j: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(trial.join("reference/paper_physics_based.json")).unwrap(),
    )
    .unwrap();
    let meta: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(trial.join("metadata.json")).unwrap())
            .unwrap();
    let sk = acinonyx_model::cheetah24(meta["animal"].as_str().unwrap());
    let q: Vec<Vec<f64>> = serde_json::from_value(j["q"].clone()).unwrap();
    let mut d = Vec::new();
    for (fi, foot) in sk.feet.iter().enumerate() {
        let h: Vec<f64> =
            serde_json::from_value(j["feet_body_weight_units"][&foot.name]["foot_height"].clone())
                .unwrap();
        for (k, qk) in q.iter().enumerate() {
            let f = sk.frames_from_absolute(qk).unwrap();
            let r = &f.rotation[foot.link];
            let z = f.origin[foot.link][2] + (0..3).map(|c| r[2][c] * foot.offset[c]).sum::<f64>();
            d.push(z - h[k]);
        }
        let _ = fi;
    }
    d.sort_by(f64::total_cmp);
    let g = d[d.len() / 2];
    assert!(
        d.iter().all(|x| (x - g).abs() < 1e-3),
        "one ground height per trial"
    );
    (g * 1000.0).round() / 1000.0
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn paper_contacts_are_reproduced_from_the_data_driven_solutions() {
    let trials = acinonyx_eval::testset_trials(&data_dir().join("testset")).unwrap();
    assert_eq!(trials.len(), 4, "the four dev trials");
    let tmp = tempfile::tempdir().unwrap();
    for t in trials {
        let out = tmp
            .path()
            .join(format!("{}.json", t.file_name().unwrap().to_string_lossy()));
        let mut a = args(
            t.join("reference/paper_data_driven.json"),
            t.clone(),
            out.clone(),
        );
        a.ground_height = Some(paper_ground_height(&t));
        run_contacts(&a).unwrap();
        let got = std::fs::read_to_string(&out).unwrap();
        let want = std::fs::read_to_string(t.join("reference/paper_contacts.json")).unwrap();
        assert_eq!(got.trim(), want.trim(), "{}", t.display());
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn an_output_folder_and_the_unquirked_detector_run_on_real_data() {
    // states.csv written from the paper's reduced coordinates: the same trajectory as a folder.
    let t = acinonyx_eval::testset_trials(&data_dir().join("testset")).unwrap()[0].clone();
    let j: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(t.join("reference/paper_data_driven.json")).unwrap(),
    )
    .unwrap();
    let sk = acinonyx_model::cheetah24("jules");
    let mut csv = format!("frame,{}\n", sk.coord_names().join(","));
    let start = j["start_frame"].as_i64().unwrap();
    for (k, row) in j["x"].as_array().unwrap().iter().enumerate() {
        let cells: Vec<String> = row
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.to_string())
            .collect();
        csv += &format!("{},{}\n", start + k as i64, cells.join(","));
    }
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("est");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(dir.join("states.csv"), csv).unwrap();
    let out = tmp.path().join("c.json");
    run_contacts(&args(dir.clone(), t.clone(), out.clone())).unwrap();
    let got: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    assert_eq!(got["start_frame"], j["start_frame"]);
    let feet = got["contacts"].as_object().unwrap();
    assert_eq!(feet.len(), 4);
    let mut a = args(dir, t, out.clone());
    a.no_paper_quirks = true;
    run_contacts(&a).unwrap();
    assert!(std::fs::read_to_string(&out)
        .unwrap()
        .starts_with("{\"start_frame\""));
}

fn tracks(height: Vec<f64>, vz: Vec<f64>) -> FootTracks {
    FootTracks {
        names: vec!["F".into()],
        height: vec![height],
        vz: vec![vz],
    }
}

#[test]
fn stance_length_follows_the_speed_line_with_pythons_rounding() {
    assert_eq!(stance_frames(9.0, 100.0), 9);
    assert_eq!(stance_frames(14.0, 100.0), 6);
    // The first dev trial: 11.61 m/s at 90 fps, 0.07434 s = 6.69 frames → 7.
    assert_eq!(stance_frames(11.61, 90.0), 7);
}

/// A foot that comes down to a minimum at frame `m` of `n` with a − → + velocity crossing there.
fn strike(n: usize, m: usize) -> (Vec<f64>, Vec<f64>) {
    let h = (0..n)
        .map(|i| 0.01 + 0.02 * (i as f64 - m as f64).abs())
        .collect();
    let v = (0..n).map(|i| if i < m { -0.5 } else { 0.5 }).collect();
    (h, v)
}

#[test]
fn a_strike_gives_one_centred_stance_window() {
    let (h, v) = strike(20, 8);
    // v̄ = 9 m/s at 100 fps: n = 9, half 4, odd: [argmin − 4, argmin + 4].
    let s = detect_contacts(
        &tracks(h.clone(), v.clone()),
        9.0,
        100.0,
        100,
        &ContactOptions::default(),
    );
    let c = s.contacts[0].1.as_ref().unwrap();
    assert_eq!((c[0].start, c[0].end, c[0].role), (104, 112, Role::Tbd));
    assert_eq!(s.end_frame, 120);
    // No crossing: no contact.
    let s = detect_contacts(
        &tracks(h, vec![-0.5; 20]),
        9.0,
        100.0,
        100,
        &ContactOptions::default(),
    );
    assert_eq!(s.contacts[0].1, None);
    assert_eq!(
        s.to_json(),
        "{\"start_frame\":100,\"end_frame\":120,\"contacts\":{\"F\":null}}"
    );
}

#[test]
fn the_quirks_differ_from_the_intended_detector_where_the_paper_says() {
    let (on, off) = (
        ContactOptions::default(),
        ContactOptions {
            paper_quirks: false,
            ..Default::default()
        },
    );
    // A window past the end: the quirk shortens it by two frames.
    let (h, v) = strike(20, 17);
    let c_on = detect_contacts(&tracks(h.clone(), v.clone()), 9.0, 100.0, 0, &on).contacts[0]
        .1
        .clone()
        .unwrap()[0];
    let c_off = detect_contacts(&tracks(h, v), 9.0, 100.0, 0, &off).contacts[0]
        .1
        .clone()
        .unwrap()[0];
    assert_eq!(
        (c_off.start, c_off.end),
        (11, 19),
        "a 9-frame window ending at the last frame"
    );
    assert_eq!(
        (c_on.start, c_on.end),
        (13, 19),
        "the paper's code moves the start by (end − N − 1)"
    );
    // Exact zeros in the velocity shift the quirky crossing positions: five zeros before the strike move
    // the crossing (frame 10) to position 5, so its ±2 frames miss the low run 9..=11.
    let (h, mut v) = strike(20, 10);
    for z in &mut v[1..=5] {
        *z = 0.0;
    }
    assert!(
        detect_contacts(&tracks(h.clone(), v.clone()), 9.0, 100.0, 0, &off).contacts[0]
            .1
            .is_some()
    );
    assert!(
        detect_contacts(&tracks(h, v), 9.0, 100.0, 0, &on).contacts[0]
            .1
            .is_none()
    );
}

#[test]
fn leading_and_trailing_feet_per_pair() {
    let n = 30;
    let strikes = [12, 5, 20, 24];
    let mut t = FootTracks {
        names: vec![],
        height: vec![],
        vz: vec![],
    };
    for (i, m) in strikes.iter().enumerate() {
        let (h, v) = strike(n, *m);
        t.names.push(format!("f{i}"));
        t.height.push(h);
        t.vz.push(v);
    }
    let s = detect_contacts(&t, 9.0, 100.0, 0, &ContactOptions::default());
    let role = |i: usize| s.contacts[i].1.as_ref().unwrap()[0].role;
    assert_eq!(
        [role(0), role(1), role(2), role(3)],
        [Role::Leading, Role::Trailing, Role::Trailing, Role::Leading]
    );
}

#[test]
fn bad_input_is_a_named_error_and_nothing_is_written() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("c.json");
    let trial = tmp.path().join("trial");
    std::fs::create_dir(&trial).unwrap();
    // Unknown trial.
    let e = run_contacts(&args(
        tmp.path().join("x.json"),
        tmp.path().join("nope"),
        out.clone(),
    ))
    .unwrap_err();
    assert!(
        format!("{e:#}").contains("nope: no such trial folder"),
        "{e:#}"
    );
    // Trial without metadata.
    let e = run_contacts(&args(tmp.path().join("x.json"), trial.clone(), out.clone())).unwrap_err();
    assert!(
        format!("{e:#}").contains("metadata.json: no such file"),
        "{e:#}"
    );
    std::fs::write(
        trial.join("metadata.json"),
        r#"{"fps": 100, "animal": "jules", "skeleton": "cheetah-24"}"#,
    )
    .unwrap();
    // Missing estimate.
    let e = run_contacts(&args(tmp.path().join("x.json"), trial.clone(), out.clone())).unwrap_err();
    assert!(format!("{e:#}").contains("x.json: no such file"), "{e:#}");
    // A JSON whose q rows have the wrong length.
    let bad = tmp.path().join("bad.json");
    let pos = vec![vec![[0.0; 3]; 24]; 2];
    let short = vec![vec![0.0; 10]; 2];
    let j = serde_json::json!({"start_frame": 5, "positions": pos, "q": short});
    std::fs::write(&bad, j.to_string()).unwrap();
    let e = run_contacts(&args(bad, trial.clone(), out.clone())).unwrap_err();
    assert!(format!("{e:#}").contains("bad.json"), "{e:#}");
    // An output folder whose skeleton has no feet.
    let dir = tmp.path().join("est");
    std::fs::create_dir(&dir).unwrap();
    let sk = acinonyx_model::cheetah24("jules");
    let mut spec = sk.spec.clone();
    spec.feet.clear();
    std::fs::write(dir.join("nofeet.toml"), toml::to_string(&spec).unwrap()).unwrap();
    let mut csv = format!("frame,{}\n", sk.coord_names().join(","));
    for f in 0..3 {
        csv += &format!("{f},{}\n", vec!["0.1"; 28].join(","));
    }
    std::fs::write(dir.join("states.csv"), csv).unwrap();
    let mut a = args(dir.clone(), trial.clone(), out.clone());
    a.skeleton = Some(dir.join("nofeet.toml").display().to_string());
    let e = run_contacts(&a).unwrap_err();
    assert!(format!("{e:#}").contains("no feet"), "{e:#}");
    // Non-consecutive frames.
    std::fs::write(
        dir.join("states.csv"),
        format!(
            "frame,{}\n0,{}\n2,{}\n",
            sk.coord_names().join(","),
            vec!["0"; 28].join(","),
            vec!["0"; 28].join(",")
        ),
    )
    .unwrap();
    let e = run_contacts(&args(dir, trial, out.clone())).unwrap_err();
    assert!(format!("{e:#}").contains("consecutive"), "{e:#}");
    assert!(!out.exists(), "nothing written on error");
}
