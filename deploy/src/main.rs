//! `supervisor`: starts, watches, restarts and stops the processes of a pour run.
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, ExitCode, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use pour_common::cli::verdict;
use pour_common::iox::{self, RunPrefix};
use pour_common::{Algo, ObsMode};

/// Starts a pour run (replay, learner and N actors over iceoryx2 shared memory), shows its
/// progress, restarts crashed processes and shuts the run down in order.
#[derive(Parser)]
#[command(name = "supervisor", version)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Start a run: the README's main job is `supervisor start --actors 8`.
    Start {
        /// Actor processes to run.
        #[arg(long, default_value_t = 8)]
        actors: u32,
        /// Algorithm: td3, ddpg or ddqn.
        #[arg(long, default_value_t = Algo::Td3)]
        algo: Algo,
        /// Observation mode: nonvisual, nonvisual-kappa, cam1, cam2, cam1-cam2, structural.
        #[arg(long, default_value_t = ObsMode::NonvisualKappa)]
        obs: ObsMode,
        /// Config file (TOML); defaults to deploy/pour.toml.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run directory; defaults to runs/<timestamp>.
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Stop after this many episodes in all.
        #[arg(long)]
        episodes: Option<u64>,
        /// Stop after this many seconds.
        #[arg(long)]
        duration: Option<f64>,
        /// Run actor, replay and learner in this one process, deterministically.
        #[arg(long)]
        serial: bool,
        /// Seed of the run (overrides the config's `train.seed` and `agent.seed`).
        #[arg(long)]
        seed: Option<u64>,
        /// Print the end-of-run summary as one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Show a running run's progress.
    Status {
        /// The run directory.
        #[arg(long)]
        run_dir: Option<PathBuf>,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// Write a running run's replay contents to `<run-dir>/dumps/` (the MCAP format).
    Dump {
        /// The run directory.
        #[arg(long)]
        run_dir: Option<PathBuf>,
    },
    /// Stop a running run in order (actors, then learner checkpoint, then replay flush).
    Stop {
        /// The run directory.
        #[arg(long)]
        run_dir: Option<PathBuf>,
    },
    /// The learning benchmark: train the agents (serial), evaluate each on the testing
    /// setting, print the thesis-style table (median and best seed).
    BenchLearning {
        /// Output directory (one run directory per agent, results.json, table.md).
        #[arg(long, default_value = "runs/bench-learning")]
        out: PathBuf,
        /// Agents trained side by side.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
        /// Evaluation episodes per agent.
        #[arg(long, default_value_t = 200)]
        eval_episodes: u32,
        /// Cap on training episodes (default: the config's 1000, with early stopping).
        #[arg(long)]
        episodes: Option<u64>,
        /// Only these groups, by index in the protocol's order (0: TD3 non-visual κ ×5,
        /// 1: DDPG ×3, 2: DDQN ×3, 3: TD3 structural ×3).
        #[arg(long, value_delimiter = ',')]
        groups: Option<Vec<usize>>,
        /// Config file for training.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Only print the table of what `--out` already holds (a finished or cut-off run).
        #[arg(long)]
        report: bool,
    },
    /// The end-to-end benchmark: env steps/s and updates/s of distributed runs with 1, 2, 4, 8
    /// actors, with the rate limiter on (the learner bounds the env rate) and off.
    BenchScaling {
        /// Actor counts, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1,2,4,8")]
        actors: Vec<u32>,
        /// Seconds per run.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Output directory (one run directory per measurement).
        #[arg(long, default_value = "runs/bench-scaling")]
        out: PathBuf,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
    },
    /// The transport benchmark: transitions over iceoryx2 between two processes against an
    /// in-process crossbeam channel, throughput (saturated) and latency p50/p99 (paced).
    BenchTransport {
        /// Records in the saturated phase.
        #[arg(long, default_value_t = 200_000)]
        records: u64,
        /// Records in the paced (latency) phase.
        #[arg(long, default_value_t = 20_000)]
        paced: u64,
        /// Microseconds between paced records.
        #[arg(long, default_value_t = 50)]
        pace_us: u64,
        /// Print one JSON object.
        #[arg(long)]
        json: bool,
        /// Internal: act as the publishing process, in this prefix.
        #[arg(long, hide = true)]
        publisher: Option<String>,
    },
    /// Check that everything a run needs works on this machine: libtorch (learner), rapier3d
    /// (actor), MCAP (replay) and iceoryx2 shared memory between two processes.
    Selfcheck {
        /// Internal: act as the publishing process of the iceoryx2 check, in this run prefix.
        #[arg(long, hide = true)]
        iox_publisher: Option<String>,
    },
}

/// Records the iceoryx2 check streams: far more than the subscriber buffer, so the publisher
/// runs into backpressure many times.
const IOX_RECORDS: u64 = 100_000;
/// How long any one check may take before the watchdog kills it.
const CHECK_TIMEOUT: Duration = Duration::from_secs(120);

fn main() -> ExitCode {
    let result = match Cli::parse().command {
        Command::Start {
            serial: false,
            actors,
            algo,
            obs,
            config,
            run_dir,
            episodes,
            duration,
            seed,
            json,
        } => {
            return start_distributed(
                actors,
                StartArgs {
                    algo,
                    obs,
                    config,
                    run_dir,
                    episodes,
                    duration,
                    seed,
                    json,
                },
            );
        }
        Command::Start {
            serial: true,
            actors: _,
            algo,
            obs,
            config,
            run_dir,
            episodes,
            duration,
            seed,
            json,
        } => start_serial(StartArgs {
            algo,
            obs,
            config,
            run_dir,
            episodes,
            duration,
            seed,
            json,
        }),
        Command::Status { run_dir, json } => status(run_dir, json),
        Command::Stop { run_dir } => stop(run_dir),
        Command::Dump { run_dir } => run_dir
            .context("--run-dir is required")
            .and_then(|d| pour_deploy::runtime::dump(&d, Duration::from_secs(300)))
            .map(|p| {
                println!("{}", p.display());
                true
            }),
        Command::BenchLearning {
            out, report: true, ..
        } => {
            let outcomes = pour_deploy::bench::load(&out);
            outcomes.map(|o| {
                println!("{}", pour_deploy::bench::table(&o));
                !o.is_empty()
            })
        }
        Command::BenchLearning {
            out,
            jobs,
            eval_episodes,
            episodes,
            groups,
            config,
            report: false,
        } => bench_learning(
            pour_deploy::bench::Options {
                out,
                jobs,
                eval_episodes,
                episodes,
                config,
            },
            groups,
        ),
        Command::BenchScaling {
            actors,
            duration,
            out,
            json,
        } => bench_scaling(&actors, duration, &out, json),
        Command::BenchTransport {
            records,
            paced,
            pace_us,
            publisher: Some(prefix),
            ..
        } => pour_deploy::transport_bench::publisher(
            &prefix,
            records,
            paced,
            Duration::from_micros(pace_us),
        )
        .map(|()| true),
        Command::BenchTransport {
            records,
            paced,
            pace_us,
            json,
            publisher: None,
        } => bench_transport(records, paced, pace_us, json),
        Command::Selfcheck {
            iox_publisher: Some(prefix),
        } => iox_publisher(&prefix),
        Command::Selfcheck {
            iox_publisher: None,
        } => selfcheck(),
    };
    match result {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// What `start --serial` was given.
struct StartArgs {
    algo: Algo,
    obs: ObsMode,
    config: Option<PathBuf>,
    run_dir: Option<PathBuf>,
    episodes: Option<u64>,
    duration: Option<f64>,
    seed: Option<u64>,
    json: bool,
}

/// The config `start` uses: the file (or the defaults) with the command line's overrides.
fn resolve_config(a: &StartArgs) -> Result<pour_deploy::runconfig::RunConfig> {
    use pour_deploy::runconfig::RunConfig;
    let mut config = match &a.config {
        Some(path) => RunConfig::load(path)?,
        None => RunConfig::default(),
    };
    // The command line names the algorithm and observations; the config holds the numbers.
    config.agent.algo = a.algo;
    config.agent.obs = a.obs;
    if let Some(seed) = a.seed {
        config.train.seed = seed;
        config.agent.seed = seed;
    }
    config.validate()?;
    Ok(config)
}

fn default_run_dir(a: &StartArgs) -> PathBuf {
    a.run_dir.clone().unwrap_or_else(|| {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        PathBuf::from(format!("runs/{}-{}-{secs}", a.algo, a.obs))
    })
}

fn duration_arg(d: Option<f64>) -> Result<Option<Duration>> {
    match d {
        Some(d) if !(d.is_finite() && d > 0.0) => bail!("--duration must be positive seconds"),
        d => Ok(d.map(Duration::from_secs_f64)),
    }
}

/// `supervisor start --actors N`: the distributed run.
fn start_distributed(actors: u32, a: StartArgs) -> ExitCode {
    let run = || -> Result<pour_deploy::runtime::Outcome> {
        let config = resolve_config(&a)?;
        if a.episodes == Some(0) {
            bail!("--episodes must be at least 1");
        }
        let exe = std::env::current_exe().context("locating the supervisor binary")?;
        // Without --episodes a run ends after the config's `train.max_episodes` (1000, the
        // thesis's epoch count), summed over the actors.
        let episodes = a.episodes.or(Some(config.train.max_episodes));
        let opts = pour_deploy::runtime::StartOptions {
            config,
            run_dir: default_run_dir(&a),
            actors,
            episodes,
            duration: duration_arg(a.duration)?,
            bin_dir: exe.parent().context("no folder")?.to_owned(),
            max_crashes: 5,
            progress: true,
        };
        pour_deploy::runtime::start(&opts)
    };
    match run() {
        Ok(o) => {
            let mut v = o.figures.to_json();
            v["ending"] = o.ending.name().into();
            v["wall_s"] = o.wall_s.into();
            v["clean_exits"] = serde_json::json!(o.clean_exits);
            v["mode"] = "distributed".into();
            if a.json {
                println!("{v}");
            } else {
                let f = &o.figures;
                println!(
                    "run ended ({}) after {:.0} s: {} episodes, {} env steps, {} updates; transitions {} published, {} received, {} dropped, {} lost; policy v{}; {} actor restarts; recent outliers {:.2}",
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
                    f.mean_outliers_recent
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

fn status(run_dir: Option<PathBuf>, json: bool) -> Result<bool> {
    let dir = run_dir.context("--run-dir is required")?;
    let v = pour_deploy::runtime::status(&dir)?;
    if json {
        println!("{v}");
    } else {
        println!(
            "{}: {} | episodes {} | env steps {} | updates {} | transitions {} published, {} received, {} dropped, {} lost | policy v{} | restarts {} | recent outliers {}",
            dir.display(),
            if v["running"].as_bool() == Some(true) {
                "running"
            } else {
                "not running"
            },
            v["episodes"],
            v["env_steps"],
            v["updates"],
            v["transitions_published"],
            v["transitions_received"],
            v["transitions_dropped"],
            v["transitions_lost"],
            v["policy_version"],
            v["actor_restarts"],
            v["mean_outliers_recent"]
        );
    }
    Ok(true)
}

fn stop(run_dir: Option<PathBuf>) -> Result<bool> {
    let dir = run_dir.context("--run-dir is required")?;
    pour_deploy::runtime::stop(&dir, Duration::from_secs(300))?;
    println!("{}: stopped", dir.display());
    Ok(true)
}

/// `supervisor start --serial`: trains in this process and prints a summary.
fn start_serial(a: StartArgs) -> Result<bool> {
    use pour_deploy::serial::{self, Limits};
    let config = resolve_config(&a)?;
    let run_dir = default_run_dir(&a);
    let duration = duration_arg(a.duration)?;
    if a.episodes == Some(0) {
        bail!("--episodes must be at least 1");
    }
    eprintln!(
        "serial training: {} {} seed {} in {}",
        config.agent.algo,
        config.agent.obs,
        config.train.seed,
        run_dir.display()
    );
    let limits = Limits {
        episodes: a.episodes,
        duration,
        stop: None,
    };
    let window = config.train.score_window;
    let summary = serial::train(&config, &run_dir, &limits, |p| {
        if p.episodes <= 3 || p.episodes.is_multiple_of(10) || p.episodes == p.max_episodes {
            eprintln!(
                "episode {:>4}/{}: {:>2} outliers of {:>2}, reward {:>7.1} | last {}: outliers {:>5.2}, reward {:>7.1} | {:>5.1} steps/s, {:>5.1} updates/s, replay {}{}",
                p.episodes,
                p.max_episodes,
                p.result.outliers,
                p.result.total,
                p.result.reward,
                window.min(p.episodes as usize),
                p.mean_outliers_recent,
                p.mean_reward_recent,
                p.steps_per_s,
                p.updates_per_s,
                p.replay_len,
                p.losses
                    .map_or(String::new(), |l| format!(", critic loss {:.3}", l.critic)),
            );
        }
    })?;
    if a.json {
        println!("{}", summary.to_json());
    } else {
        println!(
            "{} episodes, {} env steps, {} updates in {:.0} s (stopped: {}); last {} episodes: {:.2} outliers, reward {:.1}; checkpoint {}",
            summary.episodes,
            summary.env_steps,
            summary.updates,
            summary.wall_s,
            summary.stop_reason.name(),
            window.min(summary.episodes as usize),
            summary.mean_outliers_recent,
            summary.mean_reward_recent,
            summary.checkpoint.display()
        );
    }
    Ok(true)
}

/// `supervisor bench-scaling`.
fn bench_scaling(actors: &[u32], duration: f64, out: &Path, json: bool) -> Result<bool> {
    use pour_deploy::runconfig::RunConfig;
    use pour_deploy::runtime::{StartOptions, start};
    if !(duration.is_finite() && duration > 0.0) {
        bail!("--duration must be positive seconds");
    }
    let exe = std::env::current_exe()?;
    let mut rows = Vec::new();
    for limiter in [true, false] {
        for &n in actors {
            let mut config = RunConfig::default();
            config.limiter.enabled = limiter;
            let run_dir = out.join(format!(
                "actors{n}-limiter-{}",
                if limiter { "on" } else { "off" }
            ));
            let _ = std::fs::remove_dir_all(&run_dir);
            let o = start(&StartOptions {
                config,
                run_dir,
                actors: n,
                episodes: None,
                duration: Some(Duration::from_secs_f64(duration)),
                bin_dir: exe.parent().context("no folder")?.to_owned(),
                max_crashes: 5,
                progress: false,
            })?;
            let f = &o.figures;
            eprintln!(
                "actors {n}, limiter {}: {:.1} env steps/s, {:.1} updates/s over {:.0} s",
                if limiter { "on" } else { "off" },
                f.env_steps as f64 / o.wall_s,
                f.updates as f64 / o.wall_s,
                o.wall_s
            );
            rows.push((
                limiter,
                n,
                f.env_steps as f64 / o.wall_s,
                f.updates as f64 / o.wall_s,
                f.transitions_dropped,
            ));
        }
    }
    let base = |limiter: bool| {
        rows.iter()
            .find(|r| r.0 == limiter && r.1 == actors[0])
            .map_or(1.0, |r| r.2)
    };
    if json {
        let v: Vec<_> = rows
            .iter()
            .map(|r| serde_json::json!({"limiter": r.0, "actors": r.1, "env_steps_per_s": r.2, "updates_per_s": r.3, "transitions_dropped": r.4, "env_speedup": r.2 / base(r.0)}))
            .collect();
        println!("{}", serde_json::json!({"scaling": v}));
    } else {
        println!(
            "| rate limiter | actors | env steps/s | updates/s | env speed-up vs {} actor(s) | dropped |\n|---|---|---|---|---|---|",
            actors[0]
        );
        for r in &rows {
            println!(
                "| {} | {} | {:.1} | {:.1} | {:.2} | {} |",
                if r.0 { "on" } else { "off" },
                r.1,
                r.2,
                r.3,
                r.2 / base(r.0),
                r.4
            );
        }
    }
    Ok(true)
}

/// `supervisor bench-transport`.
fn bench_transport(records: u64, paced: u64, pace_us: u64, json: bool) -> Result<bool> {
    if records == 0 {
        bail!("--records must be at least 1");
    }
    let exe = std::env::current_exe()?;
    let (iox, ch) =
        pour_deploy::transport_bench::run(&exe, records, paced, Duration::from_micros(pace_us))?;
    let ratio = ch.records_per_s / iox.records_per_s;
    if json {
        println!(
            "{}",
            serde_json::json!({
                "record_bytes": std::mem::size_of::<pour_common::wire::TransitionRecord>(),
                "iceoryx2": {"records_per_s": iox.records_per_s, "p50_us": iox.p50_us, "p99_us": iox.p99_us, "received": iox.received},
                "crossbeam": {"records_per_s": ch.records_per_s, "p50_us": ch.p50_us, "p99_us": ch.p99_us, "received": ch.received},
                "crossbeam_over_iceoryx2": ratio,
            })
        );
    } else {
        println!(
            "transitions of {} bytes, {records} saturated + {paced} paced (every {pace_us} µs)",
            std::mem::size_of::<pour_common::wire::TransitionRecord>()
        );
        println!("| transport | records/s | p50 µs | p99 µs |\n|---|---|---|---|");
        for (name, r) in [
            ("iceoryx2, two processes", &iox),
            ("crossbeam, two threads", &ch),
        ] {
            println!(
                "| {name} | {:.0} | {:.1} | {:.1} |",
                r.records_per_s, r.p50_us, r.p99_us
            );
        }
        println!("crossbeam is {ratio:.2}× iceoryx2's throughput");
    }
    Ok(true)
}

/// `supervisor bench-learning`.
fn bench_learning(opts: pour_deploy::bench::Options, groups: Option<Vec<usize>>) -> Result<bool> {
    use pour_deploy::bench;
    let mut jobs = bench::protocol();
    if let Some(g) = groups {
        let names: Vec<String> = {
            let mut n: Vec<String> = Vec::new();
            for j in &jobs {
                if !n.contains(&j.group) {
                    n.push(j.group.clone());
                }
            }
            n
        };
        if let Some(bad) = g.iter().find(|i| **i >= names.len()) {
            bail!(
                "--groups {bad}: there are {} groups (0..{})",
                names.len(),
                names.len() - 1
            );
        }
        jobs.retain(|j| g.iter().any(|i| names[*i] == j.group));
    }
    let outcomes = bench::run(jobs, &opts)?;
    let table = bench::table(&outcomes);
    std::fs::write(opts.out.join("table.md"), &table)?;
    println!("{table}");
    Ok(!outcomes.is_empty())
}

/// Runs every check, printing one line each; true when all pass.
fn selfcheck() -> Result<bool> {
    let exe = std::env::current_exe().context("locating the supervisor binary")?;
    let bin_dir = exe
        .parent()
        .context("the supervisor binary has no folder")?;
    let mut all_ok = true;
    for name in ["learner", "actor", "replay"] {
        let ok = run_binary_check(bin_dir, name)?;
        all_ok &= ok;
    }
    let ok = iox_check(&exe)?;
    all_ok &= ok;
    println!(
        "selfcheck: {}",
        if all_ok {
            "all checks passed"
        } else {
            "SOME CHECKS FAILED"
        }
    );
    Ok(all_ok)
}

/// Runs `<bin_dir>/<name> selfcheck` under the watchdog and passes its report through.
fn run_binary_check(bin_dir: &Path, name: &str) -> Result<bool> {
    let path = bin_dir.join(name);
    if !path.exists() {
        bail!(
            "{} not found: the supervisor runs its sibling binaries; build them all with `cargo build --release`",
            path.display()
        );
    }
    let child = Process::new(&path)
        .arg("selfcheck")
        .stdin(Stdio::null())
        .spawn()
        .with_context(|| format!("starting {}", path.display()))?;
    let ok = wait_with_watchdog(child, CHECK_TIMEOUT, name)?;
    if !ok {
        println!("{name}: selfcheck FAILED");
    }
    Ok(ok)
}

/// Waits for a child, killing it after `timeout`; true when it exited successfully.
fn wait_with_watchdog(mut child: Child, timeout: Duration, what: &str) -> Result<bool> {
    let start = Instant::now();
    loop {
        if let Some(status) = child
            .try_wait()
            .with_context(|| format!("waiting for {what}"))?
        {
            return Ok(status.success());
        }
        if start.elapsed() > timeout {
            child.kill().ok();
            child.wait().ok();
            println!("{what}: killed after {timeout:?} without finishing");
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The iceoryx2 check: this process subscribes, a second supervisor process publishes.
fn iox_check(exe: &Path) -> Result<bool> {
    let prefix = RunPrefix::unique("selfcheck");
    let node = iox::node(&prefix, "selfcheck-subscriber")?;
    let service = iox::probe_service(&node, "selfcheck")?;
    let receiver = service.receiver()?;
    let child = Process::new(exe)
        .args(["selfcheck", "--iox-publisher", prefix.as_str()])
        .stdin(Stdio::null())
        .spawn()
        .context("starting the publishing process")?;
    let child_pid = child.id();
    let start = Instant::now();
    let received = receiver.receive(IOX_RECORDS, CHECK_TIMEOUT);
    let elapsed = start.elapsed();
    if received.is_ok() {
        receiver.acknowledge()?;
    }
    let child_ok = wait_with_watchdog(child, Duration::from_secs(30), "iceoryx2 publisher")?;
    drop((receiver, service, node));
    prefix.remove_leftovers().ok();
    let report = received?;
    let ok = child_ok
        && report.received == IOX_RECORDS
        && report.intact == IOX_RECORDS
        && report.in_order == IOX_RECORDS
        && report.senders == [child_pid];
    println!(
        "iceoryx2: {} of {} records from process {} arrived intact and in order through a {}-record buffer ({:.0} records/s): {}",
        report.intact.min(report.in_order),
        IOX_RECORDS,
        child_pid,
        iox::qos::PROBE.subscriber_buffer,
        report.received as f64 / elapsed.as_secs_f64(),
        verdict(ok)
    );
    Ok(ok)
}

/// The publishing side of [`iox_check`], run in a second process.
fn iox_publisher(prefix: &str) -> Result<bool> {
    let prefix = RunPrefix::new(prefix)?;
    let node = iox::node(&prefix, "selfcheck-publisher")?;
    let service = iox::probe_service(&node, "selfcheck")?;
    let sender = service.sender()?;
    sender.send_sequence(IOX_RECORDS)?;
    sender.wait_for_ack(CHECK_TIMEOUT)?;
    Ok(true)
}
