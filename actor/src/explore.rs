//! Exploration, the actor's side of learning: Ornstein–Uhlenbeck noise (thesis §3.5.1) or
//! Gaussian noise (its code) for TD3 and DDPG, ε-greedy for Double-DQN (§3.5.3). Each actor draws
//! from its own seeded generator.
use pour_common::config::{ExploreConfig, NoiseConfig};
use pour_common::stream::Stream;
use rand::Rng;
use rand_distr::StandardNormal;

/// One draw of N(0, 1) (`rand_distr`'s ziggurat sampler).
pub fn standard_normal(rng: &mut Stream) -> f32 {
    rng.sample(StandardNormal)
}

/// Temporally correlated noise: x ← x + θ(μ − x)dt + σ√dt·N(0, 1), with μ = 0; the returned
/// sample is clipped to ±clip (the state itself is not, so the process stays a true OU process).
#[derive(Debug, Clone)]
pub struct OuNoise {
    theta: f32,
    sigma: f32,
    dt: f32,
    clip: f32,
    state: Vec<f32>,
}

impl OuNoise {
    /// Noise of `dim` components.
    pub fn new(dim: usize, theta: f32, sigma: f32, dt: f32, clip: f32) -> OuNoise {
        OuNoise {
            theta,
            sigma,
            dt,
            clip,
            state: vec![0.0; dim],
        }
    }

    /// Back to the mean (each episode starts here).
    pub fn reset(&mut self) {
        self.state.iter_mut().for_each(|x| *x = 0.0);
    }

    /// The process's current state (unclipped).
    pub fn state(&self) -> &[f32] {
        &self.state
    }

    /// Advances the process one step and returns the clipped noise.
    pub fn sample(&mut self, rng: &mut Stream) -> Vec<f32> {
        let sq = self.dt.sqrt();
        self.state
            .iter_mut()
            .map(|x| {
                *x += self.theta * (0.0 - *x) * self.dt + self.sigma * sq * standard_normal(rng);
                x.clamp(-self.clip, self.clip)
            })
            .collect()
    }
}

/// How an actor explores.
#[derive(Debug, Clone)]
pub enum Exploration {
    /// OU noise on continuous actions.
    Ou(OuNoise),
    /// Independent Gaussian noise on continuous actions.
    Gaussian {
        /// Standard deviation, m.
        sigma: f32,
        /// Clip, m.
        clip: f32,
        /// Components.
        dim: usize,
    },
    /// ε-greedy over discrete actions (temporally extended when `epsilon_repeat_mu` > 0).
    EpsilonGreedy {
        /// The schedule.
        config: ExploreConfig,
        /// The exploratory action being repeated and the steps it has left.
        repeat: Option<(usize, u32)>,
        /// Cumulative zeta probabilities of repeat lengths 1, 2, … (empty: no repeats).
        zeta_cdf: Vec<f64>,
    },
    /// None (evaluation).
    Greedy,
}

impl Exploration {
    /// ε-greedy as `config` says.
    pub fn epsilon_greedy(config: ExploreConfig) -> Exploration {
        let mu = config.epsilon_repeat_mu as f64;
        let zeta_cdf = if mu > 0.0 {
            let w: Vec<f64> = (1..=config.epsilon_repeat_max)
                .map(|n| (n as f64).powf(-mu))
                .collect();
            let total: f64 = w.iter().sum();
            w.iter()
                .scan(0.0, |acc, x| {
                    *acc += x / total;
                    Some(*acc)
                })
                .collect()
        } else {
            Vec::new()
        };
        Exploration::EpsilonGreedy {
            config,
            repeat: None,
            zeta_cdf,
        }
    }

    /// Exploration for a continuous policy of `dim` components.
    pub fn continuous(noise: &NoiseConfig, dim: usize) -> Exploration {
        match *noise {
            NoiseConfig::Ou {
                theta,
                sigma,
                dt,
                clip,
            } => Exploration::Ou(OuNoise::new(dim, theta, sigma, dt, clip)),
            NoiseConfig::Gaussian { sigma, clip } => Exploration::Gaussian { sigma, clip, dim },
        }
    }

    /// Called at each episode's start.
    pub fn reset(&mut self) {
        match self {
            Exploration::Ou(n) => n.reset(),
            Exploration::EpsilonGreedy { repeat, .. } => *repeat = None,
            _ => {}
        }
    }

    /// Noise to add to a continuous action (zeros when greedy or discrete).
    pub fn noise(&mut self, rng: &mut Stream, dim: usize) -> Vec<f32> {
        match self {
            Exploration::Ou(n) => n.sample(rng),
            Exploration::Gaussian { sigma, clip, dim } => (0..*dim)
                .map(|_| (*sigma * standard_normal(rng)).clamp(-*clip, *clip))
                .collect(),
            _ => vec![0.0; dim],
        }
    }

