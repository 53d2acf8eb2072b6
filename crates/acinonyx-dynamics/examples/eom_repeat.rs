//! Evaluates one cheetah-24 frame's EOM residual (or residual + Jacobian) many times, for instruction
//! counts (`perf stat -e instructions:u`, `valgrind --tool=cachegrind`) that do not depend on the load.
//! `cargo run --release -p acinonyx-dynamics --example eom_repeat -- {residual|jacobian} {analytic|dual} N`
use acinonyx_dynamics::{Derivatives, Dynamics};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map_or("jacobian", String::as_str);
    let method = match args.get(2).map_or("analytic", String::as_str) {
        "dual" => Derivatives::DualNumbers,
        _ => Derivatives::Analytic,
    };
    let n: usize = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(1000);
    let dy = Dynamics::new(&acinonyx_model::cheetah24("jules"))
        .unwrap()
        .with_derivatives(method);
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
    let dq: Vec<f64> = (0..28).map(|_| 2.0 * r()).collect();
    let ddq: Vec<f64> = (0..28).map(|_| 20.0 * r()).collect();
    let tau: Vec<f64> = (0..22).map(|_| 30.0 * r()).collect();
    let f: Vec<f64> = (0..12).map(|_| 200.0 * r()).collect();
    let t0 = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..n {
        acc += match what {
            "residual" => dy.eom_residual(&q, &dq, &ddq, &tau, &f).unwrap()[0],
            _ => dy.eom_jacobian(&q, &dq, &ddq, &tau, &f).unwrap().d_q[30],
        };
    }
    let dt = t0.elapsed().as_secs_f64() / n as f64;
    println!(
        "{what} {method:?}: {:.1} µs per frame (checksum {acc:.6e})",
        dt * 1e6
    );
}
