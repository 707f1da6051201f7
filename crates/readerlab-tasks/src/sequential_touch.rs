//! SequentialTouch: the ROBOTIS OP2's two 3-joint arms, simulated in rapier3d
//! ([`readerlab_sim`]), must touch a red, a green and a blue ball in that order (TASKS.md
//! section 3). Every constant comes from [`SequentialTouchConfig`].
//!
//! # Frames
//!
//! Everything is in the torso frame, the reference's `body_link`: origin centred between the
//! shoulder-pitch axes at their height, x forward, y left, z up. The torso is fixed.
//!
//! # Action (6 values)
//!
//! In the joint order `l_sho_pitch, l_sho_roll, l_el, r_sho_pitch, r_sho_roll, r_el`. Each
//! value is clipped to [-1, 1]. With `action_mode = "increment"` it moves that servo's goal by
//! `value · max_goal_step`; with `"absolute"` the goal is `value` mapped affinely from [-1, 1] onto
//! the joint's range (`lower + (value + 1)/2 · (upper − lower)`). Either way the goal is clipped
//! to the joint's limits. The servos then track their goals (speed-limited setpoint,
//! torque-limited implicit PD; see [`readerlab_sim::world`]) for `control_period` seconds of
//! simulated time in substeps of `substep`.
//!
//! # Observation (24 values)
//!
//! The six joint angles as rapier's multibody reports them (same order as the action), then for
//! each ball (red, green, blue) and each arm (left, right) the ball's centre minus that hand
//! tip, `[dx, dy, dz]` in the torso frame. The hand tip is the reference's end-effector point of
//! each lower arm, placed by rapier's link pose. Names: `l_sho_pitch` … `r_el`, then
//! `red_left_dx`, `red_left_dy`, `red_left_dz`, `red_right_dx`, … `blue_right_dz`.
//!
//! # Touches and rewards
//!
//! After every physics substep the task asks which hands touch which balls (a hand collider —
//! the lower-arm capsule — within `touch_tolerance` of a ball; the balls are static sensors and
//! never move). When the next ball in order is touched by either hand, the stage advances and
//! the step's reward gains `rewards[stage]` (0.5, 2.0, 1000.0). Touching any other ball gives
//! nothing. The third touch terminates the episode with success. Several stages can advance in
//! one control step if the touches happen at successive substeps. `truncated` is set after
//! `time_limit` steps, independently of `terminated` (Gymnasium's `TimeLimit`).
//!
//! # Placement and randomness
//!
//! On reset, with `targets` unset, the balls are drawn in the order red, green, blue from the
//! `seeding::stream(seed, Purpose::Environment)` generator, ball `k` uniform in its box
//! [`SequentialTouchConfig::ball_box`] (the box between `layout_centre[k]` and the region
//! `ball_region_min..ball_region_max`, at `layout_scale` of the way: 0 is the centre layout, 1
//! the whole region for every ball) and redrawn until it is at least `min_ball_separation`
//! from the balls already placed, reachable by at least one hand (the FK helper's inverse
//! kinematics brings a tip within `reach_tolerance` of the centre, within the joint limits), and
//! not already touching the arms at the initial pose. With `targets` set, those centres are used
//! every episode; the task refuses to build if one is unreachable. Fixed targets also reject a
//! layout whose balls are closer than `min_ball_separation` (scenario validation).
//!
//! # Scene
//!
//! [`Task::scene`] is the torso frame in 3-D: every collision shape of every link posed as the
//! simulation has it (the torso see-through grey, the left arm blue, the right orange), the
//! three balls (faint until touched in order, labelled with their place in it), both hand tips
//! and their trails over the episode.

use std::any::Any;
use std::path::Path;
use std::sync::Arc;

use nalgebra::{Point3, Vector3};
use rand::RngExt;
use readerlab_scenario::{ActionMode, BALL_NAMES, SequentialTouchConfig};
use readerlab_sim::model::JOINT_NAMES;
use readerlab_sim::{ArmModel, ArmWorld, Kinematics, ShapeKind, Side, SimConfig, SimError};

use crate::picture::{LEFT_ARM, PAPER, RIGHT_ARM, Sketch, TARGET_COLOURS, TORSO, faint};
use crate::scene::{Changes, FAINT, Geometry, Part, Scene, rgba};
use crate::seeding::{self, Purpose, Rng};
use crate::{BoxSpec, StepError, StepInfo, StepOutcome, Task, TaskSpec, check_finite};

/// The number of observation elements.
pub const OBSERVATION_SIZE: usize = 24;

