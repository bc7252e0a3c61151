//! The agent: which algorithm on which observations, and its learning numbers (thesis §3.5,
//! Tables 3.1–3.4). The defaults are the thesis's tables; [`AgentConfig::thesis_code`] holds
//! the values of the thesis's public code where they differ (REFERENCE.md §2). How actors
//! explore is not the agent's: it is [`super::ExploreConfig`].
use serde::{Deserialize, Serialize};

use super::ConfigError;
use crate::{Algo, ObsMode};

/// Layer sizes (thesis figs 3.2, 3.4, 3.5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NetConfig {
    /// Hidden layers of the state branch and of every visual branch: 400 → 300. The branches'
    /// last layers are added, so the second size is shared.
    pub hidden: [usize; 2],
    /// Hidden units of the κ branch (1 → 32 → n_actions, thesis code `TD3_s_network.py`).
    pub kappa_hidden: usize,
    /// LayerNorm on every hidden layer (thesis §3.5.1: yes).
    pub layer_norm: bool,
    /// Bound of the uniform initialisation of the output layers (actor, critic and Q heads, the
    /// κ branch's last layer); 0: U(±1/√fan_in) like every layer (the thesis's code). Ours:
    /// 3e-3 (**deviation**). The
    /// DDPG paper's 3e-3 starts the actor near the zero action everywhere: with 1/√300 its
    /// pre-tanh output has sd ≈ 0.5, a seed-specific drift of ±5 cm per step.
    pub output_init: f32,
    /// Whether TD3's and DDPG's critics read κ (beside the action, into the state branch's
    /// first layer). Thesis: no, only the actor does, so a critic cannot tell a pile of small
    /// objects from one of large ones and values every aim as their average.
    pub critic_kappa: bool,
}

impl Default for NetConfig {
    fn default() -> Self {
        Self {
            hidden: [400, 300],
            kappa_hidden: 32,
            layer_norm: true,
            output_init: 3e-3,
            critic_kappa: false,
        }
    }
}

/// TD3 (thesis §3.5.1, Table 3.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Td3Config {
    /// Actor learning rate α (2.5e-5).
    pub actor_lr: f64,
    /// Critic learning rate β (2.5e-4).
    pub critic_lr: f64,
    /// Soft update factor τ (0.01; code 0.001).
    pub tau: f64,
    /// Critic updates per actor (and target) update (2).
    pub policy_delay: u64,
    /// Standard deviation of the target policy smoothing noise, m (0.2 of the action bound, as
    /// in the TD3 paper; the thesis does not give it).
    pub target_noise: f32,
    /// Clip of the target policy smoothing noise, m ("TD3 clip parameter" 0.05; code 0.004).
    pub target_noise_clip: f32,
}

impl Default for Td3Config {
    fn default() -> Self {
        Self {
            actor_lr: 2.5e-5,
            critic_lr: 2.5e-4,
            tau: 0.01,
            policy_delay: 2,
            target_noise: 0.02,
            target_noise_clip: 0.05,
        }
    }
}

/// DDPG (thesis §3.5.2, Table 3.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DdpgConfig {
    /// Actor learning rate α (2.5e-5).
    pub actor_lr: f64,
    /// Critic learning rate β (2.5e-4).
    pub critic_lr: f64,
    /// Soft update factor τ (0.01; code 0.001).
    pub tau: f64,
}

impl Default for DdpgConfig {
    fn default() -> Self {
        Self {
            actor_lr: 2.5e-5,
            critic_lr: 2.5e-4,
            tau: 0.01,
        }
    }
}

/// Double-DQN (thesis §3.5.3, Table 3.4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DdqnConfig {
    /// Learning rate λ (2.5e-4).
    pub lr: f64,
    /// Updates between copies of the online network into the target network. Ours: 100
    /// (**deviation**; thesis, Table 3.4: 2). With 2 the target is nearly the online network
    /// and the Q values ran away: a mean Q of 5–14 in scaled reward units within 30 episodes,
    /// where no return exceeds ~5 (docs/results.md, "Double-DQN: the still action and the
    /// target period").
    pub target_update_every: u64,
    /// Added to the initial bias of the Q network's output for the still action (the one that
    /// neither moves the cup nor changes ω), in the learner's scaled reward units. Ours: 0.5
    /// (**deviation**; the thesis: 0, no bias).
    ///
    /// Why: the wrist turns only in the frames a move leaves (issue 13), so a pour needs ~26
    /// still steps in a row. A fresh Q network's greedy action is an arbitrary move in every
    /// state, and ε-greedy's uniform draws pick the still action 1 time in 9, so neither ever
    /// pours, and Double-DQN learns from timeouts only. With this bias a new Q network
    /// starts by pouring wherever the cup is, as a new actor with `net.output_init` starts
    /// near the zero action; with exploring starts the pours come from all over the plane.
    /// Training moves the bias like any other weight.
    pub still_bias: f32,
}

