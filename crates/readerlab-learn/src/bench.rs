//! Timing of [`Reader::learning_step`], the whole inner loop of Algorithm 1 as training runs
//! it: sampling a batch from the joint replay by priority, the networks forward with the `n`
//! sampled actions per step, Retrace / one-step targets, losses, backpropagation through time,
//! one Adam step on each network, the soft target update and the priority update.
//!
//! The workload follows `shared/bench/torch_reference.py`: batch 32, `n = 16`, widths 64 (the
//! defaults of [`LearnerConfig::paper_for`]), episodes of lengths `T − (7b mod (T/2 + 1))`, a
//! quarter of them demonstrations. Unlike the reference, the batch is sampled from a replay of
//! [`EPISODES`] such episodes, so its lengths vary a little from step to step; the sequence of
//! batches is the same for any number of threads (the learning step does not depend on it).

use std::time::Instant;

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use readerlab_scenario::LearnerConfig;

use crate::episode::{Episode, EpisodeParts};
use crate::reader::Reader;
use crate::replay::{JointReplay, ReplayConfig};

/// Episodes in the benchmark's replay (the first quarter are demonstrations).
pub const EPISODES: usize = 64;

/// Learning steps run before the timed ones (buffers grow to their size).
const WARM_UP: usize = 3;

/// Times `steps` learning steps of READER at the paper's sizes (batch 32, `n = 16`, widths 64)
/// for episodes of up to `t` steps with `obs` observation and `act` action features, the
/// learning step run on `threads` threads ([`Reader::threads`]), after a few warm-up steps.
/// Returns the median and the fastest step in milliseconds.
///
/// # Panics
/// If `t`, `obs`, `act` or `steps` is 0, or a learning step fails (it does not on this data).
pub fn bench_learning_step(t: usize, obs: usize, act: usize, threads: usize, steps: usize) -> (f64, f64) {
    assert!(t > 0 && obs > 0 && act > 0 && steps > 0, "bench: T, obs, act and steps must be positive");
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let config = LearnerConfig::paper_for("bench");
    let replay_config = ReplayConfig {
        experience_capacity: config.experience_capacity.max(EPISODES),
        prioritized: config.prioritized,
        alpha: config.priority_exponent,
        is_exponent: config.is_exponent,
        epsilon: config.priority_epsilon,
        ..ReplayConfig::default()
    };
    let mut replay = JointReplay::new(replay_config).expect("a valid replay configuration");
    for b in 0..EPISODES {
        let length = t - (b * 7) % (t / 2 + 1);
        replay.push(random_episode(&mut rng, length, obs, act, b < EPISODES / 4, b % 3 == 0)).expect("a valid episode");
    }
    let (low, high) = (vec![-1.0; act], vec![1.0; act]);
    let mut reader: Reader<f32> = Reader::new(config, obs, act, &low, &high, &mut rng);
    reader.threads = threads;
    let mut times = Vec::with_capacity(steps);
    for i in 0..WARM_UP + steps {
        let start = Instant::now();
        reader.learning_step(&mut replay, &mut rng).expect("a learning step on the benchmark's replay");
        if i >= WARM_UP {
            times.push(start.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    (times[times.len() / 2], times[0])
}

/// An episode of `steps` steps with random observations, actions, rewards and (for
/// experience) behaviour log-densities, ending terminated or truncated.
fn random_episode(rng: &mut ChaCha8Rng, steps: usize, obs: usize, act: usize, is_demo: bool, terminated: bool) -> Episode {
    let observations = (0..(steps + 1) * obs).map(|_| rng.random_range(-1.0..1.0f32)).collect();
    let actions = (0..steps * act).map(|_| rng.random_range(-1.0..1.0f32)).collect();
    let rewards = (0..steps).map(|_| rng.random_range(-1.0..1.0f64)).collect();
    let behaviour_log_probs = (!is_demo).then(|| (0..steps).map(|_| rng.random_range(-3.0..0.0f64)).collect());
    Episode::new(EpisodeParts { obs_dim: obs, act_dim: act, observations, actions, rewards, behaviour_log_probs, terminated, truncated: !terminated, is_demo })
        .expect("a valid episode")
}
