//! Property test: detections written as DeepLabCut CSV and as long CSV read back identically.

use std::fmt::Write as _;

use acinonyx_io::{read_dlc_csv, read_points_csv, Detections2d, Point2};
use proptest::prelude::*;

fn cell(v: Option<f64>) -> String {
    v.map_or(String::new(), |v| v.to_string())
}

fn to_dlc_csv(d: &Detections2d) -> String {
    let mut s = String::from("scorer");
    for _ in &d.bodyparts {
        s += ",DLC_x,DLC_x,DLC_x";
    }
    s += "\nbodyparts";
    for b in &d.bodyparts {
        write!(s, ",{b},{b},{b}").unwrap();
    }
    s += "\ncoords";
    for _ in &d.bodyparts {
        s += ",x,y,likelihood";
    }
    s += "\n";
    for (f, row) in d.frames.iter().zip(&d.points) {
        write!(s, "{f}").unwrap();
        for p in row {
            let (x, y, l) = p.map_or((None, None, None), |p| (Some(p.x), Some(p.y), p.likelihood));
            write!(s, ",{},{},{}", cell(x), cell(y), cell(l)).unwrap();
        }
        s += "\n";
    }
    s
}

fn to_points_csv(d: &Detections2d) -> String {
    let mut s = String::from("frame,marker,x,y,likelihood\n");
    for (f, row) in d.frames.iter().zip(&d.points) {
        for (b, p) in d.bodyparts.iter().zip(row) {
            match p {
                Some(p) => writeln!(s, "{f},{b},{},{},{}", p.x, p.y, cell(p.likelihood)).unwrap(),
                None => writeln!(s, "{f},{b},NaN,,").unwrap(),
            }
        }
    }
    s
}

fn detections() -> impl Strategy<Value = Detections2d> {
    (1usize..5, prop::collection::btree_set(0i64..100_000, 1..12)).prop_flat_map(
        |(n_bp, frames)| {
            let n_frames = frames.len();
            let point =
                prop::option::of((-1e4f64..1e4, -1e4f64..1e4, prop::option::of(0f64..=1.0)))
                    .prop_map(|p| p.map(|(x, y, likelihood)| Point2 { x, y, likelihood }));
            let points = prop::collection::vec(prop::collection::vec(point, n_bp), n_frames);
            (Just(n_bp), Just(frames), points).prop_map(|(n_bp, frames, points)| Detections2d {
                source: Default::default(),
                bodyparts: (0..n_bp).map(|i| format!("part_{i}")).collect(),
                frames: frames.into_iter().collect(),
                points,
            })
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn csv_round_trip(d in detections()) {
        let dir = tempfile::tempdir().unwrap();
        let p1 = dir.path().join("dlc.csv");
        std::fs::write(&p1, to_dlc_csv(&d)).unwrap();
        let mut back = read_dlc_csv(&p1).unwrap();
        back.source = Default::default();
        prop_assert_eq!(&back, &d);

        let p2 = dir.path().join("points.csv");
        std::fs::write(&p2, to_points_csv(&d)).unwrap();
        let mut back = read_points_csv(&p2).unwrap();
        back.source = Default::default();
        prop_assert_eq!(&back, &d);
    }
}