impl Default for DdqnConfig {
    fn default() -> Self {
        Self {
            lr: 2.5e-4,
            target_update_every: 100,
            still_bias: 0.5,
        }
    }
}

/// Everything that defines an agent: which algorithm on which observations, and its numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AgentConfig {
    /// The algorithm.
    #[serde(with = "named")]
    pub algo: Algo,
    /// The observation mode the networks read.
    #[serde(with = "named")]
    pub obs: ObsMode,
    /// Discount γ (Table 3.1: 0.99).
    pub gamma: f64,
    /// Batch size (Table 3.1: 64).
    pub batch_size: usize,
    /// Factor applied to rewards inside the learner before the TD targets (the environment's
    /// rewards, logs and reports stay the thesis's).
    ///
    /// **Deviation.** The thesis does not scale (1.0). Its rewards reach ±500 per episode, so
    /// critics start orders of magnitude off and spend most of the short training catching up;
    /// ours is 0.01, which keeps Q values of order one. Measured here (TD3 non-visual κ, seed 0,
    /// testing setting): 6.8 outliers per episode with 1.0 (and early stopping on a 20-episode
    /// window), 2.8 with 0.01 (and a 100-episode window); see `docs/results.md`.
    pub reward_scale: f32,
    /// Weight of the actor's action regulariser in TD3 and DDPG: the actor's loss adds
    /// `action_l2`·mean((π(s)/bound)²) (HER's `action_l2`, there 1.0; thesis: 0; ours: 0.1,
    /// **deviation**). Every nonzero move
    /// costs the pour time (the wrist turns only in the frames a move leaves) and a policy
    /// pressed against the plane's edge pays −2 per step, yet the critic's gradient through a
    /// saturated tanh is near zero; the regulariser lets such actions decay.
    pub action_l2: f64,
    /// Bound of the continuous (Δy, Δz) actions, m (thesis §3.1: 0.1; its code 0.01).
    pub action_bound: f32,
    /// Bound of the continuous Δω action, rad/s (thesis §3.1: 0.1).
    pub omega_bound: f32,
    /// Layer sizes.
    pub net: NetConfig,
    /// TD3's numbers.
    pub td3: Td3Config,
    /// DDPG's numbers.
    pub ddpg: DdpgConfig,
    /// Double-DQN's numbers.
    pub ddqn: DdqnConfig,
    /// Seed of the network initialisation and of the learner's own noise (Table 3.1: 0).
    pub seed: u64,
}

impl Default for AgentConfig {
    fn default() -> Self {
        Self {
            algo: Algo::Td3,
            obs: ObsMode::NonvisualKappa,
            gamma: 0.99,
            batch_size: 64,
            reward_scale: 0.01,
            action_l2: 0.1,
            action_bound: 0.1,
            omega_bound: 0.1,
            net: NetConfig::default(),
            td3: Td3Config::default(),
            ddpg: DdpgConfig::default(),
            ddqn: DdqnConfig::default(),
            seed: 0,
        }
    }
}

impl AgentConfig {
    /// The thesis's tables for `algo` on `obs` (Double-DQN's as Table 3.4: the target copied
    /// every 2 updates, no still bias); the other fields are the defaults.
    pub fn thesis(algo: Algo, obs: ObsMode) -> AgentConfig {
        AgentConfig {
            algo,
            obs,
            ddqn: DdqnConfig {
                target_update_every: 2,
                still_bias: 0.0,
                ..DdqnConfig::default()
            },
            ..AgentConfig::default()
        }
    }

    /// The agent part of the values of the thesis's public code where they differ from its text
    /// (REFERENCE.md §2): τ 0.001 and target-noise clip 0.004 (its actions are scaled by
    /// 1/100). Its exploration is [`super::ExploreConfig::thesis_code`].
    pub fn thesis_code(algo: Algo, obs: ObsMode) -> AgentConfig {
        let mut c = AgentConfig::thesis(algo, obs);
        c.td3.tau = 0.001;
        c.ddpg.tau = 0.001;
        c.td3.target_noise_clip = 0.004;
        c
    }

    /// Width of the continuous action (2 or 3) or number of discrete actions (9 or 27).
    pub fn n_actions(&self) -> usize {
        if self.algo.discrete() {
            self.obs.discrete_actions()
        } else {
            self.obs.action_dim()
        }
    }

