//! Demonstration sets on disk, in the LeRobot dataset v2.1 layout, so that pandas, pyarrow,
//! LeRobot and the Rerun viewer read them unchanged:
//!
//! ```text
//! DIR/meta/info.json                 task, resolved scenario, control rate, features, counts
//! DIR/meta/episodes.jsonl            one line per episode: index, length, return, success, seed
//! DIR/meta/episodes_stats.jsonl      per-episode min / max / mean / std of every feature
//! DIR/meta/tasks.jsonl               the one task, in words
//! DIR/data/chunk-000/episode_000000.parquet
//! ```
//!
//! One parquet row per step `t` of an episode of length `L`: `observation.state` (o_t),
//! `action` (a_t, exactly as passed to the task), `next.reward` (r_t, float64 so that a set
//! trains exactly like the episodes it was recorded from), `next.done` (the last row),
//! `next.truncated` (the last row of an episode cut by the time limit), `next.observation.state`
//! (o_{t+1}: its last row is the final observation, which a truncated episode's value bootstraps
//! from), `timestamp` (t · control period), `frame_index` (t), `episode_index`, `index` (the
//! frame's position in the whole set) and `task_index` (0).
//!
//! Integrity: every file is written to a temporary name in its folder and renamed into place,
//! and `meta/info.json` — written last — is the commit point: a set holds the episodes its
//! `total_episodes` counts, so a recording killed at any moment leaves a readable set of its
//! finished episodes.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{Array, ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, Int64Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use readerlab_tasks::{StepInfo, TaskSpec, Trajectory};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// The LeRobot layout version these sets follow.
pub const CODEBASE_VERSION: &str = "v2.1";
/// readerlab's own version of the format (the columns beyond LeRobot's and `info.readerlab`).
pub const FORMAT_VERSION: u32 = 1;
/// Episodes per `data/chunk-NNN` folder (LeRobot's default).
pub const CHUNK_SIZE: usize = 1000;
const DATA_PATH: &str = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet";

/// What went wrong with a set, naming the file.
#[derive(Debug, thiserror::Error)]
#[error("{}: {message}", path.display())]
pub struct DatasetError {
    pub path: PathBuf,
    pub message: String,
}

fn error(path: &Path, message: impl Into<String>) -> DatasetError {
    DatasetError { path: path.to_path_buf(), message: message.into() }
}

/// `meta/info.json`. Unknown keys are kept out of the way (a set edited by other tools still
/// opens); the ones readerlab needs are checked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Info {
    pub codebase_version: String,
    pub robot_type: String,
    pub total_episodes: usize,
    pub total_frames: usize,
    pub total_tasks: usize,
    pub total_videos: usize,
    pub total_chunks: usize,
    pub chunks_size: usize,
    pub fps: f64,
    pub splits: BTreeMap<String, String>,
    pub data_path: String,
    pub video_path: Option<String>,
    pub features: BTreeMap<String, Feature>,
    pub readerlab: ReaderlabInfo,
}

/// One column's dtype, shape and element names.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Feature {
    pub dtype: String,
    pub shape: Vec<usize>,
    pub names: Option<Vec<String>>,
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

/// One line of `meta/episodes.jsonl`.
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
    /// The task in words, for `meta/tasks.jsonl`.
    pub description: String,
}

