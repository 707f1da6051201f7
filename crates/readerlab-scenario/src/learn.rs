//! The `[demos]`, `[learner]` and `[train]` tables. Defaults are the paper's (Table I) for the
//! scenario's task; docs/algorithm.md names the options the paper leaves open.

use serde::{Deserialize, Serialize};

/// Where demonstrations come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DemoSource {
    /// No demonstrations.
    None,
    /// The task's scripted expert.
    Scripted,
    /// The task's deliberately sub-optimal demonstrator.
    Suboptimal,
}

/// How the SequentialTouch demonstrator asks for its servo goals (`demos.servo_goals`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ServoGoals {
    /// Each step moves every goal at most `task.max_goal_step` towards its inverse-kinematics
    /// solution, in either action mode (the same motion in both).
    Stepped,
    /// Each action asks for the inverse-kinematics solution itself, as near as the action mode
    /// allows: with absolute goals at once (the servos' speed limit paces the arm), with
    /// increments one step of `max_goal_step`, which is `Stepped`.
    Direct,
}

/// `[demos]`: the demonstration buffer's contents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DemosConfig {
    pub source: DemoSource,
    /// How many demonstration episodes (`readerlab train --demos N` overrides it).
    pub count: u32,
    /// Episode `i` of the set starts from `reset(seed + i)`.
    pub seed: u64,
    /// Standard deviation of Gaussian noise added to every demonstrated action (0: none).
    pub noise: f64,
    /// The demonstrator acts on what it saw this many steps earlier (0: at once).
    pub reaction_delay: u32,
    /// Mountain car, sub-optimal demonstrator: full swings around the start before going up.
    pub suboptimal_circles: u32,
    /// SequentialTouch, scripted demonstrator: how it asks for its servo goals.
    pub servo_goals: ServoGoals,
    /// A recorded set (`readerlab demos record`) to take the first `count` episodes from instead
    /// of running a demonstrator; relative to the scenario file's folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path: Option<String>,
}

impl Default for DemosConfig {
    fn default() -> Self {
        DemosConfig {
            source: DemoSource::Scripted,
            count: 1,
            seed: 1_000_000,
            noise: 0.0,
            reaction_delay: 0,
            suboptimal_circles: 3,
            servo_goals: ServoGoals::Stepped,
            path: None,
        }
    }
}

/// Which learning algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algorithm {
    Reader,
    /// The baseline of the paper's appendix (docs/algorithm.md, RDPGfD).
    Rdpgfd,
}

/// How the Retrace trace uses the importance ratio (docs/algorithm.md, Targets).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TraceRatio {
    /// `ρ̄ = λ·min(1, ρ)` (the paper).
    Plain,
    /// `ρ̄ = λ·min(1, ρ^(1/d))`, as continuous ACER implementations do.
    DthRoot,
}

/// The policy-gradient weight of demonstration steps (docs/algorithm.md, "Losses", policy).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DemoWeight {
    /// `min(c, π(a|X))`, the density itself (the paper).
    Density,
    /// `min(c, π(a|X)^(1/d))`, the per-dimension density.
    DthRoot,
    /// `min(c, 1)`.
    One,
}

/// How the policy's log-density treats the task's clipping of actions (docs/algorithm.md,
/// Networks, option `log_density`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LogDensity {
    /// The Gaussian's density at the sampled action, as drawn (the paper).
    Gaussian,
    /// An element at or beyond a bound, which the task clips to the bound, has the Gaussian's
    /// mass beyond that bound as its probability (the clipped-action policy gradient).
    Clipped,
}

/// How the policy's mean is produced (docs/algorithm.md, "Observed with an independent implementation").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeanBound {
    /// An unbounded linear mean (the paper).
    None,
    /// `tanh` of the linear output, scaled to the action bounds.
    Tanh,
}

/// How observations are scaled before they reach the networks (not in the paper; readerlab-learn's
/// `normalize` module).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObservationNormMode {
    /// The task's observations as they are (the paper).
    None,
    /// Each element mapped from the task's declared bounds onto [-1, 1].
    Bounds,
    /// Each element's mean and standard deviation over the joint replay when learning starts,
    /// frozen then (and stored in the checkpoint).
    Replay,
}

