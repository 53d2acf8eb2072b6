#![no_main]
use acinonyx_fuzz::{path, run, text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let Some(t) = text(data) else { return };
    if let Ok(m) = acinonyx_io::parse_metadata(path("metadata.json"), &t) {
        assert!(m.fps.is_none_or(|f| f.is_finite() && f > 0.0));
        assert!(m.ground_plane_height.is_none_or(f64::is_finite));
        if let Some((s, e)) = m.frame_range() {
            assert!(0 <= s && s <= e);
        }
    }
}));
