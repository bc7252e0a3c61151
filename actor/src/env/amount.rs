//! The requested-amount task (issue 35; the thesis's future work, §5.1): "put R of the pile's
//! objects in the box". Its constants are `[env.amount]` ([`AmountConfig`]); the task is the
//! observation mode `amount`. What differs from pouring everything:
//!
//! - **The request.** Every episode draws R uniformly from [`AmountConfig::request_range`] of
//!   its pile, from a stream of its own seed ([`request_for`]): the pile, the start and every
//!   other draw are those of the same seed's pour-everything episode, so the two tasks meet the
//!   same piles. A user's request replaces the draw (`[env.amount] request`).
//! - **What the agent sees**: R and the box's load sensor, both in objects ÷ `count_scale`. The
//!   sensor counts the objects within the box's walls (the scene's box count): the thesis's
//!   code weighs the box, and the count is the weight over one object's, known per pile. An
//!   object falling inside the walls counts a few frames before it lands.
//! - **How it ends**: once the cup has turned past `turned_deg` and is back within
//!   `upright_deg` of upright ([`ends_upright`]); or when the cup is empty; or at the timeout.
//!   Turning past 100° does not end it. Then the settling counts the pile as in the other task.
//! - **The reward** ([`load_reward`], [`settlement`]): each step, `error` per object the box's
//!   count moved toward R (and −`error` per object beyond R), so that an episode earns
//!   `error`·(R − |in box − R|) in all; at the end, −20 per outlier and −200 for a timeout as
//!   in the other task, and `bonus` when the count is within one of R with outliers under 5 %.
//!   The movement terms (β, displacement, Δω and ω) are the visual agents'.
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};

use pour_common::config::{AmountConfig, RewardConfig};

/// The stream a request is drawn from: the episode's seed with this xor'd in, so that no other
/// draw of the episode moves.
const REQUEST_STREAM: u64 = 0x0052_4551_5545_5354;

/// The request of the episode reset with `seed`, whose pile holds `objects`.
pub fn request_for(c: &AmountConfig, seed: u64, objects: u32) -> u32 {
    let [lo, hi] = c.request_range(objects);
    StdRng::seed_from_u64(seed ^ REQUEST_STREAM).random_range(lo..=hi)
}

/// The step's reward for the box's count going from `before` to `after` objects with request
/// `request`: `error` per object closer to R, −`error` per object farther.
pub fn load_reward(c: &AmountConfig, request: u32, before: u32, after: u32) -> f32 {
    let off = |n: u32| (i64::from(n) - i64::from(request)).unsigned_abs() as f32;
    c.error * (off(before) - off(after))
}

/// Whether the episode ends: the cup has turned past `turned_deg` (`turned`) and its tilt is
/// within `upright_deg` of upright (`theta`, rad, ≤ 0).
pub fn ends_upright(c: &AmountConfig, turned: bool, theta: f32) -> bool {
    turned && theta > -c.upright_deg.to_radians()
}

/// Whether a tilt `theta` (rad, ≤ 0) is past `turned_deg`: the pour has begun.
pub fn turned(c: &AmountConfig, theta: f32) -> bool {
    theta < -c.turned_deg.to_radians()
}

/// The end of an amount episode, for [`settlement`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AmountEnd {
    /// The request R.
    pub request: u32,
    /// Objects in the box once the pile has settled.
    pub in_box: u32,
    /// The count the step rewards paid up to ([`load_reward`] of the box's count, or of the
    /// objects poured: `[env.amount] credit`).
    pub paid: u32,
    /// Objects neither in the box nor in the cup.
    pub outliers: u32,
    /// All objects of the episode.
    pub total: u32,
    /// Whether the episode hit the step limit.
    pub timed_out: bool,
}

/// The settlement of an amount episode: the load reward from the count paid so far to the
/// box's final count (what landed during the settling, or what poured but missed the box),
/// −`outlier` per outlier, the bonus within one object of R with outliers under
/// `bonus_fraction` of the pile, −`timeout` for a timeout (the weights of `[env.rewards]` but
/// `error` and `bonus`).
pub fn settlement(c: &AmountConfig, r: &RewardConfig, e: &AmountEnd) -> f32 {
    let mut reward = load_reward(c, e.request, e.paid, e.in_box) - r.outlier * e.outliers as f32;
    let off = (i64::from(e.in_box) - i64::from(e.request)).unsigned_abs();
    if off <= 1 && (e.outliers as f32) < r.bonus_fraction * e.total as f32 {
        reward += c.bonus;
    }
    if e.timed_out {
        reward -= r.timeout;
    }
    reward
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f32, b: f32) -> bool {
        (a - b).abs() < 1e-5
    }

    #[test]
    fn the_load_reward_pays_toward_the_request_and_charges_past_it() {
        let c = AmountConfig::default();
        // R 12: 0 → 5 in the box earns 5·10; 10 → 14 earns 2·10 − 2·10 = 0; 13 → 15 costs 20.
        assert!(close(load_reward(&c, 12, 0, 5), 50.0));
        assert!(close(load_reward(&c, 12, 10, 14), 0.0));
        assert!(close(load_reward(&c, 12, 13, 15), -20.0));
        // Summed over any path, an episode earns error·(R − |in box − R|).
        let path = [0, 3, 9, 11, 14, 16];
        let sum: f32 = path
            .windows(2)
            .map(|w| load_reward(&c, 12, w[0], w[1]))
            .sum();
        assert!(close(sum, 10.0 * (12.0 - 4.0)));
    }

    #[test]
    fn the_settlement_matches_hand_computed_values() {
        let c = AmountConfig::default();
        let r = RewardConfig::default();
        let end = AmountEnd {
            request: 12,
            in_box: 13,
            paid: 11,
            outliers: 1,
            total: 40,
            timed_out: false,
        };
        // 11 → 13 for R 12: +10 − 10 = 0; one outlier −20; within one and 1 < 2 outliers: +100.
        assert!(close(settlement(&c, &r, &end), 80.0));
        let far = AmountEnd {
            in_box: 20,
            paid: 20,
            outliers: 3,
            timed_out: true,
            ..end
        };
        // No load change, −60 for the outliers, no bonus (8 off), −200 for the timeout.
        assert!(close(settlement(&c, &r, &far), -260.0));
    }

    #[test]
    fn requests_are_drawn_within_the_range_and_depend_on_the_seed_only() {
        let c = AmountConfig::default();
        let draws: Vec<u32> = (0..200).map(|s| request_for(&c, s, 40)).collect();
        assert!(draws.iter().all(|r| (8..=32).contains(r)));
        assert!(draws.contains(&8) && draws.contains(&32));
        assert_eq!(request_for(&c, 7, 40), request_for(&c, 7, 40));
    }

    #[test]
    fn the_episode_ends_upright_only_after_turning() {
        let c = AmountConfig::default();
        assert!(!ends_upright(&c, false, 0.0));
        assert!(ends_upright(&c, true, -0.1));
        assert!(!ends_upright(&c, true, -0.5));
        assert!(!turned(&c, -0.7) && turned(&c, -0.8), "45° is 0.785 rad");
    }
}
