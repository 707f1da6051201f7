//! The learning step's results do not depend on the number of threads it runs on
//! (`Reader::threads`): the batch is always split into `reader::PARTS` parts, each with its own
//! generator for the sampled actions, and their gradients are summed in part order. And a step
//! whose loss is not finite applies nothing; and the trust region (`trust_region`) changes
//! nothing where it does not bind and keeps its average policy as documented.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_learn::reader::Reader;
use readerlab_learn::shared::{LearnError, StepStats};
use readerlab_learn::{Episode, EpisodeParts, JointReplay, ReplayConfig};
use readerlab_nn::Network;
use readerlab_scenario::{LearnerConfig, MeanBound};

const OBS: usize = 3;
const ACT: usize = 2;

fn random_episode(rng: &mut ChaCha8Rng, is_demo: bool, terminated: bool) -> Episode {
    let steps = rng.random_range(1..30usize);
    let observations = (0..(steps + 1) * OBS).map(|_| rng.random_range(-1.0..1.0f32)).collect();
    let actions = (0..steps * ACT).map(|_| rng.random_range(-1.5..1.5f32)).collect();
    let rewards = (0..steps).map(|_| rng.random_range(-1.0..2.0f64)).collect();
    let behaviour_log_probs = if is_demo { None } else { Some((0..steps).map(|_| rng.random_range(-3.0..0.5f64)).collect()) };
    Episode::new(EpisodeParts { obs_dim: OBS, act_dim: ACT, observations, actions, rewards, behaviour_log_probs, terminated, truncated: !terminated, is_demo })
        .unwrap()
}

/// A reader (f32, small widths, an odd batch so the parts differ in size) and a replay of mixed
/// demonstrations and experience, terminated and truncated.
fn setup(mean_bound: MeanBound, batch_size: usize) -> (Reader<f32>, JointReplay, ChaCha8Rng) {
    setup_with(LearnerConfig { batch_size, mean_bound, ..small_config() })
}

fn small_config() -> LearnerConfig {
    LearnerConfig { hidden_size: 16, lstm_size: 12, advantage_samples: 5, ..LearnerConfig::paper_for("sequential-reach") }
}

fn setup_with(config: LearnerConfig) -> (Reader<f32>, JointReplay, ChaCha8Rng) {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let reader = Reader::new(config, OBS, ACT, &[-1.0; ACT], &[1.0; ACT], &mut rng);
    let mut replay = JointReplay::new(ReplayConfig::default()).unwrap();
    for i in 0..20 {
        replay.push(random_episode(&mut rng, i < 5, i % 3 == 0)).unwrap();
    }
    (reader, replay, rng)
}

/// Everything a learning step changes, as bits.
fn state(reader: &Reader<f32>, replay: &JointReplay) -> Vec<Vec<u8>> {
    let policy = reader.policy.params().layout();
    let value = reader.srdn.params().layout();
    vec![
        reader.policy.to_safetensors().unwrap(),
        reader.srdn.to_safetensors().unwrap(),
        reader.target.to_safetensors().unwrap(),
        reader.policy_optimizer.to_safetensors(policy).unwrap(),
        reader.value_optimizer.to_safetensors(value).unwrap(),
        replay.to_bytes(),
    ]
}

fn run(threads: usize, mean_bound: MeanBound, batch_size: usize, steps: usize) -> (Vec<Vec<u8>>, Vec<StepStats>) {
    run_with(threads, LearnerConfig { batch_size, mean_bound, ..small_config() }, steps)
}

fn run_with(threads: usize, config: LearnerConfig, steps: usize) -> (Vec<Vec<u8>>, Vec<StepStats>) {
    let (mut reader, mut replay, mut rng) = setup_with(config);
    reader.threads = threads;
    let stats = (0..steps).map(|_| reader.learning_step(&mut replay, &mut rng).unwrap()).collect();
    (state(&reader, &replay), stats)
}

fn stats_bits(stats: &[StepStats]) -> Vec<[u64; 7]> {
    stats
        .iter()
        .map(|s| {
            [
                s.critic_loss.to_bits(),
                s.policy_loss.to_bits(),
                s.mean_abs_td.to_bits(),
                s.mean_rho_experience.to_bits(),
                s.mean_rho_demonstration.to_bits(),
                s.policy_grad_norm.to_bits(),
                s.value_grad_norm.to_bits(),
            ]
        })
        .collect()
}

