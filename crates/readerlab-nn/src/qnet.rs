//! RDPGfD's recurrent critic `Q(X_t, a)` (docs/algorithm.md, "RDPGfD, the baseline (appendix)").
//!
//! obs → FC(fc, relu) → LSTM(lstm) = h, then `Q(h, a) = out(relu(W_h·h + b_h + W_a·a))` with
//! `head` hidden units: the SRDN's trunk and advantage MLP without the value head and without
//! the mean over sampled actions, one action per step. Tensor names: `fc1`, `lstm`, `q_h`,
//! `q_a` (no bias), `q_o`.
//!
//! Unlike the SRDN, the critic differentiates with respect to its action input too: RDPG's
//! policy gradient is `∂Q/∂a · ∂π/∂θ`, so [`QNet::backward`] returns `∂L/∂a` for every step.
//! Inputs and outputs are padded time-major `[T, B, ·]` arrays with `lengths[b]` valid steps,
//! packed inside like the other networks (padding never reaches a gradient).

use crate::dense::{Dense, relu_backward_inplace};
use crate::float::Float;
use crate::lstm::{Lstm, LstmState, ensure};
use crate::nets::{NetConfig, Network};
use crate::pack::PackPlan;
use crate::params::{ParamLayout, ParamStore};

#[derive(Clone, Debug, Default)]
struct QNetWs<F> {
    t: usize,
    b: usize,
    ready: bool,
    /// The last pass was [`QNet::forward_head`]: `backward` would mix two passes.
    head_only: bool,
    plan: PackPlan,
    obs: Vec<F>,
    acts: Vec<F>,
    a1: Vec<F>,
    lstm: LstmState<F>,
    hidden: Vec<F>,
    from_action: Vec<F>,
    q_packed: Vec<F>,
    q: Vec<F>,
    dq: Vec<F>,
    dhidden: Vec<F>,
    dh: Vec<F>,
    da1: Vec<F>,
    dacts_packed: Vec<F>,
    dacts: Vec<F>,
}

/// The recurrent critic of RDPGfD.
#[derive(Clone, Debug)]
pub struct QNet<F> {
    store: ParamStore<F>,
    config: NetConfig,
    fc1: Dense,
    lstm: Lstm,
    q_h: Dense,
    q_a: Dense,
    q_o: Dense,
    ws: QNetWs<F>,
}

impl<F: Float> QNet<F> {
    /// A critic initialised like PyTorch (uniform ±1/√fan_in) from `rng`.
    pub fn new<R: rand::Rng + ?Sized>(config: NetConfig, rng: &mut R) -> Self {
        let mut q = Self::zeroed(config);
        let p = q.store.values_mut();
        q.fc1.init(p, rng);
        q.lstm.init(p, rng);
        q.q_h.init(p, rng);
        q.q_a.init(p, rng);
        q.q_o.init(p, rng);
        q
    }

    /// A critic with all parameters zero (to be loaded).
    pub fn zeroed(config: NetConfig) -> Self {
        let w = config.widths;
        let mut l = ParamLayout::new();
        let fc1 = Dense::new(&mut l, "fc1", config.obs_dim, w.fc, true);
        let lstm = Lstm::new(&mut l, "lstm", w.fc, w.lstm);
        let q_h = Dense::new(&mut l, "q_h", w.lstm, w.head, true);
        let q_a = Dense::new(&mut l, "q_a", config.act_dim, w.head, false);
        let q_o = Dense::new(&mut l, "q_o", w.head, 1, true);
        QNet { store: ParamStore::zeros(l), config, fc1, lstm, q_h, q_a, q_o, ws: QNetWs::default() }
    }

    /// The sizes.
    pub fn config(&self) -> &NetConfig {
        &self.config
    }
    /// Parameters and gradients.
    pub fn params(&self) -> &ParamStore<F> {
        &self.store
    }
    /// Parameters and gradients, writable (for the optimiser).
    pub fn params_mut(&mut self) -> &mut ParamStore<F> {
        &mut self.store
    }

