#![no_main]
use acinonyx_fuzz::{run, text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let Some(t) = text(data) else { return };
    let hint = acinonyx_camera::ModelHint::Pinhole;
    if let Ok(cams) = acinonyx_camera::anipose::read_calibration_toml(&t, 0.001, hint) {
        for c in &cams {
            if let Some(px) = c
                .extrinsics_at(0)
                .and_then(|e| c.project(e, [0.0, 0.0, 5.0]))
            {
                assert!(
                    px[0].is_finite() && px[1].is_finite(),
                    "non-finite projection"
                );
            }
        }
    }
}));
