//! The run directory (`runs/<name>/`): every file and folder of it named once, here, and its
//! one owner.
//!
//! | path | what | written by |
//! |---|---|---|
//! | `config.toml` | the resolved run config ([`RunDir::write_config`]) | the run's owner, once |
//! | `lock` | the owner: pid, start time, command ([`RunDir::lock`]) | the owner |
//! | `status.json` | the live figures, every second | the supervisor |
//! | `metrics.csv` | one row per episode | the learner loop |
//! | `curves.png` | learning curves from `metrics.csv` | `supervisor start`, at its end |
//! | `resources.csv` | every process's memory, every 10 s | the supervisor |
//! | `prefix` | the run's iceoryx2 prefix | the supervisor |
//! | `supervisor.pid` | the supervisor's pid while it runs | the supervisor |
//! | `stop`, `dump-request` | requests to the supervisor and the replay | `supervisor stop`, `dump` |
//! | `replay-actors.json` | the replay's per-actor counts | the replay |
//! | `resources.png` | the plot of `resources.csv` | `supervisor resources` |
//! | `hosts.json`, `host-<n>-actors.json` | a multi-host run's hosts and their actors | the main host's bridge |
//! | `actors.json` | a joined host's actor totals | the joined host's supervisor |
//! | `logs/<process>.log` | each process's output | the supervisor |
//! | `log/*.mcap` | every transition and episode | the replay, serial training |
//! | `dumps/*.mcap` | the replay's contents | the replay |
//! | `checkpoints/{latest,best}` | checkpoints | the learner loop |
//! | `checkpoints/validating` | the snapshot an evaluator scores | the learner loop |
//! | `checkpoints/versions` | policy versions reserved | the learner loop |
//!
//! **One owner at a time.** The command that runs a run (`supervisor start`, `supervisor join`,
//! `learner --from-dump`) holds an exclusive lock on `lock` for the run's life ([`RunLock`]);
//! a second one is refused with the owner's pid ([`LockError::Held`]). The lock is the
//! kernel's (`flock(2)` through [`std::fs::File::try_lock`]), so it goes with its process: a
//! lock file left by a process that died is stale, and the next owner takes it over and says
//! so ([`RunLock::took_over`]). `supervisor status` and `stop` need no lock.
use std::fs::{self, File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use crate::RunConfig;

/// The run directory `root`; see the module docs.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunDir {
    root: PathBuf,
}

impl RunDir {
    /// The run directory at `root` (nothing is created).
    pub fn new(root: impl Into<PathBuf>) -> RunDir {
        RunDir { root: root.into() }
    }

    /// The directory itself.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// `config.toml`: the resolved run config every process reads.
    pub fn config(&self) -> PathBuf {
        self.root.join("config.toml")
    }

    /// `lock`: the run's owner.
    pub fn lock_file(&self) -> PathBuf {
        self.root.join("lock")
    }

    /// `status.json`: the supervisor's live figures.
    pub fn status(&self) -> PathBuf {
        self.root.join("status.json")
    }

    /// `metrics.csv`: one row per finished episode.
    pub fn metrics(&self) -> PathBuf {
        self.root.join("metrics.csv")
    }

    /// `curves.png`: the learning curves.
    pub fn curves(&self) -> PathBuf {
        self.root.join("curves.png")
    }

    /// `resources.csv`: memory over time.
    pub fn resources(&self) -> PathBuf {
        self.root.join("resources.csv")
    }

    /// `resources.png`: the plot of `resources.csv`.
    pub fn resources_plot(&self) -> PathBuf {
        self.root.join("resources.png")
    }

    /// `hosts.json`: the hosts of a multi-host run (the main host's).
    pub fn hosts(&self) -> PathBuf {
        self.root.join("hosts.json")
    }

    /// `actors.json`: a joined host's totals of its actors, for its bridge to send.
    pub fn actor_totals(&self) -> PathBuf {
        self.root.join("actors.json")
    }

    /// `host-<host>-actors.json`: the main host's copy of joined host `host`'s actor totals.
    pub fn host_actor_totals(&self, host: u32) -> PathBuf {
        self.root.join(format!("host-{host}-actors.json"))
    }

    /// `bridge-refusals.json`: what the bridge hub refused of each joined host, by kind.
    pub fn bridge_refusals(&self) -> PathBuf {
        self.root.join("bridge-refusals.json")
    }

    /// `prefix`: the run's iceoryx2 prefix.
    pub fn prefix(&self) -> PathBuf {
        self.root.join("prefix")
    }

    /// `supervisor.pid`: the pid of the supervisor while it runs.
    pub fn supervisor_pid(&self) -> PathBuf {
        self.root.join("supervisor.pid")
    }

    /// `stop`: `supervisor stop` asks the supervisor to shut down by creating it.
    pub fn stop_request(&self) -> PathBuf {
        self.root.join("stop")
    }

    /// `dump-request`: `supervisor dump` asks the replay for a dump by writing its name here.
    pub fn dump_request(&self) -> PathBuf {
        self.root.join("dump-request")
    }

