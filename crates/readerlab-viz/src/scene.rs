//! What one frame of a task looks like: the agent's signals (observation, action, reward) for
//! every task, and a drawing of the task's full state for the tasks readerlab knows.
//!
//! A [`Scene`] reads the state through [`Task::as_any`] and the concrete task types, so the
//! tasks know nothing about Rerun. 2-D views in Rerun draw y downwards; the 2-D scenes are logged
//! with y negated so that up is up on screen (hover values show −y). SequentialTouch is drawn in
//! 3-D in its torso frame (x forward, y left, z up), exactly as the simulation poses it.

// The palette is the tasks' own, so that Rerun and `render()` pictures agree.
use readerlab_tasks::mountain_car::MountainCar;
use readerlab_tasks::picture::{LEFT_ARM, RIGHT_ARM, TARGET_COLOURS, TORSO};
use readerlab_tasks::sequential_reach::SequentialReach;
use readerlab_tasks::sequential_touch::{SceneShapeKind, SequentialTouch, TouchScene};
use readerlab_tasks::{Task, TaskSpec};
use rerun::components::FillMode;
use rerun::{
    Arrows2D, Boxes3D, Capsules3D, Color, Ellipsoids3D, LineStrips2D, LineStrips3D, Points2D, Points3D, Quaternion, RecordingStream, Scalars, SeriesLines,
    ViewCoordinates,
};

use crate::paths::{scene, signals};

type Result<T = ()> = std::result::Result<T, rerun::RecordingStreamError>;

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
    MountainCar {
        path: Vec<[f32; 2]>,
    },
    SequentialReach {
        path: Vec<[f32; 2]>,
        stage: Option<usize>,
    },
    /// The snapshot is reused frame to frame; a trail per hand tip (left, right).
    SequentialTouch {
        snapshot: Box<TouchScene>,
        trails: [Vec<[f32; 3]>; 2],
        stage: Option<usize>,
    },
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
        } else if any.is::<SequentialTouch>() {
            Kind::SequentialTouch { snapshot: Box::default(), trails: [Vec::new(), Vec::new()], stage: None }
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
        match self.kind {
            Kind::SequentialTouch { .. } => crate::layout::scene_3d(),
            _ => crate::layout::scene_2d(),
        }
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
                rec.log_static(
                    scene::HILL,
                    &LineStrips2D::new([strip]).with_colors([Color::from_rgb(110, 110, 110)]).with_radii([0.006]).with_draw_order(1.0),
                )?;
                let (g, h) = (c.goal_position, height(c.goal_position));
                let pole = vec![screen(g, h), screen(g, h + 0.16)];
                let flag = vec![screen(g, h + 0.16), screen(g + 0.08, h + 0.13), screen(g, h + 0.10)];
                rec.log_static(
                    scene::GOAL,
                    &LineStrips2D::new([pole, flag]).with_colors([Color::from_rgb(200, 160, 0)]).with_radii([0.005]).with_draw_order(2.0),
                )?;
            }
            Kind::SequentialReach { .. } => {
                let reach = task.as_any().downcast_ref::<SequentialReach>().expect("checked in for_task");
                let f = reach.config().field_size;
                let square = vec![screen(0.0, 0.0), screen(f, 0.0), screen(f, f), screen(0.0, f), screen(0.0, 0.0)];
                rec.log_static(
                    scene::FIELD,
                    &LineStrips2D::new([square]).with_colors([Color::from_rgb(120, 120, 120)]).with_radii([0.05]).with_draw_order(1.0),
                )?;
            }
            Kind::SequentialTouch { .. } => {
                rec.log_static(scene::ROOT, &ViewCoordinates::FLU())?;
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
                rec.log(
                    scene::CAR_PATH,
                    &LineStrips2D::new([path.clone()]).with_colors([Color::from_rgb(60, 130, 220)]).with_radii([0.008]).with_draw_order(3.0),
                )?;
                let label = format!("x {:.3}, v {:+.4}", x, car.velocity());
                rec.log(
                    scene::CAR,
                    &Points2D::new([screen(x, height(x) + 0.035)])
                        .with_radii([0.035])
                        .with_colors([Color::from_rgb(30, 30, 30)])
                        .with_labels([label])
                        .with_draw_order(4.0),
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
                rec.log(
                    scene::ROBOT_PATH,
                    &LineStrips2D::new([path.clone()]).with_colors([Color::from_rgb(90, 90, 90)]).with_radii([0.04]).with_draw_order(3.0),
                )?;
                let radius = robot.config().half_wheelbase;
                let label = if robot.wall_hit() { "robot (hit the wall)" } else { "robot" };
                rec.log(
                    scene::ROBOT,
                    &Points2D::new([screen(x, y)])
                        .with_radii([radius as f32])
                        .with_colors([Color::from_rgb(40, 40, 40)])
                        .with_labels([label])
                        .with_draw_order(4.0),
                )?;
                let h = robot.heading();
                // A unit arrow: long enough to read at the field's scale, and its length says
                // nothing the reader has to decode.
                let length = 1.0;
                rec.log(
                    scene::HEADING,
                    &Arrows2D::from_vectors([screen(length * h.cos(), length * h.sin())])
                        .with_origins([screen(x, y)])
                        .with_colors([Color::from_rgb(250, 170, 0)])
                        .with_radii([0.08])
                        .with_draw_order(5.0),
                )?;
            }
            Kind::SequentialTouch { snapshot, trails, stage: logged_stage } => {
                let touch = task.as_any().downcast_ref::<SequentialTouch>().expect("checked in for_task");
                touch.scene_into(snapshot);
                if reset {
                    trails.iter_mut().for_each(Vec::clear);
                    *logged_stage = None;
                }
                log_arms(rec, snapshot)?;
                for (trail, tip) in trails.iter_mut().zip(snapshot.hand_tips) {
                    trail.push(tip);
                }
                rec.log(
                    scene::HAND_TRAILS,
                    &LineStrips3D::new(trails.iter().map(Vec::as_slice)).with_colors([LEFT_ARM, RIGHT_ARM].map(|c| rgba(c, 255))).with_radii([0.0015]),
                )?;
                rec.log(scene::HAND_TIPS, &Points3D::new(snapshot.hand_tips).with_radii([0.004]).with_colors([LEFT_ARM, RIGHT_ARM].map(|c| rgba(c, 255))))?;
                // Balls change only at a reset and when one is touched in order.
                if *logged_stage != Some(touch.stage()) {
                    *logged_stage = Some(touch.stage());
                    log_balls(rec, snapshot, touch.stage())?;
                }
            }
            Kind::Signals => {}
        }
        Ok(())
    }
}

