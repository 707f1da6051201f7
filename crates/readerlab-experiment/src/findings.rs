//! The paper's findings (docs/algorithm.md, "What the paper reports") checked on an experiment's
//! runs: each `[[finding]]` of the experiment file is a test on per-run numbers, answered with
//! the numbers and a verdict for the report.
//!
//! Differences count when they exceed two standard errors of the difference,
//! `2 √(se_a² + se_b²)` (about a 95% two-sided level for a normal difference; with five seeds a
//! t-test would ask for somewhat more, which the report's numbers let a reader apply).

use readerlab_scenario::experiment::{Finding, FindingTest, Measure};

use crate::summary::SettingSummary;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    Holds,
    DoesNotHold,
    /// Fewer than two runs of a setting it needs (one for the priority test).
    NotEnoughRuns,
    /// The runs end before the episode the claim is about.
    RunsTooShort,
}

impl Verdict {
    pub fn text(self) -> &'static str {
        match self {
            Verdict::Holds => "holds",
            Verdict::DoesNotHold => "does not hold",
            Verdict::NotEnoughRuns => "not enough runs",
            Verdict::RunsTooShort => "runs too short",
        }
    }
}

/// A finding's outcome: what was tested, the numbers, the verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub claim: String,
    pub test: String,
    pub numbers: String,
    pub verdict: Verdict,
    /// The settings the verdict rests on that still lack planned runs, as "`label` n of N runs":
    /// a verdict on part of the seeds can change when the rest finish.
    pub incomplete: Vec<String>,
}

impl Outcome {
    /// The verdict as the report prints it: marked provisional while runs it rests on are missing.
    pub fn verdict_text(&self) -> String {
        let decided = matches!(self.verdict, Verdict::Holds | Verdict::DoesNotHold);
        if decided && !self.incomplete.is_empty() {
            format!("{} (provisional: {})", self.verdict.text(), self.incomplete.join(", "))
        } else {
            self.verdict.text().to_string()
        }
    }
}

/// The settings among `used` with fewer finished runs than planned.
fn incomplete(summaries: &[SettingSummary], used: &[usize]) -> Vec<String> {
    used.iter().map(|&i| &summaries[i]).filter(|s| s.finished < s.seeds).map(|s| format!("`{}` {} of {} runs", s.label, s.finished, s.seeds)).collect()
}