    /// `replay-actors.json`: the replay's counts per actor.
    pub fn replay_actors(&self) -> PathBuf {
        self.root.join("replay-actors.json")
    }

    /// `logs/`: each process's output.
    pub fn process_logs(&self) -> PathBuf {
        self.root.join("logs")
    }

    /// `logs/<name>.log`: the output of the process `name`.
    pub fn process_log(&self, name: &str) -> PathBuf {
        self.process_logs().join(format!("{name}.log"))
    }

    /// `log/`: the MCAP transition log.
    pub fn transition_log(&self) -> PathBuf {
        self.root.join("log")
    }

    /// `dumps/`: the replay's dumps.
    pub fn dumps(&self) -> PathBuf {
        self.root.join("dumps")
    }

    /// `dumps/<name>`.
    pub fn dump(&self, name: &str) -> PathBuf {
        self.dumps().join(name)
    }

    /// `checkpoints/`.
    pub fn checkpoints(&self) -> PathBuf {
        self.root.join("checkpoints")
    }

    /// `checkpoints/latest`: the newest checkpoint (a restarted learner resumes from it).
    pub fn latest_checkpoint(&self) -> PathBuf {
        self.checkpoints().join("latest")
    }

    /// `checkpoints/best`: the best validation's policy.
    pub fn best_checkpoint(&self) -> PathBuf {
        self.checkpoints().join("best")
    }

    /// `checkpoints/validating`: the snapshot an evaluator process scores.
    pub fn validating_checkpoint(&self) -> PathBuf {
        self.checkpoints().join("validating")
    }

    /// `checkpoints/versions`: the policy versions reserved so far.
    pub fn versions(&self) -> PathBuf {
        self.checkpoints().join("versions")
    }

    /// Writes the resolved config to `config.toml` (the run's one writer of it; readers use
    /// [`RunConfig::load_run`]).
    pub fn write_config(&self, config: &RunConfig) -> Result<(), RunDirError> {
        let path = self.config();
        fs::write(&path, config.to_toml()).map_err(|source| RunDirError::Io { path, source })
    }

    /// Takes the run's lock for `command` (a name for messages), creating the directory if
    /// needed: refused with the owner's pid while another process holds it; a lock left by a
    /// dead process is taken over ([`RunLock::took_over`] says whose it was).
    pub fn lock(&self, command: &str) -> Result<RunLock, LockError> {
        let io = |path: &Path| {
            let path = path.to_owned();
            move |source| LockError::Io { path, source }
        };
        fs::create_dir_all(&self.root).map_err(io(&self.root))?;
        let path = self.lock_file();
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io(&path))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                return Err(LockError::Held {
                    dir: self.root.clone(),
                    owner: read_owner(&mut file),
                });
            }
            Err(TryLockError::Error(source)) => return Err(LockError::Io { path, source }),
        }
        // Ours now. What the file still says is a previous owner that died holding it (an
        // owner that ends in order empties it).
        let took_over = read_owner(&mut file);
        let me = Owner {
            pid: std::process::id(),
            started_unix_s: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs()),
            command: command.to_owned(),
        };
        let write = |file: &mut File| -> std::io::Result<()> {
            file.set_len(0)?;
            file.seek(SeekFrom::Start(0))?;
            file.write_all(me.to_text().as_bytes())?;
            file.flush()
        };
        write(&mut file).map_err(io(&path))?;
        Ok(RunLock {
            file,
            took_over,
            owner: me,
        })
    }

    /// The process that owns the run now, if any (`supervisor status`): the lock's holder.
    pub fn owner(&self) -> Option<Owner> {
        let mut file = File::open(self.lock_file()).ok()?;
        match file.try_lock() {
            // Nobody holds it: no owner (whatever the file says is stale).
            Ok(()) => None,
            Err(TryLockError::WouldBlock) => read_owner(&mut file),
            Err(TryLockError::Error(_)) => None,
        }
    }

    /// The live run whose directory holds `path` or one of its folders, if any: a file
    /// written there would mix into that run's (`actor eval --record`).
    pub fn live_run_holding(path: &Path) -> Option<(RunDir, Owner)> {
        let start = if path.is_dir() { path } else { path.parent()? };
        let start = if start.as_os_str().is_empty() {
            Path::new(".")
        } else {
            start
        };
        // The folders need not exist yet (`--record runs/main/new/eval.mcap`): every ancestor
        // is looked at, the nearest first.
        let absolute = fs::canonicalize(start)
            .or_else(|_| std::path::absolute(start))
            .ok()?;
        absolute.ancestors().find_map(|dir| {
            let run = RunDir::new(dir);
            run.lock_file()
                .is_file()
                .then(|| run.owner().map(|o| (run.clone(), o)))
                .flatten()
        })
    }
}

fn read_owner(file: &mut File) -> Option<Owner> {
    let mut text = String::new();
    file.seek(SeekFrom::Start(0)).ok()?;
    file.read_to_string(&mut text).ok()?;
    Owner::parse(&text)
}

