//! The main host's end of the bridge (`supervisor bridge hub`, started by `supervisor start
//! --listen ENDPOINT`): it answers joining hosts (actor ids, the run's config), takes their
//! actors' transitions, episodes and stats from zenoh and hands them to this host's replay and
//! supervisor over iceoryx2, as if the actors were local, and sends the replay's acks and the
//! learner's weights back.
//!
//! Each remote actor stream (a host and its actor's transitions sender there) gets its own
//! iceoryx2 sender here, so the replay sees one stream per remote actor process, with that
//! actor's own sequence numbers: the replay's gap and duplicate checks, its acks and the actors'
//! resends after a restart work across hosts unchanged. A record that comes ahead of its stream
//! (the joined bridge restarted: the actor's blocked send reaches the new bridge before the
//! resends of what the old one lost) waits here until the resends fill the hole, so no record
//! is counted missing that is on its way.
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use pour_common::iox::run::{self, Ack};
use pour_common::iox::{
    self, ProcessState, Role, RunPrefix, Sender, SenderId, StatsRecord, WeightsSubscriber,
};
use pour_common::wire::TransitionRecord;
use zenoh::Wait;

use super::admit::{self, HostRefusals, Refusal};
use super::reorder::Reorder;
use super::wire::{self, Frame};
use super::{Hosts, JoinReply, JoinRequest, Link, keys, now_ns, session};

/// The most records held back per stream waiting for a hole to fill; beyond it (or after
/// [`HOLD_LIMIT`]) they go on and the replay counts the hole.
const MAX_HELD: usize = 4096;
/// The longest a record waits for a hole before it.
const HOLD_LIMIT: Duration = Duration::from_secs(20);
/// A hole waited this long: the host is asked to send again (at most this often per host).
const RESEND_AFTER: Duration = Duration::from_secs(1);
/// A joined host not heard from for this long is not waited for at shutdown.
const HOST_SILENT: Duration = Duration::from_secs(10);
/// How long the hub, every joined host stopped, still answers their `Stopped` (sent again until
/// it answers) with [`Frame::Bye`] before it ends: its own close, over QUIC, drops what it has
/// not sent yet.
const BYE_LINGER: Duration = Duration::from_secs(1);
/// How long the hub waits for the joined hosts to stop in order.
const STOP_HOSTS: Duration = Duration::from_secs(90);
/// The shortest time between two weight messages to the joined hosts. The learner publishes
/// after every update (hundreds a second, ~0.5 MB each for the thesis's networks); the remote
/// actors get the newest version at most this often, which adds at most this much to their
/// policy lag.
pub const WEIGHTS_EVERY: Duration = Duration::from_millis(50);

/// One remote actor stream.
struct Stream {
    host: u32,
    remote: u128,
    sender: Sender<TransitionRecord>,
    /// Its records back in sequence order.
    order: Reorder<Box<TransitionRecord>>,
}

impl Stream {
    /// Takes a record: hands it, and the held ones it lets through, to the replay in order.
    fn take(
        &mut self,
        record: Box<TransitionRecord>,
        counts: &mut Counts,
        stop: &dyn Fn() -> bool,
    ) {
        let mut out = Vec::new();
        let taken = self
            .order
            .take(record.seq, record, Instant::now(), &mut out);
        counts.held += u64::from(taken.held);
        self.went_on(&out, taken.holes, counts, stop);
    }

    /// Gives up on a hole whose next record has waited too long.
    fn release_overdue(&mut self, counts: &mut Counts, stop: &dyn Fn() -> bool) {
        let mut out = Vec::new();
        let holes = self.order.release_overdue(Instant::now(), &mut out);
        self.went_on(&out, holes, counts, stop);
    }

    /// Hands `record` to the replay.
    ///
    /// Lossless: a full replay makes this wait (backpressure reaches the joined host through the
    /// acks it then does not get, and through zenoh's blocking congestion control). Only once
    /// the hub has been asked to stop (`stop`) and the replay has still not taken a record for
    /// the backpressure timeout, it and all later ones are not handed over (`abandoned`): the
    /// replay is gone (the supervisor died and took it along, SIGTERM to each), and waiting on
    /// it kept the hub alive for ever. Their actors were never told they were durable, so the
    /// run's reconciliation counts them lost.
    fn hand_over(
        &mut self,
        record: &TransitionRecord,
        counts: &mut Counts,
        stop: &dyn Fn() -> bool,
    ) {
        while !counts.replay_gone {
            match self.sender.send(*record) {
                Ok(()) => {
                    counts.forwarded += 1;
                    return;
                }
                Err(e) if stop() => {
                    counts.replay_gone = true;
                    eprintln!(
                        "bridge hub: stopping, and the replay has not taken a record of host {} \
                         ({e}): handing no more over (their actors still hold them; lost if the \
                         run ends now)",
                        self.host
                    );
                }
                Err(e) => eprintln!(
                    "bridge hub: the replay has not taken a record of host {} for a while ({e}); still waiting",
                    self.host
                ),
            }
        }
        counts.abandoned += 1;
    }

