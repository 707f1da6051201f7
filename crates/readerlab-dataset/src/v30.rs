//! The v3.0 metadata files: `meta/episodes/chunk-*/file-*.parquet` (one row per episode) and
//! `meta/tasks.parquet` (docs/notes/lerobot-v3.0-format.md, sections 3 and 4).

use std::path::Path;
use std::sync::Arc;

use arrow_array::builder::{BooleanBuilder, Float64Builder, Int64Builder, ListBuilder, StringBuilder};
use arrow_array::cast::AsArray;
use arrow_array::{Array, ArrayRef, BooleanArray, Float64Array, Int64Array, ListArray, RecordBatch, StringArray, UInt64Array};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::{ArrowWriter, ProjectionMask};
use parquet::basic::Compression;
use parquet::file::properties::WriterProperties;
use serde_json::json;

use crate::EpisodeMeta;
use crate::data::{FEATURES, UNREADABLE, column, guarded, open_parquet};
use crate::stats::{FeatureStats, Kind, STATS, kind};

/// One episode's row of the episode metadata.
pub(crate) struct Row<'a> {
    pub meta: &'a EpisodeMeta,
    /// The data file that holds its frames, (chunk, file).
    pub data: (usize, usize),
    /// `index` of its first frame.
    pub from: usize,
    /// The metadata file this row is in.
    pub at: (usize, usize),
    pub stats: &'a [FeatureStats],
}

/// An episode as its metadata row describes it.
pub(crate) struct ReadRow {
    pub meta: EpisodeMeta,
    pub data: (usize, usize),
    pub from: usize,
    pub to: usize,
}

fn properties() -> WriterProperties {
    WriterProperties::builder().set_compression(Compression::SNAPPY).set_created_by(format!("readerlab {}", env!("CARGO_PKG_VERSION"))).build()
}

