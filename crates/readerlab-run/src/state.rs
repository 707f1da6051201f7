//! `checkpoint/state.json`: the run's counters and random-stream positions, typed.

use serde::{Deserialize, Serialize};

/// Counters and generator positions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct State {
    pub version: String,
    pub seed: u64,
    pub episode: u32,
    pub learning_steps: u64,
    pub env_steps: u64,
    pub rows: u64,
    pub wall_time: f64,
    #[serde(with = "positions")]
    pub streams: [u128; 4],
    pub demonstrations: usize,
    /// The policy hold's memory ([`PolicyHold`]); absent in checkpoints written before it existed.
    #[serde(default)]
    pub policy_hold: PolicyHold,
}

impl State {
    /// Parse `state.json` (the caller names the file in its error).
    pub fn parse(bytes: &[u8]) -> Result<State, String> {
        serde_json::from_slice(bytes).map_err(|e| e.to_string())
    }

    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec_pretty(self).expect("a State serialises")
    }
}

/// Stream positions are 128-bit; JSON numbers are not, so they are written as strings.
mod positions {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(p: &[u128; 4], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(p.iter().map(|x| x.to_string()))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<[u128; 4], D::Error> {
        let v: Vec<String> = Vec::deserialize(d)?;
        let parsed: Result<Vec<u128>, _> = v.iter().map(|s| s.parse::<u128>()).collect();
        let parsed = parsed.map_err(serde::de::Error::custom)?;
        parsed.try_into().map_err(|_| serde::de::Error::custom("expected four stream positions"))
    }
}

/// The policy hold's memory (docs/algorithm.md, Training loop, `policy_hold_success`; the rule
/// and why it reads evaluations are in `readerlab_learn::hold`): the last evaluations' success
/// rates and the episode the hold started at. It lives here because the checkpoint keeps it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PolicyHold {
    /// The last evaluations' success rates, oldest first, at most the window.
    recent: Vec<f64>,
    /// The episode whose evaluation started the hold.
    held_at: Option<u32>,
}

impl PolicyHold {
    /// Add the evaluation after `episode` with success rate `success`; true when this evaluation
    /// starts the hold: the mean of the last `window` rates (all of them present) is at least
    /// `threshold`. A hold, once started, stays.
    pub fn observe(&mut self, episode: u32, success: f64, threshold: f64, window: usize) -> bool {
        if self.held_at.is_some() {
            return false;
        }
        self.recent.push(success);
        if self.recent.len() > window {
            self.recent.drain(..self.recent.len() - window);
        }
        let full = self.recent.len() == window;
        if full && self.recent.iter().sum::<f64>() / window as f64 >= threshold {
            self.held_at = Some(episode);
            return true;
        }
        false
    }

    /// The episode whose evaluation started the hold, if it has started.
    pub fn held_at(&self) -> Option<u32> {
        self.held_at
    }
}
