//! Bad estimates and states files: errors name the file and the physical line; an estimate with no position
//! at all is an error, not a report of null metrics.

use acinonyx_eval::{read_positions_csv, read_states_csv};
use std::path::{Path, PathBuf};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[track_caller]
fn err<T: std::fmt::Debug>(r: acinonyx_eval::Result<T>, want: &[&str]) {
    let m = r.expect_err("expected an error").to_string();
    for w in want {
        assert!(m.contains(w), "`{m}` lacks `{w}`");
    }
}

#[test]
fn an_estimate_whose_positions_are_all_blank_is_an_error() {
    let d = tempfile::TempDir::new().unwrap();
    let p = write(
        d.path(),
        "positions.csv",
        "frame,marker,x,y,z\n0,nose,,,\n1,nose,,,\n0,tail,,,\n",
    );
    err(
        read_positions_csv(&p),
        &["positions.csv", "no marker position"],
    );
}

#[test]
fn positions_errors_are_on_physical_lines() {
    let d = tempfile::TempDir::new().unwrap();
    let text = "frame,marker,x,y,z\r\n0,nose,1,2,3\r\n\r\n1,nose,1,2,q\r\n";
    let p = write(d.path(), "positions.csv", text);
    err(read_positions_csv(&p), &["positions.csv", "line 4", "z"]);
    let text = "\u{feff}frame,marker,x,y,z\r\n0,nose,1,2,3\r\n1,nose,1e155,2,3\r\n";
    let p = write(d.path(), "huge.csv", text);
    err(read_positions_csv(&p), &["huge.csv", "line 3", "1e155"]);
    let p = write(d.path(), "short.csv", "frame,marker,x,y,z\n0,nose,1,2\n");
    err(read_positions_csv(&p), &["short.csv", "line 2", "fields"]);
    let p = write(d.path(), "neg.csv", "frame,marker,x,y,z\n-4,nose,1,2,3\n");
    err(read_positions_csv(&p), &["neg.csv", "line 2", "negative"]);
}

#[test]
fn states_values_beyond_physical_sense_name_file_and_line() {
    let d = tempfile::TempDir::new().unwrap();
    let sk = acinonyx_model::cheetah24("jules");
    let names = sk.coord_names();
    let row = |f: i64, v: &str| {
        let mut cells = vec![f.to_string()];
        cells.extend(names.iter().enumerate().map(|(i, _)| {
            if i == 3 {
                v.to_string()
            } else {
                "0.1".into()
            }
        }));
        cells.join(",")
    };
    let text = [
        format!("frame,{}", names.join(",")),
        row(0, "0.2"),
        row(1, "1e308"),
    ]
    .join("\r\n");
    let p = write(d.path(), "states.csv", &text);
    err(read_states_csv(&p, &sk), &["states.csv", "line 3", "1e308"]);
    let text = [
        format!("frame,{}", names.join(",")),
        row(0, "0.2"),
        row(0, "0.3"),
    ]
    .join("\r\n");
    let p = write(d.path(), "dup.csv", &text);
    err(
        read_states_csv(&p, &sk),
        &["dup.csv", "line 3", "also on line 2"],
    );
}

#[test]
fn a_paper_json_start_frame_near_i64_max_is_an_error_without_wrapping() {
    let d = tempfile::TempDir::new().unwrap();
    let pos = vec![vec![[0.0f64; 3]; 24]; 3];
    let j = serde_json::json!({"start_frame": i64::MAX - 1, "fps": 90.0, "positions": pos});
    let p = write(d.path(), "gt.json", &j.to_string());
    err(
        acinonyx_eval::read_paper_json(&p, &Default::default()),
        &["gt.json", "start_frame", &(i64::MAX - 1).to_string()],
    );
}
