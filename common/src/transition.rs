//! The records every component exchanges, whatever the transport: a transition (actor → replay),
//! a batch (replay → learner) and a weights message (learner → actors), and the three small
//! interfaces the components talk through — an adder, a batch source and a weight source. Serial
//! mode plugs them together in one process ([`channel`]); the distributed runtime puts iceoryx2
//! behind the same traits.
use crate::{Algo, ObsMode};

/// One environment step as the replay stores it (thesis Algorithm 3.1, line 10): what the
/// actor hands over, the replay buffers and the transition log keeps. Its serde form is the
/// log's JSON message on `/pour/transitions` (the fields in this order); its `#[repr(C)]` shape
/// on shared memory is [`crate::wire::TransitionRecord`], with the conversion beside it.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transition {
    /// Which actor produced it.
    pub actor: u32,
    /// The actor's episode counter.
    pub episode: u64,
    /// Step within the episode, from 0.
    pub step: u32,
    /// Version of the policy weights that chose the action (0: before any weights arrived).
    pub policy_version: u64,
    /// Observation before the step (layout: [`ObsMode::layout`]).
    pub obs: Vec<f32>,
    /// The action taken: physical units for continuous algorithms (m, m, rad/s), the discrete
    /// index as f32 for Double-DQN.
    pub action: Vec<f32>,
    /// Reward of the step.
    pub reward: f32,
    /// Observation after the step.
    pub next_obs: Vec<f32>,
    /// The episode ended by itself: the bootstrap is cut.
    pub terminated: bool,
    /// The episode was cut off by the step limit: the bootstrap is kept.
    pub truncated: bool,
}

/// A batch of transitions in flat row-major arrays, ready for tensors.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Batch {
    /// Rows.
    pub size: usize,
    /// Observation width.
    pub obs_dim: usize,
    /// Action width.
    pub action_dim: usize,
    /// `size × obs_dim`.
    pub obs: Vec<f32>,
    /// `size × action_dim`.
    pub actions: Vec<f32>,
    /// `size`.
    pub rewards: Vec<f32>,
    /// `size × obs_dim`.
    pub next_obs: Vec<f32>,
    /// `size`: 1.0 where the transition terminated (bootstrap cut), else 0.0.
    pub terminated: Vec<f32>,
    /// `size`: importance-sampling weights (1.0 for uniform sampling).
    pub weights: Vec<f32>,
    /// `size`: buffer slots, for priority updates.
    pub indices: Vec<u64>,
}

impl Batch {
    /// An empty batch with room for `size` rows.
    pub fn with_capacity(size: usize, obs_dim: usize, action_dim: usize) -> Batch {
        Batch {
            size: 0,
            obs_dim,
            action_dim,
            obs: Vec::with_capacity(size * obs_dim),
            actions: Vec::with_capacity(size * action_dim),
            rewards: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * obs_dim),
            terminated: Vec::with_capacity(size),
            weights: Vec::with_capacity(size),
            indices: Vec::with_capacity(size),
        }
    }

    /// Appends one transition (tests and small tools; the replay fills batches from its arrays).
    pub fn push(&mut self, t: &Transition, index: u64) -> Result<(), TransitionError> {
        check_dims(t, self.obs_dim, self.action_dim)?;
        self.obs.extend_from_slice(&t.obs);
        self.actions.extend_from_slice(&t.action);
        self.rewards.push(t.reward);
        self.next_obs.extend_from_slice(&t.next_obs);
        self.terminated.push(if t.terminated { 1.0 } else { 0.0 });
        self.weights.push(1.0);
        self.indices.push(index);
        self.size += 1;
        Ok(())
    }
}

/// A transition that does not fit the run's layout, or holds non-finite numbers.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TransitionError {
    /// A vector has the wrong length.
    #[error("{field} has {got} values, the run's layout needs {expected}")]
    Dimension {
        /// Which field.
        field: &'static str,
        /// Its length.
        got: usize,
        /// The layout's length.
        expected: usize,
    },
    /// NaN or infinity in a field: refused so it cannot poison the networks.
    #[error("{field} holds a non-finite value")]
    NonFinite {
        /// Which field.
        field: &'static str,
    },
}

/// Checks a transition against a layout: lengths and finiteness.
pub fn check_dims(
    t: &Transition,
    obs_dim: usize,
    action_dim: usize,
) -> Result<(), TransitionError> {
    for (field, got, expected) in [
        ("obs", t.obs.len(), obs_dim),
        ("next_obs", t.next_obs.len(), obs_dim),
        ("action", t.action.len(), action_dim),
    ] {
        if got != expected {
            return Err(TransitionError::Dimension {
                field,
                got,
                expected,
            });
        }
    }
    let finite = |v: &[f32]| v.iter().all(|x| x.is_finite());
    for (field, ok) in [
        ("obs", finite(&t.obs)),
        ("next_obs", finite(&t.next_obs)),
        ("action", finite(&t.action)),
        ("reward", t.reward.is_finite()),
    ] {
        if !ok {
            return Err(TransitionError::NonFinite { field });
        }
    }
    Ok(())
}

