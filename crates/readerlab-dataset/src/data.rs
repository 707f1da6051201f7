//! The frames: `data/` parquet files, their columns, and the checks an episode read from them
//! passes (the same in either layout).

use std::fs::File;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use arrow_array::cast::AsArray;
use arrow_array::{Array, ArrayRef, BooleanArray, FixedSizeListArray, Float32Array, Float64Array, Int64Array, RecordBatch};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::{ArrowReaderOptions, ParquetRecordBatchReaderBuilder};
use parquet::basic::Compression;
use parquet::column::writer::ColumnCloseResult;
use parquet::file::metadata::{PageIndexPolicy, ParquetMetaData, ParquetMetaDataReader};
use parquet::file::properties::WriterProperties;
use parquet::file::writer::SerializedFileWriter;
use readerlab_tasks::{StepInfo, TaskSpec, Trajectory};

use crate::EpisodeMeta;

/// Every data column and its `info.json` dtype, in the order of the file (the set's own features,
/// then LeRobot's defaults, as `LeRobotDataset.create` lists them).
pub(crate) const FEATURES: [(&str, &str); 11] = [
    ("observation.state", "float32"),
    ("action", "float32"),
    ("next.reward", "float64"),
    ("next.done", "bool"),
    ("next.truncated", "bool"),
    ("next.observation.state", "float32"),
    ("timestamp", "float32"),
    ("frame_index", "int64"),
    ("episode_index", "int64"),
    ("index", "int64"),
    ("task_index", "int64"),
];

/// The element names of a vector feature (`None` for the scalar ones).
pub(crate) fn element_names<'a>(name: &str, spec: &'a TaskSpec) -> Option<&'a [String]> {
    match name {
        "observation.state" | "next.observation.state" => Some(&spec.observation.names),
        "action" => Some(&spec.action.names),
        _ => None,
    }
}

fn list_field() -> Arc<Field> {
    // Nullable items, as pyarrow and Hugging Face datasets make them (`pa.list_(pa.float32(), n)`):
    // the types then compare equal; the reader still refuses missing values.
    Arc::new(Field::new("item", DataType::Float32, true))
}

/// A vector column: a fixed-size list of float32, or a float32 scalar where the task has one
/// element (LeRobot stores a feature of shape `[1]` as a scalar column, `datasets.Value`, and
/// refuses a list there).
fn vector_type(n: usize) -> DataType {
    if n == 1 { DataType::Float32 } else { DataType::FixedSizeList(list_field(), n as i32) }
}

