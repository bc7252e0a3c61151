//! The actor component: one environment, the latest policy weights and its own exploration.
//! [`ActorWorker::step`] takes one environment step and hands the transition to a
//! [`TransitionSink`]; [`ActorWorker::sync`] takes new weights from a [`WeightSource`]. Serial
//! training calls both in the thesis's loop; the distributed actor process calls them over
//! iceoryx2. The worker does not know which.
use pour_agent::{AgentConfig, Decision, Policy};
use pour_common::config::ExploreConfig;
use pour_common::stream::Stream;
use pour_common::{Episode, RunConfig, Transition, TransitionSink, WeightSource};
use rand::Rng;

use crate::env::{Action, EnvError, PourEnv, actions};
use crate::explore::Exploration;

/// Errors of the actor component.
#[derive(Debug, thiserror::Error)]
pub enum WorkerError {
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The policy refused an observation or weights.
    #[error(transparent)]
    Policy(#[from] pour_agent::AgentError),
    /// The transition could not be handed over.
    #[error("transition not accepted: {0}")]
    Sink(#[from] pour_common::SinkError),
    /// The environment's and the agent's observation modes differ.
    #[error("the environment observes {env}, the agent reads {agent}")]
    Mode {
        /// Environment's mode.
        env: pour_common::ObsMode,
        /// Agent's mode.
        agent: pour_common::ObsMode,
    },
}

/// The seed of episode `episode` of actor `actor` in a run seeded `run_seed` (splitmix64 of
/// the three, so neighbouring actors and episodes get unrelated piles).
pub fn episode_seed(run_seed: u64, actor: u32, episode: u64) -> u64 {
    let mut z = run_seed
        ^ (actor as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15)
        ^ episode.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Chooses an action: the policy's, explored (training) or not (evaluation).
pub struct Chooser {
    /// The policy network.
    pub policy: Policy,
    /// How to explore.
    pub exploration: Exploration,
    rng: Stream,
    warmup_steps: u64,
}

impl Chooser {
    /// A chooser for training: the policy of `config`, exploring as `explore` says, seeded by
    /// `seed`.
    pub fn training(
        config: &AgentConfig,
        explore: &ExploreConfig,
        seed: u64,
    ) -> Result<Chooser, WorkerError> {
        let exploration = if config.algo.discrete() {
            Exploration::epsilon_greedy(explore.clone())
        } else {
            Exploration::continuous(&explore.noise, config.obs.action_dim())
        };
        Ok(Chooser {
            policy: Policy::new(config)?,
            exploration,
            rng: pour_common::stream::seeded(seed),
            warmup_steps: explore.warmup_steps,
        })
    }

    /// A chooser with no exploration (evaluation).
    pub fn greedy(policy: Policy) -> Chooser {
        Chooser {
            policy,
            exploration: Exploration::Greedy,
            rng: pour_common::stream::seeded(0),
            warmup_steps: 0,
        }
    }

    /// The action for `obs` after `step` actor steps: the env action and what the transition
    /// stores (physical continuous action, or the discrete index).
    pub fn choose(&mut self, obs: &[f32], step: u64) -> Result<(Action, Vec<f32>), WorkerError> {
        let config = self.policy.config();
        let visual = config.obs.visual();
        let warm = step < self.warmup_steps;
        match self.policy.act(obs)? {
            Decision::Continuous(mut a) => {
                let bounds = config.bounds();
                if warm {
                    for (x, b) in a.iter_mut().zip(&bounds) {
                        *x = self.rng.random_range(-*b..=*b);
                    }
                } else {
                    // The noise's σ and clip are in units of Δy's and Δz's bound; a component
                    // with another bound (the amount task's Δω, 10× wider) gets noise scaled to
                    // it. Where every bound is the same (every other mode) the factor is 1.0
                    // exactly.
                    let unit = config.action_bound;
                    let noise = self.exploration.noise(&mut self.rng, a.len());
                    for ((x, n), b) in a.iter_mut().zip(noise).zip(&bounds) {
                        *x = (*x + n * (*b / unit)).clamp(-*b, *b);
                    }
                }
                // The agent's bounds clip it already; Δω's may be the amount task's.
                let domega_max = bounds.get(2).copied().unwrap_or(0.0);
                Ok((Action::continuous_within(&a, domega_max), a))
            }
            Decision::Discrete { index, q } => {
                let i = if warm {
                    self.rng.random_range(0..q.len())
                } else {
                    self.exploration
                        .discrete(&mut self.rng, index, q.len(), step)
                };
                let action = actions::discrete(i, visual).unwrap_or_default();
                Ok((action, vec![i as f32]))
            }
        }
    }
}

/// One actor: an environment and a chooser, stepping episodes one step at a time.
pub struct ActorWorker {
    id: u32,
    run_seed: u64,
    env: PourEnv,
    chooser: Chooser,
    obs: Option<Vec<f32>>,
    episode: u64,
    episode_step: u32,
    episode_reward: f32,
    episode_seed: u64,
    steps: u64,
    random_starts: f32,
    random_start_omega: Vec<f32>,
}

impl ActorWorker {
    /// Actor `id` of the run `config`: its seed is `train.seed`, its environment the run's
    /// (`RunConfig::env_config`, which observes the agent's mode).
    pub fn new(id: u32, config: &RunConfig) -> Result<ActorWorker, WorkerError> {
        ActorWorker::of(id, 1, config)
    }

    /// Actor `id` of a run of `actors`: exploring at its Ape-X share of the config's scale
    /// ([`ExploreConfig::actor_scale`]).
    pub fn of(id: u32, actors: u32, config: &RunConfig) -> Result<ActorWorker, WorkerError> {
        let (run_seed, agent) = (config.train.seed, &config.agent);
        let explore = config
            .explore
            .scaled(config.explore.actor_scale(id, actors));
        let env_config = config.env_config();
        let seed = episode_seed(run_seed, id, u64::MAX);
        Ok(ActorWorker {
            id,
            run_seed,
            env: PourEnv::new(env_config)?,
            chooser: Chooser::training(agent, &explore, seed)?,
            obs: None,
            episode: 0,
            episode_step: 0,
            episode_reward: 0.0,
            episode_seed: 0,
            steps: 0,
            random_starts: config.explore.random_starts,
            random_start_omega: config.explore.random_start_omega.clone(),
        })
    }

    /// Takes the newest weights, if any arrived. Returns whether it did.
    pub fn sync(&mut self, source: &mut dyn WeightSource) -> Result<bool, WorkerError> {
        match source.latest() {
            Some(w) => {
                self.chooser.policy.load_weights(&w)?;
                Ok(true)
            }
            None => Ok(false),
        }
    }

    /// Parameters of the policy network (the length of a weights message).
    pub fn policy_len(&self) -> usize {
        self.chooser.policy.param_count()
    }

    /// Version of the weights in use.
    pub fn policy_version(&self) -> u64 {
        self.chooser.policy.version()
    }

    /// Steps taken over all episodes.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Episodes finished.
    pub fn episodes(&self) -> u64 {
        self.episode
    }

    /// Restores counters when a run resumes (so seeds and ε carry on where they stopped).
    pub fn resume_at(&mut self, episodes: u64, steps: u64) {
        self.episode = episodes;
        self.steps = steps;
        self.obs = None;
    }

    /// Where the exploration stream stands (for the checkpoint of a serial run).
    pub fn stream_position(&self) -> u128 {
        pour_common::stream::position(&self.chooser.rng)
    }

    /// Puts the exploration stream back at `position` (a resumed serial run).
    pub fn set_stream_position(&mut self, position: u128) {
        self.chooser.rng.set_word_pos(position);
    }

    /// Resets the environment for the episode seeded `episode_seed`: an exploring start for a
    /// `random_starts` share of episodes (drawn from a stream of the episode's seed, so the
    /// chooser's stream and every other episode stay as they were), the nominal start otherwise.
    fn reset_env(&mut self) -> Result<Vec<f32>, WorkerError> {
        if self.random_starts > 0.0 {
            let mut rng = pour_common::stream::seeded(self.episode_seed ^ 0x5354_4152_5453);
            if rng.random::<f32>() < self.random_starts {
                let start = self.env.random_start(&mut rng);
                // Drawn after the start, so the start is the same with or without it.
                let omega = match self.random_start_omega[..] {
                    [lo, hi] if self.env.visual() => Some(rng.random_range(lo..=hi)),
                    _ => None,
                };
                return Ok(self.env.reset_at(self.episode_seed, start, omega)?);
            }
        }
        Ok(self.env.reset(self.episode_seed)?)
    }

    /// One step (resetting first when no episode runs); the transition goes to `sink`. Returns
    /// the finished episode (this actor's, numbered, with the acting policy's version) when this
    /// step ended it.
    pub fn step(&mut self, sink: &mut dyn TransitionSink) -> Result<Option<Episode>, WorkerError> {
        let obs = match self.obs.take() {
            Some(o) => o,
            None => {
                self.episode_seed = episode_seed(self.run_seed, self.id, self.episode);
                self.episode_step = 0;
                self.episode_reward = 0.0;
                self.chooser.exploration.reset();
                self.reset_env()?
            }
        };
        let (action, stored) = self.chooser.choose(&obs, self.steps)?;
        let step = self.env.step(action)?;
        self.steps += 1;
        self.episode_reward += step.reward;
        let ended = step.terminated || step.truncated;
        let t = Transition {
            obs,
            action: stored,
            reward: step.reward,
            next_obs: step.observation.clone(),
            terminated: step.terminated,
            truncated: step.truncated,
            actor: self.id,
            episode: self.episode,
            step: self.episode_step,
            policy_version: self.chooser.policy.version(),
        };
        sink.add(t)?;
        self.episode_step += 1;
        if !ended {
            self.obs = Some(step.observation);
            return Ok(None);
        }
        let episode = step
            .episode(
                self.episode_seed,
                self.episode_reward,
                self.env.config().setting,
            )
            .by(self.id, self.episode, self.chooser.policy.version());
        self.episode += 1;
        Ok(Some(episode))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_seeds_differ_across_actors_and_episodes() {
        let mut seen = std::collections::HashSet::new();
        for actor in 0..8 {
            for episode in 0..100 {
                assert!(seen.insert(episode_seed(0, actor, episode)));
            }
        }
        assert_eq!(episode_seed(1, 2, 3), episode_seed(1, 2, 3));
        assert_ne!(episode_seed(1, 2, 3), episode_seed(2, 2, 3));
    }

    /// ω at the start of episodes 0..4 of a run whose every episode is an exploring start.
    fn start_omegas(obs: pour_common::ObsMode, range: Vec<f32>) -> Vec<f32> {
        let mut config = RunConfig::default();
        config.agent.obs = obs;
        config.explore.random_starts = 1.0;
        config.explore.random_start_omega = range;
        let mut w = ActorWorker::new(0, &config).unwrap();
        let at = w.env.observation_names().iter().position(|n| n == "omega");
        let at = at.expect("every mode observes ω");
        (0..4)
            .map(|e| {
                w.episode_seed = episode_seed(0, 0, e);
                w.reset_env().unwrap()[at]
            })
            .collect()
    }

    #[test]
    fn visual_exploring_starts_turn_at_a_drawn_omega_and_non_visual_ones_at_omega0() {
        use pour_common::ObsMode;
        let w0 = pour_common::config::EnvConfig::default().omega_initial;
        let drawn = start_omegas(ObsMode::Structural, vec![-3.0, -1.0]);
        assert!(drawn.iter().all(|w| (-3.0..=-1.0).contains(w)), "{drawn:?}");
        assert!(drawn.windows(2).any(|p| p[0] != p[1]), "{drawn:?}");
        let fixed = start_omegas(ObsMode::NonvisualKappa, vec![-3.0, -1.0]);
        assert!(fixed.iter().all(|&w| w == w0), "{fixed:?}");
        let off = start_omegas(ObsMode::Structural, Vec::new());
        assert!(off.iter().all(|&w| w == w0), "{off:?}");
    }
}
