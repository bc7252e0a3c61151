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
    /// Instead: the transition log's rate in DIR with `log.fsync` off and on, in alternating
    /// rounds of the same run (flushes every 1 s, the default, and every 10 ms).
    #[arg(long, value_name = "DIR")]
    log: Option<std::path::PathBuf>,
    /// Transitions per round of `--log`.
    #[arg(long, default_value_t = 100_000)]
    transitions: usize,
}

/// `replay bench`: uniform and prioritized buffers at full capacity.
pub fn run(a: BenchArgs) -> ExitCode {
    let BenchArgs {
        capacity,
        obs,
        batches,
        json,
        log,
        transitions,
    } = a;
    let d = obs.layout().dim();
    let a = obs.action_dim();
    if let Some(dir) = log {
        return log_bench(&dir, d, a, transitions, obs);
    }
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

/// `replay bench --log DIR`: fsync off against on, 3 alternating rounds each per flush interval.
fn log_bench(
    dir: &std::path::Path,
    d: usize,
    a: usize,
    n: usize,
    obs: pour_common::ObsMode,
) -> ExitCode {
    let mut rows = Vec::new();
    for flush in [1.0, 0.01] {
        let (mut off, mut on) = (Vec::new(), Vec::new());
        for _ in 0..3 {
            for fsync in [false, true] {
                match pour_replay::bench::log_rate(dir, d, a, n, fsync, flush) {
                    Ok(r) => {
                        if fsync {
                            on.push(r)
                        } else {
                            off.push(r)
                        }
                    }
                    Err(e) => {
                        eprintln!("replay bench: error: {e}");
                        return ExitCode::FAILURE;
                    }
                }
            }
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let (off, on) = (median(&mut off), median(&mut on));
        eprintln!(
            "{obs} log, flush every {flush} s: fsync off {off:.0}, on {on:.0} transitions/s (ratio {:.3})",
            on / off
        );
        rows.push(
            serde_json::json!({"flush_every_s": flush, "fsync_off_per_s": off,
            "fsync_on_per_s": on, "ratio": on / off, "transitions": n, "obs": obs.name()}),
        );
    }
    println!("{}", serde_json::json!({"log": rows}));
    ExitCode::SUCCESS
}
