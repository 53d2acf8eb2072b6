//! `acinonyx evaluate` without the binary: `cargo run -p acinonyx-eval --example evaluate -- --reference … --estimate …`.

use clap::Parser;

/// Compare an estimate with a reference (same arguments as `acinonyx evaluate`).
#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: acinonyx_eval::EvaluateArgs,
}

fn main() -> anyhow::Result<()> {
    acinonyx_eval::run_evaluate(&Cli::parse().args)
}
