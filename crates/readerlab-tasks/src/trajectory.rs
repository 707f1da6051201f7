//! A recorded episode: what any policy, demonstrator or human produced in a task.

use crate::{StepError, StepInfo, Task};

/// One episode as contiguous arrays: `L + 1` observations (the last is the final observation,
/// which a truncated episode's value bootstraps from), `L` actions exactly as they were passed
/// to the task (unclipped), `L` rewards, and how it ended.
#[derive(Clone, Debug, PartialEq)]
pub struct Trajectory {
    pub observation_size: usize,
    pub action_size: usize,
    /// `(L + 1) · observation_size` values, step-major.
    pub observations: Vec<f32>,
    /// `L · action_size` values, step-major.
    pub actions: Vec<f32>,
    pub rewards: Vec<f64>,
    pub terminated: bool,
    pub truncated: bool,
    /// The info of the last step (success, stage).
    pub final_info: StepInfo,
}

impl Trajectory {
    pub fn new(observation_size: usize, action_size: usize, first_observation: &[f32]) -> Self {
        Trajectory {
            observation_size,
            action_size,
            observations: first_observation.to_vec(),
            actions: Vec::new(),
            rewards: Vec::new(),
            terminated: false,
            truncated: false,
            final_info: StepInfo::default(),
        }
    }

    /// Steps in the episode (L).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    pub fn observation(&self, t: usize) -> &[f32] {
        &self.observations[t * self.observation_size..(t + 1) * self.observation_size]
    }

    pub fn action(&self, t: usize) -> &[f32] {
        &self.actions[t * self.action_size..(t + 1) * self.action_size]
    }

    /// Σ r_t.
    pub fn episode_return(&self) -> f64 {
        self.rewards.iter().sum()
    }

    /// Σ γ^t r_t.
    pub fn discounted_return(&self, gamma: f64) -> f64 {
        self.rewards.iter().rev().fold(0.0, |acc, r| r + gamma * acc)
    }

    pub fn success(&self) -> bool {
        self.final_info.success
    }
}

/// Run one episode of `task` from `reset(seed)`, asking `policy` for each action given the task
/// and the current observation, until it terminates or is truncated.
pub fn record<F>(task: &mut dyn Task, seed: Option<u64>, mut policy: F) -> Result<Trajectory, StepError>
where
    F: FnMut(&dyn Task, &[f32]) -> Vec<f32>,
{
    let spec = task.spec().clone();
    let mut observation = task.reset(seed);
    let mut trajectory = Trajectory::new(spec.observation.size(), spec.action.size(), &observation);
    loop {
        let action = policy(&*task, &observation);
        let outcome = task.step_into(&action, &mut observation)?;
        trajectory.actions.extend_from_slice(&action);
        trajectory.rewards.push(outcome.reward);
        trajectory.observations.extend_from_slice(&observation);
        trajectory.final_info = outcome.info;
        if outcome.done() {
            trajectory.terminated = outcome.terminated;
            trajectory.truncated = outcome.truncated && !outcome.terminated;
            return Ok(trajectory);
        }
    }
}