/// Mean and standard error (`s/√n`; 0 for one value) of the finite values.
fn mean_se(values: &[f64]) -> (f64, f64, usize) {
    let v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    let n = v.len();
    if n == 0 {
        return (f64::NAN, f64::NAN, 0);
    }
    let mean = v.iter().sum::<f64>() / n as f64;
    let se = if n > 1 { (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt() / (n as f64).sqrt() } else { 0.0 };
    (mean, se, n)
}

fn values(summary: &SettingSummary, measure: Measure) -> Vec<f64> {
    summary.per_run.iter().map(|r| r.get(measure)).collect()
}

fn described(summary: &SettingSummary, measure: Measure) -> (f64, f64, usize, String) {
    let (m, se, n) = mean_se(&values(summary, measure));
    let text = if n == 0 { format!("{} no finished runs", summary.label) } else { format!("{} {m:.1} ± {se:.1} (n = {n})", summary.label) };
    (m, se, n, text)
}

/// Two settings' means compared: the numbers, and whether `holds(mean_a − mean_b, 2 s.e. of the
/// difference)` (at least two runs of each).
fn compare(a: &SettingSummary, b: &SettingSummary, measure: Measure, holds: impl Fn(f64, f64) -> bool) -> (String, Verdict) {
    let (ma, sa, na, ta) = described(a, measure);
    let (mb, sb, nb, tb) = described(b, measure);
    let margin = 2.0 * (sa * sa + sb * sb).sqrt();
    let numbers = if na == 0 || nb == 0 { format!("{ta}; {tb}") } else { format!("{ta}; {tb}; difference {:.1}, 2 s.e. {margin:.1}", ma - mb) };
    let verdict = if na < 2 || nb < 2 {
        Verdict::NotEnoughRuns
    } else if holds(ma - mb, margin) {
        Verdict::Holds
    } else {
        Verdict::DoesNotHold
    };
    (numbers, verdict)
}

/// Check one finding on the summaries of an experiment's settings; `demonstration` is the
/// demonstrations' mean return, where the experiment draws it.
pub fn check(finding: &Finding, summaries: &[SettingSummary], demonstration: Option<f64>) -> Outcome {
    let measure = finding.measure;
    // The priority figure is one run in the paper, so its test needs no more; the others rest on
    // every planned seed of the settings they compare.
    let used: Vec<usize> = match &finding.test {
        FindingTest::Better { better, worse } => vec![*better, *worse],
        FindingTest::NoWorse { setting, than } => vec![*setting, *than],
        FindingTest::Alike { settings } => settings.clone(),
        FindingTest::Level { setting, .. } => vec![*setting],
        FindingTest::PriorityConverges { .. } => Vec::new(),
    };
    let outcome = |test: String, numbers: String, verdict: Verdict| Outcome {
        claim: finding.claim.clone(),
        test,
        numbers,
        verdict,
        incomplete: incomplete(summaries, &used),
    };
    match &finding.test {
        FindingTest::Better { better, worse } => {
            let (a, b) = (&summaries[*better], &summaries[*worse]);
            let test = format!("{}: `{}` above `{}` by more than 2 s.e. of the difference", measure.name(), a.label, b.label);
            let (numbers, verdict) = compare(a, b, measure, |difference, margin| difference > margin);
            outcome(test, numbers, verdict)
        }
        FindingTest::NoWorse { setting, than } => {
            let (a, b) = (&summaries[*setting], &summaries[*than]);
            let test = format!("{}: `{}` not below `{}` by more than 2 s.e. of the difference", measure.name(), a.label, b.label);
            let (numbers, verdict) = compare(a, b, measure, |difference, margin| -difference <= margin);
            outcome(test, numbers, verdict)
        }
        FindingTest::Alike { settings } => {
            let described: Vec<_> = settings.iter().map(|&i| described(&summaries[i], measure)).collect();
            let mut apart = Vec::new();
            for (i, x) in described.iter().enumerate() {
                for y in &described[i + 1..] {
                    if (x.0 - y.0).abs() > 2.0 * (x.1 * x.1 + y.1 * y.1).sqrt() {
                        apart.push(format!("{:.1} vs {:.1}", x.0, y.0));
                    }
                }
            }
            let labels: Vec<String> = settings.iter().map(|&i| format!("`{}`", summaries[i].label)).collect();
            let test = format!("{}: {} within 2 s.e. of each other", measure.name(), labels.join(", "));
            let mut numbers = described.iter().map(|d| d.3.clone()).collect::<Vec<_>>().join("; ");
            if !apart.is_empty() {
                numbers.push_str(&format!("; apart: {}", apart.join(", ")));
            }
            let verdict = if described.iter().any(|d| d.2 < 2) {
                Verdict::NotEnoughRuns
            } else if apart.is_empty() {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            };
            outcome(test, numbers, verdict)
        }
        FindingTest::Level { setting, at_least, at_most, every_run, above_demonstration } => {
            let s = &summaries[*setting];
            let (m, _, n, text) = described(s, measure);
            let floor = if *above_demonstration { demonstration.unwrap_or(f64::NAN) } else { f64::NEG_INFINITY };
            let within = |v: f64| v > floor && at_least.is_none_or(|lo| v >= lo) && at_most.is_none_or(|hi| v <= hi);
            let mut bounds: Vec<String> = Vec::new();
            if *above_demonstration {
                bounds.push(format!("above the demonstration's {floor:.2}"));
            }
            bounds.extend(at_least.map(|lo| format!("at least {lo}")));
            bounds.extend(at_most.map(|hi| format!("at most {hi}")));
            let bounds = bounds.join(" and ");
            let runs = values(s, measure);
            let test = format!("{} of `{}`{} {bounds}", measure.name(), s.label, if *every_run { ", every run," } else { " (mean)" });
            let numbers =
                if runs.is_empty() { text } else { format!("{text}; runs: {}", runs.iter().map(|v| format!("{v:.1}")).collect::<Vec<_>>().join(", ")) };
            let holds = if *every_run { runs.iter().all(|&v| within(v)) } else { within(m) };
            let verdict = if n < 2 || floor.is_nan() {
                Verdict::NotEnoughRuns
            } else if holds {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            };
            outcome(test, numbers, verdict)
        }
        FindingTest::PriorityConverges { setting, by_episode } => {
            let s = &summaries[*setting];
            let window = 20usize;
            let ratio = |from: usize, to: usize| {
                let mean = |c: &[f64]| {
                    let v: Vec<f64> = c.get(from..to.min(c.len())).unwrap_or(&[]).iter().copied().filter(|x| x.is_finite()).collect();
                    if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 }
                };
                mean(&s.demo_priority.mean) / mean(&s.experience_priority.mean)
            };
            let start = ratio(0, window);
            let end_at = *by_episode as usize;
            let end = ratio(end_at.saturating_sub(window), end_at);
            let test = format!(
                "`{}`: demonstration / experience priority at least 2 over the first {window} episodes, at most 1.5 over the {window} before episode {end_at}",
                s.label
            );
            let runs = s.per_run.len();
            let numbers = if end.is_finite() || runs == 0 {
                format!("ratio {start:.2} at the start, {end:.2} by episode {end_at} (mean over {runs} runs)")
            } else {
                format!("ratio {start:.2} at the start; the runs end after {} episodes, before episode {end_at}", s.demo_priority.mean.len())
            };
            // One run is enough: the paper's priority figure is one run.
            let verdict = if runs == 0 || !start.is_finite() {
                Verdict::NotEnoughRuns
            } else if !end.is_finite() {
                Verdict::RunsTooShort
            } else if start >= 2.0 && end <= 1.5 {
                Verdict::Holds
            } else {
                Verdict::DoesNotHold
            };
            outcome(test, numbers, verdict)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::curves::Curve;
    use crate::summary::RunStats;

    fn summary(label: &str, aucs: &[f64]) -> SettingSummary {
        SettingSummary {
            label: label.into(),
            finished: aucs.len(),
            seeds: aucs.len(),
            per_run: aucs.iter().map(|&auc| RunStats { auc, ..RunStats::default() }).collect(),
            success: Curve::default(),
            returns: Curve::default(),
            demo_priority: Curve::default(),
            experience_priority: Curve::default(),
            to_50: None,
            to_90: None,
            final_success: 0.0,
            final_success_stderr: 0.0,
            final_eval_success: f64::NAN,
            final_eval_success_stderr: f64::NAN,
            final_return: 0.0,
            auc: 0.0,
            wall_time: 0.0,
            collapses: Vec::new(),
            signals: Vec::new(),
            holds: Vec::new(),
        }
    }

    fn finding(test: FindingTest) -> Finding {
        Finding { claim: "c".into(), measure: Measure::Auc, test }
    }

    #[test]
    fn differences_count_beyond_two_standard_errors() {
        // a: mean 50, se 1; b: mean 40, se 1; 2 s.e. of the difference = 2√2 ≈ 2.83.
        let s = [summary("a", &[49.0, 50.0, 51.0]), summary("b", &[39.0, 40.0, 41.0]), summary("c", &[48.0, 50.0, 52.0])];
        let better = |b, w| check(&finding(FindingTest::Better { better: b, worse: w }), &s, None).verdict;
        assert_eq!(better(0, 1), Verdict::Holds);
        assert_eq!(better(1, 0), Verdict::DoesNotHold);
        assert_eq!(better(0, 2), Verdict::DoesNotHold, "equal means");
        assert_eq!(check(&finding(FindingTest::Alike { settings: vec![0, 2] }), &s, None).verdict, Verdict::Holds);
        let no_worse = |a, b| check(&finding(FindingTest::NoWorse { setting: a, than: b }), &s, None).verdict;
        assert_eq!((no_worse(0, 1), no_worse(0, 2), no_worse(2, 0)), (Verdict::Holds, Verdict::Holds, Verdict::Holds), "better or equal");
        assert_eq!(no_worse(1, 0), Verdict::DoesNotHold, "10 below with 2 s.e. = 2.8");
        assert_eq!(check(&finding(FindingTest::Alike { settings: vec![0, 1, 2] }), &s, None).verdict, Verdict::DoesNotHold);
        let one = [summary("a", &[50.0]), summary("b", &[10.0, 11.0])];
        assert_eq!(check(&finding(FindingTest::Better { better: 0, worse: 1 }), &one, None).verdict, Verdict::NotEnoughRuns);
        let o = check(&finding(FindingTest::Better { better: 0, worse: 1 }), &s, None);
        assert!(o.numbers.contains("a 50.0 ± 0.6") && o.numbers.contains("difference 10.0"), "{}", o.numbers);
        // A setting with no finished run yet (a partial set) says so, not NaN.
        let none = [summary("a", &[]), summary("b", &[10.0, 11.0])];
        let o = check(&finding(FindingTest::Better { better: 0, worse: 1 }), &none, None);
        assert_eq!(o.verdict, Verdict::NotEnoughRuns);
        assert!(o.numbers.contains("a no finished runs") && !o.numbers.contains("NaN") && !o.numbers.contains("difference"), "{}", o.numbers);
    }

    #[test]
    fn verdicts_on_part_of_the_seeds_are_provisional() {
        let mut s = [summary("a", &[49.0, 50.0, 51.0]), summary("b", &[39.0, 40.0, 41.0]), summary("c", &[48.0, 50.0])];
        let o = check(&finding(FindingTest::Better { better: 0, worse: 1 }), &s, None);
        assert_eq!(o.verdict_text(), "holds", "every planned run finished");
        s[1].seeds = 5;
        let o = check(&finding(FindingTest::Better { better: 0, worse: 1 }), &s, None);
        assert_eq!(o.verdict_text(), "holds (provisional: `b` 3 of 5 runs)");
        let o = check(&finding(FindingTest::Alike { settings: vec![0, 1, 2] }), &s, None);
        assert_eq!(o.verdict, Verdict::DoesNotHold);
        assert_eq!(o.verdict_text(), "does not hold (provisional: `b` 3 of 5 runs)", "only the settings lacking runs are named");
        s[0].finished = 1;
        s[0].seeds = 5;
        let o = check(&finding(FindingTest::Better { better: 0, worse: 1 }), &s[..], None);
        assert_eq!(o.verdict_text(), "holds (provisional: `a` 1 of 5 runs, `b` 3 of 5 runs)");
        s[0].per_run.truncate(1);
        let o = check(&finding(FindingTest::Better { better: 0, worse: 1 }), &s, None);
        assert_eq!(o.verdict_text(), "not enough runs", "undecided verdicts need no mark");
    }

    #[test]
    fn levels_by_mean_or_every_run() {
        let s = [summary("a", &[80.0, 100.0, 100.0])];
        let level = |every_run| {
            check(&finding(FindingTest::Level { setting: 0, at_least: Some(90.0), at_most: None, every_run, above_demonstration: false }), &s, None).verdict
        };
        assert_eq!(level(false), Verdict::Holds, "mean 93.3");
        assert_eq!(level(true), Verdict::DoesNotHold, "one run at 80");
        let above = |demonstration| {
            check(&finding(FindingTest::Level { setting: 0, at_least: None, at_most: None, every_run: false, above_demonstration: true }), &s, demonstration)
                .verdict
        };
        assert_eq!(above(Some(90.0)), Verdict::Holds);
        assert_eq!(above(Some(95.0)), Verdict::DoesNotHold);
        assert_eq!(above(None), Verdict::NotEnoughRuns, "no demonstration line");
        // No finished run: it says so, with no empty list of runs after it.
        let none = [summary("a", &[])];
        let o =
            check(&finding(FindingTest::Level { setting: 0, at_least: Some(90.0), at_most: None, every_run: true, above_demonstration: false }), &none, None);
        assert_eq!((o.verdict, o.numbers.as_str()), (Verdict::NotEnoughRuns, "a no finished runs"));
    }

    #[test]
    fn run_stats_by_hand() {
        let r = RunStats::of(&[0.0, 0.0, 1.0, 1.0], &[f64::NAN, 0.2, f64::NAN, 0.6], &[1.0, 2.0, 3.0, 4.0], 2);
        assert!((r.final_eval_success - 60.0).abs() < 1e-9, "the evaluations of the last window only");
        assert!((RunStats::of(&[0.0; 4], &[0.2, 0.4, 0.5, 0.9], &[0.0; 4], 3).final_eval_success - 60.0).abs() < 1e-9);
        assert!(RunStats::of(&[0.0; 2], &[f64::NAN; 2], &[0.0; 2], 2).final_eval_success.is_nan(), "no evaluation: no number");
        // Kept: the lowest evaluation from the first at ≥ 90% on; 0 when none reached it.
        let nan = f64::NAN;
        let kept = |evals: &[f64]| RunStats::of(&vec![0.0; evals.len()], evals, &vec![0.0; evals.len()], 2).kept_eval_success;
        assert!((kept(&[0.2, nan, 0.9, nan, 1.0, 0.8, 1.0]) - 80.0).abs() < 1e-9);
        assert!((kept(&[0.95, 0.0, 1.0]) - 0.0).abs() < 1e-9, "a lucky early 90% counts as learned");
        assert_eq!(kept(&[0.1, 0.5, 0.8]), 0.0, "never learned: 0, which no at_least passes");
        assert!((kept(&[0.0, 1.0]) - 100.0).abs() < 1e-9);
        assert!(kept(&[nan, nan]).is_nan());
        // Over all evaluations, early ones as much as late ones.
        assert!((r.eval_auc - 40.0).abs() < 1e-9);
        assert!(RunStats::of(&[0.0; 2], &[nan; 2], &[0.0; 2], 2).eval_auc.is_nan());
        // Windowed success %: 0, 0, 50, 100.
        assert_eq!((r.auc, r.best_success, r.final_success, r.final_return, r.mean_return), (37.5, 100.0, 100.0, 3.5, 2.5));
        // A lucky first episode is not a best window.
        let r = RunStats::of(&[1.0, 0.0, 0.0, 0.0], &[f64::NAN; 4], &[0.0; 4], 2);
        assert_eq!(r.best_success, 50.0);
        assert_eq!(RunStats::of(&[1.0], &[f64::NAN], &[0.0], 2).best_success, 100.0, "a run shorter than a window");
    }

    #[test]
    fn priority_convergence_by_ratio() {
        let mut s = summary("p", &[0.0, 0.0]);
        s.demo_priority.mean = (0..100).map(|e| if e < 40 { 3.0 } else { 1.2 }).collect();
        s.experience_priority.mean = vec![1.0; 100];
        let o = check(&finding(FindingTest::PriorityConverges { setting: 0, by_episode: 80 }), std::slice::from_ref(&s), None);
        assert_eq!(o.verdict, Verdict::Holds, "{}", o.numbers);
        let o = check(&finding(FindingTest::PriorityConverges { setting: 0, by_episode: 30 }), std::slice::from_ref(&s), None);
        assert_eq!(o.verdict, Verdict::DoesNotHold, "{}", o.numbers);
        let o = check(&finding(FindingTest::PriorityConverges { setting: 0, by_episode: 300 }), std::slice::from_ref(&s), None);
        assert_eq!(o.verdict, Verdict::RunsTooShort, "{}", o.numbers);
        assert!(o.numbers.contains("end after 100 episodes"), "{}", o.numbers);
        s.per_run.truncate(1);
        let o = check(&finding(FindingTest::PriorityConverges { setting: 0, by_episode: 80 }), std::slice::from_ref(&s), None);
        assert_eq!(o.verdict, Verdict::Holds, "one run is enough: {}", o.numbers);
    }
}
