use super::*;
use crate::episode::EpisodeParts;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// An episode of `steps` steps whose first reward tags it, so tests can tell episodes apart.
fn episode(tag: f64, steps: usize, is_demo: bool) -> Episode {
    Episode::new(EpisodeParts {
        obs_dim: 1,
        act_dim: 1,
        observations: vec![0.0; steps + 1],
        actions: vec![0.0; steps],
        rewards: std::iter::once(tag).chain(std::iter::repeat_n(0.0, steps - 1)).collect(),
        behaviour_log_probs: (!is_demo).then(|| vec![-1.0; steps]),
        terminated: false,
        truncated: true,
        is_demo,
    })
    .unwrap()
}

fn tag(e: &Episode) -> f64 {
    e.rewards()[0]
}

// ---- χ² p-value: upper regularised gamma Q(k/2, x/2) (Numerical Recipes, gammq) ----

fn ln_gamma(x: f64) -> f64 {
    // Lanczos, g = 7, 9 coefficients: |error| < 1e-13 for x > 0.5.
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    let x = x - 1.0;
    let t = x + 7.5;
    let sum = C[1..].iter().enumerate().fold(C[0], |s, (i, c)| s + c / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + sum.ln()
}

fn upper_regularised_gamma(a: f64, x: f64) -> f64 {
    let gln = ln_gamma(a);
    if x < a + 1.0 {
        // Series for P(a, x).
        let (mut ap, mut sum, mut del) = (a, 1.0 / a, 1.0 / a);
        for _ in 0..1000 {
            ap += 1.0;
            del *= x / ap;
            sum += del;
            if del.abs() < sum.abs() * 1e-15 {
                break;
            }
        }
        1.0 - sum * (-x + a * x.ln() - gln).exp()
    } else {
        // Continued fraction for Q(a, x), modified Lentz.
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut d = 1.0 / b;
        let mut h = d;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            d = an * d + b;
            if d.abs() < tiny {
                d = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            d = 1.0 / d;
            let del = d * c;
            h *= del;
            if (del - 1.0).abs() < 1e-15 {
                break;
            }
        }
        (-x + a * x.ln() - gln).exp() * h
    }
}

/// p-value of Pearson's χ² statistic of `counts` against `probabilities` (`df = k − 1`).
fn chi_square_p_value(counts: &[u64], probabilities: &[f64]) -> f64 {
    let n: u64 = counts.iter().sum();
    let stat: f64 = counts
        .iter()
        .zip(probabilities)
        .map(|(&o, &p)| {
            let e = n as f64 * p;
            (o as f64 - e).powi(2) / e
        })
        .sum();
    upper_regularised_gamma((counts.len() - 1) as f64 / 2.0, stat / 2.0)
}

#[test]
fn chi_square_helper_matches_tables() {
    // χ² critical values: df 10 at 0.05 is 18.307, df 11 at 0.001 is 31.264, df 1 at 0.5 is 0.4549.
    assert!((upper_regularised_gamma(5.0, 18.307 / 2.0) - 0.05).abs() < 1e-4);
    assert!((upper_regularised_gamma(5.5, 31.264 / 2.0) - 0.001).abs() < 1e-5);
    assert!((upper_regularised_gamma(0.5, 0.4549 / 2.0) - 0.5).abs() < 1e-3);
}

/// A replay of 3 demonstrations and 9 experience episodes with priorities spread over four
/// decades, and the probabilities `P(i) = p_i^α / Σ p_j^α` written out independently of the tree.
fn spread_replay(config: ReplayConfig) -> (JointReplay, Vec<f64>) {
    let mut replay = JointReplay::new(config).unwrap();
    let mut updates = Vec::new();
    for i in 0..12 {
        let pushed = replay.push(episode(i as f64, 5 + i, i % 4 == 0)).unwrap();
        updates.push((pushed.handle, 0.01 * 2.3f64.powi(i as i32)));
    }
    replay.update_priorities(&updates).unwrap();
    let powered: Vec<f64> = updates.iter().map(|(_, p)| (p + config.epsilon).powf(config.alpha)).collect();
    let total: f64 = powered.iter().sum();
    (replay, powered.iter().map(|p| p / total).collect())
}

fn draw_counts(replay: &JointReplay, seed: u64, draws: usize) -> Vec<u64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut counts = vec![0u64; replay.len()];
    let mut batch = Vec::new();
    for _ in 0..draws / 32 {
        replay.sample_into(&mut rng, 32, &mut batch).unwrap();
        for s in &batch {
            counts[s.handle.slot()] += 1;
        }
    }
    counts
}

