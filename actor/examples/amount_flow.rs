//! How the pile leaves the cup in the amount task's scripted pour (issue 35): per step, the
//! tilt, ω, and the objects in the cup and in the box, for a pour from the grid's best cell
//! that turns back once the box holds R − LEAD.
//!
//! The objects are ice (μ 0.06) unless `POUR_MU` gives another friction (`POUR_MU=0.3`: the
//! amount task's preset, `deploy/amount.toml`).
//!
//! `cargo run --release -p pour-actor --example amount_flow -- [SEED] [LEAD] [OMEGA] [SLOW_FROM_DEG]`
use pour_actor::baseline::amount_scripted;
use pour_actor::env::PourEnv;
use pour_common::ObsMode;
use pour_common::config::EnvConfig;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().map_or(Ok(5), |a| a.parse())?;
    let lead: u32 = args.next().map_or(Ok(2), |a| a.parse())?;
    let mut config = EnvConfig {
        obs: ObsMode::Amount,
        ..EnvConfig::default()
    };
    // POUR_MU: the objects' friction instead of ice's 0.06 (what-if runs).
    if let Ok(mu) = std::env::var("POUR_MU") {
        config.scene.object_friction = mu.parse()?;
    }
    let omega: f32 = args.next().map_or(Ok(-0.4), |a| a.parse())?;
    let slow_from: f32 = args.next().map_or(Ok(0.0), |a| a.parse())?;
    let mut env = PourEnv::new(config)?;
    let mut obs = env.reset(seed)?;
    let pile = env.pile_of(seed);
    println!(
        "seed {seed}: {} objects of {:.0} mm, request {}",
        pile.amount,
        pile.side * 1000.0,
        env.request().unwrap_or(0)
    );
    let mut policy = amount_scripted(
        [-0.067, 0.417],
        lead,
        omega,
        slow_from.to_radians(),
        false,
        &env,
    );
    loop {
        let s = env.step(policy(&obs, env.cup()))?;
        let c = s.info.counts;
        println!(
            "step {:>2}: θ {:>6.1}° ω {:>5.2}  cup {:>2} box {:>2} out {:>2} reward {:>7.2}",
            s.info.steps,
            s.info.theta.to_degrees(),
            s.info.omega,
            c.in_cup,
            c.in_box,
            c.outliers,
            s.reward
        );
        if s.terminated || s.truncated {
            break;
        }
        obs = s.observation;
    }
    Ok(())
}
