//! The replay buffer: a preallocated ring of transitions in flat `f32` arrays, sampled
//! uniformly (the thesis, Algorithm 3.1) or by proportional prioritized replay (Schaul et al.
//! 2016, "Prioritized Experience Replay", Algorithm 1 with the proportional variant).
//!
//! Memory is fixed at construction: every array is allocated for the full capacity up front
//! ([`ReplayBuffer::bytes`] says how much), so a long run never reallocates or grows. Once the
//! ring is full each push overwrites the oldest slot.
//!
//! A batch's [`Batch::indices`] are buffer slots. A priority update for a slot whose transition
//! has since been overwritten applies to the new occupant; with a capacity far larger than the
//! learner's lag (10⁶ against a few batches) this is rare and harmless, and it is what the
//! reference implementations do.
pub use pour_common::config::ReplayConfig;
use pour_common::transition::{Batch, Transition, TransitionError, check_dims};

use crate::sumtree::SumTree;

/// Why the replay buffer refused a call.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ReplayError {
    /// The transition does not fit the buffer's layout or holds NaN/infinity; nothing stored.
    #[error(transparent)]
    Transition(#[from] TransitionError),
    /// Sampling from a buffer that holds nothing.
    #[error("the replay buffer is empty")]
    Empty,
    /// A batch of zero rows was asked for.
    #[error("a batch needs at least one row")]
    ZeroBatch,
    /// The configuration or layout is unusable.
    #[error("replay config: {0}")]
    Config(String),
    /// A priority update names a slot the buffer does not hold.
    #[error("replay slot {0} is not filled")]
    BadIndex(u64),
    /// A priority update with different numbers of slots and TD errors.
    #[error("priority update has {indices} indices but {td_errors} TD errors")]
    LengthMismatch {
        /// Slots given.
        indices: usize,
        /// TD errors given.
        td_errors: usize,
    },
    /// A priority update with a NaN or infinite TD error.
    #[error("TD error for replay slot {index} is not finite ({value})")]
    NonFiniteTd {
        /// The slot.
        index: u64,
        /// The TD error.
        value: f32,
    },
}

/// Writes one value of every 4 KiB page of `v` back to itself (volatile, so it is not optimised
/// away): the page is then resident, and nothing in it changes.
pub(crate) fn touch<T: Copy>(v: &mut [T]) {
    let step = (4096 / std::mem::size_of::<T>().max(1)).max(1);
    for i in (0..v.len()).step_by(step) {
        let p: *mut T = &mut v[i];
        // SAFETY: `p` points into `v`, which is borrowed mutably here.
        unsafe { std::ptr::write_volatile(p, std::ptr::read_volatile(p)) };
    }
}

/// A fixed-capacity ring of transitions with optional proportional priorities.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    config: ReplayConfig,
    obs_dim: usize,
    action_dim: usize,
    /// `capacity × obs_dim`, row-major by slot.
    obs: Vec<f32>,
    /// `capacity × obs_dim`.
    next_obs: Vec<f32>,
    /// `capacity × action_dim`.
    actions: Vec<f32>,
    /// `capacity`.
    rewards: Vec<f32>,
    /// `capacity`: 1.0 / 0.0, ready to copy into a batch.
    terminated: Vec<f32>,
    /// `replay.timeouts_terminal`: timeouts are served with the bootstrap cut.
    timeouts_terminal: bool,
    truncated: Vec<bool>,
    actor: Vec<u32>,
    episode: Vec<u64>,
    step: Vec<u32>,
    policy_version: Vec<u64>,
    /// `p^α` per slot, when prioritized.
    tree: Option<SumTree>,
    /// Largest raw priority `p = |δ| + ε` seen so far (1.0 before any update); new transitions
    /// get it so each is sampled at least once with a high chance before its TD error is known.
    max_priority: f64,
    /// Filled slots (≤ capacity).
    len: usize,
    /// The slot the next push writes.
    next: usize,
    inserted: u64,
    overwritten: u64,
    /// Batches sampled so far (drives β annealing).
    batches: u64,
}

