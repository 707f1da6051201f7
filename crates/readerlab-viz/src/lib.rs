//! Rerun recordings of readerlab: task scenes, the agent's signals, learning curves and replay
//! priorities, to an .rrd file or a live viewer.
//!
//! Nothing here is on the learner's path: the command line builds a recorder only when a
//! recording was asked for (`--record`, `--spawn`, `--connect`), and the learner reports to it
//! through its `Observer` trait. Scenes are replayed from an episode's reset seed and actions
//! ([`episode`]), so the learner does not carry task state around for a viewer.
//!
//! Entity paths and timelines: [`paths`].

pub mod episode;
pub mod layout;
pub mod paths;
pub mod scene;
pub mod sink;
pub mod train;

use readerlab_tasks::{Task, TaskConfig, Trajectory};
use rerun::RecordingStream;

pub use episode::{Clock, ReplayError};
pub use scene::{Scene, StepView};
pub use sink::{DEFAULT_CONNECT_URL, Outputs, Recording, VizError};
pub use train::TrainingRecorder;

/// The version written into every recording, with the scenario and the seed.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// What a recording says about where it came from.
#[derive(Clone, Debug)]
pub struct RunText {
    /// The command, e.g. `readerlab train scenarios/po_mountain_car.toml --seed 3`.
    pub command: String,
    /// The resolved scenario (TOML, every default written out).
    pub scenario: String,
    pub seed: u64,
}

/// Log the run's description as a static Markdown document at [`paths::RUN_INFO`].
pub fn log_run_text(rec: &RecordingStream, run: &RunText) -> Result<(), rerun::RecordingStreamError> {
    let text = format!("# readerlab {VERSION}\n\n`{}`\n\nseed: {}\n\n```toml\n{}\n```\n", run.command, run.seed, run.scenario.trim_end());
    rec.log_static(paths::RUN_INFO, &rerun::TextDocument::from_markdown(text))
}

/// The start of an episodes recording: its layout, the run's description and what never changes
/// in the task's scene.
fn start_episodes(recording: &Recording, task: &dyn Task, run: &RunText) -> Result<Scene, VizError> {
    let scene = Scene::for_task(task);
    let rec = recording.stream();
    layout::send(rec, layout::Kind::Episodes, scene.view())
        .and_then(|()| log_run_text(rec, run))
        .and_then(|()| scene.log_static(rec, task))
        .map_err(|e| VizError::Stream(e.to_string()))?;
    Ok(scene)
}

/// Records whole episodes one after another (rollouts, evaluations, demonstration replays):
/// each one's frames follow the previous one's on the `step` timeline.
pub struct EpisodeRecorder {
    recording: Recording,
    scene: Scene,
    task: Box<dyn Task>,
    clock: Clock,
    next_frame: u64,
}

impl EpisodeRecorder {
    pub fn new(recording: Recording, task: &TaskConfig, run: &RunText) -> Result<Self, VizError> {
        let task = readerlab_tasks::build(task).map_err(|e| VizError::Task(e.to_string()))?;
        let scene = start_episodes(&recording, task.as_ref(), run)?;
        let clock = Clock { control_period: task.spec().control_period };
        Ok(EpisodeRecorder { recording, scene, task, clock, next_frame: 0 })
    }

    /// Log `trajectory`, which started from `reset(Some(seed))`, as episode `episode`.
    pub fn episode(&mut self, episode: u32, seed: u64, trajectory: &Trajectory) -> Result<(), ReplayError> {
        let rec = self.recording.stream().clone();
        let frames = episode::log_episode(&rec, &mut self.scene, self.task.as_mut(), self.clock, episode, self.next_frame, seed, trajectory)?;
        episode::log_result(&rec, self.clock, episode, self.next_frame + frames - 1, trajectory)?;
        self.next_frame += frames;
        Ok(())
    }

    pub fn finish(self) -> Result<(), VizError> {
        self.recording.finish()
    }
}

/// Records episodes as they are played (human teleoperation): every frame is logged the moment
/// it happens, so a viewer started with `--spawn` or reached with `--connect` shows the scene
/// live. Frames follow each other on the `step` timeline; a discarded and redone episode shows
/// again under the same `episode` number.
pub struct LiveRecorder {
    recording: Recording,
    scene: Scene,
    clock: Clock,
    next_frame: u64,
}

impl LiveRecorder {
    pub fn new(recording: Recording, task: &dyn Task, run: &RunText) -> Result<Self, VizError> {
        let scene = start_episodes(&recording, task, run)?;
        let clock = Clock { control_period: task.spec().control_period };
        Ok(LiveRecorder { recording, scene, clock, next_frame: 0 })
    }

    /// Log the frame `task` is at now: right after the reset of episode `episode` (`step` is
    /// `None`) or after a step of it.
    pub fn frame(&mut self, task: &dyn Task, episode: u32, observation: &[f32], step: Option<StepView>, stage: u32) -> Result<(), VizError> {
        let rec = self.recording.stream();
        if step.is_none() {
            rec.reset_time();
            rec.set_time_sequence(paths::timeline::EPISODE, i64::from(episode));
        }
        self.clock.set(rec, self.next_frame);
        self.next_frame += 1;
        self.scene.log_frame(rec, task, observation, step, stage).map_err(|e| VizError::Stream(e.to_string()))
    }

    /// The result of the episode just played, at its last frame (as rollouts log theirs).
    pub fn episode_result(&mut self, episode: u32, trajectory: &Trajectory) -> Result<(), VizError> {
        let rec = self.recording.stream().clone();
        episode::log_result(&rec, self.clock, episode, self.next_frame.saturating_sub(1), trajectory).map_err(|e| VizError::Stream(e.to_string()))
    }

    pub fn finish(self) -> Result<(), VizError> {
        self.recording.finish()
    }
}
