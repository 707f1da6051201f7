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

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Why an episode was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EpisodeError {
    #[error("{what} must be at least 1, got 0")]
    ZeroDimension { what: &'static str },
    #[error("an episode needs at least one step")]
    Empty,
    #[error("{what}: expected {expected} values, got {got}")]
    Length {
        what: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("{what}[{index}] is not finite ({value})")]
    NotFinite {
        what: &'static str,
        index: usize,
        value: f64,
    },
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
        Some(index) => Err(EpisodeError::NotFinite {
            what,
            index,
            value: values[index].into(),
        }),
    }
}

fn check_len(what: &'static str, expected: usize, got: usize) -> Result<(), EpisodeError> {
    if expected == got {
        Ok(())
    } else {
        Err(EpisodeError::Length {
            what,
            expected,
            got,
        })
    }
}

impl Episode {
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
        check_len(
            "observations",
            (steps + 1) * p.obs_dim,
            p.observations.len(),
        )?;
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
        self.parts
            .rewards
            .iter()
            .rev()
            .fold(0.0, |acc, &r| r + gamma * acc)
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

/// Builds an episode step by step during a rollout, reusing its buffers between episodes.
///
/// ```
/// use readerlab_learn::episode::EpisodeBuilder;
/// let mut b = EpisodeBuilder::new(2, 1, false);
/// b.start(&[0.0, 0.0]);
/// b.push(&[0.5], Some(-0.3), 1.0, &[0.1, 0.2]);
/// let episode = b.finish(false, true).unwrap();
/// assert_eq!(episode.len(), 1);
/// ```
#[derive(Debug, Clone)]
pub struct EpisodeBuilder {
    parts: EpisodeParts,
    with_behaviour: bool,
}

impl EpisodeBuilder {
    /// A builder for episodes of the given dimensions. `is_demo` marks the episodes it builds.
    pub fn new(obs_dim: usize, act_dim: usize, is_demo: bool) -> Self {
        EpisodeBuilder {
            parts: EpisodeParts {
                obs_dim,
                act_dim,
                is_demo,
                ..EpisodeParts::default()
            },
            with_behaviour: true,
        }
    }

    /// A builder that reuses the allocations of `episode` (e.g. one the replay evicted).
    pub fn recycle(episode: Episode, is_demo: bool) -> Self {
        let mut parts = episode.into_parts();
        parts.is_demo = is_demo;
        let mut builder = EpisodeBuilder {
            parts,
            with_behaviour: true,
        };
        builder.clear();
        builder
    }

    fn clear(&mut self) {
        let p = &mut self.parts;
        p.observations.clear();
        p.actions.clear();
        p.rewards.clear();
        if let Some(v) = p.behaviour_log_probs.as_mut() {
            v.clear();
        }
        p.terminated = false;
        p.truncated = false;
        self.with_behaviour = true;
    }

    /// Starts a new episode at observation `X_0`, discarding anything pushed before.
    pub fn start(&mut self, first_observation: &[f32]) {
        self.clear();
        self.parts.observations.extend_from_slice(first_observation);
    }

    /// Number of steps pushed so far.
    pub fn len(&self) -> usize {
        self.parts.rewards.len()
    }

    pub fn is_empty(&self) -> bool {
        self.parts.rewards.is_empty()
    }

    /// Appends one step: the unclipped action `a_t`, its behaviour log-density (or `None` when
    /// unknown: then the whole episode has none), the reward `r_t` and the next observation
    /// `X_{t+1}`. Sizes are checked by [`EpisodeBuilder::finish`].
    pub fn push(
        &mut self,
        action: &[f32],
        behaviour_log_prob: Option<f64>,
        reward: f64,
        next_observation: &[f32],
    ) {
        let p = &mut self.parts;
        p.actions.extend_from_slice(action);
        p.rewards.push(reward);
        p.observations.extend_from_slice(next_observation);
        match behaviour_log_prob {
            Some(lp) if self.with_behaviour => {
                p.behaviour_log_probs.get_or_insert_with(Vec::new).push(lp)
            }
            _ => self.with_behaviour = false,
        }
    }

