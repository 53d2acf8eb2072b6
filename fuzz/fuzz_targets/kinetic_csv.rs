#![no_main]
use acinonyx_fuzz::{path, run};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let cams = ["cam1".to_string(), "cam2".to_string()];
    if let Ok(rows) = acinonyx_io::parse_kinetic_points(path("meas2d_recovered.csv"), data, &cams) {
        assert!(!rows.is_empty());
        for r in &rows {
            assert!(r.camera < cams.len() && !r.marker.is_empty());
            for p in r.measured.iter().chain(&r.reprojected) {
                assert!(p.iter().all(|v| v.is_finite()), "{r:?}");
            }
        }
    }
}));
