//! Per-episode targets, truncated weights, TD errors and priorities (docs/algorithm.md, "Targets",
//! "Losses for one batch of episodes" and "Prioritized episodic replay over the joint buffer").
//!
//! Everything here is a pure function of one episode's per-step arrays, so it is testable without
//! networks. Indices follow the episode: `t` runs over `0..L` for per-step quantities and over
//! `0..=L` for per-observation ones (`V'(X_t)`). The caller evaluates the networks, converts to
//! `f64` and passes slices; nothing here allocates except [`EpisodeTargets`], whose buffers are
//! reused from one call to the next. No gradient flows through any of these numbers.
//!
//! Notation (docs/algorithm.md): `V'`, `Q̃'` are the **target** SRDN's outputs; `V`, `Q̃` the online
//! SRDN's (the ones being trained, here constants); `π` the current policy; `μ` the behaviour
//! policy recorded with the episode; `ρ_t = π(a_t|X_t) / μ(a_t|X_t)`.
//!
//! The end of an episode (docs/algorithm.md, "Targets", first paragraph): at the last step `L − 1`
//! nothing is bootstrapped after a **termination**, and `V'(X_L)` is after a **truncation**;
//! there is no next action to trace in either case. `terminated` below means "do not bootstrap"
//! ([`crate::episode::Episode::bootstraps_at_end`] is its negation); when it is true `V'(X_L)` is
//! never read, so it may hold anything, NaN included.
//!
//! Ratios are formed in log space, `ρ = exp(log π − log μ)`, and every `min(1, ρ)` as
//! `exp(min(0, log ρ))`, so huge ratios never overflow.

use serde::{Deserialize, Serialize};

/// How the ratio enters the Retrace trace (docs/algorithm.md, "Targets", *option* `trace_ratio`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TraceRatio {
    /// `ρ̄_t = λ·min(1, ρ_t)`: the paper's Retrace(λ).
    #[default]
    Plain,
    /// `ρ̄_t = λ·min(1, ρ_t^(1/d))`, `d` the action dimension, as continuous ACER implementations
    /// do to tame high-dimensional ratios.
    DthRoot,
}

/// The policy-gradient weight of a demonstration step (docs/algorithm.md, "Losses", policy, and
/// "Observed …": the paper's density is at most `(2πσ²)^(-d/2)` and vanishes as `d` grows; an
/// *option* in the spirit of "offer and measure the remedies").
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DemoWeight {
    /// `ρ̄_t = min(c, π(a_t|X_t))`: the paper's rule.
    #[default]
    Density,
    /// `ρ̄_t = min(c, π(a_t|X_t)^(1/d))`: the per-dimension (geometric mean) density, which
    /// does not shrink with the action dimension.
    DthRoot,
    /// `ρ̄_t = min(c, 1)`: every demonstrated step weighted as an on-policy one.
    One,
}

/// The constants the targets depend on; defaults are Table I's (γ = 0.99, λ = 1, c = 1) and
/// docs/algorithm.md's η = 0.9.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TargetParams {
    /// Discount γ.
    pub gamma: f64,
    /// Retrace's trace discount λ.
    pub lambda: f64,
    /// Truncation `c` of the policy-gradient weight `ρ̄_t = min(c, ρ_t)`.
    pub c: f64,
    /// Form of the ratio in the Retrace trace.
    pub trace_ratio: TraceRatio,
    /// Max/mean mixture η of the episode priority.
    pub eta: f64,
    /// The policy-gradient weight of demonstration steps.
    pub demo_weight: DemoWeight,
}

impl Default for TargetParams {
    fn default() -> Self {
        TargetParams { gamma: 0.99, lambda: 1.0, c: 1.0, trace_ratio: TraceRatio::Plain, eta: 0.9, demo_weight: DemoWeight::Density }
    }
}

fn assert_len(what: &str, expected: usize, got: usize) {
    assert_eq!(got, expected, "{what}: expected {expected} values, got {got}");
}

