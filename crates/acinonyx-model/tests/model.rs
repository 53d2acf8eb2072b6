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

/// Asserts that `jac` (the layout of `markers_with_jacobian`) matches central differences (h = 1e−6) of
/// `Skeleton::markers` at `q`: |fd − an| < tol(an) for every entry.
fn assert_matches_central_differences(
    sk: &Skeleton,
    q: &[f64],
    jac: &[f64],
    tol: impl Fn(f64) -> f64,
    what: &str,
) {
    let (l, p) = (sk.n_markers(), sk.n_coords());
    let h = 1e-6;
    for j in 0..p {
        let (mut qp, mut qm) = (q.to_vec(), q.to_vec());
        qp[j] += h;
        qm[j] -= h;
        let (mp, mm) = (sk.markers(&qp), sk.markers(&qm));
        for m in 0..l {
            for k in 0..3 {
                let fd = (mp[m][k] - mm[m][k]) / (2.0 * h);
                let an = jac[(3 * m + k) * p + j];
                assert!(
                    (fd - an).abs() < tol(an),
                    "{what} marker {m} axis {k} coord {j}: fd {fd} vs {an}"
                );
            }
        }
    }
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
            assert_matches_central_differences(&sk, &q, &jac, |_| 1e-7, sk.name());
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

/// Fixed-seed LCG pose of a skeleton: coordinates uniform in their bounds clipped to ±`r`.
fn lcg_pose(sk: &Skeleton, seed: &mut u64, r: f64) -> Vec<f64> {
    let (lo, hi) = sk.bounds();
    (0..sk.n_coords())
        .map(|i| {
            *seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (*seed >> 11) as f64 / (1u64 << 53) as f64;
            let (a, b) = (lo[i].max(-r), hi[i].min(r));
            a + (b - a) * u
        })
        .collect()
}

/// Sets link `l`'s own pitch coordinate so that its absolute pitch θ becomes `target` (for a hinge-y
/// link: its parent's pitch plus its hinge angle, its pitch in the hinge's plane).
fn set_abs_pitch(sk: &Skeleton, q: &mut [f64], l: usize, target: f64) {
    use acinonyx_model::spec::{EulerJointKind, Joint};
    let Joint::Euler {
        kind,
        theta: Some(t),
        ..
    } = sk.links[l].joint
    else {
        panic!("link {l} has no pitch coordinate")
    };
    let parent = sk.links[l]
        .parent
        .map_or(0.0, |p| sk.absolute_euler(q)[p][1]);
    q[t.index] = (target - parent) / t.sign;
    if kind != EulerJointKind::HingeY {
        assert!((sk.absolute_euler(q)[l][1] - target).abs() < 1e-12);
    }
}

fn jac_of(sk: &Skeleton, q: &[f64], ad: bool) -> (Vec<[f64; 3]>, Vec<f64>) {
    let (l, p) = (sk.n_markers(), sk.n_coords());
    let mut pos = vec![[0.0; 3]; l];
    let mut jac = vec![0.0; 3 * l * p];
    if ad {
        sk.markers_with_jacobian_ad(q, &mut pos, &mut jac);
    } else {
        sk.markers_with_jacobian(q, &mut pos, &mut jac);
    }
    (pos, jac)
}

#[test]
fn analytic_cheetah24_jacobian_matches_dual_numbers_and_finite_differences() {
    let mut seed = 7u64;
    for animal in acinonyx_model::builtin::CHEETAH_ANIMALS {
        let sk = acinonyx_model::builtin("cheetah-24", Some(animal)).unwrap();
        let p = sk.n_coords();
        // Moderate poses are checked against finite differences too; wild ones (up to ±1 rad per
        // coordinate, hinges near their solvability limit where h = 1e-6 is too coarse) only against duals.
        let mut poses: Vec<(Vec<f64>, bool)> = (0..10)
            .map(|i| {
                (
                    lcg_pose(&sk, &mut seed, if i < 6 { 0.5 } else { 1.0 }),
                    i < 6,
                )
            })
            .collect();
        // Straight standing pose, and absolute pitches near ±π/2 of the body and of every hinged link.
        let mut standing = vec![0.0; p];
        standing[5] = std::f64::consts::PI;
        poses.push((standing, false));
        for (i, link) in sk.links.iter().enumerate() {
            let acinonyx_model::spec::Joint::Euler { theta: Some(_), .. } = link.joint else {
                continue;
            };
            for target in [1.0 - 1e-3, 1.0 - 1e-7, -1.0 + 1e-5] {
                let mut q = lcg_pose(&sk, &mut seed, 0.5);
                set_abs_pitch(&sk, &mut q, i, target * std::f64::consts::FRAC_PI_2);
                poses.push((q, false));
            }
        }
        for (n, (q, fd_check)) in poses.iter().enumerate() {
            let (pos, jac) = jac_of(&sk, q, false);
            let (_, jac_ad) = jac_of(&sk, q, true);
            for (a, b) in pos.iter().zip(&sk.markers(q)) {
                for k in 0..3 {
                    assert!(
                        (a[k] - b[k]).abs() < 1e-12,
                        "{animal} pose {n}: {a:?} vs {b:?}"
                    );
                }
            }
            assert!(
                jac.iter().all(|v| v.is_finite()),
                "{animal} pose {n}: non-finite"
            );
            let scale = jac_ad.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (i, (a, b)) in jac.iter().zip(&jac_ad).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-12 * scale,
                    "{animal} pose {n} entry {i} (marker {}, coord {}): analytic {a} vs dual {b}",
                    i / (3 * p),
                    i % p
                );
            }
            if !fd_check {
                continue;
            }
            assert_matches_central_differences(
                &sk,
                q,
                &jac,
                |an| 1e-7 * (1.0 + an.abs()),
                &format!("{animal} pose {n}"),
            );
        }
    }
}

