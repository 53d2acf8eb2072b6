//! Stand-alone `prior train` for timing and trying the trainer without the main binary:
//! `cargo run --release -p acinonyx-prior --example prior-train -- --data FILE --out PRIOR`.

use clap::Parser;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: acinonyx_prior::PriorTrainArgs,
}

fn main() -> anyhow::Result<()> {
    acinonyx_prior::run_train(&Cli::parse().args)
}
