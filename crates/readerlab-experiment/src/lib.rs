//! Experiments: the grid of runs an experiment file describes, run on local worker processes or
//! as a Slurm job array, then summarised as curves (mean ± standard error over seeds, per
//! episode), PNG/SVG plots and a markdown report.
//!
//! Every run is a plain `readerlab train` in its own run folder
//! (`<root>/<setting>/seed-<s>/`), so a finished run is skipped, an interrupted one resumes from
//! its checkpoint, and the local and the Slurm engine produce the same folders.

pub mod curves;
pub mod findings;
pub mod plot;
pub mod report;

use std::path::{Path, PathBuf};

use readerlab_scenario::experiment::{Experiment, Setting};

/// One run of an experiment.
#[derive(Clone, Debug)]
pub struct Run {
    pub setting: usize,
    pub seed: u64,
    pub dir: PathBuf,
}

/// Where a run stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Status {
    /// Its checkpoint has the whole episode budget.
    Finished,
    /// It has a checkpoint short of the budget: resume it.
    Interrupted { episode: u32 },
    /// Nothing usable yet (a folder without a checkpoint is started afresh).
    New,
}

impl std::fmt::Display for Status {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Status::Finished => f.write_str("Finished"),
            Status::Interrupted { episode } => write!(f, "Interrupted at episode {episode}"),
            Status::New => f.write_str("New"),
        }
    }
}

/// The folder an experiment's runs go into: `<runs>/experiments/<name>` (`-quick` for the quick
/// variant).
pub fn root(experiment: &Experiment, runs: &Path) -> PathBuf {
    let name = if experiment.quick { format!("{}-quick", experiment.name) } else { experiment.name.clone() };
    runs.join("experiments").join(name)
}

/// Every run of the experiment, setting by setting, seed by seed.
pub fn plan(experiment: &Experiment, root: &Path) -> Vec<Run> {
    let mut runs = Vec::new();
    for (i, setting) in experiment.settings.iter().enumerate() {
        for &seed in &experiment.seeds {
            runs.push(Run { setting: i, seed, dir: root.join(&setting.slug).join(format!("seed-{seed}")) });
        }
    }
    runs
}

/// Read a run's checkpoint state to see whether it finished.
pub fn status(run: &Run, episodes: u32) -> Status {
    for dir in ["checkpoint", "checkpoint.old"] {
        let state = run.dir.join(dir).join("state.json");
        if let Ok(text) = std::fs::read_to_string(&state)
            && let Ok(value) = serde_json::from_str::<serde_json::Value>(&text)
            && let Some(episode) = value.get("episode").and_then(|e| e.as_u64())
        {
            let episode = episode as u32;
            return if episode >= episodes { Status::Finished } else { Status::Interrupted { episode } };
        }
    }
    Status::New
}

/// The `readerlab` arguments that carry out a run: `train --resume DIR` for an interrupted run,
/// otherwise a fresh `train` of the setting's scenario (a stale folder without a checkpoint is
/// removed first by [`prepare`]).
pub fn train_args(experiment: &Experiment, setting: &Setting, run: &Run, status: Status) -> Vec<String> {
    let mut args = vec!["train".to_string()];
    match status {
        Status::Interrupted { .. } => {
            args.extend(["--resume".into(), run.dir.display().to_string()]);
        }
        _ => {
            args.push(experiment.scenario.display().to_string());
            args.extend(["--seed".into(), run.seed.to_string(), "--out".into(), run.dir.display().to_string()]);
            for o in &setting.overrides {
                args.extend(["--set".into(), format!("{}={}", o.key, o.value)]);
            }
        }
    }
    args.extend(["--quiet".into(), "--threads".into(), "1".into()]);
    args
}

/// Make a run's folder ready for [`train_args`]: a folder that holds no checkpoint (a run
/// killed before its first one) is removed so that the run starts afresh.
pub fn prepare(run: &Run, status: Status) -> std::io::Result<()> {
    if status == Status::New && run.dir.exists() {
        std::fs::remove_dir_all(&run.dir)?;
    }
    if let Some(parent) = run.dir.parent() {
        std::fs::create_dir_all(parent)?;
    }
    Ok(())
}

/// Shell-quote one argument (for the Slurm script).
fn quote(arg: &str) -> String {
    if arg.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:,+".contains(c)) {
        arg.to_string()
    } else {
        format!("'{}'", arg.replace('\'', "'\\''"))
    }
}

/// A Slurm job array for the experiment: one array task per run, each calling
/// `readerlab experiment FILE --run INDEX` (which decides at start whether to skip, resume or
/// start the run, so resubmitting the array finishes what is left). Returns the script.
pub fn slurm_script(experiment: &Experiment, binary: &Path, runs: &Path, count: usize, workdir: &Path) -> String {
    let mut command = vec![binary.display().to_string(), "experiment".into(), experiment.file.display().to_string(), "--runs".into(), runs.display().to_string()];
    if experiment.quick {
        command.push("--quick".into());
    }
    let command: Vec<String> = command.iter().map(|a| quote(a)).collect();
    format!(
        "#!/bin/bash\n\
         # readerlab {version}: experiment `{name}` ({count} runs) as a Slurm job array.\n\
         # Each array task is one run; finished runs are skipped and interrupted ones resume.\n\
         #SBATCH --job-name=readerlab-{name}\n\
         #SBATCH --array=0-{last}\n\
         #SBATCH --cpus-per-task=1\n\
         #SBATCH --output={logs}/%A_%a.out\n\
         set -euo pipefail\n\
         cd {workdir}\n\
         exec {command} --run \"$SLURM_ARRAY_TASK_ID\"\n",
        version = env!("CARGO_PKG_VERSION"),
        name = experiment.name,
        last = count.saturating_sub(1),
        logs = quote(&root(experiment, runs).join("slurm").display().to_string()),
        workdir = quote(&workdir.display().to_string()),
        command = command.join(" "),
    )
}
