//! Demonstration sets on disk: exact round trips, the LeRobot v3.0 metadata, files rolling over,
//! atomic appends and interrupted commits, damaged files named in errors, feature checks against
//! the task, merges, v2.1 sets read and converted, and a pyarrow reader.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, RecordBatch};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use readerlab_dataset::{self as dataset, Dataset, DatasetWriter, FileLimits, Header};
use readerlab_demos::{DemoError, record_set, task_and_demonstrations};
use readerlab_scenario::{DemoSource, DemosConfig, TaskConfig};
use readerlab_tasks::Trajectory;

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("readerlab-dataset-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn task(kind: &str) -> TaskConfig {
    TaskConfig::default_for(kind).unwrap()
}

fn header(config: &TaskConfig, source: &str) -> Header {
    let spec = readerlab_tasks::build(config).unwrap().spec().clone();
    Header { spec, scenario: format!("[task]\nkind = \"{}\"\n", config.kind()), source: source.into(), seed: 1_000_000, description: "test task".into() }
}

fn set(config: &TaskConfig, source: DemoSource, count: u32) -> Vec<Trajectory> {
    record_set(config, &DemosConfig { source, count, ..DemosConfig::default() }).unwrap()
}

fn write(dir: &Path, config: &TaskConfig, episodes: &[Trajectory]) {
    let seeds: Vec<Option<u64>> = (0..episodes.len() as u64).map(|i| Some(1_000_000 + i)).collect();
    dataset::write_set(dir, &header(config, "scripted"), episodes, &seeds).unwrap();
}

#[test]
fn a_written_set_reads_back_bit_for_bit() {
    for (kind, source) in
        [("sequential-reach", DemoSource::Scripted), ("po-mountain-car-continuous", DemoSource::Suboptimal), ("mountain-car-continuous", DemoSource::Scripted)]
    {
        let config = task(kind);
        let episodes = set(&config, source, 5);
        let dir = temp_dir(&format!("roundtrip-{kind}"));
        write(&dir, &config, &episodes);
        let read = Dataset::open(&dir).unwrap();
        assert_eq!(read.len(), 5);
        assert_eq!(read.trajectories(None).unwrap(), episodes, "{kind}");
        assert_eq!(read.trajectories(Some(2)).unwrap(), episodes[..2]);
        for (meta, t) in read.episodes.iter().zip(&episodes) {
            assert_eq!((meta.length, meta.success, meta.terminated, meta.truncated), (t.len(), t.success(), t.terminated, t.truncated));
        }
    }
}