    fn went_on(
        &mut self,
        out: &[Box<TransitionRecord>],
        holes: u64,
        counts: &mut Counts,
        stop: &dyn Fn() -> bool,
    ) {
        if holes > 0 {
            counts.holes += holes;
            eprintln!(
                "bridge hub: host {} stream {:x}: {holes} records before {} did not come; going on (the replay counts them missing)",
                self.host,
                self.remote,
                self.order.next()
            );
        }
        for r in out {
            self.hand_over(r, counts, stop);
        }
    }
}

/// What the hub counted (its stats record and log).
#[derive(Debug, Default, Clone, Copy)]
struct Counts {
    /// Transitions from the joined hosts.
    received: u64,
    /// Handed to the replay.
    forwarded: u64,
    /// Not handed over: asked to stop, the hub found the replay gone ([`Stream::hand_over`]).
    abandoned: u64,
    /// Whether it did.
    replay_gone: bool,
    /// Records that came ahead of their stream and waited.
    held: u64,
    /// Holes given up on (the replay counts them as gaps).
    holes: u64,
    /// Times a host was asked to send again (a hole waited [`RESEND_AFTER`]).
    resends_asked: u64,
    /// Messages that did not decode.
    malformed: u64,
    /// Weight versions sent.
    weights_sent: u64,
}

