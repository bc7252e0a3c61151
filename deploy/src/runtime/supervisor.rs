//! The [`Supervisor`] of one run: it spawns the children under the run's prefix and waits
//! until each is ready, monitors them (their stats records, their exits, `status.json`,
//! progress lines), restarts a crashed one with backoff (giving up after repeated crashes) and
//! shuts them down in order.
use std::collections::BTreeMap;
use std::fs;
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use iceoryx2::prelude::*;
use pour_common::iox::{self, Role, RunPrefix, StatsSubscriber};
use pour_learner::service::EXIT_EARLY_STOPPING;

use super::procs::{Figures, Proc, STALL_AFTER, actor_totals, host_figures};
use super::status::write_status;
use pour_common::{Ending, RunDir};

use super::{CRASH_WINDOW, HostMode, Outcome, READY_TIMEOUT, StartOptions};
use crate::bridge::Hosts;
use crate::bridge::join::EXIT_HUB_RESTARTED;

/// The children of a run and what the supervisor knows of them.
pub(super) struct Supervisor<'a> {
    opts: &'a StartOptions,
    /// Declared before `node`: dropped before it.
    stats: StatsSubscriber,
    node: Node<ipc::Service>,
    prefix: RunPrefix,
    /// The replay, the learner, then the actors by id.
    procs: Vec<Proc>,
    started: Instant,
    /// Ctrl-C or SIGTERM arrived while the children were starting.
    signalled: bool,
    /// Whether learning stalls.
    stall: StallWatch,
    /// Memory samples into `resources.csv`.
    sampler: Option<super::resources::Sampler>,
    /// A resumed run's actors' steps in its earlier sessions (from its log).
    earlier_steps: u64,
}

/// Watches for learning that stalls: no learner update for [`STALL_AFTER`] while the actors
/// take steps (a replay that serves nothing, a learner that waits forever).
#[derive(Default)]
struct StallWatch {
    /// Updates and env steps at the last update seen, and when.
    last: Option<(u64, u64, Instant)>,
    /// Since when learning stalls (set once warned).
    since: Option<Instant>,
    /// Stalls warned of.
    stalls: u64,
}

impl StallWatch {
    /// Folds in the figures `f`; once learning has begun (`begun`), fills in `f.stalled_s` and
    /// `f.stalls`, and warns once when a stall starts and when it ends.
    fn watch(&mut self, f: &mut Figures, begun: bool) {
        let now = Instant::now();
        match self.last {
            // Any change counts: a restarted learner resumes below its predecessor's count.
            Some((updates, _, _)) if f.updates != updates => {
                if let Some(since) = self.since.take() {
                    eprintln!(
                        "learning resumed after {:.0} s without an update (now {} updates)",
                        now.duration_since(since).as_secs_f64() + STALL_AFTER.as_secs_f64(),
                        f.updates
                    );
                }
                self.last = Some((f.updates, f.env_steps, now));
            }
            Some((_, steps, at)) => {
                let quiet = now.duration_since(at);
                if begun && quiet >= STALL_AFTER && f.env_steps > steps && self.since.is_none() {
                    self.since = Some(now);
                    self.stalls += 1;
                    eprintln!(
                        "warning: learning stalls: no learner update for {:.0} s while the actors took {} steps (updates {}, replay {} transitions); see logs/learner.log and logs/replay.log",
                        quiet.as_secs_f64(),
                        f.env_steps - steps,
                        f.updates,
                        f.replay_size
                    );
                }
                if self.since.is_some() {
                    f.stalled_s = Some(quiet.as_secs_f64());
                }
            }
            None => self.last = Some((f.updates, f.env_steps, now)),
        }
        f.stalls = self.stalls;
    }
}

