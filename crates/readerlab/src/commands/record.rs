//! The recording flags shared by the commands that run episodes: `--record`, `--spawn`,
//! `--connect`. Without any of them nothing is recorded and no logging work is done.

use std::path::PathBuf;

use readerlab_scenario::Scenario;
use readerlab_viz::{DEFAULT_CONNECT_URL, EpisodeRecorder, Outputs, Recording, RunText, VizError};

use crate::failure::Failure;

#[derive(clap::Args, Clone, Debug, Default)]
pub struct RecordArgs {
    /// Write a Rerun recording to this file (open it with `rerun FILE.rrd`).
    #[arg(long, value_name = "FILE.rrd")]
    record: Option<PathBuf>,
    /// Start the Rerun viewer (the `rerun` executable on PATH) and stream the recording to it.
    #[arg(long)]
    spawn: bool,
    /// Stream the recording to a running Rerun viewer: `--connect` for the default address
    /// (rerun+http://127.0.0.1:9876/proxy) or `--connect=URL`.
    #[arg(long, value_name = "URL", num_args = 0..=1, require_equals = true, default_missing_value = DEFAULT_CONNECT_URL)]
    connect: Option<String>,
}

impl RecordArgs {
    pub fn outputs(&self) -> Result<Outputs, Failure> {
        if let Some(path) = &self.record
            && path.extension().is_none_or(|e| e != "rrd")
        {
            return Err(Failure::input(format!("--record {}: expected a file name ending in .rrd", path.display())));
        }
        Ok(Outputs { record: self.record.clone(), spawn: self.spawn, connect: self.connect.clone() })
    }

    pub fn any(&self) -> bool {
        self.record.is_some() || self.spawn || self.connect.is_some()
    }

    /// Open the recording asked for (`None` when none was).
    pub fn open(&self, name: &str) -> Result<Option<Recording>, Failure> {
        // A recording file that cannot be made is an output that cannot be written (exit code 1);
        // a viewer that cannot be reached is the user's to start.
        Recording::open(&self.outputs()?, name).map_err(|e| match e {
            VizError::File { .. } => Failure::internal(e),
            e => Failure::input(e),
        })
    }

    /// An episode recorder for `scenario`'s task, when a recording was asked for.
    pub fn episode_recorder(&self, name: &str, scenario: &Scenario, seed: u64) -> Result<Option<EpisodeRecorder>, Failure> {
        let Some(recording) = self.open(name)? else { return Ok(None) };
        EpisodeRecorder::new(recording, &scenario.task, &run_text(scenario, seed)).map(Some).map_err(Failure::internal)
    }
}

/// The recording's description of this run.
pub fn run_text(scenario: &Scenario, seed: u64) -> RunText {
    let command = std::iter::once("readerlab".to_string()).chain(std::env::args().skip(1)).collect::<Vec<_>>().join(" ");
    RunText { command, scenario: scenario.to_toml(), seed }
}