impl ReplayBuffer {
    /// An empty buffer for transitions of `obs_dim` observations and `action_dim` actions, with
    /// all of its memory allocated now.
    pub fn new(
        config: &ReplayConfig,
        obs_dim: usize,
        action_dim: usize,
    ) -> Result<Self, ReplayError> {
        config
            .validate()
            .map_err(|e| ReplayError::Config(e.to_string()))?;
        if obs_dim == 0 || action_dim == 0 {
            return Err(ReplayError::Config(format!(
                "observation and action widths must be at least 1, got {obs_dim} and {action_dim}"
            )));
        }
        let cap = config.capacity;
        let rows = |width: usize| {
            cap.checked_mul(width).ok_or_else(|| {
                ReplayError::Config(format!("capacity {cap} × width {width} overflows"))
            })
        };
        let (obs_n, act_n) = (rows(obs_dim)?, rows(action_dim)?);
        Ok(ReplayBuffer {
            config: config.clone(),
            obs_dim,
            action_dim,
            obs: vec![0.0; obs_n],
            next_obs: vec![0.0; obs_n],
            actions: vec![0.0; act_n],
            rewards: vec![0.0; cap],
            terminated: vec![0.0; cap],
            timeouts_terminal: config.timeouts_terminal,
            truncated: vec![false; cap],
            actor: vec![0; cap],
            episode: vec![0; cap],
            step: vec![0; cap],
            policy_version: vec![0; cap],
            tree: config.prioritized.then(|| SumTree::new(cap)),
            max_priority: 1.0,
            len: 0,
            next: 0,
            inserted: 0,
            overwritten: 0,
            batches: 0,
        })
    }

    /// Writes every page of its storage now. The storage is zeroed memory the system hands out
    /// only as it is first written, so an empty buffer's footprint grows as it fills (for
    /// hours at the thesis's capacity); touched at start, it is the full size from the first
    /// second (a memory limit is met at once, not hours later), and what grows afterwards is
    /// not the buffer.
    pub fn prefault(&mut self) {
        touch(&mut self.obs);
        touch(&mut self.next_obs);
        touch(&mut self.actions);
        touch(&mut self.rewards);
        touch(&mut self.terminated);
        touch(&mut self.truncated);
        touch(&mut self.actor);
        touch(&mut self.episode);
        touch(&mut self.step);
        touch(&mut self.policy_version);
        if let Some(t) = &mut self.tree {
            t.prefault();
        }
    }

    /// The configuration the buffer was built with.
    pub fn config(&self) -> &ReplayConfig {
        &self.config
    }

    /// Observation width.
    pub fn obs_dim(&self) -> usize {
        self.obs_dim
    }

    /// Action width.
    pub fn action_dim(&self) -> usize {
        self.action_dim
    }

    /// Filled slots.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Nothing stored yet.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Slots in the ring.
    pub fn capacity(&self) -> usize {
        self.config.capacity
    }

    /// Transitions accepted since creation.
    pub fn inserted(&self) -> u64 {
        self.inserted
    }

    /// Transitions lost to the ring wrapping (`inserted − len`).
    pub fn overwritten(&self) -> u64 {
        self.overwritten
    }

    /// Batches sampled since creation.
    pub fn batches_sampled(&self) -> u64 {
        self.batches
    }

    /// Bytes held by the buffer's arrays, fixed at construction. Per slot:
    /// `4·(2·obs_dim + action_dim)` for the observations and action, 4 + 4 for reward and
    /// terminated, 1 for truncated, 4 + 8 + 4 + 8 for actor, episode, step and policy version
    /// (33 bytes of scalars), plus, when prioritized, the sum tree's `2 × 2·n × 8` bytes
    /// (`n` = capacity rounded up to a power of two). For the thesis's 10⁶ slots with a
    /// 20-wide observation and a 3-wide action that is about 205 MB uniform, 239 MB prioritized.
    pub fn bytes(&self) -> usize {
        let f32s = self.obs.len()
            + self.next_obs.len()
            + self.actions.len()
            + self.rewards.len()
            + self.terminated.len();
        f32s * size_of::<f32>()
            + self.truncated.len() * size_of::<bool>()
            + self.actor.len() * size_of::<u32>()
            + self.episode.len() * size_of::<u64>()
            + self.step.len() * size_of::<u32>()
            + self.policy_version.len() * size_of::<u64>()
            + self.tree.as_ref().map_or(0, SumTree::bytes)
    }

    /// Stores a transition in the next slot (overwriting the oldest once full) and returns the
    /// slot. It is checked first ([`check_dims`]): a refused transition changes nothing. When
    /// prioritized the new slot gets the largest priority seen so far.
    pub fn push(&mut self, t: &Transition) -> Result<u64, ReplayError> {
        check_dims(t, self.obs_dim, self.action_dim)?;
        let slot = self.next;
        let (o, a) = (slot * self.obs_dim, slot * self.action_dim);
        self.obs[o..o + self.obs_dim].copy_from_slice(&t.obs);
        self.next_obs[o..o + self.obs_dim].copy_from_slice(&t.next_obs);
        self.actions[a..a + self.action_dim].copy_from_slice(&t.action);
        self.rewards[slot] = t.reward;
        self.terminated[slot] = if t.terminated { 1.0 } else { 0.0 };
        self.truncated[slot] = t.truncated;
        self.actor[slot] = t.actor;
        self.episode[slot] = t.episode;
        self.step[slot] = t.step;
        self.policy_version[slot] = t.policy_version;
        if let Some(tree) = &mut self.tree {
            tree.set(slot, self.max_priority.powf(self.config.alpha));
        }
        if self.len < self.capacity() {
            self.len += 1;
        } else {
            self.overwritten += 1;
        }
        self.inserted += 1;
        self.next = (slot + 1) % self.capacity();
        Ok(slot as u64)
    }