/// Observation element names, in order.
pub fn observation_names() -> Vec<String> {
    let mut names: Vec<String> = JOINT_NAMES.iter().map(|n| n.to_string()).collect();
    for ball in BALL_NAMES {
        for side in Side::BOTH {
            for axis in ["dx", "dy", "dz"] {
                names.push(format!("{ball}_{}_{axis}", side.name()));
            }
        }
    }
    names
}

/// Draws of one ball before the whole layout is redrawn, and redraws before reset gives up.
const PLACEMENT_ATTEMPTS: usize = 2_000;
const LAYOUT_RESTARTS: usize = 50;

/// A point uniform in the box `lo..hi` (three draws, one per axis).
/// Whether two ball centres are at least `separation` apart (placement's test and its check's).
fn far_apart(a: &[f64; 3], b: &[f64; 3], separation: f64) -> bool {
    (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>() >= separation * separation
}

fn draw_in_box(rng: &mut Rng, lo: [f64; 3], hi: [f64; 3]) -> [f64; 3] {
    let u: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>());
    std::array::from_fn(|k| lo[k] + u[k] * (hi[k] - lo[k]))
}

/// Why the task could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TouchError {
    #[error("{0}")]
    Sim(#[from] SimError),
    #[error("{key}: the {ball} ball at {position:?} is out of reach: the nearest hand tip gets {error:.4} m from it (task.reach_tolerance is {tolerance})")]
    Unreachable { key: &'static str, ball: &'static str, position: [f64; 3], error: f64, tolerance: f64 },
    #[error("{key}: the {ball} ball at {position:?} already touches the {side} arm at the initial pose")]
    TouchingAtStart { key: &'static str, ball: &'static str, position: [f64; 3], side: &'static str },
    #[error("task.initial_angles: {0}")]
    InitialAngles(String),
    #[error(
        "task.ball_region_min/max: under 2% of {attempts} points drawn in a ball's box can be reached by a hand (within task.reach_tolerance, not touching the start pose): widen the region or move it towards the hands"
    )]
    Placement { attempts: usize },
    #[error(
        "task.min_ball_separation: only {good} of {layouts} random layouts of reachable balls are {separation} m apart (placement needs at least 1 in 200): lower task.min_ball_separation or widen the ball region"
    )]
    Separation { separation: f64, good: usize, layouts: usize },
}

/// A joint further than this outside its limits (rad) has been thrown there by an integration
/// that blew up: at the default constants rapier holds a limit to within a millirad against
/// saturating commands, and to within 0.2 rad anywhere in the validated ranges.
pub const ANGLE_MARGIN: f64 = 1.0;
/// A joint faster than this many times its servo's speed limit has been thrown by an
/// integration that blew up. Random saturating commands stay under 3 times at the default
/// gravity; an arm with slack servos falling under gravity 1000 swings at ~30 times (physics,
/// not divergence), so the margin is ten times more.
pub const SPEED_MARGIN: f64 = 500.0;

/// The sequential touching task.
pub struct SequentialTouch {
    config: SequentialTouchConfig,
    spec: TaskSpec,
    world: ArmWorld,
    kinematics: Kinematics,
    rng: Rng,
    balls: [[f64; 3]; 3],
    link_names: [Arc<str>; 7],
    stage: usize,
    elapsed: u32,
    /// Left, right hand touching red, green, blue after the last step.
    touching: [[bool; 3]; 2],
    running: bool,
}

impl SequentialTouch {
    /// Build the task: read the URDF (the bundled one or `config.urdf`, a path already resolved
    /// against the scenario's folder), build the world, check fixed targets.
    pub fn new(config: SequentialTouchConfig) -> Result<SequentialTouch, TouchError> {
        let model = if config.uses_bundled_urdf() { ArmModel::bundled() } else { ArmModel::from_urdf_file(Path::new(&config.urdf))? };
        SequentialTouch::with_model(config, model)
    }

