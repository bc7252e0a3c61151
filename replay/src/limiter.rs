//! The rate limiter: keeps a distributed run on the thesis's update-to-data ratio (one batch of
//! 64 per inserted transition, Algorithm 3.1) however many actors run.
//!
//! Sampling waits until the buffer holds `min_size` transitions (the run's
//! `train.learning_starts`). After that, with
//! `samples_per_insert` = k (sampled transitions per inserted transition), the learner may have
//! drawn about k·(inserted − min_size) transitions: a batch is allowed while the sampled count
//! stays below that plus `tolerance` batches, and inserting pauses while it has fallen more than
//! `tolerance` batches behind (the replay then stops draining its inbox, so actors feel
//! backpressure instead of outrunning the learner). Turned off, sampling only waits for
//! `min_size` and inserts never pause.
pub use pour_common::config::LimiterConfig;

/// The limiter's state: what was inserted and sampled.
#[derive(Debug, Clone, PartialEq)]
pub struct RateLimiter {
    config: LimiterConfig,
    min_size: usize,
    batch_size: usize,
    inserted: u64,
    sampled: u64,
}

impl RateLimiter {
    /// A limiter for batches of `batch_size`, sampling from `min_size` transitions on (the run's
    /// `train.learning_starts`).
    pub fn new(config: LimiterConfig, batch_size: usize, min_size: usize) -> RateLimiter {
        RateLimiter {
            config,
            min_size,
            batch_size: batch_size.max(1),
            inserted: 0,
            sampled: 0,
        }
    }

    /// Starts from existing counts (a replay pre-filled from a dump counts as inserted).
    pub fn with_counts(mut self, inserted: u64, sampled: u64) -> RateLimiter {
        self.inserted = inserted;
        self.sampled = sampled;
        self
    }

    /// Counts sampling as caught up with what was inserted (a restarted replay recovering its
    /// log: its predecessor had served those batches), so neither side waits at first.
    pub fn caught_up(mut self) -> RateLimiter {
        let allowed =
            (self.inserted as f64 - self.min_size as f64).max(0.0) * self.config.samples_per_insert;
        self.sampled = allowed as u64;
        self
    }

    /// Transitions sampled minus those the ratio allows, in transitions (negative: behind).
    fn lead(&self) -> f64 {
        let allowed =
            (self.inserted as f64 - self.min_size as f64).max(0.0) * self.config.samples_per_insert;
        self.sampled as f64 - allowed
    }

    fn tolerance(&self) -> f64 {
        self.config.tolerance_batches * self.batch_size as f64
    }

    /// Whether a batch may be sampled now.
    pub fn can_sample(&self) -> bool {
        if (self.inserted as usize) < self.min_size {
            return false;
        }
        !self.config.enabled || self.lead() + (self.batch_size as f64) <= self.tolerance()
    }

    /// Whether a transition may be inserted now.
    pub fn can_insert(&self) -> bool {
        if !self.config.enabled || (self.inserted as usize) < self.min_size {
            return true;
        }
        // Inserting one more raises the allowance by k; pause when sampling is too far behind.
        -(self.lead() - self.config.samples_per_insert) <= self.tolerance()
    }

    /// Records an insert.
    pub fn inserted(&mut self) {
        self.inserted += 1;
    }

    /// Records a sampled batch.
    pub fn sampled(&mut self) {
        self.sampled += self.batch_size as u64;
    }

    /// Transitions inserted so far.
    pub fn inserts(&self) -> u64 {
        self.inserted
    }

    /// Batches sampled so far.
    pub fn batches(&self) -> u64 {
        self.sampled / self.batch_size as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Drives a limiter with an eager inserter and an eager sampler, alternating, and returns
    /// batches per insert once warmed up.
    fn ratio(config: LimiterConfig, inserts_per_round: usize, batches_per_round: usize) -> f64 {
        let mut l = RateLimiter::new(config, 64, 64);
        for _ in 0..5000 {
            for _ in 0..inserts_per_round {
                if l.can_insert() {
                    l.inserted();
                }
            }
            for _ in 0..batches_per_round {
                if l.can_sample() {
                    l.sampled();
                }
            }
        }
        l.batches() as f64 / (l.inserts() - 64) as f64
    }

    #[test]
    fn the_ratio_holds_whoever_is_faster() {
        let c = LimiterConfig::default();
        // Fast actors (8 inserts per learner batch) and a fast learner (8 batches per insert)
        // both end up at one batch per insert.
        for (ins, bat) in [(8, 1), (1, 8), (1, 1), (3, 2)] {
            let r = ratio(c.clone(), ins, bat);
            assert!(
                (r - 1.0).abs() < 0.01,
                "{ins} inserts / {bat} batches per round: ratio {r}"
            );
        }
    }

    #[test]
    fn sampling_waits_for_the_minimum_and_off_means_unlimited() {
        let mut l = RateLimiter::new(LimiterConfig::default(), 64, 64);
        for _ in 0..63 {
            assert!(!l.can_sample());
            l.inserted();
        }
        l.inserted();
        assert!(
            l.can_sample(),
            "tolerance allows the first batches at min size"
        );
        let off = LimiterConfig {
            enabled: false,
            ..LimiterConfig::default()
        };
        let r = ratio(off.clone(), 1, 8);
        assert!(r > 7.0, "learner-bound ratio when off: {r}");
        let mut l = RateLimiter::new(off, 64, 64);
        for _ in 0..10_000 {
            assert!(l.can_insert());
            l.inserted();
        }
    }

    #[test]
    fn inserts_pause_when_the_learner_falls_behind() {
        let mut l = RateLimiter::new(LimiterConfig::default(), 64, 64);
        let mut accepted = 0;
        for _ in 0..1000 {
            if l.can_insert() {
                l.inserted();
                accepted += 1;
            }
        }
        // min size plus the tolerance's worth of batches, no more.
        assert!((64..=64 + 9).contains(&accepted), "{accepted}");
        l.sampled();
        assert!(
            l.can_insert(),
            "a sampled batch frees room for one more insert"
        );
    }
}
