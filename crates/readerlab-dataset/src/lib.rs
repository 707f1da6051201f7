//! Demonstration sets on disk, in the LeRobot dataset v3.0 layout (what LeRobot 0.4.x reads), so
//! that LeRobot, pandas, pyarrow and the Rerun viewer read them unchanged:
//!
//! ```text
//! DIR/meta/info.json                               task, resolved scenario, control rate, features, counts
//! DIR/meta/stats.json                              every feature's statistics over the whole set
//! DIR/meta/tasks.parquet                           the one task, in words (the pandas index)
//! DIR/meta/episodes/chunk-000/file-000.parquet     one row per episode: where its frames are, its
//!                                                  statistics, and readerlab's return, success, seed...
//! DIR/data/chunk-000/file-000.parquet              the frames of many episodes, one row group each
//! ```
//!
//! One data row per step `t` of an episode of length `L`: `observation.state` (o_t),
//! `action` (a_t, exactly as passed to the task), `next.reward` (r_t, float64 so that a set
//! trains exactly like the episodes it was recorded from), `next.done` (the last row),
//! `next.truncated` (the last row of an episode cut by the time limit), `next.observation.state`
//! (o_{t+1}: its last row is the final observation, which a truncated episode's value bootstraps
//! from), `timestamp` (t · control period), `frame_index` (t), `episode_index`, `index` (the
//! frame's position in the whole set) and `task_index` (0).
//!
//! Sets in the older v2.1 layout (one parquet file per episode, `meta/*.jsonl`), which readerlab
//! wrote before, are read too, with the same checks, and `convert` rewrites one as v3.0.
//!
//! Integrity: every file is written to a temporary name in its folder and renamed into place,
//! and `meta/info.json` — written last — is the commit point: a set holds the episodes its
//! `total_episodes` counts, so a recording killed at any moment leaves a readable set of its
//! finished episodes (see [`DatasetWriter`] for what an interrupted commit leaves behind).

mod data;
mod reader;
mod stats;
mod v21;
mod v30;
mod writer;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use readerlab_tasks::TaskSpec;
use serde::{Deserialize, Serialize};

pub use data::in_guarded_read;
pub use reader::Dataset;
pub use writer::{DatasetWriter, FileLimits, convert, merge, write_set};

/// The LeRobot layout version readerlab writes.
pub const CODEBASE_VERSION: &str = "v3.0";
/// The older layout it still reads (and converts).
pub const LEGACY_CODEBASE_VERSION: &str = "v2.1";
/// readerlab's own version of the format (the columns beyond LeRobot's and `info.readerlab`):
/// 1 for the sets written in the v2.1 layout, 2 since v3.0. A readerlab that reads only 1 says
/// a version-2 set is newer than it reads, rather than failing on a missing file.
pub const FORMAT_VERSION: u32 = 2;
/// Files per `chunk-NNN` folder (LeRobot's `DEFAULT_CHUNK_SIZE`).
pub const CHUNK_SIZE: usize = 1000;
/// A data (or episode-metadata) file is closed before it would reach this size (LeRobot's
/// `DEFAULT_DATA_FILE_SIZE_IN_MB`).
pub const DATA_FILES_SIZE_IN_MB: f64 = 100.0;
/// LeRobot 0.4.4's `DEFAULT_VIDEO_FILE_SIZE_IN_MB`, written for its `info.json` key (no videos here).
pub const VIDEO_FILES_SIZE_IN_MB: f64 = 200.0;
/// `info.json`'s `data_path` in v3.0.
pub const DATA_PATH: &str = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet";

/// What went wrong with a set, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct DatasetError {
    pub path: PathBuf,
    pub message: String,
    /// An output that could not be written (the machine's fault, not the input's).
    pub output: bool,
}

pub(crate) fn error(path: &Path, message: impl Into<String>) -> DatasetError {
    DatasetError { path: path.to_path_buf(), message: message.into(), output: false }
}