fn schema(obs: usize, act: usize) -> Schema {
    let list = vector_type;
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

/// The frames of one episode as arrow columns. `first_index` is the `index` of its first frame
/// in the whole set.
pub(crate) fn episode_batch(t: &Trajectory, episode: i64, first_index: i64, period: f64) -> Result<RecordBatch, String> {
    let (l, obs, act) = (t.len(), t.observation_size, t.action_size);
    let list = |values: &[f32], n: usize| -> Result<ArrayRef, String> {
        let values = Float32Array::from(values.to_vec());
        if n == 1 {
            return Ok(Arc::new(values));
        }
        Ok(Arc::new(FixedSizeListArray::try_new(list_field(), n as i32, Arc::new(values), None).map_err(|e| e.to_string())?))
    };
    let last = |flag: bool| -> ArrayRef { Arc::new(BooleanArray::from((0..l).map(|i| flag && i + 1 == l).collect::<Vec<_>>())) };
    let columns: Vec<ArrayRef> = vec![
        list(&t.observations[..l * obs], obs)?,
        list(&t.actions, act)?,
        Arc::new(Float64Array::from(t.rewards.clone())),
        last(true),
        last(t.truncated),
        list(&t.observations[obs..], obs)?,
        Arc::new(Float32Array::from((0..l).map(|i| timestamp(i, period)).collect::<Vec<_>>())),
        Arc::new(Int64Array::from((0..l as i64).collect::<Vec<_>>())),
        Arc::new(Int64Array::from(vec![episode; l])),
        Arc::new(Int64Array::from((0..l as i64).map(|i| first_index + i).collect::<Vec<_>>())),
        Arc::new(Int64Array::from(vec![0i64; l])),
    ];
    RecordBatch::try_new(Arc::new(schema(obs, act)), columns).map_err(|e| e.to_string())
}

pub(crate) fn timestamp(frame: usize, period: f64) -> f32 {
    (frame as f64 * period) as f32
}

/// Bytes per frame before compression: what the size limit of a data file counts.
pub(crate) fn frame_bytes(obs: usize, act: usize) -> usize {
    // Three float32 vectors, the float64 reward, two booleans, the float32 timestamp and four int64s.
    4 * (2 * obs + act) + 8 + 2 + 4 + 4 * 8
}

/// One episode's frames encoded once, as a parquet file of one row group (snappy, as LeRobot
/// writes), to be copied into data files.
pub(crate) struct Encoded {
    bytes: bytes::Bytes,
    metadata: ParquetMetaData,
}

pub(crate) fn encode_episode(batch: &RecordBatch) -> Result<Encoded, String> {
    let properties =
        WriterProperties::builder().set_compression(Compression::SNAPPY).set_created_by(format!("readerlab {}", env!("CARGO_PKG_VERSION"))).build();
    let mut bytes = Vec::new();
    let mut writer = ArrowWriter::try_new(&mut bytes, batch.schema(), Some(properties)).map_err(|e| e.to_string())?;
    writer.write(batch).map_err(|e| e.to_string())?;
    writer.close().map_err(|e| e.to_string())?;
    let bytes = bytes::Bytes::from(bytes);
    let metadata = ParquetMetaDataReader::new().with_page_index_policy(PageIndexPolicy::Optional).parse_and_finish(&bytes).map_err(|e| e.to_string())?;
    Ok(Encoded { bytes, metadata })
}

/// A data file of whole episodes, each one row group (LeRobot writes one per `save_episode`).
/// The row groups are copied as encoded, so a recording that rewrites its file after every
/// episode copies bytes rather than encoding the earlier episodes again, and the file is the
/// same whether its episodes came one at a time or all at once.
pub(crate) fn assemble(episodes: &[Encoded]) -> Result<Vec<u8>, String> {
    let first = episodes.first().ok_or("a data file needs at least one episode")?;
    let file = first.metadata.file_metadata();
    // The arrow schema rides in the key-value metadata: with it pyarrow reads fixed-size lists.
    let properties = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_created_by(format!("readerlab {}", env!("CARGO_PKG_VERSION")))
        .set_key_value_metadata(file.key_value_metadata().cloned())
        .build();
    let mut out = Vec::new();
    let mut writer = SerializedFileWriter::new(&mut out, file.schema_descr().root_schema_ptr(), Arc::new(properties)).map_err(|e| e.to_string())?;
    for episode in episodes {
        let m = &episode.metadata;
        for (g, group) in m.row_groups().iter().enumerate() {
            let mut group_out = writer.next_row_group().map_err(|e| e.to_string())?;
            for (c, column) in group.columns().iter().enumerate() {
                let close = ColumnCloseResult {
                    bytes_written: column.compressed_size() as u64,
                    rows_written: group.num_rows() as u64,
                    metadata: column.clone(),
                    bloom_filter: None,
                    column_index: m.column_index().and_then(|i| i.get(g)).and_then(|row| row.get(c)).cloned(),
                    offset_index: m.offset_index().and_then(|i| i.get(g)).and_then(|row| row.get(c)).cloned(),
                };
                group_out.append_column(&episode.bytes, close).map_err(|e| e.to_string())?;
            }
            group_out.close().map_err(|e| e.to_string())?;
        }
    }
    writer.close().map_err(|e| e.to_string())?;
    Ok(out)
}

/// Where the metadata puts an episode's frames.
pub(crate) struct Place<'a> {
    /// Rows of the data file.
    pub rows: Range<usize>,
    /// `index` of its first frame.
    pub first_index: usize,
    /// The episode must fill the file (v2.1: a file per episode).
    pub whole_file: bool,
    /// The metadata file that says so (relative to the set), for messages.
    pub meta_name: &'a str,
    /// Seconds per step (`info.readerlab.control_period`): what the timestamps count.
    pub period: f64,
}