/// `[learner]`: every hyperparameter of Table I, and the options docs/algorithm.md names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LearnerConfig {
    pub algorithm: Algorithm,
    /// Discount factor γ.
    pub gamma: f64,
    /// Variance σ² of the Gaussian policy, on every action dimension.
    pub action_variance: f64,
    /// Width of the fully connected layers.
    pub hidden_size: usize,
    /// Width of the LSTM.
    pub lstm_size: usize,
    /// n: actions sampled from π per step for the SRDN's advantage baseline.
    pub advantage_samples: usize,
    /// b: episodes per batch.
    pub batch_size: usize,
    pub policy_learning_rate: f64,
    pub value_learning_rate: f64,
    /// β: θ'_v ← β·θ'_v + (1 − β)·θ_v after every learning step.
    pub target_update_ratio: f64,
    /// Episodes collected before learning starts (e_start).
    pub start_episodes: u32,
    /// Learning steps after each episode.
    pub learning_steps: u32,
    /// λ in the Retrace trace.
    pub retrace_lambda: f64,
    /// c in the policy loss's truncated ratio `min(c, ρ)`.
    pub truncation_c: f64,
    pub trace_ratio: TraceRatio,
    /// The policy-gradient weight of a demonstration step.
    pub demo_weight: DemoWeight,
    pub mean_bound: MeanBound,
    pub log_density: LogDensity,
    /// Observation scaling before the networks (`"none"`: the paper).
    pub observation_norm: ObservationNormMode,
    /// Clip the global gradient norm of each network to this (0: no clipping).
    pub max_grad_norm: f64,
    /// A floor on the demonstrations' share of a batch, beyond the paper (docs/algorithm.md,
    /// Replay, `demo_share`): each draw comes from the demonstrations alone (by priority within
    /// them) with this probability, otherwise from D ∪ E by `P(i)`; the weights stay those of
    /// `P(i)`, so the demonstrations' part of every update grows. 0: the paper's sampling.
    pub demo_share: f64,
    /// δ of ACER's trust region on the policy's mean, beyond the paper (docs/algorithm.md,
    /// Losses, `trust_region`): each step's policy gradient is projected so that it raises the
    /// KL divergence from the average policy by at most δ. 0: no trust region (the paper).
    pub trust_region: f64,
    /// λ of a behaviour-cloning term on demonstration steps during RL, beyond the paper
    /// (docs/algorithm.md, Losses, `demo_bc_weight`): `λ·w_i·Σ_t |a_t − μ(X_t)|²` added to the
    /// policy loss of every demonstration episode in the batch. 0: the paper's policy loss.
    pub demo_bc_weight: f64,
    /// The cloning term's target: the demonstrated action clipped to the central fraction `m`
    /// of the action range, `c ± m·h` per element (docs/algorithm.md, Losses,
    /// `demo_bc_target_limit`). 1: the demonstrated action as it is.
    pub demo_bc_target_limit: f64,
    /// The policy hold, beyond the paper (docs/algorithm.md, Training loop, `policy_hold_success`):
    /// once the mean evaluation success over the last `policy_hold_window` evaluations reaches
    /// this, the policy's learning rate drops to `policy_hold_learning_rate` for the rest of the
    /// run, so a policy whose mean action succeeds is refined instead of pushed away. 0: never
    /// (the paper).
    pub policy_hold_success: f64,
    /// Evaluations averaged by the hold's test.
    pub policy_hold_window: usize,
    /// The policy's learning rate once held.
    pub policy_hold_learning_rate: f64,
    /// The value warm-up, beyond the paper (docs/algorithm.md, Training loop,
    /// `value_warmup_steps`): the run's first this many learning steps update the value network
    /// (and its target) but not the policy, so that a pre-trained policy meets a critic fitted
    /// to its own episodes and the demonstrations instead of a random one. 0: none (the paper).
    pub value_warmup_steps: u32,
    /// α of the average policy the trust region keeps, `θ̄ ← α·θ̄ + (1 − α)·θ` after every
    /// policy update (ACER: 0.99). Read only when `trust_region` > 0.
    pub average_policy_decay: f64,
    /// Rewards are multiplied by this before they enter the replay buffer, so targets, TD errors
    /// and priorities are in scaled units; returns in the metrics stay the task's. 1 = the paper.
    /// A remedy (docs/algorithm.md, Targets, `reward_scale`): Adam moves each weight by about
    /// the learning rate per step, so a critic whose targets are in the thousands (SequentialTouch's
    /// 1000 for the last ball) takes many steps just to reach their scale.
    pub reward_scale: f64,
    /// α: sampling probability ∝ p^α.
    pub priority_exponent: f64,
    /// η: p = η·max δ + (1 − η)·mean δ.
    pub priority_eta: f64,
    /// ε added to every priority.
    pub priority_epsilon: f64,
    /// Prioritized replay (false: uniform, the paper's PER ablation).
    pub prioritized: bool,
    /// β in `w = (1/(N·P(i)))^β`.
    pub is_exponent: f64,
    /// Experience buffer capacity, in episodes.
    pub experience_capacity: usize,
    /// Behaviour-cloning pre-training epochs over the demonstrations (e_pretrain; 0: none).
    pub pretrain_epochs: u32,
    pub pretrain_learning_rate: f64,
}

