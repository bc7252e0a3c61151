//! The distributed runtime (`supervisor start --actors N`): cleans up after dead runs, starts
//! the replay, the learner and N actors as child processes under a fresh iceoryx2 prefix, waits
//! until each is ready, shows progress from their own counters, restarts a crashed child with
//! backoff (giving up loudly after repeated crashes), and shuts down in order on Ctrl-C, SIGTERM,
//! `supervisor stop` or a limit: actors first (each waits until the replay has taken all it
//! sent), then the learner (it checkpoints), then the replay.
//!
//! The run directory gets `config.toml`, `prefix`, `supervisor.pid`, `status.json` (rewritten
//! every second: what `supervisor status` shows) and `logs/<process>.log`.
use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2::prelude::*;
use pour_common::iox::{self, ProcessState, Role, RunPrefix, StatsRecord};
use pour_learner::service::EXIT_EARLY_STOPPING;

use crate::runconfig::RunConfig;

/// How a run is started.
#[derive(Debug, Clone)]
pub struct StartOptions {
    /// The resolved config.
    pub config: RunConfig,
    /// The run directory.
    pub run_dir: PathBuf,
    /// Actor processes.
    pub actors: u32,
    /// Stop after this many episodes in all.
    pub episodes: Option<u64>,
    /// Stop after this long.
    pub duration: Option<Duration>,
    /// Folder of the `actor`, `replay` and `learner` binaries.
    pub bin_dir: PathBuf,
    /// Crashes of one process within [`CRASH_WINDOW`] after which the run gives up.
    pub max_crashes: usize,
    /// Print progress lines.
    pub progress: bool,
}

/// Window in which repeated crashes count toward giving up.
pub const CRASH_WINDOW: Duration = Duration::from_secs(120);
/// How long a process may take to become ready.
pub const READY_TIMEOUT: Duration = Duration::from_secs(120);

/// Why a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// `--episodes` reached.
    Episodes,
    /// `--duration` elapsed.
    Duration,
    /// Ctrl-C or SIGTERM.
    Signal,
    /// `supervisor stop`.
    StopRequest,
    /// A process kept crashing.
    GaveUp,
    /// The learner stopped early: no better windowed reward for `train.patience` episodes.
    EarlyStopping,
}

impl Ending {
    /// Its name in summaries.
    pub fn name(self) -> &'static str {
        match self {
            Ending::Episodes => "episodes",
            Ending::Duration => "duration",
            Ending::Signal => "signal",
            Ending::StopRequest => "stop_request",
            Ending::EarlyStopping => "early_stopping",
            Ending::GaveUp => "gave_up_after_crashes",
        }
    }

    /// The supervisor's exit code for it.
    pub fn exit_code(self) -> u8 {
        match self {
            Ending::GaveUp => 2,
            Ending::Signal => 130,
            _ => 0,
        }
    }
}

/// One child process and what it reported.
struct Proc {
    role: Role,
    id: u32,
    child: Option<Child>,
    /// Process id of the current (or last) incarnation: only its records count.
    pid: u32,
    /// The latest record from the current incarnation.
    last: Option<StatsRecord>,
    /// Sums of the counters of earlier incarnations (restarted actors start from zero).
    base: StatsRecord,
    crashes: Vec<Instant>,
    restart_at: Option<Instant>,
    restarts: u64,
    /// Set when it ended the run by itself (the learner's early stopping): not restarted.
    finished: Option<std::process::ExitStatus>,
}

impl Proc {
    fn name(&self) -> String {
        match self.role {
            Role::Replay => "replay".into(),
            Role::Learner => "learner".into(),
            Role::Actor => format!("actor-{}", self.id),
        }
    }

    /// The counters of all incarnations, with the gauges of the current one.
    fn total(&self) -> StatsRecord {
        match &self.last {
            Some(l) => {
                let mut t = *l;
                add_cumulative(&mut t, &self.base);
                t
            }
            None => self.base,
        }
    }

    /// Whether the current incarnation's latest record says it stopped in order.
    fn stopped(&self) -> bool {
        self.last
            .is_some_and(|l| l.state() == Ok(ProcessState::Stopped))
    }

    /// Folds the current incarnation into `base` (it died or is being replaced); records of
    /// its process id no longer count.
    fn retire(&mut self) {
        if let Some(l) = self.last.take() {
            add_cumulative(&mut self.base, &l);
        }
        self.pid = 0;
    }
}