fn encode(batch: &RecordBatch) -> Result<Vec<u8>, String> {
    let mut bytes = Vec::new();
    let mut writer = ArrowWriter::try_new(&mut bytes, batch.schema(), Some(properties())).map_err(|e| e.to_string())?;
    writer.write(batch).map_err(|e| e.to_string())?;
    writer.close().map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// A metadata file of `rows`: LeRobot's columns in its order (`episode_index`, `tasks`,
/// `length`, `data/*`, `dataset_from_index`, `dataset_to_index`, `stats/*`, `meta/episodes/*`),
/// then readerlab's.
pub(crate) fn encode_episodes(rows: &[Row]) -> Result<Vec<u8>, String> {
    let int = |f: &dyn Fn(&Row) -> usize| -> ArrayRef { Arc::new(Int64Array::from(rows.iter().map(|r| f(r) as i64).collect::<Vec<_>>())) };
    let mut fields = Vec::new();
    let mut columns: Vec<ArrayRef> = Vec::new();
    let mut push = |name: String, array: ArrayRef| {
        fields.push(Field::new(name, array.data_type().clone(), true));
        columns.push(array);
    };
    push("episode_index".into(), int(&|r| r.meta.episode_index));
    let mut tasks = ListBuilder::new(StringBuilder::new());
    for r in rows {
        for task in &r.meta.tasks {
            tasks.values().append_value(task);
        }
        tasks.append(true);
    }
    push("tasks".into(), Arc::new(tasks.finish()));
    push("length".into(), int(&|r| r.meta.length));
    push("data/chunk_index".into(), int(&|r| r.data.0));
    push("data/file_index".into(), int(&|r| r.data.1));
    push("dataset_from_index".into(), int(&|r| r.from));
    push("dataset_to_index".into(), int(&|r| r.from + r.meta.length));
    for (f, &(name, dtype)) in FEATURES.iter().enumerate() {
        for (s, stat) in STATS.iter().enumerate() {
            let values = |r: &Row| -> Vec<f64> {
                let st = &r.stats[f];
                match s {
                    0 => st.min.clone(),
                    1 => st.max.clone(),
                    2 => st.mean.clone(),
                    3 => st.std.clone(),
                    4 => vec![st.count as f64],
                    q => st.quantiles[q - 5].clone(),
                }
            };
            // min and max keep the feature's dtype, count is an int64; the rest are float64.
            let kind = match s {
                0 | 1 => kind(dtype),
                4 => Kind::Int,
                _ => Kind::Float,
            };
            push(format!("stats/{name}/{stat}"), list(rows.iter().map(values), kind));
        }
    }
    push("meta/episodes/chunk_index".into(), int(&|r| r.at.0));
    push("meta/episodes/file_index".into(), int(&|r| r.at.1));
    push("return".into(), Arc::new(Float64Array::from(rows.iter().map(|r| r.meta.episode_return).collect::<Vec<_>>())));
    push("success".into(), Arc::new(BooleanArray::from(rows.iter().map(|r| r.meta.success).collect::<Vec<_>>())));
    push("stage".into(), int(&|r| r.meta.stage as usize));
    push("terminated".into(), Arc::new(BooleanArray::from(rows.iter().map(|r| r.meta.terminated).collect::<Vec<_>>())));
    push("truncated".into(), Arc::new(BooleanArray::from(rows.iter().map(|r| r.meta.truncated).collect::<Vec<_>>())));
    push("seed".into(), Arc::new(UInt64Array::from(rows.iter().map(|r| r.meta.seed).collect::<Vec<_>>())));
    let batch = RecordBatch::try_new(Arc::new(Schema::new(fields)), columns).map_err(|e| e.to_string())?;
    encode(&batch)
}

fn list(rows: impl Iterator<Item = Vec<f64>>, kind: Kind) -> ArrayRef {
    match kind {
        Kind::Float => {
            let mut b = ListBuilder::new(Float64Builder::new());
            for values in rows {
                b.values().append_slice(&values);
                b.append(true);
            }
            Arc::new(b.finish())
        }
        Kind::Int => {
            let mut b = ListBuilder::new(Int64Builder::new());
            for values in rows {
                b.values().append_values(&values.iter().map(|&v| v as i64).collect::<Vec<_>>(), &vec![true; values.len()]);
                b.append(true);
            }
            Arc::new(b.finish())
        }
        Kind::Bool => {
            let mut b = ListBuilder::new(BooleanBuilder::new());
            for values in rows {
                for v in values {
                    b.values().append_value(v != 0.0);
                }
                b.append(true);
            }
            Arc::new(b.finish())
        }
    }
}

/// Columns the reader needs of a metadata file (the statistics are not read).
const NEEDED: [&str; 13] = [
    "episode_index",
    "tasks",
    "length",
    "data/chunk_index",
    "data/file_index",
    "dataset_from_index",
    "dataset_to_index",
    "return",
    "success",
    "stage",
    "terminated",
    "truncated",
    "seed",
];

/// The rows of one metadata file, checked for types and ranges (the order of the episodes is
/// checked by the caller, which sees every file).
pub(crate) fn read_episodes(path: &Path) -> Result<Vec<ReadRow>, String> {
    guarded(|| read_episodes_unguarded(path))
}

fn read_episodes_unguarded(path: &Path) -> Result<Vec<ReadRow>, String> {
    let builder = open_parquet(path)?;
    let mut roots = Vec::new();
    for name in NEEDED {
        roots.push(builder.schema().index_of(name).map_err(|_| format!("missing column `{name}`"))?);
    }
    let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
    let reader = builder.with_projection(mask).build().map_err(|e| format!("{UNREADABLE}: {e}"))?;
    let mut rows = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| format!("{UNREADABLE}: {e}"))?;
        let ints = |name: &str| -> Result<Vec<usize>, String> {
            let values = column::<Int64Array>(&batch, name, "int64")?;
            values
                .values()
                .iter()
                .enumerate()
                .map(|(i, &v)| usize::try_from(v).map_err(|_| format!("column `{name}`: row {} is {v}, expected a count or an index", rows.len() + i)))
                .collect()
        };
        let (episode, length, chunk, file, from, to, stage) = (
            ints("episode_index")?,
            ints("length")?,
            ints("data/chunk_index")?,
            ints("data/file_index")?,
            ints("dataset_from_index")?,
            ints("dataset_to_index")?,
            ints("stage")?,
        );
        let returns = column::<Float64Array>(&batch, "return", "float64")?;
        let flags = |name: &str| column::<BooleanArray>(&batch, name, "bool");
        let (success, terminated, truncated) = (flags("success")?, flags("terminated")?, flags("truncated")?);
        let seeds = batch.column_by_name("seed").ok_or("missing column `seed`")?;
        let seeds = seeds.as_any().downcast_ref::<UInt64Array>().ok_or_else(|| format!("column `seed` is {}, expected uint64", seeds.data_type()))?;
        let tasks = column::<ListArray>(&batch, "tasks", "list<string>")?;
        for i in 0..batch.num_rows() {
            let names = tasks.value(i);
            let names =
                names.as_any().downcast_ref::<StringArray>().ok_or_else(|| format!("column `tasks` is {}, expected list<string>", tasks.data_type()))?;
            let stage = u32::try_from(stage[i]).map_err(|_| format!("column `stage`: row {} is {}, more stages than a task has", rows.len(), stage[i]))?;
            rows.push(ReadRow {
                meta: EpisodeMeta {
                    episode_index: episode[i],
                    tasks: names.iter().map(|t| t.unwrap_or_default().to_string()).collect(),
                    length: length[i],
                    episode_return: returns.value(i),
                    success: success.value(i),
                    stage,
                    terminated: terminated.value(i),
                    truncated: truncated.value(i),
                    seed: seeds.is_valid(i).then(|| seeds.value(i)),
                },
                data: (chunk[i], file[i]),
                from: from[i],
                to: to[i],
            });
        }
    }
    Ok(rows)
}