impl LearnerConfig {
    /// Table I for a task kind (a kind not in [`crate::TASK_KINDS`], as the benchmarks' `"bench"`,
    /// gets the mountain car's discount and learning steps).
    pub fn paper_for(kind: &str) -> Self {
        let (gamma, learning_steps) = crate::task::task_kind(kind).map_or((0.99, 160), |k| (k.gamma, k.learning_steps));
        LearnerConfig {
            algorithm: Algorithm::Reader,
            gamma,
            action_variance: 0.1,
            hidden_size: 64,
            lstm_size: 64,
            advantage_samples: 16,
            batch_size: 32,
            policy_learning_rate: 1e-4,
            value_learning_rate: 1e-3,
            target_update_ratio: 0.99,
            start_episodes: 10,
            learning_steps,
            retrace_lambda: 1.0,
            truncation_c: 1.0,
            trace_ratio: TraceRatio::Plain,
            demo_weight: DemoWeight::Density,
            mean_bound: MeanBound::None,
            log_density: LogDensity::Gaussian,
            observation_norm: ObservationNormMode::None,
            max_grad_norm: 0.0,
            demo_share: 0.0,
            trust_region: 0.0,
            demo_bc_weight: 0.0,
            demo_bc_target_limit: 1.0,
            policy_hold_success: 0.0,
            policy_hold_window: 4,
            policy_hold_learning_rate: 1e-5,
            value_warmup_steps: 0,
            average_policy_decay: 0.99,
            reward_scale: 1.0,
            priority_exponent: 0.3,
            priority_eta: 0.9,
            priority_epsilon: 1e-6,
            prioritized: true,
            is_exponent: 1.0,
            experience_capacity: 1000,
            pretrain_epochs: 0,
            pretrain_learning_rate: 1e-3,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        let unit = [
            ("gamma", self.gamma),
            ("target_update_ratio", self.target_update_ratio),
            ("priority_eta", self.priority_eta),
            ("retrace_lambda", self.retrace_lambda),
            ("policy_hold_success", self.policy_hold_success),
        ];
        for (key, v) in unit {
            check((0.0..=1.0).contains(&v), key, format!("expected a number in [0, 1], found {v}"))?;
        }
        // Every bound keeps the learner's arithmetic inside f64 (replay) and f32 (networks):
        // beyond them a value is a typo that would surface as a panic or a non-finite loss deep
        // in training. Priorities are |δ|-sized plus ε, in [1e-12, ~1e6+]: with α <= 1 each
        // leaf p^α stays a positive normal f64 and the largest-to-smallest leaf ratio at most
        // ~1e18, so importance weights (1/(N·P))^β with β <= 1 stay finite in f32 (α = 1e6
        // made every leaf 0 or infinite). Both exponents are defined on [0, 1] (Schaul et al.).
        for (key, v, why) in [
            ("priority_exponent", self.priority_exponent, "α of p^α: 0 samples uniformly, 1 in proportion to the priority"),
            ("is_exponent", self.is_exponent, "β of (1/(N·P(i)))^β: 0 no correction, 1 the full correction"),
        ] {
            check((0.0..=1.0).contains(&v), key, format!("expected a number in [0, 1] ({why}), found {v}"))?;
        }
        // Learning rates: Adam moves each weight by about the rate per step, so above 1 the
        // networks leave f32's range within a few steps; below 1e-10 the rate rounds away
        // against f32 weights. The Gaussian's σ² divides squared action distances and its
        // density (2πσ²)^(-d/2) is an f32 weight: 1e-6 keeps both finite for the tasks' action
        // sizes; 1e4 is noise 100 times the [-1, 1] range. c, the reward scale and ε multiply
        // or add to targets that the f32 critic fits.
        let positive = [
            ("action_variance", self.action_variance, 1e-6, 1e4),
            ("policy_learning_rate", self.policy_learning_rate, 1e-10, 1.0),
            ("value_learning_rate", self.value_learning_rate, 1e-10, 1.0),
            ("pretrain_learning_rate", self.pretrain_learning_rate, 1e-10, 1.0),
            ("policy_hold_learning_rate", self.policy_hold_learning_rate, 1e-10, 1.0),
            ("truncation_c", self.truncation_c, 1e-6, 1e3),
            ("priority_epsilon", self.priority_epsilon, 1e-12, 1e3),
            ("reward_scale", self.reward_scale, 1e-6, 1e3),
        ];
        for (key, v, lo, hi) in positive {
            check((lo..=hi).contains(&v), key, format!("expected a positive number from {} to {}, found {v}", number(lo), number(hi)))?;
        }
        // 0 turns each of these off; past the upper bound none does anything a smaller value
        // would not (the clip and the trust region never bind), or the term swamps the loss in f32.
        for (key, v, hi) in [("max_grad_norm", self.max_grad_norm, 1e6), ("trust_region", self.trust_region, 1e6), ("demo_bc_weight", self.demo_bc_weight, 1e3)]
        {
            check((0.0..=hi).contains(&v), key, format!("expected a number >= 0 and at most {}, found {v}", number(hi)))?;
        }
        check(
            self.demo_bc_target_limit > 0.0 && self.demo_bc_target_limit <= 1.0,
            "demo_bc_target_limit",
            format!("expected a number in (0, 1] (the fraction of the action range the cloning target is clipped to), found {}", self.demo_bc_target_limit),
        )?;
        check((0.0..1.0).contains(&self.demo_share), "demo_share", format!("expected a number in [0, 1), found {}", self.demo_share))?;
        check(
            self.trust_region == 0.0 || self.algorithm == Algorithm::Reader,
            "trust_region",
            "expected 0 with algorithm = \"rdpgfd\": the trust region keeps READER's Gaussian policy near its average; RDPGfD's deterministic policy has none"
                .to_string(),
        )?;
        check(
            self.demo_bc_weight == 0.0 || self.algorithm == Algorithm::Reader,
            "demo_bc_weight",
            "expected 0 with algorithm = \"rdpgfd\": the behaviour-cloning term is READER's (RDPGfD's policy loss goes through its critic)".to_string(),
        )?;
        check(
            (0.0..1.0).contains(&self.average_policy_decay),
            "average_policy_decay",
            format!("expected a number in [0, 1), found {}", self.average_policy_decay),
        )?;
        // Upper bounds far above any useful value, so that a typo is an error here and not an
        // allocation that aborts the process.
        for (key, v, largest) in [
            ("hidden_size", self.hidden_size, 4_096),
            ("lstm_size", self.lstm_size, 4_096),
            ("batch_size", self.batch_size, 65_536),
            ("advantage_samples", self.advantage_samples, 65_536),
            ("experience_capacity", self.experience_capacity, 10_000_000),
            ("policy_hold_window", self.policy_hold_window, 100_000),
        ] {
            check((1..=largest).contains(&v), key, format!("expected 1 to {largest}, found {v}"))?;
        }
        check(
            self.value_warmup_steps <= 100_000_000,
            "value_warmup_steps",
            format!("expected 0 to 100000000 learning steps, found {}", self.value_warmup_steps),
        )?;
        Ok(())
    }
}

/// `[train]`: the run around the learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Episode budget (training episodes, evaluation not counted).
    pub episodes: u32,
    /// Evaluate every this many episodes (0: never).
    pub eval_every: u32,
    /// Episodes per evaluation, acting with the policy's mean.
    pub eval_episodes: u32,
    /// Write a checkpoint every this many episodes (and at the end, and on Ctrl-C).
    pub checkpoint_every: u32,
}

