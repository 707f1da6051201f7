//! Episodes, the unit of replay (docs/design.md, "Decisions already taken": *episodes are the unit of
//! replay, stored as contiguous arrays*).
//!
//! An episode of `L` steps holds
//! - `L + 1` observations `X_0 … X_L`, row-major, `obs_dim` values each (`f32`, the tasks'
//!   dtype). The final observation `X_L` is kept because a truncated episode bootstraps
//!   `V'(X_L)` (docs/algorithm.md, "Targets");
//! - `L` actions `a_0 … a_{L-1}`, `act_dim` values each (`f32`): the **unclipped** samples of the
//!   behaviour policy, as docs/algorithm.md "Networks" requires (the environment clips, the replay
//!   does not);
//! - `L` rewards `r_0 … r_{L-1}` as `f64`: that is the tasks' type (`readerlab_tasks::Step`), so
//!   storing it is lossless and returns computed from the replay equal the ones the rollout
//!   reported; targets are computed in `f64` too (see [`crate::targets`]), which costs nothing at
//!   `L ≤ 200` and keeps `log π − log μ` free of cancellation when both are large and negative;
//! - optionally `L` behaviour log-densities `log μ(a_t|X_t)` (`f64`): required for experience
//!   (Retrace needs them), `None` for a demonstration whose behaviour policy is unknown — an
//!   explicit marker rather than NaNs, so every stored number is finite;
//! - the end flags `terminated` / `truncated` (Gymnasium semantics; when both are set,
//!   termination takes precedence, see [`Episode::bootstraps_at_end`]) and `is_demo`.
//!
//! Every constructor validates: sizes agree, every value is finite, `L ≥ 1`, experience carries
//! its behaviour log-densities, and the episode has ended (at least one flag set). Deserialising
//! runs the same validation, so a corrupt checkpoint is an error, never a silently wrong episode.

