//! The numbers of an experiment's runs: per run ([`RunStats`], what the findings test) and per
//! setting ([`SettingSummary`]: curves as mean ± standard error over seeds, episodes to 50% and
//! 90% success, final success and return, area under the curve, wall time, collapses).

use readerlab_scenario::experiment::{Experiment, Measure};

use crate::curves::{Collapse, Curve, RunMetrics, area_per_episode, first_reaching, mean_and_stderr, mean_up_to, moving_mean, read_metrics};
use crate::{Run, Status, status};

/// One run's numbers, as the measures name them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RunStats {
    pub auc: f64,
    pub final_success: f64,
    pub final_return: f64,
    pub mean_return: f64,
    pub best_success: f64,
    /// Mean evaluation success % over the evaluations in the last `window` episodes (NaN when
    /// there are none).
    pub final_eval_success: f64,
    /// The lowest evaluation success % from the first evaluation at ≥ 90% on (0 when none
    /// reached 90%; NaN without evaluations).
    pub kept_eval_success: f64,
    /// Mean evaluation success % over all evaluations (NaN without evaluations).
    pub eval_auc: f64,
}

impl RunStats {
    /// From a run's per-episode success (0/1), evaluation success (0 to 1, NaN between
    /// evaluations) and return, with the experiment's window.
    pub fn of(success: &[f64], eval_success: &[f64], returns: &[f64], window: usize) -> RunStats {
        let smoothed: Vec<f64> = moving_mean(success, window).into_iter().map(|v| 100.0 * v).collect();
        let tail = |v: &[f64]| {
            let n = v.len().min(window);
            if n == 0 { f64::NAN } else { v[v.len() - n..].iter().sum::<f64>() / n as f64 }
        };
        let evaluations: Vec<f64> = eval_success.iter().copied().filter(|v| v.is_finite()).collect();
        RunStats {
            auc: area_per_episode(&smoothed),
            final_success: 100.0 * tail(success),
            final_return: tail(returns),
            mean_return: area_per_episode(returns),
            // Over whole windows only (the first points average fewer episodes), unless the run
            // is shorter than one window.
            final_eval_success: {
                let last: Vec<f64> = eval_success.iter().rev().take(window).copied().filter(|v| v.is_finite()).collect();
                if last.is_empty() { f64::NAN } else { 100.0 * last.iter().sum::<f64>() / last.len() as f64 }
            },
            kept_eval_success: {
                if evaluations.is_empty() {
                    f64::NAN
                } else {
                    evaluations.iter().position(|&v| v >= 0.9).map_or(0.0, |first| 100.0 * evaluations[first..].iter().copied().fold(f64::INFINITY, f64::min))
                }
            },
            eval_auc: { if evaluations.is_empty() { f64::NAN } else { 100.0 * evaluations.iter().sum::<f64>() / evaluations.len() as f64 } },
            best_success: smoothed
                .iter()
                .skip((window.max(1) - 1).min(smoothed.len().saturating_sub(1)))
                .copied()
                .filter(|v| v.is_finite())
                .fold(f64::NAN, f64::max),
        }
    }

    pub fn get(&self, measure: Measure) -> f64 {
        match measure {
            Measure::Auc => self.auc,
            Measure::FinalSuccess => self.final_success,
            Measure::FinalReturn => self.final_return,
            Measure::MeanReturn => self.mean_return,
            Measure::BestSuccess => self.best_success,
            Measure::FinalEvalSuccess => self.final_eval_success,
            Measure::KeptEvalSuccess => self.kept_eval_success,
            Measure::EvalAuc => self.eval_auc,
        }
    }
}

/// A run's stability signals (README, `metrics.csv`) as means over the last window of
/// episodes: NaN where the run did not record them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Signals {
    pub mean_abs_mu: f64,
    /// Share (0 to 1) of the mean's elements beyond 95% of the half-range.
    pub mu_saturation: f64,
    pub q_minus_return: f64,
}

impl Signals {
    fn of(m: &RunMetrics, window: usize) -> Signals {
        let last = |v: &[f64]| mean_up_to(v, v.len(), window);
        Signals { mean_abs_mu: last(&m.mean_abs_mu), mu_saturation: last(&m.mu_saturation), q_minus_return: last(&m.q_minus_return) }
    }

    pub fn recorded(&self) -> bool {
        self.mean_abs_mu.is_finite() || self.q_minus_return.is_finite()
    }
}

/// A [`Collapse`] of one run, with the policy mean's extent (`mean_abs_mu`) over the
/// episodes before each of its two evaluations, to tell a mean that left the action range, and
/// the evaluations after the loss, to tell a lasting loss from one poor evaluation (with 10
/// episodes, a policy that succeeds half the time evaluates at 1 in 10 or less about once in
/// a hundred evaluations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeenCollapse {
    pub seed: u64,
    pub collapse: Collapse,
    pub abs_mu_when_learned: f64,
    pub abs_mu_when_lost: f64,
    /// Mean evaluation success (%) over the evaluations after the loss (NaN when none).
    pub eval_success_after: f64,
}