impl Header {
    fn info(&self) -> Info {
        let spec = &self.spec;
        let scalar = |dtype: &str| Feature { dtype: dtype.into(), shape: vec![1], names: None };
        let vector = |names: &[String]| Feature { dtype: "float32".into(), shape: vec![names.len()], names: Some(names.to_vec()) };
        let mut features = BTreeMap::new();
        features.insert("observation.state".into(), vector(&spec.observation.names));
        features.insert("next.observation.state".into(), vector(&spec.observation.names));
        features.insert("action".into(), vector(&spec.action.names));
        features.insert("next.reward".into(), scalar("float64"));
        features.insert("next.done".into(), scalar("bool"));
        features.insert("next.truncated".into(), scalar("bool"));
        features.insert("timestamp".into(), scalar("float32"));
        for name in ["frame_index", "episode_index", "index", "task_index"] {
            features.insert(name.into(), scalar("int64"));
        }
        Info {
            codebase_version: CODEBASE_VERSION.into(),
            robot_type: spec.name.into(),
            total_episodes: 0,
            total_frames: 0,
            total_tasks: 1,
            total_videos: 0,
            total_chunks: 0,
            chunks_size: CHUNK_SIZE,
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

/// Write `bytes` to `path` through a temporary file in the same folder, then rename. A rename is
/// atomic, so a reader (or a recording killed mid-write) sees the old file or the new one;
/// `sync` also flushes it to the disk first, for a power cut.
pub fn write_atomic(path: &Path, bytes: &[u8], sync: bool) -> std::io::Result<()> {
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let temporary = dir.join(format!(".{name}.partial-{}", std::process::id()));
    {
        let mut file = File::create(&temporary)?;
        file.write_all(bytes)?;
        if sync {
            file.sync_all()?;
        }
    }
    std::fs::rename(&temporary, path)
}

fn episode_path(index: usize) -> String {
    format!("data/chunk-{:03}/episode_{index:06}.parquet", index / CHUNK_SIZE)
}

/// Appends episodes to a set, one atomic step per episode.
pub struct DatasetWriter {
    dir: PathBuf,
    info: Info,
    description: String,
    episodes: Vec<String>,
    stats: Vec<String>,
    /// Flush every file to disk before it is renamed (interactive recording does; bulk writes of
    /// sets that can be regenerated do not).
    pub sync: bool,
}

impl DatasetWriter {
    /// Start a new, empty set in `dir` (created; it must not hold a set already).
    pub fn create(dir: &Path, header: &Header) -> Result<DatasetWriter, DatasetError> {
        let info_path = dir.join("meta/info.json");
        if info_path.exists() {
            return Err(error(&info_path, "a demonstration set is already there (choose another --out, or --append to it)"));
        }
        let writer = DatasetWriter { dir: dir.to_path_buf(), info: header.info(), description: header.description.clone(), episodes: Vec::new(), stats: Vec::new(), sync: false };
        std::fs::create_dir_all(dir.join("meta")).map_err(|e| error(&dir.join("meta"), format!("cannot create: {e}")))?;
        writer.write_meta()?;
        Ok(writer)
    }

    /// Continue a set on disk: new episodes are numbered after its last.
    pub fn append_to(dir: &Path) -> Result<DatasetWriter, DatasetError> {
        let set = Dataset::open(dir)?;
        let stats_path = dir.join("meta/episodes_stats.jsonl");
        let stats_text = std::fs::read_to_string(&stats_path).map_err(|e| error(&stats_path, format!("cannot read: {e}")))?;
        let stats: Vec<String> = stats_text.lines().take(set.len()).map(str::to_string).collect();
        if stats.len() != set.len() {
            return Err(error(&stats_path, format!("has {} lines, but the set has {} episodes", stats.len(), set.len())));
        }
        let episodes = set.episodes.iter().map(|e| serde_json::to_string(e).expect("episode metadata serializes")).collect();
        let description = read_task_description(dir)?;
        Ok(DatasetWriter { dir: dir.to_path_buf(), info: set.info, description, episodes, stats, sync: false })
    }

    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    pub fn info(&self) -> &Info {
        &self.info
    }

    /// Write one episode's parquet file and bring the metadata up to date.
    pub fn append(&mut self, trajectory: &Trajectory, seed: Option<u64>) -> Result<(), DatasetError> {
        self.write_episode(trajectory, seed)?;
        self.write_meta()
    }

    /// Write many episodes, then the metadata once (a set written in bulk).
    pub fn extend<'a>(&mut self, episodes: impl IntoIterator<Item = (&'a Trajectory, Option<u64>)>) -> Result<(), DatasetError> {
        for (trajectory, seed) in episodes {
            self.write_episode(trajectory, seed)?;
        }
        self.write_meta()
    }

    fn write_episode(&mut self, trajectory: &Trajectory, seed: Option<u64>) -> Result<(), DatasetError> {
        let index = self.episodes.len();
        let path = self.dir.join(episode_path(index));
        let obs = self.info.features["observation.state"].shape[0];
        let act = self.info.features["action"].shape[0];
        if trajectory.observation_size != obs || trajectory.action_size != act {
            return Err(error(&path, format!("episode has observations of size {} and actions of size {}, the set {obs} and {act}", trajectory.observation_size, trajectory.action_size)));
        }
        if trajectory.is_empty() {
            return Err(error(&path, "an episode needs at least one step"));
        }
        let bytes = encode_episode(trajectory, index as i64, self.info.total_frames as i64, self.info.readerlab.control_period).map_err(|e| error(&path, e))?;
        let folder = path.parent().expect("episode paths have a folder");
        std::fs::create_dir_all(folder).map_err(|e| error(folder, format!("cannot create: {e}")))?;
        write_atomic(&path, &bytes, self.sync).map_err(|e| error(&path, format!("cannot write: {e}")))?;
        let meta = EpisodeMeta {
            episode_index: index,
            tasks: vec![self.description.clone()],
            length: trajectory.len(),
            episode_return: trajectory.episode_return(),
            success: trajectory.success(),
            stage: trajectory.final_info.stage,
            terminated: trajectory.terminated,
            truncated: trajectory.truncated,
            seed,
        };
        self.episodes.push(serde_json::to_string(&meta).expect("episode metadata serializes"));
        self.stats.push(episode_stats(trajectory, index, self.info.total_frames, self.info.readerlab.control_period).to_string());
        self.info.total_episodes = self.episodes.len();
        self.info.total_frames += trajectory.len();
        self.info.total_chunks = self.episodes.len().div_ceil(CHUNK_SIZE);
        self.info.splits = BTreeMap::from([("train".to_string(), format!("0:{}", self.episodes.len()))]);
        Ok(())
    }

    /// The metadata files, `info.json` last: it is what makes the new episodes part of the set.
    fn write_meta(&self) -> Result<(), DatasetError> {
        let meta = self.dir.join("meta");
        let lines = |v: &[String]| v.iter().map(|l| format!("{l}\n")).collect::<String>();
        let tasks = format!("{}\n", json!({"task_index": 0, "task": self.description}));
        for (name, text) in [("tasks.jsonl", tasks), ("episodes.jsonl", lines(&self.episodes)), ("episodes_stats.jsonl", lines(&self.stats))] {
            let path = meta.join(name);
            write_atomic(&path, text.as_bytes(), self.sync).map_err(|e| error(&path, format!("cannot write: {e}")))?;
        }
        let path = meta.join("info.json");
        let text = serde_json::to_string_pretty(&self.info).expect("info serializes") + "\n";
        write_atomic(&path, text.as_bytes(), self.sync).map_err(|e| error(&path, format!("cannot write: {e}")))
    }
}

fn read_task_description(dir: &Path) -> Result<String, DatasetError> {
    let path = dir.join("meta/tasks.jsonl");
    let text = std::fs::read_to_string(&path).map_err(|e| error(&path, format!("cannot read: {e}")))?;
    let first: Value = text.lines().next().and_then(|l| serde_json::from_str(l).ok()).ok_or_else(|| error(&path, "expected a JSON line {\"task_index\": 0, \"task\": ...}"))?;
    Ok(first.get("task").and_then(Value::as_str).unwrap_or_default().to_string())
}

/// Write a whole set at once (scripted sets, merges).
pub fn write_set(dir: &Path, header: &Header, episodes: &[Trajectory], seeds: &[Option<u64>]) -> Result<(), DatasetError> {
    let mut writer = DatasetWriter::create(dir, header)?;
    writer.extend(episodes.iter().zip(seeds.iter().copied()))
}

fn list_field() -> Arc<Field> {
    // Nullable items, as pyarrow and Hugging Face datasets make them (`pa.list_(pa.float32(), n)`):
    // the types then compare equal; the reader still refuses missing values.
    Arc::new(Field::new("item", DataType::Float32, true))
}

fn schema(obs: usize, act: usize) -> Schema {
    let list = |n: usize| DataType::FixedSizeList(list_field(), n as i32);
    Schema::new(vec![
        Field::new("observation.state", list(obs), false),
        Field::new("action", list(act), false),
        Field::new("next.reward", DataType::Float64, false),
        Field::new("next.done", DataType::Boolean, false),
        Field::new("next.truncated", DataType::Boolean, false),
        Field::new("next.observation.state", list(obs), false),
        Field::new("timestamp", DataType::Float32, false),
        Field::new("frame_index", DataType::Int64, false),
        Field::new("episode_index", DataType::Int64, false),
        Field::new("index", DataType::Int64, false),
        Field::new("task_index", DataType::Int64, false),
    ])
}

/// One episode as parquet bytes (snappy, one row group).
fn encode_episode(t: &Trajectory, episode: i64, first_index: i64, period: f64) -> Result<Vec<u8>, String> {
    let (l, obs, act) = (t.len(), t.observation_size, t.action_size);
    let list = |values: &[f32], n: usize| -> Result<ArrayRef, String> {
        let array = FixedSizeListArray::try_new(list_field(), n as i32, Arc::new(Float32Array::from(values.to_vec())), None).map_err(|e| e.to_string())?;
        Ok(Arc::new(array))
    };
    let last = |flag: bool| -> ArrayRef { Arc::new(BooleanArray::from((0..l).map(|i| flag && i + 1 == l).collect::<Vec<_>>())) };
    let columns: Vec<ArrayRef> = vec![
        list(&t.observations[..l * obs], obs)?,
        list(&t.actions, act)?,
        Arc::new(Float64Array::from(t.rewards.clone())),
        last(true),
        last(t.truncated),
        list(&t.observations[obs..], obs)?,
        Arc::new(Float32Array::from((0..l).map(|i| (i as f64 * period) as f32).collect::<Vec<_>>())),
        Arc::new(Int64Array::from((0..l as i64).collect::<Vec<_>>())),
        Arc::new(Int64Array::from(vec![episode; l])),
        Arc::new(Int64Array::from((0..l as i64).map(|i| first_index + i).collect::<Vec<_>>())),
        Arc::new(Int64Array::from(vec![0i64; l])),
    ];
    let batch = RecordBatch::try_new(Arc::new(schema(obs, act)), columns).map_err(|e| e.to_string())?;
    let properties = WriterProperties::builder().set_compression(Compression::SNAPPY).set_created_by(format!("readerlab {}", env!("CARGO_PKG_VERSION"))).build();
    let mut bytes = Vec::new();
    let mut writer = ArrowWriter::try_new(&mut bytes, batch.schema(), Some(properties)).map_err(|e| e.to_string())?;
    writer.write(&batch).map_err(|e| e.to_string())?;
    writer.close().map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// LeRobot's per-episode statistics of every numeric feature (booleans as 0/1).
fn episode_stats(t: &Trajectory, episode: usize, first_index: usize, period: f64) -> Value {
    let l = t.len();
    let (obs, act) = (t.observation_size, t.action_size);
    // Each feature as rows of equal width.
    let feature = |rows: &mut dyn Iterator<Item = Vec<f64>>| -> Value {
        let rows: Vec<Vec<f64>> = rows.collect();
        let width = rows.first().map_or(0, Vec::len);
        let column = |j: usize| rows.iter().map(move |r| r[j]);
        let n = rows.len() as f64;
        let mean: Vec<f64> = (0..width).map(|j| column(j).sum::<f64>() / n).collect();
        let std: Vec<f64> = (0..width).map(|j| (column(j).map(|x| (x - mean[j]).powi(2)).sum::<f64>() / n).sqrt()).collect();
        let min: Vec<f64> = (0..width).map(|j| column(j).fold(f64::INFINITY, f64::min)).collect();
        let max: Vec<f64> = (0..width).map(|j| column(j).fold(f64::NEG_INFINITY, f64::max)).collect();
        json!({"min": min, "max": max, "mean": mean, "std": std, "count": [rows.len()]})
    };
    let vectors = |values: &[f32], n: usize| values.chunks_exact(n).map(|c| c.iter().map(|&x| x as f64).collect::<Vec<_>>()).collect::<Vec<_>>();
    let scalars = |f: &dyn Fn(usize) -> f64| (0..l).map(|i| vec![f(i)]).collect::<Vec<_>>();
    let mut stats = serde_json::Map::new();
    let entries: Vec<(&str, Vec<Vec<f64>>)> = vec![
        ("observation.state", vectors(&t.observations[..l * obs], obs)),
        ("next.observation.state", vectors(&t.observations[obs..], obs)),
        ("action", vectors(&t.actions, act)),
        ("next.reward", scalars(&|i| t.rewards[i])),
        ("next.done", scalars(&|i| f64::from(u8::from(i + 1 == l)))),
        ("next.truncated", scalars(&|i| f64::from(u8::from(t.truncated && i + 1 == l)))),
        ("timestamp", scalars(&|i| (i as f64 * period) as f32 as f64)),
        ("frame_index", scalars(&|i| i as f64)),
        ("episode_index", scalars(&|_| episode as f64)),
        ("index", scalars(&|i| (first_index + i) as f64)),
        ("task_index", scalars(&|_| 0.0)),
    ];
    for (name, rows) in entries {
        stats.insert(name.into(), feature(&mut rows.into_iter()));
    }
    json!({"episode_index": episode, "stats": stats})
}

/// A set on disk, its metadata read and checked; episodes are read on demand.
#[derive(Clone, Debug)]
pub struct Dataset {
    pub dir: PathBuf,
    pub info: Info,
    pub episodes: Vec<EpisodeMeta>,
}

impl Dataset {
    /// Open the set in `dir`: its `info.json` and `episodes.jsonl`.
    pub fn open(dir: &Path) -> Result<Dataset, DatasetError> {
        if !dir.is_dir() {
            return Err(error(dir, "no such demonstration set (a folder with meta/info.json); bundled sets are made by `readerlab demos bundle`"));
        }
        let info_path = dir.join("meta/info.json");
        let text = std::fs::read_to_string(&info_path).map_err(|e| error(&info_path, format!("cannot read: {e}")))?;
        let info: Info = serde_json::from_str(&text).map_err(|e| error(&info_path, format!("not a readerlab demonstration set's info: {e}")))?;
        if info.readerlab.format_version > FORMAT_VERSION {
            return Err(error(&info_path, format!("format version {} is newer than this readerlab reads ({FORMAT_VERSION})", info.readerlab.format_version)));
        }
        for (name, dtype, vector) in [
            ("observation.state", "float32", true),
            ("next.observation.state", "float32", true),
            ("action", "float32", true),
            ("next.reward", "float64", false),
            ("next.done", "bool", false),
            ("next.truncated", "bool", false),
        ] {
            let feature = info.features.get(name).ok_or_else(|| error(&info_path, format!("features: missing `{name}`")))?;
            if feature.dtype != dtype || feature.shape.len() != 1 || (!vector && feature.shape[0] != 1) {
                return Err(error(&info_path, format!("features.{name}: expected dtype {dtype} and a shape [n], found {} {:?}", feature.dtype, feature.shape)));
            }
        }
        let episodes_path = dir.join("meta/episodes.jsonl");
        let text = std::fs::read_to_string(&episodes_path).map_err(|e| error(&episodes_path, format!("cannot read: {e}")))?;
        // `total_episodes` is a claim about the file, checked below: never an allocation size.
        let mut episodes = Vec::new();
        // Lines beyond `total_episodes` belong to an episode whose commit was interrupted.
        for (number, line) in text.lines().enumerate().take(info.total_episodes) {
            let meta: EpisodeMeta = serde_json::from_str(line).map_err(|e| error(&episodes_path, format!("line {}: {e}", number + 1)))?;
            if meta.episode_index != number {
                return Err(error(&episodes_path, format!("line {}: episode_index is {}, expected {number}", number + 1, meta.episode_index)));
            }
            episodes.push(meta);
        }
        if episodes.len() != info.total_episodes {
            return Err(error(&episodes_path, format!("has {} episodes, but meta/info.json counts {}", episodes.len(), info.total_episodes)));
        }
        let frames = episodes.iter().try_fold(0usize, |sum, e| sum.checked_add(e.length));
        if frames != Some(info.total_frames) {
            let frames = frames.map_or("more than can be counted".to_string(), |f| f.to_string());
            return Err(error(&info_path, format!("total_frames is {}, but the episodes have {frames} steps", info.total_frames)));
        }
        Ok(Dataset { dir: dir.to_path_buf(), info, episodes })
    }

    pub fn len(&self) -> usize {
        self.episodes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.episodes.is_empty()
    }

    pub fn observation_size(&self) -> usize {
        self.info.features["observation.state"].shape[0]
    }

    pub fn action_size(&self) -> usize {
        self.info.features["action"].shape[0]
    }

    /// Whether the set's features are those of `spec`'s task; every difference, in words.
    pub fn differences(&self, spec: &TaskSpec) -> Vec<String> {
        let mut differences = Vec::new();
        let r = &self.info.readerlab;
        if r.task != spec.name {
            differences.push(format!("task: the set has `{}`, the scenario `{}`", r.task, spec.name));
        }
        for (name, names) in [("observation.state", &spec.observation.names), ("action", &spec.action.names)] {
            let feature = &self.info.features[name];
            let ours = feature.names.clone().unwrap_or_default();
            if feature.shape[0] != names.len() {
                differences.push(format!("{name}: the set has {} elements [{}], the task {} [{}]", feature.shape[0], ours.join(", "), names.len(), names.join(", ")));
            } else if &ours != names {
                let which: Vec<String> = ours.iter().zip(names).enumerate().filter(|(_, (a, b))| a != b).map(|(i, (a, b))| format!("element {i} is `{a}` in the set, `{b}` in the task")).collect();
                differences.push(format!("{name}: {}", which.join(", ")));
            }
        }
        differences
    }

    /// Fail, listing every difference, unless the set was recorded on `spec`'s task.
    pub fn check_features(&self, spec: &TaskSpec) -> Result<(), DatasetError> {
        let differences = self.differences(spec);
        if differences.is_empty() {
            Ok(())
        } else {
            Err(error(&self.dir, format!("does not fit the scenario's task: {}", differences.join("; "))))
        }
    }

    /// Read episode `index` from its parquet file, checking every column.
    pub fn episode(&self, index: usize) -> Result<Trajectory, DatasetError> {
        let meta = self.episodes.get(index).ok_or_else(|| error(&self.dir, format!("has {} episodes, no episode {index}", self.len())))?;
        let path = self.dir.join(episode_path(index));
        decode_episode(&path, meta, self.observation_size(), self.action_size()).map_err(|message| error(&path, message))
    }

    /// The first `count` episodes (all of them with `None`).
    pub fn trajectories(&self, count: Option<usize>) -> Result<Vec<Trajectory>, DatasetError> {
        let n = count.unwrap_or(self.len());
        if n > self.len() {
            return Err(error(&self.dir, format!("has {} episodes, but {n} were asked for", self.len())));
        }
        (0..n).map(|i| self.episode(i)).collect()
    }

    /// The header to write a copy or an extension of this set with.
    pub fn header(&self) -> Result<Header, DatasetError> {
        let r = &self.info.readerlab;
        let names = |f: &str| self.info.features[f].names.clone().unwrap_or_default();
        let bounds = |names: Vec<String>, low: &[f32], high: &[f32]| readerlab_tasks::BoxSpec { low: pad(low, names.len(), f32::NEG_INFINITY), high: pad(high, names.len(), f32::INFINITY), names };
        let spec = TaskSpec {
            name: readerlab_tasks::TASK_KINDS.iter().map(|k| k.0).find(|&k| k == r.task).unwrap_or("unknown"),
            observation: bounds(names("observation.state"), &r.observation_low, &r.observation_high),
            action: bounds(names("action"), &r.action_low, &r.action_high),
            time_limit: r.time_limit,
            control_period: r.control_period,
        };
        Ok(Header { spec, scenario: r.scenario.clone(), source: r.source.clone(), seed: r.seed, description: read_task_description(&self.dir)? })
    }
}

fn pad(values: &[f32], n: usize, fill: f32) -> Vec<f32> {
    (0..n).map(|i| values.get(i).copied().unwrap_or(fill)).collect()
}

/// The columns of one episode's file, as read.
struct Columns {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f64>,
    done: Vec<bool>,
    truncated: Vec<bool>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
}

fn decode_episode(path: &Path, meta: &EpisodeMeta, obs: usize, act: usize) -> Result<Trajectory, String> {
    let file = File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new(file)
        .and_then(|b| b.with_batch_size(8192).build())
        .map_err(|e| format!("not a readable parquet file (corrupt or truncated?): {e}"))?;
    let mut c = Columns { obs: vec![], next_obs: vec![], actions: vec![], rewards: vec![], done: vec![], truncated: vec![], frame_index: vec![], episode_index: vec![] };
    for batch in reader {
        let batch = batch.map_err(|e| format!("not a readable parquet file (corrupt or truncated?): {e}"))?;
        read_list(&batch, "observation.state", obs, &mut c.obs)?;
        read_list(&batch, "next.observation.state", obs, &mut c.next_obs)?;
        read_list(&batch, "action", act, &mut c.actions)?;
        c.rewards.extend(column::<Float64Array>(&batch, "next.reward", "float64")?.values().iter());
        c.done.extend(column::<BooleanArray>(&batch, "next.done", "bool")?.values().iter());
        c.truncated.extend(column::<BooleanArray>(&batch, "next.truncated", "bool")?.values().iter());
        c.frame_index.extend(column::<Int64Array>(&batch, "frame_index", "int64")?.values().iter());
        c.episode_index.extend(column::<Int64Array>(&batch, "episode_index", "int64")?.values().iter());
    }
    let l = c.rewards.len();
    if l != meta.length {
        return Err(format!("has {l} rows, but meta/episodes.jsonl says the episode has {} steps", meta.length));
    }
    if l == 0 {
        return Err("has no rows".into());
    }
    if let Some(t) = (0..l).find(|&t| c.frame_index[t] != t as i64) {
        return Err(format!("frame_index of row {t} is {}, expected {t}", c.frame_index[t]));
    }
    if let Some(t) = (0..l).find(|&t| c.episode_index[t] != meta.episode_index as i64) {
        return Err(format!("episode_index of row {t} is {}, expected {}", c.episode_index[t], meta.episode_index));
    }
    if let Some(t) = (0..l).find(|&t| c.done[t] != (t + 1 == l) || (c.truncated[t] && t + 1 != l)) {
        return Err(format!("row {t}: next.done / next.truncated may be true on the last row only, and next.done must be"));
    }
    // The next observation of each row is the observation of the row after it.
    if let Some(t) = (0..l - 1).find(|&t| c.next_obs[t * obs..(t + 1) * obs] != c.obs[(t + 1) * obs..(t + 2) * obs]) {
        return Err(format!("row {t}: next.observation.state differs from row {}'s observation.state", t + 1));
    }
    // meta/episodes.jsonl's summary must be the data's (an edited line would misreport a set).
    let total: f64 = c.rewards.iter().sum();
    if (total - meta.episode_return).abs() > 1e-9 * total.abs().max(1.0) || !meta.episode_return.is_finite() {
        return Err(format!("the rewards sum to {total}, but meta/episodes.jsonl says the episode returned {}", meta.episode_return));
    }
    let truncated = c.truncated[l - 1];
    if meta.truncated != truncated || !(truncated || meta.terminated) {
        return Err(format!(
            "the last row says {}, but meta/episodes.jsonl says terminated = {} and truncated = {}",
            if truncated { "truncated" } else { "terminated" },
            meta.terminated,
            meta.truncated
        ));
    }
    let mut observations = c.obs;
    observations.extend_from_slice(&c.next_obs[(l - 1) * obs..]);
    Ok(Trajectory {
        observation_size: obs,
        action_size: act,
        observations,
        actions: c.actions,
        rewards: c.rewards,
        terminated: !truncated,
        truncated,
        final_info: StepInfo { success: meta.success, stage: meta.stage },
    })
}

fn column<'a, T: Array + 'static>(batch: &'a RecordBatch, name: &str, expected: &str) -> Result<&'a T, String> {
    let array = batch.column_by_name(name).ok_or_else(|| format!("missing column `{name}`"))?;
    if array.null_count() > 0 {
        return Err(format!("column `{name}` has missing values"));
    }
    array.as_any().downcast_ref::<T>().ok_or_else(|| format!("column `{name}` is {}, expected {expected}", array.data_type()))
}

fn read_list(batch: &RecordBatch, name: &str, width: usize, out: &mut Vec<f32>) -> Result<(), String> {
    let expected = format!("fixed_size_list<float32>[{width}]");
    let list = column::<FixedSizeListArray>(batch, name, &expected)?;
    if list.value_length() as usize != width {
        return Err(format!("column `{name}` has {} elements per row, expected {width} (meta/info.json)", list.value_length()));
    }
    let values = list.values().as_any().downcast_ref::<Float32Array>().ok_or_else(|| format!("column `{name}` is {}, expected {expected}", list.data_type()))?;
    if values.null_count() > 0 {
        return Err(format!("column `{name}` has missing values"));
    }
    let start = list.offset() * width;
    out.extend_from_slice(&values.values()[start..start + list.len() * width]);
    Ok(())
}

/// Write the episodes of `a` then those of `b` into a new set `out` (renumbered). Both must have
/// the same task and features.
pub fn merge(a: &Dataset, b: &Dataset, out: &Path) -> Result<(), DatasetError> {
    let header = a.header()?;
    let differences = b.differences(&header.spec);
    if !differences.is_empty() {
        return Err(error(&b.dir, format!("cannot be merged with {}: {}", a.dir.display(), differences.join("; "))));
    }
    let mut header = header;
    header.source = if a.info.readerlab.source == b.info.readerlab.source { a.info.readerlab.source.clone() } else { "merged".into() };
    let mut writer = DatasetWriter::create(out, &header)?;
    for set in [a, b] {
        for (i, meta) in set.episodes.iter().enumerate() {
            writer.write_episode(&set.episode(i)?, meta.seed)?;
        }
    }
    writer.write_meta()
}
