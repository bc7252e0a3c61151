//! `actor validate`: one greedy validation of a checkpoint as its run validates during training
//! (the run's own environment config, `train.validation_episodes` episodes seeded from
//! `train.validation_seed`, the nominal start, no exploration). The distributed learner and
//! offline training run it on a snapshot of their policy, as Ape-X's evaluator does; serial
//! training runs the same code in its own process.
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use pour_actor::eval::ValidationRunner;
use pour_common::{RunConfig, Weights};

/// `actor validate` arguments.
#[derive(Args, Debug)]
pub struct ValidateArgs {
    /// The checkpoint (its `run.toml` gives the environment and the validation episodes).
    #[arg(long)]
    checkpoint: PathBuf,
    /// Print one JSON object on the last line.
    #[arg(long)]
    json: bool,
    /// Stop once the validation cannot beat a best validation with this many objects per
    /// episode outside the box (outliers plus those left in the cup), with the run's
    /// `train.validation_cutoff`, or once its screen (`train.validation_screen`) is worse: the
    /// summary then covers the episodes run, fewer than `planned`.
    #[arg(long)]
    beat: Option<f64>,
    /// That best's mean reward, which breaks a tie on objects outside the box (without it, a
    /// validation that can still tie plays on).
    #[arg(long, requires = "beat")]
    beat_reward: Option<f64>,
}

/// Runs the validation and prints its summary.
pub fn run(a: ValidateArgs) -> Result<()> {
    let dir = &a.checkpoint;
    let run_toml = dir.join("run.toml");
    let config = RunConfig::load(&run_toml)
        .with_context(|| format!("reading the run config of {}", dir.display()))?;
    let policy = pour_agent::checkpoint::load_policy(dir)
        .with_context(|| format!("loading the checkpoint {}", dir.display()))?;
    tch::set_num_threads(1);
    let t = &config.train;
    let mut runner = ValidationRunner::new(
        policy.config(),
        config.env_config(),
        t.validation_episodes.max(1),
        t.validation_seed,
        t.validation_piles,
    )?
    .screened(t.validation_screen, t.validation_cutoff);
    let weights = Weights {
        version: policy.version(),
        algo: policy.config().algo,
        obs: policy.config().obs,
        data: policy.flat(),
    };
    if let Some(b) = a.beat
        && !(b.is_finite() && b >= 0.0)
    {
        bail!("--beat must be a finite number ≥ 0, not {b}");
    }
    if let Some(r) = a.beat_reward
        && !r.is_finite()
    {
        bail!("--beat-reward must be a finite number, not {r}");
    }
    let beat = a
        .beat
        .map(|b| [b, a.beat_reward.unwrap_or(f64::NEG_INFINITY)]);
    let run = runner.run(&weights, beat)?;
    let (s, in_cup) = (run.summary(), run.mean_in_cup());
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "episodes": s.episodes,
                "planned": run.planned,
                "mean_outliers": s.mean_outliers,
                "mean_in_cup": in_cup,
                "mean_abs_error": run.mean_abs_error(),
                "mean_reward": s.mean_reward,
                "acceptable_successes": s.acceptable_successes,
                "policy_version": policy.version(),
            })
        );
    } else {
        println!(
            "validation of {} (v{}): {} of {} episodes, {:.2} outliers, {:.2} left in the cup, reward {:.1}, {} acceptable",
            dir.display(),
            policy.version(),
            s.episodes,
            run.planned,
            s.mean_outliers,
            in_cup,
            s.mean_reward,
            s.acceptable_successes
        );
    }
    Ok(())
}
