//! The rewards of the thesis (§3.3.1 and §3.4.1), each term a named weight of [`RewardConfig`].

pub use pour_common::config::RewardConfig;

/// The movement-phase inputs of one step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Movement {
    /// Axes whose target was outside the square and was clipped (0, 1 or 2).
    pub beta: u32,
    /// Distance the end-effector (the cup centre) travelled this step, m.
    pub displacement: f32,
    /// Change of angular velocity applied this step, rad/s.
    pub delta_omega: f32,
    /// Angular velocity after the step, rad/s (negative pours toward the box).
    pub omega: f32,
}

/// How an episode ended, for the settlement reward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Settlement {
    /// Objects in the target box.
    pub inside: u32,
    /// Objects neither in the box nor in the cup.
    pub outliers: u32,
    /// All objects of the episode.
    pub total: u32,
    /// Whether the episode hit the step limit.
    pub timed_out: bool,
}

/// The reward formulas on a [`RewardConfig`]'s weights.
pub trait Rewards {
    /// The movement reward of one step; `visual` adds the two ω terms (thesis §3.3.1 vs
    /// §3.4.1).
    fn movement(&self, m: &Movement, visual: bool) -> f32;
    /// The settlement reward, paid once when the episode ends.
    fn settlement(&self, s: &Settlement) -> f32;
    /// The most an episode of `total` objects can earn, with a margin over the `f32`
    /// arithmetic of the step rewards and their sum, when there is a simple bound: a
    /// non-visual episode (`visual` false) with no negative penalty weight, whose movement
    /// rewards are then never positive, so that the best is every object in the box and
    /// the bonus. `None` otherwise.
    fn episode_bound(&self, total: u32, visual: bool) -> Option<f64>;
}

impl Rewards for RewardConfig {
    fn movement(&self, m: &Movement, visual: bool) -> f32 {
        let mut r = -self.out_of_bounds * m.beta.min(2) as f32
            - self.displacement * m.displacement.max(0.0).sqrt();
        if visual {
            r -= self.delta_omega * m.delta_omega.abs() + self.omega * m.omega;
        }
        r
    }

    fn settlement(&self, s: &Settlement) -> f32 {
        let mut r = -self.outlier * s.outliers as f32 + self.inside * s.inside as f32;
        if s.total > 0 && (s.outliers as f32) < self.bonus_fraction * s.total as f32 {
            r += self.bonus;
        }
        if s.timed_out {
            r -= self.timeout;
        }
        r
    }

    fn episode_bound(&self, total: u32, visual: bool) -> Option<f64> {
        let penalties = [
            self.out_of_bounds,
            self.displacement,
            self.outlier,
            self.timeout,
        ];
        if visual || penalties.iter().any(|w| w.is_nan() || *w < 0.0) || !self.inside.is_finite() {
            return None;
        }
        let most =
            f64::from(self.inside.max(0.0)) * f64::from(total) + f64::from(self.bonus.max(0.0));
        most.is_finite().then_some(most * (1.0 + 1e-6) + 1e-3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn movement_terms_match_hand_computed_values() {
        let c = RewardConfig::default();
        let m = Movement {
            beta: 1,
            displacement: 0.04,
            delta_omega: -0.1,
            omega: -0.5,
        };
        // −2·1 − 0.01·√0.04 = −2.002
        assert!(close(c.movement(&m, false), -2.002));
        // visual: −2.002 − 0.01·0.1 − 0.01·(−0.5) = −2.002 − 0.001 + 0.005 = −1.998
        assert!(close(c.movement(&m, true), -1.998));
        let still = Movement::default();
        assert_eq!(c.movement(&still, false), 0.0);
        let both = Movement {
            beta: 2,
            ..Movement::default()
        };
        assert!(close(c.movement(&both, false), -4.0));
    }

    #[test]
    fn an_episode_earns_at_most_every_object_in_the_box_and_the_bonus() {
        let c = RewardConfig::default();
        let best = c.settlement(&Settlement {
            inside: 40,
            outliers: 0,
            total: 40,
            timed_out: false,
        });
        assert_eq!(best, 500.0);
        let bound = c.episode_bound(40, false).unwrap();
        assert!(bound >= f64::from(best) && bound < 500.01, "{bound}");
        // A movement never earns: every non-visual step reward is ≤ 0.
        let worst_step = Movement {
            beta: 0,
            displacement: 0.0,
            delta_omega: 0.0,
            omega: -3.0,
        };
        assert_eq!(c.movement(&worst_step, false), 0.0);
        // Visual steps earn for turning (−0.01·ω), and a negative penalty weight earns too:
        // no simple bound.
        assert!(c.movement(&worst_step, true) > 0.0);
        assert_eq!(c.episode_bound(40, true), None);
        let paid = RewardConfig {
            out_of_bounds: -1.0,
            ..RewardConfig::default()
        };
        assert_eq!(paid.episode_bound(40, false), None);
    }

    #[test]
    fn settlement_terms_match_hand_computed_values() {
        let c = RewardConfig::default();
        // 40 objects, 1 outlier (2.5 % < 5 %): −20 + 390 + 100 = 470
        let s = Settlement {
            inside: 39,
            outliers: 1,
            total: 40,
            timed_out: false,
        };
        assert!(close(c.settlement(&s), 470.0));
        // 2 of 40 is exactly 5 %: no bonus (the thesis says "less than"): −40 + 380 = 340
        let s = Settlement {
            inside: 38,
            outliers: 2,
            total: 40,
            timed_out: false,
        };
        assert!(close(c.settlement(&s), 340.0));
        // timeout with 10 still in the cup: −20·5 + 10·25 + 0 − 200 = −50
        let s = Settlement {
            inside: 25,
            outliers: 5,
            total: 40,
            timed_out: true,
        };
        assert!(close(c.settlement(&s), -50.0));
    }
}