    /// The discrete action to take given the greedy one, after `step` actor steps.
    pub fn discrete(&mut self, rng: &mut Stream, greedy: usize, n: usize, step: u64) -> usize {
        let Exploration::EpsilonGreedy {
            config,
            repeat,
            zeta_cdf,
        } = self
        else {
            return greedy;
        };
        if let Some((action, left)) = repeat.as_mut()
            && *left > 0
            && *action < n
        {
            *left -= 1;
            return *action;
        }
        *repeat = None;
        if rng.random::<f32>() >= config.epsilon(step) {
            return greedy;
        }
        let action = rng.random_range(0..n);
        if !zeta_cdf.is_empty() {
            // This step and `len − 1` more.
            let u: f64 = rng.random();
            let len = zeta_cdf.partition_point(|c| *c < u) as u32 + 1;
            *repeat = Some((action, len.min(zeta_cdf.len() as u32) - 1));
        }
        action
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ou_noise_reverts_to_the_mean_and_is_clipped() {
        let mut rng = pour_common::stream::seeded(3);
        // No diffusion: from x0 the state decays as (1 − θdt)^n.
        let mut n = OuNoise::new(1, 0.15, 0.0, 0.01, 0.05);
        n.state[0] = 1.0;
        for _ in 0..1000 {
            let s = n.sample(&mut rng);
            assert!(s[0].abs() <= 0.05, "clipped sample");
        }
        let want = (1.0f32 - 0.15 * 0.01).powi(1000);
        assert!(
            (n.state()[0] - want).abs() < 1e-4,
            "{} vs {want}",
            n.state()[0]
        );
        // With diffusion the long-run spread is σ/√(2θ) and the mean is 0.
        let mut n = OuNoise::new(1, 0.15, 0.02, 0.01, 10.0);
        let xs: Vec<f32> = (0..400_000).map(|_| n.sample(&mut rng)[0]).collect();
        let mean = xs.iter().sum::<f32>() / xs.len() as f32;
        let sd = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f32>() / xs.len() as f32).sqrt();
        let want = 0.02 / (2.0f32 * 0.15).sqrt();
        assert!(mean.abs() < 0.01, "{mean}");
        assert!((sd - want).abs() < 0.2 * want, "{sd} vs {want}");
        // Consecutive samples are correlated (unlike white noise).
        let c = xs.windows(2).map(|w| w[0] * w[1]).sum::<f32>() / xs.len() as f32;
        assert!(c / (sd * sd) > 0.9, "lag-1 correlation {}", c / (sd * sd));
        n.reset();
        assert_eq!(n.state(), [0.0]);
    }

    #[test]
    fn epsilon_greedy_explores_as_the_schedule_says() {
        let mut rng = pour_common::stream::seeded(5);
        let e = Exploration::epsilon_greedy(ExploreConfig::default());
        let other = |step| {
            let mut e = e.clone();
            let mut r = pour_common::stream::seeded(step);
            (0..10_000)
                .filter(|_| e.discrete(&mut r, 4, 9, step) != 4)
                .count() as f32
                / 10_000.0
        };
        // Random picks land on the greedy action 1/9 of the time: P(other) = ε·8/9.
        assert!((other(0) - 8.0 / 9.0).abs() < 0.02);
        assert!((other(500) - 0.5 * 8.0 / 9.0).abs() < 0.02);
        assert!(other(5000) < 0.02);
        assert_eq!(Exploration::Greedy.discrete(&mut rng, 4, 9, 0), 4);
    }

    #[test]
    fn epsilon_z_greedy_repeats_exploratory_actions_for_zeta_lengths() {
        let config = ExploreConfig {
            epsilon_repeat_mu: 2.0,
            epsilon_repeat_max: 80,
            ..ExploreConfig::default()
        };
        let mut e = Exploration::epsilon_greedy(config);
        let mut rng = pour_common::stream::seeded(11);
        // At ε = 1 every step explores: runs of one action, their lengths zeta(2)-distributed
        // (P(1) = 1/ζ(2) ≈ 0.61 for the untruncated law), some of them long.
        let picks: Vec<usize> = (0..20_000).map(|_| e.discrete(&mut rng, 0, 9, 0)).collect();
        let mut runs = Vec::new();
        let mut len = 1;
        for w in picks.windows(2) {
            if w[0] == w[1] {
                len += 1;
            } else {
                runs.push(len);
                len = 1;
            }
        }
        let long = runs.iter().filter(|&&l| l >= 10).count() as f64 / runs.len() as f64;
        assert!(long > 0.03, "too few long repeats: {long}");
        // A new random action repeats the old one 1/9 of the time, so runs of length 1 are a
        // little rarer than 0.61.
        let ones = runs.iter().filter(|&&l| l == 1).count() as f64 / runs.len() as f64;
        assert!((0.45..0.7).contains(&ones), "{ones}");
        assert!(
            runs.iter().all(|&l| l <= 2 * 80),
            "a repeat longer than the cap"
        );
        // An episode's start ends a repeat.
        e.reset();
        assert!(matches!(e, Exploration::EpsilonGreedy { repeat: None, .. }));
    }
}