    /// Build the task on an already loaded model.
    pub fn with_model(config: SequentialTouchConfig, model: ArmModel) -> Result<SequentialTouch, TouchError> {
        let limits = model.limits();
        for (i, q) in config.initial_angles.iter().enumerate() {
            let [lo, hi] = limits[i];
            if !(lo..=hi).contains(q) {
                return Err(TouchError::InitialAngles(format!("{} = {q} is outside the joint's limits [{lo}, {hi}]", JOINT_NAMES[i])));
            }
        }
        let sim = SimConfig {
            substep: config.substep,
            control_period: config.control_period,
            gravity: config.gravity,
            servo_stiffness: config.servo_stiffness,
            servo_damping: config.servo_damping,
            solver_iterations: config.solver_iterations as usize,
            ball_radius: config.ball_radius,
            touch_tolerance: config.touch_tolerance,
            self_collision: config.self_collision,
        };
        let kinematics = Kinematics::new(&model);
        let link_names: [Arc<str>; 7] = std::array::from_fn(|k| Arc::from(if k == 0 { model.root.as_str() } else { model.joints[k - 1].child.as_str() }));
        let world = ArmWorld::new(model, sim)?;

        let names = observation_names();
        let mut elements: Vec<(&str, f32, f32)> = Vec::with_capacity(OBSERVATION_SIZE);
        for (i, name) in names.iter().enumerate() {
            // Joints may overshoot their limits slightly under load; relative coordinates stay
            // within the arm's reach plus the ball region, well inside ±1 m.
            let (lo, hi) = if i < 6 { ((limits[i][0] - 0.1) as f32, (limits[i][1] + 0.1) as f32) } else { (-1.0, 1.0) };
            elements.push((name, lo, hi));
        }
        let actions: Vec<(&str, f32, f32)> = JOINT_NAMES.iter().map(|n| (*n, -1.0, 1.0)).collect();
        let spec = TaskSpec {
            name: "sequential-touch",
            observation: BoxSpec::new(&elements),
            action: BoxSpec::new(&actions),
            time_limit: config.time_limit,
            control_period: config.control_period,
        };
        let mut task = SequentialTouch {
            config,
            spec,
            world,
            kinematics,
            rng: seeding::stream(0, Purpose::Environment),
            balls: [[0.0; 3]; 3],
            link_names,
            stage: 0,
            elapsed: 0,
            touching: [[false; 3]; 2],
            running: false,
        };
        // A fixed layout must be playable; so must the centre that draws shrink towards.
        let fixed = match &task.config.targets {
            Some(targets) => Some(("task.targets", [targets[0], targets[1], targets[2]])),
            None if task.config.layout_scale < 1.0 => Some(("task.layout_centre", task.config.layout_centre)),
            None => None,
        };
        if let Some((key, balls)) = fixed {
            for (k, t) in balls.iter().enumerate() {
                let (error, _) = task.nearest_reach(t);
                if error > task.config.reach_tolerance {
                    return Err(TouchError::Unreachable { key, ball: BALL_NAMES[k], position: *t, error, tolerance: task.config.reach_tolerance });
                }
            }
            task.place(&balls)?;
            for side in Side::BOTH {
                if let Some(b) = (0..3).find(|&b| task.touching[side.index()][b]) {
                    return Err(TouchError::TouchingAtStart { key, ball: BALL_NAMES[b], position: balls[b], side: side.name() });
                }
            }
        }
        Ok(task)
    }

    pub fn config(&self) -> &SequentialTouchConfig {
        &self.config
    }

    /// The simulation (for tests and viewers).
    pub fn world(&self) -> &ArmWorld {
        &self.world
    }

    /// The rapier-free kinematics of the same model.
    pub fn kinematics(&self) -> &Kinematics {
        &self.kinematics
    }

    /// Ball centres (red, green, blue), torso frame.
    pub fn balls(&self) -> [[f64; 3]; 3] {
        self.balls
    }

    /// Balls touched in order so far (0 to 3).
    pub fn stage(&self) -> usize {
        self.stage
    }

    /// The ball to touch next (0 red, 1 green, 2 blue), or `None` when all are.
    pub fn next_ball(&self) -> Option<usize> {
        (self.stage < 3).then_some(self.stage)
    }

    pub fn elapsed(&self) -> u32 {
        self.elapsed
    }

    /// Which hand (left, right) touches which ball at the end of the last step.
    pub fn touching(&self) -> [[bool; 3]; 2] {
        self.touching
    }

    /// The current servo goals.
    pub fn goals(&self) -> [f64; 6] {
        self.world.goals()
    }

    /// The smallest distance a hand tip can get to `point` within the joint limits, and that hand.
    pub fn nearest_reach(&self, point: &[f64; 3]) -> (f64, Side) {
        let target = Vector3::from(*point);
        let mut best = (f64::INFINITY, Side::Left);
        for side in Side::BOTH {
            let q = self.config.initial_angles;
            let start = [q[3 * side.index()], q[3 * side.index() + 1], q[3 * side.index() + 2]];
            let solution = self.kinematics.solve_ik(side, &target, &start);
            if solution.error < best.0 {
                best = (solution.error, side);
            }
        }
        best
    }

    /// Start a fresh episode with these ball centres (the generator is not touched).
    pub fn set_layout(&mut self, balls: &[[f64; 3]; 3]) -> Result<(), TouchError> {
        self.place(balls)
    }

