//! The summary of an experiment: its figures and a markdown report with, per setting, episodes
//! to 50% and to 90% success, final success, area under the curve and wall time.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use readerlab_scenario::experiment::{Experiment, Metric};

use crate::findings::{self, RunStats};
use crate::curves::{Curve, RunMetrics, area_per_episode, first_reaching, mean_and_stderr, moving_mean, read_metrics};
use crate::plot::{Figure, Line};
use crate::{Run, Status, status};

/// One setting's numbers.
#[derive(Clone, Debug)]
pub struct SettingSummary {
    pub label: String,
    /// Finished runs (of all the seeds).
    pub finished: usize,
    pub seeds: usize,
    /// Each finished run's numbers, for the findings.
    pub per_run: Vec<RunStats>,
    /// Success percentage and return, moving window, mean ± stderr over runs.
    pub success: Curve,
    pub returns: Curve,
    pub demo_priority: Curve,
    pub experience_priority: Curve,
    pub to_50: Option<usize>,
    pub to_90: Option<usize>,
    /// Mean success (%) over the last window of episodes, and its standard error over runs.
    pub final_success: f64,
    pub final_success_stderr: f64,
    pub final_return: f64,
    /// Mean success (%) over all episodes (area under the success curve per episode).
    pub auc: f64,
    pub wall_time: f64,
}

/// Read every finished or interrupted run and summarise each setting.
pub fn summarise(experiment: &Experiment, runs: &[Run]) -> Result<Vec<SettingSummary>, String> {
    let window = experiment.window as usize;
    let mut out = Vec::new();
    for (i, setting) in experiment.settings.iter().enumerate() {
        let mine: Vec<&Run> = runs.iter().filter(|r| r.setting == i).collect();
        let mut metrics: Vec<RunMetrics> = Vec::new();
        let mut finished = 0;
        let mut per_run = Vec::new();
        for run in &mine {
            let s = status(run, experiment.episodes);
            let path = run.dir.join("metrics.csv");
            if s != Status::New && path.exists() {
                let m = read_metrics(&path)?;
                // Findings compare whole runs only: an interrupted run's numbers cover fewer
                // episodes (its curve still counts for the episodes it reached).
                if s == Status::Finished {
                    finished += 1;
                    per_run.push(RunStats::of(&m.success, &m.returns, window));
                }
                metrics.push(m);
            } else if s == Status::Finished {
                finished += 1;
            }
        }
        let smooth = |f: &dyn Fn(&RunMetrics) -> &Vec<f64>, scale: f64| -> Vec<Vec<f64>> { metrics.iter().map(|m| moving_mean(f(m), window).into_iter().map(|v| v * scale).collect()).collect() };
        let success = mean_and_stderr(&smooth(&|m| &m.success, 100.0));
        let returns = mean_and_stderr(&smooth(&|m| &m.returns, 1.0));
        let raw = |f: &dyn Fn(&RunMetrics) -> &Vec<f64>| -> Vec<Vec<f64>> { metrics.iter().map(|m| f(m).clone()).collect() };
        let demo_priority = mean_and_stderr(&raw(&|m| &m.demo_priority));
        let experience_priority = mean_and_stderr(&raw(&|m| &m.experience_priority));
        let finals: Vec<f64> = metrics.iter().map(|m| 100.0 * m.success.iter().rev().take(window).sum::<f64>() / m.success.len().min(window).max(1) as f64).collect();
        let final_curve = mean_and_stderr(&finals.iter().map(|&v| vec![v]).collect::<Vec<_>>());
        let final_returns: Vec<f64> = metrics.iter().map(|m| m.returns.iter().rev().take(window).sum::<f64>() / m.returns.len().min(window).max(1) as f64).collect();
        out.push(SettingSummary {
            label: setting.label.clone(),
            finished,
            seeds: mine.len(),
            per_run,
            to_50: first_reaching(&success.mean, 50.0, window),
            to_90: first_reaching(&success.mean, 90.0, window),
            final_success: final_curve.mean.first().copied().unwrap_or(f64::NAN),
            final_success_stderr: final_curve.stderr.first().copied().unwrap_or(f64::NAN),
            final_return: if final_returns.is_empty() { f64::NAN } else { final_returns.iter().sum::<f64>() / final_returns.len() as f64 },
            auc: area_per_episode(&success.mean),
            wall_time: if metrics.is_empty() { f64::NAN } else { metrics.iter().map(|m| m.wall_time).sum::<f64>() / metrics.len() as f64 },
            success,
            returns,
            demo_priority,
            experience_priority,
        });
    }
    Ok(out)
}

