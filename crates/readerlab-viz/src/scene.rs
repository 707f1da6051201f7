//! What one frame of a task looks like: the agent's signals (observation, action, reward) for
//! every task, and a drawing of the task's full state for the tasks readerlab knows.
//!
//! A [`Scene`] reads the state through [`Task::as_any`] and the concrete task types, so the
//! tasks know nothing about Rerun. 2-D views in Rerun draw y downwards; scenes are logged with y
//! negated so that up is up on screen (hover values show −y).

use readerlab_tasks::mountain_car::MountainCar;
use readerlab_tasks::sequential_reach::SequentialReach;
use readerlab_tasks::{Task, TaskSpec};
use rerun::{Arrows2D, Color, LineStrips2D, Points2D, RecordingStream, Scalars, SeriesLines};

use crate::paths::{scene, signals};

type Result<T = ()> = std::result::Result<T, rerun::RecordingStreamError>;

const RED: [u8; 3] = [220, 50, 47];
const GREEN: [u8; 3] = [40, 170, 70];
const BLUE: [u8; 3] = [40, 100, 230];
const TARGET_COLOURS: [[u8; 3]; 3] = [RED, GREEN, BLUE];
const TARGET_NAMES: [&str; 3] = ["red", "green", "blue"];
/// Opacity of a target not reached yet (reached ones are opaque).
const FAINT: u8 = 70;

/// Screen coordinates of a task-plane point (y up in the task, down in Rerun's 2-D views).
fn screen(x: f64, y: f64) -> [f32; 2] {
    [x as f32, -y as f32]
}

fn rgba(c: [u8; 3], a: u8) -> Color {
    Color::from_unmultiplied_rgba(c[0], c[1], c[2], a)
}

/// One step's outcome as the frame after it shows it (absent on the reset frame).
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    pub action: &'a [f32],
    pub reward: f64,
}

/// The drawing of a task, with what it accumulates over an episode (paths).
pub struct Scene {
    kind: Kind,
    spec: TaskSpec,
    extras: Vec<&'static str>,
}

enum Kind {
    MountainCar { path: Vec<[f32; 2]> },
    SequentialReach { path: Vec<[f32; 2]>, stage: Option<usize> },
    /// A task without a drawing: signals only.
    Signals,
}

impl Scene {
    /// The scene of `task`, reading its state from now on.
    pub fn for_task(task: &dyn Task) -> Scene {
        let any = task.as_any();
        let kind = if any.is::<MountainCar>() {
            Kind::MountainCar { path: Vec::new() }
        } else if any.is::<SequentialReach>() {
            Kind::SequentialReach { path: Vec::new(), stage: None }
        } else {
            Kind::Signals
        };
        Scene { kind, spec: task.spec().clone(), extras: task.extras().into_iter().map(|(name, _)| name).collect() }
    }

    /// Whether the task has a drawing beyond its signals.
    pub fn is_drawn(&self) -> bool {
        !matches!(self.kind, Kind::Signals)
    }

    /// The viewer's view of this scene.
    pub fn view(&self) -> rerun::blueprint::ContainerLike {
        crate::layout::scene_2d()
    }

    /// What never changes in a recording: series names, the hill, the field.
    pub fn log_static(&self, rec: &RecordingStream, task: &dyn Task) -> Result {
        rec.log_static(signals::OBSERVATION, &SeriesLines::new().with_names(self.spec.observation.names.iter().map(String::as_str)))?;
        rec.log_static(signals::ACTION, &SeriesLines::new().with_names(self.spec.action.names.iter().map(String::as_str)))?;
        rec.log_static(signals::STATE, &SeriesLines::new().with_names(self.extras.iter().copied()))?;
        match &self.kind {
            Kind::MountainCar { .. } => {
                let car = task.as_any().downcast_ref::<MountainCar>().expect("checked in for_task");
                let c = car.config();
                let height = hill(c.hill_frequency);
                let n = 240;
                let strip: Vec<[f32; 2]> = (0..=n)
                    .map(|i| {
                        let x = c.min_position + (c.max_position - c.min_position) * i as f64 / n as f64;
                        screen(x, height(x))
                    })
                    .collect();
                rec.log_static(scene::HILL, &LineStrips2D::new([strip]).with_colors([Color::from_rgb(110, 110, 110)]).with_radii([0.006]).with_draw_order(1.0))?;
                let (g, h) = (c.goal_position, height(c.goal_position));
                let pole = vec![screen(g, h), screen(g, h + 0.16)];
                let flag = vec![screen(g, h + 0.16), screen(g + 0.08, h + 0.13), screen(g, h + 0.10)];
                rec.log_static(scene::GOAL, &LineStrips2D::new([pole, flag]).with_colors([Color::from_rgb(200, 160, 0)]).with_radii([0.005]).with_draw_order(2.0))?;
            }
            Kind::SequentialReach { .. } => {
                let reach = task.as_any().downcast_ref::<SequentialReach>().expect("checked in for_task");
                let f = reach.config().field_size;
                let square = vec![screen(0.0, 0.0), screen(f, 0.0), screen(f, f), screen(0.0, f), screen(0.0, 0.0)];
                rec.log_static(scene::FIELD, &LineStrips2D::new([square]).with_colors([Color::from_rgb(120, 120, 120)]).with_radii([0.05]).with_draw_order(1.0))?;
            }
            Kind::Signals => {}
        }
        Ok(())
    }

