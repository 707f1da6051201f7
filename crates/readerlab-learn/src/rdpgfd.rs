//! RDPGfD, the baseline (docs/algorithm.md, "RDPGfD, the baseline (appendix)"): recurrent DDPG from
//! demonstrations over the same joint prioritized episodic replay as READER.
//!
//! A learning step:
//!
//! 1. [`Rdpgfd::learning_step`] samples `b` episodes by priority (the same buffer, the same batch
//!    size and importance weights as READER);
//! 2. [`Rdpgfd::compute_targets`]: the target policy's action `π'(X_{t+1})` and the target
//!    critic's `Q'(X_{t+1}, π'(X_{t+1}))`, then `y_t = r_t + γ·Q'(X_{t+1}, π'(X_{t+1}))` — nothing
//!    bootstrapped after a termination, the final observation's value after a truncation (as for
//!    READER, docs/algorithm.md, Targets);
//! 3. [`Rdpgfd::critic_loss`]: `Σ_i w_i·Σ_t (y_t − Q(X_t, a_t))²` and its gradient, the TD errors
//!    `δ_t = |y_t − Q|` and the episode priorities `η·max δ + (1 − η)·mean δ`;
//! 4. [`Rdpgfd::policy_loss`]: `−Σ_i w_i·Σ_t Q(X_t, π(X_t))`, whose gradient is RDPG's
//!    `∂Q/∂a · ∂π/∂θ` (BPTT through the critic to its action input, then through the policy);
//! 5. one Adam step on each network, then the soft updates `θ' ← β·θ' + (1 − β)·θ` of the target
//!    critic and the target policy.
//!
//! Both gradients are taken at the same parameters (the critic's step does not precede the
//! policy's gradient), so a step whose loss or gradient is not finite changes nothing. Experience
//! and demonstrations are treated alike: the deterministic policy gradient needs no behaviour
//! density. Exploration is `a = μ + N(0, σ²)` with READER's σ (the actor in [`crate::actor`]).
//! RDPGfD runs on one thread; `threads` is ignored.

use rand::Rng;
use readerlab_nn::{Adam, Float, Network, Policy, QNet};
use readerlab_scenario::LearnerConfig;

use crate::episode::Episode;
use crate::normalize::ObservationNorm;
use crate::replay::{EpisodeHandle, JointReplay, Sample};
use crate::shared::{
    ActionRange, Behaviour, CheckpointFile, LearnError, LearningAlgorithm, MeanExtent, MeanMap, PolicyDensity, StepStats, adam_config, gather_padded,
    load_network, load_optimizer, net_config, resize,
};
use crate::targets::episode_priority;

/// A sampled batch as padded time-major arrays, and what the step derives from it.
#[derive(Clone, Debug, Default)]
pub struct RdpgBatch<F> {
    pub samples: Vec<Sample>,
    /// Rows `T + 1` (longest episode plus its final observation) and columns `b`.
    pub rows: usize,
    pub columns: usize,
    /// Per episode: `L`, `L + 1`, demonstration?, bootstraps at its end (truncated), weight.
    pub steps: Vec<usize>,
    pub observation_steps: Vec<usize>,
    pub is_demo: Vec<bool>,
    pub bootstraps: Vec<bool>,
    pub weights: Vec<f64>,
    /// `[T+1, b, obs]`, `[T+1, b, act]` (taken actions, zero at the final observation), rewards
    /// `[T+1, b]` (zero past `L`).
    pub observations: Vec<F>,
    pub taken: Vec<F>,
    pub rewards: Vec<f64>,
    /// Critic targets `y_t` `[T+1, b]` (valid for `t < L`), constants of the critic loss.
    pub y: Vec<f64>,
    /// `Q(X_t, a_t)` of the online critic `[T+1, b]`.
    pub q: Vec<f64>,
    /// The policy's `μ_t` after the mean map, `[T+1, b, act]`.
    pub mu: Vec<F>,
    /// New priorities of the sampled episodes, in sampled order.
    pub priorities: Vec<(EpisodeHandle, f64)>,
    scratch: Vec<F>,
    d_q: Vec<F>,
    d_mu: Vec<F>,
    deltas: Vec<f64>,
}

