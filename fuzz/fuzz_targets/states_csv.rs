#![no_main]
use acinonyx_fuzz::{path, run};
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

static SKELETON: OnceLock<acinonyx_model::Skeleton> = OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let sk = SKELETON.get_or_init(|| acinonyx_model::cheetah24("jules"));
    run(data, |data| {
        if let Ok(states) = acinonyx_eval::parse_states_csv(path("states.csv"), data, sk) {
            for q in states.values() {
                assert_eq!(q.len(), sk.n_coords());
                assert!(q
                    .iter()
                    .all(|v| v.is_nan() || v.abs() <= acinonyx_eval::MAX_STATE));
            }
        }
    })
});
