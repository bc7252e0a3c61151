//! How actors explore (an acting concern, not the learner's): noise on the continuous actions
//! of TD3 and DDPG, ε-greedy over Double-DQN's discrete actions, and uniformly random warm-up
//! steps. The actor's `explore` module implements it; the learner never reads it.
use serde::{Deserialize, Serialize};

use super::ConfigError;
use super::env::UR5_JOINT_SPEED;

/// Exploration noise of the continuous agents, added to the policy's action (physical units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum NoiseConfig {
    /// Ornstein–Uhlenbeck noise (thesis §3.5.1), clipped: x ← x + θ(μ − x)dt + σ√dt·N(0,1).
    Ou {
        /// Mean reversion rate θ (1/s); 0.15 as in the original DDPG.
        theta: f32,
        /// Scale σ, m (per √s); default 0.02, 0.2 of the action bound (0.1 m), as the original
        /// DDPG's 0.2 on a unit action range.
        sigma: f32,
        /// Time step of the process, s (0.01, as in OpenAI baselines' OU noise).
        dt: f32,
        /// Largest |noise|, m (thesis §3.5.1: 0.05).
        clip: f32,
    },
    /// Independent Gaussian noise (the thesis's code): N(0, σ²), clipped.
    Gaussian {
        /// Standard deviation, m.
        sigma: f32,
        /// Largest |noise|, m.
        clip: f32,
    },
}

/// How ε falls with the actor's steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpsilonDecay {
    /// ε = max(end, start − decay·step) (the thesis's text: "decay 0.001" over [0.01, 1]).
    Linear,
    /// ε = max(end, start·e^(−decay·step)) (the thesis's code).
    Exponential,
}

/// Every number of exploration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExploreConfig {
    /// Noise of TD3 and DDPG (thesis §3.5.1: OU clipped at 0.05; default θ 0.15, σ 0.02 m,
    /// dt 0.01 s, clip 0.05 m).
    pub noise: NoiseConfig,
    /// Actor steps with uniformly random actions before the policy acts (count; thesis: 0;
    /// its code: 1000).
    pub warmup_steps: u64,
    /// Share of training episodes that start at a point drawn uniformly from the reachable
    /// movement plane instead of the (perturbed) nominal start: exploring starts (thesis: 0).
    /// **Deviation** where set: the critic then sees pours from the whole plane, while the
    /// greedy policy is still validated and evaluated from the nominal start. Ours: 0.5.
    pub random_starts: f32,
    /// Visual agents (which steer ω): the range [lo, hi] of ω (rad/s, clockwise negative) an
    /// exploring start turns at from its first step, drawn uniformly; empty (the thesis's): ω₀,
    /// as every other episode. **Deviation** where set: the critic then sees how
    /// fast and slow turns pour from everywhere on the plane, not only the turns its policy
    /// chose. Non-visual agents cannot change ω and always start at ω₀. Ours: [−3.14, 0], every
    /// clockwise speed the arm allows (TD3 structural: median of 3 seeds 4.20 → 1.38 outliers,
    /// docs/results.md); thesis: [].
    pub random_start_omega: Vec<f32>,
    /// Ape-X's per-actor exploration (Horgan et al. 2018): in a distributed run of N actors,
    /// actor i explores with its noise σ (TD3, DDPG) and its ε (Double-DQN) multiplied by
    /// `actor_base`^(`actor_alpha`·i/(N − 1)), so actor 0 explores as the config says and the
    /// others less and less. 0 (ours and the thesis's): every actor at the config's scale.
    /// Ape-X: α 7 over ε 0.4.
    pub actor_alpha: f32,
    /// The base of the per-actor factor (Ape-X: 0.4).
    pub actor_base: f32,
    /// Double-DQN: ε at the first step (thesis Table 3.4: 1.0).
    pub epsilon_start: f32,
    /// Double-DQN: smallest ε (thesis Table 3.4: 0.01).
    pub epsilon_end: f32,
    /// Double-DQN: decay per actor step (thesis Table 3.4: 0.001).
    pub epsilon_decay: f32,
    /// Double-DQN: shape of the decay (thesis text: linear; its code: exponential).
    pub epsilon_schedule: EpsilonDecay,
    /// Double-DQN: temporally extended ε-greedy, "εz-greedy" (Dabney, Ostrovski & Barreto
    /// 2021): an exploratory action is repeated for n steps, n drawn from a zeta distribution
    /// P(n) ∝ n^−μ on 1..=`epsilon_repeat_max`. 0 (the thesis's): plain ε-greedy, one step.
    /// Dabney et al.: μ 2.
    pub epsilon_repeat_mu: f32,
    /// Double-DQN: the longest repeat of an exploratory action (steps).
    pub epsilon_repeat_max: u32,
}

