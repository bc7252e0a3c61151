//! `actor render`: an episode as a PNG strip of side views.
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use pour_actor::{baseline, render};

use super::env_for;

/// What `render` is given.
#[derive(Args)]
pub struct RenderArgs {
    /// Episode seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Pour from this ready position (y, z in m, world) instead of where the arm starts.
    #[arg(long, num_args = 2, value_names = ["Y", "Z"], allow_hyphen_values = true)]
    at: Option<Vec<f32>>,
    /// training or testing.
    #[arg(long, default_value = "training")]
    setting: String,
    /// Steps between frames.
    #[arg(long, default_value_t = 4)]
    every: u32,
    /// Output PNG.
    #[arg(long, default_value = "episode.png")]
    out: PathBuf,
}

/// `actor render`: a PNG strip of an episode.
pub fn run(a: RenderArgs) -> Result<()> {
    let RenderArgs {
        seed,
        at,
        setting,
        every,
        out,
    } = a;
    let mut env = env_for(&setting)?;
    env.reset(seed)?;
    let view = render::View::default();
    let mut frames = vec![render::frame(env.scene().expect("reset"), &view)];
    let every = every.max(1);
    let mut policy = baseline::scripted(at.map(|p| [p[0], p[1]]));
    loop {
        let s = env.step(policy(&[], env.cup()))?;
        if s.info.steps % every == 0 || s.terminated || s.truncated {
            frames.push(render::frame(env.scene().expect("reset"), &view));
        }
        if s.terminated || s.truncated {
            eprintln!(
                "{} steps: {} in the box, {} in the cup, {} outliers",
                s.info.steps, s.info.counts.in_box, s.info.counts.in_cup, s.info.counts.outliers
            );
            break;
        }
    }
    let file =
        std::fs::File::create(&out).with_context(|| format!("creating {}", out.display()))?;
    render::write_strip(&frames, std::io::BufWriter::new(file))?;
    eprintln!("wrote {} frames to {}", frames.len(), out.display());
    Ok(())
}
