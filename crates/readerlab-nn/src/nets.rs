//! READER's two networks (docs/algorithm.md, "Networks"), batched over padded time-major episodes.
//!
//! * [`Policy`]: obs → FC(fc, relu) → LSTM(lstm) → FC(head, relu) → linear mean μ (act dim).
//! * [`Srdn`]: obs → FC(fc, relu) → LSTM(lstm) = h, then `V(h)` = linear and
//!   `A(h, a) = linear_out(relu(W_h·h + b_h + W_a·a))` with `head` hidden units, where `W_h·h` is
//!   computed once per step and `W_a·a` added for each of the K actions of that step (the taken
//!   one first, then the n sampled ones): `Q̃ = V + A(a₀) − (1/n)·Σ_{k≥1} A(a_k)`.
//!
//! Tensor names follow the PyTorch reference (`shared/bench/torch_reference.py`): `fc1`,
//! `lstm`, `fc2`, `out` for the policy; `fc1`, `lstm`, `v`, `adv_h`, `adv_a` (no bias), `adv_o`
//! for the SRDN.
//!
//! Inputs and outputs are padded time-major arrays `[T, B, ·]` with `lengths[b]` valid steps per
//! sequence; inside, the networks pack the valid steps ([`PackPlan`]) so that every layer works
//! on `Σ lengths` rows and padding never reaches a gradient. Outputs are zero at padded steps;
//! upstream gradients there are ignored.
//!
//! A network owns its parameters ([`ParamStore`]) and a workspace that its forward pass fills
//! and its backward pass reads; the workspace only grows, so steady-state calls do not
//! allocate. The two networks share nothing and are `Send + Sync`. A replica
//! ([`PolicyReplica`], [`SrdnReplica`]) is a second workspace with its own gradient buffer that
//! runs the same passes with the network's parameters, borrowed at each call: several replicas
//! on several threads share one network and split a batch between them ([`crate::split`]).
//!
//! [`Policy::step`] runs the policy one step at a time for `n` environments, the LSTM state of
//! each kept in a [`PolicyState`]: the same products and cell as the forward pass, so stepping
//! through an episode reproduces [`Policy::forward`]'s μ.

use crate::dense::{Dense, relu_backward_inplace};
use crate::error::NnError;
use crate::float::{Float, simd_kernel};
use crate::io::read_file;
use crate::lstm::{Lstm, LstmCarry, LstmState, ensure};
use crate::pack::PackPlan;
use crate::params::{ParamLayout, ParamStore};
use crate::recurrent::PackedB;
use std::collections::HashMap;
use std::path::Path;

/// Layer widths (all 64 in the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Widths {
    /// Units of the first fully connected layer.
    pub fc: usize,
    /// LSTM hidden size.
    pub lstm: usize,
    /// Units of the layer after the LSTM: the policy's second FC, the SRDN's advantage MLP.
    pub head: usize,
}

impl Default for Widths {
    fn default() -> Self {
        Self {
            fc: 64,
            lstm: 64,
            head: 64,
        }
    }
}

impl Widths {
    /// All three widths equal to `w`.
    pub fn uniform(w: usize) -> Self {
        Self {
            fc: w,
            lstm: w,
            head: w,
        }
    }
}

/// Sizes of a network.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct NetConfig {
    /// Observation features per step.
    pub obs_dim: usize,
    /// Action dimension.
    pub act_dim: usize,
    /// Hidden widths.
    pub widths: Widths,
}

impl NetConfig {
    /// The paper's widths (64) for the given observation and action sizes.
    pub fn new(obs_dim: usize, act_dim: usize) -> Self {
        Self {
            obs_dim,
            act_dim,
            widths: Widths::default(),
        }
    }
    /// The same sizes with other widths.
    pub fn with_widths(self, widths: Widths) -> Self {
        Self { widths, ..self }
    }
    pub(crate) fn metadata(&self, kind: &str) -> HashMap<String, String> {
        HashMap::from([
            ("network".to_string(), kind.to_string()),
            ("obs_dim".to_string(), self.obs_dim.to_string()),
            ("act_dim".to_string(), self.act_dim.to_string()),
            ("fc".to_string(), self.widths.fc.to_string()),
            ("lstm".to_string(), self.widths.lstm.to_string()),
            ("head".to_string(), self.widths.head.to_string()),
        ])
    }
}

// ---------------------------------------------------------------------------------------------
// Policy

#[derive(Clone, Debug, Default)]
struct PolicyWs<F> {
    t: usize,
    b: usize,
    ready: bool,
    plan: PackPlan,
    obs: Vec<F>,
    a1: Vec<F>,
    lstm: LstmState<F>,
    a2: Vec<F>,
    mu_packed: Vec<F>,
    mu: Vec<F>,
    dmu: Vec<F>,
    da2: Vec<F>,
    dh: Vec<F>,
    da1: Vec<F>,
}

impl<F: Float> PolicyWs<F> {
    fn mu(&self, act_dim: usize) -> &[F] {
        &self.mu[..self.t * self.b * act_dim]
    }
}

/// Where the policy's layers sit in its flat parameter buffer; the passes, on any parameters
/// and any workspace (the network's own or a [`PolicyReplica`]'s).
#[derive(Clone, Debug)]
struct PolicyLayers {
    config: NetConfig,
    fc1: Dense,
    lstm: Lstm,
    fc2: Dense,
    out: Dense,
}

impl PolicyLayers {
    fn forward<F: Float>(
        &self,
        p: &[F],
        ws: &mut PolicyWs<F>,
        obs: &[F],
        t: usize,
        b: usize,
        lengths: &[usize],
    ) {
        let c = self.config;
        let w = c.widths;
        assert_eq!(
            obs.len(),
            t * b * c.obs_dim,
            "policy: obs has {} values for [{t}, {b}, {}]",
            obs.len(),
            c.obs_dim
        );
        assert_eq!(
            lengths.len(),
            b,
            "policy: {} lengths for a batch of {b}",
            lengths.len()
        );
        ws.t = t;
        ws.b = b;
        ws.plan.plan(lengths, t);
        let n = ws.plan.rows();
        ensure(&mut ws.obs, n * c.obs_dim);
        ensure(&mut ws.a1, n * w.fc);
        ensure(&mut ws.a2, n * w.head);
        ensure(&mut ws.mu_packed, n * c.act_dim);
        ensure(&mut ws.mu, t * b * c.act_dim);
        ws.plan.gather(obs, c.obs_dim, &mut ws.obs);
        self.fc1.forward_relu(p, &ws.obs, n, &mut ws.a1);
        self.lstm.forward(p, &ws.a1, &ws.plan, &mut ws.lstm);
        self.fc2.forward_relu(p, ws.lstm.output(), n, &mut ws.a2);
        self.out.forward(p, &ws.a2, n, &mut ws.mu_packed);
        ws.plan.scatter(&ws.mu_packed, c.act_dim, &mut ws.mu);
        ws.ready = true;
    }