    fn place(&mut self, balls: &[[f64; 3]; 3]) -> Result<(), TouchError> {
        self.world.reset(&self.config.initial_angles, balls)?;
        self.balls = *balls;
        self.stage = 0;
        self.elapsed = 0;
        self.touching = self.world.touches();
        self.running = true;
        Ok(())
    }

    fn draw_layout(&mut self) -> [[f64; 3]; 3] {
        let boxes: [([f64; 3], [f64; 3]); 3] = std::array::from_fn(|k| self.config.ball_box(k));
        for _ in 0..LAYOUT_RESTARTS {
            let mut balls = [[0.0; 3]; 3];
            let mut placed = 0;
            'ball: while placed < 3 {
                let (lo, hi) = boxes[placed];
                for _ in 0..PLACEMENT_ATTEMPTS {
                    let p = draw_in_box(&mut self.rng, lo, hi);
                    let apart = balls[..placed].iter().all(|o| far_apart(o, &p, self.config.min_ball_separation));
                    if apart && self.nearest_reach(&p).0 <= self.config.reach_tolerance && !self.touches_start_pose(&p) {
                        balls[placed] = p;
                        placed += 1;
                        continue 'ball;
                    }
                }
                break;
            }
            if placed == 3 {
                return balls;
            }
        }
        // Reset cannot return an error (Gymnasium's reset does not fail): `check_region` refuses
        // (when the task is built from a scenario) regions where good layouts are rarer than 1
        // in 200, and with more than that, 50 restarts of 2,000 draws per ball do not all fail.
        panic!("sequential-touch: no layout found after {} draws in a region that check_region accepted", PLACEMENT_ATTEMPTS * LAYOUT_RESTARTS);
    }

    /// Whether a ball at `p` would touch an arm link in the initial pose (FK, no rapier: the
    /// distance from the ball centre to every arm capsule's segment or box).
    fn touches_start_pose(&self, p: &[f64; 3]) -> bool {
        let poses = self.kinematics.link_poses(&self.config.initial_angles);
        let centre = nalgebra::Point3::from(*p);
        let reach = self.config.ball_radius + self.config.touch_tolerance;
        for (k, pose) in poses.iter().enumerate() {
            for shape in &self.world.model().shapes[k + 1] {
                let local = (pose * shape.pose).inverse() * centre;
                let d = match shape.kind {
                    ShapeKind::Capsule { half_height, radius } => {
                        let z = local.z.clamp(-half_height, half_height);
                        (local.coords - Vector3::new(0.0, 0.0, z)).norm() - radius
                    }
                    ShapeKind::Ball { radius } => local.coords.norm() - radius,
                    ShapeKind::Box { half_extents: h } => {
                        let outside = Vector3::new((local.x.abs() - h[0]).max(0.0), (local.y.abs() - h[1]).max(0.0), (local.z.abs() - h[2]).max(0.0));
                        outside.norm()
                    }
                };
                if d <= reach {
                    return true;
                }
            }
        }
        false
    }

    /// Check that random placement can succeed, quickly: from a scratch generator, draw points
    /// in each ball's box, keep those a hand can reach without touching the start pose, and
    /// try layouts made of them for the separation. Used when a task is built from a scenario,
    /// so a region or separation that placement could not (or only after minutes) satisfy is an
    /// error there, not a panic or a hang at reset.
    pub fn check_region(&mut self) -> Result<(), TouchError> {
        if self.config.targets.is_some() {
            return Ok(());
        }
        let saved = self.rng.clone();
        let result = self.check_region_with_scratch_draws();
        self.rng = saved;
        result
    }

    fn check_region_with_scratch_draws(&mut self) -> Result<(), TouchError> {
        const POINTS: usize = 400;
        const LAYOUTS: usize = 4_000;
        let separation = self.config.min_ball_separation;
        // Each ball's box separately (they are one box, the region, at layout_scale 1).
        let distinct = if self.config.layout_scale < 1.0 { 3 } else { 1 };
        let mut usable: Vec<Vec<[f64; 3]>> = Vec::with_capacity(distinct);
        for k in 0..distinct {
            let (lo, hi) = self.config.ball_box(k);
            let drawn: Vec<[f64; 3]> = (0..POINTS).map(|_| draw_in_box(&mut self.rng, lo, hi)).collect();
            let points: Vec<[f64; 3]> =
                drawn.into_iter().filter(|p| self.nearest_reach(p).0 <= self.config.reach_tolerance && !self.touches_start_pose(p)).collect();
            // With under 2% of the box usable, placement would need hundreds of draws per ball.
            if points.len() * 50 < POINTS {
                return Err(TouchError::Placement { attempts: POINTS });
            }
            usable.push(points);
        }
        // Layouts of usable points, each ball from its own box: placement draws balls one by one
        // and restarts, so it succeeds fast when a fair share of these layouts are far enough
        // apart, and spins (or gives up) when almost none are.
        let pick = |rng: &mut Rng, k: usize| {
            let points = &usable[k.min(distinct - 1)];
            points[rng.random_range(0..points.len())]
        };
        let good = (0..LAYOUTS)
            .filter(|_| {
                let balls = [pick(&mut self.rng, 0), pick(&mut self.rng, 1), pick(&mut self.rng, 2)];
                far_apart(&balls[0], &balls[1], separation) && far_apart(&balls[0], &balls[2], separation) && far_apart(&balls[1], &balls[2], separation)
            })
            .count();
        if good * 200 < LAYOUTS {
            return Err(TouchError::Separation { separation, good, layouts: LAYOUTS });
        }
        Ok(())
    }

    /// The action that moves the servo goals by `increments` (in units of `max_goal_step`, as the
    /// increment mode reads them) in the task's `action_mode`: demonstrators plan in increments
    /// and play the same motion in either mode.
    pub fn action_from_increments(&self, increments: &[f64; 6]) -> Vec<f32> {
        match self.config.action_mode {
            ActionMode::Increment => increments.iter().map(|&v| v as f32).collect(),
            ActionMode::Absolute => {
                let goals = self.world.goals();
                let limits = self.world.model().limits();
                (0..6)
                    .map(|i| {
                        let [lo, hi] = limits[i];
                        absolute_action(goals[i] + self.config.max_goal_step * increments[i].clamp(-1.0, 1.0), lo, hi)
                    })
                    .collect()
            }
        }
    }

    /// The action that asks for these servo goals as nearly as the action mode allows: in
    /// absolute mode the goals themselves (clipped to the joints' limits), in increment mode one
    /// step of at most `max_goal_step` towards them.
    pub fn action_from_goals(&self, wanted: &[f64; 6]) -> Vec<f32> {
        match self.config.action_mode {
            ActionMode::Increment => {
                let goals = self.world.goals();
                let increments: [f64; 6] = std::array::from_fn(|i| ((wanted[i] - goals[i]) / self.config.max_goal_step).clamp(-1.0, 1.0));
                self.action_from_increments(&increments)
            }
            ActionMode::Absolute => {
                let limits = self.world.model().limits();
                (0..6)
                    .map(|i| {
                        let [lo, hi] = limits[i];
                        absolute_action(wanted[i], lo, hi)
                    })
                    .collect()
            }
        }
    }

    /// The servo goals an action asks for (clipped to [-1, 1] first).
    fn goals_for_action(&self, action: &[f32]) -> [f64; 6] {
        let goals = self.world.goals();
        match self.config.action_mode {
            ActionMode::Increment => std::array::from_fn(|i| goals[i] + self.config.max_goal_step * (action[i] as f64).clamp(-1.0, 1.0)),
            ActionMode::Absolute => {
                let limits = self.world.model().limits();
                std::array::from_fn(|i| {
                    let [lo, hi] = limits[i];
                    lo + ((action[i] as f64).clamp(-1.0, 1.0) + 1.0) / 2.0 * (hi - lo)
                })
            }
        }
    }

    /// [`StepError::Diverged`] unless the arm's joint angles and velocities are finite and
    /// physically possible: a state the integrator has blown up can stay finite for a long time
    /// (angles of 1e26 rad) and still touch balls, so finiteness alone lets it through.
    fn check_state(&self) -> Result<(), StepError> {
        let step = self.elapsed + 1;
        let (angles, velocities) = (self.world.joint_angles(), self.world.joint_velocities());
        check_finite(self.spec.name, step, "a joint angle", &angles)?;
        check_finite(self.spec.name, step, "a joint velocity", &velocities)?;
        let diverged = |what, why| Err(StepError::Diverged { task: self.spec.name, step, what, why });
        for (k, joint) in self.world.model().joints.iter().enumerate() {
            let (lo, hi) = (joint.lower, joint.upper);
            if angles[k] < lo - ANGLE_MARGIN || angles[k] > hi + ANGLE_MARGIN {
                return diverged("a joint angle", "is more than 1 rad outside the joint's limits");
            }
            if velocities[k].abs() > SPEED_MARGIN * joint.velocity {
                return diverged("a joint velocity", "is more than 500 times the servo's speed limit");
            }
        }
        Ok(())
    }

    /// Write the current observation.
    pub fn observe_into(&self, observation: &mut [f32]) {
        let len = observation.len();
        let obs: &mut [f32; OBSERVATION_SIZE] =
            observation.try_into().unwrap_or_else(|_| panic!("sequential-touch writes {OBSERVATION_SIZE} observation values, the buffer holds {len}"));
        let angles = self.world.joint_angles();
        for i in 0..6 {
            obs[i] = angles[i] as f32;
        }
        let tips = self.world.hand_tips();
        for (b, ball) in self.balls.iter().enumerate() {
            for side in 0..2 {
                for k in 0..3 {
                    obs[6 + 6 * b + 3 * side + k] = (ball[k] - tips[side][k]) as f32;
                }
            }
        }
    }
}

