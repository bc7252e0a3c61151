//! `replay inspect`: what an MCAP log or dump holds.
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

/// What `inspect` is given.
#[derive(Args)]
pub struct InspectArgs {
    /// The file to inspect.
    file: PathBuf,
    /// Print one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

/// `replay inspect`: what the file holds, as lines or one JSON object.
pub fn run(a: InspectArgs) -> ExitCode {
    let InspectArgs { file, json } = a;
    let i = match pour_replay::log::inspect(&file) {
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