/// Runs the hub of the run in `run_dir` (prefix `prefix`, `local_actors` actors on this host)
/// listening at `endpoint`, until SIGTERM; then it asks every joined host to stop and waits
/// until they have (or `STOP_HOSTS` passed).
pub fn serve(run_dir: &Path, prefix: &RunPrefix, link: &Link, local_actors: u32) -> Result<()> {
    let endpoint = &link.endpoint;
    let config_text = std::fs::read_to_string(pour_common::RunDir::new(run_dir).config())
        .context("reading the run's config.toml")?;
    let run_config = pour_common::RunConfig::load_run(run_dir)?;
    let (obs_dim, action_dim) = (
        run_config.agent.obs.layout().dim(),
        run_config
            .agent
            .algo
            .stored_action_dim(run_config.agent.obs),
    );
    // What each joined host sent that was refused (never handed on), by kind.
    let mut refusals: BTreeMap<u32, HostRefusals> = BTreeMap::new();
    let mut refusals_written = 0u64;
    let refuse = |host: u32, r: Refusal, refusals: &mut BTreeMap<u32, HostRefusals>| {
        let c = refusals.entry(host).or_default();
        c.note(&r);
        let n = c.total();
        if n <= 10 || n.is_power_of_two() {
            eprintln!("bridge hub: refused from host {host}: {r} ({n} refused from it so far)");
        }
    };
    let incarnation = now_ns();
    let node = iox::node(prefix, "bridge-hub")?;
    let _ = node.wait(Duration::ZERO);
    let transitions = run::transitions(&node)?;
    let episodes = run::episodes(&node)?.sender()?;
    let acks = run::acks(&node)?.receiver()?;
    let stats_service = iox::stats_service(&node)?;
    let mut stats = stats_service.publisher()?;
    let mut weights: WeightsSubscriber = iox::weights_service(&node, 0)?.subscriber()?;

    // Over TLS, handshakes zenoh refused (peers without a certificate of the run's CA) are
    // counted; over plain TCP there is nothing to refuse, and the hub says so.
    let tls_refusals = match &link.tls {
        Some(_) => Some(super::tls::count_refusals()),
        None => {
            eprintln!("bridge hub: {}", super::TCP_WARNING);
            None
        }
    };
    let tls_refused = || tls_refusals.as_ref().map_or(0, super::tls::Refusals::count);
    let session = session::listen(link)?;
    let join = session
        .declare_queryable(keys::JOIN)
        .wait()
        .map_err(session::err)
        .context("declaring the join queryable")?;
    let up = session
        .declare_subscriber(keys::UP_ALL)
        .wait()
        .map_err(session::err)
        .context("subscribing to the joined hosts")?;
    // What goes down never blocks the loop on one host's full link (`newest_publisher`).
    let weights_out = session::newest_publisher(&session, keys::WEIGHTS)?;
    let mut down: HashMap<u32, zenoh::pubsub::Publisher<'static>> = HashMap::new();

    let mut hosts = Hosts::load(run_dir)?;
    let mut streams: HashMap<(u32, u128), Stream> = HashMap::new();
    let mut by_sender: HashMap<SenderId, (u32, u128)> = HashMap::new();
    let mut heard: HashMap<u32, Instant> = HashMap::new();
    let mut stopped_hosts: Vec<u32> = Vec::new();
    // Hosts whose `Stopped` came since the last send (each gets a `Bye`), and when the last came.
    let mut bye_due: Vec<u32> = Vec::new();
    let mut last_stopped = Instant::now();
    let mut counts = Counts::default();
    let mut latest_weights: Option<Vec<u8>> = None;
    let mut resend_weights = false;
    let mut last_weights = Instant::now() - WEIGHTS_EVERY;
    let mut last_beat = Instant::now() - Duration::from_secs(10);
    let mut last_stats = Instant::now() - Duration::from_secs(10);
    let mut stopping: Option<Instant> = None;
    // A SIGTERM (or SIGINT) has come: iceoryx2's handler keeps the request.
    let stop_requested = || node.wait(Duration::ZERO).is_err();
    let mut resend_asked: HashMap<u32, Instant> = HashMap::new();
    eprintln!(
        "bridge hub: listening at {endpoint} for hosts joining the run (prefix {})",
        prefix.as_str()
    );

    loop {
        if stopping.is_none() && node.wait(Duration::ZERO).is_err() {
            eprintln!("bridge hub: stopping; asking the joined hosts to stop first");
            stopping = Some(Instant::now());
        }
        // Hosts asking to join.
        while let Ok(Some(query)) = join.try_recv() {
            let request: Option<JoinRequest> = query
                .payload()
                .and_then(|p| serde_json::from_slice(&p.to_bytes()).ok());
            let Some(request) = request else {
                counts.malformed += 1;
                continue;
            };
            let reply = if stopping.is_some() {
                JoinReply::refused("the run is stopping")
            } else {
                let entry = hosts.add(&request, local_actors);
                hosts.save(run_dir)?;
                eprintln!(
                    "bridge hub: host {} ({}) joins with actors {}..{}",
                    entry.host,
                    entry.name,
                    entry.first_id,
                    entry.first_id + entry.actors
                );
                JoinReply::accepted(&entry, hosts.total_actors(local_actors), &config_text)
            };
            let body = serde_json::to_vec(&reply)?;
            if let Err(e) = query.reply(keys::JOIN, body).wait() {
                eprintln!("bridge hub: a join reply was not sent: {e}");
            }
        }
        // What the joined hosts send.
        let mut got = 0;
        while let Ok(Some(sample)) = if got == 0 {
            up.recv_timeout(Duration::from_millis(2))
        } else {
            up.try_recv()
        } {
            got += 1;
            let Some(host) = keys::host_of(sample.key_expr().as_str()) else {
                counts.malformed += 1;
                continue;
            };
            heard.insert(host, Instant::now());
            let bytes = sample.payload().to_bytes();
            if let Err(r) = admit::message(bytes.len()) {
                refuse(host, r, &mut refusals);
                continue;
            }
            let ids = hosts
                .hosts
                .iter()
                .find(|e| e.host == host)
                .map(|e| e.first_id..e.first_id + e.actors);
            let frames = match Frame::read_all(&bytes) {
                Ok(f) => f,
                Err(e) => {
                    counts.malformed += 1;
                    eprintln!("bridge hub: a message from host {host} is refused: {e}");
                    continue;
                }
            };
            for frame in frames {
                if let Err(r) = admit::frame(&frame, ids.clone(), obs_dim, action_dim) {
                    refuse(host, r, &mut refusals);
                    continue;
                }
                match frame {
                    Frame::Hello(_) => {
                        resend_weights = true;
                        stopped_hosts.retain(|h| *h != host);
                    }
                    Frame::Alive => {}
                    Frame::Transition(remote, record) => {
                        counts.received += 1;
                        let key = (host, remote);
                        let s = match streams.entry(key) {
                            std::collections::hash_map::Entry::Occupied(o) => o.into_mut(),
                            std::collections::hash_map::Entry::Vacant(v) => {
                                let sender = transitions.sender()?;
                                by_sender.insert(sender.id(), key);
                                v.insert(Stream {
                                    host,
                                    remote,
                                    sender,
                                    order: Reorder::new(MAX_HELD, HOLD_LIMIT),
                                })
                            }
                        };
                        s.take(record, &mut counts, &stop_requested);
                    }
                    Frame::Episode(e) => send_or_report(|| episodes.send(e), "an episode"),
                    Frame::Stats(r) => {
                        if let Err(e) = stats.forward(r) {
                            eprintln!("bridge hub: a stats record was not forwarded: {e}");
                        }
                    }
                    Frame::Totals(json) => {
                        let parsed: Result<BTreeMap<u32, super::ActorTotals>, _> =
                            serde_json::from_slice(&json);
                        match parsed {
                            Ok(totals) => {
                                let path =
                                    pour_common::RunDir::new(run_dir).host_actor_totals(host);
                                let text = serde_json::to_string(&totals)?;
                                if let Err(e) = super::write_atomic(&path, &text) {
                                    eprintln!(
                                        "bridge hub: could not write {}: {e}",
                                        path.display()
                                    );
                                }
                            }
                            Err(e) => {
                                counts.malformed += 1;
                                eprintln!(
                                    "bridge hub: host {host}'s actor totals are refused: {e}"
                                );
                            }
                        }
                    }
                    Frame::Stopped => {
                        if !stopped_hosts.contains(&host) {
                            eprintln!("bridge hub: host {host} has stopped");
                            stopped_hosts.push(host);
                        }
                        // Its totals came before this in the same message: it may close.
                        last_stopped = Instant::now();
                        bye_due.push(host);
                    }
                    other => {
                        counts.malformed += 1;
                        eprintln!(
                            "bridge hub: host {host} sent a frame only the hub sends: {other:?}"
                        );
                    }
                }
            }
        }
        // A hole that does not fill soon is a message lost on the way (zenoh loses what it had
        // queued when it replaces a broken link): the host is asked to send again what the
        // replay has not made durable, which the hole is (the replay has seen nothing past it
        // of that stream).
        let mut out: HashMap<u32, Vec<u8>> = HashMap::new();
        let now = Instant::now();
        for s in streams.values_mut() {
            s.release_overdue(&mut counts, &stop_requested);
            if s.order.waiting_for(now).is_some_and(|w| w >= RESEND_AFTER)
                && resend_asked
                    .get(&s.host)
                    .is_none_or(|t| now.duration_since(*t) >= RESEND_AFTER)
            {
                resend_asked.insert(s.host, now);
                counts.resends_asked += 1;
                eprintln!(
                    "bridge hub: host {} stream {:x}: records before {} have not come for {RESEND_AFTER:?}; asking the host to send again",
                    s.host,
                    s.remote,
                    s.order.next()
                );
                Frame::Resend.write(out.entry(s.host).or_default());
            }
        }
        // The replay's acks back to the hosts (heartbeats to all of them).
        acks.drain(|a| {
            if a.is_heartbeat() {
                for h in hosts.ids() {
                    Frame::Ack(*a).write(out.entry(h).or_default());
                }
            } else if let Some(&(host, remote)) = by_sender.get(&SenderId(a.stream)) {
                let translated = Ack {
                    stream: remote,
                    ..*a
                };
                Frame::Ack(translated).write(out.entry(host).or_default());
            }
        })?;
        if last_beat.elapsed() >= Duration::from_millis(500) {
            last_beat = Instant::now();
            for h in hosts.ids() {
                let msg = out.entry(h).or_default();
                Frame::Heartbeat(incarnation).write(msg);
                if stopping.is_some() {
                    Frame::Stop.write(msg);
                }
            }
        }
        for host in bye_due.drain(..) {
            Frame::Bye.write(out.entry(host).or_default());
        }
        for (host, msg) in out {
            if msg.is_empty() {
                continue;
            }
            if let std::collections::hash_map::Entry::Vacant(v) = down.entry(host) {
                v.insert(session::newest_publisher(&session, &keys::down(host))?);
            }
            if let Err(e) = down[&host].put(msg).wait() {
                eprintln!("bridge hub: a message to host {host} was not sent: {e}");
            }
        }
        // The learner's newest weights, to every host (again to one that says hello).
        if let Some(w) = weights.latest()? {
            let mut msg = Vec::new();
            wire::write_weights(&w, now_ns(), &mut msg);
            latest_weights = Some(msg);
            resend_weights = true;
        }
        if resend_weights
            && !hosts.hosts.is_empty()
            && last_weights.elapsed() >= WEIGHTS_EVERY
            && let Some(msg) = &latest_weights
        {
            resend_weights = false;
            last_weights = Instant::now();
            // Stamp the send time afresh: the latency figure is the network's, not the age.
            let mut msg = msg.clone();
            msg[8..16].copy_from_slice(&now_ns().to_le_bytes());
            weights_out
                .put(msg)
                .wait()
                .map_err(session::err)
                .context("sending weights")?;
            counts.weights_sent += 1;
        }
        if last_stats.elapsed() >= Duration::from_millis(500) {
            last_stats = Instant::now();
            let refused: u64 = refusals.values().map(HostRefusals::total).sum();
            if refused + tls_refused() != refusals_written {
                refusals_written = refused + tls_refused();
                write_refusals(run_dir, &refusals, tls_refused());
            }
            stats.publish(StatsRecord {
                transitions_received: counts.received,
                transitions_published: counts.forwarded,
                sequence_gaps: counts.holes,
                transitions_refused: counts.malformed + refused,
                ..StatsRecord::new(Role::Bridge, 0, ProcessState::Running)
            })?;
        }
        if let Some(since) = stopping {
            let waiting: Vec<u32> = hosts
                .ids()
                .into_iter()
                .filter(|h| {
                    !stopped_hosts.contains(h)
                        && heard.get(h).is_some_and(|t| t.elapsed() < HOST_SILENT)
                })
                .collect();
            let held: usize = streams.values().map(|s| s.order.held()).sum();
            let lingered = stopped_hosts.is_empty() || last_stopped.elapsed() >= BYE_LINGER;
            if (waiting.is_empty() && held == 0 && lingered) || since.elapsed() > STOP_HOSTS {
                if !waiting.is_empty() {
                    eprintln!("bridge hub: hosts {waiting:?} did not stop within {STOP_HOSTS:?}");
                }
                let refused: u64 = refusals.values().map(HostRefusals::total).sum();
                write_refusals(run_dir, &refusals, tls_refused());
                stats.publish(StatsRecord {
                    transitions_received: counts.received,
                    transitions_published: counts.forwarded,
                    sequence_gaps: counts.holes,
                    transitions_refused: counts.malformed + refused,
                    ..StatsRecord::new(Role::Bridge, 0, ProcessState::Stopped)
                })?;
                eprintln!(
                    "bridge hub: stopped; {counts:?}; refused by host {refusals:?}; TLS \
                     handshakes refused: {}",
                    tls_refused()
                );
                return Ok(());
            }
        }
    }
}