/// A synthetic euler-difference skeleton: a chain of `n_free` free links, then a hinge and a universal
/// joint, plus a side branch (hinge, universal joint) off link 1. With `share` the side branch's universal
/// joint is rewired to the yaw coordinate of the chain's one (files reject that, but the links
/// are public data; the Jacobian then goes without per-path slot compression).
fn synthetic_chain(n_free: usize, share: bool) -> Skeleton {
    let mut coords = vec!["x".to_string(), "y".into(), "z".into()];
    let mut links = String::new();
    let mut markers = String::new();
    let mut coord = |name: String| {
        coords.push(name.clone());
        name
    };
    let joint = |kind: &str, angles: &[(&str, String)]| {
        let mut j = format!("[links.joint]\nkind = \"{kind}\"\n");
        for (a, c) in angles {
            j += &format!("{a} = \"{c}\"\n");
        }
        j
    };
    let root = joint(
        "root",
        &[
            ("phi", coord("r_phi".into())),
            ("theta", coord("r_theta".into())),
            ("psi", coord("r_psi".into())),
        ],
    );
    links += &format!("[[links]]\nname = \"l0\"\nposition = [\"x\", \"y\", \"z\"]\n{root}");
    let mut names = vec!["l0".to_string()];
    let mut add = |name: String, parent: &str, j: String| {
        links += &format!(
            "[[links]]\nname = \"{name}\"\nparent = \"{parent}\"\norigin = [0.21, -0.03, 0.05]\n{j}"
        );
        names.push(name);
    };
    for i in 1..=n_free {
        let j = joint(
            "free",
            &[
                ("phi", coord(format!("f{i}_phi"))),
                ("theta", format!("-{}", coord(format!("f{i}_theta")))),
                ("psi", coord(format!("f{i}_psi"))),
            ],
        );
        add(format!("l{i}"), &format!("l{}", i - 1), j);
    }
    // Two hinge + universal-joint pairs: one at the end of the free chain, one on its first link.
    let last = format!("l{n_free}");
    for (hinge, universal, parent, h, u) in [
        ("hinge", "universal", last.as_str(), "h", "u"),
        ("side_hinge", "side_universal", "l1", "s", "su"),
    ] {
        let j = joint("revolute-y", &[("theta", coord(format!("{h}_theta")))]);
        add(hinge.into(), parent, j);
        let j = joint(
            "hooke-yz",
            &[
                ("theta", coord(format!("{u}_theta"))),
                ("psi", coord(format!("{u}_psi"))),
            ],
        );
        add(universal.into(), hinge, j);
    }
    // A chain of two hinge-y links off link 1.
    for (name, parent, h) in [("hy1", "l1", "-hy1_theta"), ("hy2", "hy1", "hy2_theta")] {
        let c = coord(h.trim_start_matches('-').into());
        let sign = if h.starts_with('-') { "-" } else { "" };
        add(
            name.into(),
            parent,
            joint("hinge-y", &[("theta", format!("{sign}{c}"))]),
        );
    }
    for (i, l) in names.iter().enumerate() {
        markers += &format!(
            "[[markers]]\nname = \"m{i}\"\nlink = \"{l}\"\noffset = [0.1, 0.04, -0.07]\nsigma_px = 1.0\n"
        );
    }
    let mut text = "name = \"chain\"\nconvention = \"euler-difference\"\n".to_string();
    for c in &coords {
        text += &format!("[[coordinates]]\nname = \"{c}\"\nsigma = 1.0\n");
    }
    let spec: SkeletonSpec = toml::from_str(&(text + &links + &markers)).unwrap();
    let mut sk = Skeleton::from_spec(spec, "synthetic").unwrap();
    if share {
        use acinonyx_model::spec::Joint;
        let (u, su) = (n_free + 2, n_free + 4);
        assert_eq!(
            (&*sk.links[u].name, &*sk.links[su].name),
            ("universal", "side_universal")
        );
        let Joint::Euler { psi: shared, .. } = sk.links[u].joint else {
            unreachable!()
        };
        let Joint::Euler { psi, .. } = &mut sk.links[su].joint else {
            unreachable!()
        };
        *psi = shared;
    }
    sk
}