    fn backward<F: Float>(&self, p: &[F], g: &mut [F], ws: &mut PolicyWs<F>, d_mu: &[F]) {
        let c = self.config;
        let w = c.widths;
        assert!(ws.ready, "policy: backward without forward");
        let (t, b) = (ws.t, ws.b);
        assert_eq!(
            d_mu.len(),
            t * b * c.act_dim,
            "policy: d_mu has {} values for [{t}, {b}, {}]",
            d_mu.len(),
            c.act_dim
        );
        let n = ws.plan.rows();
        ensure(&mut ws.dmu, n * c.act_dim);
        ensure(&mut ws.da2, n * w.head);
        ensure(&mut ws.dh, n * w.lstm);
        ensure(&mut ws.da1, n * w.fc);
        ws.plan.gather(d_mu, c.act_dim, &mut ws.dmu);
        self.out
            .backward(p, g, &ws.a2, &ws.dmu, n, Some(&mut ws.da2), false);
        relu_backward_inplace(&mut ws.da2[..n * w.head], &ws.a2[..n * w.head]);
        self.fc2
            .backward(p, g, ws.lstm.output(), &ws.da2, n, Some(&mut ws.dh), false);
        self.lstm.backward(
            p,
            g,
            &ws.a1,
            &ws.dh,
            &ws.plan,
            &mut ws.lstm,
            Some(&mut ws.da1),
            false,
        );
        relu_backward_inplace(&mut ws.da1[..n * w.fc], &ws.a1[..n * w.fc]);
        self.fc1.backward(p, g, &ws.obs, &ws.da1, n, None, false);
    }
}

/// The policy network: obs → FC(relu) → LSTM → FC(relu) → linear mean μ.
#[derive(Clone, Debug)]
pub struct Policy<F> {
    store: ParamStore<F>,
    net: PolicyLayers,
    ws: PolicyWs<F>,
}

impl<F: Float> Policy<F> {
    /// A policy initialised like PyTorch (uniform ±1/√fan_in) from `rng`.
    pub fn new<R: rand::Rng + ?Sized>(config: NetConfig, rng: &mut R) -> Self {
        let mut p = Self::zeroed(config);
        let v = p.store.values_mut();
        p.net.fc1.init(v, rng);
        p.net.lstm.init(v, rng);
        p.net.fc2.init(v, rng);
        p.net.out.init(v, rng);
        p
    }

    /// A policy with all parameters zero (to be loaded).
    pub fn zeroed(config: NetConfig) -> Self {
        let w = config.widths;
        let mut l = ParamLayout::new();
        let fc1 = Dense::new(&mut l, "fc1", config.obs_dim, w.fc, true);
        let lstm = Lstm::new(&mut l, "lstm", w.fc, w.lstm);
        let fc2 = Dense::new(&mut l, "fc2", w.lstm, w.head, true);
        let out = Dense::new(&mut l, "out", w.head, config.act_dim, true);
        Self {
            store: ParamStore::zeros(l),
            net: PolicyLayers {
                config,
                fc1,
                lstm,
                fc2,
                out,
            },
            ws: PolicyWs::default(),
        }
    }

    /// The sizes.
    pub fn config(&self) -> &NetConfig {
        &self.net.config
    }
    /// Parameters and gradients.
    pub fn params(&self) -> &ParamStore<F> {
        &self.store
    }
    /// Parameters and gradients, writable (for the optimiser).
    pub fn params_mut(&mut self) -> &mut ParamStore<F> {
        &mut self.store
    }

    /// Forward pass over `obs` `[t, b, obs_dim]`; `lengths[i]` is the number of valid steps of
    /// sequence `i` (≤ t). Returns μ `[t, b, act_dim]` (zero at padded steps), also available
    /// later as [`Policy::mu`].
    pub fn forward(&mut self, obs: &[F], t: usize, b: usize, lengths: &[usize]) -> &[F] {
        self.net
            .forward(self.store.values(), &mut self.ws, obs, t, b, lengths);
        self.ws.mu(self.net.config.act_dim)
    }

    /// μ `[t, b, act_dim]` of the last forward pass.
    pub fn mu(&self) -> &[F] {
        self.ws.mu(self.net.config.act_dim)
    }

    /// Backward pass of the last forward: `d_mu` `[t, b, act_dim]` is ∂L/∂μ (its values at
    /// padded steps are ignored). Adds ∂L/∂θ into the gradients (see [`ParamStore::zero_grad`]).
    ///
    /// # Panics
    /// Without a preceding [`Policy::forward`], or if `d_mu` has the wrong length.
    pub fn backward(&mut self, d_mu: &[F]) {
        let (p, g) = self.store.split_mut();
        self.net.backward(p, g, &mut self.ws, d_mu);
    }

    /// A [`PolicyReplica`] of this policy: its own workspace and gradient buffer, for a share
    /// of the batch on another thread (see [`crate::split`]).
    pub fn replica(&self) -> PolicyReplica<F> {
        PolicyReplica {
            config: self.net.config,
            ws: PolicyWs::default(),
            grads: vec![F::ZERO; self.store.len()],
        }
    }

    /// Adds a replica's gradients into this policy's ([`ParamStore::grads`]).
    ///
    /// # Panics
    /// If the replica was made for a policy of other sizes.
    pub fn add_grads_from(&mut self, replica: &PolicyReplica<F>) {
        assert_eq!(
            replica.config, self.net.config,
            "policy: replica of a policy of other sizes"
        );
        self.store.add_grads(&replica.grads);
    }

    /// A recurrent state for acting in `n` environments with [`Policy::step`], every
    /// environment at its start (h₋₁ = c₋₁ = 0).
    pub fn new_state(&self, n: usize) -> PolicyState<F> {
        PolicyState::new(self.net.config, n)
    }

