//! Splitting a learning step's batch across threads.
//!
//! The sequences of a batch are independent: the forward pass of one never reads another, and
//! the parameter gradient of the batch is the sum of the gradients of its sequences. So a
//! learner can cut the batch into sub-batches ([`BatchSplit`]), run each on its own thread with
//! a *replica* of each network ([`PolicyReplica`], [`SrdnReplica`]: a workspace and a gradient
//! buffer of its own; the parameters are borrowed from the network at every call), then add the
//! replicas' gradients into the networks ([`Policy::add_grads_from`],
//! [`Srdn::add_grads_from`]) and take the optimiser steps on the calling thread.
//!
//! **Exact and deterministic.** The summed gradient equals the unsplit one up to the order of
//! the float sums. That order is fixed by the split (which depends only on the lengths) and by
//! the order in which the learner adds the replicas (always part 0, 1, ...), never by timing:
//! the same inputs give the same bits, run after run. Outputs (μ, V, Q̃, A) of a sequence do not
//! depend on the other sequences of its batch.
//!
//! Everything per sequence can run inside the threads, not only the networks: sampling the n
//! actions per step (give each part its own random generator, seeded per part), the Retrace
//! and V targets, the losses and their gradients. Only adding the gradients, Adam and the soft
//! target update stay on the calling thread. A sketch of one READER learning step on two
//! threads (sizes tiny, losses left out):
//!
//! ```
//! use rand::SeedableRng;
//! use readerlab_nn::split::{BatchSplit, SubBatch};
//! use readerlab_nn::{NetConfig, Policy, PolicyReplica, Srdn, SrdnReplica};
//!
//! /// What one thread keeps from step to step (buffers only grow).
//! struct Part {
//!     pi: PolicyReplica<f32>,
//!     q: SrdnReplica<f32>,
//!     tq: SrdnReplica<f32>,
//!     obs: Vec<f32>,
//! }
//!
//! /// One thread's share of a learning step: everything up to the parameter gradients.
//! fn learn_part(pi: &Policy<f32>, q: &Srdn<f32>, tq: &Srdn<f32>, p: &mut Part, sub: &SubBatch, obs: &[f32]) {
//!     let (t, b, k, l) = (sub.steps(), sub.batch(), 3, sub.lengths());
//!     sub.gather(obs, 2, &mut p.obs); // or build the sub-batch straight from the episodes
//!     let mu = p.pi.forward(pi, &p.obs, t, b, l).to_vec();
//!     let acts: Vec<f32> = mu.iter().flat_map(|&m| [m, m + 0.1, m - 0.1]).collect(); // sampling
//!     p.q.forward(q, &p.obs, &acts, t, b, k, l);
//!     p.tq.forward_no_grad(tq, &p.obs, &acts, t, b, k, l);
//!     // ... targets, losses and their gradients from p.q.output(), p.tq.output() ...
//!     p.q.zero_grad();
//!     p.q.backward(q, &vec![1.0; t * b], &vec![1.0; t * b]);
//!     p.pi.zero_grad();
//!     p.pi.backward(pi, &vec![1.0; t * b]);
//! }
//!
//! let cfg = NetConfig::new(2, 1);
//! let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
//! let mut pi = Policy::<f32>::new(cfg, &mut rng);
//! let mut q = Srdn::<f32>::new(cfg, &mut rng);
//! let tq = q.clone();
//! let threads = 2;
//! let mut parts: Vec<Part> = (0..threads)
//!     .map(|_| Part { pi: pi.replica(), q: q.replica(), tq: tq.replica(), obs: Vec::new() })
//!     .collect();
//!
//! // One learning step on a padded batch [t, b, obs_dim].
//! let (t, lengths) = (6, [6, 2, 5, 4, 1]);
//! let obs = vec![0.3f32; t * lengths.len() * 2];
//! let split = BatchSplit::balanced(&lengths, t, threads);
//! let (pi_r, q_r, tq_r, obs_r) = (&pi, &q, &tq, &obs[..]);
//! std::thread::scope(|s| {
//!     let mut jobs = parts.iter_mut().zip(split.parts());
//!     let (p0, sub0) = jobs.next().unwrap();
//!     let others: Vec<_> = jobs
//!         .map(|(p, sub)| s.spawn(move || learn_part(pi_r, q_r, tq_r, p, sub, obs_r)))
//!         .collect();
//!     learn_part(pi_r, q_r, tq_r, p0, sub0, obs_r); // part 0 on this thread
//!     others.into_iter().for_each(|h| h.join().unwrap());
//! });
//! pi.params_mut().zero_grad();
//! q.params_mut().zero_grad();
//! for p in &parts {
//!     // always in part order: the same sums, bit for bit, every run
//!     pi.add_grads_from(&p.pi);
//!     q.add_grads_from(&p.q);
//! }
//! // ... Adam on pi and q, then the soft update of the target ...
//! ```
//!
//! [`PolicyReplica`]: crate::PolicyReplica
//! [`SrdnReplica`]: crate::SrdnReplica
//! [`Policy::add_grads_from`]: crate::Policy::add_grads_from
//! [`Srdn::add_grads_from`]: crate::Srdn::add_grads_from

