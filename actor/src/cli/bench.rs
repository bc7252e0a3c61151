//! `actor bench`: environment steps per second.
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use pour_actor::env::{Action, PourEnv};
use pour_common::ObsMode;
use pour_common::config::EnvConfig;

use super::Grasp;

/// What `bench` is given.
#[derive(Args)]
pub struct BenchArgs {
    /// Observation mode: nonvisual, nonvisual-kappa, cam1, cam2, cam1-cam2, structural.
    #[arg(long, default_value_t = ObsMode::NonvisualKappa)]
    obs: ObsMode,
    /// Objects in the cup.
    #[arg(long, default_value_t = 40)]
    objects: u32,
    /// `stay` (the arm never moves) or `sweep` (it moves every step by up to the action
    /// bound, as an exploring agent does).
    #[arg(long, default_value = "stay")]
    policy: String,
    #[command(flatten)]
    grasp: Grasp,
    /// Print one JSON object on the last line.
    #[arg(long)]
    json: bool,
}

/// `actor bench`: steps/s of full episodes (reset excluded) with the training setting's largest
/// pile, pouring where the arm starts.
pub fn run(a: BenchArgs) -> Result<()> {
    let BenchArgs {
        obs,
        objects,
        policy,
        grasp,
        json,
    } = a;
    // `stay` never moves the arm: the time is the pour's. `sweep` moves every step by up to the
    // action bound on both axes (a deterministic sin/cos sweep), as an exploring agent does:
    // the time then includes the substeps that keep the fast-moving wall from passing objects.
    let sweep = match policy.as_str() {
        "stay" => false,
        "sweep" => true,
        other => bail!("--policy must be stay or sweep, not {other:?}"),
    };
    let mut config = EnvConfig {
        obs,
        ..EnvConfig::default()
    };
    grasp.apply(&mut config)?;
    let mut env = PourEnv::new(config)?;
    let (mut steps, mut frames, mut busy) = (0u64, 0u64, 0.0f64);
    // rapier steps of each step but the last of an episode (whose settling runs until the
    // counts are final, hundreds of frames of a still cup), and of the last ones apart.
    let (mut moving, mut settling) = (Vec::new(), 0u64);
    let mut seed = 0;
    while busy < 5.0 {
        env.reset_with_amount(seed, objects)?;
        seed += 1;
        let t = Instant::now();
        loop {
            let action = if sweep {
                let k = steps as f32 * 0.7;
                Action::continuous(&[0.1 * k.sin(), 0.1 * (1.3 * k).cos()])
            } else {
                Action::default()
            };
            let s = env.step(action)?;
            steps += 1;
            frames += u64::from(s.info.frames);
            if s.terminated || s.truncated {
                settling += u64::from(s.info.physics_steps);
                break;
            }
            moving.push(s.info.physics_steps);
        }
        busy += t.elapsed().as_secs_f64();
    }
    let sps = steps as f64 / busy;
    let physics = moving.iter().map(|&n| u64::from(n)).sum::<u64>() + settling;
    moving.sort_unstable();
    let mean = moving.iter().map(|&n| f64::from(n)).sum::<f64>() / moving.len().max(1) as f64;
    let p95 = moving
        .get(((moving.len() as f64 - 1.0) * 0.95).round() as usize)
        .copied()
        .unwrap_or(0);
    println!(
        "{obs}: {objects} objects, {sps:.1} steps/s, {:.0} frames/s, {:.0} rapier steps/s (one thread; episodes of the {policy} policy; the end-of-episode settling is in the time and the frames, resets are in neither); rapier steps per step before the last of an episode: mean {mean:.1}, p95 {p95}; the last steps' settling: {:.0} rapier steps each",
        frames as f64 / busy,
        physics as f64 / busy,
        settling as f64 / seed as f64,
    );
    if json {
        println!(
            "{}",
            serde_json::json!({
                "mode": obs.name(),
                "objects": objects,
                "policy": policy,
                "steps_per_second": sps,
                "frames_per_second": frames as f64 / busy,
                "rapier_steps_per_second": physics as f64 / busy,
                "rapier_steps_per_step_mean": mean,
                "rapier_steps_per_step_p95": p95,
                "rapier_steps_per_frame": physics as f64 / frames.max(1) as f64,
                "settling_rapier_steps_per_episode": settling as f64 / seed as f64,
                "episodes": seed,
                "steps": steps,
            })
        );
    }
    Ok(())
}
