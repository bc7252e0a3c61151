//! The requested-amount task (`[env.amount]`; issue 35, the thesis's future work, §5.1): an
//! episode asks for R of the pile's objects in the box, the agent sees R and what the box's load
//! sensor reads, steers the pour's speed (Δω) and turns the cup back upright to stop the flow.
//! The task is chosen by the observation mode `amount` (`[agent] obs = "amount"`); every other
//! mode pours everything, as before, and ignores this section. The formulas are the
//! environment's (`pour_actor::env::amount`).
use serde::{Deserialize, Serialize};

use super::super::ConfigError;

/// What the amount task's step rewards count ([`AmountConfig::credit`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AmountCredit {
    /// The box's load sensor.
    #[default]
    Box,
    /// The objects that have left the cup.
    Poured,
}

/// Every constant of the requested-amount task. Ours: the thesis defines no such task.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct AmountConfig {
    /// Smallest request as a fraction of the pile (R is drawn uniformly from the integers in
    /// [⌈min·N⌉, ⌊max·N⌋], N the pile's objects): 0.2, so a 30-object pile asks for 6 to 24.
    pub request_min: f32,
    /// Largest request as a fraction of the pile: 0.8. "Pour everything" is the other task.
    pub request_max: f32,
    /// Divides R and the load sensor's count in the observation, so both are of order 1: 40
    /// (the piles hold 30–53 objects).
    pub count_scale: f32,
    /// Reward per object the box's count moves toward R, and penalty per object it moves away
    /// (beyond R), paid in the step it happens: the episode's sum is `error`·(R − |in box − R|)
    /// once the pile has settled. 10, the pour-everything task's reward per object in the box.
    pub error: f32,
    /// Bonus when the final count is within one object of R and the outliers are fewer than
    /// `[env.rewards] bonus_fraction` of the pile: 100 (the other task's bonus).
    pub bonus: f32,
    /// Largest |Δω| per step, rad/s: 1.0 (**deviation** from the visual agents' 0.1 of the
    /// thesis §3.1). Stopping a flow means turning the cup back within a step or two: at 0.1
    /// per step ω takes five steps (0.8 s, half the pile of a small request) to go from −0.4
    /// to +0.1 rad/s.
    pub delta_omega_max: f32,
    /// The cup counts as back upright when its tilt |θ| is under this, degrees: 10. The
    /// episode ends there once the cup has turned past `turned_deg` (then the settling counts).
    pub upright_deg: f32,
    /// The tilt, degrees, past which a cup has begun its pour: 45. An episode ends only upright
    /// after it (so an object jostled over the rim at the start does not end it).
    pub turned_deg: f32,
    /// What the step rewards count toward R: `box` (the box's load; the default) or `poured`
    /// (everything that has left the cup). Either way the episode's sum is
    /// `error`·(R − |in box − R|): the settlement pays the difference from the count paid so
    /// far to the box's final count. `poured` pays when the tilt acts rather than when the
    /// objects land (a potential-based shaping).
    pub credit: AmountCredit,
    /// A request every episode asks for instead of the draw (a user's "pour 12":
    /// `actor eval --request 12`); 0: drawn. A pile of fewer objects is an error.
    pub request: u32,
}

impl Default for AmountConfig {
    fn default() -> Self {
        Self {
            request_min: 0.2,
            request_max: 0.8,
            count_scale: 40.0,
            error: 10.0,
            bonus: 100.0,
            delta_omega_max: 1.0,
            upright_deg: 10.0,
            turned_deg: 45.0,
            credit: AmountCredit::Box,
            request: 0,
        }
    }
}

impl AmountConfig {
    /// The requests a pile of `objects` draws from: `[lo, hi]`, at least 1 and at most N.
    pub fn request_range(&self, objects: u32) -> [u32; 2] {
        let n = objects as f32;
        let lo = ((self.request_min * n).ceil() as u32).clamp(1, objects.max(1));
        let hi = ((self.request_max * n).floor() as u32).clamp(lo, objects.max(1));
        [lo, hi]
    }

    /// Checks ranges.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |m: &str| Err(ConfigError::invalid("env.amount", m));
        if !(0.0 < self.request_min
            && self.request_min <= self.request_max
            && self.request_max <= 1.0)
        {
            return bad("request_min and request_max must satisfy 0 < min ≤ max ≤ 1");
        }
        if !(self.count_scale > 0.0 && self.count_scale.is_finite()) {
            return bad("count_scale must be positive");
        }
        if !(self.delta_omega_max > 0.0 && self.delta_omega_max.is_finite()) {
            return bad("delta_omega_max must be positive");
        }
        if !(self.upright_deg > 0.0
            && self.upright_deg < self.turned_deg
            && self.turned_deg < 180.0)
        {
            return bad(
                "upright_deg and turned_deg must satisfy 0 < upright_deg < turned_deg < 180",
            );
        }
        if !(self.error.is_finite() && self.bonus.is_finite()) {
            return bad("error and bonus must be finite");
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn requests_span_a_fifth_to_four_fifths_of_the_pile() {
        let c = AmountConfig::default();
        assert_eq!(c.request_range(30), [6, 24]);
        assert_eq!(c.request_range(53), [11, 42]);
        assert_eq!(c.request_range(1), [1, 1]);
        let bad = AmountConfig {
            request_min: 0.9,
            request_max: 0.5,
            ..c
        };
        assert!(bad.validate().is_err());
        assert!(c.validate().is_ok());
    }
}
