//! The teleoperation loop, driven by scripted devices exactly as a human's keyboard or gamepad
//! drives it: mappings, discard and redo, quitting, pacing, text input, terminal drawings.

use std::time::{Duration, Instant};

use readerlab_demos::teleop::{Command, Controls, InputDevice, LineDevice, Mapping, Options, ReachMode, Reading, ScriptedDevice, Silent, Summary, teleoperate};
use readerlab_scenario::{ActionMode, TaskConfig};
use readerlab_tasks::{Task, Trajectory};

fn task(kind: &str) -> Box<dyn Task> {
    readerlab_tasks::build(&TaskConfig::default_for(kind).unwrap()).unwrap()
}

fn push(x: f32) -> Reading {
    Reading { controls: Controls { left: [x, 0.0], ..Controls::default() }, command: None }
}

fn options(episodes: usize) -> Options {
    Options { episodes, seed: 40, first_index: 0, period: None }
}

fn run(task: &mut dyn Task, device: &mut dyn InputDevice, mapping: Mapping, options: &Options) -> (Summary, Vec<(Trajectory, u64)>) {
    let mut saved = Vec::new();
    let summary = teleoperate(task, device, mapping, options, &mut Silent, |t, seed| {
        saved.push((t.clone(), seed));
        Ok(())
    })
    .unwrap();
    (summary, saved)
}

#[test]
fn the_loop_records_what_the_device_did_from_the_seeded_start() {
    let mut car = task("po-mountain-car-continuous");
    // Alternate pushes every 20 steps.
    let mut device = ScriptedDevice::new(|_, step| push(if (step / 20) % 2 == 0 { 1.0 } else { -1.0 }));
    let (summary, saved) = run(car.as_mut(), &mut device, Mapping::OneAxis, &options(2));
    assert_eq!(summary, Summary { kept: 2, discarded: 0, quit: false });
    assert_eq!(saved.iter().map(|s| s.1).collect::<Vec<_>>(), [40, 41]);
    for (trajectory, seed) in &saved {
        let mut step = 0;
        let replay = readerlab_tasks::record(car.as_mut(), Some(*seed), |_, _| {
            step += 1;
            vec![if ((step - 1) / 20) % 2 == 0 { 1.0 } else { -1.0 }]
        })
        .unwrap();
        assert_eq!(trajectory, &replay);
    }
}

#[test]
fn discard_redoes_the_episode_from_the_same_start_and_quit_keeps_nothing_unfinished() {
    let mut reach = task("sequential-reach");
    // Interactive: Keep to start; the first attempt is discarded at step 5, the redo is kept
    // at the end; the next episode is quit half-way.
    let mut device = ScriptedDevice::new(move |episode, step| {
        if step == 0 {
            return Reading { command: Some(Command::Keep), ..push(0.0) };
        }
        let drive = Reading { controls: Controls { left: [0.0, 0.6], right: [0.0, 0.4], ..Controls::default() }, command: None };
        match (episode, step) {
            (0, 5) => Reading { command: Some(Command::Discard), ..drive },
            (2, 50) => Reading { command: Some(Command::Quit), ..drive },
            // The verdict after a finished episode (128 steps + the start): keep.
            (1, s) if s > 128 => Reading { command: Some(Command::Keep), ..drive },
            _ => drive,
        }
    })
    .interactive();
    let (summary, saved) = run(reach.as_mut(), &mut device, Mapping::Tank, &options(3));
    assert_eq!(summary, Summary { kept: 1, discarded: 1, quit: true });
    assert_eq!(saved.len(), 1);
    let (trajectory, seed) = &saved[0];
    assert_eq!(*seed, 40, "the redo starts where the discarded attempt did");
    assert_eq!(trajectory.len(), 128);
    assert!(trajectory.truncated);
    assert!(trajectory.actions.chunks(2).all(|a| a == [0.6, 0.4]));
}

#[test]
fn mappings_follow_the_documented_layout() {
    let reach = task("sequential-reach");
    let c = Controls { left: [0.5, 0.8], right: [-0.3, -0.2], left_trigger: 0.7, right_trigger: 0.4, left_bumper: true, right_bumper: false };
    assert_eq!(Mapping::Tank.action(&c, reach.spec()), [0.8, -0.2]);
    // Arcade: forward 0.8, turn 0.5 to the right (clockwise).
    let arcade = Mapping::Arcade.action(&c, reach.spec());
    assert!((arcade[0] - 0.3).abs() < 1e-6 && arcade[1] == 1.0, "{arcade:?}");
    let car = task("mountain-car-continuous");
    assert_eq!(Mapping::OneAxis.action(&c, car.spec()), [0.5]);
    assert_eq!(Mapping::for_spec(car.spec(), ReachMode::Arcade).unwrap(), Mapping::OneAxis);
    assert_eq!(Mapping::for_spec(reach.spec(), ReachMode::Arcade).unwrap(), Mapping::Arcade);
    assert_eq!(Mapping::for_spec(reach.spec(), ReachMode::Tank).unwrap(), Mapping::Tank);
    let arms = readerlab_tasks::BoxSpec::new(&[("a", -1.0, 1.0), ("b", -1.0, 1.0), ("c", -1.0, 1.0), ("d", -1.0, 1.0), ("e", -1.0, 1.0), ("f", -1.0, 1.0)]);
    let spec = readerlab_tasks::TaskSpec { name: "arms", observation: arms.clone(), action: arms, time_limit: 50, control_period: 0.2 };
    let joints = Mapping::SixJoints.action(&c, &spec);
    let want = [0.8, 0.5, -0.7, -0.2, -0.3, 0.4];
    assert!(joints.iter().zip(want).all(|(a, b)| (a - b).abs() < 1e-6), "{joints:?}");
}