    /// One step of acting in `state.envs()` environments at once: `obs` `[n, obs_dim]` is each
    /// environment's current observation; writes μ `[n, act_dim]` into `mu` and advances each
    /// environment's LSTM state. Uses the policy's parameters as they are now. Stepping through
    /// an episode from a reset gives the μ that [`Policy::forward`] gives for the whole episode
    /// (up to rounding). Allocates nothing.
    ///
    /// # Panics
    /// If `state` was made for other sizes, or on wrong lengths.
    pub fn step(&self, state: &mut PolicyState<F>, obs: &[F], mu: &mut [F]) {
        let c = self.net.config;
        let w = c.widths;
        assert_eq!(
            state.config, c,
            "policy step: state made for a policy of other sizes"
        );
        let n = state.n;
        assert_eq!(
            obs.len(),
            n * c.obs_dim,
            "policy step: obs has {} values for [{n}, {}]",
            obs.len(),
            c.obs_dim
        );
        assert_eq!(
            mu.len(),
            n * c.act_dim,
            "policy step: mu has {} values for [{n}, {}]",
            mu.len(),
            c.act_dim
        );
        let p = self.store.values();
        let st = state;
        self.net
            .fc1
            .forward_packed(p, obs, n, &mut st.a1, true, &mut st.packed);
        self.net
            .lstm
            .step(p, &st.a1[..n * w.fc], &mut st.carry, &mut st.packed);
        self.net
            .fc2
            .forward_packed(p, st.carry.h(), n, &mut st.a2, true, &mut st.packed);
        self.net
            .out
            .forward_packed(p, &st.a2, n, mu, false, &mut st.packed);
    }

    /// Soft target update `self ← β·self + (1−β)·online`.
    pub fn soft_update_from(&mut self, online: &Self, beta: F) -> Result<(), NnError> {
        self.store.soft_update_from(&online.store, beta)
    }

    /// Parameters as safetensors bytes (metadata: the sizes).
    pub fn to_safetensors(&self) -> Result<Vec<u8>, NnError> {
        self.store
            .to_safetensors(self.net.config.metadata("policy"))
    }
    /// Loads parameters from safetensors bytes (strict, see [`crate::io`]).
    pub fn load_safetensors(&mut self, bytes: &[u8]) -> Result<(), NnError> {
        self.store.load_safetensors(bytes).map(|_| ())
    }
    /// Saves the parameters to a file, atomically.
    pub fn save_file(&self, path: impl AsRef<Path>) -> Result<(), NnError> {
        crate::io::write_atomic(path.as_ref(), &self.to_safetensors()?)
    }
    /// Loads the parameters from a file.
    pub fn load_file(&mut self, path: impl AsRef<Path>) -> Result<(), NnError> {
        self.load_safetensors(&read_file(path.as_ref())?)
    }
}

/// A policy's share of a learning step on another thread: a workspace and a gradient buffer of
/// its own, the parameters borrowed from the [`Policy`] at every call (so it always uses the
/// current weights). Made by [`Policy::replica`]; its gradients join the policy's with
/// [`Policy::add_grads_from`]. See [`crate::split`] for how a learner splits a batch.
///
/// Sequences of a batch are independent, so passes over disjoint sub-batches whose gradients are
/// then summed give the gradient of the whole batch (up to the order of the float sums, which is
/// fixed by the split and the order of [`Policy::add_grads_from`]: the result does not depend on
/// timing).
#[derive(Clone, Debug)]
pub struct PolicyReplica<F> {
    config: NetConfig,
    ws: PolicyWs<F>,
    grads: Vec<F>,
}

impl<F: Float> PolicyReplica<F> {
    fn check(&self, policy: &Policy<F>) {
        assert_eq!(
            self.config, policy.net.config,
            "policy replica used with a policy of other sizes"
        );
    }

    /// [`Policy::forward`] with `policy`'s parameters, into this replica's workspace.
    pub fn forward(
        &mut self,
        policy: &Policy<F>,
        obs: &[F],
        t: usize,
        b: usize,
        lengths: &[usize],
    ) -> &[F] {
        self.check(policy);
        policy
            .net
            .forward(policy.store.values(), &mut self.ws, obs, t, b, lengths);
        self.ws.mu(self.config.act_dim)
    }

    /// μ of this replica's last forward pass.
    pub fn mu(&self) -> &[F] {
        self.ws.mu(self.config.act_dim)
    }

    /// [`Policy::backward`] of this replica's last forward, with `policy`'s parameters: adds
    /// ∂L/∂θ into this replica's gradients ([`PolicyReplica::grads`]).
    ///
    /// # Panics
    /// Without a preceding [`PolicyReplica::forward`], or if `d_mu` has the wrong length.
    pub fn backward(&mut self, policy: &Policy<F>, d_mu: &[F]) {
        self.check(policy);
        policy
            .net
            .backward(policy.store.values(), &mut self.grads, &mut self.ws, d_mu);
    }

    /// Gradients accumulated by [`PolicyReplica::backward`], flat in the policy's layout.
    pub fn grads(&self) -> &[F] {
        &self.grads
    }
    /// Sets this replica's gradients to zero (before its backward pass).
    pub fn zero_grad(&mut self) {
        self.grads.fill(F::ZERO);
    }
}

/// The recurrent state of a [`Policy`] acting in `n` environments, one step at a time
/// ([`Policy::step`]): h and c per environment, and the scratch a step needs (allocated here,
/// once). It holds no parameters; every step reads the policy's current ones.
#[derive(Clone, Debug)]
pub struct PolicyState<F> {
    config: NetConfig,
    n: usize,
    carry: LstmCarry<F>,
    a1: Vec<F>,
    a2: Vec<F>,
    packed: PackedB<F>,
}

impl<F: Float> PolicyState<F> {
    /// A state for a policy of sizes `config` in `n` environments, all at their start.
    pub fn new(config: NetConfig, n: usize) -> Self {
        let w = config.widths;
        let mut packed = PackedB::default();
        for (k, m) in [
            (config.obs_dim, w.fc),
            (w.fc, 4 * w.lstm),
            (w.lstm, 4 * w.lstm),
            (w.lstm, w.head),
            (w.head, config.act_dim),
        ] {
            packed.reserve(k, m);
        }
        Self {
            config,
            n,
            carry: LstmCarry::new(n, w.lstm),
            a1: vec![F::ZERO; n * w.fc],
            a2: vec![F::ZERO; n * w.head],
            packed,
        }
    }