/// Sampling frequencies agree with P(i): Pearson's χ² test, df = 11, 64 000 draws, fixed seed,
/// passing when the p-value exceeds 0.001. The same test rejects uniform draws against P(i)
/// (p < 1e-12), so it has the power to see a wrong distribution.
#[test]
fn prioritized_sampling_frequencies_match_p_by_chi_square() {
    let (replay, expected) = spread_replay(ReplayConfig::default());
    for (h, _, _) in replay.iter() {
        assert!((replay.probability(h).unwrap() - expected[h.slot()]).abs() < 1e-14);
    }
    let counts = draw_counts(&replay, 2024, 64_000);
    let p = chi_square_p_value(&counts, &expected);
    assert!(p > 1e-3, "χ² p-value {p}, counts {counts:?}");

    let uniform_config = ReplayConfig { prioritized: false, ..ReplayConfig::default() };
    let (uniform, _) = spread_replay(uniform_config);
    let counts = draw_counts(&uniform, 2024, 64_000);
    assert!(chi_square_p_value(&counts, &expected) < 1e-12);
    let p = chi_square_p_value(&counts, &[1.0 / 12.0; 12]);
    assert!(p > 1e-3, "uniform χ² p-value {p}, counts {counts:?}");
}

/// The `demo_share` floor: the draws follow the mixture `s·P(i | D) + (1 − s)·P(i)` (χ², as
/// above), the weights stay those of `P(i)`, and `s = 0` is `sample_into` draw for draw.
#[test]
fn demo_share_draws_follow_the_mixture_and_keep_the_weights_of_p() {
    let (replay, p) = spread_replay(ReplayConfig::default());
    let demo: Vec<bool> = replay.iter().map(|(_, e, _)| e.is_demo()).collect();
    let p_demos: f64 = p.iter().zip(&demo).filter(|(_, d)| **d).map(|(q, _)| q).sum();
    for share in [0.25, 0.5, 1.0 - 1e-9] {
        let mixture: Vec<f64> = p.iter().zip(&demo).map(|(q, &d)| share * if d { q / p_demos } else { 0.0 } + (1.0 - share) * q).collect();
        let mut rng = ChaCha8Rng::seed_from_u64(77);
        let (mut counts, mut batch) = (vec![0u64; replay.len()], Vec::new());
        for _ in 0..2_000 {
            replay.sample_with_demo_share_into(&mut rng, 32, share, &mut batch).unwrap();
            for s in &batch {
                counts[s.handle.slot()] += 1;
                assert_eq!(s.weight, replay.weight(s.handle).unwrap(), "the weight of P(i)");
            }
        }
        // Slots with no mass under the mixture (experience at share 1) must get no draws.
        let kept: Vec<usize> = (0..mixture.len()).filter(|&i| mixture[i] > 1e-6).collect();
        assert!((0..mixture.len()).all(|i| kept.contains(&i) || counts[i] == 0));
        let pv = chi_square_p_value(&kept.iter().map(|&i| counts[i]).collect::<Vec<_>>(), &kept.iter().map(|&i| mixture[i]).collect::<Vec<_>>());
        assert!(pv > 1e-3, "share {share}: χ² p-value {pv}, counts {counts:?}");
    }
    let (mut a, mut b) = (ChaCha8Rng::seed_from_u64(5), ChaCha8Rng::seed_from_u64(5));
    let (mut x, mut y) = (Vec::new(), Vec::new());
    replay.sample_into(&mut a, 64, &mut x).unwrap();
    replay.sample_with_demo_share_into(&mut b, 64, 0.0, &mut y).unwrap();
    assert_eq!(x, y);
}