/// Adds to `sum` the counters of `r` that add up over a process's incarnations (a restarted
/// process counts from zero again; a restarted learner resumes its update count from its
/// checkpoint, so that one is a maximum).
fn add_cumulative(sum: &mut StatsRecord, r: &StatsRecord) {
    sum.episodes += r.episodes;
    sum.env_steps += r.env_steps;
    sum.transitions_published += r.transitions_published;
    sum.sink_waits += r.sink_waits;
    sum.transitions_received += r.transitions_received;
    sum.transitions_refused += r.transitions_refused;
    sum.sequence_gaps += r.sequence_gaps;
    sum.batches_served += r.batches_served;
    sum.priorities_refused += r.priorities_refused;
    sum.batches_refused += r.batches_refused;
    sum.updates = sum.updates.max(r.updates);
}

/// Figures of a run (the DESIGN.md keys).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Figures {
    /// Episodes finished by all actors.
    pub episodes: u64,
    /// Environment steps.
    pub env_steps: u64,
    /// Learner updates.
    pub updates: u64,
    /// Transitions the actors published.
    pub transitions_published: u64,
    /// Transitions the replay received.
    pub transitions_received: u64,
    /// Transitions the replay refused (bad record, layout or NaN) or found missing inside an
    /// actor's stream.
    pub transitions_dropped: u64,
    /// Transitions published that neither reached the replay nor were dropped: lost in a
    /// crash, so that `published = received + dropped + lost` exactly. Known once the run has
    /// stopped (`None` while it runs, when it would count what is in flight).
    pub transitions_lost: Option<i64>,
    /// Times the actors waited for the replay (a full stream or the rate limiter's window).
    pub sink_waits: u64,
    /// The learner's last critic loss (NaN before its first update).
    pub critic_loss: f64,
    /// Latest policy version published by the learner.
    pub policy_version: u64,
    /// Smallest policy version applied by a live actor.
    pub actor_policy_min: u64,
    /// Actor restarts.
    pub actor_restarts: u64,
    /// Mean outliers over the actors' recent episodes.
    pub mean_outliers_recent: f64,
    /// Env steps per second (sum over actors).
    pub env_steps_per_s: f64,
    /// Updates per second.
    pub updates_per_s: f64,
    /// Transitions in the replay.
    pub replay_size: u64,
}

impl Figures {
    /// The figures of `procs`; `stopped`: every process has stopped, so the counts are final.
    fn of(procs: &[Proc], stopped: bool) -> Figures {
        let mut f = Figures {
            actor_policy_min: u64::MAX,
            critic_loss: f64::NAN,
            ..Default::default()
        };
        // The actors' counters summed (as a restarted actor's incarnations are).
        let mut actors = StatsRecord::default();
        for p in procs {
            let t = p.total();
            match p.role {
                Role::Actor => {
                    add_cumulative(&mut actors, &t);
                    actors.recent_outliers += t.recent_outliers;
                    actors.recent_episodes += t.recent_episodes;
                    actors.env_steps_per_s += t.env_steps_per_s;
                    f.actor_restarts += p.restarts;
                    f.actor_policy_min = f.actor_policy_min.min(t.policy_applied);
                }
                Role::Learner => {
                    f.updates = t.updates;
                    f.policy_version = t.policy_published;
                    f.updates_per_s = t.updates_per_s;
                    f.critic_loss = t.critic_loss;
                }
                Role::Replay => {
                    f.transitions_received = t.transitions_received;
                    f.transitions_dropped = t.transitions_refused + t.sequence_gaps;
                    f.replay_size = t.replay_len;
                }
            }
        }
        f.episodes = actors.episodes;
        f.env_steps = actors.env_steps;
        f.transitions_published = actors.transitions_published;
        f.sink_waits = actors.sink_waits;
        f.env_steps_per_s = actors.env_steps_per_s;
        let (out_sum, out_n) = (actors.recent_outliers, actors.recent_episodes);
        if stopped {
            f.transitions_lost = Some(
                f.transitions_published as i64
                    - f.transitions_received as i64
                    - f.transitions_dropped as i64,
            );
        }
        if f.actor_policy_min == u64::MAX {
            f.actor_policy_min = 0;
        }
        f.mean_outliers_recent = if out_n > 0 {
            out_sum as f64 / out_n as f64
        } else {
            f64::NAN
        };
        f
    }

