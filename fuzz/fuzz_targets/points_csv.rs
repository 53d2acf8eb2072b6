#![no_main]
use acinonyx_fuzz::{check_detections, path, run};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    if let Ok(d) = acinonyx_io::parse_points_csv(path("cam1.csv"), data, Some([1920, 1080])) {
        check_detections(&d);
    }
}));