    /// Number of environments.
    pub fn envs(&self) -> usize {
        self.n
    }
    /// Puts environment `i` back at the start of an episode (h₋₁ = c₋₁ = 0).
    ///
    /// # Panics
    /// If `i ≥ envs()`.
    pub fn reset(&mut self, i: usize) {
        assert!(i < self.n, "policy state: environment {i} of {}", self.n);
        self.carry.reset(i);
    }
    /// Puts every environment back at the start.
    pub fn reset_all(&mut self) {
        self.carry.reset_all();
    }
    /// Hidden state h of environment `i` after its last step.
    pub fn hidden(&self, i: usize) -> &[F] {
        self.carry.h_row(i)
    }
    /// Cell state c of environment `i` after its last step.
    pub fn cell(&self, i: usize) -> &[F] {
        self.carry.c_row(i)
    }
}

// ---------------------------------------------------------------------------------------------
// SRDN

#[derive(Clone, Debug, Default)]
struct SrdnWs<F> {
    t: usize,
    b: usize,
    k: usize,
    ready: bool,
    plan: PackPlan,
    obs: Vec<F>,
    acts: Vec<F>,
    a1: Vec<F>,
    lstm: LstmState<F>,
    vp: Vec<F>,
    ah: Vec<F>,
    advp: Vec<F>,
    qp: Vec<F>,
    v: Vec<F>,
    adv: Vec<F>,
    q: Vec<F>,
    wa_t: Vec<F>,
    pre: Vec<F>,
    dv: Vec<F>,
    dq: Vec<F>,
    dah: Vec<F>,
    dh: Vec<F>,
    da1: Vec<F>,
    dwa_t: Vec<F>,
}

impl<F: Float> SrdnWs<F> {
    fn output(&self) -> SrdnOutput<'_, F> {
        let n = self.t * self.b;
        SrdnOutput {
            v: &self.v[..n],
            q: &self.q[..n],
            adv: &self.adv[..n * self.k],
        }
    }
}

/// What the SRDN computes for every step: `[t, b]` values and Q̃, `[t, b, k]` advantages.
#[derive(Clone, Copy, Debug)]
pub struct SrdnOutput<'a, F> {
    /// V(X_t), `[t, b]`.
    pub v: &'a [F],
    /// Q̃(X_t, a₀) = V + A(a₀) − mean_{k≥1} A(a_k), `[t, b]`.
    pub q: &'a [F],
    /// A(X_t, a_k) for each of the k actions, `[t, b, k]`.
    pub adv: &'a [F],
}

/// Where the SRDN's layers sit in its flat parameter buffer; the passes, on any parameters and
/// any workspace (the network's own or an [`SrdnReplica`]'s).
#[derive(Clone, Debug)]
struct SrdnLayers {
    config: NetConfig,
    fc1: Dense,
    lstm: Lstm,
    v: Dense,
    adv_h: Dense,
    adv_a: Dense,
    adv_o: Dense,
}

impl SrdnLayers {
    #[allow(clippy::too_many_arguments)]
    fn run<F: Float>(
        &self,
        p: &[F],
        ws: &mut SrdnWs<F>,
        obs: &[F],
        acts: &[F],
        t: usize,
        b: usize,
        k: usize,
        lengths: &[usize],
    ) {
        let c = self.config;
        let w = c.widths;
        let (ad, hd) = (c.act_dim, w.head);
        assert!(
            k >= 2,
            "srdn: k = {k} actions per step, needs the taken one and at least one sample"
        );
        assert_eq!(
            obs.len(),
            t * b * c.obs_dim,
            "srdn: obs has {} values for [{t}, {b}, {}]",
            obs.len(),
            c.obs_dim
        );
        assert_eq!(
            acts.len(),
            t * b * k * ad,
            "srdn: acts has {} values for [{t}, {b}, {k}, {ad}]",
            acts.len()
        );
        assert_eq!(
            lengths.len(),
            b,
            "srdn: {} lengths for a batch of {b}",
            lengths.len()
        );
        ws.t = t;
        ws.b = b;
        ws.k = k;
        ws.ready = false;
        ws.plan.plan(lengths, t);
        let n = ws.plan.rows();
        ensure(&mut ws.obs, n * c.obs_dim);
        ensure(&mut ws.acts, n * k * ad);
        ensure(&mut ws.a1, n * w.fc);
        ensure(&mut ws.vp, n);
        ensure(&mut ws.ah, n * hd);
        ensure(&mut ws.advp, n * k);
        ensure(&mut ws.qp, n);
        ensure(&mut ws.v, t * b);
        ensure(&mut ws.q, t * b);
        ensure(&mut ws.adv, t * b * k);
        ensure(&mut ws.wa_t, ad * hd);
        ensure(&mut ws.pre, k * hd);
        ws.plan.gather(obs, c.obs_dim, &mut ws.obs);
        ws.plan.gather(acts, k * ad, &mut ws.acts);
        self.fc1.forward_relu(p, &ws.obs, n, &mut ws.a1);
        self.lstm.forward(p, &ws.a1, &ws.plan, &mut ws.lstm);
        let h = ws.lstm.output();
        self.v.forward(p, h, n, &mut ws.vp);
        self.adv_h.forward(p, h, n, &mut ws.ah);
        // W_a stored [hd, ad]; keep it transposed [ad, hd] so the kernels run along hd.
        let wa = &p[self.adv_a.weight_range()];
        for a in 0..ad {
            for j in 0..hd {
                ws.wa_t[a * hd + j] = wa[j * ad + a];
            }
        }
        let wo = &p[self.adv_o.weight_range()];
        let bo = p[self.adv_o.bias_range().expect("adv_o has a bias").start];
        adv_forward(
            hd,
            ad,
            k,
            &ws.ah[..n * hd],
            &ws.acts[..n * k * ad],
            &ws.wa_t[..ad * hd],
            wo,
            bo,
            &mut ws.pre[..k * hd],
            &mut ws.advp[..n * k],
        );
        let inv = F::ONE / F::from_f64((k - 1) as f64);
        for ((q, &v), a) in ws.qp[..n]
            .iter_mut()
            .zip(&ws.vp[..n])
            .zip(ws.advp[..n * k].chunks_exact(k))
        {
            let mut s = F::ZERO;
            for &x in &a[1..] {
                s += x;
            }
            *q = v + a[0] - s * inv;
        }
        ws.plan.scatter(&ws.vp, 1, &mut ws.v);
        ws.plan.scatter(&ws.qp, 1, &mut ws.q);
        ws.plan.scatter(&ws.advp, k, &mut ws.adv);
    }

