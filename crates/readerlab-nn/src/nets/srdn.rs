//! READER's value network, the SRDN (docs/algorithm.md, Networks): obs → FC(fc, relu) →
//! LSTM(lstm) = h, `V(h)` and the advantage head `A(h, a)`, `Q̃ = V + A(a₀) − mean A(u)`.

use crate::dense::{Dense, relu_backward_inplace};
use crate::float::Float;
use crate::lstm::{Lstm, LstmState, ensure};
use crate::pack::PackPlan;
use crate::params::{ParamLayout, ParamStore};

use super::advantage::{adv_backward, adv_forward};
use super::{NetConfig, Network};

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
        SrdnOutput { v: &self.v[..n], q: &self.q[..n], adv: &self.adv[..n * self.k] }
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
    fn run<F: Float>(&self, p: &[F], ws: &mut SrdnWs<F>, obs: &[F], acts: &[F], t: usize, b: usize, k: usize, lengths: &[usize]) {
        let c = self.config;
        let w = c.widths;
        let (ad, hd) = (c.act_dim, w.head);
        assert!(k >= 2, "srdn: k = {k} actions per step, needs the taken one and at least one sample");
        assert_eq!(obs.len(), t * b * c.obs_dim, "srdn: obs has {} values for [{t}, {b}, {}]", obs.len(), c.obs_dim);
        assert_eq!(acts.len(), t * b * k * ad, "srdn: acts has {} values for [{t}, {b}, {k}, {ad}]", acts.len());
        assert_eq!(lengths.len(), b, "srdn: {} lengths for a batch of {b}", lengths.len());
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
        adv_forward(hd, ad, k, &ws.ah[..n * hd], &ws.acts[..n * k * ad], &ws.wa_t[..ad * hd], wo, bo, &mut ws.pre[..k * hd], &mut ws.advp[..n * k]);
        let inv = F::ONE / F::from_f64((k - 1) as f64);
        for ((q, &v), a) in ws.qp[..n].iter_mut().zip(&ws.vp[..n]).zip(ws.advp[..n * k].chunks_exact(k)) {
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
        assert!(ws.ready, "srdn: backward without forward (forward_no_grad keeps nothing)");
        let (t, b, k) = (ws.t, ws.b, ws.k);
        let (ad, hd) = (c.act_dim, w.head);
        assert_eq!(d_v.len(), t * b, "srdn: d_v has {} values for [{t}, {b}]", d_v.len());
        assert_eq!(d_q.len(), t * b, "srdn: d_q has {} values for [{t}, {b}]", d_q.len());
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
        self.adv_h.backward(p, g, h, &ws.dah, n, Some(&mut ws.dh), true);
        self.lstm.backward(p, g, &ws.a1, &ws.dh, &ws.plan, &mut ws.lstm, Some(&mut ws.da1), false);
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
        Self { store: ParamStore::zeros(l), net: SrdnLayers { config, fc1, lstm, v, adv_h, adv_a, adv_o }, ws: SrdnWs::default() }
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
    pub fn forward(&mut self, obs: &[F], acts: &[F], t: usize, b: usize, k: usize, lengths: &[usize]) -> SrdnOutput<'_, F> {
        self.net.run(self.store.values(), &mut self.ws, obs, acts, t, b, k, lengths);
        self.ws.ready = true;
        self.ws.output()
    }

    /// The same outputs as [`Srdn::forward`], for a network that will not be differentiated
    /// (the target network): a later `backward` panics.
    pub fn forward_no_grad(&mut self, obs: &[F], acts: &[F], t: usize, b: usize, k: usize, lengths: &[usize]) -> SrdnOutput<'_, F> {
        self.net.run(self.store.values(), &mut self.ws, obs, acts, t, b, k, lengths);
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
        SrdnReplica { config: self.net.config, ws: SrdnWs::default(), grads: vec![F::ZERO; self.store.len()] }
    }

    /// Adds a replica's gradients into this network's ([`ParamStore::grads`]).
    ///
    /// # Panics
    /// If the replica was made for a network of other sizes.
    pub fn add_grads_from(&mut self, replica: &SrdnReplica<F>) {
        assert_eq!(replica.config, self.net.config, "srdn: replica of a network of other sizes");
        self.store.add_grads(&replica.grads);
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
        assert_eq!(self.config, net.net.config, "srdn replica used with a network of other sizes");
    }

    /// [`Srdn::forward`] with `net`'s parameters, into this replica's workspace.
    #[allow(clippy::too_many_arguments)]
    pub fn forward(&mut self, net: &Srdn<F>, obs: &[F], acts: &[F], t: usize, b: usize, k: usize, lengths: &[usize]) -> SrdnOutput<'_, F> {
        self.check(net);
        net.net.run(net.store.values(), &mut self.ws, obs, acts, t, b, k, lengths);
        self.ws.ready = true;
        self.ws.output()
    }

    /// [`Srdn::forward_no_grad`] with `net`'s parameters (a later backward panics).
    #[allow(clippy::too_many_arguments)]
    pub fn forward_no_grad(&mut self, net: &Srdn<F>, obs: &[F], acts: &[F], t: usize, b: usize, k: usize, lengths: &[usize]) -> SrdnOutput<'_, F> {
        self.check(net);
        net.net.run(net.store.values(), &mut self.ws, obs, acts, t, b, k, lengths);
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
        net.net.backward(net.store.values(), &mut self.grads, &mut self.ws, d_v, d_q);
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

impl<F: Float> Network<F> for Srdn<F> {
    const KIND: &'static str = "srdn";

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
