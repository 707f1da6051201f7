//! What is left of an experiment and what it will take: each unfinished run priced at the wall
//! time its setting's finished runs took, for the part of the budget it has still to train.
//! Sets outgrow a session, so the user plans them a few runs at a time; this is the number to
//! plan with.

use readerlab_scenario::experiment::Experiment;

use crate::curves::read_metrics;
use crate::{Run, Status, status};

/// The unfinished runs of an experiment, priced.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Remaining {
    pub runs: usize,
    pub finished: usize,
    /// Unfinished runs that a finished run of another experiment will be copied into.
    pub copies: usize,
    /// Unfinished runs priced, and their seconds in all.
    pub priced: usize,
    pub seconds: f64,
    /// Unfinished runs whose setting has no finished run to price them by.
    pub unpriced: usize,
}

/// Price the unfinished runs of `runs` (the experiment's plan); `is_copy` says whether a run
/// will be copied from another experiment's finished run (`find_same_run`) rather than trained.
/// A run interrupted at episode `e` of `E` costs `1 − e/E` of its setting's mean.
pub fn remaining(experiment: &Experiment, runs: &[Run], is_copy: impl Fn(&Run) -> bool) -> Result<Remaining, String> {
    let episodes = experiment.episodes;
    let mut per_setting = vec![(0.0, 0usize); experiment.settings.len()];
    let mut left = Remaining { runs: runs.len(), ..Remaining::default() };
    let statuses: Vec<Status> = runs.iter().map(|run| status(run, episodes)).collect();
    for (run, state) in runs.iter().zip(&statuses) {
        if *state == Status::Finished {
            left.finished += 1;
            let path = run.dir.join("metrics.csv");
            // A finished run's record may lack its metrics (an older archive): it prices nothing.
            if path.is_file() {
                let wall = read_metrics(&path)?.wall_time;
                if wall.is_finite() {
                    per_setting[run.setting].0 += wall;
                    per_setting[run.setting].1 += 1;
                }
            }
        }
    }
    for (run, state) in runs.iter().zip(&statuses) {
        let done = match state {
            Status::Finished => continue,
            Status::Interrupted { episode } => f64::from(*episode) / f64::from(episodes.max(1)),
            Status::New if is_copy(run) => {
                left.copies += 1;
                continue;
            }
            // A damaged run is refused until repaired; priced as one to train afresh.
            Status::New | Status::Damaged(_) => 0.0,
        };
        match per_setting[run.setting] {
            (_, 0) => left.unpriced += 1,
            (sum, n) => {
                left.priced += 1;
                left.seconds += sum / n as f64 * (1.0 - done).max(0.0);
            }
        }
    }
    Ok(left)
}

impl Remaining {
    /// One line for the user: how many runs are left and what they take on one core.
    pub fn describe(&self) -> String {
        let left = self.runs - self.finished;
        if left == 0 {
            return format!("all {} runs finished", self.runs);
        }
        let mut parts = Vec::new();
        if self.copies > 0 {
            parts.push(format!("{} copied from another experiment's finished run", self.copies));
        }
        if self.priced > 0 {
            let time =
                if self.seconds >= 3600.0 { format!("{:.1} core-hours", self.seconds / 3600.0) } else { format!("{:.0} core-minutes", self.seconds / 60.0) };
            parts.push(format!("{} to train, about {time} at the wall time of their setting's finished runs here", self.priced));
        }
        if self.unpriced > 0 {
            parts.push(format!("{} to train with no finished run of their setting to price them by", self.unpriced));
        }
        format!("{} of {} runs finished; {left} left: {}", self.finished, self.runs, parts.join("; "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{experiment, write_run};

    #[test]
    fn unfinished_runs_are_priced_by_their_settings_finished_runs() {
        let root = std::env::temp_dir().join(format!("readerlab-cost-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let mut experiment = experiment(&root, &["a", "b"], 10);
        experiment.seeds = vec![0, 1, 2];
        let runs = crate::plan(&experiment, &root);
        // a: seed 0 finished in 100 s and seed 1 in 300 s, seed 2 interrupted at episode 5;
        // b: seed 0 new, seed 1 to be copied, seed 2 new.
        let run = |i: usize, episode, wall| write_run(&runs[i].dir, episode, &[(0.0, 0.0, wall / 2.0), (0.0, 0.0, wall)]);
        run(0, 10, 100.0);
        run(1, 10, 300.0);
        run(2, 5, 90.0);
        let left = remaining(&experiment, &runs, |r| r.setting == 1 && r.seed == 1).unwrap();
        assert_eq!(left, Remaining { runs: 6, finished: 2, copies: 1, priced: 1, seconds: 100.0, unpriced: 2 });
        assert_eq!(
            left.describe(),
            "2 of 6 runs finished; 4 left: 1 copied from another experiment's finished run; 1 to train, about 2 core-minutes at the wall time of their setting's finished runs here; 2 to train with no finished run of their setting to price them by"
        );
        // b's seed 0 finishes: b's other new run is priced by it.
        run(3, 10, 7200.0);
        let left = remaining(&experiment, &runs, |_| false).unwrap();
        assert_eq!((left.priced, left.seconds, left.unpriced), (3, 100.0 + 7200.0 * 2.0, 0));
        assert!(left.describe().ends_with("3 to train, about 4.0 core-hours at the wall time of their setting's finished runs here"), "{}", left.describe());
        for i in 0..runs.len() {
            run(i, 10, 1.0);
        }
        assert_eq!(remaining(&experiment, &runs, |_| false).unwrap().describe(), "all 6 runs finished");
        let _ = std::fs::remove_dir_all(&root);
    }
}