    fn backward<F: Float>(&self, p: &[F], g: &mut [F], ws: &mut SrdnWs<F>, d_v: &[F], d_q: &[F]) {
        let c = self.config;
        let w = c.widths;
        assert!(
            ws.ready,
            "srdn: backward without forward (forward_no_grad keeps nothing)"
        );
        let (t, b, k) = (ws.t, ws.b, ws.k);
        let (ad, hd) = (c.act_dim, w.head);
        assert_eq!(
            d_v.len(),
            t * b,
            "srdn: d_v has {} values for [{t}, {b}]",
            d_v.len()
        );
        assert_eq!(
            d_q.len(),
            t * b,
            "srdn: d_q has {} values for [{t}, {b}]",
            d_q.len()
        );
        let n = ws.plan.rows();
        ensure(&mut ws.dv, n);
        ensure(&mut ws.dq, n);
        ensure(&mut ws.dah, n * hd);
        ensure(&mut ws.dh, n * w.lstm);
        ensure(&mut ws.da1, n * w.fc);
        ensure(&mut ws.dwa_t, ad * hd);
        ws.plan.gather(d_q, 1, &mut ws.dq);
        ws.plan.gather(d_v, 1, &mut ws.dv);
        // Q̃ = V + ...: V receives ∂L/∂Q̃ too.
        for (dv, &dq) in ws.dv[..n].iter_mut().zip(&ws.dq[..n]) {
            *dv += dq;
        }

        // Advantage head: from ∂L/∂A_k (k = 0: d_q, k ≥ 1: −d_q/(k−1)) to ∂L/∂(W_h·h + b_h).
        ws.dwa_t[..ad * hd].fill(F::ZERO);
        let wo = &p[self.adv_o.weight_range()];
        let bo_r = self.adv_o.bias_range().expect("adv_o has a bias");
        let mut dbo = [F::ZERO];
        adv_backward(
            hd,
            ad,
            k,
            &ws.ah[..n * hd],
            &ws.acts[..n * k * ad],
            &ws.wa_t[..ad * hd],
            wo,
            &ws.dq[..n],
            &mut ws.pre[..k * hd],
            &mut ws.dah[..n * hd],
            &mut ws.dwa_t[..ad * hd],
            &mut g[self.adv_o.weight_range()],
            &mut dbo,
        );
        g[bo_r.start] += dbo[0];
        let gwa = &mut g[self.adv_a.weight_range()];
        for a in 0..ad {
            for j in 0..hd {
                gwa[j * ad + a] += ws.dwa_t[a * hd + j];
            }
        }

        let h = ws.lstm.output();
        self.v.backward(p, g, h, &ws.dv, n, Some(&mut ws.dh), false);
        self.adv_h
            .backward(p, g, h, &ws.dah, n, Some(&mut ws.dh), true);
        self.lstm.backward(
            p,
            g,
            &ws.a1,
            &ws.dh,
            &ws.plan,
            &mut ws.lstm,
            Some(&mut ws.da1),
            false,
        );
        relu_backward_inplace(&mut ws.da1[..n * w.fc], &ws.a1[..n * w.fc]);
        self.fc1.backward(p, g, &ws.obs, &ws.da1, n, None, false);
    }
}

/// The stochastic dueling network: value V and advantage A on a shared LSTM trunk.
#[derive(Clone, Debug)]
pub struct Srdn<F> {
    store: ParamStore<F>,
    net: SrdnLayers,
    ws: SrdnWs<F>,
}

impl<F: Float> Srdn<F> {
    /// An SRDN initialised like PyTorch (uniform ±1/√fan_in) from `rng`.
    pub fn new<R: rand::Rng + ?Sized>(config: NetConfig, rng: &mut R) -> Self {
        let mut s = Self::zeroed(config);
        let p = s.store.values_mut();
        let n = &s.net;
        n.fc1.init(p, rng);
        n.lstm.init(p, rng);
        n.v.init(p, rng);
        n.adv_h.init(p, rng);
        n.adv_a.init(p, rng);
        n.adv_o.init(p, rng);
        s
    }

    /// An SRDN with all parameters zero (to be loaded).
    pub fn zeroed(config: NetConfig) -> Self {
        let w = config.widths;
        let mut l = ParamLayout::new();
        let fc1 = Dense::new(&mut l, "fc1", config.obs_dim, w.fc, true);
        let lstm = Lstm::new(&mut l, "lstm", w.fc, w.lstm);
        let v = Dense::new(&mut l, "v", w.lstm, 1, true);
        let adv_h = Dense::new(&mut l, "adv_h", w.lstm, w.head, true);
        let adv_a = Dense::new(&mut l, "adv_a", config.act_dim, w.head, false);
        let adv_o = Dense::new(&mut l, "adv_o", w.head, 1, true);
        Self {
            store: ParamStore::zeros(l),
            net: SrdnLayers {
                config,
                fc1,
                lstm,
                v,
                adv_h,
                adv_a,
                adv_o,
            },
            ws: SrdnWs::default(),
        }
    }

    /// The sizes.
    pub fn config(&self) -> &NetConfig {
        &self.net.config
    }
    /// Parameters and gradients.
    pub fn params(&self) -> &ParamStore<F> {
        &self.store
    }
    /// Parameters and gradients, writable (for the optimiser).
    pub fn params_mut(&mut self) -> &mut ParamStore<F> {
        &mut self.store
    }

