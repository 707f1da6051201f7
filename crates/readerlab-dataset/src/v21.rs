//! The v2.1 metadata files readerlab wrote before v3.0: `meta/episodes.jsonl` (one line per
//! episode) and `meta/tasks.jsonl`. Read only: new sets are v3.0, and `convert` rewrites these.

use std::path::Path;

use serde_json::Value;

use crate::{DatasetError, EpisodeMeta, error};

pub(crate) const EPISODES: &str = "meta/episodes.jsonl";
pub(crate) const TASKS: &str = "meta/tasks.jsonl";

/// The first `total` lines of `meta/episodes.jsonl`: lines beyond `total_episodes` belong to an
/// episode whose commit was interrupted.
pub(crate) fn read_episodes(dir: &Path, total: usize) -> Result<Vec<EpisodeMeta>, DatasetError> {
    let path = dir.join(EPISODES);
    let text = std::fs::read_to_string(&path).map_err(|e| error(&path, format!("cannot read: {e}")))?;
    // `total_episodes` is a claim about the file, checked below: never an allocation size.
    let mut episodes = Vec::new();
    for (number, line) in text.lines().enumerate().take(total) {
        let meta: EpisodeMeta = serde_json::from_str(line).map_err(|e| error(&path, format!("line {}: {e}", number + 1)))?;
        if meta.episode_index != number {
            return Err(error(&path, format!("line {}: episode_index is {}, expected {number}", number + 1, meta.episode_index)));
        }
        episodes.push(meta);
    }
    if episodes.len() != total {
        return Err(error(&path, format!("has {} episodes, but meta/info.json counts {total}", episodes.len())));
    }
    Ok(episodes)
}

pub(crate) fn read_tasks(dir: &Path) -> Result<Vec<String>, DatasetError> {
    let path = dir.join(TASKS);
    let text = std::fs::read_to_string(&path).map_err(|e| error(&path, format!("cannot read: {e}")))?;
    let mut tasks = Vec::new();
    for (number, line) in text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let expected = || error(&path, format!("line {}: expected a JSON line {{\"task_index\": {}, \"task\": ...}}", number + 1, tasks.len()));
        let value: Value = serde_json::from_str(line).map_err(|_| expected())?;
        if value.get("task_index").and_then(Value::as_u64) != Some(tasks.len() as u64) {
            return Err(expected());
        }
        tasks.push(value.get("task").and_then(Value::as_str).unwrap_or_default().to_string());
    }
    if tasks.is_empty() {
        return Err(error(&path, "expected a JSON line {\"task_index\": 0, \"task\": ...}"));
    }
    Ok(tasks)
}

/// The file of episode `index`, from `info.json`'s `data_path` (`{episode_chunk}`, `{episode_index}`).
pub(crate) fn episode_file(data_path: &str, index: usize, chunks_size: usize) -> Option<String> {
    let path = data_path.replace("{episode_chunk:03d}", &format!("{:03}", index / chunks_size)).replace("{episode_index:06d}", &format!("{index:06}"));
    (!path.contains('{')).then_some(path)
}
