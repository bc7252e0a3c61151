//! One child process of a run ([`Proc`]), what it reported over its incarnations, and the
//! run's [`Figures`] summed from them.
use std::process::{Child, ExitStatus};
use std::time::Instant;

use pour_common::iox::{ProcessState, Role, StatsRecord};

/// One child process and what it reported.
pub(super) struct Proc {
    pub(super) role: Role,
    pub(super) id: u32,
    pub(super) child: Option<Child>,
    /// Process id of the current (or last) incarnation: only its records count.
    pub(super) pid: u32,
    /// The latest record from the current incarnation.
    pub(super) last: Option<StatsRecord>,
    /// Sums of the counters of earlier incarnations (restarted actors start from zero).
    pub(super) base: StatsRecord,
    pub(super) crashes: Vec<Instant>,
    pub(super) restart_at: Option<Instant>,
    pub(super) restarts: u64,
    /// Incarnations that ended unexpectedly (crashed, killed), over the whole run.
    pub(super) crashed: u64,
    /// An actor's episode numbers used by its earlier incarnations (a restart continues
    /// after them).
    pub(super) resume_episodes: u64,
    /// An actor's steps in the run's earlier sessions (a resumed run).
    pub(super) earlier_steps: u64,
    /// Set when it ended the run by itself (the learner's early stopping): not restarted.
    pub(super) finished: Option<ExitStatus>,
    /// An actor of a joined host: known only by the records its bridge forwards (its host's
    /// supervisor starts and restarts it).
    pub(super) remote: bool,
    /// A remote actor's counts over all its incarnations, as its host's supervisor last sent
    /// them: when present they count, not its records.
    pub(super) remote_totals: Option<crate::bridge::ActorTotals>,
}

impl Proc {
    /// Not started yet: `role` (`id` among the actors) with no record and no crashes.
    pub(super) fn new(role: Role, id: u32) -> Proc {
        Proc {
            role,
            id,
            child: None,
            pid: 0,
            last: None,
            base: StatsRecord::default(),
            crashes: Vec::new(),
            restart_at: None,
            restarts: 0,
            crashed: 0,
            resume_episodes: 0,
            earlier_steps: 0,
            finished: None,
            remote: false,
            remote_totals: None,
        }
    }

    /// Actor `id` of a joined host.
    pub(super) fn remote(id: u32) -> Proc {
        Proc {
            remote: true,
            ..Proc::new(Role::Actor, id)
        }
    }

    /// Its name in messages, logs and `status.json`.
    pub(super) fn name(&self) -> String {
        match self.role {
            Role::Replay => "replay".into(),
            Role::Learner => "learner".into(),
            Role::Actor => format!("actor-{}", self.id),
            Role::Bridge => "bridge".into(),
        }
    }

    /// The counters of all incarnations, with the gauges of the current one.
    pub(super) fn total(&self) -> StatsRecord {
        if let Some(t) = &self.remote_totals {
            return StatsRecord {
                episodes: t.episodes,
                env_steps: t.env_steps,
                transitions_published: t.published,
                policy_applied: t.policy_applied,
                recent_outliers: t.recent_outliers,
                recent_episodes: t.recent_episodes,
                env_steps_per_s: t.env_steps_per_s,
                ..self.last.unwrap_or(self.base)
            };
        }
        match &self.last {
            Some(l) => {
                let mut t = *l;
                add_cumulative(&mut t, &self.base);
                if self.role == Role::Learner {
                    // A restarted learner resumes from its last checkpoint and counts on from
                    // there: updates after that checkpoint were lost with the crash.
                    t.updates = l.updates;
                }
                if self.role == Role::Replay {
                    // A restarted replay recovers its predecessors' durable transitions from
                    // the log and counts them: its count covers the whole run (what it lost
                    // is missing from it, and shows as lost).
                    t.transitions_received = l.transitions_received;
                }
                t
            }
            None => self.base,
        }
    }

    /// Whether the current incarnation's latest record says it stopped in order.
    pub(super) fn stopped(&self) -> bool {
        if let Some(t) = &self.remote_totals {
            return t.stopped;
        }
        self.last
            .is_some_and(|l| l.state() == Ok(ProcessState::Stopped))
    }

