//! Checkpoints: everything a run needs to continue bit for bit.
//!
//! `checkpoint/` in the run folder holds the three networks and both Adam states as
//! safetensors (readable from NumPy and PyTorch), the replay (episodes, priorities, FIFO
//! position) in its binary format, and `state.json` (counters, stream positions, version,
//! seed). A new checkpoint is assembled in `checkpoint.partial/` and swapped in by renames, so
//! an interruption leaves either the old or the new checkpoint, never a mixture.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::reader::Reader;
use crate::replay::JointReplay;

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

const FILES: [&str; 7] = ["policy.safetensors", "srdn.safetensors", "target_srdn.safetensors", "policy_adam.safetensors", "value_adam.safetensors", "replay.bin", "state.json"];

/// A checkpoint read from disk.
pub struct Checkpoint {
    pub state: State,
    pub replay: Vec<u8>,
    files: Vec<Vec<u8>>,
}

impl Checkpoint {
    pub fn write(run: &Path, state: &State, reader: &Reader<f32>, replay: &JointReplay) -> std::io::Result<()> {
        let other = |e: readerlab_nn::NnError| std::io::Error::other(e.to_string());
        let partial = run.join("checkpoint.partial");
        if partial.exists() {
            std::fs::remove_dir_all(&partial)?;
        }
        std::fs::create_dir_all(&partial)?;
        let contents: [Vec<u8>; 7] = [
            reader.policy.to_safetensors().map_err(other)?,
            reader.srdn.to_safetensors().map_err(other)?,
            reader.target.to_safetensors().map_err(other)?,
            reader.policy_optimizer.to_safetensors(reader.policy.params().layout()).map_err(other)?,
            reader.value_optimizer.to_safetensors(reader.srdn.params().layout()).map_err(other)?,
            replay.to_bytes(),
            serde_json::to_vec_pretty(state).map_err(std::io::Error::other)?,
        ];
        for (name, bytes) in FILES.iter().zip(&contents) {
            crate::io::write_atomic(&partial.join(name), bytes)?;
        }
        let current = run.join("checkpoint");
        let old = run.join("checkpoint.old");
        if old.exists() {
            std::fs::remove_dir_all(&old)?;
        }
        if current.exists() {
            std::fs::rename(&current, &old)?;
        }
        std::fs::rename(&partial, &current)?;
        if old.exists() {
            std::fs::remove_dir_all(&old)?;
        }
        Ok(())
    }

    /// Read the run's checkpoint (or the previous one, if a swap was interrupted).
    pub fn read(run: &Path) -> Result<Checkpoint, String> {
        let current = run.join("checkpoint");
        let dir = if current.join("state.json").exists() { current } else { run.join("checkpoint.old") };
        if !dir.join("state.json").exists() {
            return Err(format!("no checkpoint in {} (a run writes one every train.checkpoint_every episodes)", run.display()));
        }
        let mut files = Vec::with_capacity(FILES.len());
        for name in FILES {
            let path = dir.join(name);
            files.push(std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))?);
        }
        let state: State = serde_json::from_slice(&files[6]).map_err(|e| format!("{}: {e}", dir.join("state.json").display()))?;
        let replay = std::mem::take(&mut files[5]);
        Ok(Checkpoint { state, replay, files })
    }

    /// Load the networks and optimiser states into `reader`.
    pub fn restore(&self, reader: &mut Reader<f32>) -> Result<(), String> {
        let named = |i: usize, e: readerlab_nn::NnError| format!("checkpoint/{}: {e}", FILES[i]);
        reader.policy.load_safetensors(&self.files[0]).map_err(|e| named(0, e))?;
        reader.srdn.load_safetensors(&self.files[1]).map_err(|e| named(1, e))?;
        reader.target.load_safetensors(&self.files[2]).map_err(|e| named(2, e))?;
        let policy_layout = reader.policy.params().layout().clone();
        reader.policy_optimizer.load_safetensors(&policy_layout, &self.files[3]).map_err(|e| named(3, e))?;
        let value_layout = reader.srdn.params().layout().clone();
        reader.value_optimizer.load_safetensors(&value_layout, &self.files[4]).map_err(|e| named(4, e))?;
        Ok(())
    }

    /// Only the policy's weights, for evaluation.
    pub fn policy_bytes(&self) -> &[u8] {
        &self.files[0]
    }
}