/// Retrace traces `ρ̄_t = λ·min(1, ρ_t)` with `ρ_t = π(a_t|X_t)/μ(a_t|X_t)`, or with
/// `ρ_t^(1/d)` in place of `ρ_t` under [`TraceRatio::DthRoot`] (docs/algorithm.md, "Targets",
/// experience, and the `trace_ratio` option). `out[t]` for `t` in `0..L`; Retrace reads
/// `ρ̄_1 … ρ̄_{L-1}` (ρ̄_0 is computed for completeness).
///
/// # Panics
/// If the slices' lengths differ or `action_dim` is 0.
pub fn trace_coefficients(log_pi: &[f64], log_mu: &[f64], lambda: f64, trace_ratio: TraceRatio, action_dim: usize, out: &mut [f64]) {
    assert_len("log_mu", log_pi.len(), log_mu.len());
    assert_len("out", log_pi.len(), out.len());
    assert!(action_dim > 0, "action_dim must be at least 1");
    let root = match trace_ratio {
        TraceRatio::Plain => 1.0,
        TraceRatio::DthRoot => action_dim as f64,
    };
    for ((o, &lp), &lm) in out.iter_mut().zip(log_pi).zip(log_mu) {
        *o = lambda * ((lp - lm) / root).min(0.0).exp();
    }
}

/// Retrace targets for an experience episode (docs/algorithm.md, "Targets", experience), computed
/// backwards from the end:
///
/// - `Q_ret(X_{L-1}, a_{L-1}) = r_{L-1}` after a termination, `r_{L-1} + γ·V'(X_L)` after a
///   truncation;
/// - `Q_ret(X_t, a_t) = r_t + γ·ρ̄_{t+1}·[Q_ret(X_{t+1}, a_{t+1}) − Q̃'(X_{t+1}, a_{t+1})]
///   + γ·V'(X_{t+1})` for `t < L − 1`.
///
/// Inputs: `rewards[t]`, `t < L`; `v_target_net[t] = V'(X_t)`, `t ≤ L`;
/// `q_target_net[t] = Q̃'(X_t, a_t)`, `t < L`; `traces[t] = ρ̄_t` from [`trace_coefficients`].
/// `q_target_net[0]` and `traces[0]` are not read. Writes `Q_ret` into `out` (length `L`).
///
/// # Panics
/// On inconsistent lengths, or `L = 0`.
pub fn retrace(rewards: &[f64], v_target_net: &[f64], q_target_net: &[f64], traces: &[f64], gamma: f64, terminated: bool, out: &mut [f64]) {
    let steps = rewards.len();
    assert!(steps > 0, "an episode needs at least one step");
    assert_len("v_target_net", steps + 1, v_target_net.len());
    assert_len("q_target_net", steps, q_target_net.len());
    assert_len("traces", steps, traces.len());
    assert_len("out", steps, out.len());
    let last = steps - 1;
    out[last] = rewards[last] + if terminated { 0.0 } else { gamma * v_target_net[steps] };
    for t in (0..last).rev() {
        out[t] = rewards[t] + gamma * traces[t + 1] * (out[t + 1] - q_target_net[t + 1]) + gamma * v_target_net[t + 1];
    }
}

/// One-step targets for a demonstration episode (docs/algorithm.md, "Targets", demonstrations; the
/// algorithm box's Q^TB with `c_s = 0`): `Q0(X_t, a_t) = r_t + γ·V'(X_{t+1})`, except that the
/// last step of a terminated episode bootstraps nothing, `Q0 = r_{L-1}`.
///
/// `v_target_net[t] = V'(X_t)` for `t ≤ L`. Writes into `out` (length `L`).
///
/// # Panics
/// On inconsistent lengths, or `L = 0`.
pub fn one_step(rewards: &[f64], v_target_net: &[f64], gamma: f64, terminated: bool, out: &mut [f64]) {
    let steps = rewards.len();
    assert!(steps > 0, "an episode needs at least one step");
    assert_len("v_target_net", steps + 1, v_target_net.len());
    assert_len("out", steps, out.len());
    for t in 0..steps {
        let bootstrap = if t + 1 == steps && terminated { 0.0 } else { gamma * v_target_net[t + 1] };
        out[t] = rewards[t] + bootstrap;
    }
}

/// V targets, experience only (docs/algorithm.md, "Targets", V target):
/// `V_target(X_t) = min(1, ρ_t)·(Q_ret(X_t, a_t) − Q̃(X_t, a_t)) + V(X_t)`, with the **plain**
/// ratio `ρ_t = π/μ` whatever the `trace_ratio` option (that option changes the trace only) and
/// the online network's `Q̃`, `V` as constants.
///
/// # Panics
/// If the slices' lengths differ.
pub fn v_targets(q_ret: &[f64], q_online: &[f64], v_online: &[f64], log_pi: &[f64], log_mu: &[f64], out: &mut [f64]) {
    let n = q_ret.len();
    for (what, len) in [("q_online", q_online.len()), ("v_online", v_online.len()), ("log_pi", log_pi.len())] {
        assert_len(what, n, len);
    }
    assert_len("log_mu", n, log_mu.len());
    assert_len("out", n, out.len());
    for t in 0..n {
        let clipped = (log_pi[t] - log_mu[t]).min(0.0).exp();
        out[t] = clipped * (q_ret[t] - q_online[t]) + v_online[t];
    }
}