#[test]
fn info_json_has_the_lerobot_keys_and_the_task() {
    let config = task("sequential-reach");
    let episodes = set(&config, DemoSource::Scripted, 3);
    let dir = temp_dir("info");
    write(&dir, &config, &episodes);
    let text = std::fs::read_to_string(dir.join("meta/info.json")).unwrap();
    let info: serde_json::Value = serde_json::from_str(&text).unwrap();
    assert_eq!(info["codebase_version"], "v3.0");
    assert_eq!(info["total_episodes"], 3);
    assert_eq!(info["total_frames"], episodes.iter().map(|t| t.len()).sum::<usize>());
    assert_eq!(info["total_tasks"], 1);
    assert_eq!(info["chunks_size"], 1000);
    // Whole numbers as JSON integers, as LeRobot writes them.
    assert_eq!(info["fps"], serde_json::json!(10));
    assert_eq!(info["data_files_size_in_mb"], serde_json::json!(100));
    assert_eq!(info["video_files_size_in_mb"], serde_json::json!(200));
    assert!(info["video_path"].is_null() && info.get("video_path").is_some());
    assert!(info.get("total_chunks").is_none() && info.get("total_videos").is_none(), "v3.0 has neither");
    assert_eq!(info["splits"]["train"], "0:3");
    assert_eq!(info["data_path"], "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet");
    // LeRobot's key order, then ours.
    let keys = [
        "codebase_version",
        "robot_type",
        "total_episodes",
        "total_frames",
        "total_tasks",
        "chunks_size",
        "data_files_size_in_mb",
        "video_files_size_in_mb",
        "fps",
        "splits",
        "data_path",
        "video_path",
        "features",
        "readerlab",
    ];
    let positions: Vec<usize> = keys.iter().map(|k| text.find(&format!("\n  \"{k}\"")).unwrap()).collect();
    assert!(positions.windows(2).all(|w| w[0] < w[1]), "{positions:?}");
    // Features in the order of the data columns.
    let names: Vec<&str> = info["features"].as_object().unwrap().keys().map(String::as_str).collect();
    let features_at: Vec<usize> = [
        "observation.state",
        "action",
        "next.reward",
        "next.done",
        "next.truncated",
        "next.observation.state",
        "timestamp",
        "frame_index",
        "episode_index",
        "index",
        "task_index",
    ]
    .iter()
    .map(|f| text.find(&format!("\"{f}\": {{")).unwrap())
    .collect();
    assert_eq!(names.len(), 11);
    assert!(features_at.windows(2).all(|w| w[0] < w[1]));
    assert_eq!(info["features"]["observation.state"]["shape"], serde_json::json!([12]));
    assert_eq!(info["features"]["observation.state"]["names"][0], "red_proximity");
    assert_eq!(info["features"]["action"]["names"], serde_json::json!(["left_wheel", "right_wheel"]));
    assert_eq!(info["features"]["next.reward"]["dtype"], "float64");
    assert!(info["features"]["timestamp"]["names"].is_null());
    assert_eq!(info["readerlab"]["task"], "sequential-reach");
    assert_eq!(info["readerlab"]["format_version"], 2);
    assert_eq!(info["readerlab"]["seed"], 1_000_000);
    assert_eq!(info["readerlab"]["crate_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(info["readerlab"]["control_period"], 0.1);
    assert!(info["readerlab"]["scenario"].as_str().unwrap().contains("sequential-reach"));

    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.layout(), "v3.0");
    assert_eq!(read.tasks, ["test task"]);
    assert_eq!(read.episodes[2].episode_index, 2);
    assert_eq!(read.episodes[2].length, episodes[2].len());
    assert_eq!(read.episodes[2].tasks, ["test task"]);
    assert_eq!(read.episodes[1].seed, Some(1_000_001));

    // The episode rows: LeRobot's columns, its statistics, ours.
    let rows = read_parquet(&dir.join("meta/episodes/chunk-000/file-000.parquet"));
    let schema = rows.schema();
    for column in [
        "episode_index",
        "tasks",
        "length",
        "data/chunk_index",
        "data/file_index",
        "dataset_from_index",
        "dataset_to_index",
        "meta/episodes/chunk_index",
        "meta/episodes/file_index",
        "return",
        "success",
        "stage",
        "terminated",
        "truncated",
        "seed",
    ] {
        assert!(schema.field_with_name(column).is_ok(), "{column}");
    }
    for feature in names {
        for stat in ["min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99"] {
            assert!(schema.field_with_name(&format!("stats/{feature}/{stat}")).is_ok(), "stats/{feature}/{stat}");
        }
    }
    let ints = |name: &str| rows.column_by_name(name).unwrap().as_any().downcast_ref::<arrow_array::Int64Array>().unwrap().values().to_vec();
    let lengths: Vec<i64> = episodes.iter().map(|t| t.len() as i64).collect();
    assert_eq!(ints("length"), lengths);
    assert_eq!(ints("dataset_from_index"), [0, lengths[0], lengths[0] + lengths[1]]);
    assert_eq!(ints("dataset_to_index"), [lengths[0], lengths[0] + lengths[1], lengths.iter().sum()]);

    // meta/stats.json over the whole set.
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta/stats.json")).unwrap()).unwrap();
    let frames = lengths.iter().sum::<i64>();
    assert_eq!(stats["action"]["count"], serde_json::json!([frames]));
    assert_eq!(stats["observation.state"]["mean"].as_array().unwrap().len(), 12);
    let max_reward = episodes.iter().flat_map(|t| t.rewards.iter().copied()).fold(f64::MIN, f64::max);
    assert_eq!(stats["next.reward"]["max"][0].as_f64().unwrap(), max_reward);
    assert_eq!(stats["next.done"]["min"], serde_json::json!([false]));
    assert_eq!(stats["next.done"]["max"], serde_json::json!([true]));
    assert_eq!(stats["index"]["max"], serde_json::json!([frames - 1]));
    let mean_reward = episodes.iter().flat_map(|t| t.rewards.iter().copied()).sum::<f64>() / frames as f64;
    assert!((stats["next.reward"]["mean"][0].as_f64().unwrap() - mean_reward).abs() < 1e-12);
    assert_eq!(stats.as_object().unwrap().len(), 11);
}

#[test]
fn sets_are_byte_for_byte_reproducible_and_recording_equals_a_bulk_write() {
    let config = task("po-mountain-car-continuous");
    let episodes = set(&config, DemoSource::Scripted, 3);
    let (a, b, c) = (temp_dir("bytes-a"), temp_dir("bytes-b"), temp_dir("bytes-c"));
    write(&a, &config, &episodes);
    write(&b, &config, &episodes);
    // The same episodes committed one at a time, as `demos record` does.
    let mut writer = DatasetWriter::create(&c, &header(&config, "scripted")).unwrap();
    for (i, t) in episodes.iter().enumerate() {
        writer.append(t, Some(1_000_000 + i as u64)).unwrap();
    }
    for file in FILES {
        let bytes = std::fs::read(a.join(file)).unwrap();
        assert_eq!(bytes, std::fs::read(b.join(file)).unwrap(), "{file}");
        assert_eq!(bytes, std::fs::read(c.join(file)).unwrap(), "{file}: recorded one by one");
    }
    // One row group per episode.
    let file = std::fs::File::open(a.join("data/chunk-000/file-000.parquet")).unwrap();
    let builder = ParquetRecordBatchReaderBuilder::try_new(file).unwrap();
    let groups: Vec<i64> = builder.metadata().row_groups().iter().map(|g| g.num_rows()).collect();
    assert_eq!(groups, episodes.iter().map(|t| t.len() as i64).collect::<Vec<_>>());
}

const FILES: [&str; 5] =
    ["meta/info.json", "meta/stats.json", "meta/tasks.parquet", "meta/episodes/chunk-000/file-000.parquet", "data/chunk-000/file-000.parquet"];

/// A (small) parquet file as one batch.
fn read_parquet(path: &Path) -> RecordBatch {
    let reader = ParquetRecordBatchReaderBuilder::try_new(std::fs::File::open(path).unwrap()).unwrap().with_batch_size(1 << 20).build().unwrap();
    let batches: Vec<RecordBatch> = reader.map(Result::unwrap).collect();
    assert_eq!(batches.len(), 1, "a test file is read in one batch");
    batches[0].clone()
}

fn write_parquet(path: &Path, batch: &RecordBatch) {
    let mut bytes = Vec::new();
    let mut writer = ArrowWriter::try_new(&mut bytes, batch.schema(), None).unwrap();
    writer.write(batch).unwrap();
    writer.close().unwrap();
    std::fs::write(path, bytes).unwrap();
}

/// Rewrite a parquet file with `column` replaced, as another tool editing the set would.
fn edit_column(path: &Path, column: &str, values: ArrayRef) {
    let batch = read_parquet(path);
    let schema = batch.schema();
    let index = schema.index_of(column).unwrap();
    let mut columns = batch.columns().to_vec();
    columns[index] = values;
    let fields: Vec<arrow_schema::Field> =
        schema.fields().iter().enumerate().map(|(i, f)| f.as_ref().clone().with_data_type(columns[i].data_type().clone())).collect();
    write_parquet(path, &RecordBatch::try_new(Arc::new(arrow_schema::Schema::new(fields)), columns).unwrap());
}

#[test]
fn files_roll_over_at_the_size_limit_into_chunks() {
    let config = task("po-mountain-car-continuous");
    let episodes = set(&config, DemoSource::Scripted, 5);
    let dir = temp_dir("roll");
    // A limit below one episode: every episode a file of its own, two files per chunk folder.
    let limits = FileLimits { chunks_size: 2, data_files_size_in_mb: 0.001 };
    let mut writer = DatasetWriter::create_with(&dir, &header(&config, "scripted"), limits).unwrap();
    writer.extend(episodes.iter().map(|t| (t, None))).unwrap();
    let expected = ["chunk-000/file-000", "chunk-000/file-001", "chunk-001/file-000", "chunk-001/file-001", "chunk-002/file-000"];
    for name in expected {
        assert!(dir.join(format!("data/{name}.parquet")).is_file(), "data/{name}");
        assert!(dir.join(format!("meta/episodes/{name}.parquet")).is_file(), "meta/episodes/{name}");
    }
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.trajectories(None).unwrap(), episodes);
    let info: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta/info.json")).unwrap()).unwrap();
    assert_eq!((info["chunks_size"].clone(), info["data_files_size_in_mb"].clone()), (serde_json::json!(2), serde_json::json!(0.001)));
    // A later session goes on with the set's own limits.
    let mut again = DatasetWriter::append_to(&dir).unwrap();
    again.append(&episodes[0], Some(9)).unwrap();
    assert!(dir.join("data/chunk-002/file-001.parquet").is_file());
    assert_eq!(Dataset::open(&dir).unwrap().episode(5).unwrap(), episodes[0]);

    // A limit of a few episodes: files of several, each ending before the limit.
    let dir = temp_dir("roll-some");
    let bytes: usize = episodes[..2].iter().map(|t| t.len() * (4 * 3 + 8 + 2 + 4 + 32)).sum();
    let limits = FileLimits { chunks_size: 1000, data_files_size_in_mb: (bytes + 1) as f64 / 1024.0 / 1024.0 };
    let mut writer = DatasetWriter::create_with(&dir, &header(&config, "scripted"), limits).unwrap();
    writer.extend(episodes.iter().map(|t| (t, None))).unwrap();
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.trajectories(None).unwrap(), episodes);
    let first = read_parquet(&dir.join("data/chunk-000/file-000.parquet"));
    assert_eq!(first.num_rows(), episodes[0].len() + episodes[1].len());
    assert!(dir.join("data/chunk-000/file-001.parquet").is_file());
}