/// Writes what was refused of each joined host, and the TLS handshakes refused, to
/// `bridge-refusals.json` (a warning when it cannot: the counts are in the hub's log too).
fn write_refusals(run_dir: &Path, refusals: &BTreeMap<u32, HostRefusals>, tls_handshakes: u64) {
    let path = pour_common::RunDir::new(run_dir).bridge_refusals();
    let file = admit::RefusalsFile {
        tls_handshakes,
        hosts: refusals.clone(),
    };
    let text = serde_json::to_string(&file).unwrap_or_default();
    if let Err(e) = super::write_atomic(&path, &text) {
        eprintln!("bridge hub: could not write {}: {e}", path.display());
    }
}

fn send_or_report(f: impl FnOnce() -> Result<(), iox::SendError>, what: &str) {
    if let Err(e) = f() {
        eprintln!("bridge hub: {what} was not handed over: {e}");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The supervisor died and took the replay with it (SIGTERM to each): the hub, asked to
    /// stop, must not wait for ever to hand a record to nobody (it did: two hubs outlived their
    /// runs). Before the stop request a full or missing replay is waited for (not tested here:
    /// that wait has no end by design).
    #[test]
    fn a_stopping_hub_gives_up_on_a_replay_that_is_gone() {
        let prefix = RunPrefix::unique("hub-replay-gone");
        {
            let node = iox::node(&prefix, "bridge-hub").unwrap();
            let sender = run::transitions(&node).unwrap().sender().unwrap();
            let mut s = Stream {
                host: 1,
                remote: 7,
                sender,
                order: Reorder::new(16, Duration::from_secs(1)),
            };
            let mut counts = Counts::default();
            let record = TransitionRecord::zeroed();
            // No replay subscribes: after the backpressure timeout the record is not handed
            // over.
            s.hand_over(&record, &mut counts, &|| true);
            assert!(counts.replay_gone);
            assert_eq!((counts.forwarded, counts.abandoned), (0, 1));
            // The next ones are not tried again (each would wait the timeout).
            s.hand_over(&record, &mut counts, &|| true);
            assert_eq!((counts.forwarded, counts.abandoned), (0, 2));
        }
        prefix.remove_leftovers().unwrap();
    }
}