/// RDPGfD's networks, optimisers and learning step.
#[derive(Clone, Debug)]
pub struct Rdpgfd<F> {
    pub config: LearnerConfig,
    pub policy: Policy<F>,
    pub target_policy: Policy<F>,
    pub critic: QNet<F>,
    pub target_critic: QNet<F>,
    pub policy_optimizer: Adam<F>,
    pub critic_optimizer: Adam<F>,
    pub mean_map: MeanMap,
    /// The action bounds, for the policy-mean signals of [`StepStats`].
    action_range: ActionRange,
    /// What the networks see of an observation (identity unless `observation_norm` asks).
    pub obs_norm: ObservationNorm,
    pub batch: RdpgBatch<F>,
    /// Off during the value warm-up ([`LearningAlgorithm::set_policy_updates`]).
    policy_updates: bool,
    observation_size: usize,
    action_size: usize,
}

impl<F: Float> Rdpgfd<F> {
    /// Fresh networks from `rng`; the targets start equal to the online networks.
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
        let critic = QNet::new(net, rng);
        let policy_optimizer = Adam::for_store(adam_config(&config, config.policy_learning_rate), policy.params());
        let critic_optimizer = Adam::for_store(adam_config(&config, config.value_learning_rate), critic.params());
        let action_range = ActionRange::new(action_low, action_high);
        let mean_map = MeanMap::new(config.mean_bound, &action_range);
        Rdpgfd {
            config,
            target_policy: policy.clone(),
            target_critic: critic.clone(),
            policy,
            critic,
            policy_optimizer,
            critic_optimizer,
            mean_map,
            action_range,
            obs_norm: ObservationNorm::identity(),
            batch: RdpgBatch::default(),
            policy_updates: true,
            observation_size,
            action_size,
        }
    }

    pub fn observation_size(&self) -> usize {
        self.observation_size
    }

    pub fn action_size(&self) -> usize {
        self.action_size
    }

    /// One learning step (see the module documentation).
    pub fn learning_step<R: Rng + ?Sized>(&mut self, replay: &mut JointReplay, rng: &mut R) -> Result<StepStats, LearnError> {
        let mut samples = std::mem::take(&mut self.batch.samples);
        replay.sample_with_demo_share_into(rng, self.config.batch_size, self.config.demo_share, &mut samples)?;
        self.batch.samples = samples;
        self.fill_batch(replay);
        self.compute_targets();
        let critic_loss = self.critic_loss();
        let policy_loss = self.policy_loss();
        for (which, value) in [("critic loss", critic_loss), ("policy loss", policy_loss)] {
            if !value.is_finite() {
                return Err(LearnError::NonFinite { which, value });
            }
        }
        let policy_grad_norm = self.policy.params().grad_norm();
        let value_grad_norm = self.critic.params().grad_norm();
        for (which, value) in [("policy gradient", policy_grad_norm), ("critic gradient", value_grad_norm)] {
            if !value.is_finite() {
                return Err(LearnError::NonFinite { which, value });
            }
        }
        if self.policy_updates {
            self.policy_optimizer.step(self.policy.params_mut());
        }
        self.critic_optimizer.step(self.critic.params_mut());
        let beta = F::from_f64(self.config.target_update_ratio);
        self.target_critic.soft_update_from(&self.critic, beta).expect("the target critic has the critic's shape");
        self.target_policy.soft_update_from(&self.policy, beta).expect("the target policy has the policy's shape");
        replay.update_priorities(&self.batch.priorities)?;
        Ok(self.batch_stats(critic_loss, policy_loss, policy_grad_norm, value_grad_norm))
    }

    /// Gather the sampled episodes into the batch's padded time-major arrays.
    pub fn fill_batch(&mut self, replay: &JointReplay) {
        let (obs_dim, act_dim) = (self.observation_size, self.action_size);
        let batch = &mut self.batch;
        let episodes: Vec<&Episode> = batch.samples.iter().map(|s| replay.get(s.handle).expect("a sampled episode is in the replay")).collect();
        let b = episodes.len();
        batch.rows = gather_padded(&episodes, (obs_dim, &self.obs_norm), act_dim, &mut batch.observations, &mut batch.taken);
        batch.columns = b;
        batch.steps.clear();
        batch.steps.extend(episodes.iter().map(|e| e.len()));
        batch.observation_steps.clear();
        batch.observation_steps.extend(episodes.iter().map(|e| e.len() + 1));
        batch.is_demo.clear();
        batch.is_demo.extend(episodes.iter().map(|e| e.is_demo()));
        batch.bootstraps.clear();
        batch.bootstraps.extend(episodes.iter().map(|e| e.bootstraps_at_end()));
        batch.weights.clear();
        batch.weights.extend(batch.samples.iter().map(|s| s.weight));
        batch.priorities.clear();
        batch.priorities.extend(batch.samples.iter().map(|s| (s.handle, f64::NAN)));
        batch.rewards.clear();
        batch.rewards.resize(batch.rows * b, 0.0);
        for (j, episode) in episodes.iter().enumerate() {
            for (t, &r) in episode.rewards().iter().enumerate() {
                batch.rewards[t * b + j] = r;
            }
        }
    }

    /// Critic targets (docs/algorithm.md, RDPGfD: `r_t + γ·Q'(X_{t+1}, π'(X_{t+1}))`): the target
    /// policy and the target critic over every observation, `X_L` included; at the last step
    /// of a terminated episode `y = r` (nothing is bootstrapped after a termination).
    pub fn compute_targets(&mut self) {
        let (rows, b, act_dim) = (self.batch.rows, self.batch.columns, self.action_size);
        let batch = &mut self.batch;
        let raw = self.target_policy.forward(&batch.observations, rows, b, &batch.observation_steps);
        resize(&mut batch.scratch, raw.len());
        self.mean_map.apply(raw, &mut batch.scratch);
        debug_assert_eq!(batch.scratch.len(), rows * b * act_dim);
        let q_next = self.target_critic.forward(&batch.observations, &batch.scratch, rows, b, &batch.observation_steps);
        let gamma = self.config.gamma;
        batch.y.clear();
        batch.y.resize(rows * b, f64::NAN);
        for j in 0..b {
            let steps = batch.steps[j];
            for t in 0..steps {
                let cell = t * b + j;
                let last = t + 1 == steps;
                let bootstrap = if last && !batch.bootstraps[j] { 0.0 } else { q_next[(t + 1) * b + j].to_f64() };
                batch.y[cell] = batch.rewards[cell] + gamma * bootstrap;
            }
        }
    }

    /// The critic loss `Σ_i w_i·Σ_t (y_t − Q(X_t, a_t))²` of the batch, its gradient into the
    /// critic's (zeroed) gradient buffer, and the episodes' new priorities from `δ_t = |y_t − Q|`
    /// (docs/algorithm.md, Prioritized episodic replay).
    pub fn critic_loss(&mut self) -> f64 {
        let (rows, b) = (self.batch.rows, self.batch.columns);
        let eta = self.config.priority_eta;
        let batch = &mut self.batch;
        let q = self.critic.forward(&batch.observations, &batch.taken, rows, b, &batch.steps);
        batch.q.clear();
        batch.q.extend(q.iter().map(|x| x.to_f64()));
        resize(&mut batch.d_q, rows * b);
        let mut loss = 0.0;
        for j in 0..b {
            let w = batch.weights[j];
            batch.deltas.clear();
            for t in 0..batch.steps[j] {
                let cell = t * b + j;
                let error = batch.y[cell] - batch.q[cell];
                loss += w * error * error;
                batch.d_q[cell] = F::from_f64(-2.0 * w * error);
                batch.deltas.push(error.abs());
            }
            batch.priorities[j].1 = episode_priority(&batch.deltas, eta);
        }
        self.critic.params_mut().zero_grad();
        self.critic.backward(&batch.d_q);
        loss
    }

    /// The policy loss `−Σ_i w_i·Σ_t Q(X_t, π(X_t))` and its gradient `∂Q/∂a · ∂π/∂θ` into the
    /// policy's (zeroed) gradient buffer. The critic is differentiated only for `∂Q/∂a`: its own
    /// gradient buffer is left as [`Rdpgfd::critic_loss`] filled it. Must follow
    /// [`Rdpgfd::critic_loss`] on the same batch (it reuses the critic's trunk from that pass).
    pub fn policy_loss(&mut self) -> f64 {
        let (rows, b, act_dim) = (self.batch.rows, self.batch.columns, self.action_size);
        let batch = &mut self.batch;
        let raw = self.policy.forward(&batch.observations, rows, b, &batch.steps);
        resize(&mut batch.mu, raw.len());
        self.mean_map.apply(raw, &mut batch.mu);
        // The critic's trunk h_t is that of the critic loss's pass (same observations): only
        // its head runs on μ, and only ∂Q/∂a is taken; the critic's gradient is left alone.
        let q = self.critic.forward_head(&batch.mu);
        let mut loss = 0.0;
        resize(&mut batch.d_q, rows * b);
        for j in 0..b {
            let w = batch.weights[j];
            for t in 0..batch.steps[j] {
                let cell = t * b + j;
                loss -= w * q[cell].to_f64();
                batch.d_q[cell] = F::from_f64(-w);
            }
        }
        let d_actions = self.critic.action_gradient(&batch.d_q);
        resize(&mut batch.d_mu, rows * b * act_dim);
        batch.d_mu.copy_from_slice(d_actions);
        self.mean_map.backward(&batch.mu, &mut batch.d_mu);
        self.policy.params_mut().zero_grad();
        self.policy.backward(&batch.d_mu);
        loss
    }

    fn batch_stats(&self, critic_loss: f64, policy_loss: f64, policy_grad_norm: f64, value_grad_norm: f64) -> StepStats {
        let batch = &self.batch;
        let b = batch.columns;
        let (mut td, mut n) = (0.0, 0usize);
        let mut extent = MeanExtent::default();
        let act_dim = self.action_size;
        for j in 0..b {
            for t in 0..batch.steps[j] {
                let cell = t * b + j;
                td += (batch.y[cell] - batch.q[cell]).abs();
                n += 1;
                self.action_range.measure(&batch.mu[cell * act_dim..(cell + 1) * act_dim], &mut extent);
            }
        }
        let demonstrations = batch.is_demo.iter().filter(|&&d| d).count();
        let (mean_abs_mu, mu_saturation) = extent.means();
        StepStats {
            critic_loss,
            policy_loss,
            mean_abs_td: if n > 0 { td / n as f64 } else { f64::NAN },
            // RDPGfD has no importance ratio.
            mean_rho_experience: f64::NAN,
            mean_rho_demonstration: f64::NAN,
            policy_grad_norm,
            value_grad_norm,
            demonstrations,
            demo_share: if b > 0 { demonstrations as f64 / b as f64 } else { f64::NAN },
            mean_abs_mu,
            mu_saturation,
            // Its critic is a Q of the deterministic policy; the bias signal is READER's.
            q_minus_return: f64::NAN,
        }
    }
}