#[test]
fn each_append_is_a_readable_set_and_an_unfinished_commit_is_ignored_then_cleaned_up() {
    let config = task("po-mountain-car-continuous");
    let episodes = set(&config, DemoSource::Scripted, 3);
    let dir = temp_dir("append");
    let mut writer = DatasetWriter::create(&dir, &header(&config, "keyboard")).unwrap();
    assert_eq!(Dataset::open(&dir).unwrap().len(), 0, "a new set is readable and empty");
    for (i, t) in episodes.iter().enumerate() {
        writer.append(t, Some(i as u64)).unwrap();
        let read = Dataset::open(&dir).unwrap();
        assert_eq!(read.trajectories(None).unwrap(), episodes[..=i]);
    }
    // A recording killed after writing an episode's frames and its metadata row but before
    // info.json: the set is still the committed three episodes.
    let info = std::fs::read(dir.join("meta/info.json")).unwrap();
    writer.append(&episodes[0], None).unwrap();
    std::fs::write(dir.join("meta/info.json"), info).unwrap();
    // And a stray file of an interrupted bulk write, beyond the committed ones.
    std::fs::create_dir_all(dir.join("data/chunk-001")).unwrap();
    std::fs::copy(dir.join("data/chunk-000/file-000.parquet"), dir.join("data/chunk-001/file-000.parquet")).unwrap();
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.len(), 3);
    assert_eq!(read_parquet(&dir.join("meta/episodes/chunk-000/file-000.parquet")).num_rows(), 4, "the uncommitted row is there, unread");
    // Appending again (a later session) continues after the committed episodes and leaves
    // nothing of the interrupted commit.
    let mut again = DatasetWriter::append_to(&dir).unwrap();
    again.append(&episodes[1], Some(7)).unwrap();
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.len(), 4);
    assert_eq!(read.episode(3).unwrap(), episodes[1]);
    assert_eq!(read.episodes[3].seed, Some(7));
    assert_eq!(read.trajectories(Some(3)).unwrap(), episodes);
    assert_eq!(read_parquet(&dir.join("meta/episodes/chunk-000/file-000.parquet")).num_rows(), 4);
    assert_eq!(read_parquet(&dir.join("data/chunk-000/file-000.parquet")).num_rows(), episodes.iter().map(|t| t.len()).sum::<usize>() + episodes[1].len());
    assert!(!dir.join("data/chunk-001/file-000.parquet").exists(), "the stray file is removed");
    assert!(DatasetWriter::create(&dir, &header(&config, "keyboard")).is_err(), "an existing set is never overwritten");
}

