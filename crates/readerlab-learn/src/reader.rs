//! READER's learning step: the body of the inner loop of Algorithm 1, one function per
//! equation (docs/algorithm.md, "Networks", "Targets", "Losses").
//!
//! A learning step reads like the algorithm box:
//!
//! 1. [`Reader::learning_step`] samples `b` episodes from the joint replay by priority;
//! 2. [`Reader::forward`]: the policy's mean `μ_t` over every episode, `n` actions `u_i ~ π(·|X_t)`
//!    per step, the SRDN's `V`, `Q̃` and the target SRDN's `V'`, `Q̃'` (docs/algorithm.md, Networks);
//! 3. [`Reader::compute_targets`]: `Q_ret` / `Q0`, `V_target`, `ρ̄`, `δ` and the new priority of each
//!    episode, all constants of this step (docs/algorithm.md, Targets);
//! 4. [`batch_loss`]: the critic and policy losses and their gradients with respect to the
//!    networks' outputs (docs/algorithm.md, Losses);
//! 5. [`Reader::backward`]: backpropagation through time; then one Adam step on each network and
//!    the soft target update `θ'_v ← β·θ'_v + (1 − β)·θ_v`;
//! 6. the sampled episodes' priorities are updated (docs/algorithm.md, Prioritized episodic joint
//!    replay: "recorded when the episode is replayed (only then)").
//!
//! **Parts and threads.** The episodes of a batch are independent until their gradients are
//! summed, so every sampled batch is cut into [`PARTS`] parts of nearly equal work
//! ([`BatchSplit::balanced`], which depends only on the episodes' lengths). Each part has a
//! workspace of its own ([`PartWorkspace`]: its padded arrays, targets, output gradients, and
//! replicas of the networks that hold its activations and parameter gradients) and its own
//! generator for the `u_i`, seeded at every step from the caller's generator in part order.
//! Steps 2–5 up to the parameter gradients run per part; then the parts' gradients are added
//! into the networks in part order and the Adam steps and the soft update run once.
//! [`Reader::threads`] only decides whether the parts run one after the other or concurrently:
//! the results are the same, bit for bit, for any number of threads.
//!
//! Networks run in `F` (f32 for training, f64 for the gradient check of the complete loss);
//! targets, losses and priorities are computed in f64.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_nn::gaussian::{NormalStream, log_density_of_squared};
use readerlab_nn::split::BatchSplit;
use readerlab_nn::{Adam, Float, Network, Policy, PolicyReplica, Srdn, SrdnReplica};
use readerlab_scenario::LearnerConfig;

use crate::episode::Episode;
use crate::normalize::ObservationNorm;
use crate::replay::{EpisodeHandle, JointReplay, Sample};
use crate::shared::{
    ActionRange, Behaviour, CheckpointFile, LearnError, LearningAlgorithm, MeanExtent, MeanMap, PolicyDensity, StepStats, adam_config, gather_padded,
    load_network, load_optimizer, net_config, resize,
};
use crate::targets::{DemoWeight, EpisodeTargets, Source, TargetInputs, TargetParams, TraceRatio, critic_bias_against_returns};

/// The number of parts every sampled batch is split into (see the module documentation). It is
/// fixed, not the number of threads, so that a learning step's result does not depend on how
/// many threads run it: the split, the generators of the `u_i` and the order of the gradient
/// sums are those of the parts. Two parts keep two cores busy, which is what the learner has.
pub const PARTS: usize = 2;

/// The sampled batch of one learning step: the samples, their split into [`PARTS`] parts, and
/// the new priorities.
#[derive(Clone, Debug)]
pub struct BatchWorkspace<F> {
    /// The sampled episodes, in sampled order.
    pub samples: Vec<Sample>,
    /// The parts, in part order; together they hold every sampled episode once.
    pub parts: Vec<PartWorkspace<F>>,
    /// New priorities of the sampled episodes, in sampled order (as the parts computed them).
    pub priorities: Vec<(EpisodeHandle, f64)>,
    /// `L + 1` of every sampled episode (what the split balances).
    lengths: Vec<usize>,
}

