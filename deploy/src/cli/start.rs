//! `supervisor start`: a distributed run (`--actors N`) or a serial one (`--serial`).
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::Args;
use pour_common::{Algo, ObsMode};

/// What `start` is given.
#[derive(Args)]
pub struct StartArgs {
    /// Actor processes to run.
    #[arg(long, default_value_t = 8)]
    actors: u32,
    /// Algorithm: td3, ddpg or ddqn (overrides the config's `agent.algo`; default: the
    /// config's, td3 in deploy/pour.toml).
    #[arg(long)]
    algo: Option<Algo>,
    /// Observation mode: nonvisual, nonvisual-kappa, cam1, cam2, cam1-cam2, structural
    /// (overrides the config's `agent.obs`; default: the config's, nonvisual-kappa).
    #[arg(long)]
    obs: Option<ObsMode>,
    /// Config file (TOML); defaults to deploy/pour.toml.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Run directory of a new run; defaults to runs/ALGO-OBS-SECONDS (the start time, in
    /// seconds since 1970). A directory that already holds a run is refused: continue it with
    /// --resume.
    #[arg(long)]
    run_dir: Option<PathBuf>,
    /// Continue the stopped run in RUN_DIR with its own config (its config.toml): counters,
    /// episode numbers, policy versions, networks and Adam from checkpoints/latest, metrics.csv
    /// appended, the replay refilled from the run's log. --episodes counts the run's episodes
    /// in all; --actors, --duration and --listen still apply.
    #[arg(long, value_name = "RUN_DIR", conflicts_with_all = ["run_dir", "config", "algo", "obs", "seed", "init_from"])]
    resume: Option<PathBuf>,
    /// Stop after this many episodes in all (a resumed run's earlier ones included).
    #[arg(long)]
    episodes: Option<u64>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Run actor, replay and learner in this one process, deterministically.
    #[arg(long)]
    pub serial: bool,
    /// Seed of the run (overrides the config's `train.seed` and `agent.seed`).
    #[arg(long)]
    seed: Option<u64>,
    /// Print the end-of-run summary as one JSON object.
    #[arg(long)]
    json: bool,
    /// Start the new run's networks from this checkpoint (fine-tuning: a run's
    /// `checkpoints/best`, or `models/…`): its policy, and its critics where it has them; its
    /// algorithm, observations and layers must be the run's (`train.init_from`).
    #[arg(long, value_name = "CHECKPOINT")]
    init_from: Option<PathBuf>,
    /// Let other hosts join the run (`supervisor join ENDPOINT`) over zenoh at this endpoint
    /// only: `tls/ADDR:PORT` with --tls (mutual TLS, over zenoh's QUIC link: a UDP port; for
    /// example tls/0.0.0.0:7447), or
    /// `tcp/ADDR:PORT` (plain: unauthenticated, warned about).
    #[arg(long, value_name = "tls/ADDR:PORT")]
    listen: Option<String>,
    /// This host's certificate folder for a tls/ endpoint (`supervisor keys --out DIR` makes
    /// one per host: DIR/main here).
    #[arg(long, value_name = "DIR", requires = "listen")]
    tls: Option<PathBuf>,
}

/// The config `start` uses: the file (or the defaults) with the command line's overrides.
fn resolve_config(a: &StartArgs) -> Result<pour_common::RunConfig> {
    use pour_common::RunConfig;
    let mut config = match &a.config {
        Some(path) => RunConfig::load(path)?,
        None => RunConfig::default(),
    };
    // What the command line names overrides the file; what it leaves out, the file decides.
    if let Some(algo) = a.algo {
        config.agent.algo = algo;
    }
    if let Some(obs) = a.obs {
        config.agent.obs = obs;
    }
    if let Some(seed) = a.seed {
        config.train.seed = seed;
        config.agent.seed = seed;
    }
    if let Some(init) = &a.init_from {
        if !init.join("agent.toml").is_file() || !init.join("policy.safetensors").is_file() {
            anyhow::bail!(
                "--init-from {}: not a checkpoint (it needs agent.toml and policy.safetensors)",
                init.display()
            );
        }
        // Absolute: the learner of a distributed run reads it from the run's config.toml.
        config.train.init_from = Some(
            init.canonicalize()
                .with_context(|| format!("--init-from {}", init.display()))?,
        );
    }
    config.validate()?;
    Ok(config)
}