impl Task for SequentialTouch {
    fn spec(&self) -> &TaskSpec {
        &self.spec
    }

    fn reset_into(&mut self, seed: Option<u64>, observation: &mut [f32]) {
        if let Some(seed) = seed {
            self.rng = seeding::stream(seed, Purpose::Environment);
        }
        let balls = match &self.config.targets {
            Some(t) => [t[0], t[1], t[2]],
            None => self.draw_layout(),
        };
        // The model and constants were accepted when the world was built; rebuilding it from
        // them cannot fail.
        self.place(&balls).unwrap_or_else(|e| panic!("sequential-touch reset: {e}"));
        self.observe_into(observation);
    }

    fn advance(&mut self, action: &[f32], observation: &mut [f32]) -> Result<StepOutcome, StepError> {
        let next = self.goals_for_action(action);
        self.world.set_goals(&next);
        let mut reward = 0.0;
        for _ in 0..self.world.substeps_per_step() {
            self.world.substep();
            // A non-finite state must not reach rapier's next substep (its bounding boxes assert).
            if let Err(e) = self.check_state() {
                self.running = false;
                return Err(e);
            }
            let touching = self.world.touches();
            if self.stage < 3 && (touching[0][self.stage] || touching[1][self.stage]) {
                reward += self.config.rewards[self.stage];
                self.stage += 1;
            }
        }
        self.touching = self.world.touches();
        self.elapsed += 1;
        let terminated = self.stage == 3;
        let truncated = self.elapsed >= self.config.time_limit;
        self.running = !(terminated || truncated);
        self.observe_into(observation);
        Ok(StepOutcome { reward, terminated, truncated, info: StepInfo { success: terminated, stage: self.stage as u32 } })
    }