    /// Validates and returns the episode; the builder is left empty and keeps no allocation
    /// (use [`EpisodeBuilder::recycle`] to get them back).
    pub fn finish(&mut self, terminated: bool, truncated: bool) -> Result<Episode, EpisodeError> {
        let fresh = EpisodeParts {
            obs_dim: self.parts.obs_dim,
            act_dim: self.parts.act_dim,
            is_demo: self.parts.is_demo,
            ..EpisodeParts::default()
        };
        let mut parts = std::mem::replace(&mut self.parts, fresh);
        if !self.with_behaviour {
            parts.behaviour_log_probs = None;
        }
        self.with_behaviour = true;
        parts.terminated = terminated;
        parts.truncated = truncated;
        Episode::new(parts)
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
        assert!(matches!(
            Episode::new(p),
            Err(EpisodeError::Length {
                what: "observations",
                ..
            })
        ));
        let mut p = parts(3);
        p.actions.push(0.0);
        assert!(matches!(
            Episode::new(p),
            Err(EpisodeError::Length {
                what: "actions",
                ..
            })
        ));
        let mut p = parts(3);
        p.behaviour_log_probs = Some(vec![0.0; 2]);
        assert!(matches!(Episode::new(p), Err(EpisodeError::Length { .. })));
        let mut p = parts(3);
        p.behaviour_log_probs = None;
        assert_eq!(Episode::new(p), Err(EpisodeError::MissingBehaviour));
        let mut p = parts(3);
        p.rewards[1] = f64::NAN;
        assert!(matches!(
            Episode::new(p),
            Err(EpisodeError::NotFinite {
                what: "rewards",
                index: 1,
                ..
            })
        ));
        let mut p = parts(3);
        p.observations[4] = f32::INFINITY;
        assert!(matches!(
            Episode::new(p),
            Err(EpisodeError::NotFinite {
                what: "observations",
                index: 4,
                ..
            })
        ));
        let mut p = parts(3);
        p.behaviour_log_probs.as_mut().unwrap()[0] = f64::NEG_INFINITY;
        assert!(matches!(
            Episode::new(p),
            Err(EpisodeError::NotFinite { .. })
        ));
        let mut p = parts(3);
        p.terminated = false;
        assert_eq!(Episode::new(p), Err(EpisodeError::NotEnded));
        assert_eq!(Episode::new(parts(0)), Err(EpisodeError::Empty));
        let mut p = parts(3);
        p.obs_dim = 0;
        assert!(matches!(
            Episode::new(p),
            Err(EpisodeError::ZeroDimension { .. })
        ));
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
        assert!(
            serde_json::from_str::<Episode>(&bad)
                .unwrap_err()
                .to_string()
                .contains("not ended")
        );
    }

    #[test]
    fn builder_builds_and_recycles() {
        let mut b = EpisodeBuilder::new(1, 1, false);
        b.start(&[0.0]);
        b.push(&[1.0], Some(-1.0), 0.5, &[1.0]);
        b.push(&[2.0], Some(-2.0), 0.25, &[2.0]);
        let e = b.finish(true, false).unwrap();
        assert_eq!(e.observations(), &[0.0, 1.0, 2.0]);
        assert_eq!(e.behaviour_log_probs(), Some(&[-1.0, -2.0][..]));
        let mut b = EpisodeBuilder::recycle(e, true);
        b.start(&[5.0]);
        b.push(&[1.0], None, 1.0, &[6.0]);
        let d = b.finish(false, true).unwrap();
        assert!(d.is_demo() && d.behaviour_log_probs().is_none() && d.bootstraps_at_end());
        // Experience without log μ is refused.
        let mut b = EpisodeBuilder::new(1, 1, false);
        b.start(&[0.0]);
        b.push(&[1.0], None, 0.0, &[1.0]);
        assert_eq!(b.finish(true, false), Err(EpisodeError::MissingBehaviour));
    }
}