/// Truncated policy-gradient weights for experience (docs/algorithm.md, "Losses", policy):
/// `ρ̄_t = min(c, ρ_t)` with `ρ_t = π(a_t|X_t)/μ(a_t|X_t)`.
///
/// # Panics
/// If the slices' lengths differ.
pub fn policy_weights_experience(log_pi: &[f64], log_mu: &[f64], c: f64, out: &mut [f64]) {
    assert_len("log_mu", log_pi.len(), log_mu.len());
    assert_len("out", log_pi.len(), out.len());
    for ((o, &lp), &lm) in out.iter_mut().zip(log_pi).zip(log_mu) {
        // exp may overflow to +inf for a huge ratio; min(c, +inf) = c.
        *o = (lp - lm).exp().min(c);
    }
}

/// Truncated policy-gradient weights for demonstrations (docs/algorithm.md, "Losses", policy, the
/// paper's rule): `ρ̄_t = min(c, ρ_t)` with `ρ_t = π(a_t|X_t)`, the density itself — at most
/// `(2πσ²)^(-d/2)`, often far below 1 (docs/algorithm.md, "Observed …"); or, by `rule`, its `d`-th
/// root or 1 ([`DemoWeight`]).
///
/// # Panics
/// If the slices' lengths differ, or `action_dim` is 0.
pub fn policy_weights_demonstration(log_pi: &[f64], c: f64, rule: DemoWeight, action_dim: usize, out: &mut [f64]) {
    assert_len("out", log_pi.len(), out.len());
    assert!(action_dim > 0, "action_dim must be at least 1");
    for (o, &lp) in out.iter_mut().zip(log_pi) {
        *o = match rule {
            DemoWeight::Density => lp.exp(),
            DemoWeight::DthRoot => (lp / action_dim as f64).exp(),
            DemoWeight::One => 1.0,
        }
        .min(c);
    }
}

/// TD errors `δ_t = |Q_target(X_t, a_t) − Q̃(X_t, a_t)|` with `Q_target = Q_ret` (experience) or
/// `Q0` (demonstrations) and the online `Q̃` of the replay that computed them (docs/algorithm.md,
/// "Prioritized episodic replay").
///
/// # Panics
/// If the slices' lengths differ.
pub fn td_errors(q_target: &[f64], q_online: &[f64], out: &mut [f64]) {
    assert_len("q_online", q_target.len(), q_online.len());
    assert_len("out", q_target.len(), out.len());
    for ((o, &qt), &q) in out.iter_mut().zip(q_target).zip(q_online) {
        *o = (qt - q).abs();
    }
}

/// Episode priority `p = η·max_t δ_t + (1 − η)·mean_t δ_t` (docs/algorithm.md, "Prioritized episodic
/// replay"; the paper's Equation for `p_i`, after R2D2). The replay adds its ε on top
/// ([`crate::replay::JointReplay::update_priorities`]); this is the raw mixture.
///
/// # Panics
/// If `deltas` is empty.
pub fn episode_priority(deltas: &[f64], eta: f64) -> f64 {
    assert!(!deltas.is_empty(), "an episode needs at least one step");
    let (max, sum) = deltas.iter().fold((f64::NEG_INFINITY, 0.0), |(m, s), &d| (m.max(d), s + d));
    eta * max + (1.0 - eta) * sum / deltas.len() as f64
}

/// Where an episode came from, which decides its target (docs/algorithm.md, "Targets").
#[derive(Debug, Clone, Copy)]
pub enum Source<'a> {
    /// Experience: behaviour log-densities `log μ(a_t|X_t)`, `t < L`, are known; Retrace.
    Experience { log_mu: &'a [f64] },
    /// A demonstration: behaviour policy unknown (or ignored); the one-step `Q0`.
    Demonstration,
}