/// The run a `start` trains: its config and directory, and the episodes it already has when
/// it continues one (`--resume`).
struct Target {
    config: pour_common::RunConfig,
    run_dir: PathBuf,
    /// `Some(episodes it has)` for a resumed run.
    resumed: Option<u64>,
}

/// Episodes of the run in `run_dir` by its checkpoint (0 without one).
fn episodes_done(run_dir: &std::path::Path) -> u64 {
    pour_learner::checkpoint::resolve(&pour_common::RunDir::new(run_dir).latest_checkpoint())
        .and_then(|c| pour_learner::checkpoint::load_state(&c).ok())
        .map_or(0, |s| s.episodes)
}

/// Whether `run_dir` holds a run: its config, its metrics or a checkpoint.
fn holds_run(run_dir: &std::path::Path) -> bool {
    let d = pour_common::RunDir::new(run_dir);
    d.config().is_file()
        || d.metrics().is_file()
        || pour_learner::checkpoint::resolve(&d.latest_checkpoint()).is_some()
}

/// Resolves what `start` trains: a resumed run with its own config, or a new one in a
/// directory that holds no run yet (refused otherwise, saying what differs and what to do).
fn target(a: &StartArgs) -> Result<Target> {
    if let Some(dir) = &a.resume {
        if !pour_common::RunDir::new(dir).config().is_file() {
            bail!(
                "--resume {}: no run there (no config.toml); start one with --run-dir {}",
                dir.display(),
                dir.display()
            );
        }
        let config = pour_common::RunConfig::load_run(dir)
            .with_context(|| format!("--resume {}: its config", dir.display()))?;
        config.validate()?;
        let done = episodes_done(dir);
        eprintln!(
            "resuming {}: {} {}, seed {}, after {done} episodes (its config.toml)",
            dir.display(),
            config.agent.algo,
            config.agent.obs,
            config.train.seed
        );
        return Ok(Target {
            config,
            run_dir: dir.clone(),
            resumed: Some(done),
        });
    }
    let config = resolve_config(a)?;
    let run_dir = default_run_dir(a, &config);
    if holds_run(&run_dir) {
        // A live run's owner is named first (the lock's refusal); a stopped run's lock is
        // free again at once.
        drop(pour_common::RunDir::new(&run_dir).lock("supervisor start")?);
        let stored = pour_common::RunConfig::load_run(&run_dir).ok();
        let what = stored.as_ref().map_or(String::new(), |c| {
            format!(
                " ({} {}, seed {}, {} episodes)",
                c.agent.algo,
                c.agent.obs,
                c.train.seed,
                episodes_done(&run_dir)
            )
        });
        let differs = match &stored {
            Some(c) => {
                let d = pour_common::config::differences(c, &config);
                if d.is_empty() {
                    "this start asks for the same config".to_owned()
                } else {
                    format!(
                        "this start's config differs (the run's vs this one's): {}",
                        d.join("; ")
                    )
                }
            }
            None => "its config.toml is missing or unreadable".to_owned(),
        };
        let fresh = if a.init_from.is_some() {
            "--init-from starts a new run: give a new --run-dir"
        } else {
            "to continue it: supervisor start --resume DIR (with its own config); for a new run: a new --run-dir, or remove DIR"
        };
        bail!(
            "{} already holds a run{what}; {differs}. {}",
            run_dir.display(),
            fresh.replace("DIR", &run_dir.display().to_string())
        );
    }
    Ok(Target {
        config,
        run_dir,
        resumed: None,
    })
}