/// One part of a batch: its episodes as a padded, time-major batch of their own, and
/// everything derived from them. Column `j` is the batch's episode `seqs[j]`.
#[derive(Clone, Debug)]
pub struct PartWorkspace<F> {
    /// Indices of its episodes in [`BatchWorkspace::samples`], increasing.
    pub seqs: Vec<usize>,
    /// Rows `T + 1` (its longest episode's length plus its final observation; 0 for a part
    /// without episodes) and columns `b` (its episodes).
    pub rows: usize,
    pub columns: usize,
    /// Its samples (`samples[j]` is the batch's sample `seqs[j]`).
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
    /// The SRDN's action inputs `[T+1, b, K, act]`: the taken action, then the `n` samples
    /// (zero past an episode's observation steps).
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
    /// New priorities of its episodes.
    pub priorities: Vec<(EpisodeHandle, f64)>,
    /// Gradients of the loss with respect to the outputs.
    pub d_mu: Vec<F>,
    pub d_v: Vec<F>,
    pub d_q: Vec<F>,
    /// Seed of its generator of the `u_i` for this step (see [`Reader::forward`]).
    pub seed: u64,
    /// Its critic and policy losses, from the last [`Reader::batch_loss`] or learning step.
    pub critic_loss: f64,
    pub policy_loss: f64,
    /// `Σ (Q̃(X_t, a_t) − G_t)` over its experience steps and their count, from the last
    /// [`Reader::compute_targets`] (a signal of [`StepStats`], not part of any loss).
    q_minus_return: (f64, usize),
    series: Series,
    /// Activations and parameter gradients of its passes through the networks.
    policy_replica: PolicyReplica<F>,
    /// The average policy's pass and its mean `μ̄` `[T+1, b, act]` (only with a trust region).
    average_replica: PolicyReplica<F>,
    mu_average: Vec<F>,
    srdn_replica: SrdnReplica<F>,
    target_replica: SrdnReplica<F>,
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

/// What the parts of a step read and share: the networks' parameters and the constants.
struct Shared<'a, F> {
    policy: &'a Policy<F>,
    srdn: &'a Srdn<F>,
    target: &'a Srdn<F>,
    average: Option<&'a Policy<F>>,
    mean_map: &'a MeanMap,
    cloning_term: &'a CloningTerm,
    density: &'a PolicyDensity,
    obs_norm: &'a ObservationNorm,
    config: &'a LearnerConfig,
    obs_dim: usize,
    act_dim: usize,
}

impl<F> Shared<'_, F> {
    /// Actions per step fed to the SRDN: the taken one and `n` samples.
    fn actions_per_step(&self) -> usize {
        1 + self.config.advantage_samples.max(1)
    }
}

/// READER's networks, optimisers and the learning step.
#[derive(Clone, Debug)]
pub struct Reader<F> {
    pub config: LearnerConfig,
    pub policy: Policy<F>,
    pub srdn: Srdn<F>,
    pub target: Srdn<F>,
    /// The average policy of the trust region (docs/algorithm.md, Losses, `trust_region`):
    /// present exactly when `trust_region` > 0.
    pub average: Option<Policy<F>>,
    pub policy_optimizer: Adam<F>,
    pub value_optimizer: Adam<F>,
    pub mean_map: MeanMap,
    /// The action bounds, for the policy-mean signals of [`StepStats`].
    action_range: ActionRange,
    /// The option `demo_bc_weight` and its targets' bounds.
    cloning_term: CloningTerm,
    /// The log-density of stored actions (option `log_density`).
    pub density: PolicyDensity,
    /// What the networks see of an observation (identity unless `observation_norm` asks).
    pub obs_norm: ObservationNorm,
    /// Threads the [`PARTS`] parts of a learning step run on: 1 (the default) runs them one
    /// after the other on the calling thread, 2 or more runs them concurrently. It changes the
    /// speed only, never the results; it is not part of the learned state (the caller sets it).
    pub threads: usize,
    /// Off during the value warm-up ([`LearningAlgorithm::set_policy_updates`]); set by the
    /// training loop before every step from its step count, so not part of the learned state.
    policy_updates: bool,
    observation_size: usize,
    action_size: usize,
    pub batch: BatchWorkspace<F>,
    /// The minibatch of behaviour cloning.
    cloning: crate::cloning::CloningBatch<F>,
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
        demo_weight: match config.demo_weight {
            readerlab_scenario::DemoWeight::Density => DemoWeight::Density,
            readerlab_scenario::DemoWeight::DthRoot => DemoWeight::DthRoot,
            readerlab_scenario::DemoWeight::One => DemoWeight::One,
        },
    }
}