/// `meta/tasks.parquet`: `task_index` and the task string as the pandas index (LeRobot reads the
/// file with `pd.read_parquet` and looks tasks up in its index, so the pandas metadata is
/// needed, and its rows are in `task_index` order).
pub(crate) fn encode_tasks(tasks: &[String]) -> Result<Vec<u8>, String> {
    // The smallest pandas metadata that `pd.read_parquet` accepts (the note, section 4). Its
    // `pandas_version` says which conventions the rest follows; 2.2.3's are those of pandas 2 and 3.
    let pandas = json!({
        "index_columns": ["task"],
        "column_indexes": [],
        "columns": [
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64", "metadata": null},
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": null},
        ],
        "pandas_version": "2.2.3",
    });
    let schema = Schema::new(vec![Field::new("task_index", DataType::Int64, true), Field::new("task", DataType::Utf8, true)])
        .with_metadata([("pandas".to_string(), pandas.to_string())].into());
    let columns: Vec<ArrayRef> = vec![Arc::new(Int64Array::from((0..tasks.len() as i64).collect::<Vec<_>>())), Arc::new(StringArray::from(tasks.to_vec()))];
    encode(&RecordBatch::try_new(Arc::new(schema), columns).map_err(|e| e.to_string())?)
}

/// The tasks by `task_index`: the column the pandas metadata names as the index (pandas itself
/// writes `__index_level_0__`), else `task`.
pub(crate) fn read_tasks(path: &Path) -> Result<Vec<String>, String> {
    guarded(|| read_tasks_unguarded(path))
}

fn read_tasks_unguarded(path: &Path) -> Result<Vec<String>, String> {
    let builder = open_parquet(path)?;
    let pandas = builder.metadata().file_metadata().key_value_metadata().and_then(|kv| kv.iter().find(|kv| kv.key == "pandas")).and_then(|kv| kv.value.clone());
    let index = pandas.and_then(|m| serde_json::from_str::<serde_json::Value>(&m).ok());
    let index = index.as_ref().and_then(|m| m["index_columns"][0].as_str()).unwrap_or("task").to_string();
    let reader = builder.build().map_err(|e| format!("{UNREADABLE}: {e}"))?;
    let mut tasks = Vec::new();
    for batch in reader {
        let batch = batch.map_err(|e| format!("{UNREADABLE}: {e}"))?;
        let order = column::<Int64Array>(&batch, "task_index", "int64")?;
        let names = batch.column_by_name(&index).ok_or_else(|| format!("missing the task column `{index}` (the pandas index)"))?;
        let names: Vec<Option<&str>> = match names.data_type() {
            DataType::Utf8 => names.as_string::<i32>().iter().collect(),
            DataType::LargeUtf8 => names.as_string::<i64>().iter().collect(),
            other => return Err(format!("column `{index}` is {other}, expected string")),
        };
        for (i, name) in names.into_iter().enumerate() {
            if order.value(i) != tasks.len() as i64 {
                return Err(format!("row {} has task_index {}, expected {} (rows in task_index order)", tasks.len(), order.value(i), tasks.len()));
            }
            tasks.push(name.ok_or_else(|| format!("row {}: the task is missing", tasks.len()))?.to_string());
        }
    }
    Ok(tasks)
}
