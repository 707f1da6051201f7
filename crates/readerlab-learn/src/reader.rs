//! READER's learning step: the body of the inner loop of Algorithm 1, one function per
//! equation (ALGORITHM.md, "Networks", "Targets", "Losses").
//!
//! A learning step reads like the algorithm box:
//!
//! 1. [`Reader::learning_step`] samples `b` episodes from the joint replay by priority;
//! 2. [`Reader::forward`]: the policy's mean `μ_t` over every episode, `n` actions `u_i ~ π(·|X_t)`
//!    per step, the SRDN's `V`, `Q̃` and the target SRDN's `V'`, `Q̃'` (ALGORITHM.md, Networks);
//! 3. [`Reader::compute_targets`]: `Q_ret` / `Q0`, `V_target`, `ρ̄`, `δ` and the new priority of each
//!    episode, all constants of this step (ALGORITHM.md, Targets);
//! 4. [`batch_loss`]: the critic and policy losses and their gradients with respect to the
//!    networks' outputs (ALGORITHM.md, Losses);
//! 5. [`Reader::apply_gradients`]: backpropagation through time, one Adam step on each network,
//!    the soft target update `θ'_v ← β·θ'_v + (1 − β)·θ_v`;
//! 6. the sampled episodes' priorities are updated (ALGORITHM.md, Prioritized episodic joint
//!    replay: "recorded when the episode is replayed (only then)").
//!
//! Networks run in `F` (f32 for training, f64 for the gradient check of the complete loss);
//! targets, losses and priorities are computed in f64.

use rand::Rng;
use readerlab_nn::gaussian::standard_normal_pair;
use readerlab_nn::{Adam, AdamConfig, Float, NetConfig, Policy, Srdn, Widths};
use readerlab_scenario::{LearnerConfig, MeanBound};

use crate::episode::Episode;
use crate::replay::{EpisodeHandle, JointReplay, Sample};
use crate::targets::{EpisodeTargets, Source, TargetInputs, TargetParams, TraceRatio};

/// What went wrong in a learning step. Nothing is applied to the networks when a step fails.
#[derive(Debug, thiserror::Error)]
pub enum LearnError {
    #[error("the replay cannot be sampled: {0}")]
    Replay(#[from] crate::replay::ReplayError),
    #[error("the {which} is not finite ({value}); the update was not applied")]
    NonFinite { which: &'static str, value: f64 },
}

/// Summary of one learning step, for metrics.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepStats {
    pub critic_loss: f64,
    pub policy_loss: f64,
    /// Mean `|Q_target − Q̃|` over the batch's steps.
    pub mean_abs_td: f64,
    /// Mean truncated policy weight `ρ̄` over experience steps and over demonstration steps.
    pub mean_rho_experience: f64,
    pub mean_rho_demonstration: f64,
    pub policy_grad_norm: f64,
    pub value_grad_norm: f64,
    /// Demonstration episodes in the batch.
    pub demonstrations: usize,
}

/// The map from the policy network's output to the Gaussian's mean (ALGORITHM.md option
/// `mean_bound`): the identity, or `offset + scale·tanh(raw)` onto the action bounds.
#[derive(Clone, Debug, PartialEq)]
pub enum MeanMap {
    Identity,
    Tanh { offset: Vec<f64>, scale: Vec<f64> },
}

impl MeanMap {
    pub fn new(bound: MeanBound, low: &[f32], high: &[f32]) -> Self {
        match bound {
            MeanBound::None => MeanMap::Identity,
            MeanBound::Tanh => MeanMap::Tanh {
                offset: low.iter().zip(high).map(|(&l, &h)| (l as f64 + h as f64) / 2.0).collect(),
                scale: low.iter().zip(high).map(|(&l, &h)| (h as f64 - l as f64) / 2.0).collect(),
            },
        }
    }

