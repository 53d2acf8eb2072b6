//! Speed of one frame's EOM residual and its exact Jacobian on cheetah-24 (28 coordinates, 22 torque DOF,
//! 4 feet), with the default analytic derivatives and with the whole forward kinematics in dual numbers.
//! `cargo bench -p acinonyx-dynamics --bench eom`
use acinonyx_dynamics::{Derivatives, Dynamics};
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;

/// q, q̇, q̈, τ, foot forces.
type State = (Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);

fn state() -> State {
    let mut s = 0x2545F4914F6CDD1Du64;
    let mut r = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
    };
    let q: Vec<f64> = (0..28)
        .map(|i| match i {
            0..=2 => r(),
            5 => 3.0 + 0.3 * r(),
            _ => 0.4 * r(),
        })
        .collect();
    let dq = (0..28).map(|_| 2.0 * r()).collect();
    let ddq = (0..28).map(|_| 20.0 * r()).collect();
    let tau = (0..22).map(|_| 30.0 * r()).collect();
    let f = (0..12).map(|_| 200.0 * r()).collect();
    (q, dq, ddq, tau, f)
}

fn bench(c: &mut Criterion) {
    let dy = Dynamics::new(&acinonyx_model::cheetah24("jules")).unwrap();
    let (q, dq, ddq, tau, f) = state();
    c.bench_function("cheetah24/eom_residual", |b| {
        b.iter(|| black_box(dy.eom_residual(black_box(&q), &dq, &ddq, &tau, &f).unwrap()))
    });
    c.bench_function("cheetah24/eom_jacobian", |b| {
        b.iter(|| black_box(dy.eom_jacobian(black_box(&q), &dq, &ddq, &tau, &f).unwrap()))
    });
    let du = Dynamics::new(&acinonyx_model::cheetah24("jules"))
        .unwrap()
        .with_derivatives(Derivatives::DualNumbers);
    c.bench_function("cheetah24/eom_residual/dual_numbers", |b| {
        b.iter(|| black_box(du.eom_residual(black_box(&q), &dq, &ddq, &tau, &f).unwrap()))
    });
    c.bench_function("cheetah24/eom_jacobian/dual_numbers", |b| {
        b.iter(|| black_box(du.eom_jacobian(black_box(&q), &dq, &ddq, &tau, &f).unwrap()))
    });
    c.bench_function("cheetah24/mass_matrix", |b| {
        b.iter(|| black_box(dy.mass_matrix(black_box(&q)).unwrap()))
    });
    c.bench_function("cheetah24/inverse_dynamics", |b| {
        b.iter(|| black_box(dy.inverse_dynamics(black_box(&q), &dq, &ddq).unwrap()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
