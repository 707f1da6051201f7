//! A sum tree over non-negative leaf values: `O(log n)` update and `O(log n)` proportional draw
//! (docs/algorithm.md, "Prioritized episodic replay": `P(i) = p_i^α / Σ_j p_j^α`; the leaves hold
//! `p_i^α`).
//!
//! Layout: a complete binary tree in one array, root at index 1, the `cap` leaves (a power of
//! two, `cap ≥ len`) at `cap..2·cap`, unused leaves 0. Every internal node is recomputed as
//! `left + right` from its children whenever a leaf below it changes, so internal values are a
//! pure function of the leaves: no rounding drift accumulates over updates, and rebuilding from
//! the leaves (growth, deserialisation) reproduces every node bit for bit. Padding with zero
//! leaves adds exact zeros, so the capacity does not change any sum either.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// See the module documentation.
#[derive(Debug, Clone, PartialEq)]
pub struct SumTree {
    len: usize,
    cap: usize,
    nodes: Vec<f64>,
}

impl Default for SumTree {
    fn default() -> Self {
        SumTree::new()
    }
}

fn check_value(value: f64) {
    assert!(value.is_finite() && value >= 0.0, "sum tree values must be finite and non-negative, got {value}");
}

impl SumTree {
    /// An empty tree.
    pub fn new() -> Self {
        SumTree { len: 0, cap: 1, nodes: vec![0.0; 2] }
    }

    /// A tree holding `leaves` in order.
    ///
    /// # Panics
    /// If a value is negative or not finite.
    pub fn from_leaves(leaves: &[f64]) -> Self {
        let mut tree = SumTree { len: 0, cap: 1, nodes: Vec::new() };
        tree.rebuild(leaves.len().next_power_of_two().max(1), leaves);
        tree
    }

    fn rebuild(&mut self, cap: usize, leaves: &[f64]) {
        leaves.iter().copied().for_each(check_value);
        self.cap = cap;
        self.len = leaves.len();
        self.nodes.clear();
        self.nodes.resize(2 * cap, 0.0);
        self.nodes[cap..cap + leaves.len()].copy_from_slice(leaves);
        for i in (1..cap).rev() {
            self.nodes[i] = self.nodes[2 * i] + self.nodes[2 * i + 1];
        }
    }

    /// Number of leaves.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The sum of all leaves.
    pub fn total(&self) -> f64 {
        self.nodes[1]
    }

    /// Leaf `i`.
    ///
    /// # Panics
    /// If `i ≥ len`.
    pub fn get(&self, i: usize) -> f64 {
        assert!(i < self.len, "leaf {i} out of range (len {})", self.len);
        self.nodes[self.cap + i]
    }

    /// The leaves in order.
    pub fn leaves(&self) -> &[f64] {
        &self.nodes[self.cap..self.cap + self.len]
    }

    /// Appends a leaf and returns its index; amortised `O(1)`, `O(log n)` per call otherwise.
    ///
    /// # Panics
    /// If `value` is negative or not finite.
    pub fn push(&mut self, value: f64) -> usize {
        check_value(value);
        if self.len == self.cap {
            let leaves = self.leaves().to_vec();
            self.rebuild(2 * self.cap, &leaves);
        }
        self.len += 1;
        self.set(self.len - 1, value);
        self.len - 1
    }

    /// Sets leaf `i` and the sums above it, `O(log n)`.
    ///
    /// # Panics
    /// If `i ≥ len` or `value` is negative or not finite.
    pub fn set(&mut self, i: usize, value: f64) {
        assert!(i < self.len, "leaf {i} out of range (len {})", self.len);
        check_value(value);
        let mut node = self.cap + i;
        self.nodes[node] = value;
        while node > 1 {
            node /= 2;
            self.nodes[node] = self.nodes[2 * node] + self.nodes[2 * node + 1];
        }
    }

