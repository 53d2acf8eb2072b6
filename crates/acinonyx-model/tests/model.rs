//! Skeleton tests: file format, Jacobians, and (ignored by default) forward kinematics against the
//! reference data in ../shared/data.

use acinonyx_model::{acinoset, cheetah24, Skeleton, SkeletonSpec};
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

fn pseudo_random_pose(sk: &Skeleton, seed: u64) -> Vec<f64> {
    let mut s = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let (lo, hi) = sk.bounds();
    (0..sk.n_coords())
        .map(|i| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let r = if sk.name() == "cheetah-24" { 0.3 } else { 1.0 };
            let (a, b) = (lo[i].max(-r), hi[i].min(r));
            a + (b - a) * (0.1 + 0.8 * u)
        })
        .collect()
}

#[test]
fn jacobian_matches_finite_differences() {
    for sk in [acinoset(), cheetah24("jules")] {
        for seed in 0..5 {
            let q = pseudo_random_pose(&sk, seed);
            let (l, p) = (sk.n_markers(), sk.n_coords());
            let mut pos = vec![[0.0; 3]; l];
            let mut jac = vec![0.0; 3 * l * p];
            sk.markers_with_jacobian(&q, &mut pos, &mut jac);
            let base = sk.markers(&q);
            for (a, b) in pos.iter().zip(&base) {
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() < 1e-12, "{} {a:?} vs {b:?}", sk.name());
                }
            }
            let h = 1e-6;
            for j in 0..p {
                let mut qp = q.clone();
                let mut qm = q.clone();
                qp[j] += h;
                qm[j] -= h;
                let (mp, mm) = (sk.markers(&qp), sk.markers(&qm));
                for m in 0..l {
                    for k in 0..3 {
                        let fd = (mp[m][k] - mm[m][k]) / (2.0 * h);
                        let an = jac[(3 * m + k) * p + j];
                        assert!(
                            (fd - an).abs() < 1e-7,
                            "{} marker {m} axis {k} coord {j}: fd {fd} vs {an}",
                            sk.name()
                        );
                    }
                }
            }
        }
    }
}

#[test]
fn jacobian_is_finite_at_the_straight_standing_pose() {
    // Regression: atan2 at x = 0 gave NaN derivatives for every hinge of cheetah-24 at θ = 0.
    for sk in [acinoset(), cheetah24("phantom")] {
        let mut q = vec![0.0; sk.n_coords()];
        q[5] = std::f64::consts::PI;
        let (l, p) = (sk.n_markers(), sk.n_coords());
        let mut pos = vec![[0.0; 3]; l];
        let mut jac = vec![0.0; 3 * l * p];
        sk.markers_with_jacobian(&q, &mut pos, &mut jac);
        assert!(
            jac.iter().all(|v| v.is_finite()),
            "{}: non-finite Jacobian",
            sk.name()
        );
    }
}

