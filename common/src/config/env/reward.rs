//! The weights of the thesis's reward terms (`[env.rewards]`; §3.3.1, §3.4.1). The formulas
//! are the environment's (`pour_actor::env::reward`).
use serde::{Deserialize, Serialize};

/// Weights of the reward terms; the defaults are the thesis's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RewardConfig {
    /// Penalty per axis whose target left the movement square (β ≤ 2): −2β.
    pub out_of_bounds: f32,
    /// Penalty on the square root of the end-effector's displacement this step (m): −0.01·√Δx.
    pub displacement: f32,
    /// Penalty on |Δω| (rad/s), visual models only: −0.01·|Δω|.
    pub delta_omega: f32,
    /// Penalty on ω itself (rad/s), visual models only: −0.01·ω, a reward for clockwise
    /// (negative) pouring speed.
    pub omega: f32,
    /// Penalty per outlier (an object poured neither into the box nor kept in the cup): −20Ω.
    pub outlier: f32,
    /// Reward per object in the box: +10I.
    pub inside: f32,
    /// Bonus when the outliers are fewer than `bonus_fraction` of the objects: +100.
    pub bonus: f32,
    /// The outlier fraction under which the bonus is paid (5 %).
    pub bonus_fraction: f32,
    /// Penalty when the episode times out (t > 80 steps): −200.
    pub timeout: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        Self {
            out_of_bounds: 2.0,
            displacement: 0.01,
            delta_omega: 0.01,
            omega: 0.01,
            outlier: 20.0,
            inside: 10.0,
            bonus: 100.0,
            bonus_fraction: 0.05,
            timeout: 200.0,
        }
    }
}
