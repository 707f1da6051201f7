//! Observation normalisation, an option the paper does not have (`[learner]
//! observation_norm`; docs/algorithm.md leaves input scaling open). Every observation element `x_i`
//! reaches the networks as `(x_i − m_i) / s_i`; the replay, the metrics and every recording keep
//! the task's own observations.
//!
//! - `"none"` (the paper): `m = 0`, `s = 1`, and the networks see exactly what the task gives.
//! - `"bounds"`: `m` and `s` the middle and half-width of the task's declared bounds, fixed
//!   before the first episode.
//! - `"replay"`: the mean and standard deviation of every observation in the joint replay
//!   (demonstrations and the `start_episodes` episodes of experience) when learning first starts,
//!   behaviour cloning or the first learning step, frozen from then on. SequentialTouch's
//!   decisive differences are centimetres beside joint angles of radians; Adam moves a weight by
//!   about the learning rate per step whatever its input's size, so a small input takes many
//!   steps to matter.
//!
//! The statistics are part of the learned state: a checkpoint stores them
//! (`observation_norm.safetensors`) and a resumed run continues with the same ones.

use readerlab_nn::{NnError, ParamLayout, ParamStore};

use crate::replay::JointReplay;

/// A standard deviation under this is taken as a constant element, left unscaled (`s = 1`).
const MIN_SCALE: f64 = 1e-6;

/// The map `x ↦ (x − offset) / scale`, element-wise; empty vectors are the identity.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ObservationNorm {
    offset: Vec<f64>,
    scale: Vec<f64>,
}

impl ObservationNorm {
    /// The identity: the observation reaches the networks unchanged.
    pub fn identity() -> Self {
        ObservationNorm::default()
    }

    /// The middle and half-width of `low..high` (non-finite or empty bounds leave that element
    /// unscaled).
    pub fn from_bounds(low: &[f32], high: &[f32]) -> Self {
        let (mut offset, mut scale) = (Vec::with_capacity(low.len()), Vec::with_capacity(low.len()));
        for (&l, &h) in low.iter().zip(high) {
            let (l, h) = (l as f64, h as f64);
            let half = (h - l) / 2.0;
            if l.is_finite() && h.is_finite() && half > MIN_SCALE {
                offset.push((l + h) / 2.0);
                scale.push(half);
            } else {
                offset.push(0.0);
                scale.push(1.0);
            }
        }
        ObservationNorm { offset, scale }
    }

    /// The mean and (population) standard deviation of every observation of every episode in
    /// `replay`, summed in the replay's order.
    pub fn from_replay(replay: &JointReplay, obs_dim: usize) -> Self {
        let (mut sum, mut count) = (vec![0.0f64; obs_dim], 0usize);
        for (_, episode, _) in replay.iter() {
            for row in episode.observations().chunks_exact(obs_dim) {
                for (s, &x) in sum.iter_mut().zip(row) {
                    *s += x as f64;
                }
                count += 1;
            }
        }
        if count == 0 {
            return ObservationNorm::identity();
        }
        let offset: Vec<f64> = sum.iter().map(|s| s / count as f64).collect();
        let mut squares = vec![0.0f64; obs_dim];
        for (_, episode, _) in replay.iter() {
            for row in episode.observations().chunks_exact(obs_dim) {
                for ((q, &x), m) in squares.iter_mut().zip(row).zip(&offset) {
                    *q += (x as f64 - m).powi(2);
                }
            }
        }
        let scale = squares.iter().map(|q| (q / count as f64).sqrt()).map(|s| if s > MIN_SCALE { s } else { 1.0 }).collect();
        ObservationNorm { offset, scale }
    }

    pub fn is_identity(&self) -> bool {
        self.offset.is_empty()
    }

    /// Per-element offsets and scales (empty for the identity).
    pub fn offset(&self) -> &[f64] {
        &self.offset
    }

    pub fn scale(&self) -> &[f64] {
        &self.scale
    }

    /// Element `i` of an observation, normalised, in f64 (the caller rounds it to its float).
    #[inline]
    pub fn element(&self, i: usize, x: f32) -> f64 {
        if self.offset.is_empty() { x as f64 } else { (x as f64 - self.offset[i]) / self.scale[i] }
    }

    /// `observation` normalised into `out` (same length).
    pub fn apply_into(&self, observation: &[f32], out: &mut [f32]) {
        for (i, (o, &x)) in out.iter_mut().zip(observation).enumerate() {
            *o = self.element(i, x) as f32;
        }
    }

    fn layout(obs_dim: usize) -> ParamLayout {
        let mut layout = ParamLayout::new();
        layout.push("offset", &[obs_dim]);
        layout.push("scale", &[obs_dim]);
        layout
    }

