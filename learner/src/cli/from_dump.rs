//! `learner --from-dump FILE…`: training from MCAP logs and dumps alone.
use std::path::PathBuf;
use std::process::ExitCode;

use super::TrainArgs;

/// `learner --from-dump FILE…`: trains offline and prints the summary as one JSON object.
pub fn run(a: &TrainArgs) -> ExitCode {
    let run = || -> anyhow::Result<pour_learner::offline::OfflineSummary> {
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
            println!(
                "{}",
                serde_json::json!({
                    "transitions": s.transitions, "updates": s.updates,
                    "checkpoint": s.checkpoint.display().to_string(),
                    "critic_loss_recent": s.critic_loss_recent, "wall_s": s.wall_s,
                })
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