#[test]
fn importance_weights_follow_the_weight_equation() {
    let (replay, expected) = spread_replay(ReplayConfig::default());
    let n_steps: usize = (0..12).map(|i| 5 + i).sum();
    assert_eq!(replay.total_steps(), n_steps);
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    for s in replay.sample(&mut rng, 200).unwrap() {
        let p = expected[s.handle.slot()];
        assert!((s.probability - p).abs() < 1e-14);
        let w = 1.0 / (n_steps as f64 * p);
        assert!((s.weight - w).abs() < 1e-12 * w, "{} vs {w}", s.weight);
    }
    // β = 1 makes the expected weighted per-step update uniform: Σ_i P(i)·w_i·L(i) = 1.
    let unbiased: f64 = replay.iter().map(|(h, e, _)| replay.probability(h).unwrap() * replay.weight(h).unwrap() * e.len() as f64).sum();
    assert!((unbiased - 1.0).abs() < 1e-12);

    let half = ReplayConfig { is_exponent: 0.5, ..ReplayConfig::default() };
    let (replay, expected) = spread_replay(half);
    for (h, _, _) in replay.iter() {
        let w = (1.0 / (n_steps as f64 * expected[h.slot()])).sqrt();
        assert!((replay.weight(h).unwrap() - w).abs() < 1e-12 * w);
    }

    // Uniform: P = 1/n, w = n/N, 1/mean episode length.
    let (replay, _) = spread_replay(ReplayConfig { prioritized: false, ..ReplayConfig::default() });
    for s in replay.sample(&mut rng, 50).unwrap() {
        assert_eq!(s.probability, 1.0 / 12.0);
        assert!((s.weight - 12.0 / n_steps as f64).abs() < 1e-15);
    }
}

#[test]
fn fifo_evicts_oldest_experience_and_never_demonstrations() {
    let config = ReplayConfig { experience_capacity: 3, ..ReplayConfig::default() };
    let mut replay = JointReplay::new(config).unwrap();
    let d0 = replay.push(episode(100.0, 4, true)).unwrap();
    let mut handles = Vec::new();
    let mut evicted = Vec::new();
    for i in 0..6 {
        let pushed = replay.push(episode(i as f64, 2 + i, false)).unwrap();
        if i == 2 {
            // A demonstration arriving while E is full is added, nothing is evicted.
            assert!(replay.push(episode(101.0, 3, true)).unwrap().evicted.is_none());
        }
        handles.push(pushed.handle);
        if let Some((h, e)) = pushed.evicted {
            evicted.push((h, tag(&e)));
        }
    }
    // Pushes 3, 4, 5 evict 0, 1, 2, in that order, with their original handles.
    assert_eq!(evicted, vec![(handles[0], 0.0), (handles[1], 1.0), (handles[2], 2.0)]);
    assert_eq!(replay.num_experience(), 3);
    assert_eq!(replay.num_demonstrations(), 2);
    assert_eq!(replay.len(), 5);
    let fifo: Vec<f64> = replay.experience().map(|(_, e)| tag(e)).collect();
    assert_eq!(fifo, vec![3.0, 4.0, 5.0]);
    let demos: Vec<f64> = replay.demonstrations().map(|(_, e)| tag(e)).collect();
    assert_eq!(demos, vec![100.0, 101.0]);
    assert_eq!(tag(replay.get(d0.handle).unwrap()), 100.0);
    // N counts the steps of what is stored: demos 4 + 3, experience 5 + 6 + 7.
    assert_eq!(replay.total_steps(), 4 + 3 + 5 + 6 + 7);
    // Evicted handles are stale even though their slots were reused.
    for h in &handles[..3] {
        assert!(replay.get(*h).is_none());
        assert!(replay.priority(*h).is_none());
    }
    assert_eq!(handles[3].slot(), handles[0].slot());
    let ids: Vec<u64> = handles.iter().map(|h| h.id()).collect();
    assert_eq!(ids, vec![1, 2, 3, 5, 6, 7]);
}

#[test]
fn new_episodes_enter_at_the_running_maximum_priority() {
    let mut replay = JointReplay::new(ReplayConfig::default()).unwrap();
    let a = replay.push(episode(0.0, 3, false)).unwrap().handle;
    assert_eq!(replay.priority(a), Some(1.0));
    let b = replay.push(episode(1.0, 3, true)).unwrap().handle;
    assert_eq!(replay.priority(b), Some(1.0));
    assert_eq!(replay.update_priorities(&[(a, 7.5), (b, 0.25)]).unwrap(), 2);
    let eps = replay.config().epsilon;
    assert_eq!(replay.priority(a), Some(7.5 + eps));
    assert_eq!(replay.priority(b), Some(0.25 + eps));
    let c = replay.push(episode(2.0, 3, true)).unwrap().handle;
    assert_eq!(replay.priority(c), Some(7.5 + eps));
    // Lowering the maximum episode's priority does not lower the running maximum.
    replay.update_priorities(&[(a, 0.5)]).unwrap();
    let d = replay.push(episode(3.0, 3, false)).unwrap().handle;
    assert_eq!(replay.priority(d), Some(7.5 + eps));
    assert_eq!(replay.max_priority(), 7.5 + eps);
    // A zero priority stays positive (ε) and drawable.
    replay.update_priorities(&[(d, 0.0)]).unwrap();
    assert_eq!(replay.priority(d), Some(eps));
    assert!(replay.probability(d).unwrap() > 0.0);
}