#[test]
fn learning_step_is_bit_identical_on_one_two_and_three_threads() {
    for (mean_bound, batch_size) in [(MeanBound::None, 7), (MeanBound::Tanh, 8), (MeanBound::None, 1)] {
        let (one, one_stats) = run(1, mean_bound, batch_size, 6);
        let (before, _) = run(1, mean_bound, batch_size, 0);
        assert!((0..3).all(|i| one[i] != before[i]) && one[5] != before[5], "the steps change the networks and the priorities");
        assert!(one_stats.iter().all(|s| s.critic_loss.is_finite() && s.policy_loss.is_finite()));
        for threads in [2, 3] {
            let (other, other_stats) = run(threads, mean_bound, batch_size, 6);
            assert_eq!(one, other, "networks, optimisers or priorities differ with {threads} threads ({mean_bound:?}, batch {batch_size})");
            assert_eq!(stats_bits(&one_stats), stats_bits(&other_stats), "stats differ with {threads} threads");
            assert_eq!(one_stats.iter().map(|s| s.demonstrations).collect::<Vec<_>>(), other_stats.iter().map(|s| s.demonstrations).collect::<Vec<_>>());
        }
    }
}

#[test]
fn learning_step_is_reproducible() {
    let (a, a_stats) = run(2, MeanBound::None, 7, 4);
    let (b, b_stats) = run(2, MeanBound::None, 7, 4);
    assert_eq!(a, b);
    assert_eq!(stats_bits(&a_stats), stats_bits(&b_stats));
}

#[test]
fn a_non_finite_loss_applies_nothing() {
    for threads in [1, 2] {
        let (mut reader, mut replay, mut rng) = setup(MeanBound::None, 7);
        reader.threads = threads;
        reader.learning_step(&mut replay, &mut rng).unwrap();
        // A NaN in the value head's parameters makes V, and so the critic loss, NaN.
        let last = reader.srdn.params().len() - 1;
        reader.srdn.params_mut().values_mut()[last] = f32::NAN;
        let before = state(&reader, &replay);
        match reader.learning_step(&mut replay, &mut rng) {
            Err(LearnError::NonFinite { which, value }) => assert!(which.ends_with("loss") && !value.is_finite(), "{which}"),
            other => panic!("expected a non-finite loss, got {other:?}"),
        }
        let after = state(&reader, &replay);
        // Safetensors of a NaN parameter still compare equal as bytes.
        assert_eq!(before, after, "nothing was applied ({threads} threads)");
    }
}

#[test]
fn a_trust_region_that_never_binds_changes_nothing() {
    for mean_bound in [MeanBound::None, MeanBound::Tanh] {
        let config = LearnerConfig { batch_size: 7, mean_bound, ..small_config() };
        let (paper, paper_stats) = run_with(1, config.clone(), 5);
        let (wide, wide_stats) = run_with(2, LearnerConfig { trust_region: 1e30, ..config }, 5);
        assert_eq!(paper, wide, "{mean_bound:?}");
        assert_eq!(stats_bits(&paper_stats), stats_bits(&wide_stats));
    }
}

#[test]
fn a_binding_trust_region_changes_the_update_the_same_way_on_any_thread_count() {
    let config = LearnerConfig { batch_size: 7, trust_region: 1e-4, ..small_config() };
    let (paper, _) = run_with(1, LearnerConfig { trust_region: 0.0, ..config.clone() }, 5);
    let (one, _) = run_with(1, config.clone(), 5);
    let (two, _) = run_with(2, config, 5);
    assert_ne!(one[0], paper[0], "the projection changed the policy's update");
    assert_eq!(one, two);
}

#[test]
fn the_average_policy_follows_the_policy_at_its_decay() {
    // α = 0: the average is the policy after every update; α → 1 it stays where it started.
    let (mut reader, mut replay, mut rng) = setup_with(LearnerConfig { batch_size: 7, trust_region: 0.01, average_policy_decay: 0.0, ..small_config() });
    let start = reader.policy.to_safetensors().unwrap();
    assert_eq!(reader.average.as_ref().unwrap().to_safetensors().unwrap(), start, "the average starts at the policy");
    for _ in 0..3 {
        reader.learning_step(&mut replay, &mut rng).unwrap();
        assert_eq!(reader.average.as_ref().unwrap().params().values(), reader.policy.params().values());
    }
    let (mut slow, mut replay, mut rng) = setup_with(LearnerConfig { batch_size: 7, trust_region: 0.01, average_policy_decay: 0.999_999, ..small_config() });
    slow.learning_step(&mut replay, &mut rng).unwrap();
    let (average, policy) = (slow.average.as_ref().unwrap().params().values(), slow.policy.params().values());
    assert_ne!(average, policy);
    let original = setup_with(small_config()).0.policy;
    let moved = |a: &[f32], b: &[f32]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0f32, f32::max);
    assert!(moved(average, original.params().values()) < 1e-5 * moved(policy, original.params().values()).max(1e-6) + 1e-6);
    assert!(LearnerConfig::paper_for("sequential-reach").trust_region == 0.0, "the paper has no trust region");
}
