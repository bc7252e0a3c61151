//! `fuzz`: feeds mutated inputs to every reader of pour and prints a JSON summary last
//! (`executions`, `failures`, `hangs`, `slowest_ms`, per target). Exits 1 if any input made a
//! reader panic or hang; such inputs are written to `--out`. `--replay DIR` runs saved inputs
//! again (regression check). `make fuzz` runs it with 10⁶ executions.
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;

/// Mutation fuzzing of pour's readers (logs, dumps, checkpoints, configs, wire records).
#[derive(Parser)]
struct Args {
    /// Executions in all (spread over the targets in turn).
    #[arg(long, default_value_t = 1_000_000)]
    iterations: u64,
    /// Seed of the mutations (a run is reproducible from it).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// An execution that uses more CPU time than this (ms) counts as a hang.
    #[arg(long, default_value_t = 2000)]
    hang_ms: u64,
    /// Where inputs that failed are written.
    #[arg(long, default_value = "target/fuzz-failures")]
    out: PathBuf,
    /// Only these targets (comma-separated names).
    #[arg(long, value_delimiter = ',')]
    targets: Option<Vec<String>>,
    /// Run the inputs saved in this folder again instead of fuzzing.
    #[arg(long)]
    replay: Option<PathBuf>,
}

fn main() -> ExitCode {
    match run() {
        Ok(ok) => {
            if ok {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run() -> anyhow::Result<bool> {
    let a = Args::parse();
    tch::set_num_threads(1);
    let work = tempfile::tempdir().context("a scratch folder")?;
    let mut targets = pour_fuzz::all_targets(work.path()).context("making the seed inputs")?;
    if let Some(only) = &a.targets {
        let known: Vec<&str> = targets.iter().map(|t| t.name()).collect();
        if let Some(bad) = only.iter().find(|n| !known.contains(&n.as_str())) {
            anyhow::bail!("no target {bad}; targets: {}", known.join(", "));
        }
        targets.retain(|t| only.iter().any(|n| n == t.name()));
    }
    if let Some(dir) = &a.replay {
        let still = pour_fuzz::replay_failures(dir, &mut targets);
        println!(
            "{}",
            serde_json::json!({"replayed_from": dir, "still_failing": still})
        );
        return Ok(still.is_empty());
    }
    let start = Instant::now();
    let total = a.iterations;
    let runner = pour_fuzz::Runner {
        iterations: total,
        seed: a.seed,
        hang: Duration::from_millis(a.hang_ms),
        out: Some(a.out.clone()),
        progress: Some(Box::new(move |r: &pour_fuzz::Report| {
            let s = start.elapsed().as_secs_f64();
            eprintln!(
                "fuzz: {} of {total} executions ({:.0}/s), {} failures, {} hangs, slowest {:.1} ms",
                r.executions,
                r.executions as f64 / s,
                r.failures,
                r.hangs,
                r.slowest_ms
            );
        })),
    };
    let report = runner.run(&mut targets);
    let mut v = report.to_json();
    v["wall_s"] = start.elapsed().as_secs_f64().into();
    v["seed"] = a.seed.into();
    println!("{v}");
    Ok(report.failures == 0 && report.hangs == 0)
}