/// One episode's network outputs and data, as [`EpisodeTargets::compute`] reads them.
#[derive(Debug, Clone, Copy)]
pub struct TargetInputs<'a> {
    /// `r_t`, `t < L`.
    pub rewards: &'a [f64],
    /// Target SRDN `V'(X_t)`, `t ≤ L` (the final observation included; unread after a
    /// termination).
    pub v_target_net: &'a [f64],
    /// Target SRDN `Q̃'(X_t, a_t)`, `t < L` (not read for demonstrations).
    pub q_target_net: &'a [f64],
    /// Online SRDN `V(X_t)`, `t < L`.
    pub v_online: &'a [f64],
    /// Online SRDN `Q̃(X_t, a_t)`, `t < L`.
    pub q_online: &'a [f64],
    /// Current policy `log π_θ(a_t|X_t)`, `t < L`.
    pub log_pi: &'a [f64],
    /// Experience or demonstration.
    pub source: Source<'a>,
    /// No bootstrap at the end ([`crate::episode::Episode::terminated`]).
    pub terminated: bool,
    /// Action dimension `d` (for [`TraceRatio::DthRoot`]).
    pub action_dim: usize,
}

/// Everything one episode contributes to a learning step, in reusable buffers.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EpisodeTargets {
    /// `Q_target(X_t, a_t)`: `Q_ret` for experience, `Q0` for demonstrations.
    pub q_target: Vec<f64>,
    /// `V_target(X_t)` for experience; empty for demonstrations (no V term in their loss).
    pub v_target: Vec<f64>,
    /// Truncated policy-gradient weight `ρ̄_t = min(c, ρ_t)`.
    pub policy_weight: Vec<f64>,
    /// `δ_t = |Q_target − Q̃|`.
    pub td_error: Vec<f64>,
    /// Retrace traces `ρ̄_t = λ·min(1, ρ_t)` (experience; empty for demonstrations).
    pub trace: Vec<f64>,
    /// Raw episode priority `η·max δ + (1 − η)·mean δ` (before the replay's ε).
    pub priority: f64,
}

impl EpisodeTargets {
    /// Fills every field from `inputs` (docs/algorithm.md, "Targets" and "Losses"): the experience rule
    /// ([`trace_coefficients`], [`retrace`], [`v_targets`], [`policy_weights_experience`]) or the
    /// demonstration rule ([`one_step`], [`policy_weights_demonstration`]), then [`td_errors`]
    /// and [`episode_priority`]. Reuses the buffers' allocations.
    ///
    /// # Panics
    /// On inconsistent lengths.
    pub fn compute(&mut self, inputs: &TargetInputs<'_>, params: &TargetParams) {
        let steps = inputs.rewards.len();
        let resize = |v: &mut Vec<f64>, n: usize| {
            v.clear();
            v.resize(n, 0.0);
        };
        resize(&mut self.q_target, steps);
        resize(&mut self.policy_weight, steps);
        resize(&mut self.td_error, steps);
        match inputs.source {
            Source::Experience { log_mu } => {
                resize(&mut self.trace, steps);
                resize(&mut self.v_target, steps);
                trace_coefficients(inputs.log_pi, log_mu, params.lambda, params.trace_ratio, inputs.action_dim, &mut self.trace);
                retrace(inputs.rewards, inputs.v_target_net, inputs.q_target_net, &self.trace, params.gamma, inputs.terminated, &mut self.q_target);
                v_targets(&self.q_target, inputs.q_online, inputs.v_online, inputs.log_pi, log_mu, &mut self.v_target);
                policy_weights_experience(inputs.log_pi, log_mu, params.c, &mut self.policy_weight);
            }
            Source::Demonstration => {
                self.trace.clear();
                self.v_target.clear();
                assert_len("v_online", steps, inputs.v_online.len());
                one_step(inputs.rewards, inputs.v_target_net, params.gamma, inputs.terminated, &mut self.q_target);
                policy_weights_demonstration(inputs.log_pi, params.c, params.demo_weight, inputs.action_dim, &mut self.policy_weight);
            }
        }
        td_errors(&self.q_target, inputs.q_online, &mut self.td_error);
        self.priority = episode_priority(&self.td_error, params.eta);
    }
}