    fn episode_over(&self) -> bool {
        !self.running
    }

    fn extras(&self) -> Vec<(&'static str, f64)> {
        let tips = self.world.hand_tips();
        let t = |side: usize, ball: usize| if self.touching[side][ball] { 1.0 } else { 0.0 };
        vec![
            ("stage", self.stage as f64),
            ("left_touch_red", t(0, 0)),
            ("left_touch_green", t(0, 1)),
            ("left_touch_blue", t(0, 2)),
            ("right_touch_red", t(1, 0)),
            ("right_touch_green", t(1, 1)),
            ("right_touch_blue", t(1, 2)),
            ("left_tip_x", tips[0].x),
            ("left_tip_y", tips[0].y),
            ("left_tip_z", tips[0].z),
            ("right_tip_x", tips[1].x),
            ("right_tip_y", tips[1].y),
            ("right_tip_z", tips[1].z),
        ]
    }

    fn as_any(&self) -> &dyn Any {
        self
    }

    fn scene(&self) -> Option<Scene> {
        let mut scene = Scene::space();
        let mut boxes = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut capsules = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        let mut spheres = (Vec::new(), Vec::new(), Vec::new());
        let point = |p: Point3<f64>| [p.x as f32, p.y as f32, p.z as f32];
        for (link, shapes) in self.world.model().shapes.iter().enumerate() {
            // See-through torso: it would hide whichever arm is behind it from the camera.
            let colour = match &self.link_names[link] {
                name if name.starts_with("l_") => rgba(LEFT_ARM, 255),
                name if name.starts_with("r_") => rgba(RIGHT_ARM, 255),
                _ => rgba(TORSO, 60),
            };
            for (k, shape) in shapes.iter().enumerate() {
                let pose = self.world.shape_pose(link, k);
                let centre = point(pose.transform_point(&Point3::origin()));
                match shape.kind {
                    ShapeKind::Box { half_extents: h } => {
                        let q = pose.rotation.quaternion().coords;
                        boxes.0.push(centre);
                        boxes.1.push([h[0] as f32, h[1] as f32, h[2] as f32]);
                        boxes.2.push([q.x as f32, q.y as f32, q.z as f32, q.w as f32]);
                        boxes.3.push(colour);
                    }
                    ShapeKind::Capsule { half_height, radius } => {
                        // Ours are centred on the shape's origin along its local z.
                        capsules.0.push(point(pose.transform_point(&Point3::new(0.0, 0.0, -half_height))));
                        capsules.1.push(point(pose.transform_point(&Point3::new(0.0, 0.0, half_height))));
                        capsules.2.push(radius as f32);
                        capsules.3.push(colour);
                    }
                    ShapeKind::Ball { radius } => {
                        spheres.0.push(centre);
                        spheres.1.push(radius as f32);
                        spheres.2.push(colour);
                    }
                }
            }
        }
        let every = Changes::EveryStep;
        scene.add(Part::new("arms/boxes", every, Geometry::Boxes { centres: boxes.0, half_sizes: boxes.1, rotations: boxes.2 }, [0; 4]).colours(boxes.3));
        scene
            .add(Part::new("arms/capsules", every, Geometry::Capsules { starts: capsules.0, ends: capsules.1, radii: capsules.2 }, [0; 4]).colours(capsules.3));
        scene.add(Part::new("arms/spheres", every, Geometry::Spheres { centres: spheres.0, radii: spheres.1 }, [0; 4]).colours(spheres.2));
        let tips = self.world.hand_tips().map(|t| point(Point3::from(t)));
        let hands = vec![rgba(LEFT_ARM, 255), rgba(RIGHT_ARM, 255)];
        scene.add(Part::new("hand_trails", every, Geometry::Trail { points: tips.to_vec(), radius: 0.0015 }, [0; 4]).colours(hands.clone()));
        scene.add(Part::new("hand_tips", every, Geometry::Points { centres: tips.to_vec(), radii: vec![0.004] }, [0; 4]).colours(hands));
        let labels = (0..3)
            .map(|b| {
                let state = match b.cmp(&self.stage) {
                    std::cmp::Ordering::Less => "touched",
                    std::cmp::Ordering::Equal => "next",
                    std::cmp::Ordering::Greater => "waiting",
                };
                format!("{} {}: {state}", b + 1, BALL_NAMES[b])
            })
            .collect();
        let colours = (0..3).map(|b| rgba(TARGET_COLOURS[b], if b < self.stage { 255 } else { FAINT })).collect();
        let centres = self.balls.iter().map(|p| point(Point3::from(*p))).collect();
        let balls = Geometry::Spheres { centres, radii: vec![self.config.ball_radius as f32] };
        scene.add(Part::new("balls", Changes::WithStage, balls, [0; 4]).colours(colours).labels(labels));
        Some(scene)
    }

