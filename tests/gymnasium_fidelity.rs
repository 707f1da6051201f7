//! Replays episodes recorded from the real Gymnasium (`MountainCarContinuous-v0` under NumPy 2,
//! `tools/gen_gymnasium_fixtures.py`) through readerlab's `MountainCar` and checks every step:
//! observation and reward within 1e-6 (in practice identical), the same terminated and
//! truncated flags, and the same terminating step.

use std::path::Path;

use readerlab_scenario::MountainCarConfig;
use readerlab_tasks::Task;
use readerlab_tasks::mountain_car::{MountainCar, Observe};
use serde_json::Value;

const TOLERANCE: f64 = 1e-6;

fn fixture() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/gymnasium/mountain_car_continuous.json");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("reading {}: {e}", path.display()));
    serde_json::from_str(&text).expect("the fixture is JSON")
}

fn number(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("expected a number, found {v}"))
}

fn flag(v: &Value) -> bool {
    v.as_bool().unwrap_or_else(|| panic!("expected a boolean, found {v}"))
}

#[derive(Default)]
struct Deviation {
    observation: f64,
    reward: f64,
    steps: usize,
    cases: usize,
}

/// Replay one case; panics with the case name and step at the first disagreement.
fn replay(case: &Value, observe: Observe, deviation: &mut Deviation) {
    let name = case["name"].as_str().unwrap();
    let start = number(&case["start_position"]);
    let mut config = MountainCarConfig::gymnasium(999);
    config.start_position = [start, start];
    let mut car = MountainCar::new(config, observe);
    let mut observation = vec![0.0f32; car.spec().observation.size()];
    car.reset_into(Some(0), &mut observation);
    assert_eq!(car.position(), start, "{name}: the start is exact");
    let expected: Vec<f64> = case["reset_observation"].as_array().unwrap().iter().map(number).collect();
    for (i, o) in observation.iter().enumerate() {
        assert_eq!(f64::from(*o), expected[i], "{name}: reset observation {i}");
    }

    let steps = case["steps"].as_array().unwrap();
    let mut terminated_at = None;
    for (t, row) in steps.iter().enumerate() {
        let row = row.as_array().unwrap();
        let action = number(&row[0]) as f32;
        assert_eq!(f64::from(action), number(&row[0]), "{name}: step {t}: the action is a float32");
        let outcome = car.step_into(&[action], &mut observation).unwrap_or_else(|e| panic!("{name}: step {}: {e}", t + 1));
        for (i, o) in observation.iter().enumerate() {
            let d = (f64::from(*o) - number(&row[1 + i])).abs();
            deviation.observation = deviation.observation.max(d);
            assert!(d <= TOLERANCE, "{name}: step {}: observation {i} is {o}, Gymnasium has {}", t + 1, row[1 + i]);
        }
        let d = (outcome.reward - number(&row[3])).abs();
        deviation.reward = deviation.reward.max(d);
        assert!(d <= TOLERANCE, "{name}: step {}: reward {}, Gymnasium has {}", t + 1, outcome.reward, row[3]);
        assert_eq!(outcome.terminated, flag(&row[4]), "{name}: step {}: terminated", t + 1);
        assert_eq!(outcome.truncated, flag(&row[5]), "{name}: step {}: truncated", t + 1);
        assert_eq!(outcome.info.success, outcome.terminated);
        if outcome.terminated {
            terminated_at = Some(t + 1);
        }
        deviation.steps += 1;
    }
    let recorded = case["stats"]["terminated_at"].as_u64().map(|s| s as usize);
    assert_eq!(terminated_at, recorded, "{name}: terminating step");
    assert!(car.episode_over(), "{name}: the episode ends where Gymnasium's did");
    if recorded.is_none() {
        assert_eq!(steps.len(), 999, "{name}: an episode that never terminates runs to the time limit");
    }
    deviation.cases += 1;
}

#[test]
fn mountain_car_matches_gymnasium() {
    let data = fixture();
    let cases = data["cases"].as_array().unwrap();
    assert!(cases.len() >= 20, "the fixture has its cases");
    let mut deviation = Deviation::default();
    for case in cases {
        replay(case, Observe::PositionAndVelocity, &mut deviation);
    }
    eprintln!(
        "Gymnasium {} / NumPy {}: {} cases, {} steps; max |obs - gymnasium| = {:e}, max |reward - gymnasium| = {:e}",
        data["gymnasium_version"], data["numpy_version"], deviation.cases, deviation.steps, deviation.observation, deviation.reward
    );
    assert_eq!(deviation.observation, 0.0, "observations are bit-identical to Gymnasium's");
    assert_eq!(deviation.reward, 0.0, "rewards are bit-identical to Gymnasium's");
}

#[test]
fn partially_observed_car_matches_gymnasium_positions() {
    // The PO car sees only the position, which must follow the same recorded trajectory.
    let data = fixture();
    let mut deviation = Deviation::default();
    for case in data["cases"].as_array().unwrap() {
        replay(case, Observe::PositionOnly, &mut deviation);
    }
    assert_eq!(deviation.observation, 0.0);
}

#[test]
fn the_fixture_covers_the_edge_cases() {
    let data = fixture();
    let cases = data["cases"].as_array().unwrap();
    let stat = |c: &Value, k: &str| c["stats"][k].as_u64().unwrap_or(0);
    assert!(cases.iter().any(|c| stat(c, "terminated_at") > 0), "some case reaches the goal");
    assert!(cases.iter().any(|c| c["stats"]["terminated_at"].is_null()), "some case is truncated");
    assert!(cases.iter().any(|c| stat(c, "left_wall_steps") > 0), "some case hits the left wall");
    assert!(cases.iter().any(|c| stat(c, "velocity_clipped_steps") > 0), "some case reaches the speed limit");
    assert!(cases.iter().any(|c| stat(c, "clipped_actions") > 0), "some case has actions outside [-1, 1]");
    assert!(
        cases.iter().any(|c| c["stats"]["final_x_below_goal_in_double"].as_bool() == Some(true)),
        "some case ends on float32(0.45), below the goal in double precision"
    );
}