    /// As JSON (the summary and `supervisor status`).
    pub fn to_json(&self) -> serde_json::Value {
        let finite = |x: f64| {
            if x.is_finite() {
                serde_json::json!(x)
            } else {
                serde_json::Value::Null
            }
        };
        serde_json::json!({
            "episodes": self.episodes,
            "env_steps": self.env_steps,
            "updates": self.updates,
            "transitions_published": self.transitions_published,
            "transitions_received": self.transitions_received,
            "transitions_dropped": self.transitions_dropped,
            "transitions_lost": self.transitions_lost,
            "policy_version": self.policy_version,
            "actor_policy_min": self.actor_policy_min,
            "actor_restarts": self.actor_restarts,
            "mean_outliers_recent": finite(self.mean_outliers_recent),
            "env_steps_per_s": self.env_steps_per_s,
            "updates_per_s": self.updates_per_s,
            "replay_size": self.replay_size,
            "sink_waits": self.sink_waits,
            "critic_loss": finite(self.critic_loss),
        })
    }
}

/// What a run ended with.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Final figures.
    pub figures: Figures,
    /// Why it ended.
    pub ending: Ending,
    /// Wall time, s.
    pub wall_s: f64,
    /// Per process: whether it stopped in order (its last record [`ProcessState::Stopped`])
    /// and exited cleanly.
    pub clean_exits: BTreeMap<String, bool>,
}

/// A prefix for a new run: `run<supervisor pid>t<time>`, letters and digits only, so stale
/// ones can be recognised and their owner's liveness checked.
fn new_prefix() -> Result<RunPrefix> {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() % 1_000_000_000_000)
        .unwrap_or(0);
    Ok(RunPrefix::new(&format!(
        "run{}t{nanos}",
        std::process::id()
    ))?)
}

/// Removes the shared-memory leftovers of runs whose supervisor is dead. Returns how many runs
/// were cleaned.
pub fn clean_stale_runs() -> Result<usize> {
    let mut prefixes: Vec<(String, u32)> = Vec::new();
    for entry in fs::read_dir("/dev/shm").context("listing /dev/shm")? {
        let name = entry?.file_name().to_string_lossy().to_string();
        let Some(rest) = name.strip_prefix("pour_run") else {
            continue;
        };
        let Some((tag, _)) = rest.split_once('_') else {
            continue;
        };
        let Some((pid, _)) = tag.split_once('t') else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        let run = format!("run{tag}");
        if !prefixes.iter().any(|(p, _)| *p == run) {
            prefixes.push((run, pid));
        }
    }
    let mut cleaned = 0;
    for (run, pid) in prefixes {
        if pid_alive(pid) {
            continue;
        }
        let prefix = RunPrefix::new(&run)?;
        let config = prefix.config()?;
        let mut alive = false;
        let _ = Node::<ipc::Service>::list(&config, |state| {
            match state {
                NodeState::Alive(_) => alive = true,
                NodeState::Dead(view) => {
                    let _ = view.try_remove_stale_resources();
                }
                _ => {}
            }
            CallbackProgression::Continue
        });
        if !alive {
            prefix.remove_leftovers()?;
            cleaned += 1;
        }
    }
    Ok(cleaned)
}

