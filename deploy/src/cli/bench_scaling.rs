//! `supervisor bench-scaling`: env steps/s and updates/s of distributed runs by actor count.
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;

/// What `bench-scaling` is given.
#[derive(Args)]
pub struct BenchScalingArgs {
    /// Actor counts, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4,8")]
    actors: Vec<u32>,
    /// Seconds per run.
    #[arg(long, default_value_t = 60.0)]
    duration: f64,
    /// Output directory (one run directory per measurement).
    #[arg(long, default_value = "runs/bench-scaling")]
    out: PathBuf,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// `supervisor bench-scaling`.
pub fn run(a: BenchScalingArgs) -> Result<bool> {
    bench_scaling(&a.actors, a.duration, &a.out, a.json)
}

/// `supervisor bench-scaling`.
fn bench_scaling(actors: &[u32], duration: f64, out: &Path, json: bool) -> Result<bool> {
    use pour_common::RunConfig;
    use pour_deploy::runtime::{StartOptions, start};
    if !(duration.is_finite() && duration > 0.0) {
        bail!("--duration must be positive seconds");
    }
    let exe = std::env::current_exe()?;
    let mut rows = Vec::new();
    for limiter in [true, false] {
        for &n in actors {
            let mut config = RunConfig::default();
            config.limiter.enabled = limiter;
            let run_dir = out.join(format!(
                "actors{n}-limiter-{}",
                if limiter { "on" } else { "off" }
            ));
            let _ = std::fs::remove_dir_all(&run_dir);
            let o = start(&StartOptions {
                config,
                run_dir,
                actors: n,
                episodes: None,
                duration: Some(Duration::from_secs_f64(duration)),
                bin_dir: exe.parent().context("no folder")?.to_owned(),
                max_crashes: 5,
                progress: false,
                hosts: Default::default(),
                resumed_from: None,
            })?;
            let f = &o.figures;
            eprintln!(
                "actors {n}, limiter {}: {:.1} env steps/s, {:.1} updates/s over {:.0} s",
                if limiter { "on" } else { "off" },
                f.env_steps as f64 / o.wall_s,
                f.updates as f64 / o.wall_s,
                o.wall_s
            );
            rows.push((
                limiter,
                n,
                f.env_steps as f64 / o.wall_s,
                f.updates as f64 / o.wall_s,
                f.transitions_dropped,
            ));
        }
    }
    let base = |limiter: bool| {
        rows.iter()
            .find(|r| r.0 == limiter && r.1 == actors[0])
            .map_or(1.0, |r| r.2)
    };
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| serde_json::json!({"limiter": r.0, "actors": r.1, "env_steps_per_s": r.2, "updates_per_s": r.3, "transitions_dropped": r.4, "env_speedup": r.2 / base(r.0)}))
            .collect();
        println!("{}", serde_json::json!({"scaling": v}));
    } else {
        println!(
            "| rate limiter | actors | env steps/s | updates/s | env speed-up vs {} actor(s) | dropped |\n|---|---|---|---|---|---|",
            actors[0]
        );
        for r in &rows {
            println!(
                "| {} | {} | {:.1} | {:.1} | {:.2} | {} |",
                if r.0 { "on" } else { "off" },
                r.1,
                r.2,
                r.3,
                r.2 / base(r.0),
                r.4
            );
        }
    }
    Ok(true)
}