/// Write the experiment's figures (`<name>.png/.svg` of its metric, `<name>-priority.png/.svg`)
/// and `<name>.md` into `out`. `reference` adds horizontal lines (the demonstrations' return).
pub fn write(experiment: &Experiment, summaries: &[SettingSummary], reference: &[(String, f64)], out: &Path) -> Result<Vec<PathBuf>, String> {
    let stem = out.join(&experiment.name);
    let window = experiment.window;
    let (y_label, curve_of): (String, fn(&SettingSummary) -> &Curve) = match experiment.metric {
        Metric::Success | Metric::Priority => (format!("success % (moving {window} episodes)"), |s| &s.success),
        Metric::Return => (format!("return (moving {window} episodes)"), |s| &s.returns),
    };
    let seeds = summaries.iter().map(|s| s.seeds).max().unwrap_or(0);
    let main = Figure {
        title: format!("{} — mean ± s.e. over {seeds} seeds", experiment.name),
        x_label: "episode",
        y_label: &y_label,
        lines: summaries.iter().enumerate().map(|(i, s)| Line { label: &s.label, curve: curve_of(s), dashed: false, colour: i }).collect(),
        reference: if experiment.metric == Metric::Return { reference.to_vec() } else { Vec::new() },
        log_y: false,
    };
    crate::plot::write(&main, &stem)?;
    let labels: Vec<(String, String)> = summaries.iter().map(|s| (format!("{} — demonstrations", s.label), format!("{} — experience", s.label))).collect();
    let mut lines = Vec::new();
    for (i, s) in summaries.iter().enumerate() {
        if s.demo_priority.mean.iter().any(|v| v.is_finite()) {
            lines.push(Line { label: &labels[i].0, curve: &s.demo_priority, dashed: false, colour: i });
        }
        lines.push(Line { label: &labels[i].1, curve: &s.experience_priority, dashed: true, colour: i });
    }
    let priority_stem = out.join(format!("{}-priority", experiment.name));
    let priority = Figure { title: format!("{} — average priority of demonstration vs experience episodes", experiment.name), x_label: "episode", y_label: "average priority", lines, reference: Vec::new(), log_y: true };
    crate::plot::write(&priority, &priority_stem)?;

    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", experiment.name);
    if !experiment.description.is_empty() {
        let _ = writeln!(md, "{}\n", experiment.description);
    }
    let _ = writeln!(
        md,
        "From `{}`{}: {} seeds ({:?}), {} episodes per run, curves as the mean over seeds of a moving {window}-episode window, bands ± one standard error. readerlab {}.\n",
        experiment.file.display(),
        if experiment.quick { " (--quick)" } else { "" },
        experiment.seeds.len(),
        experiment.seeds,
        experiment.episodes,
        env!("CARGO_PKG_VERSION"),
    );
    let _ = writeln!(md, "![{0}]({0}.png)\n\n![priorities]({0}-priority.png)\n", experiment.name);
    let _ = writeln!(md, "| setting | runs finished | episodes to 50% | episodes to 90% | final success % (last {window}) | final return | AUC (mean success %) | wall time per run (s) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|");
    let episodes = |e: Option<usize>| e.map(|e| e.to_string()).unwrap_or_else(|| "never".into());
    for s in summaries {
        if s.finished == 0 && s.final_success.is_nan() {
            // No finished run yet (a partial set): nothing to average, rather than NaN cells.
            let _ = writeln!(md, "| {} | 0/{} | — | — | — | — | — | — |", s.label, s.seeds);
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {}/{} | {} | {} | {:.1} ± {:.1} | {:.2} | {:.1} | {:.0} |",
            s.label,
            s.finished,
            s.seeds,
            episodes(s.to_50),
            episodes(s.to_90),
            s.final_success,
            s.final_success_stderr,
            s.final_return,
            s.auc,
            s.wall_time
        );
    }
    for (label, value) in reference {
        let _ = writeln!(md, "\n{label}: {value:.2}");
    }
    if !experiment.findings.is_empty() {
        let _ = writeln!(md, "\n## The paper's findings\n");
        let _ = writeln!(md, "Each claim of ALGORITHM.md (\"What the paper reports\") that this experiment addresses, tested on the finished runs above: per-run numbers, mean ± standard error over runs; a difference counts when it exceeds two standard errors of the difference.\n");
        let _ = writeln!(md, "| claim | test | numbers | verdict |");
        let _ = writeln!(md, "|---|---|---|---|");
        for finding in &experiment.findings {
            let demonstration = (!reference.is_empty()).then(|| reference.iter().map(|r| r.1).sum::<f64>() / reference.len() as f64);
            let o = findings::check(finding, summaries, demonstration);
            let _ = writeln!(md, "| {} | {} | {} | **{}** |", o.claim, o.test, o.numbers, o.verdict.text());
        }
    }
    let report = stem.with_extension("md");
    let partial = stem.with_extension("md.partial");
    std::fs::write(&partial, md).map_err(|e| format!("{}: {e}", partial.display()))?;
    std::fs::rename(&partial, &report).map_err(|e| format!("{}: {e}", report.display()))?;
    Ok(vec![stem.with_extension("png"), stem.with_extension("svg"), priority_stem.with_extension("png"), report])
}