#[test]
fn skeleton_file_round_trips_through_toml_and_json() {
    for sk in [acinoset(), cheetah24("phantom")] {
        let text = sk.to_toml();
        let spec: SkeletonSpec = toml::from_str(&text).unwrap();
        let back = Skeleton::from_spec(spec, "roundtrip").unwrap();
        assert_eq!(back, sk);
        let dir = std::env::temp_dir().join(format!("acinonyx-model-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join(format!("{}.json", sk.name()));
        std::fs::write(&f, serde_json::to_string_pretty(&sk.spec).unwrap()).unwrap();
        assert_eq!(Skeleton::from_file(&f).unwrap(), sk);
    }
}

#[test]
fn malformed_skeletons_are_clear_errors() {
    let good = acinoset().to_toml();
    let cases: Vec<(String, &str)> = vec![
        (
            good.replacen("parent = \"head\"", "parent = \"nowhere\"", 1),
            "links[1].parent",
        ),
        (
            good.replacen("coordinate = \"theta_1\"", "coordinate = \"bogus\"", 1),
            "unknown coordinate 'bogus'",
        ),
        (
            good.replacen("sigma = 4.0", "sigma = -4.0", 1),
            "coordinates[0].sigma",
        ),
        (
            good.replacen("link = \"head\"", "link = \"tail\"", 1),
            "markers[0].link",
        ),
        (
            good.replacen("convention = \"relative\"", "convention = \"sideways\"", 1),
            "not a valid skeleton file",
        ),
        (
            good[..good.len() / 2].to_string(),
            "not a valid skeleton file",
        ),
    ];
    let dir = std::env::temp_dir().join(format!("acinonyx-model-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (i, (text, expect)) in cases.iter().enumerate() {
        let f = dir.join(format!("bad{i}.toml"));
        std::fs::write(&f, text).unwrap();
        let err = Skeleton::from_file(&f)
            .expect_err("must be rejected")
            .to_string();
        assert!(
            err.contains(expect),
            "case {i}: '{err}' should mention '{expect}'"
        );
        assert!(
            err.contains(&f.display().to_string()),
            "case {i}: '{err}' should name the file"
        );
    }
}

#[test]
fn zero_pose_of_acinoset_matches_hand_computed_offsets() {
    let sk = acinoset();
    let q = vec![0.0f64; 25];
    let m: Vec<[f64; 3]> = sk.markers(&q);
    let idx = |n: &str| sk.marker_index(n).unwrap();
    // Straight body along −x from the head: neck_base −0.28, spine −0.65, tail_base −1.02, tail tip −1.66.
    assert!((m[idx("tail2")][0] + 1.66).abs() < 1e-12);
    assert!((m[idx("l_back_ankle")][0] - (-1.02 + 0.12)).abs() < 1e-12);
    assert!((m[idx("l_back_ankle")][1] - 0.08).abs() < 1e-12);
    assert!((m[idx("l_back_ankle")][2] - (-0.06 - 0.32 - 0.25)).abs() < 1e-12);
    // A yaw of the head by +90° turns the body to point along −y behind the head.
    let mut q2 = q.clone();
    q2[5] = std::f64::consts::FRAC_PI_2;
    let m2: Vec<[f64; 3]> = sk.markers(&q2);
    assert!((m2[idx("spine")][1] + 0.65).abs() < 1e-12);
}

fn read_rows(path: &std::path::Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).unwrap();
    let h = r.headers().unwrap().iter().map(String::from).collect();
    let rows = r
        .records()
        .map(|x| x.unwrap().iter().map(String::from).collect())
        .collect();
    (h, rows)
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn acinoset_fk_reproduces_reference_positions() {
    let sk = acinoset();
    for run in ["acinoset_fte_f100-109", "acinoset_fte_f080-179"] {
        let dir = data_dir().join("lily/reference").join(run);
        let (h, states) = read_rows(&dir.join("states_x.csv"));
        assert_eq!(&h[1..], sk.coord_names().as_slice());
        let (_, pos) = read_rows(&dir.join("positions.csv"));
        let mut worst = 0.0f64;
        for row in &states {
            let q: Vec<f64> = row[1..].iter().map(|v| v.parse().unwrap()).collect();
            let m = sk.markers(&q);
            for p in pos.iter().filter(|p| p[0] == row[0]) {
                let l = sk.marker_index(&p[1]).unwrap();
                for k in 0..3 {
                    worst = worst.max((m[l][k] - p[2 + k].parse::<f64>().unwrap()).abs());
                }
            }
        }
        assert!(worst < 1e-9, "{run}: worst FK deviation {worst} m");
    }
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn cheetah24_fk_reproduces_ground_truth_positions_and_com() {
    let root = data_dir().join("testset");
    let mut n = 0;
    for e in std::fs::read_dir(&root).unwrap() {
        let dir = e.unwrap().path();
        if !dir.is_dir() {
            continue;
        }
        let meta: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join("metadata.json")).unwrap())
                .unwrap();
        let sk = cheetah24(meta["animal"].as_str().unwrap());
        for file in [
            "gt_multiview.json",
            "paper_default.json",
            "paper_data_driven.json",
        ] {
            let gt: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(dir.join("reference").join(file)).unwrap(),
            )
            .unwrap();
            let (mut worst, mut worst_com, mut worst_x) = (0.0f64, 0.0f64, 0.0f64);
            let (mut reduced_exact, mut frames) = (0, 0);
            let vec = |v: &serde_json::Value| -> Vec<f64> {
                v.as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            for (k, qa) in gt["q"].as_array().unwrap().iter().enumerate() {
                // The 54 absolute coordinates: exact, everywhere.
                let f = sk.frames_from_absolute(&vec(qa)).unwrap();
                let m = sk.markers_from_frames(&f);
                let gp: Vec<Vec<f64>> = gt["positions"][k]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(vec)
                    .collect();
                let dev = |m: &[[f64; 3]]| {
                    (0..24)
                        .flat_map(|l| (0..3).map(move |a| (l, a)))
                        .map(|(l, a)| (m[l][a] - gp[l][a]).abs())
                        .fold(0.0, f64::max)
                };
                worst = worst.max(dev(&m));
                let com = sk.centre_of_mass_from_frames(&f).unwrap();
                for a in 0..3 {
                    worst_com =
                        worst_com.max((com[a] - gt["com_pos"][k][a].as_f64().unwrap()).abs());
                }
                // The 28 reduced coordinates: the same positions except where an absolute pitch went past ±π/2.
                let x = vec(&gt["x"][k]);
                let e = &f.euler;
                let d = |a: usize, b: usize, i: usize| e[a][i] - e[b][i];
                let expect = [
                    d(1, 0, 0),
                    d(1, 0, 1),
                    d(1, 0, 2),
                    d(2, 1, 0),
                    d(2, 1, 1),
                    d(2, 1, 2),
                    d(0, 3, 1),
                    d(0, 3, 2),
                    d(3, 4, 1),
                    d(3, 4, 2),
                    d(1, 5, 1),
                    d(5, 6, 1),
                    d(6, 7, 1),
                    d(1, 8, 1),
                    d(8, 9, 1),
                    d(9, 10, 1),
                    d(0, 11, 1),
                    d(11, 12, 1),
                    d(0, 13, 1),
                    d(13, 14, 1),
                    d(12, 15, 1),
                    d(14, 16, 1),
                ];
                for (i, v) in expect.iter().enumerate() {
                    worst_x = worst_x.max((x[6 + i] - v).abs());
                }
                frames += 1;
                if dev(&sk.markers(&x)) < 1e-6 {
                    reduced_exact += 1;
                } else {
                    // Only where a leg link pitches near or past vertical (the Euler chart's two branches).
                    let steep = e[5..].iter().map(|a| a[1].abs()).fold(0.0, f64::max);
                    assert!(steep > 0.9, "{}/{file} frame {k}: reduced FK off although no link is near ±π/2 (max |θ| {steep})", dir.display());
                }
            }
            assert!(
                worst < 1e-6,
                "{}/{file}: worst FK deviation {worst} m",
                dir.display()
            );
            assert!(
                worst_com < 1e-6,
                "{}/{file}: worst COM deviation {worst_com} m",
                dir.display()
            );
            assert!(
                worst_x < 1e-6,
                "{}/{file}: reduced coordinates differ from the absolute angles by {worst_x}",
                dir.display()
            );
            eprintln!(
                "{}/{file}: reduced-coordinate FK exact in {reduced_exact}/{frames} frames",
                dir.display()
            );
            n += 1;
        }
    }
    assert_eq!(n, 12);
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn cheetah24_parameters_match_model_json() {
    let model: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(data_dir().join("models/cheetah_model.json")).unwrap(),
    )
    .unwrap();
    let names: Vec<&str> = model["x_28_definition"]
        .as_array()
        .unwrap()
        .iter()
        .map(|d| d["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, acinonyx_model::CHEETAH24_COORDS.to_vec());
    for animal in ["jules", "phantom", "acinoset", "shiraz", "arabia"] {
        let p = acinonyx_model::cheetah_params(animal);
        let j = &model["parameters_by_cheetah"][animal];
        let check = |lp: acinonyx_model::builtin::LinkParams, v: &serde_json::Value| {
            // serde_json's default float parser may be off by an ulp; compare to 1e-15.
            for (a, b) in [
                (lp.mass, "mass"),
                (lp.length, "length"),
                (lp.radius, "radius"),
            ] {
                assert!(
                    (a - v[b].as_f64().unwrap()).abs() < 1e-15,
                    "{animal} {b}: {a} vs {}",
                    v[b]
                );
            }
        };
        check(p.base, &j["body_B"]);
        check(p.body_f, &j["body_F"]);
        check(p.neck, &j["neck"]);
        check(p.tail0, &j["tail0"]);
        check(p.tail1, &j["tail1"]);
        for (i, part) in ["thigh", "calf", "hock"].iter().enumerate() {
            check(p.front[i], &j["front"][part]);
            check(p.back[i], &j["back"][part]);
        }
    }
}
