//! Every entity path and timeline readerlab writes to a recording, in one place (the README's
//! Rerun section lists the same). Tools that read recordings (tools/check_rrd.py) rely on these
//! names: change them here and there together.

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

/// Training curves, one value per episode (timelines `episode`, `step`, `learning_step`,
/// `sim_time`); the values are those of the episode's row in metrics.csv.
pub mod train {
    pub const RETURN: &str = "/train/return";
    pub const DISCOUNTED_RETURN: &str = "/train/discounted_return";
    pub const SUCCESS: &str = "/train/success";
    pub const LENGTH: &str = "/train/length";
    pub const EVAL_RETURN: &str = "/train/eval/return";
    pub const EVAL_SUCCESS: &str = "/train/eval/success";
    /// Means over the episode's learning steps.
    pub const CRITIC_LOSS: &str = "/train/loss/critic";
    pub const POLICY_LOSS: &str = "/train/loss/policy";
    pub const MEAN_ABS_TD: &str = "/train/mean_abs_td";
    pub const RHO_EXPERIENCE: &str = "/train/rho/experience";
    pub const RHO_DEMONSTRATION: &str = "/train/rho/demonstration";
    /// The stability signals of metrics.csv (docs/results/stability.md).
    pub const DEMO_SHARE: &str = "/train/stability/demo_share";
    pub const MEAN_ABS_MU: &str = "/train/stability/mean_abs_mu";
    pub const MU_SATURATION: &str = "/train/stability/mu_saturation";
    pub const Q_MINUS_RETURN: &str = "/train/stability/q_minus_return";
    /// The policy's learning rate after the episode (it drops when the policy hold starts).
    pub const POLICY_LEARNING_RATE: &str = "/train/policy_learning_rate";
    /// Mean replay priority of demonstration and of experience episodes after the episode's
    /// learning (the paper's priority figure: both series share the `/train/priority` view).
    pub const PRIORITY_DEMONSTRATION: &str = "/train/priority/demonstration";
    pub const PRIORITY_EXPERIENCE: &str = "/train/priority/experience";
}

/// Every learning step (timelines `learning_step` and `episode`).
pub mod learn {
    pub const CRITIC_LOSS: &str = "/learn/loss/critic";
    pub const POLICY_LOSS: &str = "/learn/loss/policy";
    pub const MEAN_ABS_TD: &str = "/learn/mean_abs_td";
    pub const POLICY_GRAD_NORM: &str = "/learn/grad_norm/policy";
    pub const VALUE_GRAD_NORM: &str = "/learn/grad_norm/value";
    /// Behaviour-cloning pre-training loss, one value per epoch (timeline `pretrain_epoch`).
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