#[test]
fn a_damaged_data_file_is_named() {
    let config = task("sequential-reach");
    let episodes = set(&config, DemoSource::Scripted, 3);
    let dir = temp_dir("damaged");
    // One file per episode, to damage one of them.
    let limits = FileLimits { chunks_size: 1000, data_files_size_in_mb: 0.001 };
    DatasetWriter::create_with(&dir, &header(&config, "scripted"), limits).unwrap().extend(episodes.iter().map(|t| (t, None))).unwrap();
    let file = dir.join("data/chunk-000/file-001.parquet");
    let bytes = std::fs::read(&file).unwrap();
    let set = Dataset::open(&dir).unwrap();
    assert!(set.episode(0).is_ok());
    for damaged in [bytes[..bytes.len() / 2].to_vec(), vec![b'x'; bytes.len()], Vec::new()] {
        std::fs::write(&file, &damaged).unwrap();
        let message = set.episode(1).unwrap_err().to_string();
        assert!(message.contains("data/chunk-000/file-001.parquet") && message.contains("parquet"), "{message}");
        assert!(!message.contains('\n'), "{message}");
    }
    std::fs::remove_file(&file).unwrap();
    let message = set.trajectories(None).unwrap_err().to_string();
    assert!(message.contains("file-001.parquet") && message.contains("cannot open"), "{message}");
    // A file of another episode: its rows say which episode they are.
    std::fs::copy(dir.join("data/chunk-000/file-002.parquet"), &file).unwrap();
    let message = set.episode(1).unwrap_err().to_string();
    assert!(message.contains("file-001.parquet"), "{message}");
    // Frames cut short: the metadata places the episode beyond the file's rows.
    let whole = temp_dir("damaged-whole");
    write(&whole, &config, &episodes);
    let data = whole.join("data/chunk-000/file-000.parquet");
    write_parquet(&data, &read_parquet(&data).slice(0, episodes[0].len() + 3));
    let set = Dataset::open(&whole).unwrap();
    assert!(set.episode(0).is_ok());
    let message = set.episode(1).unwrap_err().to_string();
    assert!(message.contains("file-000.parquet") && message.contains("places episode 1"), "{message}");
}

#[test]
fn damaged_metadata_is_named() {
    let config = task("po-mountain-car-continuous");
    let dir = temp_dir("meta");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    let episodes = dir.join("meta/episodes/chunk-000/file-000.parquet");
    let bytes = std::fs::read(&episodes).unwrap();
    std::fs::write(&episodes, &bytes[..bytes.len() - 7]).unwrap();
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("meta/episodes/chunk-000/file-000.parquet") && message.contains("corrupt or truncated"), "{message}");
    std::fs::remove_file(&episodes).unwrap();
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("meta/episodes") && message.contains("has 0 episodes, but meta/info.json counts 2"), "{message}");
    std::fs::write(dir.join("meta/tasks.parquet"), b"nothing").unwrap();
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("tasks.parquet"), "{message}");
    std::fs::write(dir.join("meta/info.json"), "{").unwrap();
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("info.json"), "{message}");
    let message = Dataset::open(&dir.join("nothing")).unwrap_err().to_string();
    assert!(message.contains("nothing") && message.contains("no such demonstration set"), "{message}");
    // v2.1's JSON lines.
    let old = temp_dir("meta-v21");
    copy_dir(&fixture(), &old);
    std::fs::write(old.join("meta/episodes.jsonl"), "{\"episode_index\": 0}\n").unwrap();
    let message = Dataset::open(&old).unwrap_err().to_string();
    assert!(message.contains("episodes.jsonl") && message.contains("line 1"), "{message}");
    // Another layout version.
    let other = temp_dir("meta-v4");
    copy_dir(&fixture(), &other);
    let info = std::fs::read_to_string(other.join("meta/info.json")).unwrap().replace("\"v2.1\"", "\"v4.0\"");
    std::fs::write(other.join("meta/info.json"), info).unwrap();
    let message = Dataset::open(&other).unwrap_err().to_string();
    assert!(message.contains("codebase_version is `v4.0`") && message.contains("v3.0 and v2.1"), "{message}");
}

