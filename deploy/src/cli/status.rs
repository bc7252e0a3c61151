//! `supervisor status`: a running run's progress.
use anyhow::Result;
use clap::Args;

use super::RunDir;

/// What `status` is given.
#[derive(Args)]
pub struct StatusArgs {
    #[command(flatten)]
    run_dir: RunDir,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// `supervisor status`.
pub fn run(a: StatusArgs) -> Result<bool> {
    let dir = a.run_dir.required()?;
    let v = pour_deploy::runtime::status(&dir)?;
    if a.json {
        println!("{v}");
    } else {
        println!(
            "{}: {} | episodes {} | env steps {} | updates {} | transitions {} published, {} received, {} dropped, {} | policy v{} | restarts {} actors, {} learner, {} replay | recent outliers {}{}",
            dir.display(),
            if v["running"].as_bool() == Some(true) {
                "running"
            } else {
                "not running"
            },
            v["episodes"],
            v["env_steps"],
            v["updates"],
            v["transitions_published"],
            v["transitions_received"],
            v["transitions_dropped"],
            lost(&v["transitions_lost"]),
            v["policy_version"],
            v["actor_restarts"],
            v["learner_restarts"],
            v["replay_restarts"],
            v["mean_outliers_recent"],
            match v["learning_stalled_s"].as_f64() {
                Some(s) => format!(" | WARNING: learning stalled for {s:.0} s"),
                None => String::new(),
            }
        );
        if let Some(n) = v["bridge_refusals"]["tls_handshakes"]
            .as_u64()
            .filter(|n| *n > 0)
        {
            println!("  bridge hub: {n} TLS connections refused (not a host of this run)");
        }
        // A multi-host run: one line per host.
        for h in v["hosts"].as_array().into_iter().flatten() {
            println!(
                "  host {} ({}): {} actors | episodes {} | transitions {} published, {} received, {} dropped, {}, {} duplicates | policy lag {} versions | {} actor restarts",
                h["host"],
                h["name"].as_str().unwrap_or("?"),
                h["actors"],
                h["episodes"],
                h["transitions_published"],
                h["transitions_received"],
                h["transitions_dropped"],
                lost(&h["transitions_lost"]),
                h["transitions_duplicate"],
                h["policy_lag"],
                h["actor_restarts"]
            );
        }
    }
    Ok(true)
}

/// "N lost", or, while a run is live (the count is `null`: the lost are known when every
/// process has said what it sent), that it is counted at the end.
fn lost(count: &serde_json::Value) -> String {
    if count.is_null() {
        "lost counted at the end".to_owned()
    } else {
        format!("{count} lost")
    }
}