/// A file or folder of the set being written could not be made.
pub(crate) fn output_error(path: &Path, message: impl Into<String>) -> DatasetError {
    DatasetError { output: true, ..error(path, message) }
}

/// `meta/info.json`. Unknown keys are kept out of the way (a set edited by other tools still
/// opens); the ones readerlab needs are checked. v2.1's keys that v3.0 dropped
/// (`total_chunks`, `total_videos`) and v3.0's new ones are optional, so both layouts parse.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub codebase_version: String,
    pub robot_type: String,
    pub total_episodes: usize,
    pub total_frames: usize,
    pub total_tasks: usize,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total_videos: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub total_chunks: Option<usize>,
    pub chunks_size: usize,
    #[serde(default, skip_serializing_if = "Option::is_none", serialize_with = "whole_option")]
    pub data_files_size_in_mb: Option<f64>,
    #[serde(default, skip_serializing_if = "Option::is_none", serialize_with = "whole_option")]
    pub video_files_size_in_mb: Option<f64>,
    #[serde(serialize_with = "whole")]
    pub fps: f64,
    pub splits: BTreeMap<String, String>,
    pub data_path: String,
    /// Always written, as `null`: there are no videos.
    pub video_path: Option<String>,
    pub features: Features,
    pub readerlab: ReaderlabInfo,
}

/// A number LeRobot writes as an integer (`fps`, the file sizes) is written as one when it is
/// whole, so tools that expect an int get one; a fractional value is kept exactly.
fn whole<S: serde::Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
    if value.fract() == 0.0 && value.abs() < 9e15 { s.serialize_i64(*value as i64) } else { s.serialize_f64(*value) }
}

fn whole_option<S: serde::Serializer>(value: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
    match value {
        Some(v) => whole(v, s),
        None => s.serialize_none(),
    }
}

/// One column's dtype, shape and element names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    pub dtype: String,
    pub shape: Vec<usize>,
    pub names: Option<Vec<String>>,
}

/// `info.json`'s `features`, in the order of the file (LeRobot lists a set's own features first,
/// then its default ones, in the order of the data columns).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Features(pub Vec<(String, Feature)>);

impl Features {
    pub fn get(&self, name: &str) -> Option<&Feature> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, f)| f)
    }

    pub fn iter(&self) -> impl Iterator<Item = (&str, &Feature)> {
        self.0.iter().map(|(n, f)| (n.as_str(), f))
    }

    fn insert(&mut self, name: &str, feature: Feature) {
        self.0.push((name.to_string(), feature));
    }
}

impl std::ops::Index<&str> for Features {
    type Output = Feature;

    /// For the features [`Dataset::open`] checked are there.
    fn index(&self, name: &str) -> &Feature {
        self.get(name).unwrap_or_else(|| panic!("feature `{name}` was checked to be present"))
    }
}

impl Serialize for Features {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut map = s.serialize_map(Some(self.0.len()))?;
        for (name, feature) in &self.0 {
            map.serialize_entry(name, feature)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for Features {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Features, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Features;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a map of feature names to {dtype, shape, names}")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Features, A::Error> {
                let mut features = Features::default();
                while let Some((name, feature)) = map.next_entry::<String, Feature>()? {
                    if features.get(&name).is_some() {
                        return Err(serde::de::Error::custom(format!("feature `{name}` is listed twice")));
                    }
                    features.insert(&name, feature);
                }
                Ok(features)
            }
        }
        d.deserialize_map(Visitor)
    }
}

/// What LeRobot has no key for: where the set came from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReaderlabInfo {
    pub format_version: u32,
    /// The version of readerlab that wrote the set.
    pub crate_version: String,
    /// The scenario's `[task] kind`.
    pub task: String,
    /// Seconds per step (`fps` is its inverse).
    pub control_period: f64,
    pub time_limit: u32,
    /// `scripted`, `suboptimal`, `keyboard`, `gamepad` or `merged`.
    pub source: String,
    /// Episode `i` of a scripted set started from `reset(seed + i)`.
    pub seed: u64,
    /// The resolved scenario the set was recorded under, every key written out (TOML).
    pub scenario: String,
    /// Bounds of the observation and action elements (LeRobot's features have none).
    pub observation_low: Vec<f32>,
    pub observation_high: Vec<f32>,
    pub action_low: Vec<f32>,
    pub action_high: Vec<f32>,
}

