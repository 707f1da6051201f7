//! Experiment files (`scenarios/experiments/*.toml`): a base scenario, the settings to compare
//! (a grid over scenario keys and/or named settings), seeds and an episode budget, plus a
//! `[quick]` variant for smoke tests.
//!
//! ```toml
//! [experiment]
//! name = "po-mountain-car-demos"
//! scenario = "../po_mountain_car.toml"   # relative to this file
//! seeds = [0, 1, 2, 3, 4]
//! episodes = 150                          # train.episodes of every run
//! metric = "return"                       # what the figure plots: "success" or "return"
//! window = 10                             # moving window (episodes) of the plotted curve
//!
//! [grid]                                  # every combination of these scenario keys
//! "demos.count" = [0, 1, 8, 16, 64]
//!
//! [[setting]]                             # or named settings, each a set of overrides
//! label = "READER + pre-training"
//! set = { "learner.pretrain_epochs" = 50 }
//!
//! [quick]                                 # --quick: fewer seeds and episodes
//! seeds = [0]
//! episodes = 12
//! ```
//!
//! The settings are the named ones, each crossed with the grid (no named settings: the grid
//! alone). Every setting's scenario is loaded and validated when the file is read, so a typo is
//! reported before anything runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::{Override, Scenario, ScenarioError};

/// What an experiment's figure plots per episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Metric {
    /// Success percentage of the training episodes (moving window).
    Success,
    /// Episode return (moving window).
    Return,
    /// Average priority of demonstration vs experience episodes (the paper's priority figure).
    Priority,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentTable {
    name: String,
    #[serde(default)]
    description: String,
    scenario: String,
    seeds: Vec<u64>,
    episodes: Option<u32>,
    #[serde(default = "default_metric")]
    metric: Metric,
    #[serde(default = "default_window")]
    window: u32,
    /// Draw the demonstrations' mean return as a horizontal line (the paper does for the
    /// sub-optimal demonstration).
    #[serde(default)]
    demonstration_line: bool,
}

fn default_metric() -> Metric {
    Metric::Success
}

