//! Logging a whole episode from its reset seed and its actions.
//!
//! A task is deterministic given the seed of its reset and the actions, so the scene of an
//! episode is replayed in a task of the same configuration instead of being carried through
//! the learner's loop. That also recovers state the observation hides (the car's velocity). The
//! replay checks every observation against the recorded one, bit for bit: a difference means the
//! seed or the configuration is not the episode's, and the scene would be a lie.

use readerlab_tasks::{Task, Trajectory};
use rerun::RecordingStream;

use crate::paths::{episodes, timeline};
use crate::scene::{Scene, StepView};

/// Why an episode could not be replayed faithfully.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    #[error(
        "episode {episode}: replaying it from reset seed {seed} gives a different observation at step {step}: the seed or the task configuration is not the episode's"
    )]
    Diverged { episode: u32, seed: u64, step: usize },
    #[error("episode {episode}: action {step} is refused by the task: {message}")]
    Action { episode: u32, step: usize, message: String },
    #[error("episode {episode}: the task's episode ended at step {step}, before the recorded episode's {length} steps")]
    EndedEarly { episode: u32, step: usize, length: usize },
    #[error("episode {episode}: the recorded episode's observations have size {got}, the task's {expected}")]
    Shape { episode: u32, got: usize, expected: usize },
    #[error("recording: {0}")]
    Stream(#[from] rerun::RecordingStreamError),
}

/// A recording's frame counter: the `step` and `sim_time` timelines.
#[derive(Clone, Copy, Debug)]
pub struct Clock {
    pub control_period: f64,
}

impl Clock {
    pub fn set(&self, rec: &RecordingStream, frame: u64) {
        rec.set_time_sequence(timeline::STEP, frame as i64);
        rec.set_duration_secs(timeline::SIM_TIME, frame as f64 * self.control_period);
    }
}

/// Replay `trajectory` in `task` from `reset(Some(seed))` and log its frames at `first_frame`,
/// `first_frame + 1`, ... (the reset, then one per step) with `episode` on the `episode`
/// timeline. Returns the number of frames logged (`len + 1`).
// Each argument is a separate fact of the replay (where to log, what to replay, where it sits
// on the timelines); bundling them would only move the list into a struct literal.
#[allow(clippy::too_many_arguments)]
pub fn log_episode(
    rec: &RecordingStream,
    scene: &mut Scene,
    task: &mut dyn Task,
    clock: Clock,
    episode: u32,
    first_frame: u64,
    seed: u64,
    trajectory: &Trajectory,
) -> Result<u64, ReplayError> {
    let size = task.spec().observation.size();
    if trajectory.observation_size != size {
        return Err(ReplayError::Shape { episode, got: trajectory.observation_size, expected: size });
    }
    rec.reset_time();
    rec.set_time_sequence(timeline::EPISODE, i64::from(episode));
    let mut observation = task.reset(Some(seed));
    if !same_bits(&observation, trajectory.observation(0)) {
        return Err(ReplayError::Diverged { episode, seed, step: 0 });
    }
    clock.set(rec, first_frame);
    scene.log_frame(rec, task, &observation, None, 0)?;
    for t in 0..trajectory.len() {
        if task.episode_over() {
            return Err(ReplayError::EndedEarly { episode, step: t, length: trajectory.len() });
        }
        let action = trajectory.action(t);
        let outcome = task.step_into(action, &mut observation).map_err(|e| ReplayError::Action { episode, step: t, message: e.to_string() })?;
        if !same_bits(&observation, trajectory.observation(t + 1)) || outcome.reward.to_bits() != trajectory.rewards[t].to_bits() {
            return Err(ReplayError::Diverged { episode, seed, step: t + 1 });
        }
        clock.set(rec, first_frame + t as u64 + 1);
        scene.log_frame(rec, task, &observation, Some(StepView { action, reward: outcome.reward }), outcome.info.stage)?;
    }
    Ok(trajectory.len() as u64 + 1)
}

