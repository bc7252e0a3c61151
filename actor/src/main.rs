//! `actor`: steps pouring environments, evaluates checkpoints, runs scripted baselines.
use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cli;
use cli::{baseline, bench, containment, eval, export, render, run, selfcheck, validate};

/// Steps rapier3d pouring environments (UR5 arm, cup, objects, cameras) and publishes
/// transitions; evaluates checkpoints with the thesis's protocol; runs scripted baselines.
#[derive(Parser)]
#[command(name = "actor", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run as an actor process of a distributed run (started by the supervisor).
    Run(run::RunArgs),
    /// Evaluate a checkpoint: 200 episodes, outliers μ and σ, total and acceptable successes.
    Eval(eval::EvalArgs),
    /// Validate a checkpoint greedily as its run does during training (the run's environment,
    /// its validation episodes).
    Validate(validate::ValidateArgs),
    /// Write a checkpoint's policy as an ONNX model (input `observation` N × width, output
    /// `action` N × 2|3; Double-DQN also `q` and `index`).
    Export(export::ExportArgs),
    /// Run a scripted policy: `stay` pours where the arm starts, `grid` searches pour positions.
    Baseline(baseline::BaselineArgs),
    /// Draw an episode as a PNG strip of side views (one frame every few steps).
    Render(render::RenderArgs),
    /// Measure environment steps per second.
    Bench(bench::BenchArgs),
    /// Measure containment: objects that left the cup other than over its rim, and the deepest
    /// penetration into the cup, per scripted policy.
    Containment(containment::ContainmentArgs),
    /// Check that the physics engine works here: drop an ice cube on a floor.
    Selfcheck,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Run(a) => run::run(a),
        Command::Eval(a) => report(eval::run(a)),
        Command::Validate(a) => report(validate::run(a)),
        Command::Export(a) => report(export::run(a)),
        Command::Baseline(a) => report(baseline::run(a)),
        Command::Bench(a) => report(bench::run(a)),
        Command::Containment(a) => report(containment::run(a)),
        Command::Render(a) => report(render::run(a)),
        Command::Selfcheck => selfcheck::run(),
    }
}

fn report(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
