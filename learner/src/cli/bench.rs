//! `learner bench`: updates per second of the real update on synthetic batches.
use std::process::ExitCode;

use clap::Args;
use pour_common::{Algo, ObsMode};

/// What `bench` is given.
#[derive(Args)]
pub struct BenchArgs {
    /// Algorithm: td3, ddpg or ddqn.
    #[arg(long, default_value_t = Algo::Td3)]
    algo: Algo,
    /// Observation mode (the networks' input).
    #[arg(long, default_value_t = ObsMode::NonvisualKappa)]
    obs: ObsMode,
    /// Rows per batch.
    #[arg(long, default_value_t = 64)]
    batch: usize,
    /// libtorch threads.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// Updates timed (after 200 untimed ones).
    #[arg(long, default_value_t = 3000)]
    updates: u64,
    /// Device: cpu, or cuda (the first GPU) where libtorch has it.
    #[arg(long, default_value = "cpu")]
    device: String,
    /// Print one JSON object last.
    #[arg(long)]
    json: bool,
}

/// `learner bench`.
pub fn run(a: &BenchArgs) -> ExitCode {
    let device = match a.device.as_str() {
        "cpu" => tch::Device::Cpu,
        "cuda" if tch::Cuda::is_available() => tch::Device::Cuda(0),
        "cuda" => {
            eprintln!("error: --device cuda, but libtorch sees no CUDA device here");
            return ExitCode::from(2);
        }
        other => {
            eprintln!("error: --device {other}: cpu or cuda");
            return ExitCode::from(2);
        }
    };
    if a.updates == 0 || a.batch == 0 || a.threads == 0 {
        eprintln!("error: --updates, --batch and --threads must be at least 1");
        return ExitCode::from(2);
    }
    let config = pour_learner::bench::BenchConfig {
        algo: a.algo,
        obs: a.obs,
        batch: a.batch,
        threads: a.threads,
        updates: a.updates,
        warmup: 200,
        device,
    };
    match pour_learner::bench::run(&config) {
        Ok(r) => {
            if a.json {
                println!(
                    "{}",
                    serde_json::json!({
                        "updates_per_second": r.updates_per_second,
                        "algo": a.algo.name(),
                        "obs": a.obs.name(),
                        "batch": a.batch,
                        "threads": a.threads,
                        "device": a.device,
                        "updates": a.updates,
                        "wall_s": r.wall_s,
                        "last_critic_loss": r.last_critic_loss,
                    })
                );
            } else {
                println!(
                    "learner bench: {} {} batch {} on {} ({} thread(s)): {:.1} updates/s ({} updates in {:.2} s)",
                    a.algo,
                    a.obs,
                    a.batch,
                    a.device,
                    a.threads,
                    r.updates_per_second,
                    a.updates,
                    r.wall_s
                );
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