impl<F: Float> Reader<F> {
    /// Fresh networks initialised from `rng`; the target SRDN starts equal to the online one
    /// (Algorithm 1: θ'_v = θ_v).
    pub fn new<R: Rng + ?Sized>(
        config: LearnerConfig,
        observation_size: usize,
        action_size: usize,
        action_low: &[f32],
        action_high: &[f32],
        rng: &mut R,
    ) -> Self {
        let net = net_config(&config, observation_size, action_size);
        let policy = Policy::new(net, rng);
        let srdn = Srdn::new(net, rng);
        let target = srdn.clone();
        let average = (config.trust_region > 0.0).then(|| policy.clone());
        let policy_optimizer = Adam::for_store(adam_config(&config, config.policy_learning_rate), policy.params());
        let value_optimizer = Adam::for_store(adam_config(&config, config.value_learning_rate), srdn.params());
        let action_range = ActionRange::new(action_low, action_high);
        let mean_map = MeanMap::new(config.mean_bound, &action_range);
        let cloning_term = CloningTerm::new(&config, &action_range);
        let density = PolicyDensity::new(config.log_density, &action_range);
        let batch = BatchWorkspace {
            samples: Vec::new(),
            parts: (0..PARTS).map(|_| PartWorkspace::new(&policy, &srdn)).collect(),
            priorities: Vec::new(),
            lengths: Vec::new(),
        };
        let cloning = crate::cloning::CloningBatch::default();
        let obs_norm = ObservationNorm::identity();
        Reader {
            config,
            policy,
            srdn,
            target,
            average,
            policy_optimizer,
            value_optimizer,
            mean_map,
            action_range,
            cloning_term,
            density,
            obs_norm,
            threads: 1,
            policy_updates: true,
            observation_size,
            action_size,
            batch,
            cloning,
        }
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// One learning step (Algorithm 1, inner loop). `rng` draws the batch, then one seed per
    /// part for the `u_i` (see [`Reader::forward`]). The parts run on [`Reader::threads`]
    /// threads; the result does not depend on it.
    pub fn learning_step<R: Rng + ?Sized>(&mut self, replay: &mut JointReplay, rng: &mut R) -> Result<StepStats, LearnError> {
        let mut samples = std::mem::take(&mut self.batch.samples);
        replay.sample_with_demo_share_into(rng, self.config.batch_size, self.config.demo_share, &mut samples)?;
        self.batch.samples = samples;
        self.split_batch(replay);
        self.draw_seeds(rng);
        let view: &JointReplay = replay;
        self.for_each_part(|part, shared, samples| {
            part.fill(view, samples, shared);
            part.forward(shared);
            part.compute_targets(view, shared);
            part.loss(shared);
            if part.critic_loss.is_finite() && part.policy_loss.is_finite() {
                part.backward(shared);
            }
        });
        self.collect_priorities();
        let (critic_loss, policy_loss) = self.summed_losses();
        for (which, value) in [("critic loss", critic_loss), ("policy loss", policy_loss)] {
            if !value.is_finite() {
                return Err(LearnError::NonFinite { which, value });
            }
        }
        self.collect_gradients();
        let (policy_grad_norm, value_grad_norm) = self.optimizer_steps()?;
        replay.update_priorities(&self.batch.priorities)?;
        let mut stats = self.batch_stats();
        stats.critic_loss = critic_loss;
        stats.policy_loss = policy_loss;
        stats.policy_grad_norm = policy_grad_norm;
        stats.value_grad_norm = value_grad_norm;
        Ok(stats)
    }

    /// Split the sampled episodes into the [`PARTS`] parts ([`BatchSplit::balanced`] on their
    /// observation steps `L + 1`: nearly equal work, a function of the lengths alone).
    fn split_batch(&mut self, replay: &JointReplay) {
        let batch = &mut self.batch;
        batch.lengths.clear();
        batch.lengths.extend(batch.samples.iter().map(|s| replay.get(s.handle).expect("a sampled episode is in the replay").len() + 1));
        let rows = batch.lengths.iter().copied().max().unwrap_or(0);
        let split = BatchSplit::balanced(&batch.lengths, rows, PARTS);
        for (part, sub) in batch.parts.iter_mut().zip(split.parts()) {
            part.seqs.clear();
            part.seqs.extend_from_slice(sub.seqs());
        }
    }

    /// One seed per part, in part order, for the part's generator of the `u_i` this step.
    fn draw_seeds<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        for part in &mut self.batch.parts {
            part.seed = rng.next_u64();
        }
    }

