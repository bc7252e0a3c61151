//! The services of a distributed run, each declared here by its name, payload and settings
//! ([`super::qos`]), so that every process agrees on them (DESIGN.md: actors → replay
//! transitions and episodes, replay → actors acks, learner ↔ replay batch requests, batches
//! and priorities; weights and stats are in their own modules).
//!
//! Everything the replay serves wakes it through one event service ([`qos::REPLAY_WAKE`]), and
//! the learner's batches wake it through [`qos::LEARNER_WAKE`], so no process busy-polls while
//! idle. The episode and transition records are [`crate::wire`]'s.
use iceoryx2::prelude::*;

use super::error::OpenError;
use super::service::Service;
use super::{Ipc, qos};
use crate::Batch;
use crate::wire::{EpisodeRecord, MAX_ACTION, MAX_OBS, TransitionRecord, WireError};

/// Largest batch the batch service carries.
pub const MAX_BATCH: usize = 256;

/// A learner's request for one batch.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::BatchRequest.v1")]
#[repr(C)]
pub struct BatchRequest {
    /// The learner's request counter.
    pub seq: u64,
    /// Rows wanted.
    pub size: u32,
    /// Explicit padding.
    pub _pad: u32,
}

/// The header of a batch message; the payload is obs (size × obs_dim), actions (size ×
/// action_dim), rewards, next obs, terminated (1/0), importance weights, then the buffer
/// slots as u32 bit patterns (size each).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::BatchHeader.v1")]
#[repr(C)]
pub struct BatchHeader {
    /// The request this answers.
    pub seq: u64,
    /// Transitions the replay had inserted when it sampled (policy-lag and ratio reports).
    pub inserted: u64,
    /// Rows.
    pub size: u32,
    /// Observation width.
    pub obs_dim: u32,
    /// Action width.
    pub action_dim: u32,
    /// Explicit padding.
    pub _pad: u32,
}

/// The header of a priorities message: `count` slots (u32 bit patterns), then `count` TD
/// errors.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::PriorityHeader.v1")]
#[repr(C)]
pub struct PriorityHeader {
    /// Entries.
    pub count: u32,
    /// Explicit padding.
    pub _pad: u32,
}

/// Transitions, actors → replay.
pub fn transitions(node: &Node<Ipc>) -> Result<Service<TransitionRecord>, OpenError> {
    Service::open(node, "pour/transitions", &qos::TRANSITIONS, 0)
}

/// Batch requests, learner → replay.
pub fn batch_requests(node: &Node<Ipc>) -> Result<Service<BatchRequest>, OpenError> {
    Service::open(node, "pour/batch_requests", &qos::BATCH_REQUESTS, 0)
}

/// Payload length of a batch of `size` rows.
pub fn batch_len(size: usize, obs_dim: usize, action_dim: usize) -> usize {
    size * (2 * obs_dim + action_dim + 4)
}

/// Batches, replay → learner, sized for the largest batch of the largest layout.
pub fn batches(node: &Node<Ipc>) -> Result<Service<[f32], BatchHeader>, OpenError> {
    let max_len = batch_len(MAX_BATCH, MAX_OBS, MAX_ACTION);
    Service::open(node, "pour/batches", &qos::BATCHES, max_len)
}

/// Priority updates, learner → replay: slots and TD errors of up to a largest batch.
pub fn priorities(node: &Node<Ipc>) -> Result<Service<[f32], PriorityHeader>, OpenError> {
    Service::open(node, "pour/priorities", &qos::PRIORITIES, 2 * MAX_BATCH)
}

/// Writes `batch` as a batch payload into `out` (cleared first).
pub fn encode_batch(batch: &Batch, out: &mut Vec<f32>) {
    out.clear();
    out.extend_from_slice(&batch.obs);
    out.extend_from_slice(&batch.actions);
    out.extend_from_slice(&batch.rewards);
    out.extend_from_slice(&batch.next_obs);
    out.extend_from_slice(&batch.terminated);
    out.extend_from_slice(&batch.weights);
    out.extend(batch.indices.iter().map(|i| f32::from_bits(*i as u32)));
}

