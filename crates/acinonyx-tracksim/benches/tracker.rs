//! Speed: one tracker step (EKF + controller) and a 10-minute closed-loop simulation.
//! `cargo bench -p acinonyx-tracksim --bench tracker`
use acinonyx_track::{PseudoObs, StepInput, Tracker, TrackerConfig, F_WEBCAM_PX};
use acinonyx_tracksim::{build_config, sim::simulate, ModelArgs, OpticsArg, PseudoArg};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

fn step_bench(c: &mut Criterion) {
    for (name, cfg) in [
        (
            "tracker_step/paper",
            TrackerConfig::paper(F_WEBCAM_PX, PseudoObs::Firmware),
        ),
        (
            "tracker_step/best",
            TrackerConfig::best(F_WEBCAM_PX, 0.1, 19.5),
        ),
    ] {
        let mut t = Tracker::new(cfg);
        let mut k = 0u64;
        c.bench_function(name, |b| {
            b.iter(|| {
                k += 1;
                // A detection every 5th step (10 Hz at 50 Hz), a slowly moving subject.
                let boxes = [-((k % 200) as f64)];
                let det = k % 5 == 0;
                let out = t.step(StepInput {
                    theta_enc: black_box(0.001 * (k % 100) as f64),
                    theta_dot: black_box(0.01),
                    boxes: det.then_some(&boxes[..]),
                    message_age: None,
                });
                if k % 1000 == 0 {
                    t = Tracker::new(cfg);
                }
                black_box(out)
            })
        });
    }
}

fn sim_bench(c: &mut Criterion) {
    let m = ModelArgs {
        plant_gain: 19.5,
        friction_viscous: 0.0,
        friction_coulomb: 0.0,
        current_tau_ms: 0.0,
        pseudo: PseudoArg::Firmware,
        optics: OpticsArg::Webcam,
        jitter_ms: 10.0,
        false_positive_rate: 0.02,
        noise_px: 5.0,
        fps: 60.0,
        best_pole: acinonyx_track::tracker::BEST_POLE,
        best_q_phi: acinonyx_track::tracker::BEST_Q_PHI,
        unstamped_arrivals: false,
        duration: Some(600.0),
    };
    let cfg = build_config(
        "human-5ms-6m",
        acinonyx_track::ControllerMode::Best,
        100.0,
        0.3,
        1,
        &m,
        false,
    )
    .expect("valid config");
    let mut g = c.benchmark_group("sim");
    g.sample_size(10);
    g.bench_function("10min_human_best", |b| {
        b.iter(|| black_box(simulate(&cfg).frames.len()))
    });
    g.finish();
}

criterion_group!(benches, step_bench, sim_bench);
criterion_main!(benches);