/// Whether process `pid` is running (a zombie, exited but not yet reaped by its parent, is not).
pub fn pid_alive(pid: u32) -> bool {
    let Ok(stat) = fs::read_to_string(format!("/proc/{pid}/stat")) else {
        return false;
    };
    // The state follows the command name, which is in parentheses and may hold spaces.
    let state = stat
        .rsplit_once(')')
        .and_then(|(_, rest)| rest.trim_start().chars().next());
    !matches!(state, Some('Z' | 'X') | None)
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on a pid we spawned and have not reaped; no memory is involved.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

fn spawn(opts: &StartOptions, prefix: &RunPrefix, role: Role, id: u32) -> Result<Child> {
    let logs = opts.run_dir.join("logs");
    fs::create_dir_all(&logs)?;
    let name = match role {
        Role::Replay => "replay".to_string(),
        Role::Learner => "learner".to_string(),
        Role::Actor => format!("actor-{id}"),
    };
    let log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(logs.join(format!("{name}.log")))?;
    let mut cmd = match role {
        Role::Replay => {
            let mut c = Command::new(opts.bin_dir.join("replay"));
            c.arg("run");
            c
        }
        Role::Learner => Command::new(opts.bin_dir.join("learner")),
        Role::Actor => {
            let mut c = Command::new(opts.bin_dir.join("actor"));
            c.args(["run", "--id", &id.to_string()]);
            c
        }
    };
    cmd.arg("--run-dir")
        .arg(&opts.run_dir)
        .args(["--prefix", prefix.as_str()])
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    cmd.spawn()
        .with_context(|| format!("starting {name} ({})", opts.bin_dir.display()))
}

/// Starts and supervises a run until it ends; see the module docs.
pub fn start(opts: &StartOptions) -> Result<Outcome> {
    if opts.actors == 0 {
        bail!("--actors must be at least 1");
    }
    if opts.actors as usize > iox::qos::MAX_ACTORS {
        bail!("--actors must be at most {}", iox::qos::MAX_ACTORS);
    }
    for bin in ["actor", "replay", "learner"] {
        if !opts.bin_dir.join(bin).exists() {
            bail!(
                "{} is missing: build the workspace (`cargo build --release`)",
                opts.bin_dir.join(bin).display()
            );
        }
    }
    let cleaned = clean_stale_runs()?;
    if cleaned > 0 && opts.progress {
        eprintln!("cleaned the shared memory of {cleaned} dead run(s)");
    }
    let dir = &opts.run_dir;
    fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let _ = fs::remove_file(dir.join("stop"));
    fs::write(dir.join("config.toml"), opts.config.to_toml())?;
    let prefix = new_prefix()?;
    fs::write(dir.join("prefix"), prefix.as_str())?;
    fs::write(dir.join("supervisor.pid"), std::process::id().to_string())?;
    let node = iox::node(&prefix, "supervisor")?;
    let _ = node.wait(Duration::ZERO);
    let stats = iox::stats_service(&node)?.subscriber()?;

    let mut procs: Vec<Proc> = vec![(Role::Replay, 0), (Role::Learner, 0)]
        .into_iter()
        .chain((0..opts.actors).map(|i| (Role::Actor, i)))
        .map(|(role, id)| Proc {
            role,
            id,
            child: None,
            pid: 0,
            last: None,
            base: StatsRecord::default(),
            crashes: Vec::new(),
            restart_at: None,
            restarts: 0,
            finished: None,
        })
        .collect();
    let started = Instant::now();
    let mut signalled = false;
    let mut absorb = |procs: &mut Vec<Proc>| -> Result<()> {
        for r in stats.drain()? {
            // A record with an unknown role or state is refused.
            let (Ok(role), Ok(_)) = (r.role(), r.state()) else {
                continue;
            };
            if let Some(p) = procs
                .iter_mut()
                .find(|p| p.role == role && (role != Role::Actor || p.id == r.id))
                && p.pid == r.pid
                && p.last.is_none_or(|l| l.seq < r.seq)
            {
                p.last = Some(r);
            }
        }
        Ok(())
    };

    // Start in order, each once the one before is ready.
    for i in 0..procs.len() {
        let child = spawn(opts, &prefix, procs[i].role, procs[i].id)?;
        procs[i].pid = child.id();
        procs[i].child = Some(child);
        let is_actor = procs[i].role == Role::Actor;
        if is_actor {
            continue; // actors start together, checked below
        }
        wait_ready(&node, &mut procs, &mut absorb, &[i], &mut signalled)?;
    }
    let actor_idx: Vec<usize> = (2..procs.len()).collect();
    wait_ready(&node, &mut procs, &mut absorb, &actor_idx, &mut signalled)?;
    if opts.progress {
        eprintln!(
            "run {} started: replay, learner and {} actors ready in {:.1} s (prefix {})",
            dir.display(),
            opts.actors,
            started.elapsed().as_secs_f64(),
            prefix.as_str()
        );
    }

    let mut last_print = Instant::now();
    let mut last_status = Instant::now() - Duration::from_secs(10);
    let ending = loop {
        std::thread::sleep(Duration::from_millis(100));
        absorb(&mut procs)?;
        if signalled || node.wait(Duration::ZERO).is_err() {
            break Ending::Signal;
        }
        if dir.join("stop").exists() {
            break Ending::StopRequest;
        }
        let f = Figures::of(&procs, false);
        if opts.episodes.is_some_and(|n| f.episodes >= n) {
            break Ending::Episodes;
        }
        if opts.duration.is_some_and(|d| started.elapsed() >= d) {
            break Ending::Duration;
        }
        // Crashes and restarts. Everything a dead process published is queued by now: take it
        // before folding its counters away (nothing of it arrives later).
        let mut exited = Vec::new();
        for (i, p) in procs.iter_mut().enumerate() {
            if let Some(child) = p.child.as_mut()
                && let Some(status) = child.try_wait()?
            {
                exited.push((i, status));
            }
        }
        if !exited.is_empty() {
            absorb(&mut procs)?;
        }
        let mut gave_up = None;
        let mut early_stopped = false;
        for (i, p) in procs.iter_mut().enumerate() {
            if let Some(&(_, status)) = exited.iter().find(|(e, _)| *e == i) {
                if p.role == Role::Learner && status.code() == Some(i32::from(EXIT_EARLY_STOPPING))
                {
                    eprintln!(
                        "learner: early stopping (no better windowed reward for train.patience episodes); ending the run"
                    );
                    p.child = None;
                    p.finished = Some(status);
                    early_stopped = true;
                    continue;
                }
                let now = Instant::now();
                p.child = None;
                p.retire();
                p.crashes.retain(|t| now.duration_since(*t) < CRASH_WINDOW);
                p.crashes.push(now);
                let backoff = Duration::from_secs(1 << (p.crashes.len() - 1).min(5));
                eprintln!(
                    "{} exited unexpectedly ({status}); crash {} of {} allowed within {:?}; restarting in {:?} (log: logs/{}.log)",
                    p.name(),
                    p.crashes.len(),
                    opts.max_crashes,
                    CRASH_WINDOW,
                    backoff,
                    p.name()
                );
                if p.crashes.len() > opts.max_crashes {
                    gave_up = Some(p.name());
                    break;
                }
                p.restart_at = Some(now + backoff);
            }
            if p.child.is_none() && p.restart_at.is_some_and(|t| Instant::now() >= t) {
                p.restart_at = None;
                let child = spawn(opts, &prefix, p.role, p.id)?;
                p.pid = child.id();
                p.child = Some(child);
                p.restarts += 1;
            }
        }
        if early_stopped {
            break Ending::EarlyStopping;
        }
        if let Some(name) = gave_up {
            eprintln!("error: {name} kept crashing; giving up and shutting the run down");
            break Ending::GaveUp;
        }
        if last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            write_status(dir, &f, &procs, started, true)?;
        }
        if opts.progress && last_print.elapsed() >= Duration::from_secs(2) {
            last_print = Instant::now();
            eprintln!(
                "{:>6.0} s | episodes {:>5} | recent outliers {:>5.2} | env {:>6.1} steps/s | {:>6.1} updates/s | replay {:>7} | policy v{} (actors ≥ v{}) | restarts {}",
                started.elapsed().as_secs_f64(),
                f.episodes,
                f.mean_outliers_recent,
                f.env_steps_per_s,
                f.updates_per_s,
                f.replay_size,
                f.policy_version,
                f.actor_policy_min,
                f.actor_restarts
            );
        }
    };

    // Orderly shutdown: actors, then learner, then replay.
    let mut clean_exits = BTreeMap::new();
    for role in [Role::Actor, Role::Learner, Role::Replay] {
        let idx: Vec<usize> = (0..procs.len())
            .filter(|i| procs[*i].role == role)
            .collect();
        for &i in &idx {
            if let Some(c) = &procs[i].child {
                signal(c, libc::SIGTERM);
            }
        }
        let deadline = Instant::now() + Duration::from_secs(60);
        for &i in &idx {
            let name = procs[i].name();
            let Some(mut child) = procs[i].child.take() else {
                // A process that ended the run by itself exited cleanly; a crashed one did not.
                let ok = procs[i].finished.is_some() && procs[i].stopped();
                clean_exits.insert(name, ok);
                continue;
            };
            let status = loop {
                if let Some(s) = child.try_wait()? {
                    break Some(s);
                }
                if Instant::now() >= deadline {
                    eprintln!("{name} did not stop within 60 s; killing it");
                    let _ = child.kill();
                    let _ = child.wait();
                    break None;
                }
                std::thread::sleep(Duration::from_millis(20));
            };
            // Its final record (stopped) was published before it exited.
            let wait_final = Instant::now();
            loop {
                absorb(&mut procs)?;
                if procs[i].stopped() || wait_final.elapsed() > Duration::from_secs(1) {
                    break;
                }
                std::thread::sleep(Duration::from_millis(10));
            }
            let ok = status.is_some_and(|s| s.success()) && procs[i].stopped();
            clean_exits.insert(name, ok);
        }
    }
    absorb(&mut procs)?;
    let figures = Figures::of(&procs, true);
    write_status(dir, &figures, &procs, started, false)?;
    drop(stats);
    drop(node);
    let _ = prefix.remove_leftovers();
    let _ = fs::remove_file(dir.join("supervisor.pid"));
    Ok(Outcome {
        figures,
        ending,
        wall_s: started.elapsed().as_secs_f64(),
        clean_exits,
    })
}