    /// The importance-sampling exponent the next prioritized batch uses:
    /// `β = β₀ + (1 − β₀)·min(1, batches / beta_updates)`, with `batches` counted before it.
    pub fn beta(&self) -> f64 {
        let c = &self.config;
        let progress = if c.beta_updates == 0 {
            1.0
        } else {
            (self.batches as f64 / c.beta_updates as f64).min(1.0)
        };
        c.beta0 + (1.0 - c.beta0) * progress
    }

    /// The sampling weight `p^α` stored for a slot (None when uniform or not filled).
    pub fn priority(&self, slot: u64) -> Option<f64> {
        let tree = self.tree.as_ref()?;
        (slot < self.len as u64).then(|| tree.get(slot as usize))
    }

    /// A batch of `batch_size` transitions; see [`sample_into`](Self::sample_into).
    pub fn sample(
        &mut self,
        batch_size: usize,
        rng: &mut impl rand::Rng,
    ) -> Result<Batch, ReplayError> {
        let mut batch = Batch::with_capacity(batch_size, self.obs_dim, self.action_dim);
        self.sample_into(&mut batch, batch_size, rng)?;
        Ok(batch)
    }

    /// Fills `batch` with `batch_size` transitions, reusing its allocations.
    ///
    /// Uniform: slots drawn independently and uniformly from `0..len` (with replacement), all
    /// weights 1.
    ///
    /// Prioritized: stratified proportional sampling — `[0, Σ p^α)` is cut into `batch_size`
    /// equal segments and one slot is drawn from each, so `P(i) = p_i^α / Σ_k p_k^α`; the
    /// importance weights are `w_i = (N·P(i))^(−β)` divided by the batch's largest, so the
    /// largest weight is exactly 1 and the weights only scale updates down (Schaul et al.
    /// normalise by the maximum the same way; the batch maximum, as in Dopamine, needs no
    /// min-tree). Every sampled batch advances β's annealing by one step.
    ///
    /// On error the batch is left untouched.
    pub fn sample_into(
        &mut self,
        batch: &mut Batch,
        batch_size: usize,
        rng: &mut impl rand::Rng,
    ) -> Result<(), ReplayError> {
        if self.len == 0 {
            return Err(ReplayError::Empty);
        }
        if batch_size == 0 {
            return Err(ReplayError::ZeroBatch);
        }
        let (od, ad) = (self.obs_dim, self.action_dim);
        batch.size = batch_size;
        batch.obs_dim = od;
        batch.action_dim = ad;
        batch.indices.clear();
        batch.weights.clear();

        match &self.tree {
            None => {
                batch
                    .indices
                    .extend((0..batch_size).map(|_| rng.random_range(0..self.len) as u64));
                batch.weights.resize(batch_size, 1.0);
            }
            Some(tree) => {
                let segment = tree.total() / batch_size as f64;
                let beta = self.beta();
                let mut min_leaf = f64::INFINITY;
                for k in 0..batch_size {
                    let slot = tree.find((k as f64 + rng.random::<f64>()) * segment);
                    min_leaf = min_leaf.min(tree.get(slot));
                    batch.indices.push(slot as u64);
                }
                // (N·P(i))^(−β) / max_j (N·P(j))^(−β) = (p_i^α / min_j p_j^α)^(−β): N and the
                // total cancel, and the largest weight (the rarest row) comes out as exactly 1.
                batch.weights.extend(
                    batch
                        .indices
                        .iter()
                        .map(|&s| (tree.get(s as usize) / min_leaf).powf(-beta) as f32),
                );
            }
        }
        self.batches += 1;

        batch.obs.clear();
        batch.next_obs.clear();
        batch.actions.clear();
        batch.rewards.clear();
        batch.terminated.clear();
        batch.obs.reserve(batch_size * od);
        batch.next_obs.reserve(batch_size * od);
        batch.actions.reserve(batch_size * ad);
        for &slot in &batch.indices {
            let s = slot as usize;
            batch.obs.extend_from_slice(&self.obs[s * od..(s + 1) * od]);
            batch
                .next_obs
                .extend_from_slice(&self.next_obs[s * od..(s + 1) * od]);
            batch
                .actions
                .extend_from_slice(&self.actions[s * ad..(s + 1) * ad]);
            batch.rewards.push(self.rewards[s]);
            let cut = self.timeouts_terminal && self.truncated[s];
            batch
                .terminated
                .push(if cut { 1.0 } else { self.terminated[s] });
        }
        Ok(())
    }

