//! `supervisor profiles TRACE.csv… --out FILE`: pour profiles (θ, ω and the objects in the cup
//! against simulated time) of `actor eval --trace` files in one PNG.
use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;
use pour_deploy::plot;

/// `supervisor profiles` arguments.
#[derive(Args, Debug)]
pub struct ProfilesArgs {
    /// `actor eval --trace` CSV files, each drawn in its own colour.
    #[arg(required = true)]
    traces: Vec<PathBuf>,
    /// Legend text of each trace, in order (default: the file names).
    #[arg(long, value_delimiter = ',')]
    labels: Option<Vec<String>>,
    /// Episodes of each trace to draw (the first ones).
    #[arg(long, default_value_t = 5)]
    episodes: usize,
    /// The PNG to write.
    #[arg(long)]
    out: PathBuf,
    /// Title of the charts.
    #[arg(long, default_value = "pour profiles")]
    title: String,
}

/// Draws the profiles.
pub fn run(a: ProfilesArgs) -> Result<bool> {
    if let Some(l) = &a.labels
        && l.len() != a.traces.len()
    {
        bail!(
            "--labels has {} names for {} traces",
            l.len(),
            a.traces.len()
        );
    }
    if a.episodes == 0 {
        bail!("--episodes must be at least 1");
    }
    let mut traces = Vec::new();
    for (i, path) in a.traces.iter().enumerate() {
        let label = a.labels.as_ref().map_or_else(
            || {
                path.file_stem().map_or_else(
                    || path.display().to_string(),
                    |n| n.to_string_lossy().into(),
                )
            },
            |l| l[i].clone(),
        );
        traces.push((label, plot::read_trace(path)?));
    }
    plot::pour_profiles(&a.out, &a.title, &traces, a.episodes)?;
    eprintln!("wrote {}", a.out.display());
    Ok(true)
}