    /// Forward pass. `obs` `[t, b, obs_dim]`; `acts` `[t, b, k, act_dim]`: for every step, the
    /// taken action first, then the `k − 1 ≥ 1` sampled ones; `lengths[i]` valid steps of
    /// sequence `i`. Outputs are zero at padded steps. Keeps what [`Srdn::backward`] needs.
    pub fn forward(
        &mut self,
        obs: &[F],
        acts: &[F],
        t: usize,
        b: usize,
        k: usize,
        lengths: &[usize],
    ) -> SrdnOutput<'_, F> {
        self.net.run(
            self.store.values(),
            &mut self.ws,
            obs,
            acts,
            t,
            b,
            k,
            lengths,
        );
        self.ws.ready = true;
        self.ws.output()
    }

    /// The same outputs as [`Srdn::forward`], for a network that will not be differentiated
    /// (the target network): a later `backward` panics.
    pub fn forward_no_grad(
        &mut self,
        obs: &[F],
        acts: &[F],
        t: usize,
        b: usize,
        k: usize,
        lengths: &[usize],
    ) -> SrdnOutput<'_, F> {
        self.net.run(
            self.store.values(),
            &mut self.ws,
            obs,
            acts,
            t,
            b,
            k,
            lengths,
        );
        self.ws.output()
    }

    /// The outputs of the last forward pass.
    pub fn output(&self) -> SrdnOutput<'_, F> {
        self.ws.output()
    }

    /// Backward pass of the last [`Srdn::forward`]: `d_v` and `d_q` `[t, b]` are ∂L/∂V and
    /// ∂L/∂Q̃ (values at padded steps are ignored). The actions get no gradient. Adds ∂L/∂θ_v
    /// into the gradients (see [`ParamStore::zero_grad`]).
    ///
    /// # Panics
    /// Without a preceding [`Srdn::forward`] (a [`Srdn::forward_no_grad`] does not count), or on
    /// wrong lengths.
    pub fn backward(&mut self, d_v: &[F], d_q: &[F]) {
        let (p, g) = self.store.split_mut();
        self.net.backward(p, g, &mut self.ws, d_v, d_q);
    }

    /// An [`SrdnReplica`] of this network (or of any SRDN of the same sizes, such as its target
    /// network): its own workspace and gradient buffer, for a share of the batch on another
    /// thread (see [`crate::split`]).
    pub fn replica(&self) -> SrdnReplica<F> {
        SrdnReplica {
            config: self.net.config,
            ws: SrdnWs::default(),
            grads: vec![F::ZERO; self.store.len()],
        }
    }

    /// Adds a replica's gradients into this network's ([`ParamStore::grads`]).
    ///
    /// # Panics
    /// If the replica was made for a network of other sizes.
    pub fn add_grads_from(&mut self, replica: &SrdnReplica<F>) {
        assert_eq!(
            replica.config, self.net.config,
            "srdn: replica of a network of other sizes"
        );
        self.store.add_grads(&replica.grads);
    }

    /// Soft target update `self ← β·self + (1−β)·online`.
    pub fn soft_update_from(&mut self, online: &Self, beta: F) -> Result<(), NnError> {
        self.store.soft_update_from(&online.store, beta)
    }

    /// Parameters as safetensors bytes (metadata: the sizes).
    pub fn to_safetensors(&self) -> Result<Vec<u8>, NnError> {
        self.store.to_safetensors(self.net.config.metadata("srdn"))
    }
    /// Loads parameters from safetensors bytes (strict, see [`crate::io`]).
    pub fn load_safetensors(&mut self, bytes: &[u8]) -> Result<(), NnError> {
        self.store.load_safetensors(bytes).map(|_| ())
    }
    /// Saves the parameters to a file, atomically.
    pub fn save_file(&self, path: impl AsRef<Path>) -> Result<(), NnError> {
        crate::io::write_atomic(path.as_ref(), &self.to_safetensors()?)
    }
    /// Loads the parameters from a file.
    pub fn load_file(&mut self, path: impl AsRef<Path>) -> Result<(), NnError> {
        self.load_safetensors(&read_file(path.as_ref())?)
    }
}

/// An SRDN's share of a learning step on another thread: a workspace and a gradient buffer of
/// its own, the parameters borrowed from the [`Srdn`] at every call. Made by [`Srdn::replica`];
/// one replica can serve the online network ([`SrdnReplica::forward`] then
/// [`SrdnReplica::backward`]) and another the target network
/// ([`SrdnReplica::forward_no_grad`]). Gradients join the network's with
/// [`Srdn::add_grads_from`]; see [`PolicyReplica`] on exactness and determinism, and
/// [`crate::split`] for the pattern.
#[derive(Clone, Debug)]
pub struct SrdnReplica<F> {
    config: NetConfig,
    ws: SrdnWs<F>,
    grads: Vec<F>,
}

impl<F: Float> SrdnReplica<F> {
    fn check(&self, net: &Srdn<F>) {
        assert_eq!(
            self.config, net.net.config,
            "srdn replica used with a network of other sizes"
        );
    }

    /// [`Srdn::forward`] with `net`'s parameters, into this replica's workspace.
    #[allow(clippy::too_many_arguments)]
    pub fn forward(
        &mut self,
        net: &Srdn<F>,
        obs: &[F],
        acts: &[F],
        t: usize,
        b: usize,
        k: usize,
        lengths: &[usize],
    ) -> SrdnOutput<'_, F> {
        self.check(net);
        net.net.run(
            net.store.values(),
            &mut self.ws,
            obs,
            acts,
            t,
            b,
            k,
            lengths,
        );
        self.ws.ready = true;
        self.ws.output()
    }

    /// [`Srdn::forward_no_grad`] with `net`'s parameters (a later backward panics).
    #[allow(clippy::too_many_arguments)]
    pub fn forward_no_grad(
        &mut self,
        net: &Srdn<F>,
        obs: &[F],
        acts: &[F],
        t: usize,
        b: usize,
        k: usize,
        lengths: &[usize],
    ) -> SrdnOutput<'_, F> {
        self.check(net);
        net.net.run(
            net.store.values(),
            &mut self.ws,
            obs,
            acts,
            t,
            b,
            k,
            lengths,
        );
        self.ws.output()
    }

    /// The outputs of this replica's last forward pass.
    pub fn output(&self) -> SrdnOutput<'_, F> {
        self.ws.output()
    }

    /// [`Srdn::backward`] of this replica's last [`SrdnReplica::forward`], with `net`'s
    /// parameters: adds ∂L/∂θ_v into this replica's gradients ([`SrdnReplica::grads`]).
    ///
    /// # Panics
    /// Without a preceding [`SrdnReplica::forward`], or on wrong lengths.
    pub fn backward(&mut self, net: &Srdn<F>, d_v: &[F], d_q: &[F]) {
        self.check(net);
        net.net
            .backward(net.store.values(), &mut self.grads, &mut self.ws, d_v, d_q);
    }

    /// Gradients accumulated by [`SrdnReplica::backward`], flat in the network's layout.
    pub fn grads(&self) -> &[F] {
        &self.grads
    }
    /// Sets this replica's gradients to zero (before its backward pass).
    pub fn zero_grad(&mut self) {
        self.grads.fill(F::ZERO);
    }
}