/// The columns of one episode, as read.
struct Columns {
    obs: Vec<f32>,
    next_obs: Vec<f32>,
    actions: Vec<f32>,
    rewards: Vec<f64>,
    done: Vec<bool>,
    truncated: Vec<bool>,
    timestamp: Vec<f32>,
    frame_index: Vec<i64>,
    episode_index: Vec<i64>,
    index: Vec<i64>,
}

pub(crate) const UNREADABLE: &str = "not a readable parquet file (corrupt or truncated?)";

/// A parquet file to read, its column types taken from the parquet schema alone. The arrow
/// schema a writer embeds (`ARROW:schema`) is not decoded: arrow's decoder panics on some
/// damaged ones (found by tests/fuzz.rs), and the parquet schema says all the reader checks,
/// except that a fixed-size list reads as a list (checked row by row instead).
pub(crate) fn open_parquet(path: &Path) -> Result<ParquetRecordBatchReaderBuilder<File>, String> {
    let file = File::open(path).map_err(|e| format!("cannot open: {e}"))?;
    ParquetRecordBatchReaderBuilder::try_new_with_options(file, ArrowReaderOptions::new().with_skip_arrow_metadata(true))
        .map_err(|e| format!("{UNREADABLE}: {e}"))
}

thread_local! {
    static GUARDED: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}

/// Whether this thread is reading a parquet file under [`guarded`]: a panic hook that ends the
/// process (the binary's) lets such a panic unwind instead, to be reported as a damaged file.
pub fn in_guarded_read() -> bool {
    GUARDED.with(|g| g.get() > 0)
}

/// Run `read` on a file of a set, turning a panic of the parquet reader into an error: it
/// still asserts things about its input on some damaged files (a negative column offset, a
/// dictionary page missing; found by tests/fuzz.rs), and a damaged file is the user's to fix,
/// not a bug to report.
pub(crate) fn guarded<T>(read: impl FnOnce() -> Result<T, String>) -> Result<T, String> {
    GUARDED.with(|g| g.set(g.get() + 1));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(read));
    GUARDED.with(|g| g.set(g.get() - 1));
    result.unwrap_or_else(|payload| {
        let message = payload.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| payload.downcast_ref::<String>().cloned()).unwrap_or_default();
        Err(format!("{UNREADABLE}: the parquet reader gave up on it ({})", message.lines().next().unwrap_or("no reason given")))
    })
}

/// Read an episode's rows from `path` and check every column against the metadata.
pub(crate) fn read_episode(path: &Path, place: &Place, meta: &EpisodeMeta, obs: usize, act: usize) -> Result<Trajectory, String> {
    guarded(|| read_episode_unguarded(path, place, meta, obs, act))
}