    /// `Q(X_t, a_t)` `[t, b]` for `obs` `[t, b, obs_dim]` and `acts` `[t, b, act_dim]` (zero at
    /// padded steps). Keeps what [`QNet::backward`] needs.
    pub fn forward(&mut self, obs: &[F], acts: &[F], t: usize, b: usize, lengths: &[usize]) -> &[F] {
        let c = self.config;
        let w = c.widths;
        assert_eq!(obs.len(), t * b * c.obs_dim, "qnet: obs has {} values for [{t}, {b}, {}]", obs.len(), c.obs_dim);
        assert_eq!(acts.len(), t * b * c.act_dim, "qnet: acts has {} values for [{t}, {b}, {}]", acts.len(), c.act_dim);
        assert_eq!(lengths.len(), b, "qnet: {} lengths for a batch of {b}", lengths.len());
        let p = self.store.values();
        let ws = &mut self.ws;
        ws.t = t;
        ws.b = b;
        ws.plan.plan(lengths, t);
        let n = ws.plan.rows();
        ensure(&mut ws.obs, n * c.obs_dim);
        ensure(&mut ws.acts, n * c.act_dim);
        ensure(&mut ws.a1, n * w.fc);
        ensure(&mut ws.hidden, n * w.head);
        ensure(&mut ws.from_action, n * w.head);
        ensure(&mut ws.q_packed, n);
        ensure(&mut ws.q, t * b);
        ws.plan.gather(obs, c.obs_dim, &mut ws.obs);
        self.fc1.forward_relu(p, &ws.obs, n, &mut ws.a1);
        self.lstm.forward(p, &ws.a1, &ws.plan, &mut ws.lstm);
        self.run_head(acts);
        self.ws.ready = true;
        self.ws.head_only = false;
        &self.ws.q[..t * b]
    }

    /// The head on the trunk's `h_t` of the workspace: `Q = out(relu(W_h·h + b_h + W_a·a))`.
    fn run_head(&mut self, acts: &[F]) {
        let (c, w) = (self.config, self.config.widths);
        let p = self.store.values();
        let ws = &mut self.ws;
        let n = ws.plan.rows();
        ws.plan.gather(acts, c.act_dim, &mut ws.acts);
        self.q_h.forward(p, ws.lstm.output(), n, &mut ws.hidden);
        self.q_a.forward(p, &ws.acts, n, &mut ws.from_action);
        for (x, &y) in ws.hidden[..n * w.head].iter_mut().zip(&ws.from_action[..n * w.head]) {
            let s = *x + y;
            *x = if s > F::ZERO { s } else { F::ZERO };
        }
        self.q_o.forward(p, &ws.hidden, n, &mut ws.q_packed);
        ws.plan.scatter(&ws.q_packed, 1, &mut ws.q);
    }

    /// `Q(X_t, a'_t)` `[t, b]` for other actions `acts` at the observations of the last
    /// [`QNet::forward`]: the trunk `h_t` does not depend on the action, so only the head runs.
    /// Afterwards [`QNet::action_gradient`] (not [`QNet::backward`]) differentiates it.
    pub fn forward_head(&mut self, acts: &[F]) -> &[F] {
        let act_dim = self.config.act_dim;
        let (t, b) = (self.ws.t, self.ws.b);
        assert!(self.ws.ready, "qnet: forward_head without a forward to take the trunk from");
        assert_eq!(acts.len(), t * b * act_dim, "qnet: acts has {} values for [{t}, {b}, {act_dim}]", acts.len());
        self.run_head(acts);
        self.ws.head_only = true;
        &self.ws.q[..t * b]
    }

