//! `supervisor resources`: a run's memory over time (`resources.csv`, sampled every 10 s by
//! the supervisor): each column's growth after a warm-up, and `resources.png`.
use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

/// What `resources` is given.
#[derive(Args)]
pub struct ResourcesArgs {
    /// The run directory.
    #[arg(long)]
    run_dir: PathBuf,
    /// Growth is measured from this many seconds into the run (the soak's 5 minutes).
    #[arg(long, default_value_t = 300.0)]
    warmup_s: f64,
    /// Growth (%) above which a process's memory, or the shared memory's reservation, counts as
    /// not flat (the shared memory's allocated pages count against that reservation).
    #[arg(long, default_value_t = 5.0)]
    limit_percent: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

/// `supervisor resources`; false when a column grew past the limit.
pub fn run(a: ResourcesArgs) -> Result<bool> {
    let growth = pour_deploy::runtime::resources_report(&a.run_dir, a.warmup_s)?;
    let flat = pour_deploy::runtime::resources_flat(&growth, a.limit_percent);
    if a.json {
        let rows: Vec<serde_json::Value> = growth
            .iter()
            .map(|g| {
                serde_json::json!({"name": g.name, "at_warmup_mib": g.at_warmup,
                    "max_after_mib": g.max_after, "last_mib": g.last, "growth_percent": g.percent()})
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({"warmup_s": a.warmup_s, "flat": flat, "limit_percent": a.limit_percent, "columns": rows})
        );
    } else {
        println!(
            "| column | MiB at {:.0} s | largest after | last | growth |",
            a.warmup_s
        );
        println!("|---|---|---|---|---|");
        for g in &growth {
            println!(
                "| {} | {:.1} | {:.1} | {:.1} | {:+.1} % |",
                g.name,
                g.at_warmup,
                g.max_after,
                g.last,
                g.percent()
            );
        }
        println!(
            "{} (every process within {} %, the shared memory within its reservation)",
            if flat { "flat" } else { "NOT flat" },
            a.limit_percent
        );
        println!(
            "plot: {}",
            pour_common::RunDir::new(&a.run_dir)
                .resources_plot()
                .display()
        );
    }
    Ok(flat)
}
