//! Helpers for this crate's tests: experiments and run folders made in a temporary folder.

use std::path::Path;

use readerlab_scenario::experiment::{Experiment, Metric, Setting};

/// Seeds 0 and 1, a window of 2 episodes, one setting per label.
pub(crate) fn experiment(root: &Path, labels: &[&str], episodes: u32) -> Experiment {
    Experiment {
        file: root.join("e.toml"),
        name: "e".into(),
        description: String::new(),
        scenario: root.join("s.toml"),
        seeds: vec![0, 1],
        episodes,
        metric: Metric::Success,
        window: 2,
        demonstration_line: false,
        settings: labels.iter().map(|&l| Setting { label: l.into(), slug: l.into(), overrides: Vec::new() }).collect(),
        quick: false,
        findings: Vec::new(),
    }
}

/// A run folder whose checkpoint is at `episode`, with one metrics row per (return, success,
/// wall time so far).
pub(crate) fn write_run(dir: &Path, episode: u32, rows: &[(f64, f64, f64)]) {
    write_state(dir, episode);
    let mut csv = String::from("episode,return,success,demo_priority,experience_priority,wall_time_s\n");
    for (i, (ret, success, wall)) in rows.iter().enumerate() {
        csv.push_str(&format!("{},{ret},{success},,1.0,{wall}\n", i + 1));
    }
    std::fs::write(dir.join("metrics.csv"), csv).unwrap();
}

/// A checkpoint `state.json` at `episode` (all the record keeps of a checkpoint).
pub(crate) fn write_state(dir: &Path, episode: u32) {
    let state = readerlab_run::State {
        version: readerlab_run::VERSION.into(),
        seed: 0,
        episode,
        learning_steps: 0,
        env_steps: 0,
        rows: u64::from(episode),
        wall_time: 0.0,
        streams: [0; 4],
        demonstrations: 0,
        policy_hold: Default::default(),
    };
    std::fs::create_dir_all(dir.join("checkpoint")).unwrap();
    std::fs::write(dir.join("checkpoint/state.json"), state.to_json()).unwrap();
}
