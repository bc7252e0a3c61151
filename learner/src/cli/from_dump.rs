//! `learner --from-dump FILE…`: training from MCAP logs and dumps alone.
use std::path::PathBuf;
use std::process::ExitCode;

use super::TrainArgs;

/// `learner --from-dump FILE…`: trains offline and prints the run's summary as one JSON object
/// (the keys of every mode's, `pour_common::RunSummary`, with `transitions` loaded and
/// `critic_loss_recent`).
pub fn run(a: &TrainArgs) -> ExitCode {
    let run = || -> anyhow::Result<pour_common::RunSummary> {
        let config = match &a.config {
            Some(path) => Some(pour_common::RunConfig::load(path)?),
            None => None,
        };
        let updates = a.updates.unwrap_or(10_000);
        if updates == 0 {
            anyhow::bail!("--updates must be at least 1");
        }
        let run_dir = a
            .run_dir
            .clone()
            .unwrap_or_else(|| PathBuf::from("runs/offline"));
        let start = std::time::Instant::now();
        Ok(pour_learner::offline::train(
            &a.from_dump,
            config,
            updates,
            &run_dir,
            |u, loss| {
                eprintln!(
                    "update {u:>7}/{updates}: critic loss {loss:.4} (mean of the last 1000), {:.0} updates/s",
                    u as f64 / start.elapsed().as_secs_f64()
                );
            },
        )?)
    };
    match run() {
        Ok(s) => {
            println!("{}", s.to_json());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
