//! One-layer LSTM over a packed batch of sequences ([`PackPlan`]), PyTorch's `nn.LSTM`
//! equations and gate order (i, f, g, o), initial state h₋₁ = c₋₁ = 0:
//!
//! ```text
//! z_t = W_ih·x_t + b_ih + W_hh·h_{t-1} + b_hh           (4H: i, f, g, o)
//! i = σ(z_i)  f = σ(z_f)  g = tanh(z_g)  o = σ(z_o)
//! c_t = f ⊙ c_{t-1} + i ⊙ g        h_t = o ⊙ tanh(c_t)
//! ```
//!
//! **Forward**: the input projection `X·W_ihᵀ` of all rows is ONE gemm before the recurrence;
//! each step then adds `h_{t-1}·W_hhᵀ` for its rows (one small gemm) and applies the cell (which
//! adds the biases). The gate activations, `c_t`, `tanh(c_t)`, `h_t` and `h_{t-1}` (aligned with
//! the rows of step t) are cached for the backward pass.
//!
//! **Backward** is full backpropagation through time, from the last step to the first; per step
//! only the recurrent product `dz_t·W_hh` is a gemm. The weight gradients `dW_ih += dzᵀ·X`,
//! `dW_hh += dzᵀ·H_prev` and the input gradient `dX = dz·W_ih` are three big gemms after the
//! loop.
//!
//! **Padding** does not exist here: the input holds only the valid steps (see [`crate::pack`]),
//! so the number of rows is `Σ lengths`, and sequences that have ended drop out of the
//! recurrence.

use crate::float::{Float, gemm, simd_kernel};
use crate::pack::PackPlan;
use crate::params::{ParamLayout, init_uniform};
use crate::recurrent::{PackedB, gemm_packed};
use std::ops::Range;

/// An LSTM layer: sizes and position of its four tensors in a flat parameter buffer
/// (`{name}.weight_ih_l0` `[4H, I]`, `{name}.weight_hh_l0` `[4H, H]`, `{name}.bias_ih_l0`
/// `[4H]`, `{name}.bias_hh_l0` `[4H]`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Lstm {
    /// Input features I.
    pub inp: usize,
    /// Hidden size H.
    pub hidden: usize,
    w_ih: Range<usize>,
    w_hh: Range<usize>,
    b_ih: Range<usize>,
    b_hh: Range<usize>,
}

/// What an [`Lstm`] forward pass leaves for its backward pass, and the scratch buffers both
/// reuse from call to call (they only grow).
#[derive(Clone, Debug, Default)]
pub struct LstmState<F> {
    n: usize,
    hs: usize,
    gates: Vec<F>,
    c: Vec<F>,
    tc: Vec<F>,
    h: Vec<F>,
    hprev: Vec<F>,
    dgates: Vec<F>,
    dh_rec: Vec<F>,
    dc: Vec<F>,
    zeros: Vec<F>,
    bias: Vec<F>,
    db: Vec<F>,
    /// W_hh (or, at the end of backward, W_ih) packed for [`gemm_packed`].
    whh_packed: PackedB<F>,
}

impl<F: Float> LstmState<F> {
    /// Hidden states `[rows, H]` of the last forward pass (packed).
    pub fn output(&self) -> &[F] {
        &self.h[..self.n * self.hs]
    }
    /// Cell states `[rows, H]` of the last forward pass (packed).
    pub fn cell(&self) -> &[F] {
        &self.c[..self.n * self.hs]
    }
}

/// The carried state of an [`Lstm`] stepped one step at a time ([`Lstm::step`]) for `n`
/// independent rows (environments): `h` and `c` per row, and the step's scratch. New rows start
/// at h₋₁ = c₋₁ = 0.
#[derive(Clone, Debug, Default)]
pub struct LstmCarry<F> {
    n: usize,
    hs: usize,
    h: Vec<F>,
    c: Vec<F>,
    c_next: Vec<F>,
    tc: Vec<F>,
    gates: Vec<F>,
    bias: Vec<F>,
}