impl Default for ExploreConfig {
    /// Ours (`deploy/pour.toml`): the thesis's exploration with exploring starts for half the
    /// training episodes, a visual agent's turning at any clockwise speed.
    fn default() -> Self {
        Self {
            random_starts: 0.5,
            random_start_omega: vec![-UR5_JOINT_SPEED, 0.0],
            ..ExploreConfig::thesis()
        }
    }
}

impl ExploreConfig {
    /// The thesis's text (§3.5.1, Table 3.4): OU noise (θ 0.15, σ 0.02 m, dt 0.01 s, clipped
    /// at 0.05 m) reset every episode, no warm-up, no exploring starts, linear ε decay.
    pub fn thesis() -> ExploreConfig {
        ExploreConfig {
            noise: NoiseConfig::Ou {
                theta: 0.15,
                sigma: 0.02,
                dt: 0.01,
                clip: 0.05,
            },
            warmup_steps: 0,
            random_starts: 0.0,
            random_start_omega: Vec::new(),
            actor_alpha: 0.0,
            actor_base: 0.4,
            epsilon_start: 1.0,
            epsilon_end: 0.01,
            epsilon_decay: 0.001,
            epsilon_schedule: EpsilonDecay::Linear,
            epsilon_repeat_mu: 0.0,
            epsilon_repeat_max: 80,
        }
    }

    /// The thesis's public code (REFERENCE.md §2): Gaussian noise of 0.1 of the action bound
    /// `action_bound` clipped at 0.05, 1000 warm-up steps, exponential ε decay.
    pub fn thesis_code(action_bound: f32) -> ExploreConfig {
        ExploreConfig {
            noise: NoiseConfig::Gaussian {
                sigma: 0.1 * action_bound,
                clip: 0.05,
            },
            warmup_steps: 1000,
            epsilon_schedule: EpsilonDecay::Exponential,
            ..ExploreConfig::thesis()
        }
    }

    /// The exploration factor of actor `id` of `actors` (see `actor_alpha`).
    pub fn actor_scale(&self, id: u32, actors: u32) -> f32 {
        if self.actor_alpha == 0.0 || actors <= 1 {
            return 1.0;
        }
        let t = id.min(actors - 1) as f32 / (actors - 1) as f32;
        self.actor_base.powf(self.actor_alpha * t)
    }

    /// This config with every noise scale and ε multiplied by `factor` (an actor's share).
    pub fn scaled(&self, factor: f32) -> ExploreConfig {
        let mut c = self.clone();
        match &mut c.noise {
            NoiseConfig::Ou { sigma, .. } | NoiseConfig::Gaussian { sigma, .. } => *sigma *= factor,
        }
        c.epsilon_start *= factor;
        c.epsilon_end *= factor;
        c
    }

