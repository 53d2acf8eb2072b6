//! Bad training data and prior files: errors name the file and the physical line, never a debug structure.

use acinonyx_prior::{Dataset, Prior, COORD_NAMES};
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, bytes: &[u8]) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, bytes).unwrap();
    p
}

fn rows(n: usize) -> Vec<String> {
    let mut v = vec![format!("segment,frame,{}", COORD_NAMES.join(","))];
    for f in 0..n {
        let x: Vec<String> = (0..COORD_NAMES.len())
            .map(|i| format!("{:.4}", 0.1 * ((f + i) as f64).sin()))
            .collect();
        v.push(format!("a,{f},{}", x.join(",")));
    }
    v
}

#[track_caller]
fn err(r: Result<Dataset, acinonyx_prior::DataError>, want: &[&str]) {
    let m = match r {
        Ok(_) => panic!("expected an error"),
        Err(e) => e.to_string(),
    };
    for w in want {
        assert!(m.contains(w), "`{m}` lacks `{w}`");
    }
    for bad in ["UnequalLengths", "Utf8 {", "Some(", "pos:"] {
        assert!(!m.contains(bad), "debug structure in `{m}`");
    }
}

#[test]
fn training_data_errors_name_file_and_physical_line() {
    let d = tempfile::TempDir::new().unwrap();
    // A short row on physical line 5 of a CRLF file.
    let mut r = rows(8);
    r[4] = "a,3,1,2".into();
    let p = write(d.path(), "poses.csv", (r.join("\r\n") + "\r\n").as_bytes());
    err(Dataset::load(&p), &["poses.csv", "line 5", "fields"]);
    // Invalid UTF-8 on line 4.
    let mut b = rows(8).join("\n").into_bytes();
    let at = b
        .iter()
        .enumerate()
        .filter(|(_, c)| **c == b'\n')
        .nth(2)
        .unwrap()
        .0
        + 3;
    b[at] = 0xff;
    let p = write(d.path(), "utf8.csv", &b);
    err(Dataset::load(&p), &["utf8.csv", "line 4", "UTF-8"]);
    // 1e308 on line 6: a value, named, before any covariance is formed.
    let mut r = rows(8);
    let mut cells: Vec<String> = r[5].split(',').map(str::to_string).collect();
    cells[4] = "1e308".into();
    r[5] = cells.join(",");
    let p = write(d.path(), "huge.csv", r.join("\n").as_bytes());
    err(Dataset::load(&p), &["huge.csv", "line 6", "1e308"]);
}

#[test]
fn a_prior_file_with_a_bom_reads_like_one_without() {
    let d = tempfile::TempDir::new().unwrap();
    let seed = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz/seeds/prior_file/small.json");
    let text = std::fs::read(&seed).unwrap();
    let plain = Prior::read(&seed).unwrap();
    let mut b = b"\xef\xbb\xbf".to_vec();
    b.extend_from_slice(&text);
    let p = write(d.path(), "bom.json", &b);
    let bom = Prior::read(&p).unwrap();
    assert_eq!(bom.training, plain.training);
}