/// The episode cap in all, and whether a resumed run has reached it already (said, and
/// nothing to train).
fn reached(t: &Target, episodes: Option<u64>) -> bool {
    let cap = episodes.unwrap_or(t.config.train.max_episodes);
    match t.resumed {
        Some(done) if done >= cap => {
            eprintln!(
                "{} already has {done} episodes (the cap is {cap}): nothing to train; --episodes N (in all) for more",
                t.run_dir.display()
            );
            true
        }
        _ => false,
    }
}

fn default_run_dir(a: &StartArgs, c: &pour_common::RunConfig) -> PathBuf {
    a.run_dir.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from(format!("runs/{}-{}-{secs}", c.agent.algo, c.agent.obs))
    })
}

fn duration_arg(d: Option<f64>) -> Result<Option<Duration>> {
    match d {
        Some(d) if !(d.is_finite() && d > 0.0) => bail!("--duration must be positive seconds"),
        d => Ok(d.map(Duration::from_secs_f64)),
    }
}

fn episodes_arg(e: Option<u64>) -> Result<Option<u64>> {
    if e == Some(0) {
        bail!("--episodes must be at least 1");
    }
    Ok(e)
}

/// Draws the run's learning curves from its `metrics.csv` into `<run_dir>/curves.png` (a
/// warning, not an error, when it cannot).
fn write_curves(run_dir: &std::path::Path, title: &str) {
    let run = pour_common::RunDir::new(run_dir);
    let metrics = run.metrics();
    if !metrics.exists() {
        return;
    }
    let png = run.curves();
    let drawn = pour_deploy::plot::read_metrics(&metrics)
        .and_then(|c| pour_deploy::plot::learning_curves(&png, title, &[("run".into(), c)], None));
    match drawn {
        Ok(()) => eprintln!("learning curves: {}", png.display()),
        Err(e) => eprintln!("warning: no learning curves: {e:#}"),
    }
}

