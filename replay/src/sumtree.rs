//! A sum tree over `f64` leaves: the index structure of proportional prioritized replay
//! (Schaul et al. 2016, "Prioritized Experience Replay", §3.3 and Appendix B.2.1).
//!
//! The tree is one flat array of `2·n` nodes where `n` is the capacity rounded up to the next
//! power of two: node 1 is the root, node `k` has children `2k` and `2k+1`, and leaf `i` sits at
//! node `n + i` (node 0 is unused). Padding leaves beyond the capacity stay 0 and are never
//! found. A second array of the same shape holds the maximum of each subtree, so [`SumTree::max`]
//! is O(1) and stays exact when a large priority is lowered again; both arrays are updated
//! together by [`SumTree::set`] in O(log n).
//!
//! Each inner node is recomputed as `left + right` from its children on every update (never
//! adjusted by a delta), so no rounding error accumulates however many updates are made.

/// A binary tree whose inner nodes hold the sums (and maxima) of their leaves.
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    /// Leaves in use (the capacity asked for).
    capacity: usize,
    /// Leaves in the tree: `capacity` rounded up to a power of two.
    leaves: usize,
    /// `2·leaves` nodes: sums of subtrees (node 1 = root, leaf `i` = node `leaves + i`).
    sum: Vec<f64>,
    /// `2·leaves` nodes: maxima of subtrees, same layout.
    max: Vec<f64>,
}

impl SumTree {
    /// A tree of `capacity` leaves, all 0.
    ///
    /// # Panics
    /// If `capacity` is 0 (a tree must have a leaf) or so large that `2·n` nodes overflow.
    pub fn new(capacity: usize) -> SumTree {
        assert!(capacity > 0, "a sum tree needs at least one leaf");
        let leaves = capacity
            .checked_next_power_of_two()
            .expect("sum tree capacity overflows");
        let nodes = leaves.checked_mul(2).expect("sum tree capacity overflows");
        SumTree {
            capacity,
            leaves,
            sum: vec![0.0; nodes],
            max: vec![0.0; nodes],
        }
    }

    /// The number of leaves that can be set (the capacity asked for, not the padded size).
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Bytes of the two node arrays (fixed at construction).
    pub fn bytes(&self) -> usize {
        (self.sum.len() + self.max.len()) * size_of::<f64>()
    }

    /// Makes its node arrays resident now (see `ReplayBuffer::prefault`); changes nothing.
    pub fn prefault(&mut self) {
        crate::buffer::touch(&mut self.sum);
        crate::buffer::touch(&mut self.max);
    }

    /// Sets leaf `i` to `value` and updates its ancestors, O(log n).
    ///
    /// # Panics
    /// If `i ≥ capacity`, or `value` is negative or not finite (a priority is a finite weight
    /// ≥ 0; callers validate user input before it reaches the tree).
    pub fn set(&mut self, i: usize, value: f64) {
        assert!(
            i < self.capacity,
            "sum tree leaf {i} out of range (capacity {})",
            self.capacity
        );
        assert!(
            value.is_finite() && value >= 0.0,
            "sum tree leaf value must be finite and ≥ 0, got {value}"
        );
        let mut node = self.leaves + i;
        self.sum[node] = value;
        self.max[node] = value;
        while node > 1 {
            node /= 2;
            let (l, r) = (2 * node, 2 * node + 1);
            self.sum[node] = self.sum[l] + self.sum[r];
            self.max[node] = self.max[l].max(self.max[r]);
        }
    }

    /// The value of leaf `i`.
    ///
    /// # Panics
    /// If `i ≥ capacity`.
    pub fn get(&self, i: usize) -> f64 {
        assert!(
            i < self.capacity,
            "sum tree leaf {i} out of range (capacity {})",
            self.capacity
        );
        self.sum[self.leaves + i]
    }

    /// The sum of all leaves, O(1).
    pub fn total(&self) -> f64 {
        self.sum[1]
    }

    /// The largest leaf value, O(1) (kept in a parallel max tree, so it is exact after a leaf is
    /// lowered, not a running maximum).
    pub fn max(&self) -> f64 {
        self.max[1]
    }

