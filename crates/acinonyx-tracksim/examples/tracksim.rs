//! Stand-alone driver for the simulator (the `acinonyx` binary exposes the same as `track-sim` /
//! `track-sweep`): `cargo run --release -p acinonyx-tracksim --example tracksim -- sim --out DIR ...`.
use clap::{Parser, Subcommand};

#[derive(Parser)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// One closed-loop run.
    Sim(acinonyx_tracksim::TrackSimArgs),
    /// The results table.
    Sweep(acinonyx_tracksim::TrackSweepArgs),
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().cmd {
        Cmd::Sim(a) => acinonyx_tracksim::run(&a),
        Cmd::Sweep(a) => acinonyx_tracksim::run_sweep(&a),
    }
}