    /// `μ = map(raw)`, element-wise over rows of `act_dim`.
    pub fn apply<F: Float>(&self, raw: &[F], mu: &mut [F]) {
        match self {
            MeanMap::Identity => mu.copy_from_slice(raw),
            MeanMap::Tanh { offset, scale } => {
                let d = offset.len();
                for (i, (m, &r)) in mu.iter_mut().zip(raw).enumerate() {
                    *m = F::from_f64(offset[i % d] + scale[i % d] * r.to_f64().tanh());
                }
            }
        }
    }

    /// Turn `∂L/∂μ` into `∂L/∂raw` in place, given the mapped `μ`.
    pub fn backward<F: Float>(&self, mu: &[F], grad: &mut [F]) {
        if let MeanMap::Tanh { offset, scale } = self {
            let d = offset.len();
            for (i, (g, &m)) in grad.iter_mut().zip(mu).enumerate() {
                let tanh = (m.to_f64() - offset[i % d]) / scale[i % d];
                *g = F::from_f64(g.to_f64() * scale[i % d] * (1.0 - tanh * tanh));
            }
        }
    }
}

/// `log π(a|X) = −|a − μ|²/(2σ²) − (d/2)·log(2πσ²)` (ALGORITHM.md, Networks: fixed-variance
/// Gaussian policy).
pub fn gaussian_log_density(action: &[f32], mu: &[f64], variance: f64) -> f64 {
    let squared: f64 = action.iter().zip(mu).map(|(&a, &m)| (a as f64 - m).powi(2)).sum();
    -squared / (2.0 * variance) - 0.5 * action.len() as f64 * (std::f64::consts::TAU * variance).ln()
}

/// The padded, time-major batch of one learning step and everything derived from it.
#[derive(Clone, Debug, Default)]
pub struct BatchWorkspace<F> {
    /// Rows `T + 1` (the longest episode's length plus its final observation) and columns `b`.
    pub rows: usize,
    pub columns: usize,
    pub samples: Vec<Sample>,
    /// Per episode: its length `L`, `L + 1` observation steps for the networks, whether it is a
    /// demonstration, its importance weight.
    pub steps: Vec<usize>,
    pub observation_steps: Vec<usize>,
    pub is_demo: Vec<bool>,
    pub weights: Vec<f64>,
    /// `[T+1, b, obs]`, `[T+1, b, act]` (the taken actions; zero at the final observation).
    pub observations: Vec<F>,
    pub taken: Vec<F>,
    /// The policy's mean `μ` after the mean map, `[T+1, b, act]`.
    pub mu: Vec<F>,
    /// The SRDN's action inputs `[T+1, b, K, act]`: the taken action, then the `n` samples.
    pub actions: Vec<F>,
    /// Network outputs `[T+1, b]` as f64: online V, Q̃; target V', Q̃'.
    pub v: Vec<f64>,
    pub q: Vec<f64>,
    pub v_next: Vec<f64>,
    pub q_next: Vec<f64>,
    /// Constants of the losses `[T+1, b]` (valid for t < L): `Q_target`, `V_target` (NaN for
    /// demonstrations), `ρ̄`, and the baseline `V(X_t)` of the policy gradient.
    pub q_target: Vec<f64>,
    pub v_target: Vec<f64>,
    pub rho_bar: Vec<f64>,
    pub baseline: Vec<f64>,
    /// New priorities of the sampled episodes.
    pub priorities: Vec<(EpisodeHandle, f64)>,
    /// Gradients of the loss with respect to the outputs.
    pub d_mu: Vec<F>,
    pub d_v: Vec<F>,
    pub d_q: Vec<F>,
    series: Series,
}

/// One episode's columns pulled out of the time-major arrays, for the target functions.
#[derive(Clone, Debug, Default)]
struct Series {
    v_next: Vec<f64>,
    q_next: Vec<f64>,
    v: Vec<f64>,
    q: Vec<f64>,
    log_pi: Vec<f64>,
    targets: EpisodeTargets,
}

/// READER's networks, optimisers and the learning step.
#[derive(Clone, Debug)]
pub struct Reader<F> {
    pub config: LearnerConfig,
    pub policy: Policy<F>,
    pub srdn: Srdn<F>,
    pub target: Srdn<F>,
    pub policy_optimizer: Adam<F>,
    pub value_optimizer: Adam<F>,
    pub mean_map: MeanMap,
    observation_size: usize,
    action_size: usize,
    pub batch: BatchWorkspace<F>,
}

/// Target parameters of [`crate::targets`] from the scenario's `[learner]`.
pub fn target_params(config: &LearnerConfig) -> TargetParams {
    TargetParams {
        gamma: config.gamma,
        lambda: config.retrace_lambda,
        c: config.truncation_c,
        trace_ratio: match config.trace_ratio {
            readerlab_scenario::TraceRatio::Plain => TraceRatio::Plain,
            readerlab_scenario::TraceRatio::DthRoot => TraceRatio::DthRoot,
        },
        eta: config.priority_eta,
    }
}

impl<F: Float> Reader<F> {
    /// Fresh networks initialised from `rng`; the target SRDN starts equal to the online one
    /// (Algorithm 1: θ'_v = θ_v).
    pub fn new<R: Rng + ?Sized>(config: LearnerConfig, observation_size: usize, action_size: usize, action_low: &[f32], action_high: &[f32], rng: &mut R) -> Self {
        let net = NetConfig::new(observation_size, action_size).with_widths(Widths { fc: config.hidden_size, lstm: config.lstm_size, head: config.hidden_size });
        let policy = Policy::new(net, rng);
        let srdn = Srdn::new(net, rng);
        let target = srdn.clone();
        let clip = |c: AdamConfig| if config.max_grad_norm > 0.0 { c.with_clip_norm(config.max_grad_norm) } else { c };
        let policy_optimizer = Adam::for_store(clip(AdamConfig::new(config.policy_learning_rate)), policy.params());
        let value_optimizer = Adam::for_store(clip(AdamConfig::new(config.value_learning_rate)), srdn.params());
        let mean_map = MeanMap::new(config.mean_bound, action_low, action_high);
        Reader { config, policy, srdn, target, policy_optimizer, value_optimizer, mean_map, observation_size, action_size, batch: BatchWorkspace::default() }
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// Actions per step fed to the SRDN: the taken one and `n` samples.
    fn actions_per_step(&self) -> usize {
        1 + self.config.advantage_samples.max(1)
    }

    /// One learning step (Algorithm 1, inner loop). `rng` draws the batch and the `u_i`.
    pub fn learning_step<R: Rng + ?Sized>(&mut self, replay: &mut JointReplay, rng: &mut R) -> Result<StepStats, LearnError> {
        let mut samples = std::mem::take(&mut self.batch.samples);
        replay.sample_into(rng, self.config.batch_size, &mut samples)?;
        self.batch.samples = samples;
        self.fill_batch(replay);
        self.forward(rng);
        self.compute_targets(replay);
        let (critic_loss, policy_loss) = batch_loss(&mut self.batch, self.action_size, self.config.action_variance);
        for (which, value) in [("critic loss", critic_loss), ("policy loss", policy_loss)] {
            if !value.is_finite() {
                return Err(LearnError::NonFinite { which, value });
            }
        }
        let (policy_grad_norm, value_grad_norm) = self.apply_gradients()?;
        replay.update_priorities(&self.batch.priorities)?;
        let mut stats = self.batch_stats();
        stats.critic_loss = critic_loss;
        stats.policy_loss = policy_loss;
        stats.policy_grad_norm = policy_grad_norm;
        stats.value_grad_norm = value_grad_norm;
        Ok(stats)
    }

    /// Gather the sampled episodes into padded time-major arrays (DESIGN.md: a batch is a gather
    /// plus padding).
    pub fn fill_batch(&mut self, replay: &JointReplay) {
        let samples = std::mem::take(&mut self.batch.samples);
        let episodes: Vec<&Episode> = samples.iter().map(|s| replay.get(s.handle).expect("a sampled episode is in the replay")).collect();
        self.batch.weights.clear();
        self.batch.weights.extend(samples.iter().map(|s| s.weight));
        self.gather(&episodes);
        self.batch.samples = samples;
    }

    /// Observations, taken actions and lengths of `episodes` into the batch arrays.
    fn gather(&mut self, episodes: &[&Episode]) {
        let (obs_dim, act_dim) = (self.observation_size, self.action_size);
        let batch = &mut self.batch;
        let b = episodes.len();
        let rows = episodes.iter().map(|e| e.len() + 1).max().unwrap_or(1);
        batch.rows = rows;
        batch.columns = b;
        batch.steps.clear();
        batch.steps.extend(episodes.iter().map(|e| e.len()));
        batch.observation_steps.clear();
        batch.observation_steps.extend(episodes.iter().map(|e| e.len() + 1));
        batch.is_demo.clear();
        batch.is_demo.extend(episodes.iter().map(|e| e.is_demo()));
        resize(&mut batch.observations, rows * b * obs_dim);
        resize(&mut batch.taken, rows * b * act_dim);
        for (j, episode) in episodes.iter().enumerate() {
            for t in 0..=episode.len() {
                let at = (t * b + j) * obs_dim;
                for (dst, &src) in batch.observations[at..at + obs_dim].iter_mut().zip(episode.observation(t)) {
                    *dst = F::from_f64(src as f64);
                }
            }
            for t in 0..episode.len() {
                let at = (t * b + j) * act_dim;
                for (dst, &src) in batch.taken[at..at + act_dim].iter_mut().zip(episode.action(t)) {
                    *dst = F::from_f64(src as f64);
                }
            }
        }
    }

    /// One epoch of behaviour cloning over the demonstrations (ALGORITHM.md, Training loop,
    /// step 1): minibatches of `batch_size` episodes in a shuffled order, the loss the mean
    /// squared error `|μ(X_t) − a_t|²` over their steps, full BPTT, one `optimizer` step per
    /// minibatch. Returns the epoch's mean loss.
    pub fn behaviour_cloning_epoch<R: Rng + ?Sized>(&mut self, demos: &[Episode], optimizer: &mut Adam<F>, rng: &mut R) -> f64 {
        let mut order: Vec<usize> = (0..demos.len()).collect();
        for i in (1..order.len()).rev() {
            let j = rand::RngExt::random_range(rng, 0..=i);
            order.swap(i, j);
        }
        let act_dim = self.action_size;
        let (mut total, mut batches) = (0.0, 0usize);
        for chunk in order.chunks(self.config.batch_size.max(1)) {
            let episodes: Vec<&Episode> = chunk.iter().map(|&i| &demos[i]).collect();
            self.gather(&episodes);
            resize(&mut self.batch.mu, self.batch.rows * self.batch.columns * act_dim);
            self.run_policy();
            let batch = &mut self.batch;
            let b = batch.columns;
            let count: usize = batch.steps.iter().sum::<usize>() * act_dim;
            resize(&mut batch.d_mu, batch.rows * b * act_dim);
            let mut loss = 0.0;
            for j in 0..b {
                for t in 0..batch.steps[j] {
                    for i in 0..act_dim {
                        let at = (t * b + j) * act_dim + i;
                        let error = batch.mu[at].to_f64() - batch.taken[at].to_f64();
                        loss += error * error / count as f64;
                        batch.d_mu[at] = F::from_f64(2.0 * error / count as f64);
                    }
                }
            }
            self.mean_map.backward(&batch.mu, &mut batch.d_mu);
            self.policy.params_mut().zero_grad();
            self.policy.backward(&batch.d_mu);
            optimizer.step(self.policy.params_mut());
            total += loss;
            batches += 1;
        }
        if batches == 0 { 0.0 } else { total / batches as f64 }
    }

    /// Networks forward over the batch (ALGORITHM.md, Networks): `μ` for every observation, the
    /// SRDN's actions `[a_t, u_1..u_n]` with `u_i ~ N(μ_t, σ²)` drawn fresh (no gradient flows
    /// through them), the online SRDN's `V`, `Q̃` and the target SRDN's `V'`, `Q̃'`.
    pub fn forward<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        let (rows, b, act_dim, k) = (self.batch.rows, self.batch.columns, self.action_size, self.actions_per_step());
        let raw = self.policy.forward(&self.batch.observations, rows, b, &self.batch.observation_steps);
        resize(&mut self.batch.mu, raw.len());
        self.mean_map.apply(raw, &mut self.batch.mu);
        let sigma = self.config.action_variance.sqrt();
        let batch = &mut self.batch;
        resize(&mut batch.actions, rows * b * k * act_dim);
        let mut normals = NormalStream::default();
        for cell in 0..rows * b {
            let mu = &batch.mu[cell * act_dim..(cell + 1) * act_dim];
            let row = &mut batch.actions[cell * k * act_dim..(cell + 1) * k * act_dim];
            row[..act_dim].copy_from_slice(&batch.taken[cell * act_dim..(cell + 1) * act_dim]);
            for u in row[act_dim..].chunks_exact_mut(act_dim) {
                for (x, &m) in u.iter_mut().zip(mu) {
                    *x = F::from_f64(m.to_f64() + sigma * normals.next(rng));
                }
            }
        }
        self.run_value_networks();
    }

