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
//! [[setting]]                             # a preset (scenarios/presets/), under its own `set`
//! label = "steady"
//! preset = "../presets/steady.toml"       # relative to this file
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

use crate::{Override, Preset, Scenario, ScenarioError};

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
    /// A preset file (relative to the experiment file) laid under this setting's `set`.
    preset: Option<String>,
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
    #[serde(default)]
    finding: Vec<FindingTable>,
}

/// `[[finding]]`: one result the paper reports, as a test on this experiment's runs. Exactly
/// one of `better`/`worse`, `alike`, `setting` (with `at_least` and/or `at_most`) or
/// `priority` (with `by_episode`) says which test.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FindingTable {
    claim: String,
    measure: Option<Measure>,
    better: Option<String>,
    worse: Option<String>,
    alike: Option<Vec<String>>,
    no_worse: Option<String>,
    than: Option<String>,
    setting: Option<String>,
    at_least: Option<f64>,
    at_most: Option<f64>,
    #[serde(default)]
    every_run: bool,
    #[serde(default)]
    above_demonstration: bool,
    priority: Option<String>,
    by_episode: Option<u32>,
}

/// A per-run number a finding compares (each run's value, then mean ± standard error over runs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Measure {
    /// Mean success % over all episodes (the area under the success curve per episode).
    Auc,
    /// Success % over the last `window` episodes.
    FinalSuccess,
    /// Mean return over the last `window` episodes.
    FinalReturn,
    /// Mean return over all episodes.
    MeanReturn,
    /// The highest success % of any `window`-episode stretch (0: never succeeded).
    BestSuccess,
    /// Evaluation success % (the policy's mean action) over the evaluations in the last `window`
    /// episodes.
    FinalEvalSuccess,
    /// The lowest evaluation success % from the run's first evaluation at ≥ 90% on (0 when no
    /// evaluation reached 90%): whether a run keeps what it learned (the stability issue's
    /// acceptance, "never below 80% after the first evaluation at 90%", is `at_least = 80`).
    KeptEvalSuccess,
    /// Mean evaluation success % over all of a run's evaluations: how soon and how well the
    /// policy's mean succeeds (on SequentialTouch it lags the exploring episodes by hundreds).
    EvalAuc,
}

impl Measure {
    pub fn name(self) -> &'static str {
        match self {
            Measure::Auc => "mean success % over all episodes",
            Measure::FinalSuccess => "final success %",
            Measure::FinalReturn => "final return",
            Measure::MeanReturn => "mean return over all episodes",
            Measure::BestSuccess => "best windowed success %",
            Measure::FinalEvalSuccess => "final evaluation success %",
            Measure::KeptEvalSuccess => "lowest evaluation success % after the first at 90%",
            Measure::EvalAuc => "mean evaluation success % over all evaluations",
        }
    }
}

/// How a finding is tested; settings are indices into [`Experiment::settings`].
#[derive(Clone, Debug, PartialEq)]
pub enum FindingTest {
    /// `better`'s mean exceeds `worse`'s by more than two standard errors of the difference.
    Better { better: usize, worse: usize },
    /// Every pair differs by at most two standard errors of the difference.
    Alike { settings: Vec<usize> },
    /// `setting`'s mean is not below `than`'s by more than two standard errors of the difference
    /// (a remedy that must not cost what the paper's settings reach).
    NoWorse { setting: usize, than: usize },
    /// The setting's mean (or, with `every_run`, each of its runs) lies within the bounds;
    /// with `above_demonstration`, above the demonstrations' mean return as well.
    Level { setting: usize, at_least: Option<f64>, at_most: Option<f64>, every_run: bool, above_demonstration: bool },
    /// The average demonstration priority starts well above the experience priority (at least
    /// twice, over the first window) and the two have met (ratio at most 1.5) by `by_episode`.
    PriorityConverges { setting: usize, by_episode: u32 },
}