    /// Sets the priorities of sampled slots from their TD errors: `p = |δ| + ε`, stored as
    /// `p^α`. All inputs are checked before anything changes, so an error leaves every priority
    /// as it was. A uniform buffer ignores the call and returns Ok.
    pub fn update_priorities(
        &mut self,
        indices: &[u64],
        td_errors: &[f32],
    ) -> Result<(), ReplayError> {
        let Some(tree) = &mut self.tree else {
            return Ok(());
        };
        if indices.len() != td_errors.len() {
            return Err(ReplayError::LengthMismatch {
                indices: indices.len(),
                td_errors: td_errors.len(),
            });
        }
        for (&index, &td) in indices.iter().zip(td_errors) {
            if index >= self.len as u64 {
                return Err(ReplayError::BadIndex(index));
            }
            if !td.is_finite() {
                return Err(ReplayError::NonFiniteTd { index, value: td });
            }
        }
        for (&index, &td) in indices.iter().zip(td_errors) {
            let p = f64::from(td.abs()) + self.config.epsilon;
            self.max_priority = self.max_priority.max(p);
            tree.set(index as usize, p.powf(self.config.alpha));
        }
        Ok(())
    }

    /// The transition held in `slot`, rebuilt (tests, dumps); None if the slot is not filled.
    pub fn get(&self, slot: u64) -> Option<Transition> {
        if slot >= self.len as u64 {
            return None;
        }
        let s = slot as usize;
        let (od, ad) = (self.obs_dim, self.action_dim);
        Some(Transition {
            obs: self.obs[s * od..(s + 1) * od].to_vec(),
            action: self.actions[s * ad..(s + 1) * ad].to_vec(),
            reward: self.rewards[s],
            next_obs: self.next_obs[s * od..(s + 1) * od].to_vec(),
            terminated: self.terminated[s] != 0.0,
            truncated: self.truncated[s],
            actor: self.actor[s],
            episode: self.episode[s],
            step: self.step[s],
            policy_version: self.policy_version[s],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    const OBS: usize = 3;
    const ACT: usize = 2;

    /// A transition whose every field encodes `k`, so a slot's content identifies its source.
    fn tr(k: u32) -> Transition {
        let f = k as f32;
        Transition {
            obs: vec![f, f + 0.25, f + 0.5],
            action: vec![-f, -f - 0.5],
            reward: f * 10.0,
            next_obs: vec![f + 1.0, f + 1.25, f + 1.5],
            terminated: k.is_multiple_of(3),
            truncated: k.is_multiple_of(5),
            actor: k % 4,
            episode: u64::from(k) * 100,
            step: k * 7,
            policy_version: u64::from(k) + 1000,
        }
    }

    fn config(capacity: usize, prioritized: bool) -> ReplayConfig {
        ReplayConfig {
            capacity,
            prioritized,
            ..ReplayConfig::default()
        }
    }

    fn filled(capacity: usize, prioritized: bool, n: u32) -> ReplayBuffer {
        let mut b = ReplayBuffer::new(&config(capacity, prioritized), OBS, ACT).unwrap();
        for k in 0..n {
            b.push(&tr(k)).unwrap();
        }
        b
    }

    #[test]
    fn prefaulting_changes_nothing_and_bytes_count_every_array() {
        for prioritized in [false, true] {
            let mut a = filled(5000, prioritized, 3000);
            let mut b = a.clone();
            a.prefault();
            let (mut ra, mut rb) = (StdRng::seed_from_u64(7), StdRng::seed_from_u64(7));
            for _ in 0..20 {
                assert_eq!(
                    a.sample(64, &mut ra).unwrap(),
                    b.sample(64, &mut rb).unwrap()
                );
            }
            // 5000 slots: obs and next_obs 3 f32 each, 2 actions, reward, terminated (f32),
            // truncated (bool), actor (u32), episode (u64), step (u32), version (u64).
            let row = 4 * (3 + 3 + 2 + 1 + 1) + 1 + 4 + 8 + 4 + 8;
            let tree = if prioritized { 2 * 2 * 8192 * 8 } else { 0 };
            assert_eq!(a.bytes(), 5000 * row + tree);
        }
    }

    #[test]
    fn default_config_matches_the_documented_values() {
        let c = ReplayConfig::default();
        assert_eq!(c.capacity, 1_000_000);
        assert!(!c.prioritized);
        assert_eq!(
            (c.alpha, c.beta0, c.beta_updates, c.epsilon),
            (0.6, 0.4, 100_000, 1e-6)
        );
        let partial: ReplayConfig =
            serde_json::from_str(r#"{"prioritized": true, "capacity": 10}"#).unwrap();
        assert_eq!(
            partial,
            ReplayConfig {
                capacity: 10,
                prioritized: true,
                ..c.clone()
            }
        );
        let err = serde_json::from_str::<ReplayConfig>(r#"{"capacty": 10}"#).unwrap_err();
        assert!(err.to_string().contains("unknown field"), "{err}");
        let back: ReplayConfig = serde_json::from_str(&serde_json::to_string(&c).unwrap()).unwrap();
        assert_eq!(back, c);
    }

    #[test]
    fn new_refuses_unusable_configs() {
        let bad = |c: ReplayConfig, o, a| {
            assert!(
                matches!(ReplayBuffer::new(&c, o, a), Err(ReplayError::Config(_))),
                "{c:?} {o} {a}"
            )
        };
        bad(config(0, false), OBS, ACT);
        bad(config(4, false), 0, ACT);
        bad(config(4, false), OBS, 0);
        bad(config(usize::MAX / 2, false), OBS, ACT); // capacity × width overflows
        for c in [
            ReplayConfig {
                alpha: 1.5,
                ..config(4, true)
            },
            ReplayConfig {
                alpha: f64::NAN,
                ..config(4, true)
            },
            ReplayConfig {
                beta0: -0.1,
                ..config(4, true)
            },
            ReplayConfig {
                epsilon: 0.0,
                ..config(4, true)
            },
            ReplayConfig {
                epsilon: f64::INFINITY,
                ..config(4, true)
            },
        ] {
            bad(c, OBS, ACT);
        }
    }

    #[test]
    fn memory_is_preallocated_and_counted() {
        let b = ReplayBuffer::new(&config(10, false), OBS, ACT).unwrap();
        assert_eq!(
            b.bytes(),
            10 * (4 * (2 * OBS + ACT) + 4 + 4 + 1 + 4 + 8 + 4 + 8)
        );
        let p = ReplayBuffer::new(&config(10, true), OBS, ACT).unwrap();
        assert_eq!(
            p.bytes(),
            b.bytes() + 2 * 32 * 8,
            "10 slots → 16 leaves → 32 nodes, 2 trees"
        );
        let mut b = b;
        let before = b.bytes();
        for k in 0..25 {
            b.push(&tr(k)).unwrap();
        }
        assert_eq!(b.bytes(), before, "pushing never grows the buffer");
    }

    #[test]
    fn ring_overwrites_the_oldest_after_wrapping() {
        let mut b = ReplayBuffer::new(&config(3, false), OBS, ACT).unwrap();
        assert!(b.is_empty());
        assert_eq!(b.get(0), None);
        let slots: Vec<u64> = (0..5).map(|k| b.push(&tr(k)).unwrap()).collect();
        assert_eq!(slots, [0, 1, 2, 0, 1]);
        assert_eq!(
            (b.len(), b.capacity(), b.inserted(), b.overwritten()),
            (3, 3, 5, 2)
        );
        // Transitions 0 and 1 are gone; 3 and 4 took their slots; 2 is still the oldest.
        assert_eq!(b.get(0), Some(tr(3)));
        assert_eq!(b.get(1), Some(tr(4)));
        assert_eq!(b.get(2), Some(tr(2)));
        assert_eq!(b.get(3), None);
        let held: Vec<u32> = (0..3).map(|s| b.get(s).unwrap().step / 7).collect();
        assert!(!held.contains(&0) && !held.contains(&1), "{held:?}");
        // The next push replaces 2, the oldest remaining.
        assert_eq!(b.push(&tr(5)).unwrap(), 2);
        assert_eq!(b.get(2), Some(tr(5)));
        assert_eq!((b.inserted(), b.overwritten()), (6, 3));
    }

    #[test]
    fn push_refuses_wrong_dims_and_non_finite_values_and_stores_nothing() {
        let mut b = ReplayBuffer::new(&config(4, true), OBS, ACT).unwrap();
        let mut short = tr(1);
        short.obs.pop();
        let mut wide = tr(1);
        wide.action.push(0.0);
        let mut nan = tr(1);
        nan.next_obs[1] = f32::NAN;
        let mut inf = tr(1);
        inf.reward = f32::INFINITY;
        for t in [&short, &wide, &nan, &inf] {
            let err = b.push(t).unwrap_err();
            assert!(matches!(err, ReplayError::Transition(_)), "{err}");
        }
        assert_eq!(
            b.push(&nan).unwrap_err(),
            ReplayError::Transition(TransitionError::NonFinite { field: "next_obs" })
        );
        assert!(b.is_empty());
        assert_eq!((b.inserted(), b.overwritten()), (0, 0));
        assert_eq!(
            b.sample(1, &mut StdRng::seed_from_u64(0)),
            Err(ReplayError::Empty)
        );
        // A good one after the refusals lands in slot 0, untouched by them.
        assert_eq!(b.push(&tr(2)).unwrap(), 0);
        assert_eq!(b.get(0), Some(tr(2)));
        assert_eq!(b.len(), 1);
    }

    #[test]
    fn batch_rows_match_the_transitions_at_their_indices() {
        for prioritized in [false, true] {
            let mut b = filled(8, prioritized, 11); // wrapped: slots hold 8, 9, 10, 3..7
            let mut rng = StdRng::seed_from_u64(3);
            let batch = b.sample(16, &mut rng).unwrap();
            assert_eq!(
                (batch.size, batch.obs_dim, batch.action_dim),
                (16, OBS, ACT)
            );
            assert_eq!(batch.obs.len(), 16 * OBS);
            assert_eq!(batch.next_obs.len(), 16 * OBS);
            assert_eq!(batch.actions.len(), 16 * ACT);
            for v in [&batch.rewards, &batch.terminated, &batch.weights] {
                assert_eq!(v.len(), 16);
            }
            assert_eq!(batch.indices.len(), 16);
            for (i, &slot) in batch.indices.iter().enumerate() {
                let t = b.get(slot).expect("sampled slot is filled");
                assert_eq!(&batch.obs[i * OBS..(i + 1) * OBS], t.obs.as_slice());
                assert_eq!(
                    &batch.next_obs[i * OBS..(i + 1) * OBS],
                    t.next_obs.as_slice()
                );
                assert_eq!(&batch.actions[i * ACT..(i + 1) * ACT], t.action.as_slice());
                assert_eq!(batch.rewards[i], t.reward);
                // The default serves timeouts as episode ends (`timeouts_terminal`).
                let cut = t.terminated || t.truncated;
                assert_eq!(batch.terminated[i], if cut { 1.0 } else { 0.0 });
            }
            if !prioritized {
                assert!(batch.weights.iter().all(|&w| w == 1.0));
            }
        }
    }

    #[test]
    fn timeouts_are_served_as_episode_ends_only_when_the_config_says() {
        // k = 5 is truncated (a timeout) and not terminated; k = 3 terminated; k = 1 neither.
        let row = |timeouts_terminal: bool, k: u32| {
            let c = ReplayConfig {
                timeouts_terminal,
                ..config(1, false)
            };
            let mut b = ReplayBuffer::new(&c, OBS, ACT).unwrap();
            b.push(&tr(k)).unwrap();
            let batch = b.sample(1, &mut StdRng::seed_from_u64(0)).unwrap();
            (
                batch.terminated[0],
                b.get(0).map(|t| (t.terminated, t.truncated)),
            )
        };
        assert_eq!(
            row(true, 5),
            (1.0, Some((false, true))),
            "cut, stored as it came"
        );
        assert_eq!(row(false, 5), (0.0, Some((false, true))), "bootstraps");
        assert_eq!(row(true, 3).0, 1.0);
        assert_eq!(row(false, 3).0, 1.0);
        assert_eq!(row(true, 1).0, 0.0);
    }

    #[test]
    fn sample_into_reuses_the_batch_allocations() {
        let mut b = filled(32, false, 32);
        let mut rng = StdRng::seed_from_u64(5);
        let mut batch = b.sample(64, &mut rng).unwrap();
        let ptrs = (
            batch.obs.as_ptr(),
            batch.actions.as_ptr(),
            batch.indices.as_ptr(),
        );
        let first = batch.indices.clone();
        b.sample_into(&mut batch, 64, &mut rng).unwrap();
        assert_eq!(
            (
                batch.obs.as_ptr(),
                batch.actions.as_ptr(),
                batch.indices.as_ptr()
            ),
            ptrs,
            "no reallocation for a batch of the same size"
        );
        assert_ne!(batch.indices, first, "a fresh draw");
        assert_eq!((batch.size, batch.obs.len()), (64, 64 * OBS));
        // A smaller batch into the same buffers shrinks the rows.
        b.sample_into(&mut batch, 4, &mut rng).unwrap();
        assert_eq!(
            (batch.size, batch.obs.len(), batch.weights.len()),
            (4, 4 * OBS, 4)
        );
        assert_eq!(
            b.sample_into(&mut batch, 0, &mut rng),
            Err(ReplayError::ZeroBatch)
        );
        assert_eq!(batch.size, 4, "a refused call leaves the batch alone");
        assert_eq!(b.batches_sampled(), 3);
    }

    #[test]
    fn uniform_sampling_covers_every_slot_evenly() {
        let slots = 50;
        let mut b = filled(slots, false, 50 + 17); // wrapped, still 50 filled slots
        let mut rng = StdRng::seed_from_u64(42);
        let mut counts = vec![0u32; slots];
        let mut batch = Batch::default();
        for _ in 0..400 {
            b.sample_into(&mut batch, 64, &mut rng).unwrap();
            for &i in &batch.indices {
                counts[i as usize] += 1;
            }
        }
        let draws = 400.0 * 64.0;
        let expected = draws / slots as f64;
        let chi2: f64 = counts
            .iter()
            .map(|&c| (f64::from(c) - expected).powi(2) / expected)
            .sum();
        // 49 degrees of freedom: mean 49, sd ≈ 9.9; 100 is beyond p ≈ 1e-5.
        assert!(chi2 < 100.0, "chi-square {chi2:.1}, counts {counts:?}");
        assert!(counts.iter().all(|&c| c > 0));
        // Only filled slots are drawn from a partly filled buffer.
        let mut part = filled(50, false, 5);
        for _ in 0..50 {
            let batch = part.sample(32, &mut rng).unwrap();
            assert!(batch.indices.iter().all(|&i| i < 5));
        }
    }

    #[test]
    fn prioritized_sampling_follows_the_priorities() {
        let mut c = config(4, true);
        c.alpha = 1.0;
        let mut b = ReplayBuffer::new(&c, OBS, ACT).unwrap();
        for k in 0..4 {
            b.push(&tr(k)).unwrap();
        }
        // Fresh transitions all have the initial max priority 1: equal chances.
        assert!((0..4).all(|s| b.priority(s) == Some(1.0)));
        b.update_priorities(&[0, 1, 2, 3], &[1.0, -2.0, 3.0, 0.0])
            .unwrap();
        let p = [1.0 + 1e-6, 2.0 + 1e-6, 3.0 + 1e-6, 1e-6];
        for (s, &want) in p.iter().enumerate() {
            assert!((b.priority(s as u64).unwrap() - want).abs() < 1e-12);
        }
        let total: f64 = p.iter().sum();
        let mut rng = StdRng::seed_from_u64(11);
        let mut counts = [0u32; 4];
        let mut batch = Batch::default();
        let batches = 500;
        for _ in 0..batches {
            b.sample_into(&mut batch, 60, &mut rng).unwrap();
            for &i in &batch.indices {
                counts[i as usize] += 1;
            }
        }
        let draws = f64::from(batches * 60);
        for s in 0..4 {
            let got = f64::from(counts[s]) / draws;
            let want = p[s] / total;
            assert!((got - want).abs() < 0.01, "slot {s}: {got:.4} vs {want:.4}");
        }
        assert!(
            counts[3] < 5,
            "a near-zero priority is almost never drawn: {counts:?}"
        );

        // A new transition gets the largest priority seen so far (3 + ε), not 1.
        let mut c5 = c.clone();
        c5.capacity = 5;
        let mut b5 = ReplayBuffer::new(&c5, OBS, ACT).unwrap();
        b5.push(&tr(0)).unwrap();
        b5.update_priorities(&[0], &[3.0]).unwrap();
        b5.update_priorities(&[0], &[0.5]).unwrap(); // lowering it does not lower the max seen
        let s = b5.push(&tr(1)).unwrap();
        assert!((b5.priority(s).unwrap() - (3.0 + 1e-6)).abs() < 1e-12);
        // With α < 1 the tree stores p^α.
        let mut ca = config(2, true);
        ca.alpha = 0.5;
        let mut ba = ReplayBuffer::new(&ca, OBS, ACT).unwrap();
        ba.push(&tr(0)).unwrap();
        ba.update_priorities(&[0], &[4.0]).unwrap();
        assert!((ba.priority(0).unwrap() - (4.0f64 + 1e-6).sqrt()).abs() < 1e-12);
    }

    #[test]
    fn importance_weights_are_normalised_and_favour_rare_slots() {
        let mut c = config(4, true);
        c.alpha = 1.0;
        c.beta0 = 0.5;
        let mut b = ReplayBuffer::new(&c, OBS, ACT).unwrap();
        for k in 0..4 {
            b.push(&tr(k)).unwrap();
        }
        b.update_priorities(&[0, 1, 2, 3], &[1.0, 2.0, 4.0, 8.0])
            .unwrap();
        let mut rng = StdRng::seed_from_u64(9);
        // 16 strata over a total of 15: every slot appears in every batch.
        let batch = b.sample(16, &mut rng).unwrap();
        let beta = 0.5; // first batch: β = β₀
        let max = batch.weights.iter().cloned().fold(f32::MIN, f32::max);
        assert_eq!(max, 1.0, "the largest weight is exactly 1");
        assert!(batch.weights.iter().all(|&w| w > 0.0 && w <= 1.0));
        let weight_of = |slot: u64| {
            let i = batch.indices.iter().position(|&s| s == slot).unwrap();
            f64::from(batch.weights[i])
        };
        assert!(
            weight_of(0) > weight_of(1)
                && weight_of(1) > weight_of(2)
                && weight_of(2) > weight_of(3)
        );
        assert_eq!(weight_of(0), 1.0, "the rarest slot has the largest weight");
        // w_i / w_j = (P_i / P_j)^(−β).
        let p = |s: u64| b.priority(s).unwrap();
        for s in 1..4 {
            let want = (p(s) / p(0)).powf(-beta);
            assert!(
                (weight_of(s) - want).abs() < 1e-6,
                "slot {s}: {} vs {want}",
                weight_of(s)
            );
        }
    }

    #[test]
    fn beta_anneals_to_one_over_beta_updates() {
        let mut c = config(4, true);
        c.beta_updates = 10;
        let mut b = ReplayBuffer::new(&c, OBS, ACT).unwrap();
        b.push(&tr(0)).unwrap();
        b.push(&tr(1)).unwrap();
        b.update_priorities(&[0, 1], &[1.0, 3.0]).unwrap();
        let mut rng = StdRng::seed_from_u64(1);
        let mut batch = Batch::default();
        assert!((b.beta() - 0.4).abs() < 1e-12);
        for _ in 0..5 {
            b.sample_into(&mut batch, 2, &mut rng).unwrap();
        }
        assert!((b.beta() - 0.7).abs() < 1e-12, "half way: {}", b.beta());
        for _ in 0..5 {
            b.sample_into(&mut batch, 2, &mut rng).unwrap();
        }
        assert_eq!(b.beta(), 1.0);
        for _ in 0..10 {
            b.sample_into(&mut batch, 2, &mut rng).unwrap();
        }
        assert_eq!(b.beta(), 1.0, "β stays at 1 after annealing");
        // At β = 1 the weights undo the sampling bias fully: w_i = (N·P(i))^(−1) / max.
        b.sample_into(&mut batch, 2, &mut rng).unwrap();
        let total = b.priority(0).unwrap() + b.priority(1).unwrap();
        let raw: Vec<f64> = batch
            .indices
            .iter()
            .map(|&s| 1.0 / (2.0 * b.priority(s).unwrap() / total))
            .collect();
        let max = raw.iter().cloned().fold(0.0, f64::max);
        for (i, r) in raw.iter().enumerate() {
            let w = f64::from(batch.weights[i]);
            assert!((w - r / max).abs() < 1e-6, "row {i}: {w} vs {}", r / max);
        }
        // beta_updates = 0: β = 1 from the start.
        let c0 = ReplayConfig {
            beta_updates: 0,
            ..c
        };
        assert_eq!(ReplayBuffer::new(&c0, OBS, ACT).unwrap().beta(), 1.0);
    }

    #[test]
    fn update_priorities_checks_everything_before_changing_anything() {
        let mut b = filled(8, true, 3);
        let before: Vec<f64> = (0..3).map(|s| b.priority(s).unwrap()).collect();
        assert_eq!(
            b.update_priorities(&[0, 1], &[1.0]),
            Err(ReplayError::LengthMismatch {
                indices: 2,
                td_errors: 1
            })
        );
        // Slot 3 is inside the capacity but not filled yet.
        assert_eq!(
            b.update_priorities(&[0, 3], &[1.0, 1.0]),
            Err(ReplayError::BadIndex(3))
        );
        assert_eq!(
            b.update_priorities(&[99], &[1.0]),
            Err(ReplayError::BadIndex(99))
        );
        assert!(matches!(
            b.update_priorities(&[0, 1], &[5.0, f32::NAN]),
            Err(ReplayError::NonFiniteTd { index: 1, .. })
        ));
        assert!(matches!(
            b.update_priorities(&[2], &[f32::NEG_INFINITY]),
            Err(ReplayError::NonFiniteTd { index: 2, .. })
        ));
        let after: Vec<f64> = (0..3).map(|s| b.priority(s).unwrap()).collect();
        assert_eq!(
            before, after,
            "refused updates changed nothing (not even slot 0)"
        );
        b.update_priorities(&[], &[]).unwrap();

        // A uniform buffer ignores priority updates altogether.
        let mut u = filled(8, false, 3);
        assert_eq!(u.update_priorities(&[0, 99], &[f32::NAN]), Ok(()));
        assert_eq!(u.priority(0), None);
    }
}