    /// The leaf `i` whose cumulative interval `[Σ_{j<i} v_j, Σ_{j≤i} v_j)` holds `u`, for `u` in
    /// `[0, total)`, by descent from the root in `O(log n)`. A `u` at or beyond the total (from
    /// rounding) gives the last positive leaf; the result is always a leaf with a positive value.
    /// Drawing `u` uniformly in `[0, total)` therefore picks `i` with probability `v_i / total`.
    ///
    /// Returns `None` when the total is 0 (no leaf can be drawn).
    pub fn find(&self, mut u: f64) -> Option<usize> {
        if self.total() <= 0.0 {
            return None;
        }
        let mut node = 1;
        while node < self.cap {
            let left = self.nodes[2 * node];
            // Every node visited has a positive sum: go left when u falls in it, or when the right
            // subtree is empty (only rounding can send u there).
            if u < left || self.nodes[2 * node + 1] <= 0.0 {
                node *= 2;
            } else {
                u -= left;
                node = 2 * node + 1;
            }
        }
        Some(node - self.cap)
    }
}

/// Serialised as its leaves only (the internal sums are rebuilt exactly, see the module docs).
impl Serialize for SumTree {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.leaves().serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for SumTree {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let leaves = Vec::<f64>::deserialize(deserializer)?;
        if let Some(bad) = leaves.iter().find(|v| !(v.is_finite() && **v >= 0.0)) {
            return Err(serde::de::Error::custom(format!("sum tree leaf {bad} is not finite and non-negative")));
        }
        Ok(SumTree::from_leaves(&leaves))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The linear-scan reference: first `i` with `u < Σ_{j≤i} v_j` (skipping zero leaves).
    fn linear_find(values: &[f64], u: f64) -> usize {
        let mut acc = 0.0;
        for (i, &v) in values.iter().enumerate() {
            acc += v;
            if u < acc && v > 0.0 {
                return i;
            }
        }
        values.iter().rposition(|&v| v > 0.0).unwrap()
    }

    #[test]
    fn agrees_with_a_linear_scan_under_random_updates() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut tree = SumTree::new();
        let mut reference: Vec<f64> = Vec::new();
        for step in 0..3000 {
            if reference.len() < 70 && (reference.is_empty() || rng.random_range(0..4) == 0) {
                // Integers and halves keep every partial sum exact, so both orders of addition agree
                // and the comparison can be exact.
                let v = rng.random_range(0..20) as f64 * 0.5;
                assert_eq!(tree.push(v), reference.len());
                reference.push(v);
            } else {
                let i = rng.random_range(0..reference.len());
                let v = if rng.random_range(0..5) == 0 { 0.0 } else { rng.random_range(1..40) as f64 * 0.5 };
                tree.set(i, v);
                reference[i] = v;
            }
            let total: f64 = reference.iter().sum();
            assert_eq!(tree.total(), total, "step {step}");
            assert_eq!(tree.leaves(), &reference[..]);
            if total > 0.0 {
                for _ in 0..4 {
                    let u = rng.random_range(0.0..total);
                    assert_eq!(tree.find(u), Some(linear_find(&reference, u)), "step {step}, u {u}");
                }
                // Every interval boundary goes to the leaf that starts there.
                let mut acc = 0.0;
                for (i, &v) in reference.iter().enumerate() {
                    if v > 0.0 {
                        assert_eq!(tree.find(acc), Some(i));
                    }
                    acc += v;
                }
                // u at the total (rounding) still gives a positive leaf: the last one.
                let last = tree.find(total).unwrap();
                assert_eq!(last, reference.iter().rposition(|&v| v > 0.0).unwrap());
            } else {
                assert_eq!(tree.find(0.0), None);
            }
        }
    }

    #[test]
    fn real_valued_leaves_sum_closely_and_round_trip_exactly() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let values: Vec<f64> = (0..37).map(|_| rng.random::<f64>().powf(0.3)).collect();
        let mut tree = SumTree::new();
        for &v in &values {
            tree.push(v);
        }
        let total: f64 = values.iter().sum();
        assert!((tree.total() - total).abs() < 1e-12);
        let rebuilt = SumTree::from_leaves(tree.leaves());
        assert_eq!(rebuilt, tree);
        let back: SumTree = serde_json::from_str(&serde_json::to_string(&tree).unwrap()).unwrap();
        assert_eq!(back.total().to_bits(), tree.total().to_bits());
        assert!(serde_json::from_str::<SumTree>("[1.0, -2.0]").is_err());
    }

    #[test]
    #[should_panic(expected = "non-negative")]
    fn negative_values_are_refused() {
        SumTree::new().push(-1.0);
    }
}