impl TrainConfig {
    pub fn paper_for(kind: &str) -> Self {
        let episodes = crate::task::task_kind(kind).map_or(150, |k| k.episodes);
        TrainConfig { episodes, eval_every: 5, eval_episodes: 10, checkpoint_every: 10 }
    }

    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        check(self.episodes >= 1, "episodes", "expected at least 1".into())?;
        check(self.checkpoint_every >= 1, "checkpoint_every", "expected at least 1".into())?;
        check(self.eval_every == 0 || self.eval_episodes >= 1, "eval_episodes", "expected at least 1 when eval_every > 0".into())
    }
}

impl DemosConfig {
    pub(crate) fn validate(&self) -> Result<(), (String, String)> {
        // Noise 1000 times the [-1, 1] action range is already nothing but noise; larger values
        // reach f32 infinity in the recorded actions.
        check((0.0..=1e3).contains(&self.noise), "noise", format!("expected a standard deviation from 0 to 1000, found {}", self.noise))?;
        check(self.count <= 1_000_000, "count", format!("expected at most 1000000 demonstrations, found {}", self.count))?;
        check(self.path.as_ref().is_none_or(|p| !p.trim().is_empty()), "path", "expected the folder of a demonstration set, found an empty string".into())
    }
}

/// A bound as a person would write it: `1e-10`, not `0.0000000001`.
fn number(x: f64) -> String {
    if x != 0.0 && !(1e-3..1e7).contains(&x.abs()) { format!("{x:e}") } else { format!("{x}") }
}

pub(crate) fn check(ok: bool, key: &str, message: String) -> Result<(), (String, String)> {
    if ok { Ok(()) } else { Err((key.to_string(), message)) }
}
