//! Presets (`scenarios/presets/*.toml`): a named set of learner settings laid over any scenario,
//! for the settings we recommend where the paper's own leave something to be wanted.
//!
//! ```toml
//! [preset]
//! name = "steady"
//! description = "what it changes and why"
//!
//! [learner]                 # any [learner] key of a scenario
//! mean_bound = "tanh"
//! ```
//!
//! A preset is applied as `--set learner.<key>=<value>` overrides placed before the command
//! line's own `--set`s (which therefore win), and before an experiment setting's `set`. It may
//! hold `[learner]` keys only: the task, its demonstrations and the budget belong to the
//! scenario, so that one preset means the same change on every task. The run folder's resolved
//! scenario records every value, so a run resumes without its preset.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::{LearnerConfig, Override, ScenarioError};

/// A validated preset: its name, what it is for, and the overrides it stands for.
#[derive(Clone, Debug, PartialEq)]
pub struct Preset {
    pub file: PathBuf,
    pub name: String,
    pub description: String,
    /// `learner.<key>` overrides, in the file's key order.
    pub overrides: Vec<Override>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PresetMeta {
    name: String,
    #[serde(default)]
    description: String,
}

impl Preset {
    /// Read and validate a preset file.
    pub fn load(path: &Path) -> Result<Preset, ScenarioError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io { what: "preset file", file: path.to_path_buf(), source: e })?;
        Preset::parse(&text, path)
    }

    /// Parse preset text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &Path) -> Result<Preset, ScenarioError> {
        let file = origin.to_path_buf();
        let key_error = |key: &str, message: String| ScenarioError::Key { file: file.clone(), key: key.to_string(), message };
        let mut document: toml::Table =
            text.parse().map_err(|e: toml::de::Error| ScenarioError::Syntax { file: file.clone(), message: e.to_string().trim_end().to_string() })?;
        if let Some(unknown) = document.keys().find(|k| !["preset", "learner"].contains(&k.as_str())) {
            let why = if ["task", "demos", "train", "scenario"].contains(&unknown.as_str()) {
                "a preset holds [learner] keys only (the task, demonstrations and budget belong to the scenario)"
            } else {
                "unknown table, expected [preset] and [learner]"
            };
            return Err(key_error(unknown, why.into()));
        }
        let meta = document.remove("preset").ok_or_else(|| key_error("preset", "missing: a preset needs a [preset] table with a `name`".into()))?;
        let meta: PresetMeta = crate::strict(meta, "preset").map_err(|(k, m)| key_error(&k, m))?;
        let learner = match document.remove("learner") {
            Some(toml::Value::Table(t)) if !t.is_empty() => t,
            Some(toml::Value::Table(_)) | None => return Err(key_error("learner", "missing: a preset needs a [learner] table with at least one key".into())),
            Some(other) => return Err(key_error("learner", format!("expected a table, found {}", crate::with_article(other.type_str())))),
        };
        // The keys and their types are checked here, against any task's defaults, so that a typo
        // names the preset rather than the scenario it is laid over; ranges are checked again
        // with the scenario.
        let checked: LearnerConfig =
            crate::resolve(&LearnerConfig::paper_for(""), Some(toml::Value::Table(learner.clone())), "learner").map_err(|(k, m)| key_error(&k, m))?;
        checked.validate().map_err(|(k, m)| key_error(&format!("learner.{k}"), m))?;
        let overrides = learner.into_iter().map(|(key, value)| Override { key: format!("learner.{key}"), value }).collect();
        Ok(Preset { file, name: meta.name, description: meta.description, overrides })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{MeanBound, Scenario};

    const BASE: &str = "[task]\nkind = \"po-mountain-car-continuous\"\n";

    fn parse(text: &str) -> Result<Preset, String> {
        Preset::parse(text, Path::new("steady.toml")).map_err(|e| e.to_string())
    }

    #[test]
    fn overrides_lay_the_learner_keys_over_a_scenario_and_set_wins() {
        let preset = parse("[preset]\nname = \"steady\"\n[learner]\nmean_bound = \"tanh\"\ndemo_share = 0.25\n").unwrap();
        assert_eq!(preset.name, "steady");
        let keys: Vec<&str> = preset.overrides.iter().map(|o| o.key.as_str()).collect();
        assert_eq!(keys, ["learner.demo_share", "learner.mean_bound"]);
        let mut overrides = preset.overrides.clone();
        overrides.push("learner.demo_share=0.5".parse().unwrap());
        let scenario = Scenario::parse(BASE, Path::new("base.toml"), &overrides).unwrap();
        assert_eq!(scenario.learner.mean_bound, MeanBound::Tanh);
        assert_eq!(scenario.learner.demo_share, 0.5);
    }

    #[test]
    fn bad_presets_name_the_file_and_the_key() {
        let cases = [
            ("[learner]\nmean_bound = \"tanh\"\n", "key `preset`: missing"),
            ("[preset]\nname = \"p\"\n", "key `learner`: missing"),
            ("[preset]\nname = \"p\"\n[learner]\n", "key `learner`: missing"),
            ("[preset]\nname = \"p\"\n[learner]\nmean_bund = \"tanh\"\n", "key `learner.mean_bund`"),
            ("[preset]\nname = \"p\"\n[learner]\ndemo_share = \"a lot\"\n", "key `learner.demo_share`"),
            ("[preset]\nname = \"p\"\n[learner]\ndemo_share = 2.0\n", "key `learner.demo_share`"),
            ("[preset]\nname = \"p\"\n[learner]\ngamma = 0.9\n[train]\nepisodes = 3\n", "key `train`: a preset holds [learner] keys only"),
            ("[preset]\nname = \"p\"\ncolour = 1\n[learner]\ngamma = 0.9\n", "key `preset.colour`"),
            ("[preset\n", "not valid TOML"),
        ];
        for (text, expected) in cases {
            let message = parse(text).expect_err(text);
            assert!(message.starts_with("steady.toml: "), "{message}");
            assert!(message.contains(expected), "{text:?}: {message}");
        }
        let missing = Preset::load(Path::new("/no/such/preset.toml")).unwrap_err().to_string();
        assert!(missing.contains("cannot read preset file /no/such/preset.toml"), "{missing}");
    }

    #[test]
    fn the_bundled_presets_load() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/presets");
        let mut found = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                let preset = Preset::load(&path).unwrap_or_else(|e| panic!("{e}"));
                assert!(!preset.description.is_empty(), "{}: say what the preset is for", path.display());
                found += 1;
            }
        }
        assert!(found >= 1, "no preset in {}", dir.display());
    }
}
