//! Finite-difference check of the complete READER loss (docs/algorithm.md, Losses) in f64: the
//! gradient that a learning step applies to every parameter of the policy and of the SRDN
//! equals the numerical derivative of `critic + policy` with the step's targets, ρ̄, baseline
//! and sampled actions held constant (they carry no gradient). The batch is split into the
//! learner's parts (`reader::PARTS`), so the check covers the sum of the parts' gradients too.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_learn::reader::{CloningTerm, PARTS, Reader, batch_loss};
use readerlab_learn::shared::{ActionRange, PolicyDensity};
use readerlab_learn::{Episode, EpisodeParts, JointReplay, ReplayConfig};
use readerlab_scenario::{LearnerConfig, LogDensity, MeanBound};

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

fn config(mean_bound: MeanBound) -> LearnerConfig {
    LearnerConfig { hidden_size: 5, lstm_size: 4, advantage_samples: 3, batch_size: 6, mean_bound, ..LearnerConfig::paper_for("sequential-reach") }
}

fn check(mean_bound: MeanBound, seed: u64, threads: usize) {
    check_with(config(mean_bound), seed, threads);
}

/// A reader with its batch filled, run forward and its targets computed.
fn prepared(config: LearnerConfig, rng: &mut ChaCha8Rng, threads: usize) -> Reader<f64> {
    let mut reader: Reader<f64> = Reader::new(config, OBS, ACT, &[-1.0; ACT], &[1.0; ACT], rng);
    reader.threads = threads;
    // Make the target network differ from the online one, as it does after some learning.
    for p in reader.target.params_mut().values_mut() {
        *p += rng.random_range(-0.1..0.1);
    }
    let mut replay = JointReplay::new(ReplayConfig::default()).unwrap();
    for i in 0..8 {
        replay.push(random_episode(rng, i < 3, i % 2 == 0)).unwrap();
    }
    let samples = replay.sample(rng, 6).unwrap();
    assert!(samples.iter().any(|s| replay.get(s.handle).unwrap().is_demo()), "the batch mixes demonstrations in");
    reader.batch.samples = samples;
    reader.fill_batch(&replay);
    reader.forward(rng);
    assert_eq!(reader.batch.parts.len(), PARTS);
    assert!(reader.batch.parts.iter().all(|p| p.columns > 0), "every part holds episodes");
    assert_eq!(reader.batch.parts.iter().map(|p| p.columns).sum::<usize>(), 6);
    reader.compute_targets(&replay);
    reader
}

fn check_with(config: LearnerConfig, seed: u64, threads: usize) {
    let mean_bound = config.mean_bound;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut reader = prepared(config, &mut rng, threads);
    let loss_now = |reader: &mut Reader<f64>| {
        let (c, p) = reader.batch_loss();
        c + p
    };
    let base = loss_now(&mut reader);
    assert!(base.is_finite() && base != 0.0);
    reader.backward();
    let analytic_policy = reader.policy.params().grads().to_vec();
    let analytic_value = reader.srdn.params().grads().to_vec();

    let eps = 1e-6;
    let relative = |a: f64, n: f64| (a - n).abs() / a.abs().max(n.abs()).max(1e-3);
    let mut worst: f64 = 0.0;
    for (i, &analytic) in analytic_policy.iter().enumerate() {
        let original = reader.policy.params().values()[i];
        reader.policy.params_mut().values_mut()[i] = original + eps;
        reader.run_policy();
        let plus = loss_now(&mut reader);
        reader.policy.params_mut().values_mut()[i] = original - eps;
        reader.run_policy();
        let minus = loss_now(&mut reader);
        reader.policy.params_mut().values_mut()[i] = original;
        let numeric = (plus - minus) / (2.0 * eps);
        worst = worst.max(relative(analytic, numeric));
    }
    reader.run_policy();
    for (i, &analytic) in analytic_value.iter().enumerate() {
        let original = reader.srdn.params().values()[i];
        reader.srdn.params_mut().values_mut()[i] = original + eps;
        reader.run_value_networks();
        let plus = loss_now(&mut reader);
        reader.srdn.params_mut().values_mut()[i] = original - eps;
        reader.run_value_networks();
        let minus = loss_now(&mut reader);
        reader.srdn.params_mut().values_mut()[i] = original;
        let numeric = (plus - minus) / (2.0 * eps);
        worst = worst.max(relative(analytic, numeric));
    }
    assert!(worst < 1e-5, "worst relative error {worst:e} ({mean_bound:?})");
    eprintln!("READER loss gradient check ({mean_bound:?}, seed {seed}, {threads} threads): worst relative error {worst:.2e}");
}

#[test]
fn complete_reader_loss_gradient_matches_finite_differences() {
    check(MeanBound::None, 1, 1);
    check(MeanBound::None, 2, 2);
}

#[test]
fn complete_reader_loss_gradient_with_tanh_mean() {
    check(MeanBound::Tanh, 3, 1);
}

