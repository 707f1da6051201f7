//! Fully connected layer `y = x·Wᵀ + b` over `n` rows at once (one gemm), with ReLU helpers.
//!
//! `W` is stored `[out, in]` and `b` `[out]` (PyTorch's `nn.Linear`), both inside the flat
//! parameter buffer of the network that owns the layer; [`Dense`] itself only records where.

use crate::float::{Float, gemm, simd_kernel};
use crate::params::{ParamLayout, init_uniform};
use crate::recurrent::{PackedB, gemm_packed};
use std::ops::Range;

/// A linear layer: position of its weight (and optional bias) in a flat parameter buffer.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Dense {
    /// Input features.
    pub inp: usize,
    /// Output features.
    pub out: usize,
    w: Range<usize>,
    b: Option<Range<usize>>,
}

impl Dense {
    /// Registers `{name}.weight` `[out, inp]` and, with `bias`, `{name}.bias` `[out]`.
    pub fn new(layout: &mut ParamLayout, name: &str, inp: usize, out: usize, bias: bool) -> Self {
        let w = layout.push(format!("{name}.weight"), &[out, inp]);
        let b = bias.then(|| layout.push(format!("{name}.bias"), &[out]));
        Self { inp, out, w, b }
    }

    /// Range of the weight in the flat buffer.
    pub fn weight_range(&self) -> Range<usize> {
        self.w.clone()
    }
    /// Range of the bias in the flat buffer, if the layer has one.
    pub fn bias_range(&self) -> Option<Range<usize>> {
        self.b.clone()
    }

    /// PyTorch's default initialisation: W and b uniform in ±1/√in.
    pub fn init<F: Float, R: rand::Rng + ?Sized>(&self, params: &mut [F], rng: &mut R) {
        let bound = 1.0 / (self.inp as f64).sqrt();
        init_uniform(&mut params[self.w.clone()], bound, rng);
        if let Some(b) = &self.b {
            init_uniform(&mut params[b.clone()], bound, rng);
        }
    }

    /// `y[n, out] = x[n, in]·Wᵀ + b`.
    pub fn forward<F: Float>(&self, params: &[F], x: &[F], n: usize, y: &mut [F]) {
        self.forward_act(params, x, n, y, false)
    }

    /// `y = relu(x·Wᵀ + b)` (bias and ReLU in one pass after the gemm).
    pub fn forward_relu<F: Float>(&self, params: &[F], x: &[F], n: usize, y: &mut [F]) {
        self.forward_act(params, x, n, y, true)
    }

    /// `y = x·Wᵀ + b` (with `relu`, `max(·, 0)` of it) through [`gemm_packed`], packing `W`
    /// into `packed` first: no allocation once `packed` has room (for small products that
    /// happen once, such as one step of acting, where a general gemm's packing buffers would
    /// be allocated every call).
    pub fn forward_packed<F: Float>(&self, params: &[F], x: &[F], n: usize, y: &mut [F], relu: bool, packed: &mut PackedB<F>) {
        let (i, o) = (self.inp, self.out);
        let y = &mut y[..n * o];
        packed.pack(i, o, &params[self.w.clone()], true);
        gemm_packed(n, &x[..n * i], packed, y, false);
        match &self.b {
            Some(b) => add_bias_inplace(y, &params[b.clone()], relu),
            None if relu => relu_inplace(y),
            None => {}
        }
    }

    fn forward_act<F: Float>(&self, params: &[F], x: &[F], n: usize, y: &mut [F], relu: bool) {
        let (i, o) = (self.inp, self.out);
        let y = &mut y[..n * o];
        gemm(n, i, o, F::ONE, &x[..n * i], false, &params[self.w.clone()], true, F::ZERO, y);
        match &self.b {
            Some(b) => add_bias_inplace(y, &params[b.clone()], relu),
            None if relu => relu_inplace(y),
            None => {}
        }
    }

    /// Backward of [`Dense::forward`]: adds `dyᵀ·x` to dW and the column sums of `dy` to db in
    /// `grads`; if `dx` is given, writes (or with `accumulate_dx`, adds) `dy·W` into it.
    #[allow(clippy::too_many_arguments)]
    pub fn backward<F: Float>(&self, params: &[F], grads: &mut [F], x: &[F], dy: &[F], n: usize, dx: Option<&mut [F]>, accumulate_dx: bool) {
        let (i, o) = (self.inp, self.out);
        let dy = &dy[..n * o];
        gemm(o, n, i, F::ONE, dy, true, &x[..n * i], false, F::ONE, &mut grads[self.w.clone()]);
        if let Some(b) = &self.b {
            col_sum_add(dy, o, &mut grads[b.clone()]);
        }
        if let Some(dx) = dx {
            let beta = if accumulate_dx { F::ONE } else { F::ZERO };
            gemm(n, o, i, F::ONE, dy, false, &params[self.w.clone()], false, beta, &mut dx[..n * i]);
        }
    }
}

simd_kernel! {
    /// `acc[j] += Σ_r m[r, j]` for a row-major `m` with `cols` columns.
    pub fn col_sum_add<F: Float>(m: &[F], cols: usize, acc: &mut [F]) {
        let acc = &mut acc[..cols];
        for row in m.chunks_exact(cols) {
            for (a, &v) in acc.iter_mut().zip(row) {
                *a += v;
            }
        }
    }
}

simd_kernel! {
    /// `y ← max(y, 0)` in place.
    pub fn relu_inplace<F: Float>(y: &mut [F]) {
        y.iter_mut().for_each(|v| *v = v.relu())
    }
}

simd_kernel! {
    /// `y[r, j] ← y[r, j] + b[j]`, and with `relu`, `max(·, 0)` of that, for every row.
    pub fn add_bias_inplace<F: Float>(y: &mut [F], b: &[F], relu: bool) {
        let cols = b.len();
        for row in y.chunks_exact_mut(cols) {
            if relu {
                for (v, &bj) in row.iter_mut().zip(b) {
                    *v = (*v + bj).relu();
                }
            } else {
                for (v, &bj) in row.iter_mut().zip(b) {
                    *v += bj;
                }
            }
        }
    }
}

simd_kernel! {
    /// ReLU backward in place: `dy ← dy · [y > 0]`, where `y` is the ReLU's *output*.
    pub fn relu_backward_inplace<F: Float>(dy: &mut [F], y: &[F]) {
        assert_eq!(dy.len(), y.len());
        for (d, &v) in dy.iter_mut().zip(y) {
            *d = if v > F::ZERO { *d } else { F::ZERO };
        }
    }
}