    /// Log the frame showing the task's current state: right after a reset (`step` is `None`;
    /// the paths start again) or after a step.
    pub fn log_frame(&mut self, rec: &RecordingStream, task: &dyn Task, observation: &[f32], step: Option<StepView>, stage: u32) -> Result {
        rec.log(signals::OBSERVATION, &Scalars::new(observation.iter().map(|&v| f64::from(v))))?;
        if let Some(s) = step {
            rec.log(signals::ACTION, &Scalars::new(s.action.iter().map(|&v| f64::from(v))))?;
            rec.log(signals::REWARD, &Scalars::single(s.reward))?;
        }
        rec.log(signals::STAGE, &Scalars::single(f64::from(stage)))?;
        let extras = task.extras();
        if !extras.is_empty() {
            rec.log(signals::STATE, &Scalars::new(extras.iter().map(|e| e.1)))?;
        }
        let reset = step.is_none();
        match &mut self.kind {
            Kind::MountainCar { path } => {
                let car = task.as_any().downcast_ref::<MountainCar>().expect("checked in for_task");
                let height = hill(car.config().hill_frequency);
                let x = car.position();
                if reset {
                    path.clear();
                }
                path.push(screen(x, height(x)));
                rec.log(scene::CAR_PATH, &LineStrips2D::new([path.clone()]).with_colors([Color::from_rgb(60, 130, 220)]).with_radii([0.008]).with_draw_order(3.0))?;
                let label = format!("x {:.3}, v {:+.4}", x, car.velocity());
                rec.log(
                    scene::CAR,
                    &Points2D::new([screen(x, height(x) + 0.035)]).with_radii([0.035]).with_colors([Color::from_rgb(30, 30, 30)]).with_labels([label]).with_draw_order(4.0),
                )?;
            }
            Kind::SequentialReach { path, stage: logged_stage } => {
                let robot = task.as_any().downcast_ref::<SequentialReach>().expect("checked in for_task");
                let [x, y] = robot.position();
                if reset {
                    path.clear();
                    *logged_stage = None;
                }
                path.push(screen(x, y));
                // Targets change only at a reset and when one is reached.
                if *logged_stage != Some(robot.stage()) {
                    *logged_stage = Some(robot.stage());
                    log_targets(rec, robot)?;
                }
                rec.log(scene::ROBOT_PATH, &LineStrips2D::new([path.clone()]).with_colors([Color::from_rgb(90, 90, 90)]).with_radii([0.04]).with_draw_order(3.0))?;
                let radius = robot.config().half_wheelbase;
                let label = if robot.wall_hit() { "robot (hit the wall)" } else { "robot" };
                rec.log(scene::ROBOT, &Points2D::new([screen(x, y)]).with_radii([radius as f32]).with_colors([Color::from_rgb(40, 40, 40)]).with_labels([label]).with_draw_order(4.0))?;
                let h = robot.heading();
                // A unit arrow: long enough to read at the field's scale, and its length says
                // nothing the reader has to decode.
                let length = 1.0;
                rec.log(
                    scene::HEADING,
                    &Arrows2D::from_vectors([screen(length * h.cos(), length * h.sin())]).with_origins([screen(x, y)]).with_colors([Color::from_rgb(250, 170, 0)]).with_radii([0.08]).with_draw_order(5.0),
                )?;
            }
            Kind::Signals => {}
        }
        Ok(())
    }
}

/// The mountain car's track height, as Gymnasium renders it: `0.45 sin(k x) + 0.55`.
fn hill(frequency: f64) -> impl Fn(f64) -> f64 {
    move |x| 0.45 * (frequency * x).sin() + 0.55
}

/// The three targets, opaque once reached, labelled with their place in the order.
fn log_targets(rec: &RecordingStream, robot: &SequentialReach) -> Result {
    let order = robot.order();
    let stage = robot.stage();
    let targets = robot.targets();
    let mut positions = Vec::with_capacity(3);
    let mut colours = Vec::with_capacity(3);
    let mut labels = Vec::with_capacity(3);
    for (i, t) in targets.iter().enumerate() {
        let place = order.iter().position(|&o| o == i).unwrap_or(i);
        let reached = place < stage;
        positions.push(screen(t[0], t[1]));
        colours.push(rgba(TARGET_COLOURS[i], if reached { 255 } else { FAINT }));
        let state = if reached {
            "reached"
        } else if place == stage {
            "next"
        } else {
            "waiting"
        };
        labels.push(format!("{} {}: {state}", place + 1, TARGET_NAMES[i]));
    }
    let radius = robot.config().reach_radius as f32;
    rec.log(scene::TARGETS, &Points2D::new(positions).with_radii([radius]).with_colors(colours).with_labels(labels).with_draw_order(2.0))?;
    Ok(())
}
