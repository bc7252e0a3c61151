//! What a joined host may send: the hub admits a message, and each frame of it, before
//! anything of it reaches the replay or the supervisor. A host publishes only for the actor ids
//! it was given when it joined; a message over [`MAX_MESSAGE_BYTES`], a frame of an id it was
//! not given, a frame of a host that never joined, a frame only the hub sends and a record
//! that does not decode to the run's layout (dimensions, flags, non-finite values) are refused
//! and counted per host ([`HostRefusals`]), never trained on.
use std::ops::Range;

use pour_common::iox::Role;
use serde::{Deserialize, Serialize};

use super::wire::Frame;

/// The largest message the hub decodes from a joined host: a joined bridge sends at most
/// [`super::join::MAX_FRAMES`] transition frames (about 2.5 KB each at the widest layout) and a
/// few small ones per message; 4 MiB leaves room for its actor totals, and bounds what a host
/// can make the hub allocate.
pub const MAX_MESSAGE_BYTES: usize = 4 << 20;

/// Why a joined host's message or frame was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The message is larger than [`MAX_MESSAGE_BYTES`].
    #[error("a message of {0} bytes (the limit is {MAX_MESSAGE_BYTES})")]
    Oversized(usize),
    /// The host never joined (no actor ids are its).
    #[error("a host that has not joined")]
    Unknown,
    /// A frame for an actor id the host was not given.
    #[error("a frame of actor {actor}, not one of its actors {first}..{end}")]
    ForeignActor {
        /// The id in the frame.
        actor: u32,
        /// The host's first id.
        first: u32,
        /// One past its last id.
        end: u32,
    },
    /// A record that does not decode to the run's layout.
    #[error("an invalid record: {0}")]
    Invalid(String),
}

/// What the hub refused of one joined host, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct HostRefusals {
    /// Messages over the size limit.
    pub oversized: u64,
    /// Frames of a host that never joined.
    pub unknown_host: u64,
    /// Frames for actor ids not the host's.
    pub foreign_actor: u64,
    /// Records that did not decode to the run's layout.
    pub invalid: u64,
}

/// `bridge-refusals.json` (`RunDir::bridge_refusals`): what the hub refused.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct RefusalsFile {
    /// TLS handshakes refused (peers without a certificate of the run's CA; not TLS at all).
    pub tls_handshakes: u64,
    /// What each joined host sent that was refused, by host number.
    pub hosts: std::collections::BTreeMap<u32, HostRefusals>,
}

impl HostRefusals {
    /// Counts `r`.
    pub fn note(&mut self, r: &Refusal) {
        match r {
            Refusal::Oversized(_) => self.oversized += 1,
            Refusal::Unknown => self.unknown_host += 1,
            Refusal::ForeignActor { .. } => self.foreign_actor += 1,
            Refusal::Invalid(_) => self.invalid += 1,
        }
    }

    /// Every refusal.
    pub fn total(&self) -> u64 {
        self.oversized + self.unknown_host + self.foreign_actor + self.invalid
    }
}

/// Refuses a message larger than [`MAX_MESSAGE_BYTES`] before it is decoded.
pub fn message(len: usize) -> Result<(), Refusal> {
    if len > MAX_MESSAGE_BYTES {
        return Err(Refusal::Oversized(len));
    }
    Ok(())
}

