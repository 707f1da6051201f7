//! The training loop end to end on a tiny configuration: the run folder, resume bit for bit,
//! refusal of mismatched demonstrations, and a non-finite update that stops the run and keeps
//! the last good checkpoint.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use readerlab_learn::train::{EpisodeRow, Observer, TrainError, Trainer};
use readerlab_scenario::{Override, Scenario};
use readerlab_tasks::Trajectory;

fn tiny_scenario() -> Scenario {
    tiny_scenario_with(&[])
}

/// [`tiny_scenario`] with more overrides after its own.
fn tiny_scenario_with(more: &[&str]) -> Scenario {
    let overrides: Vec<Override> = [
        "task.time_limit=40",
        "learner.hidden_size=8",
        "learner.lstm_size=8",
        "learner.batch_size=4",
        "learner.advantage_samples=3",
        "learner.learning_steps=3",
        "learner.start_episodes=2",
        "train.episodes=12",
        "train.eval_every=4",
        "train.eval_episodes=2",
        "train.checkpoint_every=5",
        "demos.count=2",
    ]
    .iter()
    .chain(more)
    .map(|s| s.parse().unwrap())
    .collect();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/po_mountain_car.toml");
    Scenario::load(&path, &overrides).unwrap()
}

fn demos(scenario: &Scenario) -> Vec<Trajectory> {
    let mut task = readerlab_tasks::build(&scenario.task).unwrap();
    (0..scenario.demos.count as u64)
        .map(|i| {
            readerlab_tasks::record(task.as_mut(), Some(100 + i), |task, _| {
                let car = task.as_any().downcast_ref::<readerlab_tasks::mountain_car::MountainCar>().unwrap();
                vec![if car.velocity() >= 0.0 { 1.0 } else { -1.0 }]
            })
            .unwrap()
        })
        .collect()
}

fn fresh_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("readerlab-train-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

/// Stops the run after a given episode.
struct StopAfter(u32, Arc<AtomicBool>);
impl Observer for StopAfter {
    fn on_episode(&mut self, row: &EpisodeRow, _: &Trajectory) {
        if row.episode == self.0 {
            self.1.store(true, Ordering::SeqCst);
        }
    }
}

/// The position of a metrics.csv column.
fn column(name: &str) -> usize {
    readerlab_run::metrics::header().split(',').position(|c| c == name).unwrap_or_else(|| panic!("no column {name}"))
}

/// metrics.csv without the wall-time column.
fn metrics_without_time(dir: &Path) -> Vec<String> {
    let wall = column("wall_time_s");
    let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    text.lines().map(|l| l.split(',').enumerate().filter(|&(i, _)| i != wall).map(|(_, c)| c).collect::<Vec<_>>().join(",")).collect()
}

/// The checkpoint's files (all but state.json, which records wall time, and the manifest, which
/// records the run's id and state.json's checksum) with a digest of each.
fn checkpoint_bytes(dir: &Path) -> Vec<(String, usize, u64)> {
    let mut names: Vec<String> = std::fs::read_dir(dir.join("checkpoint"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n != "state.json" && n != "manifest.json")
        .collect();
    names.sort();
    assert!(names.len() >= 6 && names.iter().any(|n| n == "replay.bin"), "{names:?}");
    names
        .into_iter()
        .map(|f| {
            let bytes = std::fs::read(dir.join("checkpoint").join(&f)).unwrap();
            let digest = bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| (h ^ b as u64).wrapping_mul(0x100_0000_01b3));
            (f, bytes.len(), digest)
        })
        .collect()
}

#[test]
fn a_run_writes_its_folder_and_resumes_bit_for_bit() {
    let scenario = tiny_scenario();
    let demos = demos(&scenario);

    let straight = fresh_dir("straight");
    let mut trainer = Trainer::create(scenario.clone(), 7, &straight, &demos).unwrap();
    trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(trainer.episode, 12);
    assert_eq!(trainer.learning_steps, 10 * 3);

    let resolved = std::fs::read_to_string(straight.join("scenario.toml")).unwrap();
    assert!(resolved.contains("seed 7") && resolved.contains("readerlab "), "the resolved scenario records version and seed");
    let reread = Scenario::load(&straight.join("scenario.toml"), &[]).unwrap();
    assert_eq!(reread, scenario);
    let metrics = std::fs::read_to_string(straight.join("metrics.csv")).unwrap();
    let lines: Vec<&str> = metrics.lines().collect();
    assert_eq!(lines[0], readerlab_run::metrics::header());
    assert_eq!(lines.len(), 13);
    let eval_column = column("eval_success");
    for (i, line) in lines[1..].iter().enumerate() {
        let evaluated = !line.split(',').nth(eval_column).unwrap().is_empty();
        assert_eq!(evaluated, (i + 1) % 4 == 0, "row {}: {line}", i + 1);
    }
    // The stability signals: empty before learning starts (episodes 1 and 2), then a share and
    // fractions in [0, 1] and a finite critic bias.
    for (i, line) in lines[1..].iter().enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        assert_eq!(cells.len(), readerlab_run::metrics::header().split(',').count(), "row {}: {line}", i + 1);
        for name in ["demo_share", "mean_abs_mu", "mu_saturation", "q_minus_return"] {
            let cell = cells[column(name)];
            if i < 2 {
                assert!(cell.is_empty(), "row {}: {name} = {cell} before learning", i + 1);
                continue;
            }
            let value: f64 = cell.parse().unwrap_or_else(|_| panic!("row {}: {name} = {cell:?}", i + 1));
            assert!(value.is_finite(), "row {}: {name} = {value}", i + 1);
            if name == "demo_share" || name == "mu_saturation" {
                assert!((0.0..=1.0).contains(&value), "row {}: {name} = {value}", i + 1);
            }
        }
    }

    // Interrupted after episode 7, then resumed: the same metrics and the same final state.
    let interrupted = fresh_dir("interrupted");
    let stop = Arc::new(AtomicBool::new(false));
    let mut first = Trainer::create(scenario.clone(), 7, &interrupted, &demos).unwrap();
    first.run(&mut StopAfter(7, stop.clone()), &stop).unwrap();
    assert_eq!(first.episode, 7);
    drop(first);
    // Rows written after the checkpoint are recomputed on resume.
    let mut resumed = Trainer::resume(&interrupted).unwrap();
    assert_eq!(resumed.episode, 7);
    resumed.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(metrics_without_time(&interrupted), metrics_without_time(&straight));
    assert_eq!(checkpoint_bytes(&interrupted), checkpoint_bytes(&straight));

    // While a trainer holds the folder, a second writer is refused, naming the holder.
    for second in [Trainer::create(scenario.clone(), 7, &straight, &demos).err(), Trainer::resume(&straight).err()] {
        let message = second.expect("a second writer was let in").to_string();
        assert!(message.contains("in use by another readerlab process") && message.contains(&format!("pid {}", std::process::id())), "{message}");
    }
    drop(trainer);
    // A folder that already holds a run is not overwritten.
    let again = Trainer::create(scenario, 7, &straight, &demos);
    assert!(matches!(again, Err(TrainError::Config(m)) if m.contains("--resume")));
    let _ = std::fs::remove_dir_all(&straight);
    let _ = std::fs::remove_dir_all(&interrupted);
}