/// A batch of `b` sequences padded to `t` steps, cut into sub-batches ([`SubBatch`]).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct BatchSplit {
    t: usize,
    b: usize,
    parts: Vec<SubBatch>,
}

/// Some of the sequences of a padded batch, as a padded batch of its own: `batch()` sequences
/// padded to `steps()` (its longest length).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SubBatch {
    t: usize,
    b: usize,
    seqs: Vec<usize>,
    lengths: Vec<usize>,
    steps: usize,
}

impl BatchSplit {
    /// Splits the sequences (`lengths`, padded to `t`) into `parts` sub-batches of nearly equal
    /// work (Σ lengths): longest first (ties: lower index first), each to the part with the
    /// least work so far (ties: fewer sequences, then lower part). Within a part the sequences
    /// keep their batch order. Depends only on `lengths`, `t` and `parts`.
    ///
    /// # Panics
    /// If `parts` is 0 or a length exceeds `t`.
    pub fn balanced(lengths: &[usize], t: usize, parts: usize) -> Self {
        assert!(parts > 0, "split: 0 parts");
        let mut order: Vec<usize> = (0..lengths.len()).collect();
        order.sort_by(|&x, &y| lengths[y].cmp(&lengths[x]).then(x.cmp(&y)));
        let mut groups: Vec<(usize, Vec<usize>)> = vec![(0, Vec::new()); parts];
        for i in order {
            let g = (0..parts).min_by_key(|&g| (groups[g].0, groups[g].1.len(), g)).expect("parts > 0");
            groups[g].0 += lengths[i];
            groups[g].1.push(i);
        }
        Self::from_groups(
            lengths,
            t,
            groups.into_iter().map(|(_, mut s)| {
                s.sort_unstable();
                s
            }),
        )
    }

    /// Splits the sequences into `parts` runs of consecutive ones (sizes differ by at most one,
    /// the larger first).
    ///
    /// # Panics
    /// If `parts` is 0 or a length exceeds `t`.
    pub fn contiguous(lengths: &[usize], t: usize, parts: usize) -> Self {
        assert!(parts > 0, "split: 0 parts");
        let b = lengths.len();
        let (base, extra) = (b / parts, b % parts);
        let mut start = 0;
        let groups = (0..parts).map(|p| {
            let n = base + usize::from(p < extra);
            let g: Vec<usize> = (start..start + n).collect();
            start += n;
            g
        });
        Self::from_groups(lengths, t, groups.collect::<Vec<_>>())
    }

    /// A split into the given groups of sequence indices (each used at most once; a
    /// sequence in no group is left out).
    ///
    /// # Panics
    /// If an index is out of range or repeated, or a length exceeds `t`.
    pub fn from_groups<I, G>(lengths: &[usize], t: usize, groups: I) -> Self
    where
        I: IntoIterator<Item = G>,
        G: Into<Vec<usize>>,
    {
        let b = lengths.len();
        let mut used = vec![false; b];
        let parts = groups
            .into_iter()
            .map(|g| {
                let seqs: Vec<usize> = g.into();
                for &i in &seqs {
                    assert!(i < b, "split: sequence {i} of a batch of {b}");
                    assert!(!used[i], "split: sequence {i} in two parts");
                    used[i] = true;
                    assert!(lengths[i] <= t, "lengths[{i}] = {} exceeds the {t} steps of the batch", lengths[i]);
                }
                let ls: Vec<usize> = seqs.iter().map(|&i| lengths[i]).collect();
                SubBatch { t, b, steps: ls.iter().copied().max().unwrap_or(0), seqs, lengths: ls }
            })
            .collect();
        Self { t, b, parts }
    }

    /// The sub-batches, in part order.
    pub fn parts(&self) -> &[SubBatch] {
        &self.parts
    }
    /// Steps T of the whole batch.
    pub fn steps(&self) -> usize {
        self.t
    }
    /// Sequences B of the whole batch.
    pub fn batch(&self) -> usize {
        self.b
    }
}

