//! Exploration, the actor's side of learning: Ornstein–Uhlenbeck noise (thesis §3.5.1) or
//! Gaussian noise (its code) for TD3 and DDPG, ε-greedy for Double-DQN (§3.5.3). Each actor draws
//! from its own seeded generator.
use pour_common::config::{ExploreConfig, NoiseConfig};
use rand::Rng;
use rand::rngs::StdRng;
use rand_distr::StandardNormal;

/// One draw of N(0, 1) (`rand_distr`'s ziggurat sampler).
pub fn standard_normal(rng: &mut StdRng) -> f32 {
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
    pub fn sample(&mut self, rng: &mut StdRng) -> Vec<f32> {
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
    /// ε-greedy over discrete actions.
    EpsilonGreedy(ExploreConfig),
    /// None (evaluation).
    Greedy,
}

impl Exploration {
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
        if let Exploration::Ou(n) = self {
            n.reset();
        }
    }

    /// Noise to add to a continuous action (zeros when greedy or discrete).
    pub fn noise(&mut self, rng: &mut StdRng, dim: usize) -> Vec<f32> {
        match self {
            Exploration::Ou(n) => n.sample(rng),
            Exploration::Gaussian { sigma, clip, dim } => (0..*dim)
                .map(|_| (*sigma * standard_normal(rng)).clamp(-*clip, *clip))
                .collect(),
            _ => vec![0.0; dim],
        }
    }

    /// The discrete action to take given the greedy one, after `step` actor steps.
    pub fn discrete(&self, rng: &mut StdRng, greedy: usize, n: usize, step: u64) -> usize {
        match self {
            Exploration::EpsilonGreedy(c) if rng.random::<f32>() < c.epsilon(step) => {
                rng.random_range(0..n)
            }
            _ => greedy,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn ou_noise_reverts_to_the_mean_and_is_clipped() {
        let mut rng = StdRng::seed_from_u64(3);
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
        let mut rng = StdRng::seed_from_u64(5);
        let e = Exploration::EpsilonGreedy(ExploreConfig::default());
        let other = |step| {
            let mut r = StdRng::seed_from_u64(step);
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
}
