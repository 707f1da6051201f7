//! The replay's keys at the extremes the scenario accepts train without error:
//! `priority_exponent = 1e6` once made every priority's leaf 0 or infinite and reached the
//! replay's "every priority is positive" panic, so validation bounds α, β and ε; these runs
//! show the bounds themselves are safe.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use readerlab_learn::train::{Silent, Trainer};
use readerlab_scenario::{Override, Scenario};
use readerlab_tasks::Trajectory;

fn scenario_with(extremes: &[&str]) -> Scenario {
    let overrides: Vec<Override> = [
        "task.time_limit=30",
        "learner.hidden_size=8",
        "learner.lstm_size=8",
        "learner.batch_size=4",
        "learner.advantage_samples=2",
        "learner.learning_steps=4",
        "learner.start_episodes=2",
        "train.episodes=6",
        "train.eval_every=0",
        "train.checkpoint_every=6",
        "demos.count=2",
    ]
    .iter()
    .chain(extremes)
    .map(|s| s.parse().unwrap())
    .collect();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/po_mountain_car.toml");
    Scenario::load(&path, &overrides).unwrap_or_else(|e| panic!("{extremes:?} are inside the bounds: {e}"))
}

fn demos(scenario: &Scenario) -> Vec<Trajectory> {
    let mut task = readerlab_tasks::build(&scenario.task).unwrap();
    (0..scenario.demos.count as u64)
        .map(|i| {
            readerlab_tasks::record(task.as_mut(), Some(100 + i), |task, _| {
                let car = task.as_any().downcast_ref::<readerlab_tasks::mountain_car::MountainCar>().unwrap();
                vec![if car.velocity() >= 0.0 { 1.0 } else { -1.0 }]
            })
            .unwrap()
        })
        .collect()
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("readerlab-replay-bounds-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn the_extreme_accepted_priority_settings_train() {
    for (name, extremes) in [
        ("sharpest", &["learner.priority_exponent=1.0", "learner.is_exponent=1.0", "learner.priority_epsilon=1e-12", "learner.reward_scale=1000.0"][..]),
        ("uniform", &["learner.priority_exponent=0.0", "learner.is_exponent=0.0", "learner.priority_epsilon=1000.0"]),
        ("sharp-uncorrected", &["learner.priority_exponent=1.0", "learner.is_exponent=0.0", "learner.priority_epsilon=1e-12", "learner.reward_scale=1e-6"]),
        ("rdpgfd", &["learner.algorithm=rdpgfd", "learner.priority_exponent=1.0", "learner.is_exponent=1.0", "learner.priority_epsilon=1e-12"]),
    ] {
        let scenario = scenario_with(extremes);
        let demos = demos(&scenario);
        let dir = fresh_dir(name);
        let mut trainer = Trainer::create(scenario, 5, &dir, &demos).unwrap();
        trainer.run(&mut Silent, &Arc::new(AtomicBool::new(false))).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(trainer.episode, 6, "{name}");
        assert_eq!(trainer.learning_steps, 4 * 4, "{name}");
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// The replay's arithmetic over the whole accepted box: α, β in [0, 1] and ε in [1e-12, 1e3]
/// (drawn at the ends and log-uniformly between), raw priorities from 0 to 1e6: every draw
/// succeeds, every probability is positive and every weight finite in f32.
#[test]
fn replay_arithmetic_stays_finite_across_the_accepted_bounds() {
    use rand::{RngExt, SeedableRng};
    use readerlab_learn::{Episode, EpisodeParts, JointReplay, ReplayConfig};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(41);
    let episode = |is_demo: bool, steps: usize| {
        Episode::new(EpisodeParts {
            obs_dim: 1,
            act_dim: 1,
            observations: vec![0.0; steps + 1],
            actions: vec![0.0; steps],
            rewards: vec![0.0; steps],
            behaviour_log_probs: (!is_demo).then(|| vec![0.0; steps]),
            terminated: false,
            truncated: true,
            is_demo,
        })
        .unwrap()
    };
    for _ in 0..300 {
        let mut end_or_inside = |lo: f64, hi: f64, log: bool| match rng.random_range(0..4) {
            0 => lo,
            1 => hi,
            _ if log => (lo.ln() + rng.random::<f64>() * (hi.ln() - lo.ln())).exp(),
            _ => lo + rng.random::<f64>() * (hi - lo),
        };
        let (alpha, beta, epsilon) = (end_or_inside(0.0, 1.0, false), end_or_inside(0.0, 1.0, false), end_or_inside(1e-12, 1e3, true));
        let config = ReplayConfig { experience_capacity: 8, alpha, is_exponent: beta, epsilon, ..ReplayConfig::default() };
        let mut replay = JointReplay::new(config).unwrap();
        for i in 0..12 {
            replay.push(episode(i < 2, rng.random_range(1..1000))).unwrap();
        }
        for _ in 0..5 {
            let batch = replay.sample(&mut rng, 16).unwrap();
            for s in &batch {
                assert!(s.probability > 0.0 && (s.weight as f32).is_finite() && s.weight > 0.0, "α {alpha} β {beta} ε {epsilon}: {s:?}");
            }
            let updates: Vec<_> = batch
                .iter()
                .map(|s| {
                    let raw = match rng.random_range(0..4) {
                        0 => 0.0,
                        1 => 1e6,
                        _ => 10f64.powf(rng.random_range(-12.0..6.0)),
                    };
                    (s.handle, raw)
                })
                .collect();
            replay.update_priorities(&updates).unwrap();
        }
    }
}