    /// ∂L/∂a `[t, b, act_dim]` of the last forward for `d_q` = ∂L/∂Q `[t, b]`, through the head
    /// only; the parameters' gradients are not touched (RDPG's policy gradient needs `∂Q/∂a`).
    pub fn action_gradient(&mut self, d_q: &[F]) -> &[F] {
        let c = self.config;
        let w = c.widths;
        let ws = &mut self.ws;
        assert!(ws.ready, "qnet: action_gradient without forward");
        let (t, b) = (ws.t, ws.b);
        assert_eq!(d_q.len(), t * b, "qnet: d_q has {} values for [{t}, {b}]", d_q.len());
        let p = self.store.values();
        let n = ws.plan.rows();
        ensure(&mut ws.dq, n);
        ensure(&mut ws.dhidden, n * w.head);
        ensure(&mut ws.dacts_packed, n * c.act_dim);
        ensure(&mut ws.dacts, t * b * c.act_dim);
        ws.plan.gather(d_q, 1, &mut ws.dq);
        // dhidden = d_q · w_o, masked by the relu; then da = dhidden · W_a.
        let wo = &p[self.q_o.weight_range()];
        for (row, &dq) in ws.dhidden[..n * w.head].chunks_exact_mut(w.head).zip(&ws.dq[..n]) {
            for (d, &wj) in row.iter_mut().zip(wo) {
                *d = dq * wj;
            }
        }
        relu_backward_inplace(&mut ws.dhidden[..n * w.head], &ws.hidden[..n * w.head]);
        crate::float::gemm(
            n,
            w.head,
            c.act_dim,
            F::ONE,
            &ws.dhidden[..n * w.head],
            false,
            &p[self.q_a.weight_range()],
            false,
            F::ZERO,
            &mut ws.dacts_packed[..n * c.act_dim],
        );
        ws.plan.scatter(&ws.dacts_packed, c.act_dim, &mut ws.dacts);
        &ws.dacts[..t * b * c.act_dim]
    }

    /// `Q` `[t, b]` of the last forward pass.
    pub fn q(&self) -> &[F] {
        &self.ws.q[..self.ws.t * self.ws.b]
    }

    /// Backward pass of the last forward: `d_q` `[t, b]` is ∂L/∂Q (ignored at padded steps).
    /// Adds ∂L/∂θ into the gradients (see [`ParamStore::zero_grad`]) and returns ∂L/∂a
    /// `[t, b, act_dim]` (zero at padded steps).
    pub fn backward(&mut self, d_q: &[F]) -> &[F] {
        let c = self.config;
        let w = c.widths;
        let ws = &mut self.ws;
        assert!(ws.ready && !ws.head_only, "qnet: backward needs a full forward (not forward_head)");
        let (t, b) = (ws.t, ws.b);
        assert_eq!(d_q.len(), t * b, "qnet: d_q has {} values for [{t}, {b}]", d_q.len());
        let (p, g) = self.store.split_mut();
        let n = ws.plan.rows();
        ensure(&mut ws.dq, n);
        ensure(&mut ws.dhidden, n * w.head);
        ensure(&mut ws.dh, n * w.lstm);
        ensure(&mut ws.da1, n * w.fc);
        ensure(&mut ws.dacts_packed, n * c.act_dim);
        ensure(&mut ws.dacts, t * b * c.act_dim);
        ws.plan.gather(d_q, 1, &mut ws.dq);
        self.q_o.backward(p, g, &ws.hidden, &ws.dq, n, Some(&mut ws.dhidden), false);
        relu_backward_inplace(&mut ws.dhidden[..n * w.head], &ws.hidden[..n * w.head]);
        self.q_a.backward(p, g, &ws.acts, &ws.dhidden, n, Some(&mut ws.dacts_packed), false);
        self.q_h.backward(p, g, ws.lstm.output(), &ws.dhidden, n, Some(&mut ws.dh), false);
        self.lstm.backward(p, g, &ws.a1, &ws.dh, &ws.plan, &mut ws.lstm, Some(&mut ws.da1), false);
        relu_backward_inplace(&mut ws.da1[..n * w.fc], &ws.a1[..n * w.fc]);
        self.fc1.backward(p, g, &ws.obs, &ws.da1, n, None, false);
        ws.plan.scatter(&ws.dacts_packed, c.act_dim, &mut ws.dacts);
        &ws.dacts[..t * b * c.act_dim]
    }
}

impl<F: Float> Network<F> for QNet<F> {
    const KIND: &'static str = "rdpg-critic";

    fn net_config(&self) -> &NetConfig {
        &self.config
    }

    fn store(&self) -> &ParamStore<F> {
        &self.store
    }

    fn store_mut(&mut self) -> &mut ParamStore<F> {
        &mut self.store
    }
}