fn read_episode_unguarded(path: &Path, place: &Place, meta: &EpisodeMeta, obs: usize, act: usize) -> Result<Trajectory, String> {
    let builder = open_parquet(path)?;
    let total = usize::try_from(builder.metadata().file_metadata().num_rows()).map_err(|_| format!("{UNREADABLE}: a negative row count"))?;
    if place.whole_file && total != meta.length {
        return Err(format!("has {total} rows, but {} says the episode has {} steps", place.meta_name, meta.length));
    }
    if total < place.rows.end {
        return Err(format!(
            "has {total} rows, but {} places episode {} at rows {}..{}",
            place.meta_name, meta.episode_index, place.rows.start, place.rows.end
        ));
    }
    // Only the row groups that hold the episode (ours hold one episode each).
    let (mut groups, mut start, mut first_row) = (Vec::new(), 0usize, None);
    for (i, group) in builder.metadata().row_groups().iter().enumerate() {
        let n = usize::try_from(group.num_rows()).map_err(|_| format!("{UNREADABLE}: a negative row count"))?;
        if start < place.rows.end && start + n > place.rows.start {
            groups.push(i);
            first_row.get_or_insert(start);
        }
        start += n;
    }
    let reader = builder.with_row_groups(groups).with_batch_size(8192).build().map_err(|e| format!("{UNREADABLE}: {e}"))?;
    let mut c = Columns {
        obs: vec![],
        next_obs: vec![],
        actions: vec![],
        rewards: vec![],
        done: vec![],
        truncated: vec![],
        timestamp: vec![],
        frame_index: vec![],
        episode_index: vec![],
        index: vec![],
    };
    let mut at = first_row.unwrap_or(0);
    for batch in reader {
        let batch = batch.map_err(|e| format!("{UNREADABLE}: {e}"))?;
        let (from, to) = (at.max(place.rows.start), (at + batch.num_rows()).min(place.rows.end));
        if from < to {
            let batch = batch.slice(from - at, to - from);
            read_list(&batch, "observation.state", obs, &mut c.obs)?;
            read_list(&batch, "next.observation.state", obs, &mut c.next_obs)?;
            read_list(&batch, "action", act, &mut c.actions)?;
            c.rewards.extend(column::<Float64Array>(&batch, "next.reward", "float64")?.values().iter());
            c.done.extend(column::<BooleanArray>(&batch, "next.done", "bool")?.values().iter());
            c.truncated.extend(column::<BooleanArray>(&batch, "next.truncated", "bool")?.values().iter());
            c.timestamp.extend(column::<Float32Array>(&batch, "timestamp", "float32")?.values().iter());
            c.frame_index.extend(column::<Int64Array>(&batch, "frame_index", "int64")?.values().iter());
            c.episode_index.extend(column::<Int64Array>(&batch, "episode_index", "int64")?.values().iter());
            c.index.extend(column::<Int64Array>(&batch, "index", "int64")?.values().iter());
        }
        at += batch.num_rows();
    }
    check(c, place, meta, obs, act)
}