/// The colour of a link: the left arm blue, the right arm orange, the torso a see-through grey
/// (it would hide whichever arm is behind it from the viewer's camera).
fn link_colour(link: &str) -> Color {
    if link.starts_with("l_") {
        rgba(LEFT_ARM, 255)
    } else if link.starts_with("r_") {
        rgba(RIGHT_ARM, 255)
    } else {
        rgba(TORSO, 60)
    }
}

/// The point `q v q*` for a unit quaternion `[x, y, z, w]`.
fn rotate(q: [f32; 4], v: [f32; 3]) -> [f32; 3] {
    let [x, y, z, w] = q;
    let u = [x, y, z];
    let cross = |a: [f32; 3], b: [f32; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let t = cross(u, v).map(|c| 2.0 * c);
    let ut = cross(u, t);
    [v[0] + w * t[0] + ut[0], v[1] + w * t[1] + ut[1], v[2] + w * t[2] + ut[2]]
}

/// Every collision shape of the torso and both arms, posed as the simulation has them now
/// (hovering one shows its entity and index; labels on seven shapes a few centimetres apart
/// would hide the arms).
fn log_arms(rec: &RecordingStream, snapshot: &TouchScene) -> Result {
    let (mut box_centres, mut box_halves, mut box_rotations, mut box_colours) = (vec![], vec![], vec![], vec![]);
    let (mut starts, mut ends, mut capsule_radii, mut capsule_colours) = (vec![], vec![], vec![], vec![]);
    let (mut sphere_centres, mut sphere_radii, mut sphere_colours) = (vec![], vec![], vec![]);
    for shape in &snapshot.shapes {
        let colour = link_colour(&shape.link);
        let t = shape.translation;
        match shape.kind {
            SceneShapeKind::Box { half_extents } => {
                box_centres.push(t);
                box_halves.push(half_extents);
                box_rotations.push(Quaternion::from_xyzw(shape.rotation));
                box_colours.push(colour);
            }
            SceneShapeKind::Capsule { half_height, radius } => {
                // Ours are centred on the shape's origin along its local z; Rerun's run from
                // the entity's origin to +length along z, so give it the two cap centres.
                let axis = rotate(shape.rotation, [0.0, 0.0, half_height]);
                starts.push([t[0] - axis[0], t[1] - axis[1], t[2] - axis[2]]);
                ends.push([t[0] + axis[0], t[1] + axis[1], t[2] + axis[2]]);
                capsule_radii.push(radius);
                capsule_colours.push(colour);
            }
            SceneShapeKind::Ball { radius } => {
                sphere_centres.push(t);
                sphere_radii.push(radius);
                sphere_colours.push(colour);
            }
        }
    }
    if !box_centres.is_empty() {
        rec.log(
            scene::ARM_BOXES,
            &Boxes3D::from_centers_and_half_sizes(box_centres, box_halves)
                .with_quaternions(box_rotations)
                .with_colors(box_colours)
                .with_fill_mode(FillMode::Solid),
        )?;
    }
    if !starts.is_empty() {
        rec.log(
            scene::ARM_CAPSULES,
            &Capsules3D::from_endpoints_and_radii(starts, ends, capsule_radii).with_colors(capsule_colours).with_fill_mode(FillMode::Solid),
        )?;
    }
    if !sphere_centres.is_empty() {
        rec.log(
            scene::ARM_SPHERES,
            &Ellipsoids3D::from_centers_and_radii(sphere_centres, sphere_radii).with_colors(sphere_colours).with_fill_mode(FillMode::Solid),
        )?;
    }
    Ok(())
}

/// The three sensor balls in red, green, blue (also the order to touch them): faint until
/// touched, labelled with their place in the order.
fn log_balls(rec: &RecordingStream, snapshot: &TouchScene, stage: usize) -> Result {
    let centres: Vec<[f32; 3]> = snapshot.balls.iter().map(|b| b.position).collect();
    let radii: Vec<f32> = snapshot.balls.iter().map(|b| b.radius).collect();
    let colours: Vec<Color> = snapshot.balls.iter().map(|b| rgba(TARGET_COLOURS[b.colour], if b.touched { 255 } else { FAINT })).collect();
    let labels: Vec<String> = snapshot
        .balls
        .iter()
        .map(|b| {
            let state = if b.touched {
                "touched"
            } else if b.colour == stage {
                "next"
            } else {
                "waiting"
            };
            format!("{} {}: {state}", b.colour + 1, TARGET_NAMES[b.colour])
        })
        .collect();
    rec.log(scene::BALLS, &Ellipsoids3D::from_centers_and_radii(centres, radii).with_colors(colours).with_labels(labels).with_fill_mode(FillMode::Solid))?;
    Ok(())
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