/// A versioned copy of the policy network's parameters, flattened in name order.
#[derive(Debug, Clone, PartialEq)]
pub struct Weights {
    /// Increases by one each time the learner publishes.
    pub version: u64,
    /// Which algorithm's policy (actor network, or Q network for Double-DQN).
    pub algo: Algo,
    /// Which observation mode the network reads.
    pub obs: ObsMode,
    /// The parameters.
    pub data: Vec<f32>,
}

/// Where a learner publishes its weights (serial: a channel; distributed: an iceoryx2
/// publisher; offline: nowhere).
pub trait WeightSink {
    /// The error of one publication.
    type Error: std::error::Error + Send + Sync + 'static;
    /// Publishes `w` to every actor.
    fn publish(&mut self, w: Weights) -> Result<(), Self::Error>;
}

/// A sink that keeps nothing (offline training has no actors).
#[derive(Debug, Clone, Copy, Default)]
pub struct NoActors;

impl WeightSink for NoActors {
    type Error = std::convert::Infallible;
    fn publish(&mut self, _: Weights) -> Result<(), Self::Error> {
        Ok(())
    }
}

/// Where an actor puts its transitions (serial: a channel; distributed: an iceoryx2 publisher).
pub trait TransitionSink {
    /// Hands over one transition; an error means it was not accepted (the caller counts it).
    fn add(&mut self, t: Transition) -> Result<(), SinkError>;
}

/// Where an actor gets its weights from.
pub trait WeightSource {
    /// The newest weights not yet returned, if any.
    fn latest(&mut self) -> Option<Weights>;
}

/// A transition that could not be handed over.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SinkError {
    /// The receiving side is gone.
    #[error("the replay side has disconnected")]
    Disconnected,
    /// The receiving side did not take it in time.
    #[error("the replay side did not accept the transition in time")]
    Timeout,
}

/// The in-process transport of serial mode: crossbeam channels behind the same traits.
pub mod channel {
    use super::*;
    use crossbeam::channel::{Receiver, Sender, TryRecvError};

    /// The actor's end for transitions.
    pub struct ChannelSink(pub Sender<Transition>);

    impl TransitionSink for ChannelSink {
        fn add(&mut self, t: Transition) -> Result<(), SinkError> {
            self.0.send(t).map_err(|_| SinkError::Disconnected)
        }
    }

    /// The learner's end for weights.
    pub struct ChannelPublisher(pub Sender<Weights>);

    /// The actors' end of a [`ChannelPublisher`] is gone.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
    #[error("the actor side of the weights channel has disconnected")]
    pub struct Disconnected;

    impl WeightSink for ChannelPublisher {
        type Error = Disconnected;
        fn publish(&mut self, w: Weights) -> Result<(), Disconnected> {
            self.0.send(w).map_err(|_| Disconnected)
        }
    }

    /// The actor's end for weights: keeps only the newest message (like history 1).
    pub struct ChannelWeights(pub Receiver<Weights>);

    impl WeightSource for ChannelWeights {
        fn latest(&mut self) -> Option<Weights> {
            let mut newest = None;
            loop {
                match self.0.try_recv() {
                    Ok(w) => newest = Some(w),
                    Err(TryRecvError::Empty | TryRecvError::Disconnected) => return newest,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(obs: usize, act: usize) -> Transition {
        Transition {
            obs: vec![0.5; obs],
            action: vec![0.1; act],
            next_obs: vec![0.25; obs],
            reward: -1.0,
            terminated: true,
            ..Default::default()
        }
    }

    #[test]
    fn batch_push_checks_the_layout_and_flags() {
        let mut b = Batch::with_capacity(2, 3, 2);
        b.push(&t(3, 2), 7).unwrap();
        assert_eq!(b.size, 1);
        assert_eq!(b.terminated, [1.0]);
        assert_eq!(b.indices, [7]);
        let err = b.push(&t(4, 2), 8).unwrap_err();
        assert!(err.to_string().contains("obs has 4 values"), "{err}");
        let mut nan = t(3, 2);
        nan.reward = f32::NAN;
        assert_eq!(
            b.push(&nan, 9),
            Err(TransitionError::NonFinite { field: "reward" })
        );
        assert_eq!(b.size, 1, "refused rows are not half-added");
    }

    #[test]
    fn channel_weights_return_only_the_newest() {
        let (tx, rx) = crossbeam::channel::unbounded();
        let mut src = channel::ChannelWeights(rx);
        assert!(src.latest().is_none());
        for version in 1..=3 {
            tx.send(Weights {
                version,
                algo: Algo::Td3,
                obs: ObsMode::Nonvisual,
                data: vec![],
            })
            .unwrap();
        }
        assert_eq!(src.latest().map(|w| w.version), Some(3));
        assert!(src.latest().is_none());
    }
}
