//! The `actor` subcommands, one file each, and what several of them share: the environment
//! built from `--setting` and a movement square, `--grasp`, the summary as JSON.
use std::num::NonZeroUsize;

use anyhow::{Result, bail};
use clap::Args;
use pour_actor::baseline::Summary;
use pour_actor::env::{PourEnv, Setting};
use pour_common::config::EnvConfig;

pub mod baseline;
pub mod bench;
pub mod containment;
pub mod eval;
pub mod export;
pub mod render;
pub mod run;
pub mod selfcheck;
pub mod validate;

/// `--grasp GY GZ` and `--env KEY=VALUE`, of `baseline` and `bench`.
#[derive(Args, Debug, Default)]
pub struct Grasp {
    /// Where the wrist axis pierces the cup (cup frame: y toward the box, z along the cup
    /// axis from its centre), m; default the config's grasp.
    #[arg(long, num_args = 2, value_names = ["GY", "GZ"], allow_hyphen_values = true)]
    grasp: Option<Vec<f64>>,
    /// `--env KEY=VALUE`, applied after the grasp.
    #[command(flatten)]
    env: EnvSet,
}

impl Grasp {
    /// `--grasp GY GZ`: where the wrist axis pierces the cup (cup frame), m; the config's when
    /// not given. Then every `--env`.
    pub fn apply(&self, config: &mut EnvConfig) -> Result<()> {
        self.apply_grasp(config)?;
        self.env.apply(config)
    }

    fn apply_grasp(&self, config: &mut EnvConfig) -> Result<()> {
        let Some(g) = &self.grasp else {
            return Ok(());
        };
        if !g.iter().all(|v| v.abs() <= 0.15) {
            bail!("--grasp must lie within 0.15 m of the cup centre, not {g:?}");
        }
        let mut params = config.arm;
        params.grasp = [0.0, g[0], g[1]];
        pour_actor::env::arm::ArmConfig::new(params)
            .map_err(|e| anyhow::anyhow!("--grasp {g:?}: {e}"))?;
        config.arm = params;
        Ok(())
    }
}

/// `--env KEY=VALUE`, of `baseline`, `bench` and `containment`: any `[env]` value of the run
/// config for this command, so that two settings can be compared with one binary.
#[derive(Args, Debug, Default)]
pub struct EnvSet {
    /// Sets one `[env]` value of the run config, in TOML: `--env joint_acceleration=inf`,
    /// `--env scene.cup_wall=0.005`, `--env 'shapes=["sphere"]'` (repeatable).
    #[arg(long = "env", value_name = "KEY=VALUE")]
    set: Vec<String>,
}

impl EnvSet {
    /// Applies every `--env` to `config` (its observation mode is kept) and validates the result.
    pub fn apply(&self, config: &mut EnvConfig) -> Result<()> {
        if self.set.is_empty() {
            return Ok(());
        }
        let obs = config.obs;
        let mut root = toml::Table::try_from(&*config)?;
        for item in &self.set {
            let Some((key, value)) = item.split_once('=') else {
                bail!("--env {item:?}: expected KEY=VALUE");
            };
            let value: toml::Table = toml::from_str(&format!("v = {value}"))
                .map_err(|e| anyhow::anyhow!("--env {item:?}: the value is not TOML: {e}"))?;
            let value = value.get("v").cloned().expect("parsed above");
            let mut table = &mut root;
            let path: Vec<&str> = key.trim().split('.').collect();
            let (last, parents) = path.split_last().expect("split gives at least one");
            for part in parents {
                table = match table.get_mut(*part) {
                    Some(toml::Value::Table(t)) => t,
                    _ => bail!("--env {item:?}: [env] has no table {part:?}"),
                };
            }
            if !table.contains_key(*last) {
                bail!("--env {item:?}: [env] has no key {key:?}");
            }
            table.insert(last.to_string(), value);
        }
        *config = root.try_into().map_err(|e| anyhow::anyhow!("--env: {e}"))?;
        config.obs = obs;
        config.validate()?;
        Ok(())
    }
}

/// A movement square other than the config's (for mapping where pouring works).
#[derive(Args, Debug, Default)]
pub struct Square {
    /// Centre of the movement rectangle relative to the cup's start (Δy, Δz), m; default the
    /// config's.
    #[arg(long, num_args = 2, value_names = ["DY", "DZ"], allow_hyphen_values = true)]
    square_offset: Option<Vec<f32>>,
    /// Half sides of the movement rectangle (y, z), m; default the config's.
    #[arg(long, num_args = 2, value_names = ["HY", "HZ"])]
    square_half: Option<Vec<f32>>,
    #[command(flatten)]
    grasp: Grasp,
}

