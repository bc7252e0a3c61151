//! `supervisor curves RUN_DIR… --out FILE`: learning curves of one or more runs (each its
//! `metrics.csv`) in one PNG, with an optional scripted ceiling.
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use pour_deploy::plot;

/// `supervisor curves` arguments.
#[derive(Args, Debug)]
pub struct CurvesArgs {
    /// Run directories (each with a `metrics.csv`).
    #[arg(required = true)]
    runs: Vec<PathBuf>,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// Title of the charts.
    #[arg(long, default_value = "learning curves")]
    title: String,
    /// A scripted ceiling to draw as dashed lines: its outliers and reward per episode.
    #[arg(long, num_args = 2, value_names = ["OUTLIERS", "REWARD"], allow_hyphen_values = true)]
    ceiling: Option<Vec<f64>>,
}

/// Draws the curves.
pub fn run(a: CurvesArgs) -> Result<bool> {
    let mut runs = Vec::new();
    for dir in &a.runs {
        let name: String = dir
            .file_name()
            .map_or_else(|| dir.display().to_string(), |n| n.to_string_lossy().into());
        // `…-s3` (the benchmark's and our run directories) reads as "seed 3".
        let name = match name.rsplit_once("-s") {
            Some((_, seed)) if !seed.is_empty() && seed.chars().all(|c| c.is_ascii_digit()) => {
                format!("seed {seed}")
            }
            _ => name,
        };
        runs.push((
            name,
            plot::read_metrics(&pour_common::RunDir::new(dir).metrics())?,
        ));
    }
    let ceiling = match a.ceiling.as_deref() {
        Some([o, r]) => Some((*o, *r)),
        Some(_) => bail!("--ceiling takes two numbers"),
        None => None,
    };
    plot::learning_curves(&a.out, &a.title, &runs, ceiling)?;
    eprintln!("wrote {}", a.out.display());
    Ok(true)
}