impl<F: Float> LstmCarry<F> {
    /// `n` rows of hidden size `hidden`, all zero.
    pub fn new(n: usize, hidden: usize) -> Self {
        Self {
            n,
            hs: hidden,
            h: vec![F::ZERO; n * hidden],
            c: vec![F::ZERO; n * hidden],
            c_next: vec![F::ZERO; n * hidden],
            tc: vec![F::ZERO; n * hidden],
            gates: vec![F::ZERO; n * 4 * hidden],
            bias: vec![F::ZERO; 4 * hidden],
        }
    }
    /// Rows.
    pub fn rows(&self) -> usize {
        self.n
    }
    /// Hidden states `[n, H]` after the last step.
    pub fn h(&self) -> &[F] {
        &self.h[..self.n * self.hs]
    }
    /// Cell states `[n, H]` after the last step.
    pub fn c(&self) -> &[F] {
        &self.c[..self.n * self.hs]
    }
    /// Hidden state of row `i`.
    pub fn h_row(&self, i: usize) -> &[F] {
        &self.h[i * self.hs..(i + 1) * self.hs]
    }
    /// Cell state of row `i`.
    pub fn c_row(&self, i: usize) -> &[F] {
        &self.c[i * self.hs..(i + 1) * self.hs]
    }
    /// Row `i` back to h₋₁ = c₋₁ = 0.
    pub fn reset(&mut self, i: usize) {
        let r = i * self.hs..(i + 1) * self.hs;
        self.h[r.clone()].fill(F::ZERO);
        self.c[r].fill(F::ZERO);
    }
    /// Every row back to zero.
    pub fn reset_all(&mut self) {
        self.h.fill(F::ZERO);
        self.c.fill(F::ZERO);
    }
}

/// Grows `v` to at least `n` elements (never shrinks, so steady-state calls do not allocate).
pub(crate) fn ensure<F: Float>(v: &mut Vec<F>, n: usize) {
    if v.len() < n {
        v.resize(n, F::ZERO);
    }
}

impl Lstm {
    /// Registers the four tensors `{name}.weight_ih_l0`, `{name}.weight_hh_l0`,
    /// `{name}.bias_ih_l0`, `{name}.bias_hh_l0`.
    pub fn new(layout: &mut ParamLayout, name: &str, inp: usize, hidden: usize) -> Self {
        let g = 4 * hidden;
        Self {
            inp,
            hidden,
            w_ih: layout.push(format!("{name}.weight_ih_l0"), &[g, inp]),
            w_hh: layout.push(format!("{name}.weight_hh_l0"), &[g, hidden]),
            b_ih: layout.push(format!("{name}.bias_ih_l0"), &[g]),
            b_hh: layout.push(format!("{name}.bias_hh_l0"), &[g]),
        }
    }

    /// PyTorch's initialisation: every tensor uniform in ±1/√H.
    pub fn init<F: Float, R: rand::Rng + ?Sized>(&self, params: &mut [F], rng: &mut R) {
        let bound = 1.0 / (self.hidden as f64).sqrt();
        for r in [&self.w_ih, &self.w_hh, &self.b_ih, &self.b_hh] {
            init_uniform(&mut params[r.clone()], bound, rng);
        }
    }

