//! Demonstration sets on disk: exact round trips, the LeRobot metadata, atomic appends, damaged
//! files named in errors, feature checks against the task, merges, and a pyarrow reader.

use std::path::{Path, PathBuf};

use readerlab_demos::dataset::{self, Dataset, DatasetWriter, Header};
use readerlab_demos::{DemoError, demonstrations, record_set};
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
    for (kind, source) in [("sequential-reach", DemoSource::Scripted), ("po-mountain-car-continuous", DemoSource::Suboptimal), ("mountain-car-continuous", DemoSource::Scripted)] {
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
    let info: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("meta/info.json")).unwrap()).unwrap();
    assert_eq!(info["codebase_version"], "v2.1");
    assert_eq!(info["total_episodes"], 3);
    assert_eq!(info["total_frames"], episodes.iter().map(|t| t.len()).sum::<usize>());
    assert_eq!(info["fps"], 10.0);
    assert_eq!(info["splits"]["train"], "0:3");
    assert_eq!(info["data_path"], "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet");
    assert_eq!(info["features"]["observation.state"]["shape"], serde_json::json!([12]));
    assert_eq!(info["features"]["observation.state"]["names"][0], "red_proximity");
    assert_eq!(info["features"]["action"]["names"], serde_json::json!(["left_wheel", "right_wheel"]));
    assert_eq!(info["features"]["next.reward"]["dtype"], "float64");
    assert_eq!(info["readerlab"]["task"], "sequential-reach");
    assert_eq!(info["readerlab"]["seed"], 1_000_000);
    assert_eq!(info["readerlab"]["crate_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(info["readerlab"]["control_period"], 0.1);
    assert!(info["readerlab"]["scenario"].as_str().unwrap().contains("sequential-reach"));
    let lines = |f: &str| std::fs::read_to_string(dir.join("meta").join(f)).unwrap().lines().map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()).collect::<Vec<_>>();
    assert_eq!(lines("tasks.jsonl"), [serde_json::json!({"task_index": 0, "task": "test task"})]);
    let episodes_meta = lines("episodes.jsonl");
    assert_eq!(episodes_meta[2]["episode_index"], 2);
    assert_eq!(episodes_meta[2]["length"], episodes[2].len());
    assert_eq!(episodes_meta[2]["tasks"], serde_json::json!(["test task"]));
    let stats = lines("episodes_stats.jsonl");
    assert_eq!(stats[1]["stats"]["action"]["count"], serde_json::json!([episodes[1].len()]));
    let max_reward = episodes[1].rewards.iter().cloned().fold(f64::MIN, f64::max);
    assert_eq!(stats[1]["stats"]["next.reward"]["max"][0].as_f64().unwrap(), max_reward);
}

#[test]
fn sets_are_byte_for_byte_reproducible() {
    let config = task("po-mountain-car-continuous");
    let episodes = set(&config, DemoSource::Scripted, 3);
    let (a, b) = (temp_dir("bytes-a"), temp_dir("bytes-b"));
    write(&a, &config, &episodes);
    write(&b, &config, &episodes);
    for file in ["meta/info.json", "meta/episodes.jsonl", "meta/episodes_stats.jsonl", "data/chunk-000/episode_000002.parquet"] {
        assert_eq!(std::fs::read(a.join(file)).unwrap(), std::fs::read(b.join(file)).unwrap(), "{file}");
    }
}

#[test]
fn each_append_is_a_readable_set_and_an_unfinished_commit_is_ignored() {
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
    // A recording killed after writing an episode's file and its episodes.jsonl line but before
    // info.json: the set is still the committed three episodes.
    let info = std::fs::read(dir.join("meta/info.json")).unwrap();
    writer.append(&episodes[0], None).unwrap();
    std::fs::write(dir.join("meta/info.json"), info).unwrap();
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.len(), 3);
    // Appending again (a later session) continues after the committed episodes.
    let mut again = DatasetWriter::append_to(&dir).unwrap();
    again.append(&episodes[1], Some(7)).unwrap();
    let read = Dataset::open(&dir).unwrap();
    assert_eq!(read.len(), 4);
    assert_eq!(read.episode(3).unwrap(), episodes[1]);
    assert_eq!(read.episodes[3].seed, Some(7));
    assert!(DatasetWriter::create(&dir, &header(&config, "keyboard")).is_err(), "an existing set is never overwritten");
}