/// A result of the paper (docs/algorithm.md, "What the paper reports") and how to check it.
#[derive(Clone, Debug, PartialEq)]
pub struct Finding {
    pub claim: String,
    pub measure: Measure,
    pub test: FindingTest,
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
    pub findings: Vec<Finding>,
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

/// Each seed once: a repeated seed would run (and count) the same run twice.
fn check_distinct_seeds(seeds: &[u64]) -> Result<(), String> {
    for (i, seed) in seeds.iter().enumerate() {
        if seeds[..i].contains(seed) {
            return Err(format!("seed {seed} is listed twice; expected each seed once"));
        }
    }
    Ok(())
}

/// The setting a finding names: its whole label, or the label of a `[[setting]]` that the grid
/// crosses with exactly one value (`"READER"` for `"READER, demos.count=64"`).
fn setting_named(name: &str, settings: &[Setting]) -> Result<usize, String> {
    if let Some(i) = settings.iter().position(|s| s.label == name) {
        return Ok(i);
    }
    let prefixed: Vec<usize> = settings.iter().enumerate().filter(|(_, s)| s.label.starts_with(&format!("{name}, "))).map(|(i, _)| i).collect();
    match prefixed[..] {
        [i] => Ok(i),
        _ => Err(format!(
            "no single setting is named `{name}`; the settings are: {}",
            settings.iter().map(|s| format!("`{}`", s.label)).collect::<Vec<_>>().join(", ")
        )),
    }
}

fn finding(f: &FindingTable, settings: &[Setting]) -> Result<Finding, (&'static str, String)> {
    let named = |key: &'static str, name: &str| setting_named(name, settings).map_err(|m| (key, m));
    let tests =
        [f.better.is_some() || f.worse.is_some(), f.alike.is_some(), f.no_worse.is_some() || f.than.is_some(), f.setting.is_some(), f.priority.is_some()];
    if tests.iter().filter(|&&t| t).count() != 1 {
        return Err((
            "claim",
            "expected exactly one test: `better` and `worse`, `alike`, `no_worse` and `than`, `setting` (with `at_least`/`at_most`), or `priority` (with `by_episode`)"
                .into(),
        ));
    }
    let test = if let Some(better) = &f.better {
        let worse = f.worse.as_deref().ok_or(("worse", "`better` needs `worse`".to_string()))?;
        FindingTest::Better { better: named("better", better)?, worse: named("worse", worse)? }
    } else if f.worse.is_some() {
        return Err(("better", "`worse` needs `better`".into()));
    } else if let Some(setting) = &f.no_worse {
        let than = f.than.as_deref().ok_or(("than", "`no_worse` needs `than`".to_string()))?;
        FindingTest::NoWorse { setting: named("no_worse", setting)?, than: named("than", than)? }
    } else if f.than.is_some() {
        return Err(("no_worse", "`than` needs `no_worse`".into()));
    } else if let Some(alike) = &f.alike {
        if alike.len() < 2 {
            return Err(("alike", "expected at least two settings".into()));
        }
        FindingTest::Alike { settings: alike.iter().map(|n| named("alike", n)).collect::<Result<_, _>>()? }
    } else if let Some(setting) = &f.setting {
        if f.at_least.is_none() && f.at_most.is_none() && !f.above_demonstration {
            return Err(("setting", "expected `at_least`, `at_most` and/or `above_demonstration = true`".into()));
        }
        FindingTest::Level {
            setting: named("setting", setting)?,
            at_least: f.at_least,
            at_most: f.at_most,
            every_run: f.every_run,
            above_demonstration: f.above_demonstration,
        }
    } else {
        let priority = f.priority.as_deref().unwrap_or_default();
        let by_episode = f.by_episode.ok_or(("by_episode", "`priority` needs `by_episode`".to_string()))?;
        FindingTest::PriorityConverges { setting: named("priority", priority)?, by_episode }
    };
    Ok(Finding { claim: f.claim.clone(), measure: f.measure.unwrap_or(Measure::Auc), test })
}

impl Experiment {
    /// Read, expand and validate an experiment file. `quick` applies its `[quick]` table.
    pub fn load(path: &Path, quick: bool) -> Result<Experiment, ScenarioError> {
        let file = path.to_path_buf();
        let text = std::fs::read_to_string(path).map_err(|e| ScenarioError::Io { what: "experiment file", file: file.clone(), source: e })?;
        let key_error = |key: &str, message: String| ScenarioError::Key { file: file.clone(), key: key.to_string(), message };
        let deserializer =
            toml::Deserializer::parse(&text).map_err(|e| ScenarioError::Syntax { file: file.clone(), message: e.to_string().trim_end().to_string() })?;
        let parsed: ExperimentFile =
            serde_path_to_error::deserialize(deserializer).map_err(|e| key_error(&e.path().to_string(), e.inner().message().to_string()))?;
        let table = parsed.experiment;
        // The name is a folder under the runs folder and the stem of the report's files.
        crate::check_file_name(&table.name).map_err(|m| key_error("experiment.name", m))?;
        if table.seeds.is_empty() {
            return Err(key_error("experiment.seeds", "expected at least one seed".into()));
        }
        check_distinct_seeds(&table.seeds).map_err(|m| key_error("experiment.seeds", m))?;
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
                if s.is_empty() {
                    return Err(key_error("quick.seeds", "expected at least one seed".into()));
                }
                check_distinct_seeds(&s).map_err(|m| key_error("quick.seeds", m))?;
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
            let mut named = Vec::new();
            for (i, s) in parsed.setting.iter().enumerate() {
                let mut overrides = match &s.preset {
                    None => Vec::new(),
                    Some(preset) => {
                        let preset = path.parent().unwrap_or(Path::new(".")).join(preset);
                        Preset::load(&preset).map_err(|e| key_error(&format!("setting[{i}].preset"), format!("setting `{}`: {e}", s.label)))?.overrides
                    }
                };
                overrides.extend(s.set.iter().map(|(k, v)| Override { key: k.clone(), value: v.clone() }));
                named.push((s.label.clone(), overrides));
            }
            named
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
                // The slug is a folder of the experiment's runs: a label of dots alone, or of
                // nothing a folder name keeps, would name the experiment's folder or its parent.
                crate::check_file_name(&slug).map_err(|m| {
                    key_error(if named.len() > 1 { "setting" } else { "grid" }, format!("setting `{label}` gives the folder name {slug:?}: {m}"))
                })?;
                if settings.iter().any(|s: &Setting| s.slug == slug) {
                    return Err(key_error("setting", format!("two settings are both named `{label}`")));
                }
                settings.push(Setting { label, slug, overrides: all });
            }
        }
        let findings = parsed
            .finding
            .iter()
            .enumerate()
            .map(|(i, f)| finding(f, &settings).map_err(|(key, message)| key_error(&format!("finding[{i}].{key}"), message)))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Experiment {
            findings,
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
    fn findings_name_settings_by_label() {
        let head = "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0]\n[grid]\n\"demos.count\" = [64]\n[[setting]]\nlabel = \"READER\"\n[[setting]]\nlabel = \"RDPGfD\"\nset = { \"learner.algorithm\" = \"rdpgfd\" }\n";
        let path = write(
            "findings",
            &format!(
                "{head}[[finding]]\nclaim = \"READER beats RDPGfD\"\nbetter = \"READER\"\nworse = \"RDPGfD, demos.count=64\"\n[[finding]]\nclaim = \"c\"\nmeasure = \"final-return\"\nsetting = \"READER\"\nat_least = 90\nevery_run = true\n"
            ),
        );
        let e = Experiment::load(&path, false).unwrap();
        assert_eq!(e.findings[0].test, FindingTest::Better { better: 0, worse: 1 });
        assert_eq!(e.findings[0].measure, Measure::Auc);
        assert_eq!(e.findings[1].test, FindingTest::Level { setting: 0, at_least: Some(90.0), at_most: None, every_run: true, above_demonstration: false });
        let path = write("findings-no-worse", &format!("{head}[[finding]]\nclaim = \"c\"\nno_worse = \"READER\"\nthan = \"RDPGfD\"\n"));
        assert_eq!(Experiment::load(&path, false).unwrap().findings[0].test, FindingTest::NoWorse { setting: 0, than: 1 });
        let path = write("findings-than", &format!("{head}[[finding]]\nclaim = \"c\"\nthan = \"RDPGfD\"\n"));
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("finding[0].no_worse") && message.contains("`than` needs `no_worse`"), "{message}");
        let path = write("findings-bad", &format!("{head}[[finding]]\nclaim = \"c\"\nbetter = \"DDPG\"\nworse = \"READER\"\n"));
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("finding[0].better") && message.contains("DDPG") && message.contains("`READER, demos.count=64`"), "{message}");
        let path =
            write("findings-two", &format!("{head}[[finding]]\nclaim = \"c\"\nsetting = \"READER\"\nat_most = 1\npriority = \"READER\"\nby_episode = 9\n"));
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("finding[0].claim") && message.contains("exactly one test"), "{message}");
    }

    #[test]
    fn a_setting_s_preset_lies_under_its_set() {
        let path = write(
            "preset",
            "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0]\n[[setting]]\nlabel = \"steady\"\npreset = \"steady.toml\"\nset = { \"learner.demo_share\" = 0.5 }\n",
        );
        std::fs::write(
            path.with_file_name("steady.toml"),
            "[preset]\nname = \"steady\"\ndescription = \"d\"\n[learner]\nmean_bound = \"tanh\"\ndemo_share = 0.25\n",
        )
        .unwrap();
        let e = Experiment::load(&path, false).unwrap();
        let s = e.scenario_for(&e.settings[0]).unwrap();
        assert_eq!((s.learner.mean_bound, s.learner.demo_share), (crate::MeanBound::Tanh, 0.5));
        std::fs::write(path.with_file_name("steady.toml"), "[preset]\nname = \"steady\"\n[learner]\nmean_bund = \"tanh\"\n").unwrap();
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("setting[0].preset") && message.contains("steady.toml: key `learner.mean_bund`"), "{message}");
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

    /// The name is a folder under the runs folder: `../../x` once put the reports outside it.
    #[test]
    fn names_that_are_not_plain_file_names_are_refused() {
        let long = "x".repeat(101);
        for bad in ["../../x", "a/b", "a\\\\b", "..", ".", "", "a\\u0007b", long.as_str()] {
            let path = write("bad-name", &format!("[experiment]\nname = \"{bad}\"\nscenario = \"base.toml\"\nseeds = [0]\n"));
            let message = Experiment::load(&path, false).unwrap_err().to_string();
            assert!(message.contains("experiment.toml") && message.contains("experiment.name") && message.contains("plain file name"), "{bad}: {message}");
        }
        let path = write("good-name", &format!("[experiment]\nname = \"{}\"\nscenario = \"base.toml\"\nseeds = [0]\n", "x".repeat(100)));
        Experiment::load(&path, false).unwrap();
    }

    /// A setting's slug is a folder of runs: labels that give `..` or nothing are refused.
    #[test]
    fn labels_that_give_no_folder_name_are_refused() {
        for label in ["..", "!!!", "."] {
            let path = write(
                "bad-label",
                &format!("[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0]\n[[setting]]\nlabel = \"{label}\"\n[[setting]]\nlabel = \"b\"\n"),
            );
            let message = Experiment::load(&path, false).unwrap_err().to_string();
            assert!(
                message.contains("key `setting`") && message.contains(&format!("setting `{label}`")) && message.contains("plain file name"),
                "{label}: {message}"
            );
        }
    }

    /// `seeds = [0, 0]` once ran and counted one run twice.
    #[test]
    fn repeated_seeds_are_refused() {
        let path = write("seeds", "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0, 3, 0]\n");
        let message = Experiment::load(&path, false).unwrap_err().to_string();
        assert!(message.contains("experiment.seeds") && message.contains("seed 0 is listed twice"), "{message}");
        let path = write("quick-seeds", "[experiment]\nname = \"t\"\nscenario = \"base.toml\"\nseeds = [0, 1]\n[quick]\nseeds = [4, 4]\n");
        assert_eq!(Experiment::load(&path, false).unwrap().seeds, [0, 1]);
        let message = Experiment::load(&path, true).unwrap_err().to_string();
        assert!(message.contains("quick.seeds") && message.contains("seed 4 is listed twice"), "{message}");
    }
}
