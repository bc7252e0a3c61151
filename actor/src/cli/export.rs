//! `actor export`: a checkpoint's policy as an ONNX model (`--onnx FILE`), for robot stacks and
//! other languages (see `pour_agent::onnx` for its inputs and outputs).
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use pour_common::RunConfig;

/// `actor export` arguments.
#[derive(Args, Debug)]
pub struct ExportArgs {
    /// The checkpoint (a run's `checkpoints/best`, or `models/…`).
    #[arg(long)]
    checkpoint: PathBuf,
    /// The ONNX file to write.
    #[arg(long, value_name = "FILE")]
    onnx: PathBuf,
    /// Also write what the Rust policy does on a real episode (observations and its outputs,
    /// JSON) to FILE, to check another runtime against (`benches/onnx_check.py`). The episode
    /// is seed 1000000 of the checkpoint's environment (its `run.toml`).
    #[arg(long, value_name = "FILE")]
    samples: Option<PathBuf>,
}

/// Writes the model and says what it holds.
pub fn run(a: ExportArgs) -> Result<()> {
    let dir = &a.checkpoint;
    if !dir.join("agent.toml").is_file() || !dir.join("policy.safetensors").is_file() {
        bail!(
            "{}: not a checkpoint (it needs agent.toml and policy.safetensors)",
            dir.display()
        );
    }
    let policy = pour_agent::checkpoint::load_policy(dir)
        .with_context(|| format!("loading the policy of {}", dir.display()))?;
    let bytes = pour_actor::export::onnx_model(&policy)?;
    // Written beside the target and renamed: a reader never sees half a model.
    let tmp = a.onnx.with_extension("onnx.tmp");
    std::fs::write(&tmp, &bytes).with_context(|| format!("writing {}", tmp.display()))?;
    std::fs::rename(&tmp, &a.onnx).with_context(|| format!("writing {}", a.onnx.display()))?;
    let c = policy.config().clone();
    let layout = c.obs.layout();
    let version = policy.version();
    println!(
        "{}: {} {} policy v{} ({} bytes); input observation N × {} ({}); output {}",
        a.onnx.display(),
        c.algo,
        c.obs,
        version,
        bytes.len(),
        layout.dim(),
        c.obs.observation_names().join(", "),
        if c.algo.discrete() {
            format!(
                "q N × {}, index N (arg-max), action N × {}",
                c.n_actions(),
                c.obs.action_dim()
            )
        } else {
            format!("action N × {}", c.obs.action_dim())
        }
    );
    if let Some(path) = &a.samples {
        let mut env = match RunConfig::load(&dir.join("run.toml")) {
            Ok(run) => run.env_config(),
            Err(_) => RunConfig::default().env_config(),
        };
        env.obs = c.obs;
        let mut chooser = pour_actor::worker::Chooser::greedy(policy);
        let samples = pour_actor::export::episode_samples(env, &mut chooser, 1_000_000, 1000)?;
        std::fs::write(path, serde_json::to_string(&samples)?)
            .with_context(|| format!("writing {}", path.display()))?;
        println!(
            "{}: {} observations of a real episode and the Rust policy's outputs",
            path.display(),
            samples.observations.len()
        );
    }
    Ok(())
}