/// Counts in the metadata are claims checked against what is on disk, never allocation sizes
/// (`total_episodes = 10^15` allocated 72 PB and aborted; 2^64 - 1 overflowed the capacity).
#[test]
fn absurd_counts_in_the_metadata_are_errors() {
    let config = task("po-mountain-car-continuous");
    let dir = temp_dir("counts");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    let info_path = dir.join("meta/info.json");
    let info = std::fs::read_to_string(&info_path).unwrap();
    for count in [1_000_000_000_000_000u64, u64::MAX] {
        let mut edited: serde_json::Value = serde_json::from_str(&info).unwrap();
        edited["total_episodes"] = serde_json::json!(count);
        std::fs::write(&info_path, edited.to_string()).unwrap();
        let message = Dataset::open(&dir).unwrap_err().to_string();
        assert!(message.contains("meta/episodes") && message.contains(&count.to_string()), "{message}");
        let mut edited: serde_json::Value = serde_json::from_str(&info).unwrap();
        edited["total_frames"] = serde_json::json!(count);
        std::fs::write(&info_path, edited.to_string()).unwrap();
        let message = Dataset::open(&dir).unwrap_err().to_string();
        assert!(message.contains("total_frames"), "{message}");
    }
    std::fs::write(&info_path, &info).unwrap();
    // Episode lengths that overflow when summed.
    let meta = dir.join("meta/episodes/chunk-000/file-000.parquet");
    let original = std::fs::read(&meta).unwrap();
    edit_column(&meta, "length", Arc::new(arrow_array::Int64Array::from(vec![i64::MAX, i64::MAX])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("dataset_to_index") || message.contains("total_frames"), "{message}");
    edit_column(&meta, "length", Arc::new(arrow_array::Int64Array::from(vec![-1, 3])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("column `length`") && message.contains("-1"), "{message}");
    std::fs::write(&meta, &original).unwrap();
    Dataset::open(&dir).unwrap();
    // The same in v2.1's JSON lines.
    let old = temp_dir("counts-v21");
    copy_dir(&fixture(), &old);
    let episodes_path = old.join("meta/episodes.jsonl");
    let episodes = std::fs::read_to_string(&episodes_path).unwrap();
    let huge: Vec<String> = episodes
        .lines()
        .map(|line| {
            let mut meta: serde_json::Value = serde_json::from_str(line).unwrap();
            meta["length"] = serde_json::json!(u64::MAX);
            meta.to_string()
        })
        .collect();
    std::fs::write(&episodes_path, huge.join("\n") + "\n").unwrap();
    let message = Dataset::open(&old).unwrap_err().to_string();
    assert!(message.contains("total_frames"), "{message}");
}

/// The metadata's summary of an episode must agree with its frames.
#[test]
fn an_edited_episode_summary_is_noticed() {
    let config = task("po-mountain-car-continuous");
    let dir = temp_dir("summary");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    let set = Dataset::open(&dir).unwrap();
    set.episode(0).unwrap();
    let path = dir.join("meta/episodes/chunk-000/file-000.parquet");
    let original = std::fs::read(&path).unwrap();
    let returns: Vec<f64> = set.episodes.iter().map(|e| e.episode_return).collect();
    edit_column(&path, "return", Arc::new(arrow_array::Float64Array::from(vec![returns[0] + 50.0, returns[1]])));
    let message = Dataset::open(&dir).unwrap().episode(0).unwrap_err().to_string();
    assert!(message.contains("meta/episodes/chunk-000/file-000.parquet") && message.contains("returned"), "{message}");
    std::fs::write(&path, &original).unwrap();
    let truncated: Vec<bool> = set.episodes.iter().map(|e| !e.truncated).collect();
    edit_column(&path, "truncated", Arc::new(arrow_array::BooleanArray::from(truncated)));
    // Refused on opening now (a truncation before the time limit), else on reading the data.
    let message = Dataset::open(&dir).and_then(|set| set.episode(0)).unwrap_err().to_string();
    assert!(message.contains("truncated"), "{message}");
    std::fs::write(&path, &original).unwrap();
    // Where the frames are: an index range that does not follow the episodes before it.
    let from = set.episodes[0].length as i64 + 1;
    edit_column(&path, "dataset_from_index", Arc::new(arrow_array::Int64Array::from(vec![0, from])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("dataset_from_index") && message.contains("episode 1"), "{message}");
    std::fs::write(&path, &original).unwrap();
    edit_column(&path, "episode_index", Arc::new(arrow_array::Int64Array::from(vec![1, 0])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("episode_index"), "{message}");
    std::fs::write(&path, &original).unwrap();
    edit_column(&path, "seed", Arc::new(arrow_array::Int64Array::from(vec![1, 2])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("column `seed` is Int64, expected uint64"), "{message}");
    // And the same in v2.1's JSON lines.
    let old = temp_dir("summary-v21");
    copy_dir(&fixture(), &old);
    let path = old.join("meta/episodes.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let mut edited = first.clone();
    edited["return"] = serde_json::json!(first["return"].as_f64().unwrap() + 50.0);
    let rest: Vec<&str> = text.lines().skip(1).collect();
    std::fs::write(&path, format!("{}\n{}\n", edited, rest.join("\n"))).unwrap();
    let message = Dataset::open(&old).unwrap().episode(0).unwrap_err().to_string();
    assert!(message.contains("episodes.jsonl") && message.contains("returned"), "{message}");
}

fn fixture() -> PathBuf {
    fixture_named("sequential_reach")
}

fn fixture_named(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures/lerobot-v2.1").join(name)
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap().flatten() {
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &to.join(entry.file_name()));
        } else {
            std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
        }
    }
}

/// The v2.1 sets the last v2.1 writer made read as they did, and convert to v3.0 sets of the
/// same episodes bit for bit; the two layouts of one set read identically. The mountain car's
/// one-element vectors are lists of one in v2.1 and scalar columns in v3.0.
#[test]
fn a_v2_1_set_reads_and_converts_to_the_same_episodes() {
    for (name, kind, seeds) in [("sequential_reach", "sequential-reach", vec![40, 41, 42]), ("po_mountain_car", "po-mountain-car-continuous", vec![7, 8])] {
        let old = Dataset::open(&fixture_named(name)).unwrap();
        assert_eq!(old.layout(), "v2.1");
        assert_eq!(old.len(), seeds.len());
        assert_eq!(old.tasks.len(), 1);
        let episodes = old.trajectories(None).unwrap();
        // What the v2.1 writer wrote is what this reader reads (also checked against that
        // binary's `demos info` in tests/cli_demos.rs).
        assert_eq!(old.episodes.iter().map(|e| e.seed).collect::<Vec<_>>(), seeds.iter().map(|&s| Some(s)).collect::<Vec<_>>());
        assert!(old.check_features(readerlab_tasks::build(&task(kind)).unwrap().spec()).is_ok());
        let out = temp_dir(&format!("convert-{name}"));
        dataset::convert(&old, &out).unwrap();
        let new = Dataset::open(&out).unwrap();
        assert_eq!(new.layout(), "v3.0");
        assert_eq!(new.trajectories(None).unwrap(), episodes, "{name}");
        assert_eq!(new.episodes, old.episodes);
        assert_eq!(new.tasks, old.tasks);
        let (a, b) = (&old.info.readerlab, &new.info.readerlab);
        assert_eq!((&a.task, &a.source, a.seed, &a.scenario, a.control_period), (&b.task, &b.source, b.seed, &b.scenario, b.control_period));
        assert_eq!(b.format_version, 2);
        // Writing the trajectories read from v2.1 gives the same set as converting it.
        let written = temp_dir(&format!("convert-written-{name}"));
        let seeds: Vec<Option<u64>> = old.episodes.iter().map(|e| e.seed).collect();
        dataset::write_set(&written, &old.header().unwrap(), &episodes, &seeds).unwrap();
        for file in FILES {
            assert_eq!(std::fs::read(out.join(file)).unwrap(), std::fs::read(written.join(file)).unwrap(), "{file}");
        }
        if name == "po_mountain_car" {
            let data = read_parquet(&out.join("data/chunk-000/file-000.parquet"));
            assert!(episodes.iter().all(|t| t.truncated));
            for column in ["observation.state", "action", "next.observation.state"] {
                assert_eq!(
                    data.schema().field_with_name(column).unwrap().data_type(),
                    &arrow_schema::DataType::Float32,
                    "{column}: a scalar, as LeRobot stores shape [1]"
                );
            }
        }
    }
    // Refusals: a set already there, a v3.0 set, appending to a v2.1 set.
    let old = Dataset::open(&fixture()).unwrap();
    let out = temp_dir("convert-refused");
    dataset::convert(&old, &out).unwrap();
    let message = dataset::convert(&old, &out).unwrap_err().to_string();
    assert!(message.contains("not empty"), "{message}");
    let message = dataset::convert(&Dataset::open(&out).unwrap(), &temp_dir("convert-2")).unwrap_err().to_string();
    assert!(message.contains("already a LeRobot v3.0 set"), "{message}");
    let message = DatasetWriter::append_to(&fixture()).err().unwrap().to_string();
    assert!(message.contains("v2.1") && message.contains("demos convert"), "{message}");
}

#[test]
fn a_set_for_another_task_is_refused_with_every_difference() {
    let config = task("mountain-car-continuous");
    let dir = temp_dir("mismatch");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    let set = Dataset::open(&dir).unwrap();
    assert!(set.check_features(readerlab_tasks::build(&config).unwrap().spec()).is_ok());
    let po = readerlab_tasks::build(&task("po-mountain-car-continuous")).unwrap();
    let differences = set.differences(po.spec());
    assert_eq!(differences.len(), 2, "{differences:?}");
    assert!(differences[0].contains("mountain-car-continuous") && differences[0].contains("po-mountain-car-continuous"));
    assert_eq!(differences[1], "observation.state: the set has 2 elements [position, velocity], the task 1 [position]");
    let reach = readerlab_tasks::build(&task("sequential-reach")).unwrap();
    let message = set.check_features(reach.spec()).unwrap_err().to_string();
    assert!(message.contains("action: the set has 1 elements [force], the task 2 [left_wheel, right_wheel]"), "{message}");
    // Through the scenario's [demos] path.
    let demos = DemosConfig { path: Some(dir.display().to_string()), count: 1, ..DemosConfig::default() };
    let error = task_and_demonstrations(&task("sequential-reach"), &demos).map(|_| ()).unwrap_err();
    assert!(matches!(error, DemoError::Dataset(_)) && error.to_string().contains("does not fit"), "{error}");
}

#[test]
fn a_scenario_path_loads_the_first_count_episodes_without_converting() {
    let config = task("sequential-reach");
    let episodes = set(&config, DemoSource::Scripted, 8);
    let base = temp_dir("scenario-path");
    write(&base.join("sets/reach"), &config, &episodes);
    // The path is relative to the scenario file's folder, wherever the program runs.
    let file = base.join("scenario.toml");
    std::fs::write(&file, "[task]\nkind = \"sequential-reach\"\n[demos]\npath = \"sets/reach\"\ncount = 3\n").unwrap();
    let scenario = readerlab_scenario::Scenario::load(&file, &[]).unwrap();
    assert!(Path::new(scenario.demos.path.as_deref().unwrap()).is_absolute());
    let (_, loaded) = task_and_demonstrations(&scenario.task, &scenario.demos).unwrap();
    assert_eq!(loaded, episodes[..3]);
    let none = DemosConfig { count: 0, ..scenario.demos.clone() };
    assert!(task_and_demonstrations(&config, &none).unwrap().1.is_empty());
    let too_many = DemosConfig { count: 9, ..scenario.demos };
    let message = task_and_demonstrations(&config, &too_many).map(|_| ()).unwrap_err().to_string();
    assert!(message.contains("has 8 episodes, but 9 were asked for"), "{message}");
}

#[test]
fn merging_renumbers_and_keeps_every_episode() {
    let config = task("po-mountain-car-continuous");
    let (a_eps, b_eps) = (set(&config, DemoSource::Scripted, 2), set(&config, DemoSource::Suboptimal, 1));
    let (a, b, c) = (temp_dir("merge-a"), temp_dir("merge-b"), temp_dir("merge-c"));
    write(&a, &config, &a_eps);
    write(&b, &config, &b_eps);
    dataset::merge(&Dataset::open(&a).unwrap(), &Dataset::open(&b).unwrap(), &c).unwrap();
    let merged = Dataset::open(&c).unwrap();
    let all: Vec<Trajectory> = a_eps.iter().chain(&b_eps).cloned().collect();
    assert_eq!(merged.trajectories(None).unwrap(), all);
    assert_eq!(merged.info.total_frames, all.iter().map(|t| t.len()).sum::<usize>());
    let other = temp_dir("merge-other");
    let reach = task("sequential-reach");
    write(&other, &reach, &set(&reach, DemoSource::Scripted, 1));
    let message = dataset::merge(&Dataset::open(&a).unwrap(), &Dataset::open(&other).unwrap(), &temp_dir("merge-d")).unwrap_err().to_string();
    assert!(message.contains("cannot be merged") && message.contains("observation.state"), "{message}");
}

/// pyarrow reads the set unchanged: columns, types, shapes and values (tools/check_dataset.py).
/// Runs where tools/test.sh provides the project's Python (READERLAB_PYTHON).
#[test]
fn pyarrow_reads_a_written_set() {
    let Ok(python) = std::env::var("READERLAB_PYTHON") else {
        eprintln!("READERLAB_PYTHON is not set (tools/test.sh sets it): skipping the pyarrow check");
        return;
    };
    let dir = temp_dir("pyarrow");
    let mut expected = Vec::new();
    for (kind, source) in [("sequential-reach", DemoSource::Scripted), ("po-mountain-car-continuous", DemoSource::Suboptimal)] {
        let config = task(kind);
        let episodes = set(&config, source, 3);
        write(&dir.join(kind), &config, &episodes);
        let spec = readerlab_tasks::build(&config).unwrap().spec().clone();
        expected.push(serde_json::json!({
            "dir": dir.join(kind),
            "observation_names": spec.observation.names,
            "action_names": spec.action.names,
            "control_period": spec.control_period,
            "episodes": episodes.iter().map(|t| serde_json::json!({
                "observations": t.observations.chunks(t.observation_size).collect::<Vec<_>>(),
                "actions": t.actions.chunks(t.action_size).collect::<Vec<_>>(),
                "rewards": t.rewards,
                "truncated": t.truncated,
                "terminated": t.terminated,
                "success": t.success(),
                "stage": t.final_info.stage,
            })).collect::<Vec<_>>(),
        }));
    }
    let expected_path = dir.join("expected.json");
    std::fs::write(&expected_path, serde_json::to_string(&expected).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/check_dataset.py");
    let output = std::process::Command::new(python).arg(script).arg(&expected_path).output().unwrap();
    assert!(output.status.success(), "{}{}", String::from_utf8_lossy(&output.stdout), String::from_utf8_lossy(&output.stderr));
}

/// SequentialTouch's 24 observations and 6 joint actions, through the same format.
#[test]
fn a_sequential_touch_set_reads_back_bit_for_bit() {
    let config = task("sequential-touch");
    let episodes = set(&config, DemoSource::Scripted, 2);
    let dir = temp_dir("touch");
    write(&dir, &config, &episodes);
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.observation_size(), 24);
    assert_eq!(read.info.features["action"].names.as_deref().unwrap(), ["l_sho_pitch", "l_sho_roll", "l_el", "r_sho_pitch", "r_sho_roll", "r_el"]);
    assert_eq!(read.info.fps, 5.0);
    assert_eq!(read.trajectories(None).unwrap(), episodes);
    assert!(read.check_features(readerlab_tasks::build(&config).unwrap().spec()).is_ok());
}

/// Edit `meta/info.json` of the set in `dir` as another tool would.
fn edit_info(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("meta/info.json");
    let mut info: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    edit(&mut info);
    std::fs::write(&path, serde_json::to_string_pretty(&info).unwrap()).unwrap();
}

/// What the metadata claims beyond the counts (fps, bounds, time limit, tasks, success and
/// stage) and what the data holds (finite rewards) are checked on reading, each naming its file.
#[test]
fn claims_the_data_contradicts_are_errors() {
    let config = task("po-mountain-car-continuous");
    let dir = temp_dir("claims");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    let set = Dataset::open(&dir).unwrap();
    assert!(set.episodes.iter().all(|e| e.success && e.terminated && e.stage == 1));

    // A reward that is not a number: NaN passed every comparison, and inf with -inf summed to one.
    let data = dir.join("data/chunk-000/file-000.parquet");
    let original = std::fs::read(&data).unwrap();
    let rewards = read_parquet(&data).column_by_name("next.reward").unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap().values().to_vec();
    for bad in [vec![(1, f64::NAN)], vec![(1, f64::INFINITY), (2, f64::NEG_INFINITY)]] {
        let mut edited = rewards.clone();
        for &(row, value) in &bad {
            edited[row] = value;
        }
        edit_column(&data, "next.reward", Arc::new(arrow_array::Float64Array::from(edited)));
        let message = Dataset::open(&dir).unwrap().episode(0).unwrap_err().to_string();
        assert!(message.contains("data/chunk-000/file-000.parquet") && message.contains("row 1 (episode 0, frame 1): next.reward is"), "{message}");
        assert!(message.contains("expected a finite number"), "{message}");
        std::fs::write(&data, &original).unwrap();
    }

    // success and stage in the episodes index: a success ends at the task's last stage, and the
    // car's episodes terminate on success only.
    let meta = dir.join("meta/episodes/chunk-000/file-000.parquet");
    let original = std::fs::read(&meta).unwrap();
    edit_column(&meta, "success", Arc::new(arrow_array::BooleanArray::from(vec![false, true])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("meta/episodes/chunk-000/file-000.parquet") && message.contains("episode 0 terminated with success = false"), "{message}");
    std::fs::write(&meta, &original).unwrap();
    edit_column(&meta, "stage", Arc::new(arrow_array::Int64Array::from(vec![1, 0])));
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("episode 1 has stage 0, expected 1 (a success)"), "{message}");
    std::fs::write(&meta, &original).unwrap();
    edit_column(&meta, "stage", Arc::new(arrow_array::Int64Array::from(vec![1, 7])));
    assert!(Dataset::open(&dir).unwrap_err().to_string().contains("episode 1 has stage 7"));
    std::fs::write(&meta, &original).unwrap();

    // info.json's claims.
    let info = dir.join("meta/info.json");
    let original = std::fs::read(&info).unwrap();
    let longest = set.episodes.iter().map(|e| e.length).max().unwrap();
    let longest = serde_json::json!(longest - 1);
    let cases = [
        ("/fps", serde_json::json!(20), "fps is 20, expected 30"),
        ("/readerlab/action_low", serde_json::json!([2.0]), "readerlab.action_low[0] is 2 and readerlab.action_high[0] 1, expected low <= high"),
        ("/readerlab/observation_high", serde_json::json!([0.6, 1.0]), "readerlab.observation_low has 1 elements and readerlab.observation_high 2"),
        ("/readerlab/time_limit", longest, "more than readerlab.time_limit"),
        ("/readerlab/time_limit", serde_json::json!(0), "readerlab.time_limit is 0"),
        ("/readerlab/control_period", serde_json::json!(-0.1), "readerlab.control_period is -0.1"),
        ("/total_tasks", serde_json::json!(2), "total_tasks is 2, but meta/tasks.parquet lists 1 tasks"),
    ];
    for (key, value, expected) in cases {
        edit_info(&dir, |i| *i.pointer_mut(key).unwrap() = value);
        let message = Dataset::open(&dir).unwrap_err().to_string();
        assert!(message.contains("meta/info.json") && message.contains(expected), "`{expected}` missing from: {message}");
        std::fs::write(&info, &original).unwrap();
    }
    Dataset::open(&dir).unwrap().trajectories(None).unwrap();

    // A truncated episode is cut by the time limit, so at it (the v2.1 car's are, at 30 steps).
    let old = temp_dir("claims-v21");
    copy_dir(&fixture_named("po_mountain_car"), &old);
    edit_info(&old, |i| i["readerlab"]["time_limit"] = serde_json::json!(31));
    let message = Dataset::open(&old).unwrap_err().to_string();
    assert!(message.contains("meta/episodes.jsonl") && message.contains("episode 0 is truncated after 30 steps"), "{message}");
    edit_info(&old, |i| i["readerlab"]["time_limit"] = serde_json::json!(30));
    std::fs::write(old.join("meta/tasks.jsonl"), "{\"task\":\"a\",\"task_index\":0}\n{\"task\":\"b\",\"task_index\":1}\n").unwrap();
    let message = Dataset::open(&old).unwrap_err().to_string();
    assert!(message.contains("total_tasks is 1, but meta/tasks.jsonl lists 2 tasks"), "{message}");
    for dir in [dir, old] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A v2.1 set with a NaN reward is refused by `convert` before it writes anything, naming the
/// file, the episode and the frame (it used to convert into a v3.0 set that readerlab refused).
#[test]
fn converting_refuses_a_damaged_v2_1_set_up_front() {
    let old = temp_dir("convert-nan");
    copy_dir(&fixture_named("po_mountain_car"), &old);
    let file = old.join("data/chunk-000/episode_000001.parquet");
    let mut rewards =
        read_parquet(&file).column_by_name("next.reward").unwrap().as_any().downcast_ref::<arrow_array::Float64Array>().unwrap().values().to_vec();
    rewards[4] = f64::NAN;
    edit_column(&file, "next.reward", Arc::new(arrow_array::Float64Array::from(rewards)));
    let set = Dataset::open(&old).unwrap();
    let out = temp_dir("convert-nan-out");
    let message = dataset::convert(&set, &out).unwrap_err().to_string();
    assert!(message.contains("episode_000001.parquet") && message.contains("row 4 (episode 1, frame 4): next.reward is NaN"), "{message}");
    assert!(!out.exists(), "nothing is written");
    let _ = std::fs::remove_dir_all(old);
}

/// The temporaries of writes killed between their creation and their rename are removed by the
/// next writer of the set, with the data an interrupted commit left; its own are not touched.
#[test]
fn a_writer_removes_the_temporaries_of_a_killed_one() {
    let config = task("po-mountain-car-continuous");
    let episodes = set(&config, DemoSource::Scripted, 2);
    let dir = temp_dir("temporaries");
    write(&dir, &config, &episodes[..1]);
    let stale = [
        dir.join("meta/.info.json.partial-4242"),
        dir.join("data/chunk-000/.file-000.parquet.partial-17"),
        dir.join("meta/episodes/chunk-000/.file-000.parquet.partial-9"),
    ];
    for path in &stale {
        std::fs::write(path, b"half written").unwrap();
    }
    let beside = dir.join("meta/notes.partial-1");
    std::fs::write(&beside, b"not ours").unwrap();
    let before: Vec<Vec<u8>> = FILES.iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect();
    let mut writer = DatasetWriter::append_to(&dir).unwrap();
    writer.tidy().unwrap();
    assert!(stale.iter().all(|p| !p.exists()), "the temporaries are removed");
    assert!(beside.exists(), "a file that is not a temporary is kept");
    assert_eq!(before, FILES.iter().map(|f| std::fs::read(dir.join(f)).unwrap()).collect::<Vec<_>>(), "tidying a whole set changes nothing in it");
    // A creation killed before its first info.json.
    let fresh = temp_dir("temporaries-fresh");
    std::fs::create_dir_all(fresh.join("meta")).unwrap();
    std::fs::write(fresh.join("meta/.info.json.partial-4242"), b"").unwrap();
    DatasetWriter::create(&fresh, &header(&config, "scripted")).unwrap();
    assert!(!fresh.join("meta/.info.json.partial-4242").exists());
    for dir in [dir, fresh] {
        let _ = std::fs::remove_dir_all(dir);
    }
}
