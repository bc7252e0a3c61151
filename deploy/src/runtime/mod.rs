//! The distributed runtime (`supervisor start --actors N`): cleans up after dead runs, starts
//! the replay, the learner and N actors as child processes under a fresh iceoryx2 prefix, waits
//! until each is ready, shows progress from their own counters, restarts a crashed child with
//! backoff (giving up loudly after repeated crashes), and shuts down in order on Ctrl-C, SIGTERM,
//! `supervisor stop` or a limit: actors first (each waits until the replay has taken all it
//! sent), then the learner (it checkpoints), then the replay.
//!
//! The supervisor owns its run directory for the run's life ([`RunDir::lock`]: a second
//! `start` or `join` into it is refused with the owner's pid) and writes `config.toml`,
//! `prefix`, `supervisor.pid`, `status.json` (rewritten every second: what `supervisor status`
//! shows), `resources.csv` (every process's resident memory and the run's shared memory, every
//! 10 s) and `logs/<process>.log` ([`RunDir`] names them all).
use std::collections::BTreeMap;
use std::fs;
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use pour_common::{BestValidation, Ending, RunDir, RunMode, RunSummary, iox};

use pour_common::RunConfig;

mod cleanup;
mod procs;
mod resources;
mod status;
mod supervisor;

pub use cleanup::{clean_stale_runs, pid_alive};
pub use procs::Figures;
pub use resources::{Growth, SAMPLE_EVERY, flat as resources_flat, report as resources_report};
pub use status::{dump, status, stop};

use cleanup::new_prefix;
use supervisor::Supervisor;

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
    /// One host, the main host of several, or a joined host.
    pub hosts: HostMode,
    /// Continue the run in `run_dir` (`supervisor start --resume`), which had this many
    /// episodes: the replay refills its buffer from the run's log, each actor continues its
    /// episode numbers and steps (read from the log), the learner resumes from
    /// `checkpoints/latest` (as it always does); `episodes` and the summary count in all.
    pub resumed_from: Option<u64>,
}

/// Where a run's processes live.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum HostMode {
    /// All on this host.
    #[default]
    Single,
    /// The main host (replay, learner, its actors), reachable at the endpoint by joined hosts
    /// (`supervisor start --listen`): a bridge hub runs beside the replay.
    Listen(crate::bridge::Link),
    /// A joined host (`supervisor join`): its actors and the bridge to the main host.
    Joined(Joined),
}

/// What a joined host was given when it joined.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Joined {
    /// The main host's endpoint (and this host's certificates, over TLS).
    pub link: crate::bridge::Link,
    /// The host's number in the run.
    pub host: u32,
    /// Its first actor id.
    pub first_id: u32,
    /// Actors of the whole run.
    pub actors_total: u32,
}

impl StartOptions {
    /// The actor ids this host runs.
    pub fn actor_ids(&self) -> std::ops::Range<u32> {
        match &self.hosts {
            HostMode::Joined(j) => j.first_id..j.first_id + self.actors,
            _ => 0..self.actors,
        }
    }

    /// The actor count each actor is told (its exploration scale depends on it): the whole
    /// run's for a joined host.
    pub fn actors_total(&self) -> u32 {
        match &self.hosts {
            HostMode::Joined(j) => j.actors_total,
            _ => self.actors,
        }
    }
}

/// Window in which repeated crashes count toward giving up.
pub const CRASH_WINDOW: Duration = Duration::from_secs(120);
/// How long a process may take to become ready.
pub const READY_TIMEOUT: Duration = Duration::from_secs(120);

/// What a run ended with.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// Final figures.
    pub figures: Figures,
    /// Why it ended.
    pub ending: Ending,
    /// Wall time, s.
    pub wall_s: f64,
    /// Per process: whether it stopped in order (its last record [`iox::ProcessState::Stopped`])
    /// and exited cleanly.
    pub clean_exits: BTreeMap<String, bool>,
    /// A resumed run's episodes and env steps before this session (the figures are this
    /// session's; the summary counts in all).
    pub earlier: Option<(u64, u64)>,
}

impl Outcome {
    /// The run's summary ([`RunSummary`]): the shared keys from the figures, the best validation
    /// and final checkpoint of `run_dir` (a joined host has neither), and every other figure,
    /// `clean_exits` among them, as the mode's own keys.
    pub fn summary(&self, mode: RunMode, run_dir: &std::path::Path) -> RunSummary {
        let f = &self.figures;
        let mut s = RunSummary::new(mode, self.ending);
        s.wall_s = self.wall_s;
        let (episodes0, steps0) = self.earlier.unwrap_or((0, 0));
        s.episodes = episodes0 + f.episodes;
        s.env_steps = steps0 + f.env_steps;
        s.resumed_from_episode = self.earlier.map(|e| e.0);
        s.policy_version = f.policy_version;
        s.transitions_published = Some(f.transitions_published);
        s.actor_restarts = f.actor_restarts;
        s.mean_outliers_recent = f.mean_outliers_recent;
        if mode != RunMode::Joined {
            // A joined host's counts of what the replay received are the main host's.
            s.updates = Some(f.updates);
            s.transitions_received = Some(f.transitions_received);
            s.transitions_dropped = Some(f.transitions_dropped);
            s.transitions_lost = f.transitions_lost;
            let latest = pour_common::RunDir::new(run_dir).latest_checkpoint();
            if let Ok(state) = pour_learner::checkpoint::load_state(&latest) {
                s.best_validation = state
                    .best_validation
                    .map(|[not_in_box, reward]| BestValidation { not_in_box, reward });
                s.checkpoint = Some(latest);
            }
        }
        if let serde_json::Value::Object(m) = f.to_json() {
            s.extra = m;
        }
        s.extra
            .insert("clean_exits".into(), serde_json::json!(self.clean_exits));
        s
    }
}

/// Starts and supervises a run until it ends; see the module docs.
pub fn start(opts: &StartOptions) -> Result<Outcome> {
    if opts.actors == 0 {
        bail!("--actors must be at least 1");
    }
    if opts.actors_total() as usize > iox::qos::MAX_ACTORS {
        bail!(
            "a run may have at most {} actors (this one would have {})",
            iox::qos::MAX_ACTORS,
            opts.actors_total()
        );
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
    // Only the user: every file of the run (and of its children, who inherit the mask) is
    // created without group or other access, and the run directory is the user's alone.
    // SAFETY: umask(2) only sets this process's file mode mask.
    unsafe {
        libc::umask(0o077);
    }
    let dir = &opts.run_dir;
    let run = RunDir::new(dir);
    // The run's one owner, for its whole life: taken before anything in it is written.
    let command = match opts.hosts {
        HostMode::Joined(_) => "supervisor join",
        _ => "supervisor start",
    };
    let lock = run.lock(command)?;
    if let Some(old) = lock.took_over() {
        eprintln!("warning: took over the stale lock of {old}, which is gone");
    }
    {
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(dir, fs::Permissions::from_mode(0o700))
            .with_context(|| format!("making {} the user's alone", dir.display()))?;
    }
    let _ = fs::remove_file(run.stop_request());
    run.write_config(&opts.config)?;
    let prefix = new_prefix()?;
    fs::write(run.prefix(), prefix.as_str())?;
    fs::write(run.supervisor_pid(), std::process::id().to_string())?;

    let mut supervisor = Supervisor::new(opts, prefix)?;
    supervisor.spawn_all()?;
    let ending = supervisor.monitor()?;
    let clean_exits = supervisor.shutdown()?;
    let outcome = supervisor.finish(ending, clean_exits);
    drop(lock);
    outcome
}