    /// Two views side by side, both upright (z up): from the front (the robot's left on the
    /// right of the picture) and from the robot's right side (forward to the right). Every
    /// collision shape is projected flat — a box as the hull of its corners, a capsule as a
    /// round-ended stroke — and painted far to near; the balls faint until touched.
    fn sketch(&self) -> Option<Sketch> {
        /// A flat shape in torso coordinates, before it is placed in one of the two views.
        enum Solid {
            Points(Vec<Point3<f64>>),
            Stroke(Point3<f64>, Point3<f64>, f64),
            Ball(Point3<f64>, f64),
        }
        let mut solids: Vec<(Solid, [u8; 3])> = Vec::new();
        for (link, shapes) in self.world.model().shapes.iter().enumerate() {
            let colour = match &self.link_names[link] {
                name if name.starts_with("l_") => LEFT_ARM,
                name if name.starts_with("r_") => RIGHT_ARM,
                _ => TORSO,
            };
            for (k, shape) in shapes.iter().enumerate() {
                let pose = self.world.shape_pose(link, k);
                let solid = match shape.kind {
                    ShapeKind::Box { half_extents: h } => {
                        Solid::Points((0..8).map(|c| pose.transform_point(&Point3::new(h[0] * sign(c & 1), h[1] * sign(c & 2), h[2] * sign(c & 4)))).collect())
                    }
                    ShapeKind::Capsule { half_height, radius } => Solid::Stroke(
                        pose.transform_point(&Point3::new(0.0, 0.0, -half_height)),
                        pose.transform_point(&Point3::new(0.0, 0.0, half_height)),
                        radius,
                    ),
                    ShapeKind::Ball { radius } => Solid::Ball(pose.transform_point(&Point3::origin()), radius),
                };
                solids.push((solid, colour));
            }
        }
        for (b, p) in self.balls.iter().enumerate() {
            let colour = if b < self.stage { TARGET_COLOURS[b] } else { faint(TARGET_COLOURS[b], PAPER) };
            solids.push((Solid::Ball(Point3::new(p[0], p[1], p[2]), self.config.ball_radius), colour));
        }
        // What the picture frames: the arms' workspace and the ball region, fixed for the task
        // so that the picture does not move from step to step.
        let r = self.config.ball_radius;
        let (lo, hi) = (self.config.ball_region_min, self.config.ball_region_max);
        let lo = [lo[0].min(-0.12) - r, lo[1].min(-0.30) - r, lo[2].min(-0.32) - r];
        let hi = [hi[0].max(0.30) + r, hi[1].max(0.30) + r, hi[2].max(0.20) + r];
        let gap = 0.04;
        let side_offset = hi[1] - lo[1] + gap;
        let mut sketch = Sketch::new([-hi[1], lo[2], side_offset + hi[0] - lo[0] - hi[1], hi[2]], PAPER);
        // (depth along the view, where a torso point lands in the picture) for each view.
        type View = (fn(&Point3<f64>) -> f64, Box<dyn Fn(&Point3<f64>) -> [f64; 2]>);
        let views: [View; 2] = [(|p| p.x, Box::new(|p| [-p.y, p.z])), (|p| -p.y, Box::new(move |p| [side_offset - hi[1] + p.x - lo[0], p.z]))];
        for (depth, place) in &views {
            let centre = |solid: &Solid| match solid {
                Solid::Points(points) => depth(&Point3::from(points.iter().map(|p| p.coords).sum::<Vector3<f64>>() / points.len() as f64)),
                Solid::Stroke(a, b, _) => depth(&nalgebra::center(a, b)),
                Solid::Ball(c, _) => depth(c),
            };
            let mut order: Vec<usize> = (0..solids.len()).collect();
            order.sort_by(|&a, &b| centre(&solids[a].0).total_cmp(&centre(&solids[b].0)));
            for i in order {
                let (solid, colour) = &solids[i];
                match solid {
                    Solid::Points(points) => sketch.polygon(points.iter().map(place).collect(), *colour),
                    Solid::Stroke(a, b, radius) => sketch.line(place(a), place(b), 2.0 * radius, *colour),
                    Solid::Ball(c, radius) => sketch.disc(place(c), *radius, *colour),
                }
            }
        }
        let divider = side_offset - hi[1] - gap / 2.0;
        sketch.line([divider, lo[2]], [divider, hi[2]], 0.002, TORSO);
        Some(sketch)
    }
}