#[test]
fn resuming_after_a_crash_recomputes_rows_written_after_the_checkpoint() {
    let scenario = tiny_scenario();
    let demos = demos(&scenario);
    let straight = fresh_dir("crash-straight");
    Trainer::create(scenario.clone(), 3, &straight, &demos).unwrap().run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();

    // Simulate a crash at episode 8: the checkpoint of episode 5 and 8 rows of metrics.
    let crashed = fresh_dir("crashed");
    let stop = Arc::new(AtomicBool::new(false));
    let mut t = Trainer::create(scenario, 3, &crashed, &demos).unwrap();
    struct Snapshot(PathBuf, Arc<AtomicBool>);
    impl Observer for Snapshot {
        fn on_checkpoint(&mut self, episode: u32) {
            if episode == 5 {
                copy_dir(&self.0.join("checkpoint"), &self.0.join("saved-checkpoint"));
            }
        }
        fn on_episode(&mut self, row: &EpisodeRow, _: &Trajectory) {
            if row.episode == 8 {
                self.1.store(true, Ordering::SeqCst);
            }
        }
    }
    t.run(&mut Snapshot(crashed.clone(), stop.clone()), &stop).unwrap();
    drop(t);
    std::fs::remove_dir_all(crashed.join("checkpoint")).unwrap();
    std::fs::rename(crashed.join("saved-checkpoint"), crashed.join("checkpoint")).unwrap();
    let mut resumed = Trainer::resume(&crashed).unwrap();
    assert_eq!(resumed.episode, 5);
    resumed.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(metrics_without_time(&crashed), metrics_without_time(&straight));
    assert_eq!(checkpoint_bytes(&crashed), checkpoint_bytes(&straight));
    let _ = std::fs::remove_dir_all(&straight);
    let _ = std::fs::remove_dir_all(&crashed);
}

/// The run in `dir` as a readerlab from before run ids and manifests left it.
fn make_legacy(dir: &Path) {
    std::fs::remove_file(dir.join("checkpoint/manifest.json")).unwrap();
    let path = dir.join("scenario.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let (first, body) = text.split_once('\n').unwrap();
    let header: Vec<&str> = first.split("; ").filter(|part| !part.starts_with("run ")).collect();
    std::fs::write(&path, format!("{}\n{body}", header.join("; "))).unwrap();
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        std::fs::copy(entry.path(), to.join(entry.file_name())).unwrap();
    }
}

