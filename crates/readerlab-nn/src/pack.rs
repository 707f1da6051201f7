//! Packed sequences: the valid steps of a padded time-major batch, without the padding.
//!
//! A padded batch `[T, B, w]` with `lengths[b]` valid steps per sequence is packed (like
//! PyTorch's `PackedSequence`) by ordering the sequences by non-increasing length (stable: ties
//! keep batch order) and keeping, for each step `t`, the rows of the `sizes[t]` sequences still
//! running, in that order. Step `t` occupies packed rows `offsets[t]..offsets[t] + sizes[t]`, and
//! its rows are the first `sizes[t]` rows of step `t − 1`'s block, continued. Every layer then
//! works on `Σ lengths` rows instead of `T·B`, and padding cannot reach any gradient: it is not
//! there.

use crate::float::Float;

/// How a padded `[T, B, ·]` batch maps to packed rows. Reusable: [`PackPlan::plan`] keeps its
/// allocations.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct PackPlan {
    t: usize,
    b: usize,
    lengths: Vec<usize>,
    order: Vec<usize>,
    sizes: Vec<usize>,
    offsets: Vec<usize>,
}

impl PackPlan {
    /// An empty plan.
    pub fn new() -> Self {
        Self::default()
    }

    /// A plan for `lengths` (one per sequence) padded to `t` steps.
    pub fn from_lengths(lengths: &[usize], t: usize) -> Self {
        let mut p = Self::new();
        p.plan(lengths, t);
        p
    }

    /// Re-plans for `lengths` padded to `t` steps.
    ///
    /// # Panics
    /// If a length exceeds `t`.
    pub fn plan(&mut self, lengths: &[usize], t: usize) {
        let b = lengths.len();
        for (i, &l) in lengths.iter().enumerate() {
            assert!(l <= t, "lengths[{i}] = {l} exceeds the {t} steps of the batch");
        }
        self.t = t;
        self.b = b;
        self.lengths.clear();
        self.lengths.extend_from_slice(lengths);
        self.order.clear();
        self.order.extend(0..b);
        self.order.sort_unstable_by(|&x, &y| lengths[y].cmp(&lengths[x]).then(x.cmp(&y)));
        self.sizes.clear();
        self.sizes.resize(t, 0);
        for &l in lengths {
            for s in &mut self.sizes[..l] {
                *s += 1;
            }
        }
        self.offsets.clear();
        let mut o = 0;
        for &s in &self.sizes {
            self.offsets.push(o);
            o += s;
        }
        self.offsets.push(o);
    }

    /// Padded steps T.
    pub fn steps(&self) -> usize {
        self.t
    }
    /// Sequences B.
    pub fn batch(&self) -> usize {
        self.b
    }
    /// Valid steps of each sequence, in batch order.
    pub fn lengths(&self) -> &[usize] {
        &self.lengths
    }
    /// Packed rows: `Σ lengths`.
    pub fn rows(&self) -> usize {
        self.offsets.last().copied().unwrap_or(0)
    }
    /// Sequences still running at each step (non-increasing).
    pub fn sizes(&self) -> &[usize] {
        &self.sizes
    }
    /// First packed row of each step, and `rows()` last (`steps() + 1` entries).
    pub fn offsets(&self) -> &[usize] {
        &self.offsets
    }
    /// Batch index of the sequence in each packed position (by non-increasing length).
    pub fn order(&self) -> &[usize] {
        &self.order
    }

    /// Packs `src` `[T, B, width]` into `dst` `[rows(), width]`.
    pub fn gather<F: Float>(&self, src: &[F], width: usize, dst: &mut [F]) {
        assert!(src.len() >= self.t * self.b * width, "gather: source too short");
        assert!(dst.len() >= self.rows() * width, "gather: destination too short");
        for s in 0..self.t {
            let o = self.offsets[s];
            for (rank, &bi) in self.order[..self.sizes[s]].iter().enumerate() {
                let from = (s * self.b + bi) * width;
                let to = (o + rank) * width;
                dst[to..to + width].copy_from_slice(&src[from..from + width]);
            }
        }
    }

    /// Unpacks `src` `[rows(), width]` into `dst` `[T, B, width]`, writing zeros at padded steps.
    pub fn scatter<F: Float>(&self, src: &[F], width: usize, dst: &mut [F]) {
        assert!(src.len() >= self.rows() * width, "scatter: source too short");
        assert!(dst.len() >= self.t * self.b * width, "scatter: destination too short");
        for s in 0..self.t {
            let o = self.offsets[s];
            let size = self.sizes[s];
            for (rank, &bi) in self.order.iter().enumerate() {
                let to = (s * self.b + bi) * width;
                if rank < size {
                    let from = (o + rank) * width;
                    dst[to..to + width].copy_from_slice(&src[from..from + width]);
                } else {
                    dst[to..to + width].fill(F::ZERO);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plan_gather_scatter() {
        let p = PackPlan::from_lengths(&[2, 3, 0, 3], 3);
        assert_eq!(p.order(), &[1, 3, 0, 2]);
        assert_eq!(p.sizes(), &[3, 3, 2]);
        assert_eq!(p.offsets(), &[0, 3, 6, 8]);
        assert_eq!(p.rows(), 8);
        // value = 10·step + batch index
        let src: Vec<f64> = (0..3).flat_map(|s| (0..4).map(move |b| (10 * s + b) as f64)).collect();
        let mut packed = vec![0.0; 8];
        p.gather(&src, 1, &mut packed);
        assert_eq!(packed, [1.0, 3.0, 0.0, 11.0, 13.0, 10.0, 21.0, 23.0]);
        let mut back = vec![-1.0; 12];
        p.scatter(&packed, 1, &mut back);
        assert_eq!(back, [0.0, 1.0, 0.0, 3.0, 10.0, 11.0, 0.0, 13.0, 0.0, 21.0, 0.0, 23.0]);
    }
}
