//! The transport benchmark (`supervisor bench-transport`): transitions (the real 2.2 KB
//! [`TransitionRecord`], the real lossless service with backpressure and wake-ups) from a
//! publisher process to a subscriber process over iceoryx2, against an in-process crossbeam
//! channel of the same records between two threads, measured in the same run.
//!
//! Then the multi-host bridge's network leg ([`run_zenoh`]): the same records framed as the
//! joined bridge frames them, from a zenoh client process to this process over loopback TCP,
//! and weights messages of a policy's size for the broadcast latency.
//!
//! Two phases each: saturated (the sender goes as fast as backpressure allows: throughput) and
//! paced (one record every `pace` µs: latency p50/p99 from a timestamp in the record).
//!
//! Every transport runs the same benchmark, and says only how a record crosses: `send_records`
//! numbers, stamps and paces the records and hands each to the transport's send;
//! `receive_records` takes them from the two transports between processes (iceoryx2, zenoh),
//! checks their order under one deadline and counts them in a `Tally`, which the crossbeam
//! channel's receiving thread fills too.
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use anyhow::{Context, Result, bail};
use pour_common::iox::{self, RunPrefix};
use pour_common::wire::TransitionRecord;

/// The event the subscriber answers on once it has every record, so the publisher knows it may
/// exit.
const BENCH_ACK: &str = "pour/bench/ack";

/// Results of one transport.
#[derive(Debug, Clone, Default)]
pub struct TransportResult {
    /// Records per second, saturated.
    pub records_per_s: f64,
    /// Median latency, paced, µs.
    pub p50_us: f64,
    /// 99th percentile latency, paced, µs.
    pub p99_us: f64,
    /// Records received (must equal those sent).
    pub received: u64,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn record(seq: u64) -> TransitionRecord {
    let mut r = TransitionRecord::zeroed();
    r.seq = seq;
    r.obs_dim = 268;
    r.action_dim = 3;
    r.obs
        .iter_mut()
        .enumerate()
        .for_each(|(i, v)| *v = i as f32);
    r
}

fn percentile(sorted: &[u64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize] as f64 / 1000.0
}

/// How long the receiving end waits for everything before it gives up.
const RECEIVE_LIMIT: Duration = Duration::from_secs(300);

/// A record as the receiving end took it: its number, its send time and the time it was taken
/// (ns since the epoch).
struct Arrival {
    seq: u64,
    sent: u64,
    at: u64,
}

/// The sending end of every transport: `saturated` records as fast as `send` takes them, then
/// `paced` records one per `pace`, each numbered and stamped with its send time (ns since the
/// epoch, in `policy_version`). The first error of `send` ends it.
fn send_records(
    saturated: u64,
    paced: u64,
    pace: Duration,
    mut send: impl FnMut(&TransitionRecord) -> Result<()>,
) -> Result<()> {
    let mut r = record(0);
    for seq in 0..saturated + paced {
        if seq >= saturated {
            let t = Instant::now();
            while t.elapsed() < pace {
                std::hint::spin_loop();
            }
        }
        r.seq = seq;
        r.policy_version = now_ns();
        send(&r)?;
    }
    Ok(())
}

/// The receiving end of a transport whose sender is the process `child`: takes records until
/// all `saturated + paced` have come, in order, before `deadline`. `take` puts what has arrived
/// into its buffer (and may wait a little for it); it is told whether nothing has come yet.
/// A record out of order, or the deadline passed, kills the child; `name` (the transport) opens
/// the error.
fn receive_records(
    name: &str,
    child: &mut Child,
    saturated: u64,
    paced: u64,
    deadline: Instant,
    mut take: impl FnMut(bool, &mut Vec<Arrival>) -> Result<()>,
) -> Result<Tally> {
    let total = saturated + paced;
    let mut tally = Tally::new(saturated, paced);
    let mut arrived = Vec::new();
    while tally.received < total {
        if Instant::now() > deadline {
            let _ = child.kill();
            bail!(
                "{name}: only {} of {total} records within {} s",
                tally.received,
                RECEIVE_LIMIT.as_secs()
            );
        }
        take(tally.received == 0, &mut arrived)?;
        for a in arrived.drain(..) {
            if a.seq != tally.received {
                let _ = child.kill();
                bail!(
                    "{name}: record {} arrived as number {}",
                    a.seq,
                    tally.received
                );
            }
            tally.arrived(a.seq, a.sent, a.at);
        }
    }
    Ok(tally)
}

/// The supervisor binary `exe` run again as a sending process (`role`, a hidden flag of
/// `bench-transport`, with its value), told what to send.
fn publisher_command(
    exe: &Path,
    role: [&str; 2],
    saturated: u64,
    paced: u64,
    pace: Duration,
) -> Command {
    let mut c = Command::new(exe);
    c.arg("bench-transport")
        .args(role)
        .args(["--records", &saturated.to_string()])
        .args(["--paced", &paced.to_string()])
        .args(["--pace-us", &pace.as_micros().to_string()])
        .stdout(Stdio::null());
    c
}

/// Waits for a sending process (`what` names it) and fails when it did.
fn finished(mut child: Child, what: &str) -> Result<()> {
    let status = child.wait()?;
    if !status.success() {
        bail!("the {what} process failed: {status}");
    }
    Ok(())
}

/// What a receiving end counts: the records, when the saturated phase began and ended, and the
/// paced records' latencies.
struct Tally {
    saturated: u64,
    received: u64,
    first: Option<Instant>,
    saturated_end: Instant,
    lat: Vec<u64>,
}

impl Tally {
    fn new(saturated: u64, paced: u64) -> Tally {
        Tally {
            saturated,
            received: 0,
            first: None,
            saturated_end: Instant::now(),
            lat: Vec::with_capacity(paced as usize),
        }
    }