    /// The online and target SRDN on the batch's observations and (fixed) action inputs.
    pub fn run_value_networks(&mut self) {
        let (rows, b, k) = (self.batch.rows, self.batch.columns, self.actions_per_step());
        let batch = &mut self.batch;
        let online = self.srdn.forward(&batch.observations, &batch.actions, rows, b, k, &batch.observation_steps);
        copy_f64(online.v, &mut batch.v);
        copy_f64(online.q, &mut batch.q);
        let target = self.target.forward_no_grad(&batch.observations, &batch.actions, rows, b, k, &batch.observation_steps);
        copy_f64(target.v, &mut batch.v_next);
        copy_f64(target.q, &mut batch.q_next);
    }

    /// The policy alone on the batch (for the gradient check, which holds the actions fixed).
    pub fn run_policy(&mut self) {
        let (rows, b) = (self.batch.rows, self.batch.columns);
        let raw = self.policy.forward(&self.batch.observations, rows, b, &self.batch.observation_steps);
        self.mean_map.apply(raw, &mut self.batch.mu);
    }

    /// Per episode (ALGORITHM.md, Targets): `Q_ret` for experience and `Q0` for demonstrations,
    /// `V_target`, the truncated weight `ρ̄` (with the density itself for demonstrations), `δ` and
    /// the episode's new priority `η·max δ + (1 − η)·mean δ`. These are constants of the losses.
    pub fn compute_targets(&mut self, replay: &JointReplay) {
        let params = target_params(&self.config);
        let (rows, b, act_dim) = (self.batch.rows, self.batch.columns, self.action_size);
        let variance = self.config.action_variance;
        let batch = &mut self.batch;
        for buffer in [&mut batch.q_target, &mut batch.v_target, &mut batch.rho_bar, &mut batch.baseline] {
            buffer.clear();
            buffer.resize(rows * b, f64::NAN);
        }
        batch.priorities.clear();
        let mut mu64 = vec![0.0; act_dim];
        for j in 0..b {
            let handle = batch.samples[j].handle;
            let episode = replay.get(handle).expect("a sampled episode is in the replay");
            let steps = episode.len();
            let s = &mut batch.series;
            let column = |source: &[f64], out: &mut Vec<f64>, n: usize| {
                out.clear();
                out.extend((0..n).map(|t| source[t * b + j]));
            };
            column(&batch.v_next, &mut s.v_next, steps + 1);
            column(&batch.q_next, &mut s.q_next, steps);
            column(&batch.v, &mut s.v, steps);
            column(&batch.q, &mut s.q, steps);
            s.log_pi.clear();
            for t in 0..steps {
                for (m, &x) in mu64.iter_mut().zip(&batch.mu[(t * b + j) * act_dim..(t * b + j + 1) * act_dim]) {
                    *m = x.to_f64();
                }
                s.log_pi.push(gaussian_log_density(episode.action(t), &mu64, variance));
            }
            let source = match (episode.is_demo(), episode.behaviour_log_probs()) {
                (false, Some(log_mu)) => Source::Experience { log_mu },
                _ => Source::Demonstration,
            };
            let inputs = TargetInputs {
                rewards: episode.rewards(),
                v_target_net: &s.v_next,
                q_target_net: &s.q_next,
                v_online: &s.v,
                q_online: &s.q,
                log_pi: &s.log_pi,
                source,
                terminated: episode.terminated(),
                action_dim: act_dim,
            };
            s.targets.compute(&inputs, &params);
            for t in 0..steps {
                let cell = t * b + j;
                batch.q_target[cell] = s.targets.q_target[t];
                batch.rho_bar[cell] = s.targets.policy_weight[t];
                batch.baseline[cell] = s.v[t];
                if let Some(&v) = s.targets.v_target.get(t) {
                    batch.v_target[cell] = v;
                }
            }
            batch.priorities.push((handle, s.targets.priority));
        }
    }

