#![no_main]
use acinonyx_fuzz::{run, text};
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let Some(t) = text(data) else { return };
    let units = acinonyx_io::CalibrationUnits::Mm;
    if let Ok(scene) = acinonyx_io::parse_calibration(Path::new("fuzz.toml"), &t, units) {
        for c in &scene.cameras {
            let hint = match c.fisheye {
                Some(true) => acinonyx_camera::ModelHint::Fisheye,
                _ => acinonyx_camera::ModelHint::Pinhole,
            };
            let cam = acinonyx_camera::Camera::from_kdrt("c", c.resolution, c.k, &c.d, c.r, c.t, hint);
            if let Some(px) = cam
                .ok()
                .and_then(|cam| cam.extrinsics_at(0).and_then(|e| cam.project(e, [0.0, 0.0, 5.0])))
            {
                assert!(
                    px[0].is_finite() && px[1].is_finite(),
                    "non-finite projection"
                );
            }
        }
    }
}));