impl SubBatch {
    /// Indices of its sequences in the whole batch, increasing for the built-in splits.
    pub fn seqs(&self) -> &[usize] {
        &self.seqs
    }
    /// Valid steps of its sequences (the `lengths` to pass the networks).
    pub fn lengths(&self) -> &[usize] {
        &self.lengths
    }
    /// Its padded steps: the longest of its lengths.
    pub fn steps(&self) -> usize {
        self.steps
    }
    /// Its number of sequences.
    pub fn batch(&self) -> usize {
        self.seqs.len()
    }

    /// Copies its sequences out of the whole batch's `src` `[T, B, width]` into `dst`, which
    /// becomes `[steps(), batch(), width]` (its capacity is reused).
    ///
    /// # Panics
    /// If `src` is not `[T, B, width]`.
    pub fn gather<F: Copy + Default>(&self, src: &[F], width: usize, dst: &mut Vec<F>) {
        assert_eq!(src.len(), self.t * self.b * width, "sub-batch gather: source has {} values for [{}, {}, {width}]", src.len(), self.t, self.b);
        let bs = self.batch();
        dst.clear();
        dst.resize(self.steps * bs * width, F::default());
        for s in 0..self.steps {
            for (j, &i) in self.seqs.iter().enumerate() {
                let from = (s * self.b + i) * width;
                let to = (s * bs + j) * width;
                dst[to..to + width].copy_from_slice(&src[from..from + width]);
            }
        }
    }

    /// Writes `src` `[steps(), batch(), width]` (say, this part's μ) into its sequences of the
    /// whole batch's `dst` `[T, B, width]`, with zeros at the steps past `steps()`; the other
    /// sequences of `dst` are left alone.
    ///
    /// # Panics
    /// On wrong lengths.
    pub fn scatter<F: Copy + Default>(&self, src: &[F], width: usize, dst: &mut [F]) {
        let bs = self.batch();
        assert_eq!(src.len(), self.steps * bs * width, "sub-batch scatter: source has {} values for [{}, {bs}, {width}]", src.len(), self.steps);
        assert_eq!(dst.len(), self.t * self.b * width, "sub-batch scatter: destination has {} values for [{}, {}, {width}]", dst.len(), self.t, self.b);
        for s in 0..self.t {
            for (j, &i) in self.seqs.iter().enumerate() {
                let to = (s * self.b + i) * width;
                let d = &mut dst[to..to + width];
                if s < self.steps {
                    let from = (s * bs + j) * width;
                    d.copy_from_slice(&src[from..from + width]);
                } else {
                    d.fill(F::default());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn balanced_split_is_even_and_deterministic() {
        let lengths = [10, 3, 7, 7, 2, 9, 1];
        let s = BatchSplit::balanced(&lengths, 10, 2);
        assert_eq!(s, BatchSplit::balanced(&lengths, 10, 2));
        let work: Vec<usize> = s.parts().iter().map(|p| p.lengths().iter().sum()).collect();
        assert_eq!(work.iter().sum::<usize>(), 39);
        assert!(work[0].abs_diff(work[1]) <= 1, "{work:?}");
        let mut all: Vec<usize> = s.parts().iter().flat_map(|p| p.seqs().to_vec()).collect();
        all.sort_unstable();
        assert_eq!(all, (0..7).collect::<Vec<_>>());
        for p in s.parts() {
            assert!(p.seqs().windows(2).all(|w| w[0] < w[1]));
            assert_eq!(p.steps(), *p.lengths().iter().max().unwrap());
        }
        let c = BatchSplit::contiguous(&lengths, 10, 3);
        let sizes: Vec<usize> = c.parts().iter().map(SubBatch::batch).collect();
        assert_eq!(sizes, [3, 2, 2]);
        assert_eq!(c.parts()[1].seqs(), &[3, 4]);
        assert_eq!(c.parts()[1].steps(), 7);
    }

    #[test]
    fn gather_scatter_round_trip() {
        let (t, b, w) = (4, 3, 2);
        let lengths = [4, 2, 1];
        let src: Vec<i64> = (0..(t * b * w) as i64).collect();
        let s = BatchSplit::from_groups(&lengths, t, [vec![1, 2], vec![0]]);
        let mut sub = Vec::new();
        s.parts()[0].gather(&src, w, &mut sub);
        // steps 2, sequences 1 and 2
        assert_eq!(sub, [2, 3, 4, 5, 8, 9, 10, 11]);
        let mut back = vec![-1i64; t * b * w];
        for p in s.parts() {
            let mut g = Vec::new();
            p.gather(&src, w, &mut g);
            p.scatter(&g, w, &mut back);
        }
        for (i, (&x, &y)) in src.iter().zip(&back).enumerate() {
            let (step, seq) = (i / (b * w), (i / w) % b);
            let steps = if seq == 0 { 4 } else { 2 };
            assert_eq!(y, if step < steps { x } else { 0 }, "at {i}");
        }
    }
}