impl<'a> Supervisor<'a> {
    /// The supervisor's node and stats subscriber under `prefix`; no child is started yet.
    pub(super) fn new(opts: &'a StartOptions, prefix: RunPrefix) -> Result<Supervisor<'a>> {
        let node = iox::node(&prefix, "supervisor")?;
        let _ = node.wait(Duration::ZERO);
        let stats = iox::stats_service(&node)?.subscriber()?;
        // The services first (each ready before the next starts), then the actors together.
        let services: Vec<(Role, u32)> = match &opts.hosts {
            HostMode::Single => vec![(Role::Replay, 0), (Role::Learner, 0)],
            HostMode::Listen(_) => vec![(Role::Replay, 0), (Role::Learner, 0), (Role::Bridge, 0)],
            HostMode::Joined(j) => vec![(Role::Bridge, j.host)],
        };
        let mut earlier_steps = 0;
        let mut procs: Vec<Proc> = services
            .into_iter()
            .chain(opts.actor_ids().map(|i| (Role::Actor, i)))
            .map(|(role, id)| Proc::new(role, id))
            .collect();
        if opts.resumed_from.is_some() {
            // Each actor goes on after the episodes and steps the run's log holds of it.
            let log_dir = RunDir::new(&opts.run_dir).transition_log();
            let files = pour_replay::refill::log_files(&log_dir, None);
            let before = pour_replay::refill::actor_progress(&files)
                .with_context(|| format!("reading the run's log {}", log_dir.display()))?;
            earlier_steps = before.values().map(|a| a.steps).sum();
            for p in procs.iter_mut().filter(|p| p.role == Role::Actor) {
                if let Some(a) = before.get(&p.id) {
                    (p.resume_episodes, p.earlier_steps) = (a.next_episode, a.steps);
                }
            }
            if opts.progress {
                eprintln!(
                    "resuming: {} actor(s) of the log go on after their episodes ({})",
                    before.len(),
                    before
                        .iter()
                        .map(|(id, a)| format!("actor {id}: {}", a.next_episode))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        Ok(Supervisor {
            opts,
            stats,
            node,
            prefix,
            procs,
            started: Instant::now(),
            signalled: false,
            stall: StallWatch::default(),
            sampler: None,
            earlier_steps,
        })
    }

    /// Takes the stats records that have arrived: each one counts for its process if it comes
    /// from the current incarnation and is newer than the last one taken.
    fn absorb(&mut self) -> Result<()> {
        for r in self.stats.drain()? {
            // A record with an unknown role or state is refused.
            let (Ok(role), Ok(_)) = (r.role(), r.state()) else {
                continue;
            };
            // An actor of a joined host (its bridge forwards its records): known from its
            // first record on; a new process id is its next incarnation.
            if role == Role::Actor && matches!(self.opts.hosts, HostMode::Listen(_)) {
                let known = self
                    .procs
                    .iter()
                    .position(|p| p.role == role && p.id == r.id);
                let i = known.unwrap_or_else(|| {
                    self.procs.push(Proc::remote(r.id));
                    self.procs.len() - 1
                });
                let p = &mut self.procs[i];
                if p.remote && p.pid != r.pid {
                    if p.pid != 0 {
                        p.retire();
                        p.restarts += 1;
                    }
                    p.pid = r.pid;
                }
            }
            if let Some(p) = self
                .procs
                .iter_mut()
                .find(|p| p.role == role && (role != Role::Actor || p.id == r.id))
                && p.pid == r.pid
                && p.last.is_none_or(|l| l.seq < r.seq)
            {
                p.last = Some(r);
            }
        }
        Ok(())
    }

    /// Starts the replay, then the learner, each once the one before is ready, then all the
    /// actors together, and waits until they are ready.
    pub(super) fn spawn_all(&mut self) -> Result<()> {
        for i in 0..self.procs.len() {
            launch(self.opts, &self.prefix, &mut self.procs[i])?;
            if self.procs[i].role == Role::Actor {
                continue; // actors start together, checked below
            }
            self.wait_ready(&[i])?;
        }
        let actor_idx: Vec<usize> = (0..self.procs.len())
            .filter(|i| self.procs[*i].role == Role::Actor)
            .collect();
        self.wait_ready(&actor_idx)?;
        self.prefix
            .restrict_to_owner()
            .context("restricting the run's shared memory to the user")?;
        self.sampler = Some(super::resources::Sampler::new(
            &self.opts.run_dir,
            &self.procs,
        )?);
        if self.opts.progress {
            let services = match &self.opts.hosts {
                HostMode::Single => "replay, learner".to_owned(),
                HostMode::Listen(e) => format!("replay, learner, bridge hub at {e}"),
                HostMode::Joined(j) => format!("bridge to {} (host {})", j.link, j.host),
            };
            eprintln!(
                "run {} started: {services} and {} actors ready in {:.1} s (prefix {})",
                self.opts.run_dir.display(),
                self.opts.actors,
                self.started.elapsed().as_secs_f64(),
                self.prefix.as_str()
            );
        }
        Ok(())
    }

    /// Waits until each process in `which` has sent a record. A signal ends the wait early
    /// (the run then ends with [`Ending::Signal`]); a process that exits while starting, or
    /// one not ready within [`READY_TIMEOUT`], kills every child and fails the run.
    fn wait_ready(&mut self, which: &[usize]) -> Result<()> {
        let start = Instant::now();
        loop {
            self.absorb()?;
            if which.iter().all(|i| self.procs[*i].last.is_some()) {
                return Ok(());
            }
            for &i in which {
                if let Some(c) = self.procs[i].child.as_mut()
                    && let Some(status) = c.try_wait()?
                {
                    let name = self.procs[i].name();
                    self.kill_all();
                    bail!(
                        "{name} exited while starting ({status}); see its log in the run directory's logs/"
                    );
                }
            }
            if self.node.wait(Duration::from_millis(50)).is_err() {
                self.signalled = true;
                return Ok(());
            }
            if start.elapsed() > READY_TIMEOUT {
                let late: Vec<String> = which
                    .iter()
                    .filter(|i| self.procs[**i].last.is_none())
                    .map(|i| self.procs[*i].name())
                    .collect();
                self.kill_all();
                bail!("{} not ready after {READY_TIMEOUT:?}", late.join(", "));
            }
        }
    }

    /// A joined host: writes its actors' totals for the bridge to send to the main host.
    fn write_actor_totals(&self) -> Result<()> {
        if let HostMode::Joined(_) = self.opts.hosts {
            let totals: BTreeMap<u32, crate::bridge::ActorTotals> = self
                .procs
                .iter()
                .filter(|p| p.role == Role::Actor)
                .map(|p| (p.id, actor_totals(p)))
                .collect();
            crate::bridge::write_atomic(
                &RunDir::new(&self.opts.run_dir).actor_totals(),
                &serde_json::to_string(&totals)?,
            )?;
        }
        Ok(())
    }

    /// The main host of several: takes the joined hosts' latest actor totals (an actor not
    /// seen yet is added).
    fn refresh_remote(&mut self) {
        if !matches!(self.opts.hosts, HostMode::Listen(_)) {
            return;
        }
        let hosts = Hosts::load(&self.opts.run_dir).unwrap_or_default();
        for h in &hosts.hosts {
            let file = RunDir::new(&self.opts.run_dir).host_actor_totals(h.host);
            for (id, t) in crate::bridge::read_totals(&file) {
                let i = match self
                    .procs
                    .iter()
                    .position(|p| p.role == Role::Actor && p.id == id)
                {
                    Some(i) => i,
                    None => {
                        self.procs.push(Proc::remote(id));
                        self.procs.len() - 1
                    }
                };
                let p = &mut self.procs[i];
                if p.remote {
                    p.restarts = t.restarts;
                    p.remote_totals = Some(t);
                }
            }
        }
    }

    /// The run's figures now (`stopped`: final), with the per-host ones of a multi-host run.
    fn figures(&mut self, stopped: bool) -> Figures {
        self.refresh_remote();
        let mut f = Figures::of(&self.procs, stopped);
        if let HostMode::Listen(_) = self.opts.hosts {
            let hosts = Hosts::load(&self.opts.run_dir).unwrap_or_default();
            let mut names = vec![(0, "main".to_owned())];
            names.extend(hosts.hosts.iter().map(|h| (h.host, h.name.clone())));
            let per_actor = pour_replay::service::read_per_actor(&self.opts.run_dir);
            f.hosts = host_figures(
                &self.procs,
                &names,
                |id| hosts.host_of_actor(id),
                &per_actor,
                f.policy_version,
                stopped,
            );
        }
        f
    }

    /// Kills and reaps every child (a start that failed).
    fn kill_all(&mut self) {
        for p in self.procs.iter_mut() {
            if let Some(mut c) = p.child.take() {
                let _ = c.kill();
                let _ = c.wait();
            }
        }
    }

    /// Watches the run until it should end, and says why: a signal, a stop request, a limit,
    /// the learner's early stopping or a process that kept crashing. Meanwhile it restarts
    /// crashed processes, rewrites `status.json` every second and prints progress every 2 s.
    pub(super) fn monitor(&mut self) -> Result<Ending> {
        let opts = self.opts;
        let dir = &opts.run_dir;
        let mut last_print = Instant::now();
        let mut last_status = Instant::now() - Duration::from_secs(10);
        loop {
            std::thread::sleep(Duration::from_millis(100));
            self.absorb()?;
            if self.signalled || self.node.wait(Duration::ZERO).is_err() {
                return Ok(Ending::Signal);
            }
            if RunDir::new(dir).stop_request().exists() {
                return Ok(Ending::StopRequest);
            }
            let mut f = self.figures(false);
            let begun = f.updates > 0 || f.replay_size >= opts.config.train.learning_starts as u64;
            self.stall.watch(&mut f, begun);
            if opts.episodes.is_some_and(|n| f.episodes >= n) {
                return Ok(Ending::Episodes);
            }
            if opts.duration.is_some_and(|d| self.started.elapsed() >= d) {
                return Ok(Ending::Duration);
            }
            let exited = self.exited()?;
            if let Some(ending) = self.restart(&exited)? {
                return Ok(ending);
            }
            if last_status.elapsed() >= Duration::from_secs(1) {
                last_status = Instant::now();
                if let Some(sampler) = self.sampler.as_mut()
                    && let Err(e) = sampler.tick(&self.procs, &self.prefix)
                {
                    eprintln!("warning: no memory sample: {e:#}");
                }
                // New shared memory appears as processes (re)start; keep it the user's alone.
                if let Err(e) = self.prefix.restrict_to_owner() {
                    eprintln!(
                        "warning: could not restrict the run's shared memory to the user: {e}"
                    );
                }
                write_status(dir, &f, &self.procs, self.started, true)?;
                self.write_actor_totals()?;
            }
            if opts.progress && last_print.elapsed() >= Duration::from_secs(2) {
                last_print = Instant::now();
                if let HostMode::Joined(j) = &opts.hosts {
                    eprintln!(
                        "{:>6.0} s | host {} | episodes {:>5} | recent outliers {:>5.2} | env {:>6.1} steps/s | published {:>7} | actors ≥ policy v{} | restarts {} actors, {} bridge",
                        self.started.elapsed().as_secs_f64(),
                        j.host,
                        f.episodes,
                        f.mean_outliers_recent,
                        f.env_steps_per_s,
                        f.transitions_published,
                        f.actor_policy_min,
                        f.actor_restarts,
                        f.bridge_restarts
                    );
                    continue;
                }
                eprintln!(
                    "{:>6.0} s | episodes {:>5} | recent outliers {:>5.2}{} | env {:>6.1} steps/s | {:>6.1} updates/s{} | replay {:>7} | policy v{} (actors ≥ v{}) | restarts {} actors, {} learner, {} replay",
                    self.started.elapsed().as_secs_f64(),
                    f.episodes,
                    f.mean_outliers_recent,
                    if f.validation_version > 0 {
                        format!(
                            " | validation {:.2} (v{})",
                            f.validation_outliers, f.validation_version
                        )
                    } else {
                        String::new()
                    },
                    f.env_steps_per_s,
                    f.updates_per_s,
                    f.stalled_s
                        .map_or(String::new(), |s| format!(" | LEARNING STALLED {s:.0} s")),
                    f.replay_size,
                    f.policy_version,
                    f.actor_policy_min,
                    f.actor_restarts,
                    f.learner_restarts,
                    f.replay_restarts
                );
                if f.hosts.len() > 1 {
                    let hosts: Vec<String> = f
                        .hosts
                        .iter()
                        .map(|h| {
                            format!(
                                "host {} ({}): {} actors, {} received, lag {}",
                                h.host, h.name, h.actors, h.transitions_received, h.policy_lag
                            )
                        })
                        .collect();
                    eprintln!("         {}", hosts.join(" | "));
                }
            }
        }
    }

    /// The processes that have exited since the last look (by index), with their status.
    /// Everything a dead process published is queued by now: it is taken here, before
    /// [`Supervisor::restart`] folds its counters away (nothing of it arrives later).
    fn exited(&mut self) -> Result<Vec<(usize, ExitStatus)>> {
        let mut exited = Vec::new();
        for (i, p) in self.procs.iter_mut().enumerate() {
            if let Some(child) = p.child.as_mut()
                && let Some(status) = child.try_wait()?
            {
                exited.push((i, status));
            }
        }
        if !exited.is_empty() {
            self.absorb()?;
        }
        Ok(exited)
    }

    /// Crash bookkeeping for the processes that `exited`, then restarts those whose backoff
    /// has passed. The learner's [`EXIT_EARLY_STOPPING`] is no crash: it ends the run
    /// ([`Ending::EarlyStopping`]). Any other exit is a crash, restarted after a backoff that
    /// doubles with each crash within [`CRASH_WINDOW`] (at most 32 s); a process that crashed
    /// more than `max_crashes` times in it ends the run ([`Ending::GaveUp`]).
    fn restart(&mut self, exited: &[(usize, ExitStatus)]) -> Result<Option<Ending>> {
        let opts = self.opts;
        let mut gave_up = None;
        let mut early_stopped = false;
        // A joined host's bridge that found the main host's hub restarted: the hub knows none
        // of the actors' streams, so the actors start new ones (killed, and restarted below
        // like any crashed actor; what they had not handed over counts as lost).
        if exited.iter().any(|(i, status)| {
            self.procs[*i].role == Role::Bridge
                && status.code() == Some(i32::from(EXIT_HUB_RESTARTED))
        }) {
            for p in self.procs.iter().filter(|p| p.role == Role::Actor) {
                if let Some(c) = &p.child {
                    eprintln!("{}: restarted with new streams for the new hub", p.name());
                    signal(c, libc::SIGKILL);
                }
            }
        }
        for (i, p) in self.procs.iter_mut().enumerate() {
            if let Some(&(_, status)) = exited.iter().find(|(e, _)| *e == i) {
                if p.role == Role::Learner && status.code() == Some(i32::from(EXIT_EARLY_STOPPING))
                {
                    eprintln!(
                        "learner: early stopping (no better validation, or windowed reward without validation, for train.patience episodes); ending the run"
                    );
                    p.child = None;
                    p.finished = Some(status);
                    early_stopped = true;
                    continue;
                }
                let now = Instant::now();
                p.child = None;
                p.crashed += 1;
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
                launch(opts, &self.prefix, p)?;
                p.restarts += 1;
            }
        }
        if early_stopped {
            return Ok(Some(Ending::EarlyStopping));
        }
        if let Some(name) = gave_up {
            eprintln!("error: {name} kept crashing; giving up and shutting the run down");
            return Ok(Some(Ending::GaveUp));
        }
        Ok(None)
    }

    /// Stops the run in order: the actors (each waits until the replay has taken all it
    /// sent), then the learner (it checkpoints), then the replay; each group gets SIGTERM and
    /// 60 s before it is killed. Says per process whether it exited cleanly: its last record
    /// says stopped and it exited with success, or it had ended the run by itself.
    pub(super) fn shutdown(&mut self) -> Result<BTreeMap<String, bool>> {
        let mut clean_exits = BTreeMap::new();
        // The main host of several stops the joined hosts first (its hub asks them to and
        // waits until they have); a joined host stops its actors, then its bridge.
        let order: &[Role] = match self.opts.hosts {
            HostMode::Single => &[Role::Actor, Role::Learner, Role::Replay],
            HostMode::Listen(_) => &[Role::Bridge, Role::Actor, Role::Learner, Role::Replay],
            HostMode::Joined(_) => &[Role::Actor, Role::Bridge],
        };
        for &role in order {
            let idx: Vec<usize> = (0..self.procs.len())
                .filter(|i| self.procs[*i].role == role)
                .collect();
            for &i in &idx {
                if let Some(c) = &self.procs[i].child {
                    signal(c, libc::SIGTERM);
                }
            }
            // The hub waits up to 90 s for the joined hosts.
            let grace = if role == Role::Bridge { 120 } else { 60 };
            let deadline = Instant::now() + Duration::from_secs(grace);
            for &i in &idx {
                let name = self.procs[i].name();
                if self.procs[i].remote {
                    // Stopped by its own host (before the hub exited): its totals say so.
                    self.absorb()?;
                    self.refresh_remote();
                    let p = &self.procs[i];
                    let crashed = p.remote_totals.map_or(p.restarts, |t| t.crashed);
                    clean_exits.insert(name, p.stopped() && crashed == 0);
                    continue;
                }
                let Some(mut child) = self.procs[i].child.take() else {
                    // A process that ended the run by itself exited cleanly; a crashed one did not.
                    let ok = self.procs[i].finished.is_some()
                        && self.procs[i].stopped()
                        && self.procs[i].crashed == 0;
                    clean_exits.insert(name, ok);
                    continue;
                };
                let status = loop {
                    if let Some(s) = child.try_wait()? {
                        break Some(s);
                    }
                    if Instant::now() >= deadline {
                        eprintln!("{name} did not stop within {grace} s; killing it");
                        let _ = child.kill();
                        let _ = child.wait();
                        break None;
                    }
                    // Records keep coming while it stops (a hub forwards the joined hosts' last).
                    self.absorb()?;
                    std::thread::sleep(Duration::from_millis(20));
                };
                // Its final record (stopped) was published before it exited.
                let wait_final = Instant::now();
                loop {
                    self.absorb()?;
                    if self.procs[i].stopped() || wait_final.elapsed() > Duration::from_secs(1) {
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                // A process that crashed at any time during the run did not exit cleanly, even
                // if its last incarnation did.
                let ok = status.is_some_and(|s| s.success())
                    && self.procs[i].stopped()
                    && self.procs[i].crashed == 0;
                clean_exits.insert(name, ok);
            }
            // A joined host's actors have stopped: their final totals, for the bridge's last
            // message.
            self.write_actor_totals()?;
        }
        Ok(clean_exits)
    }

    /// After [`Supervisor::shutdown`]: the final figures (written to `status.json`, no longer
    /// running), then the run's shared memory and `supervisor.pid` are removed.
    pub(super) fn finish(
        mut self,
        ending: Ending,
        clean_exits: BTreeMap<String, bool>,
    ) -> Result<Outcome> {
        let opts = self.opts;
        let dir = &opts.run_dir;
        self.absorb()?;
        let mut figures = self.figures(true);
        figures.stalls = self.stall.stalls;
        write_status(dir, &figures, &self.procs, self.started, false)?;
        let Supervisor {
            stats,
            node,
            prefix,
            started,
            earlier_steps,
            ..
        } = self;
        drop(stats);
        drop(node);
        let _ = prefix.remove_leftovers();
        let _ = fs::remove_file(RunDir::new(dir).supervisor_pid());
        Ok(Outcome {
            figures,
            ending,
            wall_s: started.elapsed().as_secs_f64(),
            clean_exits,
            earlier: opts.resumed_from.map(|e| (e, earlier_steps)),
        })
    }
}

/// Starts `p` (a new incarnation) under `prefix`, its output appended to `logs/<name>.log`.
fn launch(opts: &StartOptions, prefix: &RunPrefix, p: &mut Proc) -> Result<()> {
    let run_dir = RunDir::new(&opts.run_dir);
    fs::create_dir_all(run_dir.process_logs())?;
    let name = p.name();
    let log = fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(run_dir.process_log(&name))?;
    // A restarted process picks up where its predecessor left off: the replay recovers its
    // log, an actor continues its episode numbers, seeds and ε (the learner resumes from its
    // checkpoint by itself).
    let restart = p.crashed > 0;
    let mut cmd = match p.role {
        Role::Replay => {
            let mut c = Command::new(opts.bin_dir.join("replay"));
            c.arg("run");
            if restart {
                c.arg("--recover");
            }
            if opts.resumed_from.is_some() {
                c.arg("--refill");
            }
            c
        }
        Role::Learner => Command::new(opts.bin_dir.join("learner")),
        Role::Bridge => {
            let mut c = Command::new(opts.bin_dir.join("supervisor"));
            c.arg("bridge");
            match &opts.hosts {
                HostMode::Listen(link) => c
                    .arg("hub")
                    .args(link.args())
                    .args(["--local-actors", &opts.actors.to_string()]),
                HostMode::Joined(j) => c
                    .arg("join")
                    .args(j.link.args())
                    .args(["--host", &j.host.to_string()]),
                HostMode::Single => bail!("a bridge in a run of one host"),
            };
            c
        }
        Role::Actor => {
            let mut c = Command::new(opts.bin_dir.join("actor"));
            c.args(["run", "--id", &p.id.to_string()])
                .args(["--actors", &opts.actors_total().to_string()]);
            if restart || p.resume_episodes > 0 || p.earlier_steps > 0 {
                c.args(["--resume-episodes", &p.resume_episodes.to_string()])
                    .args([
                        "--resume-steps",
                        &(p.earlier_steps + p.base.env_steps).to_string(),
                    ]);
            }
            c
        }
    };
    cmd.arg("--run-dir")
        .arg(&opts.run_dir)
        .args(["--prefix", prefix.as_str()])
        .stdin(Stdio::null())
        .stdout(log.try_clone()?)
        .stderr(log);
    // A child outlives no supervisor: when the supervisor dies (SIGKILL, a crash), each child
    // gets SIGTERM and stops in order, instead of running on with nobody to restart it, stop
    // it or free the run (the next `start --resume` would find it holding the run).
    let supervisor = std::process::id() as libc::pid_t;
    // SAFETY: between fork and exec only async-signal-safe calls (prctl, getppid, kill).
    unsafe {
        cmd.pre_exec(move || {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            // The supervisor may have died before prctl: then the parent is another process.
            if libc::getppid() != supervisor {
                libc::kill(libc::getpid(), libc::SIGTERM);
            }
            Ok(())
        });
    }
    let child = cmd
        .spawn()
        .with_context(|| format!("starting {name} ({})", opts.bin_dir.display()))?;
    p.pid = child.id();
    p.child = Some(child);
    Ok(())
}

/// Sends `sig` to `child`.
fn signal(child: &Child, sig: i32) {
    // SAFETY: kill(2) on a pid we spawned and have not reaped; no memory is involved.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}
