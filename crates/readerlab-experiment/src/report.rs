//! The summary of an experiment: its figures and a markdown report with, per setting, episodes
//! to 50% and to 90% success, final success, area under the curve and wall time.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use readerlab_scenario::experiment::{Experiment, Metric};

use crate::findings::{self, RunStats};
use crate::curves::{Collapse, Curve, RunMetrics, area_per_episode, first_reaching, mean_and_stderr, moving_mean, read_metrics};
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
    /// Evaluation success (%, the mean action) over the evaluations of the last window, mean and
    /// standard error over the finished runs (NaN without evaluations).
    pub final_eval_success: f64,
    pub final_eval_success_stderr: f64,
    /// Mean success (%) over all episodes (area under the success curve per episode).
    pub auc: f64,
    pub wall_time: f64,
    /// Runs (finished or not) whose evaluation success fell from at least 90% to at most 10%:
    /// the seed and where.
    pub collapses: Vec<(u64, Collapse)>,
}

/// Read every finished or interrupted run and summarise each setting. The curves take every run
/// for the episodes it reached; the table's numbers (episodes to 50% and 90%, final success and
/// return, AUC, wall time) and the findings take the finished runs only, as an interrupted run
/// covers fewer episodes: its last window is not the others' last window, nor its time theirs.
pub fn summarise(experiment: &Experiment, runs: &[Run]) -> Result<Vec<SettingSummary>, String> {
    let window = experiment.window as usize;
    let mut out = Vec::new();
    for (i, setting) in experiment.settings.iter().enumerate() {
        let mine: Vec<&Run> = runs.iter().filter(|r| r.setting == i).collect();
        let (mut all, mut is_finished): (Vec<RunMetrics>, Vec<bool>) = (Vec::new(), Vec::new());
        let mut collapses = Vec::new();
        let mut finished = 0;
        for run in &mine {
            let s = status(run, experiment.episodes);
            let path = run.dir.join("metrics.csv");
            if s != Status::New && path.exists() {
                let m = read_metrics(&path)?;
                if let Some(c) = Collapse::find(&m.eval_success) {
                    collapses.push((run.seed, c));
                }
                if s == Status::Finished {
                    finished += 1;
                }
                all.push(m);
                is_finished.push(s == Status::Finished);
            } else if s == Status::Finished {
                finished += 1;
            }
        }
        let every: Vec<&RunMetrics> = all.iter().collect();
        let whole: Vec<&RunMetrics> = all.iter().zip(&is_finished).filter(|(_, f)| **f).map(|(m, _)| m).collect();
        let success_curve = |runs: &[&RunMetrics]| mean_and_stderr(&runs.iter().map(|m| moving_mean(&m.success, window).into_iter().map(|v| 100.0 * v).collect()).collect::<Vec<_>>());
        let raw = |f: &dyn Fn(&RunMetrics) -> &Vec<f64>| mean_and_stderr(&all.iter().map(|m| f(m).clone()).collect::<Vec<_>>());
        let success = success_curve(&every);
        let returns = mean_and_stderr(&all.iter().map(|m| moving_mean(&m.returns, window)).collect::<Vec<_>>());
        let whole_success = success_curve(&whole);
        let last_window = |v: &Vec<f64>| v.iter().rev().take(window).sum::<f64>() / v.len().min(window).max(1) as f64;
        let finals = mean_and_stderr(&whole.iter().map(|m| vec![100.0 * last_window(&m.success)]).collect::<Vec<_>>());
        let mean = |values: Vec<f64>| if values.is_empty() { f64::NAN } else { values.iter().sum::<f64>() / values.len() as f64 };
        let per_run: Vec<RunStats> = whole.iter().map(|m| RunStats::of(&m.success, &m.eval_success, &m.returns, window)).collect();
        let evals = mean_and_stderr(&per_run.iter().map(|r| vec![r.final_eval_success]).collect::<Vec<_>>());
        out.push(SettingSummary {
            label: setting.label.clone(),
            finished,
            seeds: mine.len(),
            final_eval_success: evals.mean.first().copied().unwrap_or(f64::NAN),
            final_eval_success_stderr: evals.stderr.first().copied().unwrap_or(f64::NAN),
            per_run,
            to_50: first_reaching(&whole_success.mean, 50.0, window),
            to_90: first_reaching(&whole_success.mean, 90.0, window),
            final_success: finals.mean.first().copied().unwrap_or(f64::NAN),
            final_success_stderr: finals.stderr.first().copied().unwrap_or(f64::NAN),
            final_return: mean(whole.iter().map(|m| last_window(&m.returns)).collect()),
            auc: area_per_episode(&whole_success.mean),
            wall_time: mean(whole.iter().map(|m| m.wall_time).collect()),
            collapses,
            success,
            returns,
            demo_priority: raw(&|m| &m.demo_priority),
            experience_priority: raw(&|m| &m.experience_priority),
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
    let _ = writeln!(md, "| setting | runs finished | episodes to 50% | episodes to 90% | final success % (last {window}) | final evaluation success % (last {window}) | final return | AUC (mean success %) | wall time per run (s) |");
    let _ = writeln!(md, "|---|---|---|---|---|---|---|---|---|");
    let episodes = |e: Option<usize>| e.map(|e| e.to_string()).unwrap_or_else(|| "never".into());
    for s in summaries {
        if s.per_run.is_empty() {
            // No finished run yet (a partial set): nothing to average, rather than NaN cells.
            let _ = writeln!(md, "| {} | {}/{} | — | — | — | — | — | — | — |", s.label, s.finished, s.seeds);
            continue;
        }
        let _ = writeln!(
            md,
            "| {} | {}/{} | {} | {} | {:.1} ± {:.1} | {} | {:.2} | {:.1} | {:.0} |",
            s.label,
            s.finished,
            s.seeds,
            episodes(s.to_50),
            episodes(s.to_90),
            s.final_success,
            s.final_success_stderr,
            if s.final_eval_success.is_finite() { format!("{:.1} ± {:.1}", s.final_eval_success, s.final_eval_success_stderr) } else { "—".into() },
            s.final_return,
            s.auc,
            s.wall_time
        );
    }
    for (label, value) in reference {
        let _ = writeln!(md, "\n{label}: {value:.2}");
    }
    let collapsed: Vec<(&str, u64, Collapse)> = summaries.iter().flat_map(|s| s.collapses.iter().map(move |&(seed, c)| (s.label.as_str(), seed, c))).collect();
    if !collapsed.is_empty() {
        let _ = writeln!(md, "\n## Collapses\n");
        let _ = writeln!(md, "Runs whose evaluation success (the policy's mean action) reached {:.0}% and later fell to {:.0}% or less: the task was learned, then lost.\n", 100.0 * Collapse::HIGH, 100.0 * Collapse::LOW);
        let _ = writeln!(md, "| setting | seed | first evaluation ≥ {:.0}% (episode) | first later evaluation ≤ {:.0}% (episode) |", 100.0 * Collapse::HIGH, 100.0 * Collapse::LOW);
        let _ = writeln!(md, "|---|---|---|---|");
        for (label, seed, c) in collapsed {
            let _ = writeln!(md, "| {label} | {seed} | {} | {} |", c.learned_at, c.lost_at);
        }
    }
    if !experiment.findings.is_empty() {
        let _ = writeln!(md, "\n## The paper's findings\n");
        let _ = writeln!(md, "Each claim of docs/algorithm.md (\"What the paper reports\") that this experiment addresses, tested on the finished runs above: per-run numbers, mean ± standard error over runs; a difference counts when it exceeds two standard errors of the difference.\n");
        let _ = writeln!(md, "| claim | test | numbers | verdict |");
        let _ = writeln!(md, "|---|---|---|---|");
        for finding in &experiment.findings {
            let demonstration = (!reference.is_empty()).then(|| reference.iter().map(|r| r.1).sum::<f64>() / reference.len() as f64);
            let o = findings::check(finding, summaries, demonstration);
            let _ = writeln!(md, "| {} | {} | {} | **{}** |", o.claim, o.test, o.numbers, o.verdict.text());
        }
    }
    let report = stem.with_extension("md");
    let partial = crate::plot::temporary_beside(&report, "md");
    std::fs::write(&partial, md).map_err(|e| format!("{}: {e}", partial.display()))?;
    std::fs::rename(&partial, &report).map_err(|e| format!("{}: {e}", report.display()))?;
    Ok(vec![stem.with_extension("png"), stem.with_extension("svg"), priority_stem.with_extension("png"), report])
}

#[cfg(test)]
mod tests {
    use super::*;
    use readerlab_scenario::experiment::Setting;

    fn write_run(dir: &Path, episode: u32, rows: &[(f64, f64, f64)]) {
        std::fs::create_dir_all(dir.join("checkpoint")).unwrap();
        std::fs::write(dir.join("checkpoint/state.json"), format!("{{\"episode\": {episode}}}")).unwrap();
        let mut csv = String::from("episode,return,success,demo_priority,experience_priority,wall_time_s\n");
        for (i, (ret, success, wall)) in rows.iter().enumerate() {
            csv.push_str(&format!("{i},{ret},{success},,1.0,{wall}\n"));
        }
        std::fs::write(dir.join("metrics.csv"), csv).unwrap();
    }

    #[test]
    fn the_table_takes_finished_runs_only_and_the_curves_every_run() {
        let root = std::env::temp_dir().join(format!("readerlab-summarise-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let setting = |label: &str| Setting { label: label.into(), slug: label.into(), overrides: Vec::new() };
        let experiment = Experiment {
            file: root.join("e.toml"),
            name: "e".into(),
            description: String::new(),
            scenario: root.join("s.toml"),
            seeds: vec![0, 1],
            episodes: 4,
            metric: Metric::Success,
            window: 2,
            demonstration_line: false,
            settings: vec![setting("a"), setting("b")],
            quick: false,
            findings: Vec::new(),
        };
        let run = |setting: usize, seed: u64| Run { setting, seed, dir: root.join(format!("{setting}/seed-{seed}")) };
        // Setting a: one finished run that always succeeds, one interrupted after two failures.
        write_run(&run(0, 0).dir, 4, &[(1.0, 1.0, 10.0), (2.0, 1.0, 20.0), (3.0, 1.0, 30.0), (4.0, 1.0, 40.0)]);
        write_run(&run(0, 1).dir, 2, &[(-5.0, 0.0, 500.0), (-5.0, 0.0, 900.0)]);
        // Setting b: only an interrupted run.
        write_run(&run(1, 0).dir, 1, &[(0.0, 1.0, 7.0)]);
        let runs = vec![run(0, 0), run(0, 1), run(1, 0), run(1, 1)];
        let s = summarise(&experiment, &runs).unwrap();
        let a = &s[0];
        assert_eq!((a.finished, a.seeds, a.per_run.len()), (1, 2, 1));
        assert_eq!(a.final_success, 100.0, "the interrupted run's failures are not in the final success");
        assert_eq!(a.final_return, 3.5);
        assert_eq!(a.auc, 100.0);
        assert_eq!(a.to_50, Some(2));
        assert_eq!(a.wall_time, 40.0, "the interrupted run's time is not a run's time");
        // The curve holds both runs for the episodes they reached, then the finished one.
        assert_eq!(a.success.mean, vec![50.0, 50.0, 100.0, 100.0]);
        assert_eq!(a.success.runs, vec![2, 2, 1, 1]);
        let b = &s[1];
        assert_eq!((b.finished, b.per_run.len()), (0, 0));
        assert!(b.final_success.is_nan() && b.wall_time.is_nan() && b.auc.is_nan() && b.to_50.is_none());
        assert_eq!(b.success.mean, vec![100.0]);
        let _ = std::fs::remove_dir_all(&root);
    }
}