fn default_window() -> u32 {
    10
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SettingTable {
    label: String,
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct QuickTable {
    seeds: Option<Vec<u64>>,
    episodes: Option<u32>,
    /// Further overrides for the quick variant (smaller batches, fewer learning steps, ...).
    #[serde(default)]
    set: BTreeMap<String, toml::Value>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ExperimentFile {
    experiment: ExperimentTable,
    #[serde(default)]
    grid: BTreeMap<String, Vec<toml::Value>>,
    #[serde(default)]
    setting: Vec<SettingTable>,
    quick: Option<QuickTable>,
}

/// One setting of an experiment: a label and the overrides that make it from the base scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub label: String,
    /// A name safe for a folder, unique within the experiment.
    pub slug: String,
    pub overrides: Vec<Override>,
}

/// A validated experiment.
#[derive(Clone, Debug)]
pub struct Experiment {
    pub file: PathBuf,
    pub name: String,
    pub description: String,
    /// The base scenario file, resolved against the experiment file's folder.
    pub scenario: PathBuf,
    pub seeds: Vec<u64>,
    pub episodes: u32,
    pub metric: Metric,
    pub window: u32,
    pub demonstration_line: bool,
    pub settings: Vec<Setting>,
    pub quick: bool,
}

fn value_text(value: &toml::Value) -> String {
    match value {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

fn slug(text: &str) -> String {
    let mut out = String::new();
    for c in text.chars() {
        if c.is_ascii_alphanumeric() || c == '.' || c == '-' {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('_') {
            out.push('_');
        }
    }
    out.trim_matches('_').to_string()
}

impl Experiment {
    /// Read, expand and validate an experiment file. `quick` applies its `[quick]` table.
    pub fn load(path: &Path, quick: bool) -> Result<Experiment, ScenarioError> {
        let file = path.to_path_buf();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io { file: file.clone(), source: e })?;
        let key_error = |key: &str, message: String| ScenarioError::Key { file: file.clone(), key: key.to_string(), message };
        let deserializer = toml::Deserializer::parse(&text).map_err(|e| ScenarioError::Syntax { file: file.clone(), message: e.to_string().trim_end().to_string() })?;
        let parsed: ExperimentFile = serde_path_to_error::deserialize(deserializer).map_err(|e| key_error(&e.path().to_string(), e.inner().message().to_string()))?;
        let table = parsed.experiment;
        if table.seeds.is_empty() {
            return Err(key_error("experiment.seeds", "expected at least one seed".into()));
        }
        if table.window == 0 {
            return Err(key_error("experiment.window", "expected a window of at least 1 episode".into()));
        }
        let scenario = path.parent().unwrap_or(Path::new(".")).join(&table.scenario);
        let base = Scenario::load(&scenario, &[]).map_err(|e| key_error("experiment.scenario", e.to_string()))?;
        let (mut seeds, mut episodes) = (table.seeds, table.episodes.unwrap_or(base.train.episodes));
        let mut extra = Vec::new();
        if quick {
            let q = parsed.quick.ok_or_else(|| key_error("quick", "--quick needs a [quick] table (seeds, episodes)".into()))?;
            if let Some(s) = q.seeds {
                seeds = s;
            }
            if let Some(e) = q.episodes {
                episodes = e;
            }
            extra = q.set.iter().map(|(k, v)| Override { key: k.clone(), value: v.clone() }).collect();
        }
        if episodes == 0 {
            return Err(key_error("experiment.episodes", "expected at least 1 episode".into()));
        }

        // Named settings (or one unnamed), each crossed with the grid.
        let named: Vec<(String, Vec<Override>)> = if parsed.setting.is_empty() {
            vec![(String::new(), Vec::new())]
        } else {
            parsed.setting.iter().map(|s| (s.label.clone(), s.set.iter().map(|(k, v)| Override { key: k.clone(), value: v.clone() }).collect())).collect()
        };
        let mut combos: Vec<(Vec<String>, Vec<Override>)> = vec![(Vec::new(), Vec::new())];
        for (key, values) in &parsed.grid {
            if values.is_empty() {
                return Err(key_error(&format!("grid.{key}"), "expected at least one value".into()));
            }
            combos = combos
                .into_iter()
                .flat_map(|(labels, overrides)| {
                    values.iter().map(move |v| {
                        let mut labels = labels.clone();
                        labels.push(format!("{key}={}", value_text(v)));
                        let mut overrides = overrides.clone();
                        overrides.push(Override { key: key.clone(), value: v.clone() });
                        (labels, overrides)
                    })
                })
                .collect();
        }
        let mut settings = Vec::new();
        for (label, overrides) in &named {
            for (grid_labels, grid_overrides) in &combos {
                let mut parts = Vec::new();
                if !label.is_empty() {
                    parts.push(label.clone());
                }
                parts.extend(grid_labels.iter().cloned());
                let label = if parts.is_empty() { "default".to_string() } else { parts.join(", ") };
                let mut all = overrides.clone();
                all.extend(grid_overrides.iter().cloned());
                all.extend(extra.iter().cloned());
                all.push(Override { key: "train.episodes".into(), value: toml::Value::Integer(episodes as i64) });
                Scenario::load(&scenario, &all).map_err(|e| key_error(if named.len() > 1 { "setting" } else { "grid" }, format!("setting `{label}`: {e}")))?;
                let slug = slug(&label);
                if settings.iter().any(|s: &Setting| s.slug == slug) {
                    return Err(key_error("setting", format!("two settings are both named `{label}`")));
                }
                settings.push(Setting { label, slug, overrides: all });
            }
        }
        Ok(Experiment {
            file,
            name: table.name,
            description: table.description,
            scenario,
            seeds,
            episodes,
            metric: table.metric,
            window: table.window,
            demonstration_line: table.demonstration_line,
            settings,
            quick,
        })
    }

    /// The base scenario with a setting's overrides.
    pub fn scenario_for(&self, setting: &Setting) -> Result<Scenario, ScenarioError> {
        Scenario::load(&self.scenario, &setting.overrides)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("readerlab-experiment-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/po_mountain_car.toml");
        std::fs::copy(base, dir.join("base.toml")).unwrap();
        let path = dir.join("experiment.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    #[test]
    fn grid_and_settings_expand_and_validate() {
        let path = write(
            "expand",
            r#"
[experiment]
name = "t"
scenario = "base.toml"
seeds = [0, 1]
episodes = 30
[grid]
"demos.count" = [0, 8]
[[setting]]
label = "READER"
[[setting]]
label = "RDPGfD"
set = { "learner.algorithm" = "rdpgfd" }
[quick]
seeds = [5]
episodes = 4
"#,
        );
        let e = Experiment::load(&path, false).unwrap();
        let labels: Vec<&str> = e.settings.iter().map(|s| s.label.as_str()).collect();
        assert_eq!(labels, ["READER, demos.count=0", "READER, demos.count=8", "RDPGfD, demos.count=0", "RDPGfD, demos.count=8"]);
        assert_eq!(e.settings[3].slug, "rdpgfd_demos.count_8");
        let s = e.scenario_for(&e.settings[3]).unwrap();
        assert_eq!((s.demos.count, s.learner.algorithm, s.train.episodes), (8, crate::Algorithm::Rdpgfd, 30));
        let q = Experiment::load(&path, true).unwrap();
        assert_eq!((q.seeds.clone(), q.episodes), (vec![5], 4));
    }

    #[test]
    fn errors_name_the_file_and_the_key() {
        let path = write("bad-key", "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0]\nmetrc = \"return\"\n");
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("experiment.toml") && message.contains("metrc"), "{message}");
        let path = write("bad-override", "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0]\n[grid]\n\"learner.batch_sise\" = [1]\n");
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("batch_sise"), "{message}");
        let path = write("no-quick", "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0]\n");
        let message = Experiment::load(&path, true).unwrap_err().to_string();
        assert!(message.contains("[quick]"), "{message}");
    }
}
