//! Real-data check: the AcinoSet TRI baseline on lily frames 100–109 (reference produced by the
//! unmodified AcinoSet code, data/lily/reference/acinoset_tri_f100-109/positions.csv).

use acinonyx_camera::{triangulate_pairwise, Camera, ModelHint};
use std::collections::BTreeMap;
use std::path::PathBuf;

fn data_dir() -> PathBuf {
    std::env::var_os("ACINONYX_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data"))
        })
}

fn load_scene(path: &std::path::Path) -> Vec<Camera> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let res = &v["camera_resolution"];
    let resolution = [
        res[0].as_u64().unwrap() as u32,
        res[1].as_u64().unwrap() as u32,
    ];
    let m3 = |x: &serde_json::Value| -> [[f64; 3]; 3] {
        std::array::from_fn(|i| std::array::from_fn(|j| x[i][j].as_f64().unwrap()))
    };
    v["cameras"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let d: Vec<f64> = c["d"]
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x[0].as_f64().unwrap())
                .collect();
            let t: [f64; 3] = std::array::from_fn(|k| c["t"][k][0].as_f64().unwrap());
            Camera::from_kdrt(
                format!("cam{}", i + 1),
                resolution,
                m3(&c["k"]),
                &d,
                m3(&c["r"]),
                t,
                ModelHint::Auto,
            )
            .unwrap()
        })
        .collect()
}

/// DLC CSV → frame → body part → (x, y, likelihood).
fn load_dlc(path: &std::path::Path) -> BTreeMap<i64, BTreeMap<String, [f64; 3]>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    lines.next();
    let parts: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines.next();
    let mut out = BTreeMap::new();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let mut row = BTreeMap::new();
        for c in (1..f.len()).step_by(3) {
            let p = |k: usize| f[c + k].parse::<f64>().unwrap_or(f64::NAN);
            row.insert(parts[c].clone(), [p(0), p(1), p(2)]);
        }
        out.insert(f[0].parse().unwrap(), row);
    }
    out
}

#[test]
#[ignore = "real data: needs ../shared/data"]
fn tri_matches_acinoset_reference() {
    let lily = data_dir().join("lily");
    let cams = load_scene(&lily.join("extrinsic_calib/6_cam_scene_sba.json"));
    let dlc: Vec<_> = (1..=6)
        .map(|i| load_dlc(&lily.join(format!("dlc/cam{i}.csv"))))
        .collect();
    let pairs: Vec<_> = cams
        .iter()
        .map(|c| (c, c.extrinsics_at(0).unwrap()))
        .collect();
    let reference =
        std::fs::read_to_string(lily.join("reference/acinoset_tri_f100-109/positions.csv"))
            .unwrap();
    let (mut n, mut max_err, mut nan_both) = (0, 0.0f64, 0);
    for line in reference.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        let frame: i64 = f[0].parse().unwrap();
        let want: Vec<f64> = f[2..5]
            .iter()
            .map(|s| s.parse::<f64>().unwrap_or(f64::NAN))
            .collect();
        let obs: Vec<Option<[f64; 2]>> = dlc
            .iter()
            .map(|d| {
                let [x, y, l] = d[&frame][f[1]];
                (l > 0.5).then_some([x, y])
            })
            .collect();
        match triangulate_pairwise(&pairs, &obs) {
            Some(p) => {
                assert!(
                    want.iter().all(|w| w.is_finite()),
                    "frame {frame} {}: reference NaN, got {p:?}",
                    f[1]
                );
                let e = (0..3).map(|k| (p[k] - want[k]).abs()).fold(0.0, f64::max);
                max_err = max_err.max(e);
                n += 1;
            }
            None => {
                assert!(
                    want.iter().all(|w| w.is_nan()),
                    "frame {frame} {}: reference {want:?}, got None",
                    f[1]
                );
                nan_both += 1;
            }
        }
    }
    eprintln!(
        "TRI vs AcinoSet: {n} points, max |Δ| = {max_err:.3e} m; {nan_both} untriangulable in both"
    );
    assert!(n > 150);
    assert!(max_err < 1e-9, "max |Δ| = {max_err:e} m");
}