    /// Forward over the packed input `x` `[plan.rows(), inp]`; the result is `st.output()`
    /// `[plan.rows(), hidden]`, packed the same way.
    ///
    /// # Panics
    /// If `x` is too short.
    pub fn forward<F: Float>(&self, params: &[F], x: &[F], plan: &PackPlan, st: &mut LstmState<F>) {
        let (hs, g4) = (self.hidden, 4 * self.hidden);
        let n = plan.rows();
        assert!(x.len() >= n * self.inp, "lstm: input has {} values, needs {}", x.len(), n * self.inp);
        st.n = n;
        st.hs = hs;
        ensure(&mut st.gates, n * g4);
        ensure(&mut st.c, n * hs);
        ensure(&mut st.tc, n * hs);
        ensure(&mut st.h, n * hs);
        ensure(&mut st.hprev, n * hs);
        ensure(&mut st.zeros, plan.batch() * hs);
        ensure(&mut st.bias, g4);

        let w_ih = &params[self.w_ih.clone()];
        let w_hh = &params[self.w_hh.clone()];
        st.whh_packed.pack(hs, g4, w_hh, true);
        for ((s, &a), &c) in st.bias[..g4].iter_mut().zip(&params[self.b_ih.clone()]).zip(&params[self.b_hh.clone()]) {
            *s = a + c;
        }
        // The biases are added by the cell update, which reads the gates anyway.
        gemm(n, self.inp, g4, F::ONE, &x[..n * self.inp], false, w_ih, true, F::ZERO, &mut st.gates[..n * g4]);

        let (sizes, offsets) = (plan.sizes(), plan.offsets());
        if let Some(&p0) = sizes.first() {
            st.hprev[..p0 * hs].fill(F::ZERO);
        }
        for step in 0..plan.steps() {
            let (p, o) = (sizes[step], offsets[step]);
            if p == 0 {
                break;
            }
            let (rows_g, rows_s) = (o * g4..(o + p) * g4, o * hs..(o + p) * hs);
            if step > 0 {
                gemm_packed(p, &st.hprev[rows_s.clone()], &st.whh_packed, &mut st.gates[rows_g.clone()], true);
            }
            let (c_before, c_rest) = st.c.split_at_mut(o * hs);
            let c_prev: &[F] = if step == 0 {
                &st.zeros[..p * hs]
            } else {
                let po = offsets[step - 1];
                &c_before[po * hs..(po + p) * hs]
            };
            cell_forward(hs, &st.bias[..g4], &mut st.gates[rows_g], c_prev, &mut c_rest[..p * hs], &mut st.tc[rows_s.clone()], &mut st.h[rows_s.clone()]);
            if step + 1 < plan.steps() {
                let (pn, on) = (sizes[step + 1], offsets[step + 1]);
                let (h, hp) = (&st.h, &mut st.hprev);
                hp[on * hs..(on + pn) * hs].copy_from_slice(&h[o * hs..(o + pn) * hs]);
            }
        }
    }

    /// One step for each of `carry.rows()` independent rows: `x` `[rows, inp]` is the input,
    /// `carry` holds h_{t−1}, c_{t−1} on entry and h_t, c_t on exit. The same products (through
    /// [`gemm_packed`], `packed` the scratch for the packed weights) and the same cell as
    /// [`Lstm::forward`]; allocates nothing once `packed` has room for `W_ih` and `W_hh`.
    ///
    /// # Panics
    /// If `x` is too short or `carry` has another hidden size.
    pub fn step<F: Float>(&self, params: &[F], x: &[F], carry: &mut LstmCarry<F>, packed: &mut PackedB<F>) {
        let (hs, g4, n) = (self.hidden, 4 * self.hidden, carry.n);
        assert_eq!(carry.hs, hs, "lstm step: carry of another hidden size");
        assert!(x.len() >= n * self.inp, "lstm step: input has {} values, needs {}", x.len(), n * self.inp);
        let st = carry;
        for ((s, &a), &c) in st.bias[..g4].iter_mut().zip(&params[self.b_ih.clone()]).zip(&params[self.b_hh.clone()]) {
            *s = a + c;
        }
        packed.pack(self.inp, g4, &params[self.w_ih.clone()], true);
        gemm_packed(n, &x[..n * self.inp], packed, &mut st.gates[..n * g4], false);
        packed.pack(hs, g4, &params[self.w_hh.clone()], true);
        gemm_packed(n, &st.h[..n * hs], packed, &mut st.gates[..n * g4], true);
        cell_forward(hs, &st.bias[..g4], &mut st.gates[..n * g4], &st.c[..n * hs], &mut st.c_next[..n * hs], &mut st.tc[..n * hs], &mut st.h[..n * hs]);
        std::mem::swap(&mut st.c, &mut st.c_next);
    }

