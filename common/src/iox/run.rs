//! The services of a distributed run, each opened through one function here so that every
//! process agrees on its settings (DESIGN.md: actors → replay transitions, learner ↔ replay
//! batches and priorities, learner → actors weights, everyone → supervisor stats).
//!
//! Everything the replay serves wakes it through one event service ([`REPLAY_WAKE`]), and the
//! learner's batches wake it through [`LEARNER_WAKE`], so no process busy-polls while idle.
use std::time::Duration;

use iceoryx2::prelude::*;

use super::slices::{SliceService, slice_service};
use super::weights::MAX_ACTORS;
use super::{IoxError, Ipc, StreamService, StreamSettings, stream_service_waking};
use crate::config::Setting;
use crate::wire::{MAX_ACTION, MAX_OBS, TransitionRecord, WireError};
use crate::{Batch, EpisodeReport};

/// The event the replay sleeps on.
pub const REPLAY_WAKE: &str = "pour/replay/wake";
/// The event the learner sleeps on.
pub const LEARNER_WAKE: &str = "pour/learner/wake";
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

/// How long a sender waits for a full receiver before reporting (and then retrying).
pub const BACKPRESSURE_REPORT: Duration = Duration::from_secs(5);

/// Transitions, actors → replay: lossless, backpressure.
pub fn transitions(node: &Node<Ipc>) -> Result<StreamService<TransitionRecord>, IoxError> {
    stream_service_waking(
        node,
        "pour/transitions",
        REPLAY_WAKE,
        StreamSettings {
            subscriber_buffer: 256,
            backpressure_timeout: BACKPRESSURE_REPORT,
            max_publishers: MAX_ACTORS,
        },
    )
}

/// Batch requests, learner → replay.
pub fn batch_requests(node: &Node<Ipc>) -> Result<StreamService<BatchRequest>, IoxError> {
    stream_service_waking(
        node,
        "pour/batch_requests",
        REPLAY_WAKE,
        StreamSettings {
            subscriber_buffer: 64,
            backpressure_timeout: BACKPRESSURE_REPORT,
            max_publishers: 2,
        },
    )
}

/// Payload length of a batch of `size` rows.
pub fn batch_len(size: usize, obs_dim: usize, action_dim: usize) -> usize {
    size * (2 * obs_dim + action_dim + 4)
}

/// Batches, replay → learner.
pub fn batches(node: &Node<Ipc>) -> Result<SliceService<BatchHeader>, IoxError> {
    slice_service(
        node,
        "pour/batches",
        LEARNER_WAKE,
        batch_len(MAX_BATCH, MAX_OBS, MAX_ACTION),
        StreamSettings {
            subscriber_buffer: 16,
            backpressure_timeout: BACKPRESSURE_REPORT,
            max_publishers: 2,
        },
    )
}

/// Priority updates, learner → replay.
pub fn priorities(node: &Node<Ipc>) -> Result<SliceService<PriorityHeader>, IoxError> {
    slice_service(
        node,
        "pour/priorities",
        REPLAY_WAKE,
        2 * MAX_BATCH,
        StreamSettings {
            subscriber_buffer: 64,
            backpressure_timeout: BACKPRESSURE_REPORT,
            max_publishers: 2,
        },
    )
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

/// The replay's acknowledgement of an actor's stream. `taken`: records that have left shared
/// memory and are the replay's (a stopping actor waits for all of them, since samples still
/// queued live in the actor's own shared memory and die with it). `admitted`: records the rate
/// limiter has let into the buffer (an actor keeps at most its window beyond this).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::Ack.v2")]
#[repr(C)]
pub struct Ack {
    /// The actor.
    pub actor: u32,
    /// Explicit padding.
    pub _pad: u32,
    /// Records taken so far from it (its next expected `seq`).
    pub taken: u64,
    /// Records admitted into the buffer (or refused) so far.
    pub admitted: u64,
}

/// Acks, replay → actors: latest-value (safe overflow on).
pub fn acks(
    node: &Node<Ipc>,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Ipc, Ack, ()>, IoxError>
{
    let name = "pour/replay/acks";
    let err = |detail: String| IoxError::Service {
        service: name.to_owned(),
        detail,
    };
    node.service_builder(&ServiceName::new(name).map_err(|e| err(format!("{e:?}")))?)
        .publish_subscribe::<Ack>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(4 * MAX_ACTORS)
        .history_size(0)
        .max_publishers(1)
        .max_subscribers(MAX_ACTORS + 2)
        .max_nodes(MAX_ACTORS + 8)
        .open_or_create()
        .map_err(|e| err(e.to_string()))
}

/// An episode an actor finished (actor → replay, for the log's `/pour/episodes` topic).
#[derive(Debug, Default, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("pour::EpisodeRecord.v2")]
#[repr(C)]
pub struct EpisodeRecord {
    /// The actor.
    pub actor: u32,
    /// Objects of the episode.
    pub objects: u32,
    /// The actor's episode counter.
    pub episode: u64,
    /// Reset seed.
    pub seed: u64,
    /// Policy version at its end.
    pub policy_version: u64,
    /// Objects in the box.
    pub in_box: u32,
    /// Objects left in the cup.
    pub in_cup: u32,
    /// Outliers.
    pub outliers: u32,
    /// Steps.
    pub steps: u32,
    /// Object size, m.
    pub side: f32,
    /// Sum of rewards.
    pub reward: f32,
    /// 0 training, 1 testing.
    pub setting: u32,
    /// 1 when it ended by timeout.
    pub truncated: u32,
}

impl EpisodeRecord {
    /// The record of actor `actor`'s finished episode `e` in `setting`.
    pub fn new(e: &EpisodeReport, setting: Setting) -> EpisodeRecord {
        EpisodeRecord {
            actor: e.actor,
            objects: e.objects,
            episode: e.episode,
            seed: e.seed,
            policy_version: e.policy_version,
            in_box: e.in_box,
            in_cup: e.in_cup,
            outliers: e.outliers,
            steps: e.steps,
            side: e.side,
            reward: e.reward,
            setting: u32::from(setting == Setting::Testing),
            truncated: u32::from(e.truncated),
        }
    }

    /// The setting it ran in.
    pub fn setting(&self) -> Setting {
        if self.setting == 1 {
            Setting::Testing
        } else {
            Setting::Training
        }
    }

    /// As the learner loop's report.
    pub fn report(&self) -> EpisodeReport {
        EpisodeReport {
            actor: self.actor,
            episode: self.episode,
            seed: self.seed,
            objects: self.objects,
            side: self.side,
            in_box: self.in_box,
            in_cup: self.in_cup,
            outliers: self.outliers,
            reward: self.reward,
            steps: self.steps,
            truncated: self.truncated != 0,
            policy_version: self.policy_version,
        }
    }
}

/// Episode summaries, actors → replay: lossless.
pub fn episodes(node: &Node<Ipc>) -> Result<StreamService<EpisodeRecord>, IoxError> {
    stream_service_waking(
        node,
        "pour/episodes",
        REPLAY_WAKE,
        StreamSettings {
            subscriber_buffer: 64,
            backpressure_timeout: BACKPRESSURE_REPORT,
            max_publishers: MAX_ACTORS,
        },
    )
}