/// A checkpoint's replay from another run (another task's sizes, or the right sizes with other
/// counts) decodes fine; resuming must refuse it, naming the file, instead of training on it.
#[test]
fn a_replay_of_another_run_is_refused_on_resume() {
    use readerlab_learn::{Episode, EpisodeParts, JointReplay};
    let scenario = tiny_scenario();
    let demos = demos(&scenario);
    let dir = fresh_dir("foreign-replay");
    let stop = Arc::new(AtomicBool::new(false));
    let mut first = Trainer::create(scenario, 3, &dir, &demos).unwrap();
    first.run(&mut StopAfter(6, stop.clone()), &stop).unwrap();
    drop(first);
    let path = dir.join("checkpoint/replay.bin");
    let own = JointReplay::from_bytes(&std::fs::read(&path).unwrap()).unwrap();
    let foreign = |obs_dim: usize, act_dim: usize, count: usize| {
        let mut replay = JointReplay::new(*own.config()).unwrap();
        for _ in 0..count {
            let parts = EpisodeParts {
                obs_dim,
                act_dim,
                observations: vec![0.5; 11 * obs_dim],
                actions: vec![0.1; 10 * act_dim],
                rewards: vec![0.0; 10],
                behaviour_log_probs: None,
                terminated: false,
                truncated: true,
                is_demo: true,
            };
            replay.push(Episode::new(parts).unwrap()).unwrap();
        }
        replay.to_bytes()
    };
    // The manifest catches any other replay by its checksum.
    std::fs::write(&path, foreign(1, 1, 1)).unwrap();
    let message = Trainer::resume(&dir).err().expect("a replay the manifest does not list was accepted").to_string();
    assert!(message.contains("checkpoint/replay.bin") && message.contains("checksum"), "{message}");
    // Without a manifest (a run from before them), the replay's own contents are checked.
    make_legacy(&dir);
    // SequentialReach's sizes (12 observations, 2 actions).
    std::fs::write(&path, foreign(12, 2, 2)).unwrap();
    let message = Trainer::resume(&dir).err().expect("a replay of another task was accepted").to_string();
    assert!(message.contains("checkpoint/replay.bin") && message.contains("12 observation") && message.contains("another run"), "{message}");
    // The right sizes, the wrong number of demonstrations.
    std::fs::write(&path, foreign(1, 1, 5)).unwrap();
    let message = Trainer::resume(&dir).err().expect("a replay with other counts was accepted").to_string();
    assert!(message.contains("checkpoint/replay.bin") && message.contains("5 demonstrations"), "{message}");
    std::fs::write(&path, own.to_bytes()).unwrap();
    Trainer::resume(&dir).expect("the run's own replay resumes");

    // A network of another learner (hidden_size 16, not 8).
    let mut wider = tiny_scenario();
    wider.learner.hidden_size = 16;
    let other = fresh_dir("foreign-network");
    let stop = Arc::new(AtomicBool::new(false));
    let mut second = Trainer::create(wider, 3, &other, &demos).unwrap();
    second.run(&mut StopAfter(5, stop.clone()), &stop).unwrap();
    drop(second);
    std::fs::copy(other.join("checkpoint/policy.safetensors"), dir.join("checkpoint/policy.safetensors")).unwrap();
    let message = Trainer::resume(&dir).err().expect("a network of another learner was accepted").to_string();
    assert!(message.contains("policy.safetensors"), "{message}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&other);
}

#[test]
fn demonstrations_of_another_size_are_refused_with_both_sizes() {
    let scenario = tiny_scenario();
    let reach = readerlab_scenario::TaskConfig::default_for("sequential-reach").unwrap();
    let mut task = readerlab_tasks::build(&reach).unwrap();
    let wrong = vec![readerlab_tasks::record(task.as_mut(), Some(1), |_, _| vec![0.0, 0.0]).unwrap()];
    let dir = fresh_dir("wrong-demos");
    match Trainer::create(scenario, 0, &dir, &wrong) {
        Err(e @ TrainError::DemoShape { .. }) => {
            let message = e.to_string();
            assert!(message.contains("size 12") && message.contains("size 1") && message.contains("size 2"), "{message}");
        }
        Err(e) => panic!("unexpected error {e}"),
        Ok(_) => panic!("mismatched demonstrations were accepted"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_non_finite_update_stops_the_run_and_keeps_the_last_good_checkpoint() {
    let scenario = tiny_scenario();
    let demos = demos(&scenario);
    let dir = fresh_dir("non-finite");
    let stop = Arc::new(AtomicBool::new(false));
    let mut trainer = Trainer::create(scenario, 1, &dir, &demos).unwrap();
    trainer.run(&mut StopAfter(5, stop.clone()), &stop).unwrap();
    let good = checkpoint_bytes(&dir);
    // Poison the value network: the next learning step's loss is not finite.
    let readerlab_learn::learner::Learner::Reader(reader) = &mut trainer.learner else { panic!("the scenario's learner is READER") };
    reader.srdn.params_mut().tensor_mut("v.weight").unwrap()[0] = f32::NAN;
    let error = trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap_err();
    let message = error.to_string();
    assert!(message.contains("episode 6") && message.contains("learning step 10") && message.contains("not finite"), "{message}");
    assert_eq!(checkpoint_bytes(&dir), good, "the last good checkpoint is kept");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn behaviour_cloning_fits_the_demonstrated_actions() {
    use readerlab_learn::reader::Reader;
    use readerlab_nn::{Adam, AdamConfig};
    let scenario = tiny_scenario();
    let demos: Vec<_> = demos(&scenario).iter().map(|t| readerlab_learn::Episode::from_demonstration(t).unwrap()).collect();
    let mut rng = readerlab_tasks::seeding::stream(0, readerlab_tasks::seeding::Purpose::NetworkInit);
    let mut reader: Reader<f32> = Reader::new(scenario.learner.clone(), 1, 1, &[-1.0], &[1.0], &mut rng);
    let mut optimizer = Adam::for_store(AdamConfig::new(3e-3), reader.policy.params());
    let first = reader.behaviour_cloning_epoch(&demos, &mut optimizer, &mut rng);
    let mut last = first;
    for _ in 0..150 {
        last = reader.behaviour_cloning_epoch(&demos, &mut optimizer, &mut rng);
    }
    // The demonstrated actions are ±1 (mean square 1): cloning must explain most of it.
    assert!(first > 0.5 && last < 0.35 * first, "loss {first} -> {last}");
}

#[test]
fn an_rdpgfd_run_learns_and_resumes_bit_for_bit() {
    let mut scenario = tiny_scenario();
    scenario.learner.algorithm = readerlab_scenario::Algorithm::Rdpgfd;
    let demos = demos(&scenario);
    let straight = fresh_dir("rdpgfd-straight");
    let mut trainer = Trainer::create(scenario.clone(), 3, &straight, &demos).unwrap();
    trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(trainer.learning_steps, 10 * 3);
    assert!(matches!(trainer.learner, readerlab_learn::learner::Learner::Rdpgfd(_)));
    let names: Vec<String> = checkpoint_bytes(&straight).into_iter().map(|(n, _, _)| n).collect();
    assert!(names.contains(&"critic.safetensors".to_string()) && names.contains(&"target_policy.safetensors".to_string()), "{names:?}");
    let resolved = std::fs::read_to_string(straight.join("scenario.toml")).unwrap();
    assert!(resolved.contains("algorithm = \"rdpgfd\""), "{resolved}");
    // Every row after learning started has finite critic and policy losses.
    let metrics = std::fs::read_to_string(straight.join("metrics.csv")).unwrap();
    let critic = column("critic_loss");
    for line in metrics.lines().skip(3) {
        let value: f64 = line.split(',').nth(critic).unwrap().parse().unwrap();
        assert!(value.is_finite() && value >= 0.0, "{line}");
    }

    let interrupted = fresh_dir("rdpgfd-interrupted");
    let stop = Arc::new(AtomicBool::new(false));
    let mut first = Trainer::create(scenario, 3, &interrupted, &demos).unwrap();
    first.run(&mut StopAfter(6, stop.clone()), &stop).unwrap();
    drop(first);
    let mut resumed = Trainer::resume(&interrupted).unwrap();
    resumed.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(metrics_without_time(&interrupted), metrics_without_time(&straight));
    assert_eq!(checkpoint_bytes(&interrupted), checkpoint_bytes(&straight));
    let _ = std::fs::remove_dir_all(&straight);
    let _ = std::fs::remove_dir_all(&interrupted);
}

#[test]
fn reward_scale_scales_what_the_learner_sees_and_not_the_metrics() {
    let base = tiny_scenario();
    let demos = demos(&base);
    let mut scaled_scenario = base.clone();
    scaled_scenario.learner.reward_scale = 0.25;
    scaled_scenario.train.episodes = base.learner.start_episodes; // before learning the runs are the same
    let mut plain_scenario = scaled_scenario.clone();
    plain_scenario.learner.reward_scale = 1.0;
    let (plain_dir, scaled_dir) = (fresh_dir("scale-1"), fresh_dir("scale-quarter"));
    let mut plain = Trainer::create(plain_scenario, 3, &plain_dir, &demos).unwrap();
    let mut scaled = Trainer::create(scaled_scenario, 3, &scaled_dir, &demos).unwrap();
    for t in [&mut plain, &mut scaled] {
        t.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    }
    assert_eq!(metrics_without_time(&plain_dir), metrics_without_time(&scaled_dir), "metrics report the task's rewards");
    let rewards = |t: &Trainer| t.replay.iter().map(|(_, e, _)| e.rewards().to_vec()).collect::<Vec<_>>();
    let (a, b) = (rewards(&plain), rewards(&scaled));
    assert_eq!(a.len(), demos.len() + base.learner.start_episodes as usize);
    assert!(a.iter().flatten().any(|&r| r != 0.0));
    for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
        assert_eq!(*y, x * 0.25);
    }
    let _ = std::fs::remove_dir_all(&plain_dir);
    let _ = std::fs::remove_dir_all(&scaled_dir);
}

#[test]
fn pre_training_writes_its_loss_curve_into_the_run_folder() {
    let mut scenario = tiny_scenario();
    scenario.learner.pretrain_epochs = 20;
    scenario.learner.pretrain_learning_rate = 3e-3;
    scenario.train.episodes = 1;
    let demos = demos(&scenario);
    let dir = fresh_dir("pretraining-csv");
    let mut trainer = Trainer::create(scenario, 5, &dir, &demos).unwrap();
    trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    let text = std::fs::read_to_string(dir.join("pretraining.csv")).unwrap();
    let rows: Vec<(u32, f64)> = text.lines().skip(1).map(|l| l.split_once(',').map(|(e, v)| (e.parse().unwrap(), v.parse().unwrap())).unwrap()).collect();
    assert_eq!(text.lines().next(), Some("epoch,loss"));
    assert_eq!(rows.iter().map(|r| r.0).collect::<Vec<_>>(), (1..=20).collect::<Vec<_>>());
    assert!(rows[19].1 < rows[0].1, "cloning lowers the loss: {text}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn replay_observation_statistics_are_fitted_when_learning_starts_and_survive_a_resume() {
    let mut scenario = tiny_scenario();
    scenario.learner.observation_norm = readerlab_scenario::ObservationNormMode::Replay;
    let demos = demos(&scenario);

    // Nothing is fitted before learning starts.
    let mut before = scenario.clone();
    before.train.episodes = scenario.learner.start_episodes;
    let before_dir = fresh_dir("norm-before");
    let mut idle = Trainer::create(before.clone(), 11, &before_dir, &demos).unwrap();
    idle.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert!(idle.learner.observation_norm().is_identity(), "nothing is fitted before learning starts");
    // The replay when learning starts: the demonstrations and the first `start_episodes + 1`
    // episodes, acted before any statistics existed (learning changes no stored observation).
    let _ = std::fs::remove_dir_all(&before_dir);
    before.train.episodes += 1;
    let mut early = Trainer::create(before, 11, &before_dir, &demos).unwrap();
    early.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(early.replay.num_experience(), scenario.learner.start_episodes as usize + 1);
    let expected = readerlab_learn::normalize::ObservationNorm::from_replay(&early.replay, 1);
    assert!(!expected.is_identity());
    assert_eq!(early.learner.observation_norm(), &expected);

    let straight = fresh_dir("norm-straight");
    let mut trainer = Trainer::create(scenario.clone(), 11, &straight, &demos).unwrap();
    trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(trainer.learner.observation_norm(), &expected, "frozen at the first learning step");
    let names: Vec<String> = checkpoint_bytes(&straight).into_iter().map(|(n, _, _)| n).collect();
    assert!(names.contains(&"observation_norm.safetensors".to_string()), "{names:?}");

    // Stopped before the statistics exist (episode 1) and after (episode 7): both resume bit for bit.
    for stop_after in [1, 7] {
        let dir = fresh_dir(&format!("norm-stop-{stop_after}"));
        let stop = Arc::new(AtomicBool::new(false));
        let mut first = Trainer::create(scenario.clone(), 11, &dir, &demos).unwrap();
        first.run(&mut StopAfter(stop_after, stop.clone()), &stop).unwrap();
        drop(first);
        let mut resumed = Trainer::resume(&dir).unwrap();
        resumed.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
        assert_eq!(metrics_without_time(&dir), metrics_without_time(&straight), "stopped after episode {stop_after}");
        assert_eq!(checkpoint_bytes(&dir), checkpoint_bytes(&straight), "stopped after episode {stop_after}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    // The normalisation changes what the networks see, so the run differs from the paper's.
    let plain_dir = fresh_dir("norm-none");
    let mut plain = Trainer::create(tiny_scenario(), 11, &plain_dir, &demos).unwrap();
    plain.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert!(plain.learner.observation_norm().is_identity());
    let plain_names: Vec<String> = checkpoint_bytes(&plain_dir).into_iter().map(|(n, _, _)| n).collect();
    assert!(!plain_names.iter().any(|n| n.starts_with("observation_norm")), "the paper's runs keep their checkpoint layout: {plain_names:?}");
    assert_ne!(metrics_without_time(&plain_dir), metrics_without_time(&straight));
    for dir in [before_dir, straight, plain_dir] {
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn bounds_normalisation_maps_the_declared_bounds_onto_plus_minus_one() {
    let mut scenario = tiny_scenario();
    scenario.learner.observation_norm = readerlab_scenario::ObservationNormMode::Bounds;
    let demos = demos(&scenario);
    let dir = fresh_dir("norm-bounds");
    let trainer = Trainer::create(scenario, 2, &dir, &demos).unwrap();
    let norm = trainer.learner.observation_norm();
    // The car's position bounds [-1.2, 0.6]: middle -0.3, half-width 0.9.
    assert!((norm.offset()[0] + 0.3).abs() < 1e-6 && (norm.scale()[0] - 0.9).abs() < 1e-6, "{norm:?}");
    assert!((norm.element(0, 0.6) - 1.0).abs() < 1e-6 && (norm.element(0, -1.2) + 1.0).abs() < 1e-6);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_started_before_the_stability_columns_and_the_hold_resumes_with_them() {
    let scenario = tiny_scenario();
    let demos = demos(&scenario);
    let dir = fresh_dir("old-columns");
    let stop = Arc::new(AtomicBool::new(false));
    let mut first = Trainer::create(scenario, 7, &dir, &demos).unwrap();
    first.run(&mut StopAfter(5, stop.clone()), &stop).unwrap();
    drop(first);
    // metrics.csv as a readerlab without the last five columns wrote it.
    let kept = column("wall_time_s") + 1;
    let path = dir.join("metrics.csv");
    let old: String = std::fs::read_to_string(&path).unwrap().lines().map(|l| l.split(',').take(kept).collect::<Vec<_>>().join(",") + "\n").collect();
    std::fs::write(&path, &old).unwrap();
    // state.json as a readerlab without the policy hold (and without manifests) wrote it.
    make_legacy(&dir);
    let state_path = dir.join("checkpoint").join("state.json");
    let mut state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&state_path).unwrap()).unwrap();
    assert!(state.as_object_mut().unwrap().remove("policy_hold").is_some(), "the hold is checkpointed");
    std::fs::write(&state_path, serde_json::to_string(&state).unwrap()).unwrap();

    let mut resumed = Trainer::resume(&dir).unwrap();
    assert_eq!(resumed.policy_held_at(), None);
    resumed.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], readerlab_run::metrics::header());
    let width = readerlab_run::metrics::header().split(',').count();
    assert!(lines.iter().all(|l| l.split(',').count() == width), "every row has every column");
    assert!(lines[5].ends_with(",,,,"), "a row from before the resume has the new columns empty: {}", lines[5]);
    assert!(!lines[6].ends_with(','), "a row after it has them: {}", lines[6]);
    drop(resumed);

    // Columns that are not a prefix of this readerlab's are refused, naming the file.
    let foreign: String = std::iter::once("episode,something_else\n".to_string()).chain((1..=12).map(|e| format!("{e},0\n"))).collect();
    std::fs::write(&path, foreign).unwrap();
    // The manifest the resumed run wrote catches them by its checksum of the rows; without one,
    // the columns themselves are checked.
    let Err(vouched) = Trainer::resume(&dir) else { panic!("foreign rows were accepted") };
    assert!(vouched.to_string().contains("not the ones the checkpoint recorded"), "{vouched}");
    make_legacy(&dir);
    match Trainer::resume(&dir) {
        Err(e) => assert!(e.to_string().contains("something_else") && e.to_string().contains("metrics.csv"), "{e}"),
        Ok(_) => panic!("foreign columns were accepted"),
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_run_with_a_trust_region_checkpoints_its_average_policy_and_resumes_bit_for_bit() {
    let mut scenario = tiny_scenario();
    scenario.learner.trust_region = 0.01;
    let demos = demos(&scenario);
    let straight = fresh_dir("trust-straight");
    Trainer::create(scenario.clone(), 3, &straight, &demos).unwrap().run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert!(straight.join("checkpoint/average_policy.safetensors").is_file());
    let interrupted = fresh_dir("trust-interrupted");
    let stop = Arc::new(AtomicBool::new(false));
    Trainer::create(scenario, 3, &interrupted, &demos).unwrap().run(&mut StopAfter(6, stop.clone()), &stop).unwrap();
    Trainer::resume(&interrupted).unwrap().run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(metrics_without_time(&interrupted), metrics_without_time(&straight));
    assert_eq!(checkpoint_bytes(&interrupted), checkpoint_bytes(&straight));
    let _ = std::fs::remove_dir_all(&straight);
    let _ = std::fs::remove_dir_all(&interrupted);
}

/// The policy hold (docs/algorithm.md, Training loop): on a car whose goal is behind its start
/// every evaluation succeeds, so with a window of 2 evaluations (every 4 episodes) the hold
/// starts at the evaluation after episode 8; the metrics show the policy's rate drop there and
/// nowhere else, and a run stopped after the hold resumes bit for bit with the lower rate.
#[test]
fn the_policy_hold_lowers_the_policy_rate_after_its_window_and_resumes_with_it() {
    let scenario = tiny_scenario_with(&[
        "task.start_position=[-0.5, -0.5]",
        "task.goal_position=-0.55",
        "task.goal_velocity=-0.07",
        "learner.policy_hold_success=0.9",
        "learner.policy_hold_window=2",
        "learner.policy_hold_learning_rate=2e-5",
    ]);
    let demos = demos(&scenario);

    let straight = fresh_dir("hold-straight");
    let mut trainer = Trainer::create(scenario.clone(), 3, &straight, &demos).unwrap();
    trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(trainer.policy_held_at(), Some(8));
    let metrics = std::fs::read_to_string(straight.join("metrics.csv")).unwrap();
    let (rate, eval) = (column("policy_learning_rate"), column("eval_success"));
    for line in metrics.lines().skip(1) {
        let cells: Vec<&str> = line.split(',').collect();
        let episode: u32 = cells[0].parse().unwrap();
        if !cells[eval].is_empty() {
            assert_eq!(cells[eval], "1", "episode {episode}: the goal is reached on the first step");
        }
        let expected = if episode < 8 { 1e-4 } else { 2e-5 };
        assert_eq!(cells[rate].parse::<f64>().unwrap(), expected, "episode {episode}");
    }

    let resumed = fresh_dir("hold-resumed");
    let stop = Arc::new(AtomicBool::new(false));
    let mut first = Trainer::create(scenario, 3, &resumed, &demos).unwrap();
    first.run(&mut StopAfter(10, stop.clone()), &stop).unwrap();
    assert_eq!((first.episode, first.policy_held_at()), (10, Some(8)));
    drop(first);
    let mut second = Trainer::resume(&resumed).unwrap();
    assert_eq!(second.policy_held_at(), Some(8));
    second.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(metrics_without_time(&straight), metrics_without_time(&resumed));
    assert_eq!(checkpoint_bytes(&straight), checkpoint_bytes(&resumed));
    let _ = std::fs::remove_dir_all(&straight);
    let _ = std::fs::remove_dir_all(&resumed);
}

/// A hold that never starts changes nothing: on the tiny car (40 steps, never at the goal) a run
/// with `policy_hold_success` set writes the same metrics and checkpoint as one without it, so
/// a run of the steady preset with the hold is the preset's own run up to the hold.
#[test]
fn a_policy_hold_that_never_starts_leaves_the_run_bit_for_bit() {
    let plain = tiny_scenario();
    let with_hold = tiny_scenario_with(&["learner.policy_hold_success=0.5", "learner.policy_hold_window=1"]);
    let demos = demos(&plain);
    let (a, b) = (fresh_dir("no-hold"), fresh_dir("unstarted-hold"));
    for (scenario, dir) in [(plain, &a), (with_hold, &b)] {
        let mut trainer = Trainer::create(scenario, 5, dir, &demos).unwrap();
        trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
        assert_eq!(trainer.policy_held_at(), None);
    }
    let evals: Vec<String> = metrics_without_time(&b).iter().skip(1).map(|l| l.split(',').nth(column("eval_success")).unwrap().to_string()).collect();
    assert!(evals.iter().filter(|e| !e.is_empty()).all(|e| e == "0"), "the tiny car never reaches its goal: {evals:?}");
    assert_eq!(metrics_without_time(&a), metrics_without_time(&b));
    assert_eq!(checkpoint_bytes(&a), checkpoint_bytes(&b));
    let _ = std::fs::remove_dir_all(&a);
    let _ = std::fs::remove_dir_all(&b);
}

/// The value warm-up (docs/algorithm.md, Training loop): learning starts after episode 2 with 3
/// steps per episode, so `value_warmup_steps = 6` covers episodes 3 and 4. After episode 4 the
/// policy and its optimiser are byte for byte what they were before learning started while the
/// value network has learned; after the run the policy has learned too; and a run stopped in
/// the middle of the warm-up resumes bit for bit.
#[test]
fn the_value_warm_up_leaves_the_policy_alone_for_its_steps_and_resumes_bit_for_bit() {
    let warm = tiny_scenario_with(&["learner.value_warmup_steps=6"]);
    let demos = demos(&warm);
    let file = |dir: &Path, name: &str| std::fs::read(dir.join("checkpoint").join(name)).unwrap();
    let stopped_after = |scenario: &Scenario, episode: u32, name: &str| {
        let dir = fresh_dir(name);
        let stop = Arc::new(AtomicBool::new(false));
        Trainer::create(scenario.clone(), 4, &dir, &demos).unwrap().run(&mut StopAfter(episode, stop.clone()), &stop).unwrap();
        dir
    };
    let before = stopped_after(&tiny_scenario(), 2, "warm-before");
    let warmed = stopped_after(&warm, 4, "warm-warmed");
    for name in ["policy.safetensors", "policy_adam.safetensors"] {
        assert!(file(&before, name) == file(&warmed, name), "{name} changed during the warm-up");
    }
    assert!(file(&before, "srdn.safetensors") != file(&warmed, "srdn.safetensors"), "the value network learns during the warm-up");

    let straight = fresh_dir("warm-straight");
    Trainer::create(warm.clone(), 4, &straight, &demos).unwrap().run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert!(file(&warmed, "policy.safetensors") != file(&straight, "policy.safetensors"), "the policy learns after the warm-up");
    let resumed = stopped_after(&warm, 3, "warm-resumed");
    Trainer::resume(&resumed).unwrap().run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap();
    assert_eq!(metrics_without_time(&straight), metrics_without_time(&resumed));
    assert_eq!(checkpoint_bytes(&straight), checkpoint_bytes(&resumed));
    for dir in [before, warmed, straight, resumed] {
        let _ = std::fs::remove_dir_all(dir);
    }
}

/// A finished tiny run (seed 3, stopped after episode 10, checkpoint at 10) in a fresh folder.
fn stopped_run(name: &str) -> PathBuf {
    let scenario = tiny_scenario();
    let demos = demos(&scenario);
    let dir = fresh_dir(name);
    let stop = Arc::new(AtomicBool::new(false));
    let mut trainer = Trainer::create(scenario, 3, &dir, &demos).unwrap();
    trainer.run(&mut StopAfter(10, stop.clone()), &stop).unwrap();
    dir
}

fn resume_error(dir: &Path) -> String {
    match Trainer::resume(dir) {
        Err(e) => e.to_string(),
        Ok(t) => panic!("{} resumed at episode {}", dir.display(), t.episode),
    }
}

/// Issue 41, item 3: the checkpoint's manifest ties its files to the run; resume and eval refuse
/// a checkpoint of another run, edited settings, a changed seed and any flipped byte, naming the
/// file, and leave the run as it was.
#[test]
fn a_checkpoint_is_refused_unless_every_file_is_the_runs_own() {
    use readerlab_learn::train::{EvalPolicy, evaluate_saved};
    let dir = stopped_run("integrity");
    let twin = stopped_run("integrity-twin");
    let checkpoint = dir.join("checkpoint");
    let saved: Vec<(PathBuf, Vec<u8>)> =
        std::fs::read_dir(&checkpoint).unwrap().map(|e| e.unwrap().path()).map(|p| (p.clone(), std::fs::read(&p).unwrap())).collect();
    let restore = || {
        for (path, bytes) in &saved {
            std::fs::write(path, bytes).unwrap();
        }
    };
    let scenario_path = dir.join("scenario.toml");
    let scenario_text = std::fs::read_to_string(&scenario_path).unwrap();

    // A byte flipped in any file of the checkpoint, state.json and the manifest included.
    for (path, bytes) in &saved {
        let mut flipped = bytes.clone();
        let at = flipped.len() / 2;
        flipped[at] ^= 0x01;
        std::fs::write(path, &flipped).unwrap();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let message = resume_error(&dir);
        assert!(message.contains(&name) || (name == "manifest.json" && message.contains("checkpoint/")), "{name}: {message}");
        let Err(eval) = evaluate_saved(&dir, 1, 0, EvalPolicy::Mean) else { panic!("eval read a damaged {name}") };
        let eval = eval.to_string();
        assert_eq!(eval, message, "eval checks as resume does");
        // A refused resume that was to raise the budget leaves the scenario as it was.
        assert!(Trainer::resume_or_restart(&dir, Some(20), |_| unreachable!("never rebuilt")).is_err(), "{name}");
        assert_eq!(std::fs::read_to_string(&scenario_path).unwrap(), scenario_text, "{name}: a refused resume changed scenario.toml");
        restore();
    }
    // Rows the checkpoint vouches for, edited (here: a return) or another run's, are refused.
    let metrics_path = dir.join("metrics.csv");
    let metrics = std::fs::read_to_string(&metrics_path).unwrap();
    let second_row = metrics.lines().nth(2).unwrap();
    let cells: Vec<&str> = second_row.split(',').collect();
    let edited_row = [&cells[..2], &["NaN"], &cells[3..]].concat().join(",");
    std::fs::write(&metrics_path, metrics.replacen(second_row, &edited_row, 1)).unwrap();
    assert!(resume_error(&dir).contains("not the ones the checkpoint recorded"), "{}", resume_error(&dir));
    std::fs::copy(twin.join("metrics.csv"), &metrics_path).unwrap();
    assert!(resume_error(&dir).contains("not the ones the checkpoint recorded"), "{}", resume_error(&dir));
    std::fs::write(&metrics_path, &metrics).unwrap();
    // The twin's checkpoint (same scenario and seed, another folder's run) is another run's.
    std::fs::copy(twin.join("checkpoint/manifest.json"), checkpoint.join("manifest.json")).unwrap();
    assert!(resume_error(&dir).contains("the checkpoint is another run's"));
    restore();
    // Settings edited after the checkpoint; the budget alone may change.
    std::fs::write(&scenario_path, scenario_text.replace("gamma = 0.99", "gamma = 0.98")).unwrap();
    assert!(resume_error(&dir).contains("settings differ"), "{}", resume_error(&dir));
    std::fs::write(&scenario_path, scenario_text.replace("seed 3;", "seed 4;")).unwrap();
    assert!(resume_error(&dir).contains("seed"), "{}", resume_error(&dir));
    // A budget lowered by hand below the checkpoint's episodes is not a finished run.
    std::fs::write(&scenario_path, scenario_text.replace("episodes = 12", "episodes = 8")).unwrap();
    assert!(resume_error(&dir).contains("below the 10 episodes"), "{}", resume_error(&dir));
    std::fs::write(&scenario_path, &scenario_text).unwrap();
    assert_eq!(readerlab_learn::train::extend_budget(&dir, 14).unwrap(), 12);
    // Losing only state.json is an error, not a fresh start.
    std::fs::remove_file(checkpoint.join("state.json")).unwrap();
    assert!(resume_error(&dir).contains("state.json"), "{}", resume_error(&dir));
    let (result, _) = match Trainer::resume_or_restart(&dir, None, |_| unreachable!("a run with a checkpoint is never rebuilt")) {
        Err(e) => (e.to_string(), ()),
        Ok(_) => panic!("resumed without state.json"),
    };
    assert!(result.contains("state.json"), "{result}");
    restore();
    let resumed = Trainer::resume(&dir).expect("the run's own checkpoint resumes");
    assert_eq!((resumed.episode, resumed.scenario.train.episodes), (10, 14));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&twin);
}

/// Issue 41, item 3: a `metrics.csv` whose last row a kill cut is repaired from the checkpoint;
/// one that lost rows the checkpoint vouches for is refused and left as it is; a checkpoint
/// folder lost after the run wrote checkpoints is never taken for a run to start afresh.
#[test]
fn metrics_and_checkpoints_lost_by_a_kill_are_repaired_or_refused() {
    let dir = stopped_run("cut-metrics");
    let path = dir.join("metrics.csv");
    let whole = std::fs::read_to_string(&path).unwrap();
    std::fs::write(&path, format!("{whole}11,44")).unwrap();
    drop(Trainer::resume(&dir).expect("a cut row after the checkpoint is dropped"));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), whole);
    assert!(readerlab_run::MetricsTable::read(&path).is_ok());
    let cut = &whole[..whole.len() - 4];
    std::fs::write(&path, cut).unwrap();
    assert!(resume_error(&dir).contains("lost rows"), "{}", resume_error(&dir));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), cut, "a refused file is left as it was");
    std::fs::write(&path, &whole).unwrap();

    std::fs::remove_dir_all(dir.join("checkpoint")).unwrap();
    let message = match Trainer::resume_or_restart(&dir, None, |_| Err("not to be rebuilt".into())) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("a run that lost its checkpoint started afresh"),
    };
    assert!(message.contains("checkpoint was lost"), "{message}");
    assert_eq!(std::fs::read_to_string(&path).unwrap(), whole, "nothing is cleared");
    let _ = std::fs::remove_dir_all(&dir);
}

/// The replay's keys at the extremes the scenario accepts train without error (the bounds that
/// keep `priority_exponent = 1e6` from zeroing every priority, `tests/replay_bounds.rs`).
#[test]
fn the_extreme_accepted_priority_settings_train() {
    let base =
        ["task.time_limit=30", "learner.advantage_samples=2", "learner.learning_steps=4", "train.episodes=6", "train.eval_every=0", "train.checkpoint_every=6"];
    for (name, extremes) in [
        ("sharpest", &["learner.priority_exponent=1.0", "learner.is_exponent=1.0", "learner.priority_epsilon=1e-12", "learner.reward_scale=1000.0"][..]),
        ("uniform", &["learner.priority_exponent=0.0", "learner.is_exponent=0.0", "learner.priority_epsilon=1000.0"]),
        ("sharp-uncorrected", &["learner.priority_exponent=1.0", "learner.is_exponent=0.0", "learner.priority_epsilon=1e-12", "learner.reward_scale=1e-6"]),
        ("rdpgfd", &["learner.algorithm=rdpgfd", "learner.priority_exponent=1.0", "learner.is_exponent=1.0", "learner.priority_epsilon=1e-12"]),
    ] {
        let scenario = tiny_scenario_with(&[&base[..], extremes].concat());
        let demos = demos(&scenario);
        let dir = fresh_dir(&format!("extreme-{name}"));
        let mut trainer = Trainer::create(scenario, 5, &dir, &demos).unwrap();
        trainer.run(&mut readerlab_learn::train::Silent, &Arc::new(AtomicBool::new(false))).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(trainer.episode, 6, "{name}");
        assert_eq!(trainer.learning_steps, 4 * 4, "{name}");
        drop(trainer);
        let _ = std::fs::remove_dir_all(&dir);
    }
}