/// The critic's bias against the replayed return, a diagnostic of the stability signals (no
/// loss uses it): `(Σ_t (Q̃(X_t, a_t) − G_t), L)` over one stored episode, where `q_online[t]`
/// is the online `Q̃` of the taken action and `G_t = r_t + γ·G_{t+1}` the discounted
/// return-to-go, ending in `G_L = V'(X_L)` after a truncation and 0 after a termination (the
/// bootstrap of docs/algorithm.md, "Targets"). The episode's return is the behaviour's, not
/// `π`'s: the difference measures overestimation only where `π` is near the behaviour.
///
/// # Panics
/// On inconsistent lengths.
pub fn critic_bias_against_returns(rewards: &[f64], q_online: &[f64], v_target_net: &[f64], gamma: f64, terminated: bool) -> (f64, usize) {
    let steps = rewards.len();
    assert_len("q_online", steps, q_online.len());
    assert_len("v_target_net", steps + 1, v_target_net.len());
    let mut to_go = if terminated { 0.0 } else { v_target_net[steps] };
    let mut sum = 0.0;
    for t in (0..steps).rev() {
        to_go = rewards[t] + gamma * to_go;
        sum += q_online[t] - to_go;
    }
    (sum, steps)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol * (1.0 + a.abs().max(b.abs()))
    }

    /// Q_ret written the slow way, from the paper's Retrace operator (Section "Policy Evaluation",
    /// the equation for `RQ`) with `E_π Q(X_{s+1}, ·)` estimated by `V'(X_{s+1})`:
    ///
    /// `Q_ret(t) = Q̃'(t) + Σ_{s=t}^{L-1} γ^{s−t} (Π_{j=t+1}^{s} ρ̄_j) [r_s + γ·b_s·V'(X_{s+1}) − Q̃'(s)]`
    ///
    /// with `b_s = 0` only for `s = L − 1` of a terminated episode. Derivation: write the backward
    /// recursion as `Q_ret(t) = y_t + γ ρ̄_{t+1} (Q_ret(t+1) − Q̃'(t+1))` with
    /// `y_t = r_t + γ b_t V'(X_{t+1})` (and `Q_ret(L−1) = y_{L−1}`, i.e. the recursion with
    /// `ρ̄_L = 0`). Unrolling gives `Q_ret(t) = Σ_{s≥t} c_{t,s} y_s − Σ_{s>t} c_{t,s} Q̃'(s)`,
    /// `c_{t,s} = γ^{s−t} Π_{t<j≤s} ρ̄_j` (`c_{t,t} = 1`); adding and subtracting `Q̃'(t)` gives
    /// the operator form above. Each `Q_ret(t)` is an independent O(L) sum: O(L²) in all.
    fn naive_retrace(e: &Random, gamma: f64, lambda: f64, root: f64, terminated: bool) -> Vec<f64> {
        let Random { r, v_next, q_next, log_pi, log_mu } = e;
        let l = r.len();
        let trace = |j: usize| lambda * f64::min(1.0, (log_pi[j] - log_mu[j]).exp().powf(1.0 / root));
        (0..l)
            .map(|t| {
                let mut total = q_next[t];
                for s in t..l {
                    let product: f64 = (t + 1..=s).map(trace).product();
                    let b = if s == l - 1 && terminated { 0.0 } else { 1.0 };
                    total += gamma.powi((s - t) as i32) * product * (r[s] + gamma * b * v_next[s + 1] - q_next[s]);
                }
                total
            })
            .collect()
    }

    struct Random {
        r: Vec<f64>,
        v_next: Vec<f64>,
        q_next: Vec<f64>,
        log_pi: Vec<f64>,
        log_mu: Vec<f64>,
    }

    fn random_episode(rng: &mut ChaCha8Rng, l: usize) -> Random {
        let mut v = |n: usize, lo: f64, hi: f64| (0..n).map(|_| rng.random_range(lo..hi)).collect::<Vec<f64>>();
        Random {
            r: v(l, -2.0, 2.0),
            v_next: v(l + 1, -5.0, 5.0),
            q_next: v(l, -5.0, 5.0),
            // Ratios from e^-3 to e^3: both truncated and untruncated traces occur.
            log_pi: v(l, -4.0, -1.0),
            log_mu: v(l, -4.0, -1.0),
        }
    }

    #[test]
    fn retrace_matches_the_operator_expansion_on_random_episodes() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for case in 0..400 {
            let l = rng.random_range(1..40usize);
            let e = random_episode(&mut rng, l);
            let terminated = case % 2 == 0;
            let gamma = rng.random_range(0.5..1.0);
            let lambda = if case % 3 == 0 { 1.0 } else { rng.random_range(0.0..1.0) };
            let (ratio, d) = if case % 5 == 0 { (TraceRatio::DthRoot, 3) } else { (TraceRatio::Plain, 3) };
            let root = if ratio == TraceRatio::DthRoot { d as f64 } else { 1.0 };
            let mut traces = vec![0.0; l];
            trace_coefficients(&e.log_pi, &e.log_mu, lambda, ratio, d, &mut traces);
            let mut fast = vec![0.0; l];
            retrace(&e.r, &e.v_next, &e.q_next, &traces, gamma, terminated, &mut fast);
            let slow = naive_retrace(&e, gamma, lambda, root, terminated);
            for t in 0..l {
                assert!(close(fast[t], slow[t], 1e-10), "case {case} t {t}: {} vs {}", fast[t], slow[t]);
            }
        }
    }

    #[test]
    fn critic_bias_is_q_minus_the_discounted_sum_of_rewards() {
        // G_t written out: Σ_{k=t}^{L−1} γ^{k−t} r_k (+ γ^{L−t} V'(X_L) after a truncation).
        let mut rng = ChaCha8Rng::seed_from_u64(21);
        let l = 17;
        let e = random_episode(&mut rng, l);
        let q: Vec<f64> = (0..l).map(|_| rng.random_range(-5.0..5.0)).collect();
        let gamma: f64 = 0.95;
        for terminated in [true, false] {
            let slow: f64 = (0..l)
                .map(|t| {
                    let mut g: f64 = (t..l).map(|k| gamma.powi((k - t) as i32) * e.r[k]).sum();
                    if !terminated {
                        g += gamma.powi((l - t) as i32) * e.v_next[l];
                    }
                    q[t] - g
                })
                .sum();
            let (sum, n) = critic_bias_against_returns(&e.r, &q, &e.v_next, gamma, terminated);
            assert_eq!(n, l);
            assert!(close(sum, slow, 1e-12), "terminated {terminated}: {sum} vs {slow}");
        }
    }

    #[test]
    fn on_policy_retrace_with_q_equal_v_is_the_monte_carlo_return() {
        // ρ = 1, λ = 1 and Q̃' = V' make the corrections telescope: Q_ret(t) is the discounted
        // return from t plus γ^{L−t}·V'(X_L) after a truncation.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let l = 25;
        let e = random_episode(&mut rng, l);
        let gamma = 0.9;
        let traces = vec![1.0; l];
        for terminated in [true, false] {
            let mut out = vec![0.0; l];
            retrace(&e.r, &e.v_next, &e.v_next[..l], &traces, gamma, terminated, &mut out);
            for (t, &q_ret) in out.iter().enumerate() {
                let mut mc: f64 = (t..l).map(|s| gamma.powi((s - t) as i32) * e.r[s]).sum();
                if !terminated {
                    mc += gamma.powi((l - t) as i32) * e.v_next[l];
                }
                assert!(close(q_ret, mc, 1e-12), "t {t}: {q_ret} vs {mc}");
            }
        }
    }

    #[test]
    fn terminated_episodes_never_read_the_final_value() {
        let mut out = vec![0.0; 2];
        retrace(&[1.0, 2.0], &[0.0, 3.0, f64::NAN], &[0.0, 1.0], &[1.0, 1.0], 0.9, true, &mut out);
        assert!(out.iter().all(|v| v.is_finite()));
        one_step(&[1.0, 2.0], &[0.0, 3.0, f64::NAN], 0.9, true, &mut out);
        assert_eq!(out, [1.0 + 0.9 * 3.0, 2.0]);
    }

    #[test]
    fn hand_computed_length_one() {
        // L = 1, r_0 = 1.5, V'(X_1) = 2, γ = 0.9.
        // Terminated: Q_ret(0) = r_0 = 1.5. Truncated: 1.5 + 0.9·2 = 3.3.
        let mut out = [0.0];
        retrace(&[1.5], &[7.0, 2.0], &[9.0], &[0.3], 0.9, true, &mut out);
        assert_eq!(out, [1.5]);
        retrace(&[1.5], &[7.0, 2.0], &[9.0], &[0.3], 0.9, false, &mut out);
        assert!((out[0] - 3.3).abs() < 1e-12);
        one_step(&[1.5], &[7.0, 2.0], 0.9, false, &mut out);
        assert!((out[0] - 3.3).abs() < 1e-12);
    }

    #[test]
    fn hand_computed_length_two() {
        // L = 2, γ = 0.9, λ = 1, r = [1, 2], V' = [0.5, 3, 4], Q̃' = [0.7, 2.5],
        // log π − log μ = [ln 0.5, ln 0.5], so ρ̄_1 = min(1, 0.5) = 0.5.
        let (r, v, q) = ([1.0, 2.0], [0.5, 3.0, 4.0], [0.7, 2.5]);
        let log_mu = [-1.0, -1.0];
        let log_pi = [-1.0 + 0.5f64.ln(), -1.0 + 0.5f64.ln()];
        let mut trace = [0.0; 2];
        trace_coefficients(&log_pi, &log_mu, 1.0, TraceRatio::Plain, 1, &mut trace);
        assert!((trace[1] - 0.5).abs() < 1e-15);
        let mut out = [0.0; 2];
        // Truncated: Q_ret(1) = 2 + 0.9·4 = 5.6;
        //            Q_ret(0) = 1 + 0.9·0.5·(5.6 − 2.5) + 0.9·3 = 1 + 1.395 + 2.7 = 5.095.
        retrace(&r, &v, &q, &trace, 0.9, false, &mut out);
        assert!((out[1] - 5.6).abs() < 1e-12 && (out[0] - 5.095).abs() < 1e-12, "{out:?}");
        // Terminated: Q_ret(1) = 2; Q_ret(0) = 1 + 0.45·(2 − 2.5) + 2.7 = 3.475.
        retrace(&r, &v, &q, &trace, 0.9, true, &mut out);
        assert!((out[1] - 2.0).abs() < 1e-12 && (out[0] - 3.475).abs() < 1e-12, "{out:?}");
        // Q0 (truncated): [1 + 0.9·3, 2 + 0.9·4] = [3.7, 5.6].
        one_step(&r, &v, 0.9, false, &mut out);
        assert!((out[0] - 3.7).abs() < 1e-12 && (out[1] - 5.6).abs() < 1e-12);
        // ρ_1 = 2 is truncated to ρ̄_1 = 1: Q_ret(0) = 1 + 0.9·(5.6 − 2.5) + 2.7 = 6.49.
        let log_pi2 = [-1.0, -1.0 + 2f64.ln()];
        trace_coefficients(&log_pi2, &log_mu, 1.0, TraceRatio::Plain, 1, &mut trace);
        retrace(&r, &v, &q, &trace, 0.9, false, &mut out);
        assert!((out[0] - 6.49).abs() < 1e-12, "{out:?}");
        // dth-root, d = 2, ρ_1 = 0.25: ρ̄_1 = √0.25 = 0.5, the same numbers as the first case.
        let log_pi3 = [-1.0, -1.0 + 0.25f64.ln()];
        trace_coefficients(&log_pi3, &log_mu, 1.0, TraceRatio::DthRoot, 2, &mut trace);
        assert!((trace[1] - 0.5).abs() < 1e-15);
        // λ = 0.5 halves the trace: ρ̄_1 = 0.25 (plain, ρ = 0.5);
        // Q_ret(0) = 1 + 0.9·0.25·3.1 + 2.7 = 4.3975.
        trace_coefficients(&log_pi, &log_mu, 0.5, TraceRatio::Plain, 1, &mut trace);
        retrace(&r, &v, &q, &trace, 0.9, false, &mut out);
        assert!((out[0] - 4.3975).abs() < 1e-12, "{out:?}");
    }

    #[test]
    fn v_targets_policy_weights_td_errors_and_priority_by_hand() {
        // Q_ret = [5.095, 5.6] (the truncated L = 2 case), online Q̃ = [0.6, 2.0], V = [0.4, 1.5],
        // ρ = [0.5, 2]: V_target = [0.5·(5.095 − 0.6) + 0.4, 1·(5.6 − 2.0) + 1.5] = [2.6475, 5.1].
        let q_ret = [5.095, 5.6];
        let (q, v) = ([0.6, 2.0], [0.4, 1.5]);
        let log_mu = [-1.0, -1.0];
        let log_pi = [-1.0 + 0.5f64.ln(), -1.0 + 2f64.ln()];
        let mut out = [0.0; 2];
        v_targets(&q_ret, &q, &v, &log_pi, &log_mu, &mut out);
        assert!((out[0] - 2.6475).abs() < 1e-12 && (out[1] - 5.1).abs() < 1e-12, "{out:?}");
        // min(c, ρ) with c = 1: [0.5, 1]; with c = 10: [0.5, 2].
        policy_weights_experience(&log_pi, &log_mu, 1.0, &mut out);
        assert!((out[0] - 0.5).abs() < 1e-15 && out[1] == 1.0);
        policy_weights_experience(&log_pi, &log_mu, 10.0, &mut out);
        assert!((out[1] - 2.0).abs() < 1e-14);
        // A ratio of e^1000 does not overflow into NaN.
        policy_weights_experience(&[0.0], &[-1000.0], 1.0, &mut out[..1]);
        assert_eq!(out[0], 1.0);
        // Demonstrations: ρ = π(a|X) itself: density e^-3 stays e^-3; density e^0.2 is cut to 1.
        policy_weights_demonstration(&[-3.0, 0.2], 1.0, DemoWeight::Density, 1, &mut out);
        assert!((out[0] - (-3f64).exp()).abs() < 1e-16 && out[1] == 1.0);
        // δ = |Q_ret − Q̃| = [4.495, 3.6]; p = 0.9·4.495 + 0.1·(8.095 / 2) = 4.0455 + 0.40475 = 4.45025.
        td_errors(&q_ret, &q, &mut out);
        assert!((out[0] - 4.495).abs() < 1e-12 && (out[1] - 3.6).abs() < 1e-12);
        assert!((episode_priority(&out, 0.9) - 4.45025).abs() < 1e-12);
        assert_eq!(episode_priority(&[2.0, 4.0], 1.0), 4.0);
        assert_eq!(episode_priority(&[2.0, 4.0], 0.0), 3.0);
    }

    #[test]
    fn episode_targets_dispatch_on_the_source() {
        let r = [1.0, 2.0];
        let v_next = [0.5, 3.0, 4.0];
        let q_next = [0.7, 2.5];
        let (q, v) = ([0.6, 2.0], [0.4, 1.5]);
        let log_mu = [-1.0, -1.0];
        let log_pi = [-1.0 + 0.5f64.ln(), -1.0 + 0.5f64.ln()];
        let params = TargetParams { gamma: 0.9, ..TargetParams::default() };
        let mut targets = EpisodeTargets::default();
        let mut inputs = TargetInputs {
            rewards: &r,
            v_target_net: &v_next,
            q_target_net: &q_next,
            v_online: &v,
            q_online: &q,
            log_pi: &log_pi,
            source: Source::Experience { log_mu: &log_mu },
            terminated: false,
            action_dim: 1,
        };
        targets.compute(&inputs, &params);
        assert!((targets.q_target[0] - 5.095).abs() < 1e-12);
        assert!((targets.v_target[0] - 2.6475).abs() < 1e-12);
        assert_eq!(targets.trace.len(), 2);
        assert!((targets.priority - episode_priority(&targets.td_error, 0.9)).abs() == 0.0);
        inputs.source = Source::Demonstration;
        targets.compute(&inputs, &params);
        assert!((targets.q_target[0] - 3.7).abs() < 1e-12 && (targets.q_target[1] - 5.6).abs() < 1e-12);
        assert!(targets.v_target.is_empty() && targets.trace.is_empty());
        assert!((targets.policy_weight[0] - log_pi[0].exp()).abs() < 1e-16);
        assert!((targets.td_error[1] - 3.6).abs() < 1e-12);
        // The remedies' demonstration weights: the d-th root of the density, and 1.
        inputs.action_dim = 2;
        let q0 = targets.q_target.clone();
        for (rule, expected) in [(DemoWeight::DthRoot, (log_pi[0] / 2.0).exp()), (DemoWeight::One, 1.0)] {
            targets.compute(&inputs, &TargetParams { demo_weight: rule, c: 1.0, ..params });
            assert!((targets.policy_weight[0] - expected).abs() < 1e-15, "{rule:?}: {}", targets.policy_weight[0]);
            assert_eq!(targets.q_target, q0, "{rule:?} changes only the policy weight");
        }
        targets.compute(&inputs, &TargetParams { demo_weight: DemoWeight::One, c: 0.5, ..params });
        assert_eq!(targets.policy_weight[0], 0.5, "truncated by c");
    }

    #[test]
    fn params_deserialise_with_paper_defaults() {
        let p: TargetParams = serde_json::from_str(r#"{"trace_ratio":"dth-root"}"#).unwrap();
        assert_eq!(p, TargetParams { trace_ratio: TraceRatio::DthRoot, ..TargetParams::default() });
        assert!(serde_json::from_str::<TargetParams>(r#"{"gama":0.9}"#).is_err());
    }
}