    /// Runs `work` on every part with what the parts share: one part after the other when
    /// [`Reader::threads`] is 1, concurrently otherwise.
    fn for_each_part<W>(&mut self, work: W)
    where
        W: Fn(&mut PartWorkspace<F>, &Shared<'_, F>, &[Sample]) + Sync,
    {
        let threads = self.threads;
        let Reader { config, policy, srdn, target, average, mean_map, cloning_term, density, obs_norm, observation_size, action_size, batch, .. } = self;
        let average = average.as_ref();
        let shared =
            Shared { policy, srdn, target, average, mean_map, cloning_term, density, obs_norm, config, obs_dim: *observation_size, act_dim: *action_size };
        let samples = &batch.samples[..];
        run_parts(threads, &mut batch.parts, |part| work(part, &shared, samples));
    }

    /// Split the sampled episodes into the parts and gather each part's episodes into its padded
    /// time-major arrays (docs/design.md: a batch is a gather plus padding).
    pub fn fill_batch(&mut self, replay: &JointReplay) {
        self.split_batch(replay);
        self.for_each_part(|part, shared, samples| part.fill(replay, samples, shared));
    }

    /// One epoch of behaviour cloning over the demonstrations (docs/algorithm.md, Training loop,
    /// step 1): minibatches of `batch_size` episodes in a shuffled order, the loss the mean
    /// squared error `|μ(X_t) − a_t|²` over their steps, full BPTT, one `optimizer` step per
    /// minibatch. Returns the epoch's mean loss.
    pub fn behaviour_cloning_epoch<R: Rng + ?Sized>(&mut self, demos: &[Episode], optimizer: &mut Adam<F>, rng: &mut R) -> f64 {
        let sizes = (self.observation_size, self.action_size, self.config.batch_size);
        let loss = crate::cloning::behaviour_cloning_epoch(&mut self.policy, (&self.mean_map, &self.obs_norm), sizes, demos, optimizer, rng, &mut self.cloning);
        // The trust region keeps RL near the policy it starts from: the cloned one.
        if let Some(average) = &mut self.average {
            average.soft_update_from(&self.policy, F::ZERO).expect("the average policy has the policy's shape");
        }
        loss
    }

    /// Networks forward over the batch (docs/algorithm.md, Networks): `μ` for every observation, the
    /// SRDN's actions `[a_t, u_1..u_n]` with `u_i ~ N(μ_t, σ²)` drawn fresh (no gradient flows
    /// through them), the online SRDN's `V`, `Q̃` and the target SRDN's `V'`, `Q̃'`. `rng` gives
    /// one seed per part, in part order; each part draws its `u_i` from its own generator
    /// (ChaCha8 from that seed).
    pub fn forward<R: Rng + ?Sized>(&mut self, rng: &mut R) {
        self.draw_seeds(rng);
        self.for_each_part(|part, shared, _| part.forward(shared));
    }

    /// The online and target SRDN on the batch's observations and (fixed) action inputs.
    pub fn run_value_networks(&mut self) {
        self.for_each_part(|part, shared, _| part.run_value_networks(shared));
    }

    /// The policy alone on the batch (for the gradient check, which holds the actions fixed).
    pub fn run_policy(&mut self) {
        self.for_each_part(|part, shared, _| part.run_policy(shared));
    }

    /// Per episode (docs/algorithm.md, Targets): `Q_ret` for experience and `Q0` for demonstrations,
    /// `V_target`, the truncated weight `ρ̄` (with the density itself for demonstrations), `δ` and
    /// the episode's new priority `η·max δ + (1 − η)·mean δ`. These are constants of the losses.
    pub fn compute_targets(&mut self, replay: &JointReplay) {
        self.for_each_part(|part, shared, _| part.compute_targets(replay, shared));
        self.collect_priorities();
    }

    /// The losses of the batch ([`batch_loss`] of every part, docs/algorithm.md, Losses) and their
    /// gradients with respect to the outputs: `(critic, policy)`, summed in part order.
    pub fn batch_loss(&mut self) -> (f64, f64) {
        self.for_each_part(|part, shared, _| part.loss(shared));
        self.summed_losses()
    }

    /// ∂L/∂θ for both networks from the output gradients of [`batch_loss`]: each part's into
    /// its replicas, then summed into the stores' gradient buffers (zeroed first) in part order.
    pub fn backward(&mut self) {
        self.for_each_part(|part, shared, _| part.backward(shared));
        self.collect_gradients();
    }

    /// The stores' gradients := Σ over the parts, in part order, of their replicas' gradients.
    fn collect_gradients(&mut self) {
        self.policy.params_mut().zero_grad();
        self.srdn.params_mut().zero_grad();
        for part in self.batch.parts.iter().filter(|p| p.columns > 0) {
            self.policy.add_grads_from(&part.policy_replica);
            self.srdn.add_grads_from(&part.srdn_replica);
        }
    }

    /// One Adam step on each network from the gradients in the stores, then the soft target
    /// update `θ'_v ← β·θ'_v + (1 − β)·θ_v` (Algorithm 1; docs/algorithm.md, Losses: "one step on
    /// each per learning step"). Nothing is applied if a gradient is not finite.
    fn optimizer_steps(&mut self) -> Result<(f64, f64), LearnError> {
        let policy_norm = self.policy.params().grad_norm();
        let value_norm = self.srdn.params().grad_norm();
        for (which, value) in [("policy gradient", policy_norm), ("value gradient", value_norm)] {
            if !value.is_finite() {
                return Err(LearnError::NonFinite { which, value });
            }
        }
        if self.policy_updates {
            self.policy_optimizer.step(self.policy.params_mut());
        }
        self.value_optimizer.step(self.srdn.params_mut());
        let beta = F::from_f64(self.config.target_update_ratio);
        self.target.soft_update_from(&self.srdn, beta).expect("the target SRDN has the online SRDN's shape");
        if let Some(average) = &mut self.average {
            // θ̄ ← α·θ̄ + (1 − α)·θ (docs/algorithm.md, Losses, `trust_region`).
            let alpha = F::from_f64(self.config.average_policy_decay);
            average.soft_update_from(&self.policy, alpha).expect("the average policy has the policy's shape");
        }
        Ok((policy_norm, value_norm))
    }

    /// The parts' losses summed in part order.
    fn summed_losses(&self) -> (f64, f64) {
        self.batch.parts.iter().fold((0.0, 0.0), |(c, p), part| (c + part.critic_loss, p + part.policy_loss))
    }

    /// The parts' new priorities back in sampled order.
    fn collect_priorities(&mut self) {
        let batch = &mut self.batch;
        batch.priorities.clear();
        batch.priorities.extend(batch.samples.iter().map(|s| (s.handle, f64::NAN)));
        for part in &batch.parts {
            for (&i, &priority) in part.seqs.iter().zip(&part.priorities) {
                batch.priorities[i] = priority;
            }
        }
    }

    fn batch_stats(&self) -> StepStats {
        let (mut td, mut td_n) = (0.0, 0usize);
        let (mut rho_e, mut n_e, mut rho_d, mut n_d) = (0.0, 0usize, 0.0, 0usize);
        let mut demonstrations = 0;
        let mut extent = MeanExtent::default();
        let (mut bias, mut bias_n) = (0.0, 0usize);
        let act_dim = self.action_size;
        for part in &self.batch.parts {
            let b = part.columns;
            bias += part.q_minus_return.0;
            bias_n += part.q_minus_return.1;
            for j in 0..b {
                for t in 0..part.steps[j] {
                    let cell = t * b + j;
                    self.action_range.measure(&part.mu[cell * act_dim..(cell + 1) * act_dim], &mut extent);
                    td += (part.q_target[cell] - part.q[cell]).abs();
                    td_n += 1;
                    if part.is_demo[j] {
                        rho_d += part.rho_bar[cell];
                        n_d += 1;
                    } else {
                        rho_e += part.rho_bar[cell];
                        n_e += 1;
                    }
                }
            }
            demonstrations += part.is_demo.iter().filter(|&&d| d).count();
        }
        let mean = |s: f64, n: usize| if n > 0 { s / n as f64 } else { f64::NAN };
        let (mean_abs_mu, mu_saturation) = extent.means();
        StepStats {
            mean_abs_td: mean(td, td_n),
            mean_rho_experience: mean(rho_e, n_e),
            mean_rho_demonstration: mean(rho_d, n_d),
            demonstrations,
            demo_share: mean(demonstrations as f64, self.batch.samples.len()),
            mean_abs_mu,
            mu_saturation,
            q_minus_return: mean(bias, bias_n),
            ..StepStats::default()
        }
    }
}

impl<F: Float> PartWorkspace<F> {
    /// An empty part with replicas of `policy` and `srdn` (the latter serves the target SRDN
    /// too: it has the same sizes).
    fn new(policy: &Policy<F>, srdn: &Srdn<F>) -> Self {
        PartWorkspace {
            seqs: Vec::new(),
            rows: 0,
            columns: 0,
            samples: Vec::new(),
            steps: Vec::new(),
            observation_steps: Vec::new(),
            is_demo: Vec::new(),
            weights: Vec::new(),
            observations: Vec::new(),
            taken: Vec::new(),
            mu: Vec::new(),
            actions: Vec::new(),
            v: Vec::new(),
            q: Vec::new(),
            v_next: Vec::new(),
            q_next: Vec::new(),
            q_target: Vec::new(),
            v_target: Vec::new(),
            rho_bar: Vec::new(),
            baseline: Vec::new(),
            priorities: Vec::new(),
            d_mu: Vec::new(),
            d_v: Vec::new(),
            d_q: Vec::new(),
            seed: 0,
            critic_loss: 0.0,
            policy_loss: 0.0,
            q_minus_return: (0.0, 0),
            series: Series::default(),
            policy_replica: policy.replica(),
            average_replica: policy.replica(),
            mu_average: Vec::new(),
            srdn_replica: srdn.replica(),
            target_replica: srdn.replica(),
        }
    }