    /// Safetensors bytes for `obs_dim` elements: `offset` and `scale`, `F64` `[obs_dim]` each;
    /// the identity (not fitted yet) is written as offsets 0 and scales 1 with the metadata
    /// `fitted = "false"`, so that a resumed run still fits when learning starts.
    pub fn to_safetensors(&self, obs_dim: usize) -> Result<Vec<u8>, NnError> {
        let mut store = ParamStore::<f64>::zeros(Self::layout(obs_dim));
        let values = store.values_mut();
        if self.is_identity() {
            values[obs_dim..].fill(1.0);
        } else {
            values[..obs_dim].copy_from_slice(&self.offset);
            values[obs_dim..].copy_from_slice(&self.scale);
        }
        let fitted = (!self.is_identity()).to_string();
        store.to_safetensors([("fitted".to_string(), fitted)].into_iter().collect())
    }

    /// Read what [`ObservationNorm::to_safetensors`] wrote for `obs_dim` elements (strict).
    pub fn from_safetensors(bytes: &[u8], obs_dim: usize) -> Result<Self, String> {
        let mut store = ParamStore::<f64>::zeros(Self::layout(obs_dim));
        let metadata = store.load_safetensors(bytes).map_err(|e| e.to_string())?;
        match metadata.get("fitted").map(String::as_str) {
            Some("false") => return Ok(ObservationNorm::identity()),
            Some("true") => {}
            other => return Err(format!("expected the metadata fitted = \"true\" or \"false\", found {other:?}")),
        }
        let values = store.values();
        let norm = ObservationNorm { offset: values[..obs_dim].to_vec(), scale: values[obs_dim..].to_vec() };
        if norm.scale.iter().any(|s| !s.is_finite() || *s <= 0.0) || norm.offset.iter().any(|m| !m.is_finite()) {
            return Err("every offset must be finite and every scale positive".into());
        }
        Ok(norm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::episode::{Episode, EpisodeParts};
    use crate::replay::{JointReplay, ReplayConfig};

    fn episode(observations: Vec<f32>, is_demo: bool) -> Episode {
        let steps = observations.len() / 2 - 1;
        Episode::new(EpisodeParts {
            obs_dim: 2,
            act_dim: 1,
            observations,
            actions: vec![0.0; steps],
            rewards: vec![0.0; steps],
            behaviour_log_probs: if is_demo { None } else { Some(vec![0.0; steps]) },
            terminated: false,
            truncated: true,
            is_demo,
        })
        .unwrap()
    }

    #[test]
    fn replay_statistics_are_the_mean_and_standard_deviation_of_every_stored_observation() {
        let mut replay = JointReplay::new(ReplayConfig::default()).unwrap();
        let a = vec![1.0, 10.0, 2.0, 10.0, 3.0, 10.0];
        let b = vec![5.0, 10.0, 7.0, 10.0];
        replay.push(episode(a.clone(), true)).unwrap();
        replay.push(episode(b.clone(), false)).unwrap();
        let norm = ObservationNorm::from_replay(&replay, 2);
        // The slow way: all first elements 1, 2, 3, 5, 7.
        let xs = [1.0f64, 2.0, 3.0, 5.0, 7.0];
        let mean = xs.iter().sum::<f64>() / 5.0;
        let std = (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 5.0).sqrt();
        assert_eq!(norm.offset(), &[mean, 10.0]);
        assert!((norm.scale()[0] - std).abs() < 1e-12);
        assert_eq!(norm.scale()[1], 1.0, "a constant element is left unscaled");
        assert!((norm.element(0, 7.0) - (7.0 - mean) / std).abs() < 1e-12);
        assert_eq!(norm.element(1, 12.0), 2.0);
    }

    #[test]
    fn the_identity_changes_nothing_and_both_kinds_round_trip_through_safetensors() {
        let identity = ObservationNorm::identity();
        assert_eq!(identity.element(3, 0.1f32), 0.1f32 as f64);
        let mut out = [0.0f32; 2];
        identity.apply_into(&[0.25, -3.5], &mut out);
        assert_eq!(out, [0.25, -3.5]);
        assert_eq!(ObservationNorm::from_safetensors(&identity.to_safetensors(2).unwrap(), 2).unwrap(), identity);

        let fitted = ObservationNorm::from_bounds(&[-1.0, 0.0, f32::NEG_INFINITY], &[3.0, 0.5, 1.0]);
        assert_eq!(fitted.offset(), &[1.0, 0.25, 0.0]);
        assert_eq!(fitted.scale(), &[2.0, 0.25, 1.0]);
        let bytes = fitted.to_safetensors(3).unwrap();
        assert_eq!(ObservationNorm::from_safetensors(&bytes, 3).unwrap(), fitted);
        let wrong = ObservationNorm::from_safetensors(&bytes, 4).unwrap_err();
        assert!(wrong.contains("offset") || wrong.contains("shape"), "{wrong}");
    }
}
