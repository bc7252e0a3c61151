//! A joined host's end of the bridge (`supervisor bridge join`, started by `supervisor join`):
//! to its host's actors it is the replay and the learner (it takes their transitions, episodes
//! and stats from iceoryx2 and gives them acks and weights), and it carries all of that over
//! zenoh to and from the main host's hub.
//!
//! Its acks carry an incarnation of its own: its start time plus the number of replay restarts
//! it has seen. A restarted bridge, or a restarted replay, is therefore a new incarnation to
//! the actors, and they send again everything the replay had not made durable.
use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use pour_common::iox::run::{self, Ack};
use pour_common::iox::{self, ProcessState, Role, RunPrefix, StatsRecord, WeightsPublisher};
use zenoh::Wait;

use super::wire::{self, Frame};
use super::{JoinReply, JoinRequest, Link, keys, now_ns, session};

/// How long a joined host waits for the hub's answer to its join request.
pub const JOIN_TIMEOUT: Duration = Duration::from_secs(30);
/// A bridge that hears nothing from the hub for this long exits (its supervisor restarts it,
/// and the restart makes the actors send again what may have been lost).
pub const HUB_SILENT: Duration = Duration::from_secs(5);
/// Exit code of a joined bridge that found the hub restarted: the hub's streams are new, so the
/// host's actors must start new streams too (its supervisor restarts them).
pub const EXIT_HUB_RESTARTED: u8 = 3;
/// Most records in one upward message.
pub const MAX_FRAMES: usize = 256;
/// How long a stopping bridge sends its last totals and `Stopped` again (every
/// [`STOPPED_EVERY`]) waiting for the hub's [`Frame::Bye`]: over QUIC a session closed at once
/// drops what it has not sent. Past it the bridge ends anyway (the hub may have ended first).
pub const BYE_WAIT: Duration = Duration::from_secs(10);
/// How often a stopping bridge sends its last totals and `Stopped` again.
pub const STOPPED_EVERY: Duration = Duration::from_millis(500);

/// Asks the run at `link` to let this host join with `actors` actors.
pub fn request(link: &Link, name: &str, actors: u32) -> Result<JoinReply> {
    let endpoint = &link.endpoint;
    let session = session::connect(link)?;
    let body = serde_json::to_vec(&JoinRequest {
        name: name.to_owned(),
        actors,
    })?;
    let replies = session
        .get(keys::JOIN)
        .payload(body)
        .timeout(JOIN_TIMEOUT)
        .wait()
        .map_err(session::err)?;
    let reply = replies
        .recv_timeout(JOIN_TIMEOUT)
        .map_err(session::err)?
        .with_context(|| {
            format!("no answer from a run at {endpoint} within {JOIN_TIMEOUT:?} (was it started with --listen {endpoint}?)")
        })?;
    let sample = reply
        .result()
        .map_err(|e| anyhow::anyhow!("the run at {endpoint} answered with an error: {e:?}"))?;
    let answer: JoinReply = serde_json::from_slice(&sample.payload().to_bytes())
        .context("reading the run's answer to the join request")?;
    if let Some(why) = &answer.refused {
        bail!("the run at {endpoint} refused this host: {why}");
    }
    let _ = session.close().wait();
    Ok(answer)
}

/// The incarnation the bridge shows its actors.
struct Incarnation {
    /// The bridge's start, ns since the epoch.
    base: u64,
    /// Replay restarts seen.
    epoch: u64,
    /// The replay's incarnation last seen (0: none yet).
    replay: u64,
}

impl Incarnation {
    /// What the actors are told for an ack of the replay's incarnation `replay`.
    fn translate(&mut self, replay: u64) -> u64 {
        if self.replay != 0 && replay > self.replay {
            self.epoch += 1;
            eprintln!(
                "bridge: the replay restarted; the actors will send again what it had not made durable"
            );
        }
        self.replay = self.replay.max(replay);
        self.base + self.epoch
    }

    fn current(&self) -> u64 {
        self.base + self.epoch
    }
}