    /// Its samples (the batch's `samples[seqs[j]]`) and their episodes into its arrays.
    fn fill(&mut self, replay: &JointReplay, samples: &[Sample], shared: &Shared<'_, F>) {
        self.samples.clear();
        self.samples.extend(self.seqs.iter().map(|&i| samples[i]));
        self.weights.clear();
        self.weights.extend(self.samples.iter().map(|s| s.weight));
        let episodes: Vec<&Episode> = self.samples.iter().map(|s| replay.get(s.handle).expect("a sampled episode is in the replay")).collect();
        self.gather(&episodes, (shared.obs_dim, shared.obs_norm), shared.act_dim);
    }

    /// Observations, taken actions and lengths of `episodes` into the padded arrays.
    fn gather(&mut self, episodes: &[&Episode], observation: (usize, &ObservationNorm), act_dim: usize) {
        self.columns = episodes.len();
        self.rows = gather_padded(episodes, observation, act_dim, &mut self.observations, &mut self.taken);
        self.steps.clear();
        self.steps.extend(episodes.iter().map(|e| e.len()));
        self.observation_steps.clear();
        self.observation_steps.extend(episodes.iter().map(|e| e.len() + 1));
        self.is_demo.clear();
        self.is_demo.extend(episodes.iter().map(|e| e.is_demo()));
    }

    /// [`Reader::forward`] on this part (docs/algorithm.md, Networks): `μ`, the SRDN's actions
    /// `[a_t, u_1..u_n]` with `u_i ~ N(μ_t, σ²)` from the part's generator (seeded by `seed`),
    /// drawn over the episodes' observation steps only, then both SRDNs.
    fn forward(&mut self, shared: &Shared<'_, F>) {
        if self.columns == 0 {
            return;
        }
        self.run_policy(shared);
        let (rows, b, act_dim, k) = (self.rows, self.columns, shared.act_dim, shared.actions_per_step());
        let sigma = shared.config.action_variance.sqrt();
        resize(&mut self.actions, rows * b * k * act_dim);
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut normals = NormalStream::default();
        for t in 0..rows {
            for j in (0..b).filter(|&j| t < self.observation_steps[j]) {
                let cell = t * b + j;
                let mu = &self.mu[cell * act_dim..(cell + 1) * act_dim];
                let row = &mut self.actions[cell * k * act_dim..(cell + 1) * k * act_dim];
                row[..act_dim].copy_from_slice(&self.taken[cell * act_dim..(cell + 1) * act_dim]);
                for u in row[act_dim..].chunks_exact_mut(act_dim) {
                    for (x, &m) in u.iter_mut().zip(mu) {
                        *x = F::from_f64(m.to_f64() + sigma * normals.next(&mut rng));
                    }
                }
            }
        }
        self.run_value_networks(shared);
    }

