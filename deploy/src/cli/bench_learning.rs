//! `supervisor bench-learning`: trains the agents, evaluates them, prints the table.
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

/// What `bench-learning` is given.
#[derive(Args)]
pub struct BenchLearningArgs {
    /// Output directory (one run directory per agent, results.json, table.md).
    #[arg(long, default_value = "runs/bench-learning")]
    out: PathBuf,
    /// Agents trained side by side.
    #[arg(long, default_value_t = 2)]
    jobs: usize,
    /// Evaluation episodes per agent.
    #[arg(long, default_value_t = 200)]
    eval_episodes: u32,
    /// Cap on training episodes (default: the config's 1000, with early stopping).
    #[arg(long)]
    episodes: Option<u64>,
    /// Only these groups, by index in the protocol's order (0: TD3 non-visual κ ×5,
    /// 1: DDPG ×5, 2: DDQN ×5, 3: TD3 structural ×3, 4: TD3 non-visual without κ ×3,
    /// 5: TD3 κ on cylinders ×3, 6: on spheres ×3, 7: TD3 with the thesis preset ×3; the visual
    /// agents, 3 each: 8: TD3 Cam2, 9: TD3 Cam1, 10: TD3 Cam1+Cam2, 11: DDPG Cam2, 12: DDQN Cam2; the requested amount, 3 each: 13: TD3, 14: DDPG).
    #[arg(long, value_delimiter = ',')]
    groups: Option<Vec<usize>>,
    /// Config file for training.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Seeds per group, 0 to N − 1 (default: the protocol's 5 or 3).
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: Option<u64>,
    /// Also evaluate each run's `checkpoints/latest` (the policy training ended with) beside
    /// `checkpoints/best`, on the same episodes.
    #[arg(long)]
    eval_latest: bool,
    /// Only print the table of what `--out` already holds (a finished or cut-off run).
    #[arg(long)]
    report: bool,
}

/// `supervisor bench-learning`; with `--report`, only the table of what `--out` holds.
pub fn run(a: BenchLearningArgs) -> Result<bool> {
    if a.report {
        let outcomes = pour_deploy::bench::load(&a.out);
        return outcomes.map(|o| {
            println!("{}", pour_deploy::bench::table(&o));
            !o.is_empty()
        });
    }
    bench_learning(
        pour_deploy::bench::Options {
            out: a.out,
            jobs: a.jobs,
            eval_episodes: a.eval_episodes,
            episodes: a.episodes,
            config: a.config,
            eval_latest: a.eval_latest,
        },
        a.groups,
        a.seeds,
    )
}

/// `supervisor bench-learning`.
fn bench_learning(
    opts: pour_deploy::bench::Options,
    groups: Option<Vec<usize>>,
    seeds: Option<u64>,
) -> Result<bool> {
    use pour_deploy::bench;
    let mut jobs = bench::protocol();
    if let Some(g) = groups {
        let names: Vec<String> = {
            let mut n: Vec<String> = Vec::new();
            for j in &jobs {
                if !n.contains(&j.group) {
                    n.push(j.group.clone());
                }
            }
            n
        };
        if let Some(bad) = g.iter().find(|i| **i >= names.len()) {
            bail!(
                "--groups {bad}: there are {} groups (0..{})",
                names.len(),
                names.len() - 1
            );
        }
        jobs.retain(|j| g.iter().any(|i| names[*i] == j.group));
    }
    if let Some(n) = seeds {
        jobs = bench::with_seeds(jobs, n);
    }
    let outcomes = bench::run(jobs, &opts)?;
    let table = bench::table(&outcomes);
    std::fs::write(opts.out.join("table.md"), &table)?;
    for png in bench::curves(&outcomes, &opts.out)? {
        eprintln!("learning curves: {}", png.display());
    }
    println!("{table}");
    Ok(!outcomes.is_empty())
}