/// Reads a batch payload; refuses one whose length does not match its header.
pub fn decode_batch(h: &BatchHeader, data: &[f32], batch: &mut Batch) -> Result<(), WireError> {
    let (b, d, a) = (h.size as usize, h.obs_dim as usize, h.action_dim as usize);
    if b > MAX_BATCH || d > MAX_OBS || a > MAX_ACTION || data.len() != batch_len(b, d, a) {
        return Err(WireError::Length {
            field: "batch payload",
            value: data.len(),
            max: batch_len(b.min(MAX_BATCH), d.min(MAX_OBS), a.min(MAX_ACTION)),
        });
    }
    let mut rest = data;
    let mut take = |n: usize| {
        let (head, tail) = rest.split_at(n);
        rest = tail;
        head
    };
    batch.size = b;
    batch.obs_dim = d;
    batch.action_dim = a;
    batch.obs.clear();
    batch.obs.extend_from_slice(take(b * d));
    batch.actions.clear();
    batch.actions.extend_from_slice(take(b * a));
    batch.rewards.clear();
    batch.rewards.extend_from_slice(take(b));
    batch.next_obs.clear();
    batch.next_obs.extend_from_slice(take(b * d));
    batch.terminated.clear();
    batch.terminated.extend_from_slice(take(b));
    batch.weights.clear();
    batch.weights.extend_from_slice(take(b));
    batch.indices.clear();
    batch
        .indices
        .extend(take(b).iter().map(|x| x.to_bits() as u64));
    Ok(())
}

/// The replay's acknowledgement of an actor's stream (one process's transitions publisher:
/// a restarted actor starts a new stream). `taken`: records that have left shared memory and
/// are the replay's (a stopping actor waits for all of them). `admitted`: records the rate
/// limiter has let into the buffer (an actor keeps at most its window beyond this).
/// `durable`: records written to the replay's log and flushed (or refused), which the actor
/// may forget; it sends the others again when the replay restarts. `lowest`: the lowest record
/// of the stream this replay process has received, which says whether `durable` can be
/// trusted yet (see the field). `incarnation` tells one replay process from the next. A
/// [`Ack::heartbeat`] (no stream) carries only that: the replay sends one every half second,
/// so its clients notice a restart.
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::Ack.v5")]
#[repr(C)]
pub struct Ack {
    /// The stream: the [`super::SenderId`] of the actor's transitions sender; 0 in a heartbeat.
    pub stream: u128,
    /// The actor.
    pub actor: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// The lowest `seq` of the stream this replay process has received (0 for a stream it saw
    /// from its start). A restarted replay's `durable` says "everything below is in the log",
    /// which holds only from the record its actor sent again first: records sent before the
    /// actor noticed the restart can arrive first, and the replay cannot tell them from that
    /// first resend. An actor takes `durable` only once `lowest` is at or below where its
    /// resends began.
    pub lowest: u64,
    /// Records taken so far from the stream (its next expected `seq`).
    pub taken: u64,
    /// Records of the stream admitted into the buffer (or refused) so far.
    pub admitted: u64,
    /// Records of the stream that are durable: logged and flushed, or refused.
    pub durable: u64,
    /// The replay process that sends it (its start time, ns since the epoch).
    pub incarnation: u64,
}

impl Ack {
    /// The replay `incarnation`'s heartbeat.
    pub fn heartbeat(incarnation: u64) -> Ack {
        Ack {
            incarnation,
            ..Ack::default()
        }
    }

    /// Whether this is a heartbeat (names no stream).
    pub fn is_heartbeat(&self) -> bool {
        self.stream == 0
    }
}

/// Acks, replay → actors (and heartbeats, replay → actors and learner).
pub fn acks(node: &Node<Ipc>) -> Result<Service<Ack>, OpenError> {
    Service::open(node, "pour/replay/acks", &qos::ACKS, 0)
}

/// Episode summaries, actors → replay.
pub fn episodes(node: &Node<Ipc>) -> Result<Service<EpisodeRecord>, OpenError> {
    Service::open(node, "pour/episodes", &qos::EPISODES, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batches_round_trip_through_the_payload_layout() {
        let mut b = Batch::with_capacity(3, 2, 1);
        for i in 0..3u32 {
            let t = crate::Transition {
                obs: vec![i as f32, 1.0],
                action: vec![i as f32 * 2.0],
                reward: -(i as f32),
                next_obs: vec![9.0, i as f32],
                terminated: i == 1,
                ..Default::default()
            };
            b.push(&t, 1_000_000 + i as u64).unwrap();
        }
        let mut payload = Vec::new();
        encode_batch(&b, &mut payload);
        let h = BatchHeader {
            size: 3,
            obs_dim: 2,
            action_dim: 1,
            ..Default::default()
        };
        assert_eq!(payload.len(), batch_len(3, 2, 1));
        let mut back = Batch::default();
        decode_batch(&h, &payload, &mut back).unwrap();
        assert_eq!(back, b);
        assert!(decode_batch(&h, &payload[1..], &mut back).is_err());
        let huge = BatchHeader { size: 100_000, ..h };
        assert!(decode_batch(&huge, &payload, &mut back).is_err());
    }
}
