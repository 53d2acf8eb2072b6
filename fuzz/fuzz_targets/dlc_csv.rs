#![no_main]
use acinonyx_fuzz::{check_detections, path, run};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    if let Ok(d) = acinonyx_io::parse_dlc_csv(path("cam1.csv"), data, None) {
        check_detections(&d);
    }
}));