    /// The policy's `μ = map(raw)` over the part (docs/algorithm.md, Networks; option `mean_bound`).
    fn run_policy(&mut self, shared: &Shared<'_, F>) {
        if self.columns == 0 {
            return;
        }
        let raw = self.policy_replica.forward(shared.policy, &self.observations, self.rows, self.columns, &self.observation_steps);
        resize(&mut self.mu, raw.len());
        shared.mean_map.apply(raw, &mut self.mu);
        if let Some(average) = shared.average {
            let raw = self.average_replica.forward(average, &self.observations, self.rows, self.columns, &self.observation_steps);
            resize(&mut self.mu_average, raw.len());
            shared.mean_map.apply(raw, &mut self.mu_average);
        }
    }

    /// The online SRDN's `V`, `Q̃` and the target SRDN's `V'`, `Q̃'` over the part
    /// (docs/algorithm.md, Networks).
    fn run_value_networks(&mut self, shared: &Shared<'_, F>) {
        if self.columns == 0 {
            return;
        }
        let (rows, b, k) = (self.rows, self.columns, shared.actions_per_step());
        let online = self.srdn_replica.forward(shared.srdn, &self.observations, &self.actions, rows, b, k, &self.observation_steps);
        copy_f64(online.v, &mut self.v);
        copy_f64(online.q, &mut self.q);
        let target = self.target_replica.forward_no_grad(shared.target, &self.observations, &self.actions, rows, b, k, &self.observation_steps);
        copy_f64(target.v, &mut self.v_next);
        copy_f64(target.q, &mut self.q_next);
    }

    /// [`Reader::compute_targets`] on this part (docs/algorithm.md, Targets).
    fn compute_targets(&mut self, replay: &JointReplay, shared: &Shared<'_, F>) {
        let params = target_params(shared.config);
        let (rows, b, act_dim) = (self.rows, self.columns, shared.act_dim);
        let variance = shared.config.action_variance;
        for buffer in [&mut self.q_target, &mut self.v_target, &mut self.rho_bar, &mut self.baseline] {
            buffer.clear();
            buffer.resize(rows * b, f64::NAN);
        }
        self.priorities.clear();
        self.q_minus_return = (0.0, 0);
        let mut mu64 = vec![0.0; act_dim];
        for j in 0..b {
            let handle = self.samples[j].handle;
            let episode = replay.get(handle).expect("a sampled episode is in the replay");
            let steps = episode.len();
            let s = &mut self.series;
            let column = |source: &[f64], out: &mut Vec<f64>, n: usize| {
                out.clear();
                out.extend((0..n).map(|t| source[t * b + j]));
            };
            column(&self.v_next, &mut s.v_next, steps + 1);
            column(&self.q_next, &mut s.q_next, steps);
            column(&self.v, &mut s.v, steps);
            column(&self.q, &mut s.q, steps);
            s.log_pi.clear();
            for t in 0..steps {
                for (m, &x) in mu64.iter_mut().zip(&self.mu[(t * b + j) * act_dim..(t * b + j + 1) * act_dim]) {
                    *m = x.to_f64();
                }
                s.log_pi.push(shared.density.log_density(episode.action(t), &mu64, variance));
            }
            let source = match (episode.is_demo(), episode.behaviour_log_probs()) {
                (false, Some(log_mu)) => Source::Experience { log_mu },
                _ => Source::Demonstration,
            };
            if let Source::Experience { .. } = source {
                let (sum, n) = critic_bias_against_returns(episode.rewards(), &s.q, &s.v_next, params.gamma, episode.terminated());
                self.q_minus_return.0 += sum;
                self.q_minus_return.1 += n;
            }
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
                self.q_target[cell] = s.targets.q_target[t];
                self.rho_bar[cell] = s.targets.policy_weight[t];
                self.baseline[cell] = s.v[t];
                if let Some(&v) = s.targets.v_target.get(t) {
                    self.v_target[cell] = v;
                }
            }
            self.priorities.push((handle, s.targets.priority));
        }
    }

    /// [`batch_loss`] of the part (docs/algorithm.md, Losses), kept in `critic_loss`, `policy_loss`.
    fn loss(&mut self, shared: &Shared<'_, F>) {
        (self.critic_loss, self.policy_loss) = batch_loss(self, shared.act_dim, shared.config.action_variance, shared.cloning_term, shared.density);
        if shared.average.is_some() {
            self.apply_trust_region(shared);
        }
    }

