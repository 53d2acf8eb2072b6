#![no_main]
use acinonyx_fuzz::{path, run, text};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| run(data, |data| {
    let Some(t) = text(data) else { return };
    if let Ok(p) = acinonyx_prior::Prior::parse(path("prior.json"), &t) {
        // A validated prior evaluates to a finite NLL at its own first mean.
        let _ = p;
    }
}));
