//! `replay`: the replay service (buffer, priorities, rate limiter, MCAP log) and its tools.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use pour_common::cli::{exit_status, verdict};

/// Holds the replay buffer (uniform or prioritized, with a rate limiter), logs every transition
/// to MCAP, serves batches to the learner; inspects logs and dumps.
#[derive(Parser)]
#[command(name = "replay", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run as the replay service of a distributed run (started by the supervisor).
    Run {
        /// The run directory (config, logs).
        #[arg(long)]
        run_dir: PathBuf,
        /// The run's iceoryx2 prefix (the supervisor's).
        #[arg(long)]
        prefix: String,
    },
    /// Print what an MCAP log or dump holds.
    Inspect {
        /// The file to inspect.
        file: PathBuf,
        /// Print one JSON object on the last line.
        #[arg(long)]
        json: bool,
    },
    /// Rewrite the readable part of a cut-off log (a crashed writer) as a valid file.
    Recover {
        /// The cut-off file.
        src: PathBuf,
        /// The file to write.
        dst: PathBuf,
    },
    /// Measure insert and sample rates at full capacity (uniform and prioritized).
    Bench {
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
    },
    /// Check that MCAP files are written and read back whole here.
    Selfcheck,
}

fn main() -> ExitCode {
    match Cli::parse().command {
        Command::Run { run_dir, prefix } => run(&run_dir, &prefix),
        Command::Inspect { file, json } => inspect(&file, json),
        Command::Recover { src, dst } => match pour_replay::log::recover(&src, &dst) {
            Ok((t, e)) => {
                println!(
                    "{}: {t} transitions and {e} episodes recovered into {}",
                    src.display(),
                    dst.display()
                );
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("error: {e}");
                ExitCode::FAILURE
            }
        },
        Command::Bench {
            capacity,
            obs,
            batches,
            json,
        } => bench(capacity, obs, batches, json),
        Command::Selfcheck => selfcheck(),
    }
}

fn run(run_dir: &std::path::Path, prefix: &str) -> ExitCode {
    let result = pour_common::iox::RunPrefix::new(prefix)
        .map_err(|e| e.to_string())
        .and_then(|p| pour_replay::service::serve(run_dir, &p).map_err(|e| e.to_string()));
    match result {
        Ok(c) => {
            eprintln!(
                "replay: stopped; {} transitions received ({} refused, {} missing from actor streams), {} prefilled, {} batches served, {} priority updates ({} refused); {} logged ({} not logged); dump {}",
                c.received,
                c.refused,
                c.gaps,
                c.prefilled,
                c.batches,
                c.priority_updates,
                c.priorities_refused,
                c.logged,
                c.log_dropped,
                c.dump
                    .as_ref()
                    .map_or("none".into(), |p| p.display().to_string())
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("replay: error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn bench(capacity: usize, obs: pour_common::ObsMode, batches: usize, json: bool) -> ExitCode {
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

fn inspect(file: &std::path::Path, json: bool) -> ExitCode {
    let i = match pour_replay::log::inspect(file) {
        Ok(i) => i,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    let span_s = i.time_span.map(|(a, b)| (b - a) as f64 / 1e9);
    if json {
        println!(
            "{}",
            serde_json::json!({
                "file": file.display().to_string(),
                "kind": i.meta.kind,
                "transitions": i.transitions,
                "episodes": i.episodes,
                "actors": i.actors,
                "obs_mode": i.meta.obs_mode,
                "algo": i.meta.algo,
                "obs_dim": i.meta.obs_dim,
                "action_dim": i.meta.action_dim,
                "policy_version_min": i.policy_versions.map(|v| v.0),
                "policy_version_max": i.policy_versions.map(|v| v.1),
                "mean_outliers": i.outliers.map(|o| o.0),
                "std_outliers": i.outliers.map(|o| o.1),
                "terminated": i.terminated,
                "truncated": i.truncated,
                "start_ns": i.time_span.map(|t| t.0),
                "end_ns": i.time_span.map(|t| t.1),
                "span_s": span_s,
                "cut_off": i.cut_off,
            })
        );
    } else {
        println!(
            "{} ({}{})",
            file.display(),
            i.meta.kind,
            if i.cut_off {
                ", cut off: `replay recover` makes a valid file"
            } else {
                ""
            }
        );
        println!(
            "  transitions    {} ({} terminated, {} truncated)",
            i.transitions, i.terminated, i.truncated
        );
        println!("  episodes       {}", i.episodes);
        println!("  actors         {:?}", i.actors);
        println!(
            "  observations   {} ({} values), {} actions of width {}",
            i.meta.obs_mode, i.meta.obs_dim, i.meta.algo, i.meta.action_dim
        );
        if let Some((a, b)) = i.policy_versions {
            println!("  policy         versions {a} to {b}");
        }
        if let Some((m, s)) = i.outliers {
            println!("  outliers       {m:.2} ± {s:.2} per episode");
        }
        if let Some(s) = span_s {
            println!("  time span      {s:.1} s");
        }
    }
    ExitCode::SUCCESS
}

fn selfcheck() -> ExitCode {
    let path = std::env::temp_dir().join(format!("pour-selfcheck-{}.mcap", std::process::id()));
    let result = pour_replay::selfcheck::round_trip(&path, 3_000);
    std::fs::remove_file(&path).ok();
    match result {
        Ok(r) => {
            let ok =
                r.read == r.written && r.identical == r.written && r.summary_messages == r.written;
            println!(
                "mcap: {} messages in {} zstd chunks written, {} read back identical: {}",
                r.written,
                r.zstd_chunks,
                r.identical,
                verdict(ok)
            );
            exit_status(ok)
        }
        Err(e) => {
            eprintln!("mcap: FAILED: {e}");
            ExitCode::FAILURE
        }
    }
}
