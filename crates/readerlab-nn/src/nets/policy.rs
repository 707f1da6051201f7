//! READER's policy (docs/algorithm.md, Networks): obs → FC(fc, relu) → LSTM(lstm) → FC(head,
//! relu) → linear mean μ, over padded batches, replicas for threads, and step by step.

use crate::dense::{Dense, relu_backward_inplace};
use crate::float::Float;
use crate::lstm::{Lstm, LstmCarry, LstmState, ensure};
use crate::pack::PackPlan;
use crate::params::{ParamLayout, ParamStore};
use crate::recurrent::PackedB;

use super::{NetConfig, Network};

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
    fn forward<F: Float>(&self, p: &[F], ws: &mut PolicyWs<F>, obs: &[F], t: usize, b: usize, lengths: &[usize]) {
        let c = self.config;
        let w = c.widths;
        assert_eq!(obs.len(), t * b * c.obs_dim, "policy: obs has {} values for [{t}, {b}, {}]", obs.len(), c.obs_dim);
        assert_eq!(lengths.len(), b, "policy: {} lengths for a batch of {b}", lengths.len());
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
        assert_eq!(d_mu.len(), t * b * c.act_dim, "policy: d_mu has {} values for [{t}, {b}, {}]", d_mu.len(), c.act_dim);
        let n = ws.plan.rows();
        ensure(&mut ws.dmu, n * c.act_dim);
        ensure(&mut ws.da2, n * w.head);
        ensure(&mut ws.dh, n * w.lstm);
        ensure(&mut ws.da1, n * w.fc);
        ws.plan.gather(d_mu, c.act_dim, &mut ws.dmu);
        self.out.backward(p, g, &ws.a2, &ws.dmu, n, Some(&mut ws.da2), false);
        relu_backward_inplace(&mut ws.da2[..n * w.head], &ws.a2[..n * w.head]);
        self.fc2.backward(p, g, ws.lstm.output(), &ws.da2, n, Some(&mut ws.dh), false);
        self.lstm.backward(p, g, &ws.a1, &ws.dh, &ws.plan, &mut ws.lstm, Some(&mut ws.da1), false);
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
        Self { store: ParamStore::zeros(l), net: PolicyLayers { config, fc1, lstm, fc2, out }, ws: PolicyWs::default() }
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
        self.net.forward(self.store.values(), &mut self.ws, obs, t, b, lengths);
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
        PolicyReplica { config: self.net.config, ws: PolicyWs::default(), grads: vec![F::ZERO; self.store.len()] }
    }

    /// Adds a replica's gradients into this policy's ([`ParamStore::grads`]).
    ///
    /// # Panics
    /// If the replica was made for a policy of other sizes.
    pub fn add_grads_from(&mut self, replica: &PolicyReplica<F>) {
        assert_eq!(replica.config, self.net.config, "policy: replica of a policy of other sizes");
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
        assert_eq!(state.config, c, "policy step: state made for a policy of other sizes");
        let n = state.n;
        assert_eq!(obs.len(), n * c.obs_dim, "policy step: obs has {} values for [{n}, {}]", obs.len(), c.obs_dim);
        assert_eq!(mu.len(), n * c.act_dim, "policy step: mu has {} values for [{n}, {}]", mu.len(), c.act_dim);
        let p = self.store.values();
        let st = state;
        self.net.fc1.forward_packed(p, obs, n, &mut st.a1, true, &mut st.packed);
        self.net.lstm.step(p, &st.a1[..n * w.fc], &mut st.carry, &mut st.packed);
        self.net.fc2.forward_packed(p, st.carry.h(), n, &mut st.a2, true, &mut st.packed);
        self.net.out.forward_packed(p, &st.a2, n, mu, false, &mut st.packed);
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
        assert_eq!(self.config, policy.net.config, "policy replica used with a policy of other sizes");
    }

    /// [`Policy::forward`] with `policy`'s parameters, into this replica's workspace.
    pub fn forward(&mut self, policy: &Policy<F>, obs: &[F], t: usize, b: usize, lengths: &[usize]) -> &[F] {
        self.check(policy);
        policy.net.forward(policy.store.values(), &mut self.ws, obs, t, b, lengths);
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
        policy.net.backward(policy.store.values(), &mut self.grads, &mut self.ws, d_mu);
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
        for (k, m) in [(config.obs_dim, w.fc), (w.fc, 4 * w.lstm), (w.lstm, 4 * w.lstm), (w.lstm, w.head), (w.head, config.act_dim)] {
            packed.reserve(k, m);
        }
        Self { config, n, carry: LstmCarry::new(n, w.lstm), a1: vec![F::ZERO; n * w.fc], a2: vec![F::ZERO; n * w.head], packed }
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

impl<F: Float> Network<F> for Policy<F> {
    const KIND: &'static str = "policy";

    fn net_config(&self) -> &NetConfig {
        &self.net.config
    }

    fn store(&self) -> &ParamStore<F> {
        &self.store
    }

    fn store_mut(&mut self) -> &mut ParamStore<F> {
        &mut self.store
    }
}
