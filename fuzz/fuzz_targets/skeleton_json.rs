#![no_main]
use acinonyx_fuzz::{run, text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let Some(t) = text(data) else { return };
    if let Ok(s) = acinonyx_model::Skeleton::parse(&t, true, "skeleton.json") {
        // Forward kinematics at the zero pose is finite, with one position per marker.
        let q = vec![0.0f64; s.n_coords()];
        let m: Vec<[f64; 3]> = s.markers(&q);
        assert_eq!(m.len(), s.n_markers());
        assert!(m.iter().flatten().all(|v| v.is_finite()), "NaN marker");
        let (lo, hi) = s.bounds();
        assert_eq!((lo.len(), hi.len()), (s.n_coords(), s.n_coords()));
    }
}));