#[test]
fn analytic_jacobian_of_synthetic_skeletons_matches_dual_numbers() {
    // Small and large (more than 40 slots: column blocks), tree-shaped and with a shared coordinate.
    let mut seed = 11u64;
    for (n_free, share) in [(2, false), (2, true), (15, false), (15, true)] {
        let sk = synthetic_chain(n_free, share);
        for n in 0..4 {
            let q = lcg_pose(&sk, &mut seed, 0.4);
            let (pos, jac) = jac_of(&sk, &q, false);
            let (_, jac_ad) = jac_of(&sk, &q, true);
            for (a, b) in pos.iter().zip(&sk.markers(&q)) {
                for k in 0..3 {
                    assert!((a[k] - b[k]).abs() < 1e-12, "{n_free}/{share} pose {n}");
                }
            }
            let scale = jac_ad.iter().fold(1.0f64, |m, v| m.max(v.abs()));
            for (i, (a, b)) in jac.iter().zip(&jac_ad).enumerate() {
                assert!(
                    (a - b).abs() <= 1e-12 * scale,
                    "{n_free}/{share} pose {n} entry {i}: analytic {a} vs dual {b}"
                );
            }
        }
    }
}

#[test]
fn marker_subsets_equal_the_full_calls_bit_for_bit() {
    let mut skeletons = vec![acinoset()];
    for animal in acinonyx_model::builtin::CHEETAH_ANIMALS {
        skeletons.push(acinonyx_model::builtin("cheetah-24", Some(animal)).unwrap());
    }
    skeletons.push(synthetic_chain(3, true));
    let mut seed = 23u64;
    for sk in &skeletons {
        let (l, p) = (sk.n_markers(), sk.n_coords());
        let trunk: Vec<usize> = ["neck_base", "tail_base", "spine"]
            .iter()
            .filter_map(|n| sk.marker_index(n))
            .collect();
        assert!(
            sk.name() == "chain" || trunk.len() == 3,
            "{}: trunk markers",
            sk.name()
        );
        let subsets: Vec<Vec<usize>> = vec![
            vec![0],
            vec![l - 1],
            trunk,
            (0..l).collect(),
            (0..l).rev().collect(),
            vec![l / 2, 1, l / 2, l / 2],
            vec![],
        ];
        for n in 0..6 {
            let q = if n < 3 {
                pseudo_random_pose(sk, seed + n)
            } else {
                lcg_pose(sk, &mut seed, 1.0)
            };
            let full_pos = sk.markers(&q);
            // (The analytic Jacobian path's positions may differ from `markers` in the last bit.)
            let (jpos, jac) = jac_of(sk, &q, false);
            for sub in &subsets {
                let m = sub.len();
                let (mut pos, mut sjac) = (vec![[0.0; 3]; m], vec![f64::NAN; 3 * m * p]);
                sk.markers_subset_with_jacobian(&q, sub, &mut pos, &mut sjac);
                let only = sk.markers_subset(&q, sub);
                for (i, &mi) in sub.iter().enumerate() {
                    let what = format!("{} pose {n} subset {sub:?} marker {mi}", sk.name());
                    assert_eq!(pos[i], jpos[mi], "{what}: position");
                    assert_eq!(only[i], full_pos[mi], "{what}: markers_subset");
                    assert_eq!(
                        sjac[3 * i * p..3 * (i + 1) * p],
                        jac[3 * mi * p..3 * (mi + 1) * p],
                        "{what}: Jacobian rows"
                    );
                }
            }
        }
    }
}