    /// The leaf whose cumulative range `[Σ_{j<i} v_j, Σ_{j≤i} v_j)` contains `prefix_sum`,
    /// O(log n). Leaves of value 0 have an empty range and are never returned while the total is
    /// positive.
    ///
    /// Edge cases: a `prefix_sum` ≥ [`total`](Self::total) (which rounding can produce when a
    /// caller scales a random number in `[0, 1)` by the total) returns the last non-zero leaf; a
    /// negative or NaN one is treated as 0. When every leaf is 0 it returns 0.
    pub fn find(&self, prefix_sum: f64) -> usize {
        // NaN and negatives to 0 (`max` returns the non-NaN operand).
        let mut value = prefix_sum.max(0.0);
        let mut node = 1;
        while node < self.leaves {
            let (l, r) = (2 * node, 2 * node + 1);
            let left = self.sum[l];
            // Go left if the value falls in the left range, or if the right subtree is empty
            // (only reachable through rounding or a value ≥ total: the clamp to the last
            // non-zero leaf). Never go left into an empty subtree.
            if (value < left || self.sum[r] <= 0.0) && left > 0.0 {
                node = l;
            } else {
                if self.sum[r] > 0.0 {
                    value -= left;
                }
                node = r;
            }
        }
        // All-zero tree: the walk went right every time into the padding; report leaf 0.
        let leaf = node - self.leaves;
        if leaf < self.capacity { leaf } else { 0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    fn tree(values: &[f64]) -> SumTree {
        let mut t = SumTree::new(values.len());
        for (i, &v) in values.iter().enumerate() {
            t.set(i, v);
        }
        t
    }

    #[test]
    fn total_get_and_max_follow_updates() {
        let mut t = tree(&[1.0, 2.0, 3.0, 4.0, 5.0]); // 5 leaves → 8 in the tree
        assert_eq!(t.capacity(), 5);
        assert_eq!(t.total(), 15.0);
        assert_eq!(t.max(), 5.0);
        assert_eq!(t.get(2), 3.0);
        t.set(4, 0.5);
        assert_eq!(t.total(), 10.5);
        assert_eq!(
            t.max(),
            4.0,
            "max is exact after the largest leaf is lowered"
        );
        t.set(0, 0.0);
        assert_eq!(t.total(), 9.5);
        assert_eq!(t.get(0), 0.0);
        assert_eq!(t.bytes(), 2 * 16 * 8);
    }

    #[test]
    fn find_walks_cumulative_ranges() {
        let t = tree(&[1.0, 2.0, 3.0, 4.0]);
        for (value, leaf) in [
            (0.0, 0),
            (0.999, 0),
            (1.0, 1),
            (2.999, 1),
            (3.0, 2),
            (5.999, 2),
            (6.0, 3),
            (9.999, 3),
        ] {
            assert_eq!(t.find(value), leaf, "find({value})");
        }
        // Out of range: ≥ total clamps to the last leaf, negative and NaN to the first.
        assert_eq!(t.find(10.0), 3);
        assert_eq!(t.find(1e9), 3);
        assert_eq!(t.find(-1.0), 0);
        assert_eq!(t.find(f64::NAN), 0);
    }

    #[test]
    fn find_skips_zero_leaves_and_clamps_to_the_last_non_zero() {
        let t = tree(&[1.0, 0.0, 0.0, 2.0]);
        assert_eq!(t.find(0.5), 0);
        assert_eq!(t.find(1.0), 3, "zero leaves have empty ranges");
        assert_eq!(t.find(3.0), 3);

        // Trailing zeros (a buffer not yet full, plus the padding of 6 → 8 leaves).
        let t = tree(&[1.0, 2.0, 0.0, 0.0, 0.0, 0.0]);
        assert_eq!(t.find(2.5), 1);
        assert_eq!(t.find(3.0), 1, "value = total → last non-zero leaf");
        assert_eq!(t.find(100.0), 1);

        // Leading zeros.
        let t = tree(&[0.0, 0.0, 0.0, 5.0, 0.0]);
        assert_eq!(t.find(0.0), 3);
        assert_eq!(t.find(5.0), 3);

        // Nothing set at all.
        assert_eq!(SumTree::new(3).find(0.0), 0);
        assert_eq!(SumTree::new(3).total(), 0.0);
    }

    #[test]
    fn single_leaf_tree() {
        let mut t = SumTree::new(1);
        t.set(0, 2.5);
        assert_eq!(
            (t.total(), t.max(), t.find(0.0), t.find(9.0)),
            (2.5, 2.5, 0, 0)
        );
    }

    #[test]
    #[should_panic(expected = "out of range")]
    fn set_past_capacity_panics() {
        SumTree::new(5).set(5, 1.0); // leaf 5 exists in the padded tree but not in the capacity
    }

    #[test]
    #[should_panic(expected = "finite")]
    fn set_nan_panics() {
        SumTree::new(2).set(0, f64::NAN);
    }

    #[test]
    fn proportional_sampling_matches_the_leaf_values() {
        let values = [1.0, 0.0, 2.0, 3.0, 4.0, 0.5, 0.0, 1.5, 3.0]; // 9 leaves → 16 in the tree
        let t = tree(&values);
        let total: f64 = values.iter().sum();
        assert!((t.total() - total).abs() < 1e-12);
        let mut rng = StdRng::seed_from_u64(7);
        let draws = 200_000;
        let mut counts = [0u32; 9];
        for _ in 0..draws {
            counts[t.find(rng.random::<f64>() * t.total())] += 1;
        }
        for (i, (&c, &v)) in counts.iter().zip(&values).enumerate() {
            let expected = v / total;
            let got = f64::from(c) / f64::from(draws);
            // Binomial standard deviation is ≤ 0.0011 here; allow about 4 of them.
            assert!(
                (got - expected).abs() < 0.005,
                "leaf {i}: frequency {got:.4}, priority share {expected:.4}"
            );
            if v == 0.0 {
                assert_eq!(c, 0, "zero-priority leaf {i} was drawn");
            }
        }
    }
}
