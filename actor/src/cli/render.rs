//! `actor render`: an episode as a PNG strip of side views; with `--cameras`, each side view
//! over what the two cameras read at that moment (Cam1's depth image, raw and pooled as the
//! agent gets it, and Cam2's seven sections, whose band the side view outlines).
use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use pour_actor::env::PourEnv;
use pour_actor::env::sensors::{cam1, cam2};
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
    /// Under each side view, what Cam1 and Cam2 read: Cam1's 128×128 depth image and its 16×16
    /// pooling (near dark, far white), and Cam2's sections as bars (the band it sees is outlined
    /// in the side view).
    #[arg(long)]
    cameras: bool,
}

/// `actor render`: a PNG strip of an episode.
pub fn run(a: RenderArgs) -> Result<()> {
    let RenderArgs {
        seed,
        at,
        setting,
        every,
        out,
        cameras,
    } = a;
    let mut env = env_for(&setting)?;
    env.reset(seed)?;
    let view = render::View::default();
    let picture = |env: &PourEnv| {
        let scene = env.scene().expect("reset");
        let mut side = render::frame(scene, &view);
        if !cameras {
            return side;
        }
        let c = env.config();
        let [ys, zs] = cam2::view(scene, &c.cam2);
        side.outline(&view, ys, zs, [230, 120, 40]);
        let depth = cam1::depth_image(scene, &c.cam1);
        let pooled = cam1::pool(&depth);
        let zoom = cam1::RAW / cam1::POOLED;
        render::column(&[
            side,
            render::row(&[
                render::grey(&depth, cam1::RAW, cam1::RAW, 1),
                render::grey(&pooled, cam1::POOLED, cam1::POOLED, zoom),
            ]),
            render::bars(&cam2::sections(scene, &c.cam2), 36, 40),
        ])
    };
    let mut frames = vec![picture(&env)];
    let every = every.max(1);
    let mut policy = baseline::scripted(at.map(|p| [p[0], p[1]]));
    loop {
        let s = env.step(policy(&[], env.cup()))?;
        if s.info.steps % every == 0 || s.terminated || s.truncated {
            frames.push(picture(&env));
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