/// `--jobs N`, of `eval` and `baseline`.
#[derive(Args, Debug, Default)]
pub struct Jobs {
    /// Threads to run the episodes on, each with its own environment (and policy); the output
    /// is the same for any number. Default: the available cores.
    #[arg(long, value_name = "N", value_parser = parse_jobs)]
    jobs: Option<NonZeroUsize>,
}

impl Jobs {
    /// The jobs asked for, or the available cores.
    pub fn get(&self) -> NonZeroUsize {
        self.jobs.unwrap_or_else(pour_actor::jobs::available_jobs)
    }
}

fn parse_jobs(s: &str) -> Result<NonZeroUsize, String> {
    let n: usize = s
        .parse()
        .map_err(|e| format!("--jobs takes a number of threads: {e}"))?;
    NonZeroUsize::new(n).ok_or_else(|| "--jobs must be at least 1".into())
}

fn env_for(setting: &str) -> Result<PourEnv> {
    env_with(setting, &Square::default(), &Objects::default())
}

/// Object amounts and sizes of one's own, in place of the setting's (`[env.objects]`).
#[derive(Args, Debug, Default)]
pub struct Objects {
    /// Object amounts of your own, comma separated (each episode draws one), in place of the
    /// setting's: `--amounts 40` or `--amounts 20,40,60`.
    #[arg(long, value_delimiter = ',')]
    amounts: Option<Vec<u32>>,
    /// Cube sides of your own in metres, comma separated, in place of the setting's:
    /// `--sides 0.022`.
    #[arg(long, value_delimiter = ',')]
    sides: Option<Vec<f32>>,
}

impl Objects {
    /// Puts the lists given into `config` (`[env.objects]`) and checks them against the cup.
    pub fn apply(&self, config: &mut EnvConfig) -> Result<()> {
        if let Some(a) = &self.amounts {
            config.objects.amounts = a.clone();
        }
        if let Some(s) = &self.sides {
            config.objects.sides = s.clone();
        }
        config
            .validate()
            .map_err(|e| anyhow::anyhow!("--amounts/--sides: {e}"))
    }
}

fn env_with(setting: &str, square: &Square, objects: &Objects) -> Result<PourEnv> {
    Ok(PourEnv::new(config_with(setting, square, objects)?)?)
}

/// The default environment config on `setting` with the command line's square, grasp and
/// objects.
fn config_with(setting: &str, square: &Square, objects: &Objects) -> Result<EnvConfig> {
    let setting: Setting = setting.parse().map_err(anyhow::Error::msg)?;
    let mut config = EnvConfig {
        setting,
        ..EnvConfig::default()
    };
    if let Some(o) = &square.square_offset {
        config.square_offset = [o[0], o[1]];
    }
    if let Some(h) = &square.square_half {
        if !h.iter().all(|h| *h > 0.0 && *h < 0.5) {
            bail!("--square-half must be in (0, 0.5) m on both axes, not {h:?}");
        }
        config.square_half = [h[0], h[1]];
    }
    square.grasp.apply(&mut config)?;
    objects.apply(&mut config)?;
    Ok(config)
}

/// A length in metres as given (0.018, not the f32's widening 0.017999999225139618): its
/// shortest decimal form, for JSON.
fn metres(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

fn summary_json(s: &Summary) -> serde_json::Value {
    let mut v = serde_json::json!({
        "episodes": s.episodes,
        "mean_outliers": s.mean_outliers,
        "std_outliers": s.std_outliers,
        "outlier_fraction": s.outlier_fraction,
        "total_successes": s.total_successes,
        "acceptable_successes": s.acceptable_successes,
        "mean_reward": s.mean_reward,
        "in_box_fraction": s.in_box_fraction,
        "kept_in_cup": s.kept_in_cup,
    });
    if let Some(a) = &s.amount {
        v["mean_abs_error"] = a.mean_abs_error.into();
        v["exact"] = a.exact.into();
        v["within_one"] = a.within_one.into();
        v["mean_relative_error"] = a.mean_relative_error.into();
        v["mean_signed_error"] = a.mean_signed_error.into();
    }
    v
}
