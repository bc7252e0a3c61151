//! When does the pile leave the cup, and does Cam2 see it before the episode ends? (issue 34)
//!
//! Pours the testing setting's episodes from the grid's best cell at the fixed ω (the scripted
//! ceiling's pour), in Cam2's observation mode, and reports per episode: the steps the agent
//! acted, the objects still in the cup when it made its last decision (its last observation
//! before the terminal step: what it can no longer react to), and the observations in which
//! Cam2 saw anything. A visual agent can only use its camera on what leaves the cup before
//! its last decision.
//!
//! `cargo run --release -p pour-actor --example pour_timing -- [EPISODES] [OMEGA]`
use pour_actor::baseline::scripted;
use pour_actor::env::PourEnv;
use pour_common::ObsMode;
use pour_common::config::{EnvConfig, Setting};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let episodes: u64 = args.next().map_or(Ok(40), |a| a.parse())?;
    let omega: Option<f32> = args.next().map(|a| a.parse()).transpose()?;
    let mut config = EnvConfig {
        obs: ObsMode::Cam2,
        setting: Setting::Testing,
        ..EnvConfig::default()
    };
    if let Some(w) = omega {
        config.omega_initial = w;
    }
    let mut env = PourEnv::new(config)?;
    let cam2 = env.config().obs.layout().cam2_offset();
    let sections = pour_common::layout::CAM2_SECTIONS;
    println!(
        "seed,objects,steps,in_cup_at_last_decision,left_after_last_decision,in_box,outliers,cam2_seen_steps"
    );
    let (mut total, mut late) = (0u64, 0u64);
    for k in 0..episodes {
        let seed = 1_000_000 + k;
        let mut policy = scripted(Some([-0.067, 0.417]));
        let mut obs = env.reset(seed)?;
        let (mut seen, mut in_cup_last) = (0u32, 0u32);
        loop {
            let step = env.step(policy(&obs, env.cup()))?;
            let c = step.info.counts;
            let objects = c.total();
            if step.terminated || step.truncated {
                println!(
                    "{seed},{objects},{},{in_cup_last},{},{},{},{seen}",
                    step.info.steps,
                    in_cup_last.saturating_sub(c.in_cup),
                    c.in_box,
                    c.outliers
                );
                total += objects as u64;
                late += in_cup_last.saturating_sub(c.in_cup) as u64;
                break;
            }
            in_cup_last = c.in_cup;
            obs = step.observation;
            if obs[cam2..cam2 + sections].iter().any(|v| *v > 0.0) {
                seen += 1;
            }
        }
    }
    eprintln!(
        "{late} of {total} objects ({:.1} %) left the cup after the agent's last decision",
        100.0 * late as f64 / total.max(1) as f64
    );
    Ok(())
}