    /// Counts record `seq`, sent at `sent` and taken at `t` (ns since the epoch).
    fn arrived(&mut self, seq: u64, sent: u64, t: u64) {
        self.first.get_or_insert_with(Instant::now);
        self.received += 1;
        if self.received == self.saturated {
            self.saturated_end = Instant::now();
        }
        if seq >= self.saturated {
            self.lat.push(t.saturating_sub(sent));
        }
    }

    /// Throughput over the saturated phase, latency percentiles over the paced one.
    fn result(mut self) -> TransportResult {
        self.lat.sort_unstable();
        let secs = self
            .saturated_end
            .duration_since(self.first.unwrap_or(self.saturated_end))
            .as_secs_f64()
            .max(1e-9);
        TransportResult {
            records_per_s: self.saturated as f64 / secs,
            p50_us: percentile(&self.lat, 0.5),
            p99_us: percentile(&self.lat, 0.99),
            received: self.received,
        }
    }
}

/// The publisher process: sends `saturated` records as fast as it can, then `paced` records
/// one per `pace`, each stamped with its send time (in `policy_version`), then waits for the
/// receiver's acknowledgement.
pub fn publisher(prefix: &str, saturated: u64, paced: u64, pace: Duration) -> Result<()> {
    let prefix = RunPrefix::new(prefix)?;
    let node = iox::node(&prefix, "bench-publisher")?;
    let tx = iox::run::transitions(&node)?.sender()?;
    let ack = iox::Event::open(&node, BENCH_ACK)?.listener()?;
    send_records(saturated, paced, pace, |r| Ok(tx.send(*r)?))?;
    ack.wait_for(Duration::from_secs(120))?;
    Ok(())
}

/// Runs both transports; `exe` is the supervisor binary (re-run as the publisher).
pub fn run(
    exe: &Path,
    saturated: u64,
    paced: u64,
    pace: Duration,
) -> Result<(TransportResult, TransportResult)> {
    let prefix = RunPrefix::new(&format!("bench{}", std::process::id()))?;
    let iox_result = {
        let node = iox::node(&prefix, "bench-subscriber")?;
        let service = iox::run::transitions(&node)?;
        let rx = service.receiver()?;
        let ack = iox::Event::open(&node, BENCH_ACK)?.notifier()?;
        let mut child = publisher_command(
            exe,
            ["--publisher", prefix.as_str()],
            saturated,
            paced,
            pace,
        )
        .spawn()
        .context("starting the publisher process")?;
        let deadline = Instant::now() + RECEIVE_LIMIT;
        let tally = receive_records(
            "iceoryx2",
            &mut child,
            saturated,
            paced,
            deadline,
            |_, arrived| {
                match rx.try_take()? {
                    Some(r) => arrived.push(Arrival {
                        seq: r.seq,
                        sent: r.policy_version,
                        at: now_ns(),
                    }),
                    None => std::hint::spin_loop(),
                }
                Ok(())
            },
        )?;
        ack.notify()?;
        finished(child, "publisher")?;
        tally.result()
    };
    let _ = prefix.remove_leftovers();

    // The same records through a bounded crossbeam channel between two threads.
    let (tx, rx) = crossbeam::channel::bounded::<TransitionRecord>(256);
    let total = saturated + paced;
    let sender = std::thread::spawn(move || {
        // A receiver gone ends the thread; the receiving end below reports why.
        let _ = send_records(saturated, paced, pace, |r| {
            tx.send(*r)
                .map_err(|_| anyhow::anyhow!("crossbeam receiver vanished"))
        });
    });
    let mut tally = Tally::new(saturated, paced);
    while tally.received < total {
        let r = rx.recv().context("crossbeam sender vanished")?;
        tally.arrived(r.seq, r.policy_version, now_ns());
    }
    sender
        .join()
        .map_err(|_| anyhow::anyhow!("sender thread panicked"))?;
    Ok((iox_result, tally.result()))
}

/// The zenoh key the bridge leg's records go to, and the one its receiver answers on.
const ZENOH_RECORDS: &str = "pour/bench/records";
const ZENOH_WEIGHTS: &str = "pour/bench/weights";
const ZENOH_DONE: &str = "pour/bench/done";

/// Weights messages of the bridge leg: how many, how many values each, and how far apart.
#[derive(Debug, Clone, Copy)]
pub struct WeightsPlan {
    /// Messages.
    pub count: u64,
    /// Values per message (the policy's parameters).
    pub len: usize,
    /// Time between two messages.
    pub pace: Duration,
}

/// Latency of the weights through the bridge leg.
#[derive(Debug, Clone, Default)]
pub struct WeightsResult {
    /// Bytes per message.
    pub bytes: usize,
    /// Median, µs.
    pub p50_us: f64,
    /// 99th percentile, µs.
    pub p99_us: f64,
    /// Messages received (must equal those sent).
    pub received: u64,
}

/// The sending end of the bridge leg (a process of its own, a zenoh client of `endpoint`):
/// transitions as the joined bridge frames them, [`crate::bridge::join::MAX_FRAMES`] to a
/// message while saturated and one per message paced (stamped with the send time), then the
/// weights, paced; it waits for the receiver to say it has everything.
pub fn zenoh_publisher(
    endpoint: &str,
    saturated: u64,
    paced: u64,
    pace: Duration,
    weights: WeightsPlan,
) -> Result<()> {
    use crate::bridge::wire::{Frame, write_weights};
    use crate::bridge::{join::MAX_FRAMES, session};
    use zenoh::Wait;
    let s = session::connect(&crate::bridge::Link::new(endpoint, None)?)?;
    let done = s
        .declare_subscriber(ZENOH_DONE)
        .wait()
        .map_err(session::err)?;
    let records = session::publisher(&s, ZENOH_RECORDS)?;
    let weights_out = session::publisher(&s, ZENOH_WEIGHTS)?;
    // Wait until the receiver is subscribed (it says so on the done key first).
    done.recv_timeout(Duration::from_secs(60))
        .map_err(session::err)?
        .context("the zenoh receiver did not answer")?;
    let mut msg = Vec::new();
    let mut framed = 0;
    send_records(saturated, paced, pace, |r| {
        Frame::Transition(1, Box::new(*r)).write(&mut msg);
        framed += 1;
        if r.seq >= saturated || framed == MAX_FRAMES || r.seq + 1 == saturated {
            records
                .put(std::mem::take(&mut msg))
                .wait()
                .map_err(session::err)?;
            framed = 0;
        }
        Ok(())
    })?;
    let w = pour_common::Weights {
        version: 0,
        algo: pour_common::Algo::Td3,
        obs: pour_common::ObsMode::NonvisualKappa,
        data: vec![0.5; weights.len],
    };
    for version in 0..weights.count {
        std::thread::sleep(weights.pace);
        write_weights(
            &pour_common::Weights {
                version,
                ..w.clone()
            },
            now_ns(),
            &mut msg,
        );
        weights_out
            .put(std::mem::take(&mut msg))
            .wait()
            .map_err(session::err)?;
    }
    done.recv_timeout(Duration::from_secs(300))
        .map_err(session::err)?
        .context("the zenoh receiver did not confirm")?;
    Ok(())
}

/// The bridge leg: the same records from a zenoh client process over loopback TCP to this
/// process (listening as the hub does), then weights messages; `exe` is the supervisor binary.
pub fn run_zenoh(
    exe: &Path,
    saturated: u64,
    paced: u64,
    pace: Duration,
    weights: WeightsPlan,
) -> Result<(TransportResult, WeightsResult)> {
    use crate::bridge::session;
    use crate::bridge::wire::{Frame, read_weights};
    use zenoh::Wait;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let s = session::listen(&crate::bridge::Link::new(&endpoint, None)?)?;
    let rx = s
        .declare_subscriber(ZENOH_RECORDS)
        .wait()
        .map_err(session::err)?;
    let wx = s
        .declare_subscriber(ZENOH_WEIGHTS)
        .wait()
        .map_err(session::err)?;
    let done = session::publisher(&s, ZENOH_DONE)?;
    let mut child = publisher_command(
        exe,
        ["--zenoh-publisher", &endpoint],
        saturated,
        paced,
        pace,
    )
    .args(["--weights", &weights.count.to_string()])
    .args(["--weights-len", &weights.len.to_string()])
    .args(["--weights-pace-ms", &weights.pace.as_millis().to_string()])
    .spawn()
    .context("starting the zenoh publisher process")?;
    let deadline = Instant::now() + RECEIVE_LIMIT;
    // Tell the publisher we are here until its first record arrives.
    let mut last_hello = Instant::now() - Duration::from_secs(1);
    let tally = receive_records(
        "zenoh",
        &mut child,
        saturated,
        paced,
        deadline,
        |nothing_yet, arrived| {
            if nothing_yet && last_hello.elapsed() > Duration::from_millis(200) {
                last_hello = Instant::now();
                done.put(vec![0u8]).wait().map_err(session::err)?;
            }
            let Some(sample) = rx
                .recv_timeout(Duration::from_millis(50))
                .map_err(session::err)?
            else {
                return Ok(());
            };
            let t = now_ns();
            for f in Frame::read_all(&sample.payload().to_bytes())? {
                let Frame::Transition(_, r) = f else {
                    bail!("zenoh: a frame that is not a transition");
                };
                arrived.push(Arrival {
                    seq: r.seq,
                    sent: r.policy_version,
                    at: t,
                });
            }
            Ok(())
        },
    )?;
    let mut wlat = Vec::with_capacity(weights.count as usize);
    let mut bytes = 0;
    while (wlat.len() as u64) < weights.count {
        if Instant::now() > deadline {
            let _ = child.kill();
            bail!(
                "zenoh: only {} of {} weights within {} s",
                wlat.len(),
                weights.count,
                RECEIVE_LIMIT.as_secs()
            );
        }
        if let Some(sample) = wx
            .recv_timeout(Duration::from_millis(50))
            .map_err(session::err)?
        {
            let t = now_ns();
            let payload = sample.payload().to_bytes();
            bytes = payload.len();
            let (_, sent) = read_weights(&payload)?;
            wlat.push(t.saturating_sub(sent));
        }
    }
    done.put(vec![1u8]).wait().map_err(session::err)?;
    finished(child, "zenoh publisher")?;
    wlat.sort_unstable();
    Ok((
        tally.result(),
        WeightsResult {
            bytes,
            p50_us: percentile(&wlat, 0.5),
            p99_us: percentile(&wlat, 0.99),
            received: wlat.len() as u64,
        },
    ))
}