    /// Backpropagate the output gradients, one Adam step on each network, then the soft target
    /// update (Algorithm 1). Returns the two gradient norms (before clipping).
    pub fn apply_gradients(&mut self) -> Result<(f64, f64), LearnError> {
        self.backward();
        let policy_norm = self.policy.params().grad_norm();
        let value_norm = self.srdn.params().grad_norm();
        for (which, value) in [("policy gradient", policy_norm), ("value gradient", value_norm)] {
            if !value.is_finite() {
                return Err(LearnError::NonFinite { which, value });
            }
        }
        self.policy_optimizer.step(self.policy.params_mut());
        self.value_optimizer.step(self.srdn.params_mut());
        let beta = F::from_f64(self.config.target_update_ratio);
        self.target.soft_update_from(&self.srdn, beta).expect("the target SRDN has the online SRDN's shape");
        Ok((policy_norm, value_norm))
    }

    /// ∂L/∂θ for both networks from the output gradients of [`batch_loss`] (into the stores'
    /// gradient buffers, zeroed first).
    pub fn backward(&mut self) {
        let batch = &mut self.batch;
        self.mean_map.backward(&batch.mu, &mut batch.d_mu);
        self.policy.params_mut().zero_grad();
        self.policy.backward(&batch.d_mu);
        self.srdn.params_mut().zero_grad();
        self.srdn.backward(&batch.d_v, &batch.d_q);
    }