    /// Each step's `∂L/∂μ` projected onto ACER's trust region around the average policy's `μ̄`
    /// (docs/algorithm.md, Losses, `trust_region`; [`crate::trust_region`]). After this `d_mu`
    /// is no longer the gradient of the policy loss, but the direction the policy is moved in.
    ///
    /// The region is per sample, as ACER's: the step's gradient is projected without its
    /// episode's replay weight `w_i` (`d_mu / w_i`, then scaled back), so that δ means the same
    /// whatever the buffer's size (`w_i = 1/(N·P(i))` shrinks as N grows).
    fn apply_trust_region(&mut self, shared: &Shared<'_, F>) {
        let (b, d) = (self.columns, shared.act_dim);
        let (variance, delta) = (shared.config.action_variance, shared.config.trust_region);
        let (mut mu, mut average, mut k, mut g) = (vec![0.0; d], vec![0.0; d], vec![0.0; d], vec![0.0; d]);
        for j in 0..b {
            let w = self.weights[j];
            if w <= 0.0 {
                continue;
            }
            for t in 0..self.steps[j] {
                let at = (t * b + j) * d;
                for i in 0..d {
                    mu[i] = self.mu[at + i].to_f64();
                    average[i] = self.mu_average[at + i].to_f64();
                    g[i] = self.d_mu[at + i].to_f64() / w;
                }
                crate::trust_region::kl_gradient(&mu, &average, variance, &mut k);
                if crate::trust_region::project_onto_trust_region(&mut g, &k, delta) > 0.0 {
                    for (d_mu, &g) in self.d_mu[at..at + d].iter_mut().zip(&g) {
                        *d_mu = F::from_f64(g * w);
                    }
                }
            }
        }
    }

    /// ∂L/∂θ of the part's losses from its output gradients, into its replicas' gradients
    /// (zeroed first): through the mean map, then BPTT through the policy and the SRDN.
    fn backward(&mut self, shared: &Shared<'_, F>) {
        self.policy_replica.zero_grad();
        self.srdn_replica.zero_grad();
        if self.columns == 0 {
            return;
        }
        shared.mean_map.backward(&self.mu, &mut self.d_mu);
        self.policy_replica.backward(shared.policy, &self.d_mu);
        self.srdn_replica.backward(shared.srdn, &self.d_v, &self.d_q);
    }
}

/// Runs `work` on every part: one after the other on the calling thread when `threads ≤ 1`,
/// otherwise on `min(threads, parts)` threads (the calling one included), each taking a run of
/// consecutive parts. A part's work reads only its own workspace and what all parts share, so
/// the outcome does not depend on `threads`.
fn run_parts<F: Float, W>(threads: usize, parts: &mut [PartWorkspace<F>], work: W)
where
    W: Fn(&mut PartWorkspace<F>) + Sync,
{
    let groups = threads.clamp(1, parts.len().max(1));
    if groups == 1 {
        parts.iter_mut().for_each(work);
        return;
    }
    let size = parts.len().div_ceil(groups);
    let work = &work;
    std::thread::scope(|scope| {
        let mut chunks = parts.chunks_mut(size);
        let first = chunks.next();
        let others: Vec<_> = chunks.map(|chunk| scope.spawn(move || chunk.iter_mut().for_each(work))).collect();
        if let Some(first) = first {
            first.iter_mut().for_each(work);
        }
        for handle in others {
            if let Err(panic) = handle.join() {
                std::panic::resume_unwind(panic);
            }
        }
    });
}

