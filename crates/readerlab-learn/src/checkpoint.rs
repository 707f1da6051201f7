//! Checkpoints: everything a run needs to continue bit for bit.
//!
//! `checkpoint/` in the run folder holds the learner's networks and Adam states as
//! safetensors (readable from NumPy and PyTorch), the replay (episodes, priorities, FIFO
//! position) in its binary format, `state.json` (counters, stream positions, version, seed) and
//! the manifest that ties them to the run. The folder's layout, its atomic swap and the checks
//! on reading belong to `readerlab-run`; this module says which files the learner contributes.

use readerlab_run::{Header, RunError, RunFolder};

use crate::learner::Learner;
use crate::replay::JointReplay;

pub use readerlab_run::State;

/// The replay's file in the checkpoint.
pub const REPLAY_FILE: &str = "replay.bin";

/// Write the learner's networks and optimiser states ([`Learner::checkpoint_files`]), the
/// replay and `state.json` as the run's new checkpoint.
pub fn write(folder: &RunFolder, header: &Header, settings: &str, state: &State, learner: &Learner, replay: &JointReplay) -> Result<(), RunError> {
    let path = folder.dir().join(readerlab_run::CHECKPOINT);
    let mut files: Vec<(String, Vec<u8>)> =
        learner.checkpoint_files().map_err(|e| RunError::Io { path, message: e.to_string() })?.into_iter().map(|(n, b)| (n.to_string(), b)).collect();
    files.push((REPLAY_FILE.to_string(), replay.to_bytes()));
    folder.write_checkpoint(header, settings, state, &files)
}

/// A checkpoint read and checked ([`readerlab_run::Checkpoint::read`]).
pub struct Checkpoint(readerlab_run::Checkpoint);

impl Checkpoint {
    pub fn read(run: &std::path::Path) -> Result<Checkpoint, RunError> {
        readerlab_run::Checkpoint::read(run).map(Checkpoint)
    }

    pub fn state(&self) -> &State {
        &self.0.state
    }

    /// The replay's bytes.
    pub fn replay(&self) -> Result<&[u8], String> {
        self.0.file(REPLAY_FILE)
    }

    /// Load the networks and optimiser states into `learner`.
    pub fn restore(&self, learner: &mut Learner) -> Result<(), String> {
        learner.restore(|name| self.0.file(name))
    }
}