/// `-1` for a clear bit, `1` for a set one: the eight corners of a box from 0..8.
fn sign(bit: usize) -> f64 {
    if bit == 0 { -1.0 } else { 1.0 }
}

/// The absolute-mode action that asks for servo goal `goal` of a joint with limits `lo..hi`
/// (the goal clipped to them first): [`SequentialTouch::goals_for_action`]'s inverse.
fn absolute_action(goal: f64, lo: f64, hi: f64) -> f32 {
    (2.0 * (goal.clamp(lo, hi) - lo) / (hi - lo) - 1.0).clamp(-1.0, 1.0) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Constants that validation now refuses (gravity 200 at a 0.2 s substep) once gave joint
    /// angles of 1e26 rad with finite values throughout, and "successes": the task itself
    /// reports such a state as diverged.
    #[test]
    fn a_state_beyond_the_joint_limits_is_divergence() {
        let config = SequentialTouchConfig { gravity: 200.0, substep: 0.2, control_period: 0.2, time_limit: 50, ..SequentialTouchConfig::default() };
        let mut task = SequentialTouch::new(config).unwrap();
        let mut observation = vec![0.0; OBSERVATION_SIZE];
        let mut failure = None;
        for episode in 0..4 {
            task.reset_into(Some(episode), &mut observation);
            for t in 0..50 {
                let sign = if (t / 3) % 2 == 0 { 1.0 } else { -1.0 };
                match task.advance(&[sign; 6], &mut observation) {
                    Ok(outcome) => {
                        let limits = task.world().model().limits();
                        let angles = task.world().joint_angles();
                        assert!(
                            (0..6).all(|k| angles[k] >= limits[k][0] - ANGLE_MARGIN && angles[k] <= limits[k][1] + ANGLE_MARGIN),
                            "step {t} returned {angles:?}"
                        );
                        if outcome.terminated || outcome.truncated {
                            break;
                        }
                    }
                    Err(e) => {
                        failure = Some(e);
                        break;
                    }
                }
            }
            if failure.is_some() {
                break;
            }
        }
        let Some(StepError::Diverged { what, why, .. }) = failure else { panic!("expected divergence, got {failure:?}") };
        assert!(what.starts_with("a joint") && why.contains("more than"), "{what} {why}");
        assert!(task.episode_over(), "a diverged episode is over");
    }
}