    /// ε after `step` actor steps.
    pub fn epsilon(&self, step: u64) -> f32 {
        let s = step as f32;
        let e = match self.epsilon_schedule {
            EpsilonDecay::Linear => self.epsilon_start - self.epsilon_decay * s,
            EpsilonDecay::Exponential => self.epsilon_start * (-self.epsilon_decay * s).exp(),
        };
        e.max(self.epsilon_end)
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::invalid("explore", m));
        let (sigma, clip) = match self.noise {
            NoiseConfig::Ou {
                theta,
                sigma,
                dt,
                clip,
            } => {
                if !(theta >= 0.0 && theta.is_finite() && dt > 0.0 && dt.is_finite()) {
                    return bad("noise.theta must be ≥ 0 and noise.dt > 0");
                }
                (sigma, clip)
            }
            NoiseConfig::Gaussian { sigma, clip } => (sigma, clip),
        };
        if !(sigma >= 0.0 && sigma.is_finite() && clip >= 0.0 && clip.is_finite()) {
            return bad("noise.sigma and noise.clip must be finite and ≥ 0");
        }
        let eps = [self.epsilon_start, self.epsilon_end];
        if eps.iter().any(|e| !(0.0..=1.0).contains(e)) || self.epsilon_end > self.epsilon_start {
            return bad("epsilon_end ≤ epsilon_start must both lie in [0, 1]");
        }
        let alpha_ok = self.actor_alpha >= 0.0 && self.actor_alpha.is_finite();
        let base_ok = self.actor_base > 0.0 && self.actor_base <= 1.0;
        if !(alpha_ok && base_ok) {
            return bad("actor_alpha must be finite and ≥ 0, actor_base in (0, 1]");
        }
        if !(0.0..=1.0).contains(&self.random_starts) {
            return bad("random_starts must lie in [0, 1]");
        }
        match self.random_start_omega[..] {
            [] => {}
            [lo, hi] if lo.is_finite() && hi.is_finite() && lo <= hi => {}
            _ => return bad("random_start_omega must be [] or [lo, hi] with lo ≤ hi, rad/s"),
        }
        if !(self.epsilon_decay >= 0.0 && self.epsilon_decay.is_finite()) {
            return bad("epsilon_decay must be finite and ≥ 0");
        }
        if !(self.epsilon_repeat_mu >= 0.0 && self.epsilon_repeat_mu.is_finite())
            || self.epsilon_repeat_max == 0
        {
            return bad("epsilon_repeat_mu must be finite and ≥ 0, epsilon_repeat_max ≥ 1");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn epsilon_schedules_fall_from_one_to_the_floor() {
        let mut d = ExploreConfig::default();
        assert_eq!(d.epsilon(0), 1.0);
        assert!((d.epsilon(500) - 0.5).abs() < 1e-6);
        assert_eq!(d.epsilon(990), 0.01);
        assert_eq!(d.epsilon(1_000_000), 0.01);
        d.epsilon_schedule = EpsilonDecay::Exponential;
        assert!((d.epsilon(1000) - (-1.0f32).exp()).abs() < 1e-6);
        assert_eq!(d.epsilon(10_000), 0.01);
        let mut prev = 2.0;
        for s in (0..6000).step_by(100) {
            let e = d.epsilon(s);
            assert!(e <= prev, "ε never rises");
            prev = e;
        }
    }

    #[test]
    fn ape_x_scales_fall_from_the_first_actor_to_the_last() {
        let mut c = ExploreConfig::default();
        assert_eq!(c.actor_scale(5, 8), 1.0, "off by default");
        c.actor_alpha = 7.0;
        assert_eq!(c.actor_scale(0, 8), 1.0);
        assert!((c.actor_scale(7, 8) - 0.4f32.powi(7)).abs() < 1e-7);
        assert!(c.actor_scale(3, 8) < c.actor_scale(2, 8));
        assert_eq!(c.actor_scale(0, 1), 1.0);
        let s = c.scaled(0.5);
        assert!(matches!(s.noise, NoiseConfig::Ou { sigma, .. } if (sigma - 0.01).abs() < 1e-9));
        assert_eq!((s.epsilon_start, s.epsilon_end), (0.5, 0.005));
    }

    #[test]
    fn the_thesis_code_explores_with_gaussian_noise_after_a_warm_up() {
        let c = ExploreConfig::thesis_code(0.1);
        assert_eq!(c.warmup_steps, 1000);
        assert!(
            matches!(c.noise, NoiseConfig::Gaussian { sigma, .. } if (sigma - 0.01).abs() < 1e-9)
        );
        c.validate().unwrap();
        let bad = ExploreConfig {
            epsilon_end: 2.0,
            ..ExploreConfig::default()
        };
        assert!(bad.validate().is_err());
    }

    #[test]
    fn an_omega_start_range_is_empty_or_an_ordered_pair() {
        let with = |r: Vec<f32>| ExploreConfig {
            random_start_omega: r,
            ..ExploreConfig::default()
        };
        assert!(with(vec![]).validate().is_ok());
        assert!(ExploreConfig::thesis().random_start_omega.is_empty());
        assert!(with(vec![-3.0, 0.0]).validate().is_ok());
        assert!(with(vec![-1.0, -1.0]).validate().is_ok());
        for bad in [
            vec![0.0, -1.0],
            vec![-1.0],
            vec![-3.0, -2.0, -1.0],
            vec![f32::NAN, 0.0],
        ] {
            assert!(with(bad.clone()).validate().is_err(), "{bad:?}");
        }
    }
}