#[test]
fn the_loop_keeps_the_control_rate() {
    let mut car = task("po-mountain-car-continuous");
    let mut device = ScriptedDevice::new(|_, _| push(1.0));
    let period = Duration::from_millis(2);
    let start = Instant::now();
    let (_, saved) = run(car.as_mut(), &mut device, Mapping::OneAxis, &Options { period: Some(period), ..options(1) });
    let elapsed = start.elapsed();
    let steps = saved[0].0.len() as u32;
    assert!(elapsed >= period * (steps - 1), "{steps} steps in {elapsed:?}");
}

#[test]
fn text_lines_drive_the_loop_like_a_keyboard() {
    let mut car = task("po-mountain-car-continuous");
    let mut device = LineDevice::new(std::io::Cursor::new("-1\n"));
    // The lines arrive on a thread: wait until the input is used up.
    let mut first = device.poll().unwrap();
    let deadline = Instant::now() + Duration::from_secs(5);
    while first.command.is_none() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(5));
        first = device.poll().unwrap();
    }
    assert_eq!(first.controls.left, [-1.0, 0.0]);
    assert_eq!(first.command, Some(Command::Quit), "the end of the input quits");
    let (summary, saved) = run(car.as_mut(), &mut device, Mapping::OneAxis, &options(1));
    assert!(summary.quit && saved.is_empty());
    let mut bad = LineDevice::new(std::io::Cursor::new("fast please\n"));
    let deadline = Instant::now() + Duration::from_secs(5);
    loop {
        match bad.poll() {
            Err(e) => {
                assert!(e.to_string().contains("fast please"), "{e}");
                break;
            }
            Ok(_) => assert!(Instant::now() < deadline, "the bad line is reported"),
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn terminal_drawings_show_the_scene() {
    let mut car = task("po-mountain-car-continuous");
    car.reset(Some(1));
    let lines = readerlab_demos::draw::draw(car.as_ref(), 60, 12).unwrap();
    assert_eq!(lines.len(), 12);
    let text = lines.join("\n");
    assert_eq!(text.matches('@').count(), 1, "one car in\n{text}");
    assert!(text.contains('F') && text.contains('|') && text.contains('.'), "the flag on its pole and the hill in\n{text}");
    let mut reach = task("sequential-reach");
    reach.reset(Some(1));
    let lines = readerlab_demos::draw::draw(reach.as_ref(), 40, 20).unwrap();
    let text = lines.join("\n");
    for c in ['R', 'G', 'B', '@'] {
        assert_eq!(text.matches(c).count(), 1, "{c} in\n{text}");
    }
    assert!(lines.iter().all(|l| l.chars().count() == 40));
}

#[test]
fn sequential_touch_is_driven_by_two_sticks_and_the_triggers() {
    let mut touch = task("sequential-touch");
    let spec = touch.spec().clone();
    assert_eq!(Mapping::for_spec(&spec, ReachMode::Tank).unwrap(), Mapping::SixJoints);
    // Left stick up and the right trigger: left shoulder pitch and right elbow move.
    let controls = Controls { left: [0.0, 1.0], right_trigger: 0.5, ..Controls::default() };
    assert_eq!(Mapping::SixJoints.action(&controls, &spec), [1.0, 0.0, 0.0, 0.0, 0.0, 0.5]);
    // With increments of the servo goals the set records the stick values themselves.
    let increments = TaskConfig::SequentialTouch(readerlab_scenario::SequentialTouchConfig { action_mode: ActionMode::Increment, ..Default::default() });
    let mut stepped = readerlab_tasks::build(&increments).unwrap();
    let mut device = ScriptedDevice::new(move |_, _| Reading { controls, command: None });
    let (summary, saved) = run(stepped.as_mut(), &mut device, Mapping::SixJoints, &options(1));
    assert_eq!(summary.kept, 1);
    assert_eq!(saved[0].0.len(), spec.time_limit as usize);
    assert!(saved[0].0.actions.chunks(6).all(|a| a == [1.0, 0.0, 0.0, 0.0, 0.0, 0.5]));
    // With absolute goals (the default) the sticks still move the goals: the recorded actions are
    // the goals, held where no stick pushes and rising where one does, until the joint's limit.
    let mut device = ScriptedDevice::new(move |_, _| Reading { controls, command: None });
    let (_, saved) = run(touch.as_mut(), &mut device, Mapping::SixJoints, &options(1));
    let actions: Vec<&[f32]> = saved[0].0.actions.chunks(6).collect();
    for joint in [1, 2, 3, 4] {
        assert!(actions.iter().all(|a| a[joint] == actions[0][joint]), "joint {joint} is held");
    }
    assert!(actions.windows(2).all(|w| w[1][0] >= w[0][0]) && actions[0][0] < actions[5][0], "the left shoulder pitch goal rises");
    assert!(actions[0][5] < actions[3][5], "the right elbow goal rises");
}