fn check(c: Columns, place: &Place, meta: &EpisodeMeta, obs: usize, act: usize) -> Result<Trajectory, String> {
    let l = c.rewards.len();
    let name = place.meta_name;
    if l != meta.length {
        return Err(format!("has {l} rows for episode {}, but {name} says the episode has {} steps", meta.episode_index, meta.length));
    }
    if l == 0 {
        return Err("has no rows".into());
    }
    let row = |t: usize| place.rows.start + t;
    if let Some(t) = (0..l).find(|&t| c.frame_index[t] != t as i64) {
        return Err(format!("frame_index of row {} is {}, expected {t}", row(t), c.frame_index[t]));
    }
    if let Some(t) = (0..l).find(|&t| c.episode_index[t] != meta.episode_index as i64) {
        return Err(format!("episode_index of row {} is {}, expected {}", row(t), c.episode_index[t], meta.episode_index));
    }
    if let Some(t) = (0..l).find(|&t| c.index[t] != (place.first_index + t) as i64) {
        return Err(format!("index of row {} is {}, expected {} (the frames of a set are numbered in order)", row(t), c.index[t], place.first_index + t));
    }
    if let Some(t) = (0..l).find(|&t| c.done[t] != (t + 1 == l) || (c.truncated[t] && t + 1 != l)) {
        return Err(format!("row {}: next.done / next.truncated may be true on the last row only, and next.done must be", row(t)));
    }
    // Every task refuses a non-finite action and stops on a non-finite state or reward, so no
    // recorded episode holds one; a NaN would also pass every comparison below.
    let frame = |t: usize| format!("row {} (episode {}, frame {t})", row(t), meta.episode_index);
    if let Some(t) = (0..l).find(|&t| !c.rewards[t].is_finite()) {
        return Err(format!("{}: next.reward is {}, expected a finite number", frame(t), c.rewards[t]));
    }
    for (name, values, width) in [("observation.state", &c.obs, obs), ("next.observation.state", &c.next_obs, obs), ("action", &c.actions, act)] {
        if let Some(k) = values.iter().position(|v| !v.is_finite()) {
            return Err(format!("{}: {name} element {} is {}, expected a finite number", frame(k / width), k % width, values[k]));
        }
    }
    // The timestamps are frame · control period (f32): a set whose fps the data contradicts.
    if let Some(t) = (0..l).find(|&t| {
        let expected = t as f64 * place.period;
        !close(c.timestamp[t] as f64, expected, 1e-6 * expected + 1e-3 * place.period)
    }) {
        return Err(format!(
            "{}: timestamp is {} s, expected {} (frame {t} at readerlab.control_period {} s, meta/info.json)",
            frame(t),
            c.timestamp[t],
            timestamp(t, place.period),
            place.period
        ));
    }
    // The next observation of each row is the observation of the row after it.
    if let Some(t) = (0..l - 1).find(|&t| c.next_obs[t * obs..(t + 1) * obs] != c.obs[(t + 1) * obs..(t + 2) * obs]) {
        return Err(format!("row {}: next.observation.state differs from row {}'s observation.state", row(t), row(t + 1)));
    }
    // The metadata's summary must be the data's (an edited row would misreport a set).
    let total: f64 = c.rewards.iter().sum();
    if !close(total, meta.episode_return, 1e-9 * total.abs().max(1.0)) || !meta.episode_return.is_finite() {
        return Err(format!("the rewards of episode {} sum to {total}, but {name} says the episode returned {}", meta.episode_index, meta.episode_return));
    }
    let truncated = c.truncated[l - 1];
    if meta.truncated != truncated || !(truncated || meta.terminated) {
        return Err(format!(
            "the last row of episode {} says {}, but {name} says terminated = {} and truncated = {}",
            meta.episode_index,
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

/// `a` and `b` within `tolerance`; never when either is NaN (a `>` test would let NaN through).
pub(crate) fn close(a: f64, b: f64, tolerance: f64) -> bool {
    (a - b).abs() <= tolerance
}

pub(crate) fn column<'a, T: Array + 'static>(batch: &'a RecordBatch, name: &str, expected: &str) -> Result<&'a T, String> {
    let array = batch.column_by_name(name).ok_or_else(|| format!("missing column `{name}`"))?;
    if array.null_count() > 0 {
        return Err(format!("column `{name}` has missing values"));
    }
    array.as_any().downcast_ref::<T>().ok_or_else(|| format!("column `{name}` is {}, expected {expected}", array.data_type()))
}

fn read_list(batch: &RecordBatch, name: &str, width: usize, out: &mut Vec<f32>) -> Result<(), String> {
    let expected = if width == 1 { "float32 (or a list of one float32, as v2.1 sets have it)".to_string() } else { format!("a list of {width} float32") };
    let array = batch.column_by_name(name).ok_or_else(|| format!("missing column `{name}`"))?;
    if width == 1 && array.data_type() == &DataType::Float32 {
        out.extend(column::<Float32Array>(batch, name, &expected)?.values().iter());
        return Ok(());
    }
    if array.null_count() > 0 {
        return Err(format!("column `{name}` has missing values"));
    }
    // A fixed-size list, as written, or a list (as the parquet schema alone describes one).
    let (values, start) = match array.data_type() {
        DataType::FixedSizeList(_, n) if *n as usize == width => (array.as_fixed_size_list().values(), 0),
        DataType::FixedSizeList(_, n) => return Err(format!("column `{name}` has {n} elements per row, expected {width} (meta/info.json)")),
        DataType::List(_) => {
            let list = array.as_list::<i32>();
            if let Some(row) = (0..list.len()).find(|&i| list.value_length(i) as usize != width) {
                return Err(format!("column `{name}` has {} elements in row {row}, expected {width} (meta/info.json)", list.value_length(row)));
            }
            (list.values(), list.value_offsets().first().map_or(0, |&o| o as usize))
        }
        other => return Err(format!("column `{name}` is {other}, expected {expected}")),
    };
    let values = values.as_any().downcast_ref::<Float32Array>().ok_or_else(|| format!("column `{name}` is {}, expected {expected}", array.data_type()))?;
    let n = array.len() * width;
    if values.len() < start + n {
        return Err(format!("column `{name}` has fewer values than its rows need"));
    }
    let values = values.slice(start, n);
    if values.null_count() > 0 {
        return Err(format!("column `{name}` has missing values"));
    }
    out.extend_from_slice(values.values());
    Ok(())
}