/// The losses of one batch (or one part of it) and their gradients with respect to the
/// networks' outputs (docs/algorithm.md, "Losses for one batch of episodes i with weights w_i"),
/// targets held constant:
///
/// - critic, experience: `w·Σ_t (Q_ret − Q̃)² + w·Σ_t (V_target − V)²`;
/// - critic, demonstration: `w·Σ_t (Q0 − Q̃)²`;
/// - policy: `−w·Σ_t ρ̄_t·log π(a_t|X_t)·(Q_target − V(X_t))`, with `ρ̄` and `V` constants.
///
/// Fills `d_mu`, `d_v`, `d_q` (zero at padded steps) and returns `(critic, policy)`. The
/// batch's losses are the sums over its parts ([`Reader::batch_loss`]).
pub fn batch_loss<F: Float>(
    batch: &mut PartWorkspace<F>,
    action_size: usize,
    variance: f64,
    cloning_term: &CloningTerm,
    density: &PolicyDensity,
) -> (f64, f64) {
    let (rows, b) = (batch.rows, batch.columns);
    resize(&mut batch.d_mu, rows * b * action_size);
    resize(&mut batch.d_v, rows * b);
    resize(&mut batch.d_q, rows * b);
    let (mut critic, mut policy) = (0.0, 0.0);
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
            // option `demo_bc_weight` (docs/algorithm.md, Losses): + λ·w·|ã − μ|² on a
            // demonstration step, ã the action clipped to the cloning term's bounds,
            // ∂/∂μ = −2·λ·w·(ã − μ).
            let cloning = if batch.is_demo[j] { cloning_term.weight * w } else { 0.0 };
            // option `log_density = "clipped"`: a clipped element contributes its log-mass
            // beyond the bound and that mass's derivative in μ instead.
            let (mut squared, mut inside, mut tails, mut cloning_squared) = (0.0, 0, 0.0, 0.0);
            for i in 0..action_size {
                let (taken, mu) = (batch.taken[at + i].to_f64(), batch.mu[at + i].to_f64());
                let gradient = match density.tail(i, taken, mu, variance) {
                    Some((log_mass, d_log_mass)) => {
                        tails += log_mass;
                        -coefficient * d_log_mass
                    }
                    None => {
                        let diff = taken - mu;
                        squared += diff * diff;
                        inside += 1;
                        -coefficient * diff / variance
                    }
                };
                batch.d_mu[at + i] = F::from_f64(if cloning > 0.0 {
                    let towards = cloning_term.target(i, taken) - mu;
                    cloning_squared += towards * towards;
                    gradient - 2.0 * cloning * towards
                } else {
                    gradient
                });
            }
            let log_pi = log_density_of_squared(squared, inside, variance) + tails;
            policy -= coefficient * log_pi;
            if cloning > 0.0 {
                policy += cloning * cloning_squared;
            }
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

/// The option `demo_bc_weight` with its target (docs/algorithm.md, Losses, `demo_bc_weight`,
/// `demo_bc_target_limit`): λ, and per action element the interval `c ± m·h` the demonstrated
/// action is clipped to before the squared error (none when `m` = 1).
#[derive(Clone, Debug, PartialEq)]
pub struct CloningTerm {
    pub weight: f64,
    bounds: Option<Vec<(f64, f64)>>,
}

impl CloningTerm {
    pub fn new(config: &LearnerConfig, range: &ActionRange) -> Self {
        let m = config.demo_bc_target_limit;
        let bounds = (m < 1.0).then(|| range.centre.iter().zip(&range.half).map(|(&c, &h)| (c - m * h, c + m * h)).collect());
        CloningTerm { weight: config.demo_bc_weight, bounds }
    }

    /// The target `ã` for the demonstrated action element `a` of dimension `i`.
    pub fn target(&self, i: usize, a: f64) -> f64 {
        match &self.bounds {
            Some(bounds) => a.clamp(bounds[i].0, bounds[i].1),
            None => a,
        }
    }
}

fn copy_f64<F: Float>(source: &[F], out: &mut Vec<f64>) {
    out.clear();
    out.extend(source.iter().map(|x| x.to_f64()));
}

/// READER in the training loop: its checkpoint is the policy, the SRDN, the target SRDN and the
/// two Adam states.
impl LearningAlgorithm for Reader<f32> {
    fn config(&self) -> &LearnerConfig {
        &self.config
    }

    fn behaviour(&self) -> Behaviour<'_> {
        Behaviour { policy: &self.policy, mean_map: &self.mean_map, obs_norm: &self.obs_norm, variance: self.config.action_variance, density: &self.density }
    }

    fn observation_norm_mut(&mut self) -> &mut ObservationNorm {
        &mut self.obs_norm
    }

    fn policy_learning_rate(&self) -> f64 {
        self.policy_optimizer.config.lr
    }

    fn set_policy_learning_rate(&mut self, rate: f64) {
        self.policy_optimizer.config.lr = rate;
    }

    fn set_policy_updates(&mut self, on: bool) {
        self.policy_updates = on;
    }

    fn learning_step(&mut self, replay: &mut JointReplay, rng: &mut dyn Rng) -> Result<StepStats, LearnError> {
        Reader::learning_step(self, replay, rng)
    }

    fn behaviour_cloning_epoch(&mut self, demos: &[Episode], optimizer: &mut Adam<f32>, rng: &mut dyn Rng) -> f64 {
        Reader::behaviour_cloning_epoch(self, demos, optimizer, rng)
    }

    fn network_files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, readerlab_nn::NnError> {
        let mut files = vec![
            ("policy.safetensors", self.policy.to_safetensors()?),
            ("srdn.safetensors", self.srdn.to_safetensors()?),
            ("target_srdn.safetensors", self.target.to_safetensors()?),
            ("policy_adam.safetensors", self.policy_optimizer.to_safetensors(self.policy.params().layout())?),
            ("value_adam.safetensors", self.value_optimizer.to_safetensors(self.srdn.params().layout())?),
        ];
        if let Some(average) = &self.average {
            files.push(("average_policy.safetensors", average.to_safetensors()?));
        }
        Ok(files)
    }

    fn restore_networks(&mut self, file: CheckpointFile<'_, '_>) -> Result<(), String> {
        load_network(&mut self.policy, file, "policy.safetensors")?;
        load_network(&mut self.srdn, file, "srdn.safetensors")?;
        load_network(&mut self.target, file, "target_srdn.safetensors")?;
        load_optimizer(&mut self.policy_optimizer, self.policy.params().layout(), file, "policy_adam.safetensors")?;
        load_optimizer(&mut self.value_optimizer, self.srdn.params().layout(), file, "value_adam.safetensors")?;
        if let Some(average) = &mut self.average {
            load_network(average, file, "average_policy.safetensors")?;
        }
        Ok(())
    }

    fn set_threads(&mut self, threads: usize) {
        self.threads = threads;
    }
}
