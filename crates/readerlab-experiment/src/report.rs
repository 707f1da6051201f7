//! An experiment's figures and markdown report: per setting, episodes to 50% and to 90%
//! success, final success, area under the curve and wall time ([`crate::summary`]), then the
//! findings ([`crate::findings`]).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use readerlab_scenario::experiment::{Experiment, Metric};

use crate::curves::{Collapse, Curve};
use crate::findings;
use crate::plot::{Figure, Line};
use crate::summary::{SeenCollapse, SettingSummary, Signals};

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
    let priority = Figure {
        title: format!("{} — average priority of demonstration vs experience episodes", experiment.name),
        x_label: "episode",
        y_label: "average priority",
        lines,
        reference: Vec::new(),
        log_y: true,
    };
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
    let _ = writeln!(
        md,
        "| setting | runs finished | episodes to 50% | episodes to 90% | final success % (last {window}) | final evaluation success % (last {window}) | final return | AUC (mean success %) | wall time per run (s) |"
    );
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
    let collapsed: Vec<(&str, &SeenCollapse)> = summaries.iter().flat_map(|s| s.collapses.iter().map(move |c| (s.label.as_str(), c))).collect();
    let cell = |v: f64, digits: usize| if v.is_finite() { format!("{v:.digits$}") } else { "—".into() };
    if !collapsed.is_empty() {
        let _ = writeln!(md, "\n## Collapses\n");
        let _ = writeln!(
            md,
            "Runs whose evaluation success (the policy's mean action) reached {:.0}% and later fell to {:.0}% or less: the task was learned, then lost. Beside each evaluation, the policy mean's distance from the action range's centre in half-ranges (`mean_abs_mu`, 1 = at a bound), averaged over the {} episodes up to it, and the mean evaluation success after the loss: one poor evaluation amid good ones is noise or a passing loss, a low mean a lasting one.\n",
            100.0 * Collapse::HIGH,
            100.0 * Collapse::LOW,
            SeenCollapse::BEFORE
        );
        let _ = writeln!(
            md,
            "| setting | seed | first evaluation ≥ {:.0}% (episode) | first later evaluation ≤ {:.0}% (episode) | mean \\|μ\\| before the first | mean \\|μ\\| before the second | evaluation success after (%) |",
            100.0 * Collapse::HIGH,
            100.0 * Collapse::LOW
        );
        let _ = writeln!(md, "|---|---|---|---|---|---|---|");
        for (label, c) in collapsed {
            let _ = writeln!(
                md,
                "| {label} | {} | {} | {} | {} | {} | {} |",
                c.seed,
                c.collapse.learned_at,
                c.collapse.lost_at,
                cell(c.abs_mu_when_learned, 2),
                cell(c.abs_mu_when_lost, 2),
                cell(c.eval_success_after, 0)
            );
        }
    }
    if summaries.iter().any(|s| s.signals.iter().any(|(_, g)| g.recorded())) {
        let _ = writeln!(md, "\n## Policy mean and critic bias\n");
        let _ = writeln!(
            md,
            "Each finished run's stability signals (README, `metrics.csv`), averaged over its last {window} episodes, by seed: the policy mean's distance from the action range's centre in half-ranges (1 = at a bound; far beyond 1 the mean lies outside the range, where the task clips every action), the share of the mean's elements beyond 95% of the half-range, and the critic's `Q̃` minus the replayed discounted return on experience steps.\n"
        );
        let _ = writeln!(md, "| setting | mean \\|μ\\| | elements beyond 95% (%) | `Q̃` − return |");
        let _ = writeln!(md, "|---|---|---|---|");
        for s in summaries.iter().filter(|s| s.signals.iter().any(|(_, g)| g.recorded())) {
            let by_seed = |f: &dyn Fn(&Signals) -> String| s.signals.iter().map(|(seed, g)| format!("{seed}: {}", f(g))).collect::<Vec<_>>().join(" · ");
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                s.label,
                by_seed(&|g| cell(g.mean_abs_mu, 2)),
                by_seed(&|g| cell(100.0 * g.mu_saturation, 0)),
                by_seed(&|g| cell(g.q_minus_return, 0))
            );
        }
    }
    let held: Vec<(&str, u64, usize)> = summaries.iter().flat_map(|s| s.holds.iter().map(move |&(seed, e)| (s.label.as_str(), seed, e))).collect();
    if !held.is_empty() {
        let _ = writeln!(md, "\n## Policy holds\n");
        let _ = writeln!(
            md,
            "Runs whose policy learning rate was lowered by the policy hold (`policy_hold_success`, docs/algorithm.md, Training loop), from the evaluation after this episode on.\n"
        );
        let _ = writeln!(md, "| setting | seed | held after episode |");
        let _ = writeln!(md, "|---|---|---|");
        for (label, seed, episode) in held {
            let _ = writeln!(md, "| {label} | {seed} | {episode} |");
        }
    }
    if !experiment.findings.is_empty() {
        let _ = writeln!(md, "\n## The paper's findings\n");
        let _ = writeln!(
            md,
            "Each claim of docs/algorithm.md (\"What the paper reports\") that this experiment addresses, tested on the finished runs above: per-run numbers, mean ± standard error over runs; a difference counts when it exceeds two standard errors of the difference. A verdict resting on a setting whose planned runs have not all finished is marked provisional: it can change when they do.\n"
        );
        let _ = writeln!(md, "| claim | test | numbers | verdict |");
        let _ = writeln!(md, "|---|---|---|---|");
        for finding in &experiment.findings {
            let demonstration = (!reference.is_empty()).then(|| reference.iter().map(|r| r.1).sum::<f64>() / reference.len() as f64);
            let o = findings::check(finding, summaries, demonstration);
            let _ = writeln!(md, "| {} | {} | {} | **{}** |", o.claim, o.test, o.numbers, o.verdict_text());
        }
    }
    let report = stem.with_extension("md");
    readerlab_io::write_atomic(&report, md.as_bytes()).map_err(|e| format!("{}: {e}", report.display()))?;
    Ok(vec![stem.with_extension("png"), stem.with_extension("svg"), priority_stem.with_extension("png"), report])
}