/// Lanes of the partial sums in the advantage dot products (fixed, so results do not depend
/// on the instruction set).
const L: usize = 16;

/// `y += a·x`.
#[inline(always)]
fn axpy<F: Float>(y: &mut [F], a: F, x: &[F]) {
    for (y, &x) in y.iter_mut().zip(x) {
        *y += a * x;
    }
}

/// `Σ_j relu(x[j])·w[j]`, summed in `L` interleaved lanes then pairwise.
#[inline(always)]
fn relu_dot<F: Float>(x: &[F], w: &[F]) -> F {
    let mut acc = [F::ZERO; L];
    let (xc, wc) = (x.chunks_exact(L), w.chunks_exact(L));
    let (xr, wr) = (xc.remainder(), wc.remainder());
    for (xs, ws) in xc.zip(wc) {
        let (xs, ws): (&[F; L], &[F; L]) = (xs.try_into().expect("L"), ws.try_into().expect("L"));
        for l in 0..L {
            acc[l] += xs[l].relu() * ws[l];
        }
    }
    for (l, (&x, &w)) in xr.iter().zip(wr).enumerate() {
        acc[l] += x.relu() * w;
    }
    tree_sum(acc)
}

/// `pre[k, :] = ah_r + Σ_a u[k, a]·W_aᵀ[a, :]` for the `k` actions of one row.
#[inline(always)]
fn adv_pre<F: Float>(hd: usize, ad: usize, ahr: &[F], u: &[F], wa_t: &[F], pre: &mut [F]) {
    for (pk, uk) in pre.chunks_exact_mut(hd).zip(u.chunks_exact(ad)) {
        pk.copy_from_slice(ahr);
        for (a, &ua) in uk.iter().enumerate() {
            axpy(pk, ua, &wa_t[a * hd..(a + 1) * hd]);
        }
    }
}

simd_kernel! {
/// `adv[r, k] = b_o + Σ_j w_o[j]·relu(ah[r, j] + Σ_a u[r, k, a]·W_a[j, a])`; `pre` is `[k, hd]`
/// scratch. Any sizes.
fn adv_forward_any<F: Float>(hd: usize, ad: usize, k: usize, ah: &[F], acts: &[F], wa_t: &[F], wo: &[F], bo: F, pre: &mut [F], adv: &mut [F]) {
    let wo = &wo[..hd];
    for ((ahr, u), out) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * ad)).zip(adv.chunks_exact_mut(k)) {
        adv_pre(hd, ad, ahr, u, wa_t, pre);
        for (o, pk) in out.iter_mut().zip(pre.chunks_exact(hd)) {
            *o = bo + relu_dot(pk, wo);
        }
    }
}
}

/// ∂/∂pre for one action: `gw += g·relu(pre)`, `pre ← g·w_o·[pre > 0]`, `dah += pre`.
#[inline(always)]
fn adv_row_backward<F: Float>(g: F, wo: &[F], pre: &mut [F], gw: &mut [F], dah: &mut [F]) {
    let n = pre.len();
    let (wo, gw, dah) = (&wo[..n], &mut gw[..n], &mut dah[..n]);
    for j in 0..n {
        let x = pre[j];
        gw[j] += g * x.relu();
        let d = if x > F::ZERO { g * wo[j] } else { F::ZERO };
        pre[j] = d;
        dah[j] += d;
    }
}

simd_kernel! {
/// Backward of [`adv_forward`] with ∂L/∂A = (dq, −dq/(k−1), ...): writes `dah`, adds into
/// `dwa_t` (`[ad, hd]`), `gwo` and `dbo[0]`. Rows with dq = 0 are skipped. Any sizes.
fn adv_backward_any<F: Float>(
    hd: usize,
    ad: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    dq: &[F],
    pre: &mut [F],
    dah: &mut [F],
    dwa_t: &mut [F],
    gwo: &mut [F],
    dbo: &mut [F],
) {
    let neg_inv = -F::ONE / F::from_f64((k - 1) as f64);
    for (((ahr, u), dahr), &dqr) in ah.chunks_exact(hd).zip(acts.chunks_exact(k * ad)).zip(dah.chunks_exact_mut(hd)).zip(dq) {
        dahr.fill(F::ZERO);
        if dqr == F::ZERO {
            continue;
        }
        adv_pre(hd, ad, ahr, u, wa_t, pre);
        for (kk, pk) in pre.chunks_exact_mut(hd).enumerate() {
            let g = if kk == 0 { dqr } else { dqr * neg_inv };
            dbo[0] += g;
            adv_row_backward(g, wo, pk, gwo, dahr);
        }
        for (a, dw) in dwa_t.chunks_exact_mut(hd).enumerate() {
            for (pk, uk) in pre.chunks_exact(hd).zip(u.chunks_exact(ad)) {
                axpy(dw, uk[a], pk);
            }
        }
    }
}
}

/// [`adv_forward_any`], or for `hd` a multiple of [`L`] and `ad ≤ 8` a kernel specialised for
/// the action size: [`adv_forward_fast`] (one action at a time, partial sums in registers) or
/// [`adv_forward_part`] (one column block at a time for all actions).
#[allow(clippy::too_many_arguments)]
fn adv_forward<F: Float>(
    hd: usize,
    ad: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    bo: F,
    pre: &mut [F],
    adv: &mut [F],
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match ad {
                // Measured (f32, AVX-512): one action at a time is faster for small action
                // sizes, all actions per column block for larger ones.
                $($n if hd % L == 0 && $n <= 4 => adv_forward_fast::<F, $n>(hd, k, ah, acts, wa_t, wo, bo, pre, adv),)*
                $($n if hd % L == 0 => adv_forward_part::<F, $n>(hd, k, ah, acts, wa_t, wo, bo, pre, adv),)*
                _ => adv_forward_any(hd, ad, k, ah, acts, wa_t, wo, bo, pre, adv),
            }
        };
    }
    go!(1 2 3 4 5 6 7 8)
}

/// [`adv_backward_any`], or its fast version (see [`adv_forward`]).
#[allow(clippy::too_many_arguments)]
fn adv_backward<F: Float>(
    hd: usize,
    ad: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    dq: &[F],
    pre: &mut [F],
    dah: &mut [F],
    dwa_t: &mut [F],
    gwo: &mut [F],
    dbo: &mut [F],
) {
    macro_rules! go {
        ($($n:literal)*) => {
            match ad {
                $($n if hd % L == 0 => adv_backward_fast::<F, $n>(hd, k, ah, acts, wa_t, wo, dq, dah, dwa_t, gwo, dbo),)*
                _ => adv_backward_any(hd, ad, k, ah, acts, wa_t, wo, dq, pre, dah, dwa_t, gwo, dbo),
            }
        };
    }
    go!(1 2 3 4 5 6 7 8)
}

