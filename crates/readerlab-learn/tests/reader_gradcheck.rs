//! Finite-difference check of the complete READER loss (docs/algorithm.md, Losses) in f64: the
//! gradient that a learning step applies to every parameter of the policy and of the SRDN
//! equals the numerical derivative of `critic + policy` with the step's targets, ρ̄, baseline
//! and sampled actions held constant (they carry no gradient). The batch is split into the
//! learner's parts (`reader::PARTS`), so the check covers the sum of the parts' gradients too.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_learn::reader::{PARTS, Reader};
use readerlab_learn::{Episode, EpisodeParts, JointReplay, ReplayConfig};
use readerlab_scenario::{LearnerConfig, MeanBound};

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

fn check_with(config: LearnerConfig, seed: u64, threads: usize) {
    let mean_bound = config.mean_bound;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut reader: Reader<f64> = Reader::new(config, OBS, ACT, &[-1.0; ACT], &[1.0; ACT], &mut rng);
    reader.threads = threads;
    // Make the target network differ from the online one, as it does after some learning.
    for p in reader.target.params_mut().values_mut() {
        *p += rng.random_range(-0.1..0.1);
    }
    let mut replay = JointReplay::new(ReplayConfig::default()).unwrap();
    for i in 0..8 {
        replay.push(random_episode(&mut rng, i < 3, i % 2 == 0)).unwrap();
    }
    let samples = replay.sample(&mut rng, 6).unwrap();
    assert!(samples.iter().any(|s| replay.get(s.handle).unwrap().is_demo()), "the batch mixes demonstrations in");
    reader.batch.samples = samples;
    reader.fill_batch(&replay);
    reader.forward(&mut rng);
    assert_eq!(reader.batch.parts.len(), PARTS);
    assert!(reader.batch.parts.iter().all(|p| p.columns > 0), "every part holds episodes");
    assert_eq!(reader.batch.parts.iter().map(|p| p.columns).sum::<usize>(), 6);
    reader.compute_targets(&replay);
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
fn complete_reader_loss_gradient_with_the_demonstrations_cloning_term() {
    check_with(LearnerConfig { demo_bc_weight: 0.7, ..config(MeanBound::Tanh) }, 4, 2);
}