/// What the set says about one episode: a line of v2.1's `meta/episodes.jsonl`, the readerlab
/// columns of a row of v3.0's `meta/episodes/chunk-*/file-*.parquet`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    pub episode_index: usize,
    pub tasks: Vec<String>,
    pub length: usize,
    #[serde(rename = "return")]
    pub episode_return: f64,
    pub success: bool,
    pub stage: u32,
    pub terminated: bool,
    pub truncated: bool,
    /// The seed the episode was reset with, where one was.
    pub seed: Option<u64>,
}

/// What a new set records about its origin.
#[derive(Clone, Debug)]
pub struct Header {
    pub spec: TaskSpec,
    /// The resolved scenario (TOML).
    pub scenario: String,
    pub source: String,
    pub seed: u64,
    /// The task in words, for `meta/tasks.parquet`.
    pub description: String,
}

impl Header {
    fn info(&self, limits: FileLimits) -> Info {
        let spec = &self.spec;
        let mut features = Features::default();
        for (name, dtype, names) in data::FEATURES.iter().map(|&(name, dtype)| (name, dtype, data::element_names(name, spec))) {
            let feature = match names {
                Some(names) => Feature { dtype: dtype.into(), shape: vec![names.len()], names: Some(names.to_vec()) },
                None => Feature { dtype: dtype.into(), shape: vec![1], names: None },
            };
            features.insert(name, feature);
        }
        Info {
            codebase_version: CODEBASE_VERSION.into(),
            robot_type: spec.name.into(),
            total_episodes: 0,
            total_frames: 0,
            total_tasks: 1,
            total_videos: None,
            total_chunks: None,
            chunks_size: limits.chunks_size,
            data_files_size_in_mb: Some(limits.data_files_size_in_mb),
            video_files_size_in_mb: Some(VIDEO_FILES_SIZE_IN_MB),
            fps: fps(spec.control_period),
            splits: BTreeMap::new(),
            data_path: DATA_PATH.into(),
            video_path: None,
            features,
            readerlab: ReaderlabInfo {
                format_version: FORMAT_VERSION,
                crate_version: env!("CARGO_PKG_VERSION").into(),
                task: spec.name.into(),
                control_period: spec.control_period,
                time_limit: spec.time_limit,
                source: self.source.clone(),
                seed: self.seed,
                scenario: self.scenario.clone(),
                observation_low: spec.observation.low.clone(),
                observation_high: spec.observation.high.clone(),
                action_low: spec.action.low.clone(),
                action_high: spec.action.high.clone(),
            },
        }
    }
}

/// Frames per second for a control period: whole when it is within rounding of a whole number
/// (LeRobot's tools expect an integer), the exact inverse otherwise.
fn fps(period: f64) -> f64 {
    let f = 1.0 / period;
    if (f - f.round()).abs() < 1e-6 { f.round() } else { f }
}

/// Where a set's files are, relative to its folder.
pub(crate) fn data_file(chunk: usize, file: usize) -> String {
    format!("data/chunk-{chunk:03}/file-{file:03}.parquet")
}

pub(crate) fn episodes_file(chunk: usize, file: usize) -> String {
    format!("meta/episodes/chunk-{chunk:03}/file-{file:03}.parquet")
}

/// The (chunk, file) after `at`: LeRobot's `update_chunk_file_indices` (`chunks_size` is the
/// number of files a chunk folder holds).
pub(crate) fn next_file((chunk, file): (usize, usize), chunks_size: usize) -> (usize, usize) {
    if file + 1 >= chunks_size { (chunk + 1, 0) } else { (chunk, file + 1) }
}