    /// The still action's index and the bias its initial Q value gets
    /// ([`DdqnConfig::still_bias`]); `None` when there is none to add.
    pub fn still_bias(&self) -> Option<(usize, f32)> {
        (self.algo.discrete() && self.ddqn.still_bias != 0.0)
            .then(|| (self.obs.discrete_still_action(), self.ddqn.still_bias))
    }

    /// Per-component bounds of the continuous action.
    pub fn bounds(&self) -> Vec<f32> {
        let mut b = vec![self.action_bound; 2];
        if self.obs.visual() {
            b.push(self.omega_bound);
        }
        b
    }

    /// Checks ranges; run before building networks from a file's config.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::invalid("agent", m));
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma must lie in [0, 1]");
        }
        if self.batch_size == 0 {
            return bad("batch_size must be positive");
        }
        if !(self.action_l2 >= 0.0 && self.action_l2.is_finite()) {
            return bad("action_l2 must be finite and ≥ 0");
        }
        if !(self.reward_scale > 0.0 && self.reward_scale.is_finite()) {
            return bad("reward_scale must be positive");
        }
        if !(self.action_bound > 0.0 && self.omega_bound > 0.0) {
            return bad("action bounds must be positive");
        }
        if self.net.hidden.contains(&0) || self.net.kappa_hidden == 0 {
            return bad("layer sizes must be positive");
        }
        if !(self.net.output_init >= 0.0 && self.net.output_init.is_finite()) {
            return bad("net.output_init must be finite and ≥ 0");
        }
        for (name, tau) in [("td3.tau", self.td3.tau), ("ddpg.tau", self.ddpg.tau)] {
            if !(tau > 0.0 && tau <= 1.0) {
                return Err(ConfigError::invalid(
                    "agent",
                    format!("{name} must lie in (0, 1]"),
                ));
            }
        }
        if !self.ddqn.still_bias.is_finite() {
            return bad("ddqn.still_bias must be finite");
        }
        if self.td3.policy_delay == 0 || self.ddqn.target_update_every == 0 {
            return bad("policy_delay and target_update_every must be at least 1");
        }
        let lrs = [
            self.td3.actor_lr,
            self.td3.critic_lr,
            self.ddpg.actor_lr,
            self.ddpg.critic_lr,
            self.ddqn.lr,
        ];
        if lrs.iter().any(|lr| !(*lr > 0.0 && lr.is_finite())) {
            return bad("learning rates must be positive");
        }
        Ok(())
    }
}

/// Serialises `Algo` and `ObsMode` by their command-line names.
mod named {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};
    use std::fmt::Display;
    use std::str::FromStr;

    pub fn serialize<T: Display, S: Serializer>(v: &T, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(v)
    }

    pub fn deserialize<'de, T, D>(d: D) -> Result<T, D::Error>
    where
        T: FromStr,
        T::Err: Display,
        D: Deserializer<'de>,
    {
        let s = String::deserialize(d)?;
        s.parse().map_err(D::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_thesis_tables() {
        let c = AgentConfig::default();
        assert_eq!((c.gamma, c.batch_size), (0.99, 64));
        assert_eq!(
            (c.td3.actor_lr, c.td3.critic_lr, c.td3.tau),
            (2.5e-5, 2.5e-4, 0.01)
        );
        assert_eq!(c.td3.policy_delay, 2);
        // Our deviations (documented on the fields); the thesis preset keeps Table 3.4's.
        assert_eq!((c.ddqn.target_update_every, c.ddqn.still_bias), (100, 0.5));
        assert_eq!(c.net.hidden, [400, 300]);
        let code = AgentConfig::thesis_code(Algo::Td3, ObsMode::NonvisualKappa);
        assert_eq!((code.td3.tau, code.td3.target_noise_clip), (0.001, 0.004));
        c.validate().unwrap();
    }

    #[test]
    fn config_round_trips_through_toml_and_refuses_unknown_keys() {
        let c = AgentConfig::thesis_code(Algo::Ddqn, ObsMode::Structural);
        let text = toml::to_string(&c).unwrap();
        assert!(text.contains("algo = \"ddqn\""), "{text}");
        let back: AgentConfig = toml::from_str(&text).unwrap();
        assert_eq!(back, c);
        let err = toml::from_str::<AgentConfig>("gama = 0.9").unwrap_err();
        assert!(err.to_string().contains("gama"), "{err}");
        let err = toml::from_str::<AgentConfig>("obs = \"cam3\"").unwrap_err();
        assert!(err.to_string().contains("cam3"), "{err}");
        let mut bad = AgentConfig::default();
        bad.td3.tau = 0.0;
        assert!(bad.validate().is_err());
    }
}