    /// Backpropagation through time. `x` is the (packed) input of the forward pass, `dh`
    /// `[rows, hidden]` the gradient of the loss w.r.t. the outputs. Adds the parameter gradients
    /// into `grads`; if `dx` is given, writes (or with `accumulate_dx`, adds) the gradient w.r.t.
    /// `x` into it.
    #[allow(clippy::too_many_arguments)]
    pub fn backward<F: Float>(
        &self,
        params: &[F],
        grads: &mut [F],
        x: &[F],
        dh: &[F],
        plan: &PackPlan,
        st: &mut LstmState<F>,
        dx: Option<&mut [F]>,
        accumulate_dx: bool,
    ) {
        let (hs, g4) = (self.hidden, 4 * self.hidden);
        let n = plan.rows();
        assert_eq!(n, st.n, "lstm backward: plan does not match the forward pass");
        assert!(dh.len() >= n * hs, "lstm backward: dh has {} values, needs {}", dh.len(), n * hs);
        let b = plan.batch();
        ensure(&mut st.dgates, n * g4);
        ensure(&mut st.dh_rec, b * hs);
        ensure(&mut st.dc, b * hs);
        ensure(&mut st.db, g4);
        st.whh_packed.pack(g4, hs, &params[self.w_hh.clone()], false);
        let (sizes, offsets) = (plan.sizes(), plan.offsets());

        let mut p_next = 0;
        for step in (0..plan.steps()).rev() {
            let (p, o) = (sizes[step], offsets[step]);
            if p == 0 {
                continue;
            }
            // Sequences whose last step this is start with no gradient from the future.
            st.dc[p_next * hs..p * hs].fill(F::ZERO);
            let c_prev: &[F] = if step == 0 {
                &st.zeros[..p * hs]
            } else {
                let po = offsets[step - 1];
                &st.c[po * hs..(po + p) * hs]
            };
            cell_backward(
                hs,
                p_next,
                &st.gates[o * g4..(o + p) * g4],
                c_prev,
                &st.tc[o * hs..(o + p) * hs],
                &dh[o * hs..(o + p) * hs],
                &st.dh_rec[..p * hs],
                &mut st.dc[..p * hs],
                &mut st.dgates[o * g4..(o + p) * g4],
            );
            if step > 0 {
                gemm_packed(p, &st.dgates[o * g4..(o + p) * g4], &st.whh_packed, &mut st.dh_rec[..p * hs], false);
            }
            p_next = p;
        }

        let dg = &st.dgates[..n * g4];
        gemm(g4, n, self.inp, F::ONE, dg, true, &x[..n * self.inp], false, F::ONE, &mut grads[self.w_ih.clone()]);
        let o1 = offsets.get(1).copied().unwrap_or(n).min(n);
        if n > o1 {
            gemm(g4, n - o1, hs, F::ONE, &dg[o1 * g4..], true, &st.hprev[o1 * hs..n * hs], false, F::ONE, &mut grads[self.w_hh.clone()]);
        }
        st.db[..g4].fill(F::ZERO);
        crate::dense::col_sum_add(dg, g4, &mut st.db[..g4]);
        for r in [&self.b_ih, &self.b_hh] {
            for (g, &d) in grads[r.clone()].iter_mut().zip(&st.db[..g4]) {
                *g += d;
            }
        }
        if let Some(dx) = dx {
            st.whh_packed.pack(g4, self.inp, &params[self.w_ih.clone()], false);
            gemm_packed(n, &st.dgates[..n * g4], &st.whh_packed, &mut dx[..n * self.inp], accumulate_dx);
        }
    }
}

simd_kernel! {
/// The cell update of one step, for all its rows. `gates` holds the pre-activations less
/// `bias` on entry and the activations on exit.
fn cell_forward<F: Float>(
    hs: usize,
    bias: &[F],
    gates: &mut [F],
    c_prev: &[F],
    c: &mut [F],
    tc: &mut [F],
    h: &mut [F],
) {
    for ((((g, cp), c_r), tc_r), h_r) in gates
        .chunks_exact_mut(4 * hs)
        .zip(c_prev.chunks_exact(hs))
        .zip(c.chunks_exact_mut(hs))
        .zip(tc.chunks_exact_mut(hs))
        .zip(h.chunks_exact_mut(hs))
    {
        let (gi, rest) = g.split_at_mut(hs);
        let (gf, rest) = rest.split_at_mut(hs);
        let (gg, go) = rest.split_at_mut(hs);
        cell_row_forward(gi, gf, gg, go, bias, cp, c_r, tc_r, h_r);
    }
}
}

