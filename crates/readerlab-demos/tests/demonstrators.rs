//! The scripted demonstrators do what they are for: experts succeed, the sub-optimal one
//! succeeds worse, and sets are reproducible.

use readerlab_demos::record_set;
use readerlab_scenario::{DemoSource, DemosConfig, TaskConfig};

fn demos(source: DemoSource, count: u32) -> DemosConfig {
    DemosConfig { source, count, ..DemosConfig::default() }
}

fn mean(v: impl Iterator<Item = f64>) -> f64 {
    let v: Vec<f64> = v.collect();
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn mountain_car_expert_reaches_the_goal_every_time() {
    let task = TaskConfig::default_for("po-mountain-car-continuous").unwrap();
    let set = record_set(&task, &demos(DemoSource::Scripted, 50)).unwrap();
    assert_eq!(set.len(), 50);
    for t in &set {
        assert!(t.success() && t.terminated && !t.truncated, "length {}", t.len());
        assert!(t.len() < 200);
        assert!(t.episode_return() > 80.0, "return {}", t.episode_return());
        assert_eq!(t.observations.len(), (t.len() + 1) * t.observation_size);
    }
}

#[test]
fn suboptimal_mountain_car_demonstrator_succeeds_worse() {
    let task = TaskConfig::default_for("po-mountain-car-continuous").unwrap();
    let expert = record_set(&task, &demos(DemoSource::Scripted, 20)).unwrap();
    let weak = record_set(&task, &demos(DemoSource::Suboptimal, 20)).unwrap();
    for t in &weak {
        assert!(t.success(), "the sub-optimal demonstrator still reaches the goal (length {})", t.len());
    }
    let (e, w) = (mean(expert.iter().map(|t| t.episode_return())), mean(weak.iter().map(|t| t.episode_return())));
    let (el, wl) = (mean(expert.iter().map(|t| t.len() as f64)), mean(weak.iter().map(|t| t.len() as f64)));
    assert!(w < e - 3.0 && wl > el + 30.0, "expert return {e:.1} in {el:.0} steps, sub-optimal {w:.1} in {wl:.0}");
}

#[test]
fn sequential_reach_expert_reaches_all_targets_in_order() {
    let task = TaskConfig::default_for("sequential-reach").unwrap();
    let set = record_set(&task, &demos(DemoSource::Scripted, 200)).unwrap();
    let successes = set.iter().filter(|t| t.success()).count();
    assert!(successes >= 196, "{successes} of 200");
    let wall_free = set.iter().all(|t| t.rewards.iter().all(|&r| r >= 0.0));
    assert!(wall_free, "the expert never leaves the field");
}

#[test]
fn sets_are_reproducible_and_prefix_stable() {
    let task = TaskConfig::default_for("sequential-reach").unwrap();
    let noisy = DemosConfig { noise: 0.2, reaction_delay: 1, ..demos(DemoSource::Scripted, 8) };
    let a = record_set(&task, &noisy).unwrap();
    let b = record_set(&task, &noisy).unwrap();
    assert_eq!(a, b);
    let longer = record_set(&task, &DemosConfig { count: 9, ..noisy.clone() }).unwrap();
    assert_eq!(&longer[..8], &a[..]);
    let clean = record_set(&task, &demos(DemoSource::Scripted, 8)).unwrap();
    assert_ne!(a, clean, "noise changes the actions");
}

#[test]
fn no_demonstrations_is_an_empty_set() {
    let task = TaskConfig::default_for("sequential-reach").unwrap();
    assert!(record_set(&task, &demos(DemoSource::None, 0)).unwrap().is_empty());
    assert!(record_set(&task, &demos(DemoSource::None, 3)).is_err());
}
