//! The replay's arithmetic at the extremes the scenario accepts: `priority_exponent = 1e6` once
//! made every priority's leaf 0 or infinite and reached the replay's "every priority is
//! positive" panic, so validation bounds α, β and ε; this shows the bounds themselves are safe
//! (`tests/train.rs` trains runs at them).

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
