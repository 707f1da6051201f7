//! `readerlab experiment`: every run of an experiment file on local worker processes (or as a
//! Slurm job array), then its figures and report.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};
use readerlab_experiment::{Run, Status, adopt, check_scenario, extend, find_same_run, find_shorter_run, lock, plan, prepare, root, status, train_args};
use readerlab_scenario::experiment::Experiment;

use crate::{CommandResult, failure::Failure};

/// Run an experiment: a grid of training runs over settings and seeds. Finished runs are
/// skipped, interrupted ones resume, runs another process is carrying out are waited for; at the
/// end the figures (PNG, SVG) and a markdown report are written.
#[derive(clap::Args)]
pub struct Args {
    /// The experiment file (scenarios/experiments/*.toml).
    file: PathBuf,
    /// Worker processes (each a `readerlab train` on one thread).
    #[arg(long, default_value_t = 1)]
    jobs: usize,
    /// The experiment's [quick] variant: fewer seeds and episodes, for smoke tests.
    #[arg(long)]
    quick: bool,
    /// Where run folders go: <RUNS>/experiments/<name>/<setting>/seed-<s>.
    #[arg(long, default_value = "runs")]
    runs: PathBuf,
    /// Where figures and the report go (default: <RUNS>/experiments/<name>/report).
    #[arg(long, value_name = "DIR")]
    report: Option<PathBuf>,
    /// Only summarise the runs already there (no training).
    #[arg(long, conflicts_with_all = ["slurm", "run"])]
    report_only: bool,
    /// Write a Slurm job array script (one array task per run) instead of running locally.
    #[arg(long)]
    slurm: bool,
    /// With --slurm: submit the script with sbatch.
    #[arg(long, requires = "slurm")]
    submit: bool,
    /// Carry out only run INDEX of the plan (what each Slurm array task does).
    #[arg(long, value_name = "INDEX", conflicts_with = "slurm")]
    run: Option<usize>,
    /// List the runs and their status, then stop; on stderr, what the unfinished runs will take at
    /// the wall time of their setting's finished runs.
    #[arg(long, conflicts_with_all = ["slurm", "run", "report_only"])]
    list: bool,
}

pub fn run(args: Args) -> CommandResult {
    let experiment = Experiment::load(&args.file, args.quick).map_err(Failure::input)?;
    let root = root(&experiment, &args.runs);
    let runs = plan(&experiment, &root);
    let binary = std::env::current_exe().map_err(|e| Failure::internal(format!("cannot find the readerlab binary: {e}")))?;
    if args.list {
        for (i, r) in runs.iter().enumerate() {
            crate::out!("{i}\t{}\t{}\tseed {}\t{}", status(r, experiment.episodes), experiment.settings[r.setting].label, r.seed, r.dir.display());
        }
        // The total goes to stderr: the listing stays one tab-separated line per run for scripts.
        let is_copy = |r: &Run| {
            root.parent()
                .zip(experiment.scenario_for(&experiment.settings[r.setting]).ok())
                .is_some_and(|(experiments, scenario)| find_same_run(experiments, &scenario, r.seed, experiment.episodes, &r.dir).is_some())
        };
        let left = readerlab_experiment::cost::remaining(&experiment, &runs, is_copy).map_err(Failure::input)?;
        crate::note!("{}", left.describe());
        return Ok(());
    }
    if let Some(index) = args.run {
        let run = runs.get(index).ok_or_else(|| Failure::input(format!("--run {index}: the experiment has runs 0..{}", runs.len())))?;
        check_runs(&experiment, std::slice::from_ref(run))?;
        // One Slurm array task is one run: a run another process holds is not this task's to wait for.
        return match carry_out(&binary, &experiment, run, &root)? {
            Carried::Done => Ok(()),
            Carried::LeftTo(message) => Err(Failure::input(message)),
        };
    }
    check_runs(&experiment, &runs)?;
    if args.slurm {
        return slurm(&experiment, &binary, &args, &root, runs.len());
    }
    if !args.report_only {
        run_all(&binary, &experiment, &runs, &root, args.jobs.max(1))?;
    }
    let out = args.report.clone().unwrap_or_else(|| root.join("report"));
    let summaries = readerlab_experiment::summary::summarise(&experiment, &runs).map_err(Failure::input)?;
    let reference = demonstration_line(&experiment)?;
    let written = readerlab_experiment::report::write(&experiment, &summaries, &reference, &out).map_err(Failure::internal)?;
    for path in written {
        crate::note!("wrote {}", path.display());
    }
    Ok(())
}

/// Before anything trains or is summarised: a run folder made with another scenario (the file
/// changed since) would otherwise be skipped or resumed as its setting's run. A folder without a
/// checkpoint is started afresh, whatever made it.
fn check_runs(experiment: &Experiment, runs: &[Run]) -> CommandResult {
    let stale: Vec<String> = runs
        .iter()
        .filter(|r| status(r, experiment.episodes) != Status::New)
        .filter_map(|r| experiment.scenario_for(&experiment.settings[r.setting]).map_err(|e| e.to_string()).and_then(|s| check_scenario(r, &s)).err())
        .collect();
    match stale.first() {
        None => Ok(()),
        Some(first) => Err(Failure::input(format!("{} of {} runs do not match the experiment file; first: {first}", stale.len(), runs.len()))),
    }
}