#[inline(always)]
fn lanes<F: Float>(x: &[F], at: usize) -> [F; L] {
    let s = &x[at..at + L];
    std::array::from_fn(|l| s[l])
}

#[inline(always)]
fn tree_sum<F: Float>(mut acc: [F; L]) -> F {
    let mut width = L / 2;
    while width > 0 {
        for l in 0..width {
            acc[l] += acc[l + width];
        }
        width /= 2;
    }
    acc[0]
}

/// See [`adv_forward`]: the actions outside, the column blocks inside.
#[allow(clippy::too_many_arguments)]
fn adv_forward_fast<F: Float, const AD: usize>(
    hd: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    bo: F,
    _scratch: &mut [F],
    adv: &mut [F],
) {
    crate::float::dispatch(
        #[inline(always)]
        || {
            for ((ahr, u), out) in ah
                .chunks_exact(hd)
                .zip(acts.chunks_exact(k * AD))
                .zip(adv.chunks_exact_mut(k))
            {
                for (o, uk) in out.iter_mut().zip(u.chunks_exact(AD)) {
                    let uk: [F; AD] = std::array::from_fn(|a| uk[a]);
                    // The chunk loop carries `acc`, so the compiler vectorises along the lanes.
                    let mut acc = [F::ZERO; L];
                    for base in (0..hd).step_by(L) {
                        let mut x = lanes(ahr, base);
                        for (a, &ua) in uk.iter().enumerate() {
                            let w = lanes(wa_t, a * hd + base);
                            for l in 0..L {
                                x[l] = ua.mul_add(w[l], x[l]);
                            }
                        }
                        let wo_c = lanes(wo, base);
                        for l in 0..L {
                            acc[l] = x[l].relu().mul_add(wo_c[l], acc[l]);
                        }
                    }
                    *o = bo + tree_sum(acc);
                }
            }
        },
    )
}

#[allow(clippy::too_many_arguments)]
fn adv_backward_fast<F: Float, const AD: usize>(
    hd: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    dq: &[F],
    dah: &mut [F],
    dwa_t: &mut [F],
    gwo: &mut [F],
    dbo: &mut [F],
) {
    let neg_inv = -F::ONE / F::from_f64((k - 1) as f64);
    crate::float::dispatch(
        #[inline(always)]
        || {
            for (((ahr, u), dahr), &dqr) in ah
                .chunks_exact(hd)
                .zip(acts.chunks_exact(k * AD))
                .zip(dah.chunks_exact_mut(hd))
                .zip(dq)
            {
                if dqr == F::ZERO {
                    dahr.fill(F::ZERO);
                    continue;
                }
                dbo[0] += dqr + F::from_f64((k - 1) as f64) * (dqr * neg_inv);
                for base in (0..hd).step_by(L) {
                    let a0 = lanes(ahr, base);
                    let w: [[F; L]; AD] = std::array::from_fn(|a| lanes(wa_t, a * hd + base));
                    let wo_c = lanes(wo, base);
                    let mut gw = [F::ZERO; L];
                    let mut da = [F::ZERO; L];
                    let mut dw = [[F::ZERO; L]; AD];
                    for (kk, uk) in u.chunks_exact(AD).enumerate() {
                        let g = if kk == 0 { dqr } else { dqr * neg_inv };
                        let uk: [F; AD] = std::array::from_fn(|a| uk[a]);
                        for l in 0..L {
                            let mut x = a0[l];
                            for a in 0..AD {
                                x = uk[a].mul_add(w[a][l], x);
                            }
                            gw[l] = g.mul_add(x.relu(), gw[l]);
                            let d = if x > F::ZERO { g * wo_c[l] } else { F::ZERO };
                            da[l] += d;
                            for a in 0..AD {
                                dw[a][l] = d.mul_add(uk[a], dw[a][l]);
                            }
                        }
                    }
                    let dst = &mut dahr[base..base + L];
                    dst.copy_from_slice(&da);
                    for (d, v) in gwo[base..base + L].iter_mut().zip(gw) {
                        *d += v;
                    }
                    for (a, dwa) in dw.iter().enumerate() {
                        for (d, &v) in dwa_t[a * hd + base..a * hd + base + L].iter_mut().zip(dwa) {
                            *d += v;
                        }
                    }
                }
            }
        },
    )
}

/// See [`adv_forward`]: column blocks outside, the actions inside, partial sums in `part`
/// (`[k, L]` scratch).
#[allow(clippy::too_many_arguments)]
fn adv_forward_part<F: Float, const AD: usize>(
    hd: usize,
    k: usize,
    ah: &[F],
    acts: &[F],
    wa_t: &[F],
    wo: &[F],
    bo: F,
    part: &mut [F],
    adv: &mut [F],
) {
    crate::float::dispatch(
        #[inline(always)]
        || {
            let part = &mut part[..k * L];
            for ((ahr, u), out) in ah
                .chunks_exact(hd)
                .zip(acts.chunks_exact(k * AD))
                .zip(adv.chunks_exact_mut(k))
            {
                part.fill(F::ZERO);
                for base in (0..hd).step_by(L) {
                    let a0 = lanes(ahr, base);
                    let w: [[F; L]; AD] = std::array::from_fn(|a| lanes(wa_t, a * hd + base));
                    let wo_c = lanes(wo, base);
                    for (uk, pk) in u.chunks_exact(AD).zip(part.chunks_exact_mut(L)) {
                        let uk: [F; AD] = std::array::from_fn(|a| uk[a]);
                        let pk: &mut [F; L] = pk.try_into().expect("L");
                        for l in 0..L {
                            let mut x = a0[l];
                            for a in 0..AD {
                                x = uk[a].mul_add(w[a][l], x);
                            }
                            pk[l] = x.relu().mul_add(wo_c[l], pk[l]);
                        }
                    }
                }
                for (o, pk) in out.iter_mut().zip(part.chunks_exact(L)) {
                    *o = bo + tree_sum(lanes(pk, 0));
                }
            }
        },
    )
}