#[test]
fn a_damaged_episode_file_is_named() {
    let config = task("sequential-reach");
    let episodes = set(&config, DemoSource::Scripted, 3);
    let dir = temp_dir("damaged");
    write(&dir, &config, &episodes);
    let file = dir.join("data/chunk-000/episode_000001.parquet");
    let bytes = std::fs::read(&file).unwrap();
    let set = Dataset::open(&dir).unwrap();
    assert!(set.episode(0).is_ok());
    for damaged in [bytes[..bytes.len() / 2].to_vec(), vec![b'x'; bytes.len()], Vec::new()] {
        std::fs::write(&file, &damaged).unwrap();
        let message = set.episode(1).unwrap_err().to_string();
        assert!(message.contains("episode_000001.parquet") && message.contains("parquet"), "{message}");
        assert!(!message.contains('\n'), "{message}");
    }
    std::fs::remove_file(&file).unwrap();
    let message = set.trajectories(None).unwrap_err().to_string();
    assert!(message.contains("episode_000001.parquet") && message.contains("cannot open"), "{message}");
    // A file from another episode: its rows say which episode they are.
    std::fs::copy(dir.join("data/chunk-000/episode_000002.parquet"), &file).unwrap();
    let message = set.episode(1).unwrap_err().to_string();
    assert!(message.contains("episode_000001.parquet"), "{message}");
}

#[test]
fn damaged_metadata_is_named() {
    let config = task("po-mountain-car-continuous");
    let dir = temp_dir("meta");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    std::fs::write(dir.join("meta/episodes.jsonl"), "{\"episode_index\": 0}\n").unwrap();
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("episodes.jsonl") && message.contains("line 1"), "{message}");
    std::fs::write(dir.join("meta/info.json"), "{").unwrap();
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("info.json"), "{message}");
    let message = Dataset::open(&dir.join("nothing")).unwrap_err().to_string();
    assert!(message.contains("nothing") && message.contains("no such demonstration set"), "{message}");
}

/// Counts in meta/*.json are claims checked against what is on disk, never allocation sizes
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
        assert!(message.contains("episodes.jsonl") && message.contains(&count.to_string()), "{message}");
    }
    std::fs::write(&info_path, &info).unwrap();
    // Episode lengths that overflow when summed.
    let episodes_path = dir.join("meta/episodes.jsonl");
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
    let message = Dataset::open(&dir).unwrap_err().to_string();
    assert!(message.contains("total_frames"), "{message}");
    std::fs::write(&episodes_path, &episodes).unwrap();
    Dataset::open(&dir).unwrap();
}

/// meta/episodes.jsonl's summary of an episode must agree with its parquet data.
#[test]
fn an_edited_episode_summary_is_noticed() {
    let config = task("po-mountain-car-continuous");
    let dir = temp_dir("summary");
    write(&dir, &config, &set(&config, DemoSource::Scripted, 2));
    let set = Dataset::open(&dir).unwrap();
    set.episode(0).unwrap();
    let path = dir.join("meta/episodes.jsonl");
    let text = std::fs::read_to_string(&path).unwrap();
    let first: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    let written = first["return"].as_f64().unwrap();
    let mut edited = first.clone();
    edited["return"] = serde_json::json!(written + 50.0);
    let rest: Vec<&str> = text.lines().skip(1).collect();
    std::fs::write(&path, format!("{}\n{}\n", edited, rest.join("\n"))).unwrap();
    let message = Dataset::open(&dir).unwrap().episode(0).unwrap_err().to_string();
    assert!(message.contains("episodes.jsonl") && message.contains("returned"), "{message}");
    let mut edited = first.clone();
    edited["truncated"] = serde_json::json!(!first["truncated"].as_bool().unwrap());
    std::fs::write(&path, format!("{}\n{}\n", edited, rest.join("\n"))).unwrap();
    let message = Dataset::open(&dir).unwrap().episode(0).unwrap_err().to_string();
    assert!(message.contains("truncated"), "{message}");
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
    let error = demonstrations(&task("sequential-reach"), &demos, Path::new("")).unwrap_err();
    assert!(matches!(error, DemoError::Dataset(_)) && error.to_string().contains("does not fit"), "{error}");
}

#[test]
fn a_scenario_path_loads_the_first_count_episodes_without_converting() {
    let config = task("sequential-reach");
    let episodes = set(&config, DemoSource::Scripted, 8);
    let base = temp_dir("scenario-path");
    write(&base.join("sets/reach"), &config, &episodes);
    let demos = DemosConfig { path: Some("sets/reach".into()), count: 3, ..DemosConfig::default() };
    assert_eq!(demonstrations(&config, &demos, &base).unwrap(), episodes[..3]);
    let none = DemosConfig { count: 0, ..demos.clone() };
    assert!(demonstrations(&config, &none, &base).unwrap().is_empty());
    let too_many = DemosConfig { count: 9, ..demos };
    let message = demonstrations(&config, &too_many, &base).unwrap_err().to_string();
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
