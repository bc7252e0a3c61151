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
                break;
            }
        }
        busy += t.elapsed().as_secs_f64();
    }
    let sps = steps as f64 / busy;
    println!(
        "{obs}: {objects} objects, {sps:.1} steps/s, {:.0} frames/s (one thread; episodes of the {policy} policy; the end-of-episode settling is in the time and the frames, resets are in neither)",
        frames as f64 / busy
    );
    if json {
        println!(
            "{}",
            serde_json::json!({"mode": obs.name(), "objects": objects, "policy": policy, "steps_per_second": sps, "frames_per_second": frames as f64 / busy})
        );
    }
    Ok(())
}