    /// Folds the current incarnation into `base` (it died or is being replaced); records of
    /// its process id no longer count.
    pub(super) fn retire(&mut self) {
        if let Some(l) = self.last.take() {
            add_cumulative(&mut self.base, &l);
            if self.role == Role::Replay {
                self.base.transitions_received = l.transitions_received;
            }
            // Its last record names the episode of its last transition (numbers from
            // `resume_episodes` on); the next incarnation starts after it.
            self.resume_episodes += l.episodes + 1;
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
    sum.transitions_duplicate += r.transitions_duplicate;
    sum.updates = sum.updates.max(r.updates);
    // Versions never go back (a restarted learner goes on above its predecessor's): while the
    // learner restarts, its predecessor's last version stands.
    sum.policy_published = sum.policy_published.max(r.policy_published);
}

/// A local actor's totals, for a joined host's supervisor to send to the main host.
pub(super) fn actor_totals(p: &Proc) -> crate::bridge::ActorTotals {
    let t = p.total();
    crate::bridge::ActorTotals {
        published: t.transitions_published,
        episodes: t.episodes,
        env_steps: t.env_steps,
        policy_applied: t.policy_applied,
        recent_outliers: t.recent_outliers,
        recent_episodes: t.recent_episodes,
        env_steps_per_s: t.env_steps_per_s,
        restarts: p.restarts,
        crashed: p.crashed,
        stopped: p.stopped() && p.child.is_none(),
    }
}

/// How long learning may go without an update while the actors produce before the supervisor
/// warns that it stalls.
pub const STALL_AFTER: std::time::Duration = std::time::Duration::from_secs(10);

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
    /// Of the received, those a restarted replay recovered from the run's log.
    pub transitions_recovered: u64,
    /// Records actors sent again after a replay restart that the replay already held (not
    /// counted as received).
    pub transitions_duplicate: u64,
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
    /// Learner restarts.
    pub learner_restarts: u64,
    /// Replay restarts.
    pub replay_restarts: u64,
    /// Restarts of this host's bridge (a multi-host run).
    pub bridge_restarts: u64,
    /// Per host of a multi-host run (the main host first); empty on one host.
    pub hosts: Vec<HostFigures>,
    /// Set while learning stalls: seconds without a learner update while the actors produce
    /// (`STALL_AFTER` or more). The supervisor fills it in.
    pub stalled_s: Option<f64>,
    /// Stalls of learning seen so far (each warned of once).
    pub stalls: u64,
    /// Mean outliers over the actors' recent episodes.
    pub mean_outliers_recent: f64,
    /// Env steps per second (sum over actors).
    pub env_steps_per_s: f64,
    /// Updates per second.
    pub updates_per_s: f64,
    /// Transitions in the replay.
    pub replay_size: u64,
    /// Mean outliers of the learner's last greedy validation (NaN before the first).
    pub validation_outliers: f64,
    /// The policy version that validation ran on (0 before the first).
    pub validation_version: u64,
}

impl Figures {
    /// The figures of `procs`; `stopped`: every process has stopped, so the counts are final.
    pub(super) fn of(procs: &[Proc], stopped: bool) -> Figures {
        let mut f = Figures {
            actor_policy_min: u64::MAX,
            critic_loss: f64::NAN,
            validation_outliers: f64::NAN,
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
                    f.learner_restarts = p.restarts;
                    f.updates = t.updates;
                    f.policy_version = t.policy_published;
                    f.updates_per_s = t.updates_per_s;
                    f.critic_loss = t.critic_loss;
                    if t.validation_version > 0 {
                        f.validation_outliers = t.validation_outliers;
                        f.validation_version = t.validation_version;
                    }
                }
                Role::Bridge => f.bridge_restarts = p.restarts,
                Role::Replay => {
                    f.replay_restarts = p.restarts;
                    // The replay counts a refused record among those it received; here it is
                    // dropped only, so that published = received + dropped + lost counts it
                    // once (lost read low by the refused count before).
                    f.transitions_received =
                        t.transitions_received.saturating_sub(t.transitions_refused);
                    f.transitions_dropped = t.transitions_refused + t.sequence_gaps;
                    f.transitions_recovered = t.transitions_recovered;
                    f.transitions_duplicate = t.transitions_duplicate;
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
            "transitions_recovered": self.transitions_recovered,
            "transitions_duplicate": self.transitions_duplicate,
            "policy_version": self.policy_version,
            "actor_policy_min": self.actor_policy_min,
            "actor_restarts": self.actor_restarts,
            "learner_restarts": self.learner_restarts,
            "replay_restarts": self.replay_restarts,
            "bridge_restarts": self.bridge_restarts,
            "hosts": self.hosts.iter().map(HostFigures::to_json).collect::<Vec<_>>(),
            "learning_stalled_s": self.stalled_s,
            "learning_stalls": self.stalls,
            "mean_outliers_recent": finite(self.mean_outliers_recent),
            "env_steps_per_s": self.env_steps_per_s,
            "updates_per_s": self.updates_per_s,
            "replay_size": self.replay_size,
            "sink_waits": self.sink_waits,
            "critic_loss": finite(self.critic_loss),
            "validation_outliers": finite(self.validation_outliers),
            "validation_version": self.validation_version,
        })
    }
}