fn wait_ready(
    node: &Node<ipc::Service>,
    procs: &mut Vec<Proc>,
    absorb: &mut impl FnMut(&mut Vec<Proc>) -> Result<()>,
    which: &[usize],
    signalled: &mut bool,
) -> Result<()> {
    let start = Instant::now();
    loop {
        absorb(procs)?;
        if which.iter().all(|i| procs[*i].last.is_some()) {
            return Ok(());
        }
        for &i in which {
            if let Some(c) = procs[i].child.as_mut()
                && let Some(status) = c.try_wait()?
            {
                let name = procs[i].name();
                for p in procs.iter_mut() {
                    if let Some(mut c) = p.child.take() {
                        let _ = c.kill();
                        let _ = c.wait();
                    }
                }
                bail!(
                    "{name} exited while starting ({status}); see its log in the run directory's logs/"
                );
            }
        }
        if node.wait(Duration::from_millis(50)).is_err() {
            *signalled = true;
            return Ok(());
        }
        if start.elapsed() > READY_TIMEOUT {
            let late: Vec<String> = which
                .iter()
                .filter(|i| procs[**i].last.is_none())
                .map(|i| procs[*i].name())
                .collect();
            for p in procs.iter_mut() {
                if let Some(mut c) = p.child.take() {
                    let _ = c.kill();
                    let _ = c.wait();
                }
            }
            bail!("{} not ready after {READY_TIMEOUT:?}", late.join(", "));
        }
    }
}