#[test]
fn complete_reader_loss_gradient_with_clipped_action_densities() {
    // Actions are drawn in ±1.5 against bounds of ±1: about a third of the elements are clipped.
    check_with(LearnerConfig { log_density: LogDensity::Clipped, ..config(MeanBound::None) }, 7, 1);
    check_with(LearnerConfig { log_density: LogDensity::Clipped, ..config(MeanBound::Tanh) }, 8, 2);
}

#[test]
fn complete_reader_loss_gradient_with_the_demonstrations_cloning_term() {
    check_with(LearnerConfig { demo_bc_weight: 0.7, ..config(MeanBound::Tanh) }, 4, 2);
}

#[test]
fn complete_reader_loss_gradient_with_the_cloning_term_towards_clipped_targets() {
    // Actions are drawn in ±1.5 and the targets clipped to ±0.6: most elements are clipped.
    check_with(LearnerConfig { demo_bc_weight: 0.7, demo_bc_target_limit: 0.6, ..config(MeanBound::Tanh) }, 5, 1);
}

/// The cloning term's value, the slow way: λ·Σ_demonstrations w·Σ_t Σ_i (clip(a, ±m) − μ)².
#[test]
fn the_cloning_term_is_its_definition_with_clipped_targets() {
    let (lambda, m) = (0.7, 0.6);
    let config = LearnerConfig { demo_bc_weight: lambda, demo_bc_target_limit: m, ..config(MeanBound::Tanh) };
    let range = ActionRange::new(&[-1.0; ACT], &[1.0; ACT]);
    let with = CloningTerm::new(&config, &range);
    let without = CloningTerm::new(&LearnerConfig { demo_bc_weight: 0.0, ..config.clone() }, &range);
    assert_eq!((with.target(0, 1.2), with.target(1, -0.9), with.target(0, 0.3)), (0.6, -0.6, 0.3));
    assert_eq!(CloningTerm::new(&LearnerConfig { demo_bc_target_limit: 1.0, ..config.clone() }, &range).target(0, 1.2), 1.2);
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let mut reader = prepared(config, &mut rng, 1);
    let (mut clipped, mut demo_steps) = (0, 0);
    for part in &mut reader.batch.parts {
        let (_, paper) = batch_loss(part, ACT, 0.1, &without, &PolicyDensity::Gaussian);
        let (_, total) = batch_loss(part, ACT, 0.1, &with, &PolicyDensity::Gaussian);
        let mut slow = 0.0;
        for j in (0..part.columns).filter(|&j| part.is_demo[j]) {
            for t in 0..part.steps[j] {
                demo_steps += 1;
                for i in 0..ACT {
                    let cell = (t * part.columns + j) * ACT + i;
                    let a = part.taken[cell];
                    clipped += usize::from(a.abs() > m);
                    slow += lambda * part.weights[j] * (a.clamp(-m, m) - part.mu[cell]).powi(2);
                }
            }
        }
        assert!((total - paper - slow).abs() <= 1e-9 * slow.abs().max(1.0), "{total} - {paper} vs {slow}");
    }
    assert!(demo_steps > 0 && clipped > 0, "the batch has demonstration steps with clipped targets");
}

/// The clipped-action policy loss, the slow way: −Σ w·ρ̄·(Q_target − V)·log π, with log π the
/// Gaussian's log-density of each element inside the bounds and `log Φ` of the standardised
/// distance past the bound for each element at or beyond one.
#[test]
fn the_clipped_policy_loss_is_its_definition() {
    let config = LearnerConfig { log_density: LogDensity::Clipped, ..config(MeanBound::None) };
    let range = ActionRange::new(&[-1.0; ACT], &[1.0; ACT]);
    let density = PolicyDensity::new(LogDensity::Clipped, &range);
    let cloning = CloningTerm::new(&config, &range);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut reader = prepared(config, &mut rng, 1);
    let sigma = 0.1f64.sqrt();
    let (mut clipped, mut inside) = (0, 0);
    for part in &mut reader.batch.parts {
        let (_, policy) = batch_loss(part, ACT, 0.1, &cloning, &density);
        let mut slow = 0.0;
        for j in 0..part.columns {
            for t in 0..part.steps[j] {
                let cell = t * part.columns + j;
                let mut log_pi = 0.0;
                for i in 0..ACT {
                    let (a, mu) = (part.taken[cell * ACT + i], part.mu[cell * ACT + i]);
                    log_pi += if a >= 1.0 {
                        clipped += 1;
                        readerlab_nn::gaussian::log_normal_cdf((mu - 1.0) / sigma)
                    } else if a <= -1.0 {
                        clipped += 1;
                        readerlab_nn::gaussian::log_normal_cdf((-1.0 - mu) / sigma)
                    } else {
                        inside += 1;
                        -(a - mu).powi(2) / 0.2 - 0.5 * (std::f64::consts::TAU * 0.1).ln()
                    };
                }
                slow -= part.weights[j] * part.rho_bar[cell] * (part.q_target[cell] - part.baseline[cell]) * log_pi;
            }
        }
        assert!((policy - slow).abs() <= 1e-9 * slow.abs().max(1.0), "{policy} vs {slow}");
    }
    assert!(clipped > 0 && inside > 0, "the batch has clipped and unclipped elements ({clipped}, {inside})");
}
