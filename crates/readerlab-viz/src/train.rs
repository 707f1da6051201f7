//! The training observer: learning curves every episode (the metrics.csv row), every learning
//! step's losses, and the scene of every K-th episode.

use readerlab_learn::shared::StepStats;
use readerlab_learn::train::{EpisodeRow, Observer};
use readerlab_run::metrics::{COLUMNS, Metric, step_paths};
use readerlab_tasks::{Task, TaskConfig, Trajectory};
use rerun::Scalars;

use crate::episode::{Clock, log_episode};
use crate::paths::{learn, timeline, train};
use crate::scene::Scene;
use crate::sink::{Recording, VizError};
use crate::{RunText, log_run_text};

/// Records a training run. The learner calls it through [`Observer`]; nothing here changes
/// the run.
pub struct TrainingRecorder {
    recording: Recording,
    scene: Scene,
    /// A task of the run's configuration, for replaying recorded episodes.
    task: Box<dyn Task>,
    clock: Clock,
    /// Log the scene of episodes `every`, `2·every`, ... (0: never).
    every: u32,
    /// The episode being rolled out or learned from, and its reset seed.
    current: Option<(u32, u64)>,
    /// Learning steps since the last episode, sent as one chunk per entity when the episode
    /// ends: logged one by one, each would become a chunk of its own (a learning step takes
    /// longer than the batcher waits), which multiplies the file's size.
    pending: LearningColumns,
    /// Problems that did not stop the run, reported by [`TrainingRecorder::finish`].
    problems: Vec<String>,
}

/// The learning steps' values of every metrics.csv column with a per-step path
/// ([`step_paths`]), in that order.
struct LearningColumns {
    steps: Vec<i64>,
    episodes: Vec<i64>,
    values: Vec<Vec<f64>>,
}

impl LearningColumns {
    fn new() -> Self {
        LearningColumns { steps: Vec::new(), episodes: Vec::new(), values: step_paths().map(|_| Vec::new()).collect() }
    }

    fn push(&mut self, step: u64, episode: u32, stats: &StepStats) {
        self.steps.push(step as i64);
        self.episodes.push(i64::from(episode));
        for ((_, get), values) in step_paths().zip(&mut self.values) {
            values.push(get(stats));
        }
    }

    fn send(&mut self, rec: &rerun::RecordingStream) -> Result<(), rerun::RecordingStreamError> {
        if self.steps.is_empty() {
            return Ok(());
        }
        let taken = std::mem::replace(self, LearningColumns::new());
        let indexes =
            [rerun::TimeColumn::new_sequence(timeline::LEARNING_STEP, taken.steps), rerun::TimeColumn::new_sequence(timeline::EPISODE, taken.episodes)];
        for ((path, _), values) in step_paths().zip(taken.values) {
            rec.send_columns(path, indexes.clone(), Scalars::new(values).columns_of_unit_batches()?)?;
        }
        Ok(())
    }
}

impl TrainingRecorder {
    pub fn new(recording: Recording, task: &TaskConfig, every: u32, run: &RunText) -> Result<Self, VizError> {
        let task = readerlab_tasks::build(task).map_err(|e| VizError::Task(e.to_string()))?;
        let scene = Scene::for_task(task.as_ref());
        let rec = recording.stream();
        crate::layout::send(rec, crate::layout::Kind::Training, scene.view())
            .and_then(|()| log_run_text(rec, run))
            .and_then(|()| scene.log_static(rec, task.as_ref()))
            .map_err(|e| VizError::Stream(e.to_string()))?;
        let priority = rerun::SeriesLines::new();
        rec.log_static(
            const { train(Metric::DemoPriority) },
            &priority.clone().with_names(["demonstration"]).with_colors([rerun::Color::from_rgb(220, 120, 20)]),
        )
        .and_then(|()| {
            rec.log_static(
                const { train(Metric::ExperiencePriority) },
                &priority.with_names(["experience"]).with_colors([rerun::Color::from_rgb(40, 110, 220)]),
            )
        })
        .map_err(|e| VizError::Stream(e.to_string()))?;
        let clock = Clock { control_period: task.spec().control_period };
        Ok(TrainingRecorder { recording, scene, task, clock, every, current: None, pending: LearningColumns::new(), problems: Vec::new() })
    }

    /// Flush and close the recording; problems met on the way (a recorded episode that did not
    /// replay, a failed log call) are reported here, after the run.
    pub fn finish(mut self) -> Result<(), VizError> {
        // Learning steps of an episode that did not end (the run failed in its learning).
        if let Err(e) = self.pending.send(self.recording.stream()) {
            self.note(e);
        }
        self.recording.finish()?;
        match self.problems.first() {
            None => Ok(()),
            Some(first) => Err(VizError::Stream(format!("{first} ({} problem(s) in all; the rest of the recording is complete)", self.problems.len()))),
        }
    }

    fn note(&mut self, problem: impl std::fmt::Display) {
        if self.problems.len() < 100 {
            self.problems.push(problem.to_string());
        }
    }

    fn log_row(&self, row: &EpisodeRow, last_frame: u64) -> Result<(), rerun::RecordingStreamError> {
        let rec = self.recording.stream();
        rec.reset_time();
        rec.set_time_sequence(timeline::EPISODE, i64::from(row.episode));
        rec.set_time_sequence(timeline::LEARNING_STEP, row.learning_steps as i64);
        self.clock.set(rec, last_frame);
        // Every column with a curve, as the row writes it to metrics.csv; an empty cell (no
        // evaluation, no learning yet, a batch without a mean) or a non-finite one is no point.
        for column in COLUMNS {
            if let (Some(path), Some(v)) = (column.rerun, column.cell(row).number())
                && v.is_finite()
            {
                rec.log(path, &Scalars::single(v))?;
            }
        }
        Ok(())
    }
}

impl Observer for TrainingRecorder {
    fn on_pretrain_epoch(&mut self, epoch: u32, loss: f64) {
        let rec = self.recording.stream();
        rec.reset_time();
        rec.set_time_sequence(learn::PRETRAIN_EPOCH_TIMELINE, i64::from(epoch));
        if let Err(e) = rec.log(learn::PRETRAIN_LOSS, &Scalars::single(loss)) {
            self.note(e);
        }
    }

    fn on_episode_start(&mut self, episode: u32, reset_seed: u64) {
        self.current = Some((episode, reset_seed));
    }

    fn on_learning_step(&mut self, step: u64, stats: &StepStats) {
        let episode = self.current.map_or(0, |(e, _)| e);
        self.pending.push(step, episode, stats);
    }

    fn on_episode(&mut self, row: &EpisodeRow, trajectory: &Trajectory) {
        if let Err(e) = self.pending.send(self.recording.stream()) {
            self.note(e);
        }
        // Frames: every episode before this one contributed its reset and its steps.
        let last_frame = row.env_steps + u64::from(row.episode) - 1;
        let first_frame = last_frame - trajectory.len() as u64;
        if self.every > 0 && row.episode.is_multiple_of(self.every) {
            match self.current {
                Some((episode, seed)) if episode == row.episode => {
                    let rec = self.recording.stream().clone();
                    if let Err(e) = log_episode(&rec, &mut self.scene, self.task.as_mut(), self.clock, row.episode, first_frame, seed, trajectory) {
                        self.note(e);
                    }
                }
                _ => self.note(format!("episode {}: no reset seed was announced, so its scene is not recorded", row.episode)),
            }
        }
        if let Err(e) = self.log_row(row, last_frame) {
            self.note(e);
        }
    }
}