/// Admits `frame` from a host given the actor ids `ids` (`None`: a host that never joined), in
/// a run whose transitions have `obs_dim` observation and `action_dim` action values.
pub fn frame(
    frame: &Frame,
    ids: Option<Range<u32>>,
    obs_dim: usize,
    action_dim: usize,
) -> Result<(), Refusal> {
    let Some(ids) = ids else {
        return Err(Refusal::Unknown);
    };
    let own = |actor: u32| {
        if ids.contains(&actor) {
            Ok(())
        } else {
            Err(Refusal::ForeignActor {
                actor,
                first: ids.start,
                end: ids.end,
            })
        }
    };
    let invalid = |what: String| Err(Refusal::Invalid(what));
    match frame {
        Frame::Transition(_, record) => {
            own(record.actor)?;
            let t = record
                .decode()
                .map_err(|e| Refusal::Invalid(e.to_string()))?;
            if t.obs.len() != obs_dim || t.action.len() != action_dim {
                return invalid(format!(
                    "{} observation and {} action values, the run's are {obs_dim} and {action_dim}",
                    t.obs.len(),
                    t.action.len()
                ));
            }
            let finite = t
                .obs
                .iter()
                .chain(&t.next_obs)
                .chain(&t.action)
                .all(|x| x.is_finite())
                && t.reward.is_finite();
            if !finite {
                return invalid("non-finite values".into());
            }
            Ok(())
        }
        Frame::Episode(e) => {
            let e = e.episode().map_err(|e| Refusal::Invalid(e.to_string()))?;
            own(e.actor)
        }
        Frame::Stats(r) => {
            if r.role != Role::Actor as u32 {
                return invalid(format!("a stats record of role {}", r.role));
            }
            own(r.id)
        }
        Frame::Totals(json) => {
            let totals: std::collections::BTreeMap<u32, super::ActorTotals> =
                serde_json::from_slice(json).map_err(|e| Refusal::Invalid(e.to_string()))?;
            totals.keys().try_for_each(|&id| own(id))
        }
        Frame::Hello(_) | Frame::Alive | Frame::Stopped => Ok(()),
        Frame::Ack(_) | Frame::Heartbeat(_) | Frame::Stop | Frame::Resend | Frame::Bye => {
            invalid("a frame only the hub sends".into())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pour_common::Transition;
    use pour_common::wire::TransitionRecord;

    fn record(actor: u32, obs_dim: usize) -> Box<TransitionRecord> {
        let t = Transition {
            obs: vec![0.5; obs_dim],
            next_obs: vec![0.25; obs_dim],
            action: vec![0.01, -0.02],
            actor,
            ..Default::default()
        };
        Box::new(TransitionRecord::encode(&t, 1).unwrap())
    }

    #[test]
    fn a_host_sends_only_for_its_own_actors_and_the_runs_layout() {
        let ids = Some(2..4);
        let ok = Frame::Transition(7, record(3, 6));
        assert_eq!(frame(&ok, ids.clone(), 6, 2), Ok(()));
        // The main host's actor 0, and another joined host's actor 4.
        for actor in [0, 4] {
            let r = frame(&Frame::Transition(7, record(actor, 6)), ids.clone(), 6, 2);
            assert!(matches!(r, Err(Refusal::ForeignActor { actor: a, .. }) if a == actor));
        }
        // Another layout, a non-finite value, bad flags.
        let wide = frame(&Frame::Transition(7, record(3, 9)), ids.clone(), 6, 2);
        assert!(matches!(wide, Err(Refusal::Invalid(_))), "{wide:?}");
        let mut nan = record(3, 6);
        nan.reward = f32::NAN;
        assert!(matches!(
            frame(&Frame::Transition(7, nan), ids.clone(), 6, 2),
            Err(Refusal::Invalid(_))
        ));
        let mut flags = record(3, 6);
        flags.flags = 0xff;
        assert!(matches!(
            frame(&Frame::Transition(7, flags), ids.clone(), 6, 2),
            Err(Refusal::Invalid(_))
        ));
        // A host that never joined, and frames only the hub sends.
        assert_eq!(frame(&ok, None, 6, 2), Err(Refusal::Unknown));
        for hub_only in [Frame::Stop, Frame::Resend, Frame::Bye] {
            assert!(matches!(
                frame(&hub_only, ids.clone(), 6, 2),
                Err(Refusal::Invalid(_))
            ));
        }
        // Stats and totals of ids not its own.
        let stats = pour_common::iox::StatsRecord::new(
            Role::Actor,
            9,
            pour_common::iox::ProcessState::Running,
        );
        assert!(matches!(
            frame(&Frame::Stats(stats), ids.clone(), 6, 2),
            Err(Refusal::ForeignActor { .. })
        ));
        let totals: std::collections::BTreeMap<u32, crate::bridge::ActorTotals> =
            [(2, Default::default()), (5, Default::default())].into();
        let totals = serde_json::to_vec(&totals).unwrap();
        let r = frame(&Frame::Totals(totals.to_vec()), ids, 6, 2);
        assert!(
            matches!(r, Err(Refusal::ForeignActor { actor: 5, .. })),
            "{r:?}"
        );
    }

    #[test]
    fn an_oversized_message_is_refused_before_it_is_read() {
        assert_eq!(message(MAX_MESSAGE_BYTES), Ok(()));
        assert_eq!(
            message(MAX_MESSAGE_BYTES + 1),
            Err(Refusal::Oversized(MAX_MESSAGE_BYTES + 1))
        );
        let mut counts = HostRefusals::default();
        counts.note(&Refusal::Oversized(1));
        counts.note(&Refusal::Unknown);
        assert_eq!(
            (counts.oversized, counts.unknown_host, counts.total()),
            (1, 1, 2)
        );
    }
}