/// What became of a run this process was handed.
enum Carried {
    /// Finished (here, before, or copied from the same run of another experiment).
    Done,
    /// Another live readerlab process holds the run's lock (the message says which).
    LeftTo(String),
}

/// How often a process waiting for another's runs looks at their locks.
const WAIT_POLL: std::time::Duration = std::time::Duration::from_secs(2);

/// Run one run to its budget (skip it if finished; [`check_runs`] first). Its output goes to
/// `<root>/logs/`.
fn carry_out(binary: &Path, experiment: &Experiment, run: &Run, root: &Path) -> Result<Carried, Failure> {
    let setting = &experiment.settings[run.setting];
    if status(run, experiment.episodes) == Status::Finished {
        return Ok(Carried::Done);
    }
    let held = match lock(run).map_err(|e| Failure::internal(format!("{}: cannot lock the run: {e}", run.dir.display())))? {
        Ok(held) => held,
        Err(holder) => {
            return Ok(Carried::LeftTo(format!(
                "{} is being carried out by another readerlab process (`{holder}` in {}.lock); left to it (delete the lock file if no such process runs)",
                run.dir.display(),
                run.dir.display()
            )));
        }
    };
    // Read again under the lock: another process may have finished it meanwhile.
    let mut state = status(run, experiment.episodes);
    if state == Status::Finished {
        return Ok(Carried::Done);
    }
    prepare(run, &state).map_err(|e| Failure::internal(format!("{}: {e}", run.dir.display())))?;
    if state == Status::New
        && let Some(experiments) = root.parent()
        && let Ok(scenario) = experiment.scenario_for(setting)
    {
        if let Some(same) = find_same_run(experiments, &scenario, run.seed, experiment.episodes, &run.dir) {
            return adopt(&same, &run.dir)
                .map(|()| Carried::Done)
                .map_err(|e| Failure::internal(format!("cannot copy the finished run {} into {}: {e}", same.display(), run.dir.display())));
        }
        // The same run with a shorter budget trains on instead of starting again.
        if let Some(shorter) = find_shorter_run(experiments, &scenario, run.seed, &run.dir) {
            let raise =
                |copy: &Path| readerlab_learn::train::extend_budget(copy, experiment.episodes).map(|_| ()).map_err(|e| std::io::Error::other(e.to_string()));
            extend(&shorter, &run.dir, raise)
                .map_err(|e| Failure::internal(format!("cannot extend the finished run {} into {}: {e}", shorter.display(), run.dir.display())))?;
            state = status(run, experiment.episodes);
        }
    }
    let logs = root.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| Failure::internal(format!("{}: {e}", logs.display())))?;
    let log_path = logs.join(format!("{}-seed-{}.log", setting.slug, run.seed));
    let log = std::fs::OpenOptions::new().create(true).append(true).open(&log_path).map_err(|e| Failure::internal(format!("{}: {e}", log_path.display())))?;
    let err = log.try_clone().map_err(|e| Failure::internal(format!("{}: {e}", log_path.display())))?;
    let mut child = Command::new(binary)
        .args(train_args(experiment, setting, run, state))
        .stdin(Stdio::null())
        .stdout(log)
        .stderr(err)
        .spawn()
        .map_err(|e| Failure::internal(format!("cannot start {}: {e}", binary.display())))?;
    held.add_process(child.id()).map_err(|e| Failure::internal(format!("{}: cannot write the run's lock: {e}", run.dir.display())))?;
    let outcome = child.wait().map_err(|e| Failure::internal(format!("waiting for {}: {e}", binary.display())))?;
    if outcome.code() == Some(130) {
        return Err(Failure::input(format!(
            "run `{}` seed {} was stopped (Ctrl-C) after writing a checkpoint; run the experiment again to resume it",
            setting.label, run.seed
        )));
    }
    if !outcome.success() {
        let message = format!("run `{}` seed {} failed ({outcome}); see {}", setting.label, run.seed, log_path.display());
        // The run's own exit code says whether its input or the machine failed it.
        return Err(if outcome.code() == Some(1) { Failure::internal(message) } else { Failure::input(message) });
    }
    Ok(Carried::Done)
}