use readerlab_tasks::Trajectory;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Why an episode was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EpisodeError {
    #[error("{what} must be at least 1, got 0")]
    ZeroDimension { what: &'static str },
    #[error("an episode needs at least one step")]
    Empty,
    #[error("{what}: expected {expected} values, got {got}")]
    Length { what: &'static str, expected: usize, got: usize },
    #[error("{what}[{index}] is not finite ({value})")]
    NotFinite { what: &'static str, index: usize, value: f64 },
    #[error("an experience episode needs its behaviour log-densities log μ(a_t|X_t)")]
    MissingBehaviour,
    #[error("the episode has not ended: neither terminated nor truncated is set")]
    NotEnded,
}

/// The plain fields of an [`Episode`], unvalidated: what [`Episode::new`] takes and
/// [`Episode::into_parts`] gives back (to reuse the allocations), and the serialised form.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeParts {
    /// Values per observation (`≥ 1`).
    pub obs_dim: usize,
    /// Values per action (`≥ 1`); the `d` of the "dth-root" trace option.
    pub act_dim: usize,
    /// `(L + 1) · obs_dim` values: `X_0 … X_L`, the final observation included.
    pub observations: Vec<f32>,
    /// `L · act_dim` values: the unclipped sampled actions `a_0 … a_{L-1}`.
    pub actions: Vec<f32>,
    /// `L` rewards `r_0 … r_{L-1}`.
    pub rewards: Vec<f64>,
    /// `L` behaviour log-densities `log μ(a_t|X_t)`; `None` for a demonstration whose behaviour
    /// policy is unknown. Required when `is_demo` is false.
    pub behaviour_log_probs: Option<Vec<f64>>,
    /// The episode ended in an absorbing state: nothing is bootstrapped after its last step.
    pub terminated: bool,
    /// The episode was cut by the time limit: `V'(X_L)` is bootstrapped at its last step.
    pub truncated: bool,
    /// The episode belongs to the demonstration buffer D.
    pub is_demo: bool,
}

/// One validated, immutable episode (see the module documentation for the layout).
#[derive(Debug, Clone, PartialEq)]
pub struct Episode {
    parts: EpisodeParts,
}

fn check_finite<T: Copy + Into<f64>>(what: &'static str, values: &[T]) -> Result<(), EpisodeError> {
    match values.iter().position(|&v| !v.into().is_finite()) {
        None => Ok(()),
        Some(index) => Err(EpisodeError::NotFinite { what, index, value: values[index].into() }),
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), EpisodeError> {
    if expected == got { Ok(()) } else { Err(EpisodeError::Length { what, expected, got }) }
}

impl Episode {
    /// A rollout of the behaviour policy with the log-densities `log μ(a_t|X_t)` of its actions
    /// (experience). A truncated rollout bootstraps from its final observation.
    ///
    /// # Panics
    /// If `log_mu` does not have one entry per step or a value is not finite: a rollout of a
    /// validated task through [`crate::actor::Actor`] always does.
    pub fn from_rollout(trajectory: Trajectory, log_mu: Vec<f64>) -> Episode {
        Episode::new(EpisodeParts {
            obs_dim: trajectory.observation_size,
            act_dim: trajectory.action_size,
            observations: trajectory.observations,
            actions: trajectory.actions,
            rewards: trajectory.rewards,
            behaviour_log_probs: Some(log_mu),
            terminated: trajectory.terminated,
            truncated: !trajectory.terminated,
            is_demo: false,
        })
        .expect("a rollout of a validated task is a valid episode")
    }

    /// A demonstration (its behaviour policy unknown); fails, saying why, on a trajectory that
    /// is not a valid episode (a set edited by hand).
    pub fn from_demonstration(trajectory: &Trajectory) -> Result<Episode, String> {
        Episode::new(EpisodeParts {
            obs_dim: trajectory.observation_size,
            act_dim: trajectory.action_size,
            observations: trajectory.observations.clone(),
            actions: trajectory.actions.clone(),
            rewards: trajectory.rewards.clone(),
            behaviour_log_probs: None,
            terminated: trajectory.terminated,
            truncated: !trajectory.terminated,
            is_demo: true,
        })
        .map_err(|e| e.to_string())
    }

    /// Validates `parts` into an episode. The number of steps `L` is `rewards.len()`; every
    /// other array must agree with it.
    pub fn new(parts: EpisodeParts) -> Result<Self, EpisodeError> {
        let p = &parts;
        if p.obs_dim == 0 {
            return Err(EpisodeError::ZeroDimension { what: "obs_dim" });
        }
        if p.act_dim == 0 {
            return Err(EpisodeError::ZeroDimension { what: "act_dim" });
        }
        let steps = p.rewards.len();
        if steps == 0 {
            return Err(EpisodeError::Empty);
        }
        check_len("observations", (steps + 1) * p.obs_dim, p.observations.len())?;
        check_len("actions", steps * p.act_dim, p.actions.len())?;
        match &p.behaviour_log_probs {
            Some(log_mu) => check_len("behaviour_log_probs", steps, log_mu.len())?,
            None if !p.is_demo => return Err(EpisodeError::MissingBehaviour),
            None => {}
        }
        if !p.terminated && !p.truncated {
            return Err(EpisodeError::NotEnded);
        }
        check_finite("observations", &p.observations)?;
        check_finite("actions", &p.actions)?;
        check_finite("rewards", &p.rewards)?;
        if let Some(log_mu) = &p.behaviour_log_probs {
            check_finite("behaviour_log_probs", log_mu)?;
        }
        Ok(Episode { parts })
    }

    /// Gives the fields back, e.g. to refill the buffers of an evicted episode.
    pub fn into_parts(self) -> EpisodeParts {
        self.parts
    }

    /// Number of steps `L` (`≥ 1`).
    pub fn len(&self) -> usize {
        self.parts.rewards.len()
    }

    /// Always `false`: an episode has at least one step.
    pub fn is_empty(&self) -> bool {
        false
    }

    pub fn obs_dim(&self) -> usize {
        self.parts.obs_dim
    }

    pub fn act_dim(&self) -> usize {
        self.parts.act_dim
    }

    /// All `L + 1` observations, row-major.
    pub fn observations(&self) -> &[f32] {
        &self.parts.observations
    }

    /// Observation `X_t`, `t` in `0..=L`.
    ///
    /// # Panics
    /// If `t > L`.
    pub fn observation(&self, t: usize) -> &[f32] {
        let d = self.parts.obs_dim;
        &self.parts.observations[t * d..(t + 1) * d]
    }

    /// All `L` actions, row-major (unclipped samples).
    pub fn actions(&self) -> &[f32] {
        &self.parts.actions
    }

    /// Action `a_t`, `t` in `0..L`.
    ///
    /// # Panics
    /// If `t ≥ L`.
    pub fn action(&self, t: usize) -> &[f32] {
        let d = self.parts.act_dim;
        &self.parts.actions[t * d..(t + 1) * d]
    }

    pub fn rewards(&self) -> &[f64] {
        &self.parts.rewards
    }

    /// `log μ(a_t|X_t)` for `t` in `0..L`, or `None` (demonstration, behaviour unknown).
    pub fn behaviour_log_probs(&self) -> Option<&[f64]> {
        self.parts.behaviour_log_probs.as_deref()
    }

    pub fn terminated(&self) -> bool {
        self.parts.terminated
    }

    pub fn truncated(&self) -> bool {
        self.parts.truncated
    }

    pub fn is_demo(&self) -> bool {
        self.parts.is_demo
    }

    /// Whether the last step bootstraps `V'(X_L)` (docs/algorithm.md, "Targets": at a termination
    /// nothing is bootstrapped, at a truncation `V'(X_L)` is). Termination takes precedence when
    /// both flags are set, as in Gymnasium.
    pub fn bootstraps_at_end(&self) -> bool {
        !self.parts.terminated
    }

    /// Multiplies every reward by `factor` (the learner's `reward_scale`).
    pub fn scale_rewards(&mut self, factor: f64) {
        for r in &mut self.parts.rewards {
            *r *= factor;
        }
    }

    /// Undiscounted return `Σ_t r_t`.
    pub fn total_reward(&self) -> f64 {
        self.parts.rewards.iter().sum()
    }

    /// Discounted return `Σ_t γ^t r_t` (docs/algorithm.md, "Training loop", item 3).
    pub fn discounted_return(&self, gamma: f64) -> f64 {
        self.parts.rewards.iter().rev().fold(0.0, |acc, &r| r + gamma * acc)
    }
}

impl Serialize for Episode {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        self.parts.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for Episode {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        let parts = EpisodeParts::deserialize(deserializer)?;
        Episode::new(parts).map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parts(steps: usize) -> EpisodeParts {
        EpisodeParts {
            obs_dim: 2,
            act_dim: 1,
            observations: (0..(steps + 1) * 2).map(|i| i as f32).collect(),
            actions: (0..steps).map(|i| i as f32 * 0.5).collect(),
            rewards: (0..steps).map(|i| -(i as f64)).collect(),
            behaviour_log_probs: Some(vec![-0.5; steps]),
            terminated: true,
            truncated: false,
            is_demo: false,
        }
    }

    #[test]
    fn accessors_index_the_contiguous_arrays() {
        let e = Episode::new(parts(3)).unwrap();
        assert_eq!(e.len(), 3);
        assert_eq!(e.observation(0), &[0.0, 1.0]);
        assert_eq!(e.observation(3), &[6.0, 7.0]);
        assert_eq!(e.action(2), &[1.0]);
        assert_eq!(e.rewards(), &[0.0, -1.0, -2.0]);
        assert!(!e.bootstraps_at_end());
        assert_eq!(e.total_reward(), -3.0);
        assert!((e.discounted_return(0.5) - (-0.5 - 0.5)).abs() < 1e-15);
    }

    #[test]
    fn inconsistent_or_non_finite_episodes_are_rejected() {
        let mut p = parts(3);
        p.observations.pop();
        assert!(matches!(Episode::new(p), Err(EpisodeError::Length { what: "observations", .. })));
        let mut p = parts(3);
        p.actions.push(0.0);
        assert!(matches!(Episode::new(p), Err(EpisodeError::Length { what: "actions", .. })));
        let mut p = parts(3);
        p.behaviour_log_probs = Some(vec![0.0; 2]);
        assert!(matches!(Episode::new(p), Err(EpisodeError::Length { .. })));
        let mut p = parts(3);
        p.behaviour_log_probs = None;
        assert_eq!(Episode::new(p), Err(EpisodeError::MissingBehaviour));
        let mut p = parts(3);
        p.rewards[1] = f64::NAN;
        assert!(matches!(Episode::new(p), Err(EpisodeError::NotFinite { what: "rewards", index: 1, .. })));
        let mut p = parts(3);
        p.observations[4] = f32::INFINITY;
        assert!(matches!(Episode::new(p), Err(EpisodeError::NotFinite { what: "observations", index: 4, .. })));
        let mut p = parts(3);
        p.behaviour_log_probs.as_mut().unwrap()[0] = f64::NEG_INFINITY;
        assert!(matches!(Episode::new(p), Err(EpisodeError::NotFinite { .. })));
        let mut p = parts(3);
        p.terminated = false;
        assert_eq!(Episode::new(p), Err(EpisodeError::NotEnded));
        assert_eq!(Episode::new(parts(0)), Err(EpisodeError::Empty));
        let mut p = parts(3);
        p.obs_dim = 0;
        assert!(matches!(Episode::new(p), Err(EpisodeError::ZeroDimension { .. })));
    }

    #[test]
    fn demonstrations_may_omit_the_behaviour_policy() {
        let mut p = parts(2);
        p.is_demo = true;
        p.behaviour_log_probs = None;
        p.terminated = true;
        p.truncated = true; // both: termination wins
        let e = Episode::new(p).unwrap();
        assert!(e.behaviour_log_probs().is_none());
        assert!(!e.bootstraps_at_end());
    }

    #[test]
    fn serde_round_trip_validates() {
        let e = Episode::new(parts(4)).unwrap();
        let json = serde_json::to_string(&e).unwrap();
        let back: Episode = serde_json::from_str(&json).unwrap();
        assert_eq!(back, e);
        let bytes = postcard::to_stdvec(&e).unwrap();
        assert_eq!(postcard::from_bytes::<Episode>(&bytes).unwrap(), e);
        let bad = json.replace("\"terminated\":true", "\"terminated\":false");
        assert!(serde_json::from_str::<Episode>(&bad).unwrap_err().to_string().contains("not ended"));
    }

    #[test]
    fn rollouts_and_demonstrations_become_episodes() {
        let trajectory = readerlab_tasks::Trajectory {
            observation_size: 1,
            action_size: 1,
            observations: vec![0.0, 1.0, 2.0],
            actions: vec![1.0, 2.0],
            rewards: vec![0.5, 0.25],
            terminated: false,
            truncated: true,
            final_info: Default::default(),
        };
        let e = Episode::from_rollout(trajectory.clone(), vec![-1.0, -2.0]);
        assert_eq!(e.observations(), &[0.0, 1.0, 2.0]);
        assert_eq!(e.behaviour_log_probs(), Some(&[-1.0, -2.0][..]));
        assert!(!e.is_demo() && e.bootstraps_at_end());
        let d = Episode::from_demonstration(&trajectory).unwrap();
        assert!(d.is_demo() && d.behaviour_log_probs().is_none() && d.bootstraps_at_end());
        assert_eq!((d.actions(), d.rewards()), (e.actions(), e.rewards()));
    }
}