#[test]
fn stale_and_invalid_updates() {
    let config = ReplayConfig { experience_capacity: 1, ..ReplayConfig::default() };
    let mut replay = JointReplay::new(config).unwrap();
    let old = replay.push(episode(0.0, 2, false)).unwrap().handle;
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let sampled = replay.sample(&mut rng, 1).unwrap()[0].handle;
    assert_eq!(sampled, old);
    let new = replay.push(episode(1.0, 2, false)).unwrap().handle;
    // The sampled episode was evicted before its update arrived: ignored, the new one untouched.
    assert_eq!(replay.update_priorities(&[(sampled, 50.0)]).unwrap(), 0);
    assert_eq!(replay.priority(new), Some(1.0));
    assert_eq!(replay.max_priority(), 1.0);
    // Invalid values are refused before anything is applied.
    for bad in [f64::NAN, -1.0, f64::INFINITY] {
        let err = replay.update_priorities(&[(new, 3.0), (new, bad)]).unwrap_err();
        assert!(matches!(err, ReplayError::InvalidPriority { index: 1, .. }));
        assert_eq!(replay.priority(new), Some(1.0));
    }
    // Duplicates: the last value wins.
    replay.update_priorities(&[(new, 3.0), (new, 2.0)]).unwrap();
    assert_eq!(replay.priority(new), Some(2.0 + config.epsilon));
    assert!(matches!(JointReplay::new(ReplayConfig::default()).unwrap().sample(&mut rng, 4), Err(ReplayError::Empty)));
}

#[test]
fn priority_statistics_average_each_buffer() {
    let mut replay = JointReplay::new(ReplayConfig { epsilon: 0.5, ..ReplayConfig::default() }).unwrap();
    assert_eq!(replay.stats().mean_demonstration_priority, None);
    let d = replay.push(episode(0.0, 2, true)).unwrap().handle;
    let e1 = replay.push(episode(1.0, 3, false)).unwrap().handle;
    let e2 = replay.push(episode(2.0, 4, false)).unwrap().handle;
    replay.update_priorities(&[(d, 89.5), (e1, 0.5), (e2, 1.5)]).unwrap();
    let stats = replay.stats();
    assert_eq!(stats.demonstrations, 1);
    assert_eq!(stats.experience, 2);
    assert_eq!(stats.mean_demonstration_priority, Some(90.0));
    assert_eq!(stats.mean_experience_priority, Some(1.5));
    assert_eq!(stats.max_priority, 90.0);
    assert_eq!(stats.total_steps, 9);
}