/// One row of [`cell_forward`]; separate arguments so the compiler knows nothing aliases.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn cell_row_forward<F: Float>(gi: &mut [F], gf: &mut [F], gg: &mut [F], go: &mut [F], bias: &[F], cp: &[F], c: &mut [F], tc: &mut [F], h: &mut [F]) {
    let hs = gi.len();
    let (gf, gg, go, cp, c, tc, h) = (&mut gf[..hs], &mut gg[..hs], &mut go[..hs], &cp[..hs], &mut c[..hs], &mut tc[..hs], &mut h[..hs]);
    let (bi, bf, bg, bo) = (&bias[..hs], &bias[hs..2 * hs], &bias[2 * hs..3 * hs], &bias[3 * hs..4 * hs]);
    for j in 0..hs {
        let i = (gi[j] + bi[j]).sigmoid();
        let f = (gf[j] + bf[j]).sigmoid();
        let gv = (gg[j] + bg[j]).tanh();
        let o = (go[j] + bo[j]).sigmoid();
        gi[j] = i;
        gf[j] = f;
        gg[j] = gv;
        go[j] = o;
        let cv = f * cp[j] + i * gv;
        let t = cv.tanh();
        c[j] = cv;
        tc[j] = t;
        h[j] = o * t;
    }
}

simd_kernel! {
/// The cell backward of one step: from `dh_up` (upstream) + `dh_rec` (from step + 1, for the
/// first `p_next` rows, the sequences that continue) and the carried `dc`, the gate
/// pre-activation gradients `dgates`; updates `dc` to the gradient w.r.t. `c_{step-1}`.
fn cell_backward<F: Float>(
    hs: usize,
    p_next: usize,
    gates: &[F],
    c_prev: &[F],
    tc: &[F],
    dh_up: &[F],
    dh_rec: &[F],
    dc: &mut [F],
    dgates: &mut [F],
) {
    for (r, (((((g, cp), tc_r), up), dc_r), dg)) in gates
        .chunks_exact(4 * hs)
        .zip(c_prev.chunks_exact(hs))
        .zip(tc.chunks_exact(hs))
        .zip(dh_up.chunks_exact(hs))
        .zip(dc.chunks_exact_mut(hs))
        .zip(dgates.chunks_exact_mut(4 * hs))
        .enumerate()
    {
        let (gi, gf, gg, go) = (&g[..hs], &g[hs..2 * hs], &g[2 * hs..3 * hs], &g[3 * hs..4 * hs]);
        let (dgi, rest) = dg.split_at_mut(hs);
        let (dgf, rest) = rest.split_at_mut(hs);
        let (dgg, dgo) = rest.split_at_mut(hs);
        if r < p_next {
            let rec = &dh_rec[r * hs..(r + 1) * hs];
            cell_row_backward::<F, true>(gi, gf, gg, go, cp, tc_r, up, rec, dc_r, dgi, dgf, dgg, dgo);
        } else {
            cell_row_backward::<F, false>(gi, gf, gg, go, cp, tc_r, up, up, dc_r, dgi, dgf, dgg, dgo);
        }
    }
}
}

/// One row of [`cell_backward`]; separate arguments so the compiler knows nothing aliases.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn cell_row_backward<F: Float, const REC: bool>(
    gi: &[F],
    gf: &[F],
    gg: &[F],
    go: &[F],
    cp: &[F],
    tc: &[F],
    up: &[F],
    rec: &[F],
    dc: &mut [F],
    dgi: &mut [F],
    dgf: &mut [F],
    dgg: &mut [F],
    dgo: &mut [F],
) {
    let hs = gi.len();
    let one = F::ONE;
    let (gf, gg, go, cp, tc, up, rec) = (&gf[..hs], &gg[..hs], &go[..hs], &cp[..hs], &tc[..hs], &up[..hs], &rec[..hs]);
    let (dc, dgi, dgf, dgg, dgo) = (&mut dc[..hs], &mut dgi[..hs], &mut dgf[..hs], &mut dgg[..hs], &mut dgo[..hs]);
    for j in 0..hs {
        let dhv = if REC { up[j] + rec[j] } else { up[j] };
        let (i, f, gv, o, t) = (gi[j], gf[j], gg[j], go[j], tc[j]);
        let d_o = dhv * t;
        let dcv = dc[j] + dhv * o * (one - t * t);
        dgi[j] = dcv * gv * i * (one - i);
        dgf[j] = dcv * cp[j] * f * (one - f);
        dgg[j] = dcv * i * (one - gv * gv);
        dgo[j] = d_o * o * (one - o);
        dc[j] = dcv * f;
    }
}