fn write_status(
    dir: &Path,
    f: &Figures,
    procs: &[Proc],
    started: Instant,
    running: bool,
) -> Result<()> {
    let mut v = f.to_json();
    let pids: BTreeMap<String, u32> = procs
        .iter()
        .filter(|p| p.child.is_some())
        .map(|p| (p.name(), p.pid))
        .collect();
    v["pids"] = serde_json::json!(pids);
    v["running"] = running.into();
    v["elapsed_s"] = started.elapsed().as_secs_f64().into();
    v["supervisor_pid"] = std::process::id().into();
    let tmp = dir.join("status.json.tmp");
    fs::write(&tmp, v.to_string())?;
    fs::rename(tmp, dir.join("status.json"))?;
    Ok(())
}

/// `supervisor status`: the run's figures as the supervisor last wrote them.
pub fn status(dir: &Path) -> Result<serde_json::Value> {
    let path = dir.join("status.json");
    let text = fs::read_to_string(&path)
        .with_context(|| format!("no status in {} (has a run started there?)", dir.display()))?;
    let mut v: serde_json::Value = serde_json::from_str(&text).context("reading status.json")?;
    let alive = fs::read_to_string(dir.join("supervisor.pid"))
        .ok()
        .and_then(|p| p.trim().parse::<u32>().ok())
        .is_some_and(pid_alive);
    v["running"] = (v["running"].as_bool().unwrap_or(false) && alive).into();
    Ok(v)
}

/// `supervisor stop`: asks the run's supervisor to shut down in order and waits for it.
pub fn stop(dir: &Path, timeout: Duration) -> Result<()> {
    let pid = fs::read_to_string(dir.join("supervisor.pid"))
        .ok()
        .and_then(|p| p.trim().parse::<u32>().ok())
        .with_context(|| format!("no running supervisor in {}", dir.display()))?;
    fs::write(dir.join("stop"), "")?;
    let start = Instant::now();
    while pid_alive(pid) {
        if start.elapsed() > timeout {
            bail!("the supervisor (pid {pid}) has not stopped after {timeout:?}");
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(())
}

/// `supervisor dump`: asks the run's replay to write its contents to `<run>/dumps/<name>` and
/// waits until the file is there.
pub fn dump(dir: &Path, timeout: Duration) -> Result<PathBuf> {
    let pid = fs::read_to_string(dir.join("supervisor.pid"))
        .ok()
        .and_then(|p| p.trim().parse::<u32>().ok())
        .filter(|p| pid_alive(*p))
        .with_context(|| format!("no running supervisor in {}", dir.display()))?;
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let name = format!("requested-{secs}.mcap");
    let path = dir.join("dumps").join(&name);
    fs::write(dir.join("dump-request"), &name)?;
    let start = Instant::now();
    while !path.exists() || dir.join("dump-request").exists() {
        if start.elapsed() > timeout || !pid_alive(pid) {
            bail!(
                "the replay did not write {} within {timeout:?}",
                path.display()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    Ok(path)
}