fn run_all(binary: &Path, experiment: &Experiment, runs: &[Run], root: &Path, jobs: usize) -> CommandResult {
    let pending: Vec<&Run> = runs.iter().filter(|r| status(r, experiment.episodes) != Status::Finished).collect();
    // Before the first line of progress: a folder that cannot be made fails once, not per run.
    std::fs::create_dir_all(root).map_err(|e| Failure::internal(format!("{}: cannot create the experiment folder: {e}", root.display())))?;
    crate::note!(
        "experiment {}: {} runs, {} finished, {} to do on {jobs} workers ({})",
        experiment.name,
        runs.len(),
        runs.len() - pending.len(),
        pending.len(),
        root.display()
    );
    let bar = ProgressBar::new(runs.len() as u64);
    bar.set_style(ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} runs {msg}").expect("a valid template").progress_chars("=> "));
    bar.set_position((runs.len() - pending.len()) as u64);
    let next = AtomicUsize::new(0);
    let failures = Mutex::new(Vec::new());
    let held_elsewhere = Mutex::new(Vec::new());
    // A run that could not be carried out counts as done (its failure is reported at the end).
    let settle = |outcome: Result<Carried, Failure>| match outcome {
        Ok(Carried::Done) => {
            bar.inc(1);
            None
        }
        Ok(Carried::LeftTo(message)) => Some(message),
        Err(failure) => {
            say(&bar, failure.message());
            failures.lock().expect("no worker panics holding it").push(failure);
            bar.inc(1);
            None
        }
    };
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(pending.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::SeqCst);
                    let Some(run) = pending.get(i) else { break };
                    if let Some(message) = settle(carry_out(binary, experiment, run, root)) {
                        held_elsewhere.lock().expect("no worker panics holding it").push((*run, message));
                    }
                }
            });
        }
    });
    // Runs another process (a second `readerlab experiment` of the same file) was carrying out:
    // wait for them, so that every process ends with the whole grid and a report over all of it;
    // one that the other process left unfinished (it was stopped) is carried on here.
    let mut held_elsewhere = held_elsewhere.into_inner().expect("no worker panicked");
    if let Some((_, first)) = held_elsewhere.first() {
        say(&bar, &format!("waiting for {} run(s) being carried out by another process; first: {first}", held_elsewhere.len()));
    }
    while !held_elsewhere.is_empty() {
        std::thread::sleep(WAIT_POLL);
        held_elsewhere.retain(|(run, _)| settle(carry_out(binary, experiment, run, root)).is_some());
    }
    bar.finish();
    let failures = failures.into_inner().expect("no worker panicked");
    if let Some(first) = failures.first() {
        let message = format!("{} of {} runs failed; first: {}", failures.len(), pending.len(), first.message());
        return Err(if matches!(first, Failure::Internal(_)) { Failure::internal(message) } else { Failure::input(message) });
    }
    Ok(())
}

/// A line above the progress bar, or on stderr when there is no bar (not a terminal: a log file),
/// where indicatif would drop it.
fn say(bar: &ProgressBar, line: &str) {
    if bar.is_hidden() { crate::note!("{line}") } else { bar.println(line) }
}

fn slurm(experiment: &Experiment, binary: &Path, args: &Args, root: &Path, count: usize) -> CommandResult {
    let workdir = std::env::current_dir().map_err(Failure::output)?;
    let absolute = |p: &Path| if p.is_absolute() { p.to_path_buf() } else { workdir.join(p) };
    let mut absolute_experiment = experiment.clone();
    absolute_experiment.file = absolute(&experiment.file);
    let runs_dir = absolute(&args.runs);
    let script = readerlab_experiment::slurm_script(&absolute_experiment, binary, &runs_dir, count, &workdir);
    let dir = absolute(root).join("slurm");
    std::fs::create_dir_all(&dir).map_err(Failure::output)?;
    let path = dir.join("array.sh");
    readerlab_io::write_atomic(&path, script.as_bytes()).map_err(Failure::output)?;
    crate::out!("{}", path.display());
    if args.submit {
        let output = Command::new("sbatch")
            .arg("--parsable")
            .arg(&path)
            .output()
            .map_err(|e| Failure::input(format!("cannot run sbatch (is Slurm installed here?): {e}")))?;
        if !output.status.success() {
            return Err(Failure::input(format!("sbatch refused {}: {}", path.display(), String::from_utf8_lossy(&output.stderr).trim())));
        }
        crate::out!("submitted job {}", String::from_utf8_lossy(&output.stdout).trim());
    }
    Ok(())
}

/// The demonstrations' mean return, for experiments that draw it (the sub-optimal one).
fn demonstration_line(experiment: &Experiment) -> Result<Vec<(String, f64)>, Failure> {
    if !experiment.demonstration_line {
        return Ok(Vec::new());
    }
    let Some(setting) = experiment.settings.first() else { return Ok(Vec::new()) };
    let scenario = experiment.scenario_for(setting).map_err(Failure::input)?;
    let demos = readerlab_demos::record_set(&scenario.task, &scenario.demos).map_err(Failure::input)?;
    if demos.is_empty() {
        return Ok(Vec::new());
    }
    let mean = demos.iter().map(|d| d.episode_return()).sum::<f64>() / demos.len() as f64;
    let episodes = if demos.len() == 1 { "1 episode".to_string() } else { format!("{} episodes", demos.len()) };
    Ok(vec![(format!("demonstration return ({episodes})"), mean)])
}