#[test]
#[should_panic(expected = "marker index 24 out of range")]
fn marker_subset_rejects_an_out_of_range_index() {
    cheetah24("jules").markers_subset(&[0.0; 28], &[3, 24]);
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
        (
            {
                // The last hock (a hinge child of a hinge) as revolute-y.
                let t = cheetah24("acinoset").to_toml();
                let i = t.rfind("kind = \"hinge-y\"").unwrap();
                format!("{}kind = \"revolute-y\"{}", &t[..i], &t[i + 16..])
            },
            "the child of a hinge-y link must be a hinge-y link too",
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

/// Out-of-plane violation of the hinge constraints in absolute coordinates: per frame, the largest
/// |(R_parent e_y)·(R_link e_x)| + |(R_parent e_y)·(R_link e_z)| over the twelve leg links.
fn hinge_violation(sk: &Skeleton, f: &acinonyx_model::Frames<f64>) -> f64 {
    use acinonyx_model::spec::{EulerJointKind, Joint};
    let mut worst = 0.0f64;
    for (l, link) in sk.links.iter().enumerate() {
        if let Joint::Euler {
            kind: EulerJointKind::HingeY,
            ..
        } = link.joint
        {
            let (rp, rc) = (&f.rotation[link.parent.unwrap()], &f.rotation[l]);
            let dot = |j: usize| (0..3).map(|k| rp[k][1] * rc[k][j]).sum::<f64>().abs();
            worst = worst.max(dot(0) + dot(2));
        }
    }
    worst
}

/// Every frame of every reference file with `q` and `x` (the paper's ground truth and its three
/// monocular results): the 54 absolute coordinates reproduce the stored positions and COM; the stored
/// x is the paper's §2 Euler differences of q; and the skeleton's own 28 coordinates of the pose
/// (`coords_from_absolute`: the same spine, neck and tail differences, hinge angles for the legs)
/// reproduce the positions of the 54 to 1e-6 m in every frame. The only allowance is the paper's own
/// constraint tolerance: where its q leaves a leg's hinge plane by ε (up to 6e-5 rad in one frame of
/// the 664), no pose of the 28-coordinate model can be nearer than about ε times the leg length, so the
/// bound there is 1e-6 m + ε·1 m.
#[test]
#[ignore = "real data: needs ../shared/data"]
fn cheetah24_fk_reproduces_ground_truth_positions_and_com() {
    let root = data_dir().join("testset");
    let (mut n, mut all_frames, mut loose, mut legs_differ) = (0, 0, 0, 0);
    let mut worst_reduced = 0.0f64;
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
            "paper_physics_based.json",
        ] {
            let gt: serde_json::Value = serde_json::from_str(
                &std::fs::read_to_string(dir.join("reference").join(file)).unwrap(),
            )
            .unwrap();
            let (mut worst, mut worst_com, mut worst_x, mut worst_fk) =
                (0.0f64, 0.0f64, 0.0f64, 0.0f64);
            let mut frames = 0;
            let vec = |v: &serde_json::Value| -> Vec<f64> {
                v.as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            for (k, qa) in gt["q"].as_array().unwrap().iter().enumerate() {
                // The 54 absolute coordinates: exact, everywhere.
                let qa = vec(qa);
                let f = sk.frames_from_absolute(&qa).unwrap();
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
                let d54 = dev(&m);
                worst = worst.max(d54);
                let com = sk.centre_of_mass_from_frames(&f).unwrap();
                for a in 0..3 {
                    worst_com =
                        worst_com.max((com[a] - gt["com_pos"][k][a].as_f64().unwrap()).abs());
                }
                // The stored x is the paper's §2 definition: differences of the absolute angles.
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
                // The skeleton's 28 coordinates of this pose: x itself for base, spine, neck and tail.
                let c = sk.coords_from_absolute(&qa).unwrap();
                for (i, (a, b)) in c.iter().zip(&x).take(16).enumerate() {
                    assert!(
                        (a - b).abs() < 1e-8,
                        "{}/{file} frame {k}: coordinate {i} {a} vs x {b}",
                        dir.display()
                    );
                }
                legs_differ += (16..28).filter(|&i| (c[i] - x[i]).abs() > 1e-6).count();
                // FK(28) reproduces FK(54), in every frame.
                let fk = sk.markers(&c);
                let dfk = (0..24)
                    .flat_map(|l| (0..3).map(move |a| (l, a)))
                    .map(|(l, a)| (fk[l][a] - m[l][a]).abs())
                    .fold(0.0, f64::max);
                let eps = hinge_violation(&sk, &f);
                assert!(
                    dfk < 1e-6 + eps,
                    "{}/{file} frame {k}: FK of the 28 coordinates {dfk} m from the 54's (hinge constraint violated by {eps:e} in q)",
                    dir.display()
                );
                loose += usize::from(dfk >= 1e-6);
                worst_fk = worst_fk.max(dfk);
                frames += 1;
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
                "{}/{file}: {frames} frames, FK(28) within {worst_fk:.1e} m of FK(54)",
                dir.display()
            );
            worst_reduced = worst_reduced.max(worst_fk);
            all_frames += frames;
            n += 1;
        }
    }
    assert_eq!(n, 16);
    eprintln!(
        "{all_frames} frames: FK(28) within {worst_reduced:.1e} m of FK(54); {loose} frame(s) above 1e-6 m (q off its hinge planes); {legs_differ} leg coordinates differ from the paper's Euler differences by more than 1e-6 rad"
    );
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