/// `supervisor start --actors N`: the distributed run.
pub fn distributed(a: &StartArgs) -> ExitCode {
    let t = match target(a).and_then(|t| Ok((episodes_arg(a.episodes)?, t))) {
        Ok((episodes, t)) => {
            if reached(&t, episodes) {
                return ExitCode::SUCCESS;
            }
            t
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::FAILURE;
        }
    };
    let Target {
        config,
        run_dir,
        resumed,
    } = t;
    let label = format!(
        "{} {} ({} actors)",
        config.agent.algo, config.agent.obs, a.actors
    );
    let run = || -> Result<pour_deploy::runtime::Outcome> {
        let episodes = episodes_arg(a.episodes)?;
        let exe = std::env::current_exe().context("locating the supervisor binary")?;
        // Without --episodes a run ends after the config's `train.max_episodes` (1000, the
        // thesis's epoch count), summed over the actors; a resumed run's supervisor counts
        // this session's episodes, so the cap in all less those it had.
        let episodes = episodes
            .or(Some(config.train.max_episodes))
            .map(|n| n - resumed.unwrap_or(0));
        let hosts = match &a.listen {
            Some(endpoint) => {
                let link = pour_deploy::bridge::Link::new(endpoint, a.tls.as_deref())?;
                if link.tls.is_none() {
                    eprintln!("{}", pour_deploy::bridge::TCP_WARNING);
                }
                pour_deploy::runtime::HostMode::Listen(link)
            }
            None => pour_deploy::runtime::HostMode::Single,
        };
        let opts = pour_deploy::runtime::StartOptions {
            config,
            run_dir: run_dir.clone(),
            actors: a.actors,
            episodes,
            duration: duration_arg(a.duration)?,
            bin_dir: exe.parent().context("no folder")?.to_owned(),
            max_crashes: 5,
            progress: true,
            hosts,
            resumed_from: resumed,
        };
        pour_deploy::runtime::start(&opts)
    };
    let outcome = run();
    write_curves(&run_dir, &label);
    match outcome {
        Ok(o) => {
            if a.json {
                let summary = o.summary(pour_common::RunMode::Distributed, &run_dir);
                println!("{}", summary.to_json());
            } else {
                let f = &o.figures;
                println!(
                    "run ended ({}) after {:.0} s: {} episodes, {} env steps, {} updates; transitions {} published, {} received, {} dropped, {} lost; policy v{}; restarts: {} actors, {} learner, {} replay; recent outliers {:.2}{}",
                    o.ending.name(),
                    o.wall_s,
                    f.episodes,
                    f.env_steps,
                    f.updates,
                    f.transitions_published,
                    f.transitions_received,
                    f.transitions_dropped,
                    f.transitions_lost.map_or("?".into(), |n| n.to_string()),
                    f.policy_version,
                    f.actor_restarts,
                    f.learner_restarts,
                    f.replay_restarts,
                    f.mean_outliers_recent,
                    if f.stalls > 0 {
                        format!(
                            "; WARNING: learning stalled {} time(s) (no update for 10 s while the actors produced)",
                            f.stalls
                        )
                    } else {
                        String::new()
                    }
                );
            }
            ExitCode::from(o.ending.exit_code())
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// `supervisor start --serial`: trains in this process and prints a summary.
pub fn serial(a: &StartArgs) -> Result<bool> {
    use pour_deploy::serial::{self, Limits};
    if a.listen.is_some() {
        bail!("--listen needs a distributed run: other hosts cannot join a serial one");
    }
    let t = target(a)?;
    let duration = duration_arg(a.duration)?;
    let episodes = episodes_arg(a.episodes)?;
    if reached(&t, episodes) {
        return Ok(true);
    }
    let Target {
        config, run_dir, ..
    } = t;
    eprintln!(
        "serial training: {} {} seed {} in {}",
        config.agent.algo,
        config.agent.obs,
        config.train.seed,
        run_dir.display()
    );
    let limits = Limits {
        episodes,
        duration,
        stop: None,
    };
    let window = config.train.score_window;
    let summary = serial::train(&config, &run_dir, &limits, |p| {
        if p.episodes <= 3 || p.episodes.is_multiple_of(10) || p.episodes == p.max_episodes {
            eprintln!(
                "episode {:>4}/{}: {:>2} outliers of {:>2}, reward {:>7.1} | last {}: outliers {:>5.2}, reward {:>7.1}{} | {:>5.1} steps/s, {:>5.1} updates/s, replay {}{}",
                p.episodes,
                p.max_episodes,
                p.result.outliers,
                p.result.objects,
                p.result.reward,
                window.min(p.episodes as usize),
                p.mean_outliers_recent,
                p.mean_reward_recent,
                p.validation.map_or(String::new(), |v| format!(
                    " | validation (v{}): outliers {:.2}, {}, reward {:.1}{}",
                    v.policy_version,
                    v.mean_outliers,
                    match v.mean_abs_error {
                        Some(e) => format!("|in box − request| {e:.2}"),
                        None => format!("left in cup {:.2}", v.mean_in_cup),
                    },
                    v.mean_reward,
                    if v.cut_short() {
                        format!(
                            " (cut after {}/{}: cannot beat the best)",
                            v.episodes, v.planned
                        )
                    } else {
                        String::new()
                    }
                )),
                p.steps_per_s,
                p.updates_per_s,
                p.replay_len,
                p.losses
                    .map_or(String::new(), |l| format!(", critic loss {:.3}", l.critic)),
            );
        }
    })?;
    write_curves(
        &run_dir,
        &format!("{} {} (serial)", config.agent.algo, config.agent.obs),
    );
    if a.json {
        println!("{}", summary.to_json());
    } else {
        println!(
            "{} episodes, {} env steps, {} updates in {:.0} s (ended: {}); last {} episodes: {:.2} outliers, reward {:.1}; checkpoint {}",
            summary.episodes,
            summary.env_steps,
            summary.updates.unwrap_or(0),
            summary.wall_s,
            summary.ending.name(),
            window.min(summary.episodes as usize),
            summary.mean_outliers_recent,
            summary.extra["mean_reward_recent"]
                .as_f64()
                .unwrap_or(f64::NAN),
            summary
                .checkpoint
                .as_ref()
                .map_or(String::new(), |c| c.display().to_string())
        );
    }
    Ok(true)
}