/// Runs the bridge of joined host `host` (prefix `prefix`, run directory `run_dir`) to the
/// run at `endpoint` until SIGTERM (or a stop request from the main host, which it hands to
/// its supervisor as the run directory's `stop` file). Returns the exit code.
pub fn serve(run_dir: &Path, prefix: &RunPrefix, link: &Link, host: u32) -> Result<u8> {
    let endpoint = &link.endpoint;
    let node = iox::node(prefix, "bridge")?;
    let _ = node.wait(Duration::ZERO);
    let transitions = run::transitions(&node)?.receiver()?;
    let episodes = run::episodes(&node)?.receiver()?;
    let acks = run::acks(&node)?.sender()?;
    let stats_service = iox::stats_service(&node)?;
    let local_stats = stats_service.subscriber()?;
    let mut stats = stats_service.publisher()?;
    let mut weights: Option<WeightsPublisher> = None;

    let session = session::connect(link)?;
    let up = session::publisher(&session, &keys::up(host))?;
    let down = session
        .declare_subscriber(keys::down(host))
        .wait()
        .map_err(session::err)?;
    let weights_in = session
        .declare_subscriber(keys::WEIGHTS)
        .wait()
        .map_err(session::err)?;

    // zenoh sends a publication only to subscribers it knows of: until the hub's subscriber
    // declaration has reached this new session, a put goes nowhere (silently). The actors'
    // resends come the moment they see this incarnation, so wait for the hub first.
    session::wait_matched(&up, HUB_SILENT)?;

    let mut inc = Incarnation {
        base: now_ns(),
        epoch: 0,
        replay: 0,
    };
    let mut msg = Vec::new();
    Frame::Hello(inc.base).write(&mut msg);
    up.put(std::mem::take(&mut msg))
        .wait()
        .map_err(session::err)?;
    // The actors learn of this incarnation at once (before the first ack), so what a
    // predecessor lost is sent again first.
    acks.send(Ack::heartbeat(inc.current()))?;

    let started = Instant::now();
    let mut last_hub: Option<Instant> = None;
    let mut hub_incarnation = 0u64;
    let mut last_alive = Instant::now();
    let mut last_beat = Instant::now();
    let mut last_stats = Instant::now() - Duration::from_secs(10);
    let (mut forwarded, mut weight_versions, mut malformed) = (0u64, 0u64, 0u64);
    let mut resends = 0u64;
    let mut latencies_us: Vec<u64> = Vec::new();
    // Since when this bridge is stopping, when it last sent `Stopped`, and whether the hub has
    // said it has it.
    let (mut stopping_since, mut stopped_sent): (Option<Instant>, Option<Instant>) = (None, None);
    let mut bye = false;
    eprintln!("bridge: host {host} connected to the run at {endpoint}");

    loop {
        let stopping = node.wait(Duration::ZERO).is_err();
        if stopping && stopping_since.is_none() {
            stopping_since = Some(Instant::now());
        }
        // Up: what the actors published, in order, in messages of up to MAX_FRAMES records.
        let mut frames = 0;
        loop {
            let mut batch = 0;
            while batch < MAX_FRAMES {
                let Some((from, r)) = transitions.take_from()? else {
                    break;
                };
                Frame::Transition(from.0, Box::new(r)).write(&mut msg);
                batch += 1;
            }
            frames += batch;
            if batch < MAX_FRAMES {
                break;
            }
            up.put(std::mem::take(&mut msg))
                .wait()
                .map_err(session::err)?;
        }
        episodes.drain(|e| Frame::Episode(*e).write(&mut msg))?;
        for r in local_stats.drain()? {
            if r.role == Role::Actor as u32 {
                Frame::Stats(r).write(&mut msg);
            }
        }
        let send_stopped = stopping && stopped_sent.is_none_or(|t| t.elapsed() >= STOPPED_EVERY);
        if last_alive.elapsed() >= Duration::from_secs(1) || send_stopped {
            last_alive = Instant::now();
            Frame::Alive.write(&mut msg);
            // The supervisor's totals of the actors: the last are written after they stopped.
            if let Ok(totals) = std::fs::read(pour_common::RunDir::new(run_dir).actor_totals()) {
                Frame::Totals(totals).write(&mut msg);
            }
        }
        forwarded += frames as u64;
        if send_stopped {
            stopped_sent = Some(Instant::now());
            Frame::Stopped.write(&mut msg);
        }
        if !msg.is_empty() {
            up.put(std::mem::take(&mut msg))
                .wait()
                .map_err(session::err)?;
        }
        let waited_for_bye = stopping_since.is_some_and(|t| t.elapsed() > BYE_WAIT);
        if waited_for_bye && !bye {
            eprintln!(
                "bridge: the main host did not confirm within {BYE_WAIT:?} that it has this \
                 host's last totals (its hub may have ended first); ending"
            );
        }
        // (A `Bye` counts only once this bridge is stopping: the hub sends it only then.)
        if (stopping && bye) || waited_for_bye {
            stats.publish(StatsRecord {
                transitions_published: forwarded,
                transitions_refused: malformed,
                ..StatsRecord::new(Role::Bridge, host, ProcessState::Stopped)
            })?;
            report_latency(&latencies_us, weight_versions);
            eprintln!("bridge: host {host} stopped; {forwarded} transitions forwarded");
            let _ = session.close().wait();
            return Ok(0);
        }
        // Down: acks, heartbeats, the stop request.
        while let Ok(Some(sample)) = down.try_recv() {
            last_hub = Some(Instant::now());
            let frames = match Frame::read_all(&sample.payload().to_bytes()) {
                Ok(f) => f,
                Err(e) => {
                    malformed += 1;
                    eprintln!("bridge: a message from the hub is refused: {e}");
                    continue;
                }
            };
            for f in frames {
                match f {
                    Frame::Ack(a) => {
                        let a = Ack {
                            incarnation: inc.translate(a.incarnation),
                            ..a
                        };
                        if let Err(e) = acks.send(a) {
                            eprintln!("bridge: an ack was not handed to the actors: {e}");
                        }
                    }
                    Frame::Heartbeat(h) => {
                        if hub_incarnation != 0 && h != hub_incarnation {
                            eprintln!(
                                "bridge: the main host's hub restarted; this host's actors start new streams"
                            );
                            return Ok(EXIT_HUB_RESTARTED);
                        }
                        hub_incarnation = h;
                    }
                    Frame::Resend => {
                        // A new incarnation: the actors send again what is not durable.
                        inc.epoch += 1;
                        resends += 1;
                        if resends <= 10 || resends.is_power_of_two() {
                            eprintln!(
                                "bridge: the hub misses records of this host; the actors send again what the replay has not made durable ({resends} times so far)"
                            );
                        }
                        if let Err(e) = acks.send(Ack::heartbeat(inc.current())) {
                            eprintln!(
                                "bridge: the new incarnation was not handed to the actors: {e}"
                            );
                        }
                    }
                    Frame::Bye => bye = true,
                    Frame::Stop => {
                        if !pour_common::RunDir::new(run_dir).stop_request().exists() {
                            eprintln!("bridge: the main host asks this host to stop");
                            std::fs::write(pour_common::RunDir::new(run_dir).stop_request(), "")?;
                        }
                    }
                    other => {
                        malformed += 1;
                        eprintln!("bridge: the hub sent a frame only joined hosts send: {other:?}");
                    }
                }
            }
        }
        match last_hub {
            // A stopping bridge waits for the hub's word only as long as `BYE_WAIT`.
            _ if stopping => {}
            Some(t) if t.elapsed() > HUB_SILENT => {
                bail!(
                    "nothing from the main host for {HUB_SILENT:?}; exiting so a restart reconnects"
                )
            }
            None if started.elapsed() > super::join::JOIN_TIMEOUT => {
                bail!("nothing from the main host within {JOIN_TIMEOUT:?} of connecting")
            }
            _ => {}
        }
        if last_beat.elapsed() >= Duration::from_millis(500) {
            last_beat = Instant::now();
            acks.send(Ack::heartbeat(inc.current()))?;
        }
        // Weights: the newest to the actors.
        let mut newest = None;
        while let Ok(Some(sample)) = weights_in.try_recv() {
            match wire::read_weights(&sample.payload().to_bytes()) {
                Ok(w) => newest = Some(w),
                Err(e) => {
                    malformed += 1;
                    eprintln!("bridge: weights from the hub are refused: {e}");
                }
            }
        }
        if let Some((w, sent)) = newest {
            latencies_us.push(now_ns().saturating_sub(sent) / 1000);
            if weights.is_none() {
                weights = Some(iox::weights_service(&node, w.data.len())?.publisher()?);
            }
            if let Some(p) = &weights {
                p.publish(&w)?;
                weight_versions += 1;
            }
        } else if let Some(p) = &weights {
            p.update_connections()?;
        }
        if last_stats.elapsed() >= Duration::from_millis(500) {
            last_stats = Instant::now();
            stats.publish(StatsRecord {
                transitions_published: forwarded,
                transitions_refused: malformed,
                ..StatsRecord::new(Role::Bridge, host, ProcessState::Running)
            })?;
            if weight_versions > 0 && weight_versions.is_power_of_two() {
                report_latency(&latencies_us, weight_versions);
            }
        }
        if frames == 0 {
            transitions.wait(Duration::from_millis(2))?;
        }
    }
}

/// Prints the weight-broadcast latency (hub send to this bridge's receipt) so far.
fn report_latency(latencies_us: &[u64], versions: u64) {
    if latencies_us.is_empty() {
        return;
    }
    let mut v = latencies_us.to_vec();
    v.sort_unstable();
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    eprintln!(
        "bridge: weights latency over zenoh (hub send to receipt, {} versions): p50 {} µs, p99 {} µs",
        versions,
        q(0.5),
        q(0.99)
    );
}
