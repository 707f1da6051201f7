//! Finite-difference checks of RDPGfD's two losses in f64 (docs/algorithm.md, RDPGfD): the critic's
//! gradient equals the numerical derivative of `Σ_i w_i·Σ_t (y_t − Q(X_t, a_t))²` with the
//! targets `y` held constant, and the policy's equals that of `−Σ_i w_i·Σ_t Q(X_t, π(X_t))`
//! (through the critic's action input: RDPG's `∂Q/∂a · ∂π/∂θ`). Also the targets against their
//! definition written out per step.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_learn::rdpgfd::Rdpgfd;
use readerlab_learn::{Episode, EpisodeParts, JointReplay, ReplayConfig};
use readerlab_scenario::{Algorithm, LearnerConfig, MeanBound};

const OBS: usize = 3;
const ACT: usize = 2;

fn random_episode(rng: &mut ChaCha8Rng, is_demo: bool, terminated: bool) -> Episode {
    let steps = rng.random_range(2..7usize);
    let observations = (0..(steps + 1) * OBS).map(|_| rng.random_range(-1.0..1.0f32)).collect();
    let actions = (0..steps * ACT).map(|_| rng.random_range(-1.5..1.5f32)).collect();
    let rewards = (0..steps).map(|_| rng.random_range(-1.0..2.0f64)).collect();
    let behaviour_log_probs = if is_demo { None } else { Some((0..steps).map(|_| rng.random_range(-3.0..0.5f64)).collect()) };
    Episode::new(EpisodeParts { obs_dim: OBS, act_dim: ACT, observations, actions, rewards, behaviour_log_probs, terminated, truncated: !terminated, is_demo })
        .unwrap()
}

fn learner(mean_bound: MeanBound, rng: &mut ChaCha8Rng) -> (Rdpgfd<f64>, JointReplay) {
    let config =
        LearnerConfig { algorithm: Algorithm::Rdpgfd, hidden_size: 5, lstm_size: 4, batch_size: 6, mean_bound, ..LearnerConfig::paper_for("sequential-reach") };
    let mut learner: Rdpgfd<f64> = Rdpgfd::new(config, OBS, ACT, &[-1.0; ACT], &[1.0; ACT], rng);
    for p in learner.target_critic.params_mut().values_mut().iter_mut().chain(learner.target_policy.params_mut().values_mut()) {
        *p += rng.random_range(-0.1..0.1);
    }
    let mut replay = JointReplay::new(ReplayConfig::default()).unwrap();
    for i in 0..8 {
        replay.push(random_episode(rng, i < 3, i % 2 == 0)).unwrap();
    }
    learner.batch.samples = replay.sample(rng, 6).unwrap();
    learner.fill_batch(&replay);
    learner.compute_targets();
    (learner, replay)
}

fn relative(a: f64, n: f64) -> f64 {
    (a - n).abs() / a.abs().max(n.abs()).max(1e-3)
}

fn check(mean_bound: MeanBound, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut learner, _replay) = learner(mean_bound, &mut rng);
    let eps = 1e-6;
    let critic_loss = learner.critic_loss();
    assert!(critic_loss.is_finite() && critic_loss > 0.0);
    let analytic_critic = learner.critic.params().grads().to_vec();
    learner.policy_loss();
    let analytic_policy = learner.policy.params().grads().to_vec();
    assert_eq!(learner.critic.params().grads(), &analytic_critic[..], "the policy's pass leaves the critic's gradient alone");

    let mut worst: f64 = 0.0;
    for (i, &analytic) in analytic_critic.iter().enumerate() {
        let original = learner.critic.params().values()[i];
        learner.critic.params_mut().values_mut()[i] = original + eps;
        let plus = learner.critic_loss();
        learner.critic.params_mut().values_mut()[i] = original - eps;
        let minus = learner.critic_loss();
        learner.critic.params_mut().values_mut()[i] = original;
        worst = worst.max(relative(analytic, (plus - minus) / (2.0 * eps)));
    }
    for (i, &analytic) in analytic_policy.iter().enumerate() {
        let original = learner.policy.params().values()[i];
        learner.policy.params_mut().values_mut()[i] = original + eps;
        let plus = learner.policy_loss();
        learner.policy.params_mut().values_mut()[i] = original - eps;
        let minus = learner.policy_loss();
        learner.policy.params_mut().values_mut()[i] = original;
        worst = worst.max(relative(analytic, (plus - minus) / (2.0 * eps)));
    }
    assert!(worst < 1e-5, "worst relative error {worst:e} ({mean_bound:?})");
    eprintln!("RDPGfD loss gradient check ({mean_bound:?}, seed {seed}): worst relative error {worst:.2e}");
}

#[test]
fn rdpgfd_losses_match_finite_differences() {
    check(MeanBound::None, 1);
    check(MeanBound::Tanh, 2);
}

/// `y_t = r_t + γ·Q'(X_{t+1}, π'(X_{t+1}))`, with `y = r` at the last step of a terminated
/// episode, computed here by running the target networks on each episode alone.
#[test]
fn targets_follow_the_definition() {
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let (mut learner, replay) = learner(MeanBound::None, &mut rng);
    let gamma = learner.config.gamma;
    let b = learner.batch.columns;
    let samples = learner.batch.samples.clone();
    let (mut terminated_seen, mut truncated_seen) = (false, false);
    for (j, sample) in samples.iter().enumerate() {
        let episode = replay.get(sample.handle).unwrap();
        let steps = episode.len();
        let obs: Vec<f64> = episode.observations().iter().map(|&x| x as f64).collect();
        let mu = learner.target_policy.forward(&obs, steps + 1, 1, &[steps + 1]).to_vec();
        let q_next = learner.target_critic.forward(&obs, &mu, steps + 1, 1, &[steps + 1]).to_vec();
        for t in 0..steps {
            let bootstrap = if t + 1 == steps && episode.terminated() { 0.0 } else { q_next[t + 1] };
            let expected = episode.rewards()[t] + gamma * bootstrap;
            let got = learner.batch.y[t * b + j];
            assert!((got - expected).abs() < 1e-12, "episode {j} step {t}: {got} vs {expected}");
        }
        terminated_seen |= episode.terminated();
        truncated_seen |= !episode.terminated();
    }
    assert!(terminated_seen && truncated_seen, "the batch has both kinds of ending");
}