    fn batch_stats(&self) -> StepStats {
        let batch = &self.batch;
        let b = batch.columns;
        let (mut td, mut td_n) = (0.0, 0usize);
        let (mut rho_e, mut n_e, mut rho_d, mut n_d) = (0.0, 0usize, 0.0, 0usize);
        for j in 0..b {
            for t in 0..batch.steps[j] {
                let cell = t * b + j;
                td += (batch.q_target[cell] - batch.q[cell]).abs();
                td_n += 1;
                if batch.is_demo[j] {
                    rho_d += batch.rho_bar[cell];
                    n_d += 1;
                } else {
                    rho_e += batch.rho_bar[cell];
                    n_e += 1;
                }
            }
        }
        let mean = |s: f64, n: usize| if n > 0 { s / n as f64 } else { f64::NAN };
        StepStats {
            mean_abs_td: mean(td, td_n),
            mean_rho_experience: mean(rho_e, n_e),
            mean_rho_demonstration: mean(rho_d, n_d),
            demonstrations: batch.is_demo.iter().filter(|&&d| d).count(),
            ..StepStats::default()
        }
    }
}

/// The losses of one batch and their gradients with respect to the networks' outputs
/// (ALGORITHM.md, "Losses for one batch of episodes i with weights w_i"), targets held constant:
///
/// - critic, experience: `w·Σ_t (Q_ret − Q̃)² + w·Σ_t (V_target − V)²`;
/// - critic, demonstration: `w·Σ_t (Q0 − Q̃)²`;
/// - policy: `−w·Σ_t ρ̄_t·log π(a_t|X_t)·(Q_target − V(X_t))`, with `ρ̄` and `V` constants.
///
/// Fills `d_mu`, `d_v`, `d_q` (zero at padded steps) and returns `(critic, policy)`.
pub fn batch_loss<F: Float>(batch: &mut BatchWorkspace<F>, action_size: usize, variance: f64) -> (f64, f64) {
    let (rows, b) = (batch.rows, batch.columns);
    resize(&mut batch.d_mu, rows * b * action_size);
    resize(&mut batch.d_v, rows * b);
    resize(&mut batch.d_q, rows * b);
    let (mut critic, mut policy) = (0.0, 0.0);
    let log_norm = 0.5 * action_size as f64 * (std::f64::consts::TAU * variance).ln();
    for j in 0..b {
        let w = batch.weights[j];
        let steps = batch.steps[j];
        for t in 0..steps {
            let cell = t * b + j;
            // Critic: (Q_target − Q̃)², and for experience (V_target − V)².
            let q_error = batch.q_target[cell] - batch.q[cell];
            critic += w * q_error * q_error;
            let d_q = -2.0 * w * q_error;
            let mut d_v = 0.0;
            if !batch.is_demo[j] {
                let v_error = batch.v_target[cell] - batch.v[cell];
                critic += w * v_error * v_error;
                d_v = -2.0 * w * v_error;
            }
            // Q̃ = V + A(a) − mean A(u): the SRDN's backward routes ∂L/∂Q̃ into V itself.
            batch.d_q[cell] = F::from_f64(d_q);
            batch.d_v[cell] = F::from_f64(d_v);
            // Policy: −w·ρ̄·log π(a|μ)·(Q_target − V), ∂/∂μ = −w·ρ̄·(Q_target − V)·(a − μ)/σ².
            let advantage = batch.q_target[cell] - batch.baseline[cell];
            let coefficient = w * batch.rho_bar[cell] * advantage;
            let at = cell * action_size;
            let mut squared = 0.0;
            for i in 0..action_size {
                let diff = batch.taken[at + i].to_f64() - batch.mu[at + i].to_f64();
                squared += diff * diff;
                batch.d_mu[at + i] = F::from_f64(-coefficient * diff / variance);
            }
            let log_pi = -squared / (2.0 * variance) - log_norm;
            policy -= coefficient * log_pi;
        }
        for t in steps..rows {
            let cell = t * b + j;
            batch.d_q[cell] = F::ZERO;
            batch.d_v[cell] = F::ZERO;
            for i in 0..action_size {
                batch.d_mu[cell * action_size + i] = F::ZERO;
            }
        }
    }
    (critic, policy)
}

/// Standard normal draws, two per pair of uniforms.
#[derive(Default)]
struct NormalStream {
    spare: Option<f64>,
}

impl NormalStream {
    fn next<R: Rng + ?Sized>(&mut self, rng: &mut R) -> f64 {
        if let Some(z) = self.spare.take() {
            return z;
        }
        let (z0, z1) = standard_normal_pair(rng);
        self.spare = Some(z1);
        z0
    }
}

fn resize<F: Float>(v: &mut Vec<F>, n: usize) {
    v.clear();
    v.resize(n, F::ZERO);
}

fn copy_f64<F: Float>(source: &[F], out: &mut Vec<f64>) {
    out.clear();
    out.extend(source.iter().map(|x| x.to_f64()));
}