/// Who owns (or owned) a run directory: what its lock file says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Owner {
    /// The owner's process id.
    pub pid: u32,
    /// When it took the lock, s since the Unix epoch.
    pub started_unix_s: u64,
    /// The command it runs (`supervisor start`, …).
    pub command: String,
}

impl Owner {
    fn to_text(&self) -> String {
        format!(
            "pid = {}\nstarted_unix_s = {}\ncommand = {:?}\n",
            self.pid, self.started_unix_s, self.command
        )
    }

    fn parse(text: &str) -> Option<Owner> {
        let value = |key: &str| {
            text.lines().find_map(|l| {
                let (k, v) = l.split_once('=')?;
                (k.trim() == key).then(|| v.trim().to_owned())
            })
        };
        Some(Owner {
            pid: value("pid")?.parse().ok()?,
            started_unix_s: value("started_unix_s")
                .and_then(|v| v.parse().ok())
                .unwrap_or(0),
            command: value("command")
                .map(|c| c.trim_matches('"').to_owned())
                .unwrap_or_default(),
        })
    }
}

impl std::fmt::Display for Owner {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "`{}` (pid {}", self.command, self.pid)?;
        if self.started_unix_s > 0 {
            write!(f, ", since {} s after the epoch", self.started_unix_s)?;
        }
        f.write_str(")")
    }
}

/// The held lock of a run directory; released (and the lock file emptied) when dropped.
#[derive(Debug)]
pub struct RunLock {
    file: File,
    took_over: Option<Owner>,
    owner: Owner,
}

impl RunLock {
    /// The dead owner whose stale lock this one replaced, if any (the caller warns).
    pub fn took_over(&self) -> Option<&Owner> {
        self.took_over.as_ref()
    }

    /// This owner.
    pub fn owner(&self) -> &Owner {
        &self.owner
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Emptied, not removed: a file removed while another process waits to open it would
        // let two owners lock two different files. The kernel's lock goes with the file.
        let _ = self.file.set_len(0);
        let _ = self.file.unlock();
    }
}

/// A run directory that could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another live process owns the run.
    #[error(
        "{dir} belongs to a live run: {} owns it; wait for it to end, stop it (`supervisor stop --run-dir {dir}`), or use another --run-dir",
        owner.as_ref().map_or("another process".to_owned(), |o| o.to_string())
    )]
    Held {
        /// The run directory.
        dir: PathBuf,
        /// What its lock file says (None while the owner is still writing it).
        owner: Option<Owner>,
    },
    /// The lock file could not be made or read.
    #[error("locking {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

/// A run directory's file could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RunDirError {
    /// I/O.
    #[error("writing {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_naming_the_owner_and_released_on_drop() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path().join("run"));
        let first = run.lock("supervisor start").unwrap();
        assert!(first.took_over().is_none());
        // Another open file description (as another process has) cannot take it.
        let err = run.lock("supervisor start").unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains(&format!("pid {}", std::process::id())),
            "{msg}"
        );
        assert!(matches!(err, LockError::Held { owner: Some(_), .. }));
        assert_eq!(run.owner().map(|o| o.pid), Some(std::process::id()));
        let found = RunDir::live_run_holding(&run.root().join("log/eval.mcap")).map(|r| r.1.pid);
        assert_eq!(found, Some(std::process::id()));
        drop(first);
        assert!(run.owner().is_none());
        assert!(RunDir::live_run_holding(&run.root().join("eval.mcap")).is_none());
        let again = run.lock("learner --from-dump").unwrap();
        assert!(
            again.took_over().is_none(),
            "an owner that ended in order is not stale"
        );
    }

    #[test]
    fn a_stale_lock_is_taken_over_and_reported() {
        let dir = tempfile::tempdir().unwrap();
        let run = RunDir::new(dir.path());
        // What a killed owner leaves: its lines in the file, no lock held.
        fs::write(
            run.lock_file(),
            "pid = 4194999\nstarted_unix_s = 7\ncommand = \"supervisor start\"\n",
        )
        .unwrap();
        assert!(run.owner().is_none());
        let lock = run.lock("supervisor start").unwrap();
        let old = lock.took_over().unwrap();
        assert_eq!((old.pid, old.started_unix_s), (4194999, 7));
        assert_eq!(old.command, "supervisor start");
    }

    #[test]
    fn every_name_is_inside_the_run_and_distinct() {
        let run = RunDir::new("r");
        let files = [
            run.config(),
            run.lock_file(),
            run.status(),
            run.metrics(),
            run.curves(),
            run.resources(),
            run.prefix(),
            run.supervisor_pid(),
            run.stop_request(),
            run.dump_request(),
            run.replay_actors(),
            run.resources_plot(),
            run.hosts(),
            run.actor_totals(),
            run.host_actor_totals(1),
            run.process_logs(),
            run.transition_log(),
            run.dumps(),
            run.checkpoints(),
            run.latest_checkpoint(),
            run.best_checkpoint(),
            run.validating_checkpoint(),
            run.versions(),
        ];
        let mut names: Vec<_> = files.iter().collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), files.len());
        assert!(files.iter().all(|f| f.starts_with("r")));
    }
}