impl SeenCollapse {
    /// Episodes averaged before each evaluation.
    pub const BEFORE: usize = 50;
}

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
    /// the seed, where, and the policy mean's extent then.
    pub collapses: Vec<SeenCollapse>,
    /// Each finished run's seed and stability signals over its last window.
    pub signals: Vec<(u64, Signals)>,
    /// Runs (finished or not) whose policy hold started (docs/algorithm.md, Training loop): the
    /// seed and the episode.
    pub holds: Vec<(u64, usize)>,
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
        let mut signals = Vec::new();
        let mut holds = Vec::new();
        let mut finished = 0;
        for run in &mine {
            let s = status(run, experiment.episodes);
            let path = run.dir.join("metrics.csv");
            if matches!(s, Status::Finished | Status::Interrupted { .. }) && path.exists() {
                let m = read_metrics(&path)?;
                if let Some(c) = Collapse::find(&m.eval_success) {
                    let abs_mu = |episode| mean_up_to(&m.mean_abs_mu, episode, SeenCollapse::BEFORE);
                    collapses.push(SeenCollapse {
                        seed: run.seed,
                        collapse: c,
                        abs_mu_when_learned: abs_mu(c.learned_at),
                        abs_mu_when_lost: abs_mu(c.lost_at),
                        eval_success_after: 100.0 * area_per_episode(&m.eval_success[c.lost_at.min(m.eval_success.len())..]),
                    });
                }
                if let Some(episode) = m.policy_held_at {
                    holds.push((run.seed, episode));
                }
                if s == Status::Finished {
                    finished += 1;
                    signals.push((run.seed, Signals::of(&m, window)));
                }
                all.push(m);
                is_finished.push(s == Status::Finished);
            } else if s == Status::Finished {
                finished += 1;
            }
        }
        let every: Vec<&RunMetrics> = all.iter().collect();
        let whole: Vec<&RunMetrics> = all.iter().zip(&is_finished).filter(|(_, f)| **f).map(|(m, _)| m).collect();
        let success_curve = |runs: &[&RunMetrics]| {
            mean_and_stderr(&runs.iter().map(|m| moving_mean(&m.success, window).into_iter().map(|v| 100.0 * v).collect()).collect::<Vec<_>>())
        };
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
            signals,
            holds,
            success,
            returns,
            demo_priority: raw(&|m| &m.demo_priority),
            experience_priority: raw(&|m| &m.experience_priority),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{experiment, write_run};

    #[test]
    fn the_table_takes_finished_runs_only_and_the_curves_every_run() {
        let root = std::env::temp_dir().join(format!("readerlab-summarise-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let experiment = experiment(&root, &["a", "b"], 4);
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

    #[test]
    fn collapses_and_signals_carry_the_policy_mean_into_the_report() {
        let root = std::env::temp_dir().join(format!("readerlab-signals-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let experiment = experiment(&root, &["a"], 6);
        // Seed 0 learns (evaluation 1.0 at episode 2) with its mean inside the range, then loses
        // the task (0.0 from episode 4 on) with the mean beyond it; seed 1 predates the columns.
        let header = "episode,return,success,eval_success,demo_priority,experience_priority,wall_time_s,mean_abs_mu,mu_saturation,q_minus_return";
        let lost = [
            (1, "", "", "", ""),
            (2, "1", "0.5", "0", "10"),
            (3, "", "3", "0.5", "200"),
            (4, "0", "5", "1", "400"),
            (5, "0", "5", "1", "400"),
            (6, "0", "5", "1", "400"),
        ];
        let mut csv = format!("{header}\n");
        for (e, eval, mu, sat, bias) in lost {
            csv.push_str(&format!("{e},0,0,{eval},,1,1,{mu},{sat},{bias}\n"));
        }
        let run = |seed: u64| Run { setting: 0, seed, dir: root.join(format!("a/seed-{seed}")) };
        for (seed, text) in [
            (0, csv),
            (1, "episode,return,success,demo_priority,experience_priority,wall_time_s\n1,0,0,,1,1\n2,0,0,,1,1\n3,0,0,,1,1\n4,0,0,,1,1\n".to_string()),
        ] {
            let dir = run(seed).dir;
            crate::testing::write_state(&dir, 6);
            std::fs::write(dir.join("metrics.csv"), text).unwrap();
        }
        let s = summarise(&experiment, &[run(0), run(1)]).unwrap();
        let a = &s[0];
        assert_eq!(
            a.collapses,
            vec![SeenCollapse {
                seed: 0,
                collapse: Collapse { learned_at: 2, lost_at: 4 },
                abs_mu_when_learned: 0.5,
                abs_mu_when_lost: 17.0 / 6.0,
                eval_success_after: 0.0
            }]
        );
        assert_eq!(a.signals[0], (0, Signals { mean_abs_mu: 5.0, mu_saturation: 1.0, q_minus_return: 400.0 }));
        assert!(!a.signals[1].1.recorded(), "a run from before the columns");
        let md_path = crate::report::write(&experiment, &s, &[], &root).unwrap().pop().unwrap();
        let md = std::fs::read_to_string(md_path).unwrap();
        assert!(md.contains("| a | 0 | 2 | 4 | 0.50 | 2.83 | 0 |"), "{md}");
        assert!(md.contains("| a | 0: 5.00 · 1: — | 0: 100 · 1: — | 0: 400 · 1: — |"), "{md}");
        let _ = std::fs::remove_dir_all(&root);
    }
}