#[test]
fn invalid_configurations_are_refused() {
    for config in [
        ReplayConfig { experience_capacity: 0, ..ReplayConfig::default() },
        ReplayConfig { alpha: -0.1, ..ReplayConfig::default() },
        ReplayConfig { is_exponent: f64::NAN, ..ReplayConfig::default() },
        ReplayConfig { epsilon: 0.0, ..ReplayConfig::default() },
        ReplayConfig { initial_max_priority: 0.0, ..ReplayConfig::default() },
    ] {
        assert!(matches!(JointReplay::new(config), Err(ReplayError::Config(_))), "{config:?}");
    }
    let parsed: ReplayConfig = serde_json::from_str(r#"{"prioritized": false}"#).unwrap();
    assert_eq!(parsed, ReplayConfig { prioritized: false, ..ReplayConfig::default() });
}

/// Serialise, deserialise, and the copy behaves bit for bit as the original: same draws, same
/// evictions, same bytes after the same further operations.
#[test]
fn checkpoint_round_trip_is_bit_exact() {
    let config = ReplayConfig { experience_capacity: 5, ..ReplayConfig::default() };
    let mut replay = JointReplay::new(config).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    for i in 0..2 {
        replay.push(episode(100.0 + i as f64, 3, true)).unwrap();
    }
    let mut batch = Vec::new();
    for i in 0..8 {
        replay.push(episode(i as f64, 2 + i % 3, false)).unwrap();
        replay.sample_into(&mut rng, 4, &mut batch).unwrap();
        let updates: Vec<_> = batch.iter().map(|s| (s.handle, 0.1 + 1.7 * s.probability + i as f64 / 3.0)).collect();
        replay.update_priorities(&updates).unwrap();
    }
    let bytes = replay.to_bytes();
    assert_eq!(&bytes[..16], FORMAT_MAGIC);
    let mut copy = JointReplay::from_bytes(&bytes).unwrap();
    assert_eq!(copy, replay);
    let mut via_io = Vec::new();
    replay.write_to(&mut via_io).unwrap();
    assert_eq!(JointReplay::read_from(via_io.as_slice()).unwrap(), replay);

    // Continue both with generators in the same state.
    let mut rng_a = ChaCha8Rng::seed_from_u64(77);
    let mut rng_b = rng_a.clone();
    let (mut batch_a, mut batch_b) = (Vec::new(), Vec::new());
    for i in 0..6 {
        let pa = replay.push(episode(50.0 + i as f64, 3, false)).unwrap();
        let pb = copy.push(episode(50.0 + i as f64, 3, false)).unwrap();
        assert_eq!(pa.handle, pb.handle);
        assert_eq!(pa.evicted.map(|(h, e)| (h, tag(&e))), pb.evicted.map(|(h, e)| (h, tag(&e))));
        replay.sample_into(&mut rng_a, 8, &mut batch_a).unwrap();
        copy.sample_into(&mut rng_b, 8, &mut batch_b).unwrap();
        for (a, b) in batch_a.iter().zip(&batch_b) {
            assert_eq!(a.handle, b.handle);
            assert_eq!(a.probability.to_bits(), b.probability.to_bits());
            assert_eq!(a.weight.to_bits(), b.weight.to_bits());
        }
        let updates: Vec<_> = batch_a.iter().map(|s| (s.handle, s.weight * 3.0)).collect();
        replay.update_priorities(&updates).unwrap();
        copy.update_priorities(&updates).unwrap();
    }
    assert_eq!(replay.to_bytes(), copy.to_bytes());
}

#[test]
fn corrupt_checkpoints_are_refused() {
    let mut replay = JointReplay::new(ReplayConfig { experience_capacity: 2, ..ReplayConfig::default() }).unwrap();
    replay.push(episode(0.0, 2, true)).unwrap();
    replay.push(episode(1.0, 2, false)).unwrap();
    let bytes = replay.to_bytes();
    assert!(matches!(JointReplay::from_bytes(b"not a replay at all"), Err(ReplayError::BadMagic)));
    let mut wrong_version = bytes.clone();
    wrong_version[16] = 9;
    assert!(matches!(JointReplay::from_bytes(&wrong_version), Err(ReplayError::UnsupportedVersion(9))));
    assert!(matches!(JointReplay::from_bytes(&bytes[..bytes.len() - 3]), Err(ReplayError::Decode(_))));
    let mut trailing = bytes.clone();
    trailing.push(0);
    assert!(matches!(JointReplay::from_bytes(&trailing), Err(ReplayError::Decode(_))));

    // Structural tampering, through serde_json's value tree (no float text parsing involved).
    let value = serde_json::to_value(&replay).unwrap();
    assert_eq!(serde_json::from_value::<JointReplay>(value.clone()).unwrap(), replay);
    let tamper = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut v = value.clone();
        edit(&mut v);
        serde_json::from_value::<JointReplay>(v).unwrap_err().to_string()
    };
    assert!(tamper(&|v| v["fifo"] = serde_json::json!([0])).contains("FIFO"));
    assert!(tamper(&|v| v["fifo"] = serde_json::json!([])).contains("FIFO"));
    assert!(tamper(&|v| v["tree"] = serde_json::json!([1.0])).contains("tree leaves"));
    assert!(tamper(&|v| v["slots"][1]["id"] = serde_json::json!(0)).contains("share an id"));
    assert!(tamper(&|v| v["next_id"] = serde_json::json!(1)).contains("next id"));
    assert!(tamper(&|v| v["slots"][0]["priority"] = serde_json::json!(5.0)).contains("priority"));
    assert!(tamper(&|v| v["slots"][0]["episode"]["rewards"] = serde_json::json!([1.0])).contains("expected"));
}