/// One host's share of a multi-host run: its actors' counts beside what the replay counted of
/// them, so `published = received + dropped + lost` holds per host as in total.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct HostFigures {
    /// The host's number (0: the main host).
    pub host: u32,
    /// Its name.
    pub name: String,
    /// Its actors seen so far.
    pub actors: u32,
    /// Transitions its actors published.
    pub transitions_published: u64,
    /// Of those, received by the replay.
    pub transitions_received: u64,
    /// Refused by the replay or missing inside a stream.
    pub transitions_dropped: u64,
    /// Sent again after a restart and already held (not in `received`).
    pub transitions_duplicate: u64,
    /// `published - received - dropped`, once the run has stopped.
    pub transitions_lost: Option<i64>,
    /// Episodes its actors finished.
    pub episodes: u64,
    /// The smallest policy version its live actors act with.
    pub actor_policy_min: u64,
    /// The learner's latest version minus `actor_policy_min`.
    pub policy_lag: u64,
    /// Restarts of its actors.
    pub actor_restarts: u64,
}

impl HostFigures {
    /// As JSON (in the summary's and `status`'s `hosts`).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "host": self.host,
            "name": self.name,
            "actors": self.actors,
            "transitions_published": self.transitions_published,
            "transitions_received": self.transitions_received,
            "transitions_dropped": self.transitions_dropped,
            "transitions_duplicate": self.transitions_duplicate,
            "transitions_lost": self.transitions_lost,
            "episodes": self.episodes,
            "actor_policy_min": self.actor_policy_min,
            "policy_lag": self.policy_lag,
            "actor_restarts": self.actor_restarts,
        })
    }
}

/// The per-host figures of a multi-host run: each actor goes to its host (`host_of`, with
/// `names` for their names), its counts beside the replay's count of it (`per_actor`).
pub(super) fn host_figures(
    procs: &[Proc],
    names: &[(u32, String)],
    host_of: impl Fn(u32) -> u32,
    per_actor: &std::collections::BTreeMap<u32, pour_replay::service::ActorCounts>,
    policy_version: u64,
    stopped: bool,
) -> Vec<HostFigures> {
    let mut hosts: Vec<HostFigures> = names
        .iter()
        .map(|(host, name)| HostFigures {
            host: *host,
            name: name.clone(),
            actor_policy_min: u64::MAX,
            ..Default::default()
        })
        .collect();
    for p in procs.iter().filter(|p| p.role == Role::Actor) {
        let h = host_of(p.id);
        let Some(f) = hosts.iter_mut().find(|f| f.host == h) else {
            continue;
        };
        let t = p.total();
        f.actors += 1;
        f.transitions_published += t.transitions_published;
        f.episodes += t.episodes;
        f.actor_restarts += p.restarts;
        f.actor_policy_min = f.actor_policy_min.min(t.policy_applied);
        if let Some(c) = per_actor.get(&p.id) {
            // A refused record counts as dropped, not also as received (see `figures`).
            f.transitions_received += c.received.saturating_sub(c.refused);
            f.transitions_dropped += c.refused + c.gaps;
            f.transitions_duplicate += c.duplicates;
        }
    }
    for f in &mut hosts {
        if f.actor_policy_min == u64::MAX {
            f.actor_policy_min = 0;
        }
        f.policy_lag = policy_version.saturating_sub(f.actor_policy_min);
        if stopped {
            f.transitions_lost = Some(
                f.transitions_published as i64
                    - f.transitions_received as i64
                    - f.transitions_dropped as i64,
            );
        }
    }
    hosts
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_refused_transition_counts_as_dropped_not_also_as_received() {
        let mut actor = Proc::new(Role::Actor, 0);
        actor.last = Some(StatsRecord {
            transitions_published: 10,
            ..Default::default()
        });
        let mut replay = Proc::new(Role::Replay, 0);
        // The replay took all 10 and refused 2 of them (bad records).
        replay.last = Some(StatsRecord {
            transitions_received: 10,
            transitions_refused: 2,
            ..Default::default()
        });
        let f = Figures::of(&[actor, replay], true);
        assert_eq!((f.transitions_received, f.transitions_dropped), (8, 2));
        assert_eq!(f.transitions_lost, Some(0));
    }
}