/// RDPGfD in the training loop: its checkpoint is the policy, the critic, their targets and the
/// two Adam states. It learns on one thread.
impl LearningAlgorithm for Rdpgfd<f32> {
    fn config(&self) -> &LearnerConfig {
        &self.config
    }

    fn behaviour(&self) -> Behaviour<'_> {
        // Its replay keeps no behaviour densities worth more than the Gaussian's: it traces nothing.
        Behaviour {
            policy: &self.policy,
            mean_map: &self.mean_map,
            obs_norm: &self.obs_norm,
            variance: self.config.action_variance,
            density: &PolicyDensity::Gaussian,
        }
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
        Rdpgfd::learning_step(self, replay, rng)
    }

    fn behaviour_cloning_epoch(&mut self, demos: &[Episode], optimizer: &mut Adam<f32>, rng: &mut dyn Rng) -> f64 {
        let sizes = (self.observation_size, self.action_size, self.config.batch_size);
        let mut batch = crate::cloning::CloningBatch::default();
        crate::cloning::behaviour_cloning_epoch(&mut self.policy, (&self.mean_map, &self.obs_norm), sizes, demos, optimizer, rng, &mut batch)
    }

    fn network_files(&self) -> Result<Vec<(&'static str, Vec<u8>)>, readerlab_nn::NnError> {
        Ok(vec![
            ("policy.safetensors", self.policy.to_safetensors()?),
            ("target_policy.safetensors", self.target_policy.to_safetensors()?),
            ("critic.safetensors", self.critic.to_safetensors()?),
            ("target_critic.safetensors", self.target_critic.to_safetensors()?),
            ("policy_adam.safetensors", self.policy_optimizer.to_safetensors(self.policy.params().layout())?),
            ("critic_adam.safetensors", self.critic_optimizer.to_safetensors(self.critic.params().layout())?),
        ])
    }

    fn restore_networks(&mut self, file: CheckpointFile<'_, '_>) -> Result<(), String> {
        load_network(&mut self.policy, file, "policy.safetensors")?;
        load_network(&mut self.target_policy, file, "target_policy.safetensors")?;
        load_network(&mut self.critic, file, "critic.safetensors")?;
        load_network(&mut self.target_critic, file, "target_critic.safetensors")?;
        load_optimizer(&mut self.policy_optimizer, self.policy.params().layout(), file, "policy_adam.safetensors")?;
        load_optimizer(&mut self.critic_optimizer, self.critic.params().layout(), file, "critic_adam.safetensors")?;
        Ok(())
    }
}
