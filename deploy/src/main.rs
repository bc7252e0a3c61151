//! `supervisor`: starts, watches, restarts and stops the processes of a pour run.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
use cli::{
    amount_plot, bench_learning, bench_scaling, bench_transport, bridge, curves, dump, join, keys,
    profiles, resources, selfcheck, start, status, stop,
};

/// Starts a pour run (replay, learner and N actors over iceoryx2 shared memory), shows its
/// progress, restarts crashed processes and shuts the run down in order.
#[derive(Parser)]
#[command(name = "supervisor", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start a run: the README's main job is `supervisor start --actors 8`.
    Start(start::StartArgs),
    /// Join a run started elsewhere with `supervisor start --listen tls/ADDR:PORT --tls DIR`:
    /// run N actors on this host, bridged to the main host over zenoh, until it stops.
    Join(join::JoinArgs),
    /// Make the certificates of a multi-host run over mutual TLS: the run's authority and one
    /// folder per host (`--tls` of `start --listen` and `join`).
    Keys(keys::KeysArgs),
    /// The bridge processes of a multi-host run (started by the supervisors).
    #[command(subcommand, hide = true)]
    Bridge(bridge::BridgeCommand),
    /// Show a running run's progress.
    Status(status::StatusArgs),
    /// Write a running run's replay contents to `<run-dir>/dumps/` (the MCAP format).
    Dump(cli::RunDir),
    /// Stop a running run in order (actors, then learner checkpoint, then replay flush).
    Stop(cli::RunDir),
    /// The learning benchmark: train the agents (serial), evaluate each on the testing
    /// setting, print the thesis-style table (median and best seed).
    BenchLearning(bench_learning::BenchLearningArgs),
    /// The end-to-end benchmark: env steps/s and updates/s of distributed runs with 1, 2, 4, 8
    /// actors, with the rate limiter on (the learner bounds the env rate) and off.
    BenchScaling(bench_scaling::BenchScalingArgs),
    /// The transport benchmark: transitions over iceoryx2 between two processes against an
    /// in-process crossbeam channel, throughput (saturated) and latency p50/p99 (paced).
    BenchTransport(bench_transport::BenchTransportArgs),
    /// Draw learning curves (training and validation outliers and reward per episode) of one
    /// or more runs into a PNG.
    Curves(curves::CurvesArgs),
    /// Draw pour profiles (θ, ω and the objects in the cup against simulated time) of
    /// `actor eval --trace` files into a PNG.
    Profiles(profiles::ProfilesArgs),
    /// Draw the amount task's error (objects in the box − R) against the request R, per object
    /// size, of `actor eval --json` outputs into a PNG.
    AmountPlot(amount_plot::AmountPlotArgs),
    /// A run's memory over time (sampled every 10 s): each process's growth after a warm-up
    /// and `resources.png`.
    Resources(resources::ResourcesArgs),
    /// Check that everything a run needs works on this machine: libtorch (learner), rapier3d
    /// (actor), MCAP (replay) and iceoryx2 shared memory between two processes.
    Selfcheck(selfcheck::SelfcheckArgs),
}

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Start(a) if !a.serial => return start::distributed(&a),
        Command::Start(a) => start::serial(&a),
        Command::Join(a) => return join::run(&a),
        Command::Bridge(c) => return bridge::run(c),
        Command::Keys(a) => keys::run(a).map(|()| true),
        Command::Status(a) => status::run(a),
        Command::Stop(a) => stop::run(a),
        Command::Dump(a) => dump::run(a),
        Command::BenchLearning(a) => bench_learning::run(a),
        Command::BenchScaling(a) => bench_scaling::run(a),
        Command::BenchTransport(a) => bench_transport::run(a),
        Command::Selfcheck(a) => selfcheck::run(a),
        Command::Curves(a) => curves::run(a),
        Command::Profiles(a) => profiles::run(a),
        Command::AmountPlot(a) => amount_plot::run(a),
        Command::Resources(a) => resources::run(a),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
