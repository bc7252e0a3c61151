//! `replay bench`: insert and sample rates at full capacity.
use std::process::ExitCode;

use clap::Args;

/// What `bench` is given.
#[derive(Args)]
pub struct BenchArgs {
    /// Buffer capacity.
    #[arg(long, default_value_t = 1_000_000)]
    capacity: usize,
    /// Observation mode (sets the transition size).
    #[arg(long, default_value_t = pour_common::ObsMode::NonvisualKappa)]
    obs: pour_common::ObsMode,
    /// Batches to sample.
    #[arg(long, default_value_t = 20_000)]
    batches: usize,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// `replay bench`: uniform and prioritized buffers at full capacity.
pub fn run(a: BenchArgs) -> ExitCode {
    let BenchArgs {
        capacity,
        obs,
        batches,
        json,
    } = a;
    let d = obs.layout().dim();
    let a = obs.action_dim();
    let mut rows = Vec::new();
    for prioritized in [false, true] {
        match pour_replay::bench::measure(capacity, d, a, prioritized, batches, 64) {
            Ok(r) => rows.push((prioritized, r)),
            Err(e) => {
                eprintln!("replay bench: error: {e}");
                return ExitCode::FAILURE;
            }
        }
    }
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|(p, r)| {
                serde_json::json!({"prioritized": p, "capacity": capacity, "obs": obs.name(),
                    "inserts_per_s": r.inserts_per_s, "batches_per_s": r.batches_per_s,
                    "priority_updates_per_s": r.priority_updates_per_s, "bytes": r.bytes})
            })
            .collect();
        println!("{}", serde_json::json!({"replay": v}));
    } else {
        println!(
            "capacity {capacity}, {obs} transitions ({d} + {d} observation values, {a} action values), batches of 64"
        );
        println!(
            "| buffer | inserts/s | batches/s | priority updates/s | memory MB |\n|---|---|---|---|---|"
        );
        for (p, r) in rows {
            println!(
                "| {} | {:.0} | {:.0} | {} | {:.0} |",
                if p { "prioritized" } else { "uniform" },
                r.inserts_per_s,
                r.batches_per_s,
                if p {
                    format!("{:.0}", r.priority_updates_per_s)
                } else {
                    "–".into()
                },
                r.bytes as f64 / 1e6
            );
        }
    }
    ExitCode::SUCCESS
}