/// Replay `trajectory` from `reset(Some(seed))` without logging anything: whether the task
/// reproduces it bit for bit (a recorded set's integrity check).
pub fn check_replay(task: &mut dyn Task, episode: u32, seed: u64, trajectory: &Trajectory) -> Result<(), ReplayError> {
    let size = task.spec().observation.size();
    if trajectory.observation_size != size {
        return Err(ReplayError::Shape { episode, got: trajectory.observation_size, expected: size });
    }
    let mut observation = task.reset(Some(seed));
    if !same_bits(&observation, trajectory.observation(0)) {
        return Err(ReplayError::Diverged { episode, seed, step: 0 });
    }
    for t in 0..trajectory.len() {
        if task.episode_over() {
            return Err(ReplayError::EndedEarly { episode, step: t, length: trajectory.len() });
        }
        let outcome = task.step_into(trajectory.action(t), &mut observation).map_err(|e| ReplayError::Action { episode, step: t, message: e.to_string() })?;
        if !same_bits(&observation, trajectory.observation(t + 1)) || outcome.reward.to_bits() != trajectory.rewards[t].to_bits() {
            return Err(ReplayError::Diverged { episode, seed, step: t + 1 });
        }
    }
    Ok(())
}

/// Log an episode's return, success and length at its last frame (rollouts, evaluations,
/// replays; training logs its metrics row instead).
pub fn log_result(rec: &RecordingStream, clock: Clock, episode: u32, last_frame: u64, trajectory: &Trajectory) -> Result<(), rerun::RecordingStreamError> {
    rec.reset_time();
    rec.set_time_sequence(timeline::EPISODE, i64::from(episode));
    clock.set(rec, last_frame);
    rec.log(episodes::RETURN, &rerun::Scalars::single(trajectory.episode_return()))?;
    rec.log(episodes::SUCCESS, &rerun::Scalars::single(if trajectory.success() { 1.0 } else { 0.0 }))?;
    rec.log(episodes::LENGTH, &rerun::Scalars::single(trajectory.len() as f64))?;
    Ok(())
}

fn same_bits(a: &[f32], b: &[f32]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;
    use readerlab_tasks::TaskConfig;

    fn recorded(kind: &str, seed: u64) -> (Box<dyn Task>, Trajectory) {
        let config = TaskConfig::default_for(kind).unwrap();
        let mut task = readerlab_tasks::build(&config).unwrap();
        let n = task.spec().action.size();
        let mut k = 0u32;
        let trajectory = readerlab_tasks::record(task.as_mut(), Some(seed), |_, _| {
            k += 1;
            (0..n).map(|i| ((k * 7 + i as u32 * 3) % 11) as f32 / 5.0 - 1.0).collect()
        })
        .unwrap();
        (readerlab_tasks::build(&config).unwrap(), trajectory)
    }

    #[test]
    fn replay_logs_every_frame_and_refuses_another_seed() {
        for kind in ["mountain-car-continuous", "po-mountain-car-continuous", "sequential-reach", "sequential-touch"] {
            let (mut task, trajectory) = recorded(kind, 42);
            let rec = RecordingStream::disabled();
            let mut scene = Scene::for_task(task.as_ref());
            assert!(scene.is_drawn(), "{kind}");
            let clock = Clock { control_period: 0.1 };
            let frames = log_episode(&rec, &mut scene, task.as_mut(), clock, 1, 0, 42, &trajectory).unwrap();
            assert_eq!(frames, trajectory.len() as u64 + 1, "{kind}");
            let wrong = log_episode(&rec, &mut scene, task.as_mut(), clock, 1, 0, 43, &trajectory);
            assert!(matches!(wrong, Err(ReplayError::Diverged { .. })), "{kind}: {wrong:?}");
            check_replay(task.as_mut(), 1, 42, &trajectory).unwrap();
            assert!(matches!(check_replay(task.as_mut(), 1, 43, &trajectory), Err(ReplayError::Diverged { step: 0, .. })), "{kind}");
        }
    }

    #[test]
    fn replay_refuses_a_tampered_action_or_a_trajectory_of_another_task() {
        let (mut task, mut trajectory) = recorded("sequential-reach", 5);
        let rec = RecordingStream::disabled();
        let mut scene = Scene::for_task(task.as_ref());
        let clock = Clock { control_period: 0.1 };
        trajectory.actions[6] += 0.25;
        let err = log_episode(&rec, &mut scene, task.as_mut(), clock, 2, 0, 5, &trajectory).unwrap_err();
        assert!(matches!(err, ReplayError::Diverged { step: 4, .. }), "{err}");
        let (_, car) = recorded("po-mountain-car-continuous", 5);
        let err = log_episode(&rec, &mut scene, task.as_mut(), clock, 2, 0, 5, &car).unwrap_err();
        assert!(matches!(err, ReplayError::Shape { got: 1, expected: 12, .. }), "{err}");
        assert!(err.to_string().contains("episode 2"), "{err}");
    }
}
