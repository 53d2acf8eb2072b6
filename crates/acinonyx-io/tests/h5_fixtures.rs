//! HDF5 reader on small synthetic pandas/PyTables files (`fixtures/gen.py`), in both pandas formats.

use std::path::PathBuf;

use acinonyx_io::*;

fn fixture(name: &str) -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures")).join(name)
}

#[test]
fn table_format_matches_pandas_csv() {
    let h5 = read_dlc_h5(fixture("single.h5")).unwrap();
    let csv = read_dlc_csv(fixture("single.csv")).unwrap();
    assert_eq!(h5.bodyparts, ["nose", "lure", "tail1"]);
    assert_eq!(h5.frames, [10, 11, 12, 14, 15]);
    assert_eq!(h5.points, csv.points);
    assert_eq!(h5.get(12, "lure"), None, "NaN row is missing");
    assert_eq!(h5.n_present(), 14);
    assert_eq!(h5.get(10, "nose").unwrap().x, 625.1);
    assert_eq!(read_detections(fixture("single.h5")).unwrap(), h5);
}

#[test]
fn fixed_format_matches_table_format() {
    let fixed = read_dlc_h5(fixture("fixed.h5")).unwrap();
    let table = read_dlc_h5(fixture("single.h5")).unwrap();
    assert_eq!(fixed.bodyparts, table.bodyparts);
    assert_eq!(fixed.frames, table.frames);
    assert_eq!(fixed.points, table.points);
}

#[test]
fn multi_animal() {
    let one = read_dlc_h5(fixture("ma_one.h5")).unwrap();
    assert_eq!(one.bodyparts, ["nose", "tail1", "lure"]);
    assert_eq!(
        one.points,
        read_dlc_csv(fixture("ma_one.csv")).unwrap().points
    );
    let e = read_dlc_h5(fixture("ma_two.h5")).unwrap_err().to_string();
    assert!(
        e.contains("ma_two.h5") && e.contains("non_index_axes") && e.contains("a1, a2"),
        "{e}"
    );
}

#[test]
fn corrupt_and_truncated_files_are_errors() {
    let tmp = tempfile::tempdir().unwrap();
    for name in ["single.h5", "fixed.h5"] {
        let bytes = std::fs::read(fixture(name)).unwrap();
        let p = tmp.path().join(name);
        for len in (0..bytes.len()).step_by(37) {
            std::fs::write(&p, &bytes[..len]).unwrap();
            let r = read_dlc_h5(&p);
            assert!(r.is_err(), "{name} truncated to {len} bytes was accepted");
            assert!(r.unwrap_err().to_string().contains(name));
        }
        // Flipped bytes: error or a result, never a panic.
        let mut ok = 0;
        for i in (0..bytes.len()).step_by(53) {
            let mut b = bytes.clone();
            b[i] ^= 0x5a;
            std::fs::write(&p, &b).unwrap();
            if read_dlc_h5(&p).is_ok() {
                ok += 1;
            }
        }
        assert!(
            ok < bytes.len() / 53,
            "{name}: every corruption was accepted"
        );
    }
    let p = tmp.path().join("text.h5");
    std::fs::write(&p, "scorer,x\n").unwrap();
    let e = read_dlc_h5(&p).unwrap_err().to_string();
    assert!(e.contains("text.h5") && e.contains("HDF5"), "{e}");
}
