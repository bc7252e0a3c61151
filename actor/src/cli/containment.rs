//! `actor containment`: the containment yardstick (objects that left the cup other than over
//! its rim, the deepest penetration into the cup) per scripted policy.
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use pour_actor::containment::{self, Policy, Report};
use pour_common::ObsMode;
use pour_common::config::EnvConfig;

/// What `containment` is given.
#[derive(Args)]
pub struct ContainmentArgs {
    /// Episodes per policy (seeds 0..N).
    #[arg(long, default_value_t = 50)]
    seeds: u64,
    /// stay, sweep, shake or random; all four when not given.
    #[arg(long)]
    policy: Option<Policy>,
    /// Observation mode: nonvisual, nonvisual-kappa, cam1, cam2, cam1-cam2, structural.
    #[arg(long, default_value_t = ObsMode::Nonvisual)]
    obs: ObsMode,
    /// Objects in the cup; the training setting's draw when not given.
    #[arg(long)]
    objects: Option<u32>,
    /// Print one JSON object on the last line: the policy's keys (`policy`, `seeds`, `objects`,
    /// `escaped`, `escape_seeds`, `max_penetration_mm`) with `--policy`, otherwise
    /// `{"seeds": N, "policies": [one such object per policy]}`.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    env: super::EnvSet,
}

/// `actor containment`: runs each policy's episodes (progress on stderr) and prints a table, or
/// with `--json` one JSON object on the last line.
pub fn run(a: ContainmentArgs) -> Result<()> {
    let policies = match a.policy {
        Some(p) => vec![p],
        None => Policy::ALL.to_vec(),
    };
    let mut base = EnvConfig {
        obs: a.obs,
        ..EnvConfig::default()
    };
    a.env.apply(&mut base)?;
    let mut reports: Vec<Report> = Vec::new();
    for policy in &policies {
        let t = Instant::now();
        let report = containment::run(*policy, a.seeds, &base, a.objects, |seed| {
            eprintln!(
                "{}: seed {seed} done ({}/{}, {:.0} s)",
                policy.name(),
                seed + 1,
                a.seeds,
                t.elapsed().as_secs_f64()
            );
        })?;
        reports.push(report);
    }
    println!(
        "{:<8} {:>6} {:>8} {:>8} {:>18}  escape seeds",
        "policy", "seeds", "objects", "escaped", "max_penetration_mm"
    );
    for r in &reports {
        println!(
            "{:<8} {:>6} {:>8} {:>8} {:>18.3}  {:?}",
            r.policy.name(),
            r.seeds,
            r.objects,
            r.escaped,
            r.max_penetration_mm,
            r.escape_seeds
        );
    }
    if a.json {
        let value = match (a.policy, reports.as_slice()) {
            (Some(_), [r]) => r.to_json(),
            _ => serde_json::json!({
                "seeds": a.seeds,
                "policies": reports.iter().map(Report::to_json).collect::<Vec<_>>(),
            }),
        };
        println!("{value}");
    }
    Ok(())
}
