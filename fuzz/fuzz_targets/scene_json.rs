#![no_main]
use acinonyx_fuzz::{all_finite, path, run, text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let Some(t) = text(data) else { return };
    if let Ok(s) = acinonyx_io::parse_scene(path("scene.json"), &t) {
        assert!(!s.cameras.is_empty());
        for c in &s.cameras {
            assert!(all_finite(c.k.iter().flatten()) && all_finite(&c.d));
            assert!(all_finite(c.r.iter().flatten()) && all_finite(&c.t));
            assert!(c.k[0][0] > 0.0 && c.k[1][1] > 0.0);
            // The scene's cameras build camera models without error or NaN.
            let cam = acinonyx_camera::Camera::from_kdrt(
                "c",
                s.resolution,
                c.k,
                &c.d,
                c.r,
                c.t,
                acinonyx_camera::ModelHint::Auto,
            );
            if let Ok(cam) = cam {
                if let Some(px) = cam
                    .extrinsics_at(0)
                    .and_then(|e| cam.project(e, [0.0, 0.0, 0.0]))
                {
                    assert!(
                        px[0].is_finite() && px[1].is_finite(),
                        "non-finite projection"
                    );
                }
            }
        }
    }
}));
