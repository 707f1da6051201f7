//! Checkpoints: everything a run needs to continue bit for bit.
//!
//! `checkpoint/` in the run folder holds the learner's networks and Adam states as
//! safetensors (readable from NumPy and PyTorch), the replay (episodes, priorities, FIFO
//! position) in its binary format, and `state.json` (counters, stream positions, version,
//! seed). A new checkpoint is assembled in `checkpoint.partial/` and swapped in by renames, so
//! an interruption leaves either the old or the new checkpoint, never a mixture.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::learner::Learner;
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
    /// The policy hold's memory ([`crate::hold`]); absent in checkpoints written before it existed.
    #[serde(default)]
    pub policy_hold: crate::hold::PolicyHold,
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

/// A checkpoint read from disk.
pub struct Checkpoint {
    pub state: State,
    pub replay: Vec<u8>,
    dir: std::path::PathBuf,
    files: Vec<(String, Vec<u8>)>,
}

impl Checkpoint {
    /// Write the learner's networks and optimiser states ([`Learner::checkpoint_files`]), the
    /// replay and `state.json` into `checkpoint.partial/`, then swap it in.
    pub fn write(run: &Path, state: &State, learner: &Learner, replay: &JointReplay) -> std::io::Result<()> {
        let other = |e: readerlab_nn::NnError| std::io::Error::other(e.to_string());
        let partial = run.join("checkpoint.partial");
        if partial.exists() {
            std::fs::remove_dir_all(&partial)?;
        }
        std::fs::create_dir_all(&partial)?;
        let mut contents = learner.checkpoint_files().map_err(other)?;
        contents.push(("replay.bin", replay.to_bytes()));
        contents.push(("state.json", serde_json::to_vec_pretty(state).map_err(std::io::Error::other)?));
        for (name, bytes) in &contents {
            readerlab_io::write_atomic(&partial.join(name), bytes)?;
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

    /// Whether `run` has a checkpoint to resume from (the current one or, after an interrupted
    /// swap, the previous one).
    pub fn exists(run: &Path) -> bool {
        run.join("checkpoint/state.json").exists() || run.join("checkpoint.old/state.json").exists()
    }

    /// Read the run's checkpoint (or the previous one, if a swap was interrupted): `state.json`,
    /// the replay and every other file, which the learner then picks by name.
    pub fn read(run: &Path) -> Result<Checkpoint, String> {
        let current = run.join("checkpoint");
        let dir = if current.join("state.json").exists() { current } else { run.join("checkpoint.old") };
        if !dir.join("state.json").exists() {
            return Err(format!("no checkpoint in {} (a run writes one every train.checkpoint_every episodes)", run.display()));
        }
        let read = |name: &str| {
            let path = dir.join(name);
            std::fs::read(&path).map_err(|e| format!("{}: {e}", path.display()))
        };
        let state: State = serde_json::from_slice(&read("state.json")?).map_err(|e| format!("{}: {e}", dir.join("state.json").display()))?;
        let replay = read("replay.bin")?;
        let mut files = Vec::new();
        let entries = std::fs::read_dir(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        for entry in entries {
            let entry = entry.map_err(|e| format!("{}: {e}", dir.display()))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if name.ends_with(".safetensors") {
                files.push((name.clone(), read(&name)?));
            }
        }
        files.sort();
        Ok(Checkpoint { state, replay, dir, files })
    }

    /// The bytes of the checkpoint's file `name`.
    pub fn file(&self, name: &str) -> Result<&[u8], String> {
        self.files
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, bytes)| bytes.as_slice())
            .ok_or_else(|| format!("{} has no {name} (was it written by another algorithm or version?)", self.dir.display()))
    }

    /// Load the networks and optimiser states into `learner`.
    pub fn restore(&self, learner: &mut Learner) -> Result<(), String> {
        learner.restore(|name| self.file(name))
    }
}
