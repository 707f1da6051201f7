//! Every entity path and timeline readerlab writes to a recording, in one place (the README's
//! Rerun section lists the same). Tools that read recordings (tools/check_rrd.py) rely on these
//! names: change them here and there together.
//!
//! The training curves and the per-learning-step series are not listed here: they are the
//! columns of metrics.csv, whose table ([`readerlab_run::metrics::COLUMNS`]) names each one's
//! path, so a new metric is recorded (and checked by tools/check_rrd.py) with no edit here.

use readerlab_run::metrics::{COLUMNS, Learning, Metric, Source};

/// Timelines. Every row carries the ones that make sense for it.
pub mod timeline {
    /// The episode number: 1-based in training (as metrics.csv), 0-based in rollouts,
    /// evaluations and replays (as their JSON output).
    pub const EPISODE: &str = "episode";
    /// Frames of the recording: each episode contributes its reset and one frame per
    /// environment step, so episode `e` of a training run ends at `env_steps + e - 1`.
    pub const STEP: &str = "step";
    /// READER learning steps so far (cumulative over the run).
    pub const LEARNING_STEP: &str = "learning_step";
    /// Task time: `step` times the task's control period, in seconds.
    pub const SIM_TIME: &str = "sim_time";
}

/// The run: readerlab version, command, scenario (resolved TOML) and seed, as a text document.
pub const RUN_INFO: &str = "/run/info";

/// The training curve of `metric` (`/train/...`), one value per episode (timelines `episode`,
/// `step`, `learning_step`, `sim_time`), that of the episode's row in metrics.csv. A column
/// without a curve (`episode`, `env_steps`, ...) is the caller's mistake: called in a `const`
/// block, as the layout does, it does not build.
pub const fn train(metric: Metric) -> &'static str {
    match COLUMNS[metric as usize].rerun {
        Some(path) => path,
        None => panic!("this metrics.csv column has no training curve (its `rerun` is None in readerlab_run::metrics::COLUMNS)"),
    }
}

/// The path every learning step logs `metric` to (timelines `learning_step` and `episode`): the
/// learning columns with a `step_path` in [`readerlab_run::metrics::COLUMNS`] (`/learn/...`).
pub const fn learn_step(metric: Metric) -> &'static str {
    match COLUMNS[metric as usize].source {
        Source::Learning(Learning { step_path: Some(path), .. }) => path,
        _ => panic!("this metrics.csv column is not logged every learning step (no `step_path` in readerlab_run::metrics::COLUMNS)"),
    }
}

/// Behaviour-cloning pre-training (pretraining.csv, not a metrics.csv column).
pub mod learn {
    /// The loss, one value per epoch (timeline `pretrain_epoch`).
    pub const PRETRAIN_LOSS: &str = "/learn/pretrain_loss";
    pub const PRETRAIN_EPOCH_TIMELINE: &str = "pretrain_epoch";
}

/// Per-episode results of rollouts, evaluations and replays (timeline `episode`, at the
/// episode's last `step`).
pub mod episodes {
    pub const RETURN: &str = "/episodes/return";
    pub const SUCCESS: &str = "/episodes/success";
    pub const LENGTH: &str = "/episodes/length";
}

/// What the agent sees and does, every frame of a recorded episode (timelines `step`,
/// `sim_time`, `episode`): `/signals/observation/<element name>` and
/// `/signals/action/<element name>` (names from the task's spec), and the step's reward.
pub mod signals {
    pub const OBSERVATION: &str = "/signals/observation";
    pub const ACTION: &str = "/signals/action";
    pub const REWARD: &str = "/signals/reward";
    /// Targets (or balls) reached so far.
    pub const STAGE: &str = "/signals/stage";
    /// The task's full state as its `extras()` name it (the car's position and velocity, the
    /// robot's pose), one series per name.
    pub const STATE: &str = "/signals/state";
}

/// The task's scene, every frame of a recorded episode. 2-D for the mountain car and
/// SequentialReach, 3-D for SequentialTouch.
pub mod scene {
    /// Mountain car: the hill `y = 0.45 sin(k x) + 0.55` (static), the goal flag (static), the
    /// car, and the car's path on the hill so far.
    pub const HILL: &str = "/scene/hill";
    pub const GOAL: &str = "/scene/goal";
    pub const CAR: &str = "/scene/car";
    pub const CAR_PATH: &str = "/scene/path";

    /// SequentialReach: the field boundary (static), the targets in red, green, blue (discs of
    /// the reach radius, faint until reached, labelled with their place in the order), the robot (a disc of the half
    /// wheelbase) with a unit heading arrow, and its path so far.
    pub const FIELD: &str = "/scene/field";
    pub const TARGETS: &str = "/scene/targets";
    pub const ROBOT: &str = "/scene/robot";
    pub const HEADING: &str = "/scene/robot/heading";
    pub const ROBOT_PATH: &str = "/scene/path";

    /// SequentialTouch, in 3-D in the torso frame (x forward, y left, z up; metres; the view
    /// coordinates are logged static at the root): the collision shapes of the torso and both
    /// arms posed every frame (boxes, capsules and any spheres; torso
    /// grey, left arm blue, right arm orange), the red, green and blue balls (faint until touched
    /// in order), both hand tips (left, right) and their trails over the episode.
    pub const ROOT: &str = "/scene";
    pub const ARM_BOXES: &str = "/scene/arms/boxes";
    pub const ARM_CAPSULES: &str = "/scene/arms/capsules";
    pub const ARM_SPHERES: &str = "/scene/arms/spheres";
    pub const BALLS: &str = "/scene/balls";
    pub const HAND_TIPS: &str = "/scene/hand_tips";
    pub const HAND_TRAILS: &str = "/scene/hand_trails";
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The paths recordings have always had (the README's Rerun table, tools/check_rrd.py and
    /// viewers' saved layouts name them), now read from the metrics table.
    #[test]
    fn the_metric_paths_are_the_recorded_ones() {
        let curves: Vec<&str> = COLUMNS.iter().filter_map(|c| c.rerun).collect();
        assert_eq!(
            curves,
            [
                "/train/return",
                "/train/discounted_return",
                "/train/success",
                "/train/length",
                "/train/eval/return",
                "/train/eval/success",
                "/train/loss/critic",
                "/train/loss/policy",
                "/train/mean_abs_td",
                "/train/rho/experience",
                "/train/rho/demonstration",
                "/train/priority/demonstration",
                "/train/priority/experience",
                "/train/stability/demo_share",
                "/train/stability/mean_abs_mu",
                "/train/stability/mu_saturation",
                "/train/stability/q_minus_return",
                "/train/policy_learning_rate",
            ]
        );
        let steps: Vec<&str> = readerlab_run::metrics::step_paths().map(|(p, _)| p).collect();
        assert_eq!(steps, ["/learn/loss/critic", "/learn/loss/policy", "/learn/mean_abs_td", "/learn/grad_norm/policy", "/learn/grad_norm/value"]);
        assert_eq!(train(Metric::DemoPriority), "/train/priority/demonstration");
        assert_eq!(learn_step(Metric::ValueGradNorm), "/learn/grad_norm/value");
    }

    #[test]
    #[should_panic(expected = "has no training curve")]
    fn a_column_without_a_curve_has_no_path() {
        let _ = train(Metric::Episode);
    }
}
