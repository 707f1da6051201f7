//! The `readerlab` binary as a user meets it: output formats, exit codes, error messages.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

fn readerlab(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_readerlab"))
        .args(args)
        .current_dir(root())
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the readerlab binary runs");
    child.stdin.take().unwrap().write_all(stdin.as_bytes()).unwrap();
    child.wait_with_output().unwrap()
}

fn stdout_lines(output: &Output) -> Vec<serde_json::Value> {
    String::from_utf8_lossy(&output.stdout).lines().map(|l| serde_json::from_str(l).expect("each line is JSON")).collect()
}

fn stderr(output: &Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

/// A usage or input error: exit code 2, one line on stderr, no panic.
fn assert_input_error(output: &Output, must_contain: &[&str]) {
    let err = stderr(output);
    assert_eq!(output.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked") && !err.contains("RUST_BACKTRACE"), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "one line expected: {err}");
    for needle in must_contain {
        assert!(err.contains(needle), "`{needle}` missing from: {err}");
    }
}

fn temp_file(name: &str, contents: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, contents).unwrap();
    path
}

#[test]
fn tasks_lists_every_task_with_names_and_sizes() {
    let output = readerlab(&["tasks", "--json"], "");
    assert!(output.status.success(), "{}", stderr(&output));
    let tasks = stdout_lines(&output);
    let kinds: Vec<&str> = tasks.iter().map(|t| t["kind"].as_str().unwrap()).collect();
    assert_eq!(kinds, ["mountain-car-continuous", "po-mountain-car-continuous", "sequential-reach", "sequential-touch"]);
    assert_eq!(tasks[1]["observation"], serde_json::json!(["position"]));
    assert_eq!(tasks[2]["observation"].as_array().unwrap().len(), 12);
    assert_eq!(tasks[2]["action"].as_array().unwrap().len(), 2);
    let text = readerlab(&["tasks"], "");
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("observation (2): position, velocity"), "{text}");
}

#[test]
fn rollout_prints_reset_then_one_line_per_step() {
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--seed", "3", "--actions", "-"], "[1.0]\n\n[-0.5]\n[2]\n");
    assert!(output.status.success(), "{}", stderr(&output));
    let lines = stdout_lines(&output);
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[0].as_object().unwrap().keys().collect::<Vec<_>>(), ["obs", "t"]);
    assert_eq!(lines[0]["t"], 0);
    for (k, line) in lines.iter().enumerate().skip(1) {
        assert_eq!(line["t"], k);
        assert_eq!(line["obs"].as_array().unwrap().len(), 1);
        assert_eq!(line["terminated"], false);
        assert_eq!(line["truncated"], false);
        assert_eq!(line["info"]["success"], false);
        assert_eq!(line["info"]["stage"], 0);
    }
    // The reward charges the unclipped action: -0.1 * 2^2.
    assert!((lines[3]["reward"].as_f64().unwrap() + 0.4).abs() < 1e-9, "{}", lines[3]);

    // The same seed gives the same start; another seed another.
    let again = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--seed", "3", "--actions", "-"], "");
    assert_eq!(stdout_lines(&again)[0], lines[0]);
    let other = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--seed", "4", "--actions", "-"], "");
    assert_ne!(stdout_lines(&other)[0], lines[0]);
}

#[test]
fn rollout_stops_at_the_end_of_the_episode() {
    let actions = "[0.0]\n".repeat(10);
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-", "--set", "task.time_limit=4"], &actions);
    assert!(output.status.success(), "{}", stderr(&output));
    let lines = stdout_lines(&output);
    assert_eq!(lines.len(), 5);
    assert_eq!(lines[4]["truncated"], true);
    assert_eq!(lines[4]["terminated"], false);
}

#[test]
fn rollout_reads_an_actions_file_for_sequential_reach() {
    let actions = temp_file("reach.jsonl", "[1, 1]\n[0.5, -0.5]\n");
    let output = readerlab(&["rollout", "--scenario", "scenarios/sequential_reach.toml", "--seed", "1", "--actions", actions.to_str().unwrap()], "");
    assert!(output.status.success(), "{}", stderr(&output));
    let lines = stdout_lines(&output);
    assert_eq!(lines.len(), 3);
    assert_eq!(lines[1]["obs"].as_array().unwrap().len(), 12);
    assert!(lines[2]["info"].get("stage").is_some());
}

#[test]
fn tasks_lists_sequential_touch_with_its_observation_names() {
    let output = readerlab(&["tasks", "--json"], "");
    assert!(output.status.success(), "{}", stderr(&output));
    let touch = stdout_lines(&output).into_iter().find(|t| t["kind"] == "sequential-touch").expect("sequential-touch is listed");
    let names: Vec<&str> = touch["observation"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(names.len(), 24);
    assert_eq!(names[..7], ["l_sho_pitch", "l_sho_roll", "l_el", "r_sho_pitch", "r_sho_roll", "r_el", "red_left_dx"]);
    assert_eq!(names[23], "blue_right_dz");
    assert_eq!(touch["action"].as_array().unwrap().len(), 6);
    assert_eq!(touch["time_limit"], 50);
    let options: Vec<&str> = touch["options"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert!(options.iter().any(|o| o.starts_with("task.layout_scale")) && options.iter().any(|o| o.starts_with("task.action_mode")), "{options:?}");
    let text = readerlab(&["tasks"], "");
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("option: task.layout_scale in [0, 1]") && text.contains("option: task.action_mode = \"increment\""), "{text}");
}

#[test]
fn rollout_runs_sequential_touch_from_an_actions_file() {
    let actions = temp_file("touch.jsonl", "[1, 0, 0, 0, 0, 0]\n[0.5, -0.5, 0.2, -1, 0.3, 0]\n[0, 0, 0, 0, 0, 0]\n");
    let run = || readerlab(&["rollout", "--scenario", "scenarios/sequential_touch.toml", "--seed", "0", "--actions", actions.to_str().unwrap()], "");
    let output = run();
    assert!(output.status.success(), "{}", stderr(&output));
    let lines = stdout_lines(&output);
    assert_eq!(lines.len(), 4);
    for line in &lines {
        assert_eq!(line["obs"].as_array().unwrap().len(), 24);
    }
    assert!(lines[3]["info"].get("stage").is_some());
    assert!(lines[3]["info"].get("left_tip_x").is_some());
    // Reproducible: the same seed and actions print the same lines.
    assert_eq!(stdout_lines(&run()), lines);
}

#[test]
fn sequential_touch_with_a_missing_urdf_is_an_input_error() {
    let output = readerlab(&["rollout", "--scenario", "scenarios/sequential_touch.toml", "--set", "task.urdf=\"missing.urdf\"", "--actions", "-"], "");
    assert_input_error(&output, &["task.urdf", "missing.urdf", "not found"]);
}

#[test]
fn wrong_length_action_names_the_line() {
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-"], "[0.1]\n[0.1, 0.2]\n");
    assert_input_error(&output, &["line 2", "2 values", "takes 1"]);
    // What came before the bad line was written.
    assert_eq!(stdout_lines(&output).len(), 2);
}

#[test]
fn non_finite_or_malformed_actions_name_the_line() {
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-"], "[1e39]\n");
    assert_input_error(&output, &["line 1", "not a finite"]);
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-"], "[0]\n[NaN]\n");
    assert_input_error(&output, &["line 2", "not valid JSON"]);
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-"], "{\"a\": 1}\n");
    assert_input_error(&output, &["line 1", "array"]);
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-"], "[\"x\"]\n");
    assert_input_error(&output, &["line 1", "element 0"]);
}

#[test]
fn bad_scenarios_name_the_file_and_the_key() {
    let unknown = temp_file("unknown.toml", "[task]\nkind = \"po-mountain-car-continuous\"\ntime_limt = 3\n");
    let output = readerlab(&["rollout", "--scenario", unknown.to_str().unwrap(), "--actions", "-"], "");
    assert_input_error(&output, &["unknown.toml", "task.time_limt", "expected"]);

    let malformed = temp_file("malformed.toml", "[task\nkind = 3\n");
    let output = readerlab(&["rollout", "--scenario", malformed.to_str().unwrap(), "--actions", "-"], "");
    assert_input_error(&output, &["malformed.toml", "not valid TOML"]);

    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-", "--set", "task.time_limit=soon"], "");
    assert_input_error(&output, &["task.time_limit", "expected"]);
}

#[test]
fn missing_files_are_named() {
    let output = readerlab(&["rollout", "--scenario", "scenarios/nope.toml", "--actions", "-"], "");
    assert_input_error(&output, &["scenarios/nope.toml"]);
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "no-such-actions.jsonl"], "");
    assert_input_error(&output, &["no-such-actions.jsonl"]);
}

#[test]
fn usage_errors_exit_2_and_help_explains() {
    let output = readerlab(&["rollout", "--seed", "x"], "");
    assert_eq!(output.status.code(), Some(2));
    let output = readerlab(&["rollout", "--scenario", "scenarios/po_mountain_car.toml", "--actions", "-", "--set", "novalue"], "");
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("key=value"), "{}", stderr(&output));
    for command in [vec!["--help"], vec!["rollout", "--help"], vec!["tasks", "--help"], vec!["bench", "--help"]] {
        let output = readerlab(&command, "");
        assert!(output.status.success());
        assert!(String::from_utf8_lossy(&output.stdout).contains("Usage"));
    }
    let help = readerlab(&["rollout", "--help"], "");
    assert!(String::from_utf8_lossy(&help.stdout).contains("JSON Lines"));
}

const TINY: &[&str] = &[
    "--set",
    "task.time_limit=30",
    "--set",
    "learner.hidden_size=8",
    "--set",
    "learner.lstm_size=8",
    "--set",
    "learner.batch_size=4",
    "--set",
    "learner.advantage_samples=2",
    "--set",
    "learner.learning_steps=2",
    "--set",
    "learner.start_episodes=1",
    "--set",
    "learner.pretrain_epochs=2",
    "--set",
    "train.eval_every=2",
    "--set",
    "train.eval_episodes=1",
    "--set",
    "train.checkpoint_every=3",
];

#[test]
fn train_writes_a_run_folder_that_resumes_and_evaluates() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let mut args = vec!["train", "scenarios/po_mountain_car.toml", "--seed", "5", "--demos", "2", "--out", out, "--quiet", "--set", "train.episodes=4"];
    args.extend_from_slice(TINY);
    let output = readerlab(&args, "");
    assert!(output.status.success(), "{}", stderr(&output));
    for file in ["scenario.toml", "metrics.csv", "checkpoint/policy.safetensors", "checkpoint/state.json", "checkpoint/replay.bin"] {
        assert!(dir.join(file).exists(), "{file} missing");
    }
    let scenario = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    assert!(scenario.starts_with("# readerlab ") && scenario.contains("seed 5"), "{scenario}");
    assert!(scenario.contains("count = 2"), "the --demos override is recorded");
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    assert_eq!(metrics.lines().count(), 5);

    // The same folder again is refused, with the way out named.
    let again = readerlab(&args, "");
    assert_input_error(&again, &["already holds a run", "--resume"]);

    // Resume of a finished run does nothing and succeeds (`--episodes` raises the budget: the
    // next test).
    let resumed = readerlab(&["train", "--resume", out, "--quiet"], "");
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(std::fs::read_to_string(dir.join("metrics.csv")).unwrap().lines().count(), 5);

    let eval = readerlab(&["eval", out, "--episodes", "3"], "");
    assert!(eval.status.success(), "{}", stderr(&eval));
    let lines = stdout_lines(&eval);
    assert_eq!(lines.len(), 4);
    assert_eq!(lines[3]["summary"], true);
    assert_eq!(lines[3]["trained_episodes"], 4);
    assert_eq!(lines[0]["length"], 30);
    assert_eq!(lines[3]["policy"], "mean");

    // `--sample` acts as training explores: other returns than the mean's, the same ones again
    // from the same seed.
    let sampled = readerlab(&["eval", out, "--episodes", "3", "--sample"], "");
    assert!(sampled.status.success(), "{}", stderr(&sampled));
    let sampled_lines = stdout_lines(&sampled);
    assert_eq!(sampled_lines[3]["policy"], "sample");
    assert!((0..3).any(|i| sampled_lines[i]["return"] != lines[i]["return"]), "sampled actions change the returns: {sampled_lines:?}");
    assert_eq!(stdout_lines(&readerlab(&["eval", out, "--episodes", "3", "--sample"], "")), sampled_lines);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--preset` lays the bundled preset's learner keys over the scenario, a `--set` after it wins,
/// A finished run whose budget is raised (`--resume DIR --episodes N`) trains on to N and is
/// then, byte for byte, the run trained to N from the start: the same scenario file, networks,
/// optimisers, replay and metrics (but for the wall time). The budget is never lowered.
#[test]
fn a_run_extended_to_a_longer_budget_is_the_run_trained_to_it() {
    let base = std::env::temp_dir().join(format!("readerlab-cli-extend-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (short, long) = (base.join("short"), base.join("long"));
    let train = |dir: &std::path::Path, episodes: &str| {
        let budget = format!("train.episodes={episodes}");
        let mut args =
            vec!["train", "scenarios/po_mountain_car.toml", "--seed", "3", "--demos", "1", "--out", dir.to_str().unwrap(), "--quiet", "--set", &budget];
        args.extend_from_slice(TINY);
        let output = readerlab(&args, "");
        assert!(output.status.success(), "{}", stderr(&output));
    };
    train(&short, "4");
    train(&long, "7");
    let scenario_before = std::fs::read(short.join("scenario.toml")).unwrap();
    let lowered = readerlab(&["train", "--resume", short.to_str().unwrap(), "--episodes", "3", "--quiet"], "");
    assert_input_error(&lowered, &["budget is 4 episodes", "not lowered to 3"]);
    assert_eq!(std::fs::read(short.join("scenario.toml")).unwrap(), scenario_before, "a refused change leaves the file as it was");
    let extended = readerlab(&["train", "--resume", short.to_str().unwrap(), "--episodes", "7", "--quiet"], "");
    assert!(extended.status.success(), "{}", stderr(&extended));
    assert!(stderr(&extended).contains("budget raised from 4 to 7 episodes"), "{}", stderr(&extended));
    // The same settings and seed; only the run ids of the two folders differ.
    let settings = |dir: &std::path::Path| {
        let text = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
        let (first, body) = text.split_once('\n').unwrap();
        (first.split("; ").filter(|part| !part.starts_with("run ")).collect::<Vec<_>>().join("; "), body.to_string())
    };
    assert_eq!(settings(&short), settings(&long));
    for file in ["policy.safetensors", "srdn.safetensors", "target_srdn.safetensors", "policy_adam.safetensors", "value_adam.safetensors", "replay.bin"] {
        assert!(
            std::fs::read(short.join("checkpoint").join(file)).unwrap() == std::fs::read(long.join("checkpoint").join(file)).unwrap(),
            "checkpoint/{file} differs"
        );
    }
    let without_wall_time = |dir: &std::path::Path| -> Vec<String> {
        let text = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
        let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
        let wall = header.iter().position(|c| *c == "wall_time_s").unwrap();
        text.lines().map(|line| line.split(',').enumerate().filter(|(i, _)| *i != wall).map(|(_, v)| v).collect::<Vec<_>>().join(",")).collect()
    };
    let rows = without_wall_time(&short);
    assert_eq!(rows.len(), 8);
    assert_eq!(rows, without_wall_time(&long));
    // `--episodes` belongs to a resume.
    assert_input_error(&readerlab(&["train", "scenarios/po_mountain_car.toml", "--episodes", "7"], ""), &["--episodes", "--resume RUN_DIR", "train.episodes"]);
    let _ = std::fs::remove_dir_all(&base);
}

/// and the run folder records the values (so the run resumes without the preset).
#[test]
fn train_with_a_preset_records_its_values_and_set_wins() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-preset-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let mut args = vec!["train", "scenarios/po_mountain_car.toml", "--preset", "scenarios/presets/steady.toml", "--set", "learner.demo_share=0.5"];
    args.extend_from_slice(&["--out", out, "--quiet", "--set", "train.episodes=3", "--set", "learner.pretrain_epochs=2"]);
    args.extend_from_slice(TINY);
    let output = readerlab(&args, "");
    assert!(output.status.success(), "{}", stderr(&output));
    let scenario = std::fs::read_to_string(dir.join("scenario.toml")).unwrap();
    let has = |line: &str| scenario.lines().any(|l| l == line);
    assert!(has("mean_bound = \"tanh\"") && has("trust_region = 1.0") && has("policy_hold_success = 0.9"), "the preset's values are recorded: {scenario}");
    assert!(has("demo_share = 0.5"), "--set wins over the preset: {scenario}");
    assert!(has("pretrain_epochs = 2"), "{scenario}");
    let _ = std::fs::remove_dir_all(&dir);

    let bad = temp_file("bad-preset.toml", "[preset]\nname = \"p\"\n[learner]\nmean_bund = \"tanh\"\n");
    let output = readerlab(&["train", "scenarios/po_mountain_car.toml", "--preset", bad.to_str().unwrap(), "--out", "/tmp/readerlab-never"], "");
    assert_input_error(&output, &["bad-preset.toml", "learner.mean_bund"]);
    let output = readerlab(&["train", "scenarios/po_mountain_car.toml", "--preset", "/no/such/preset.toml", "--out", "/tmp/readerlab-never"], "");
    assert_input_error(&output, &["/no/such/preset.toml"]);
}

#[test]
fn train_and_eval_refuse_bad_input() {
    let output = readerlab(&["train", "scenarios/po_mountain_car.toml", "--set", "demos.source=none", "--demos", "3", "--out", "/tmp/readerlab-never"], "");
    assert_input_error(&output, &["demos.count", "none"]);
    let output = readerlab(&["train", "scenarios/po_mountain_car.toml", "--set", "learner.gamma=1.5"], "");
    assert_input_error(&output, &["learner.gamma", "[0, 1]"]);
    let output = readerlab(&["train", "--resume", "/no/such/run"], "");
    assert_input_error(&output, &["/no/such/run"]);
    let output = readerlab(&["eval", "/no/such/run"], "");
    assert_input_error(&output, &["/no/such/run"]);
    let output = readerlab(&["train"], "");
    assert_eq!(output.status.code(), Some(2));
}

/// A run killed before its first checkpoint is no dead end: `--resume` starts it afresh from
/// its recorded scenario and seed, and ends where an uninterrupted run ends.
#[test]
fn resuming_a_run_without_a_checkpoint_starts_it_afresh() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-fresh-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let mut args = vec!["train", "scenarios/po_mountain_car.toml", "--seed", "9", "--demos", "1", "--out", out, "--quiet", "--set", "train.episodes=4"];
    args.extend_from_slice(TINY);
    let first = readerlab(&args, "");
    assert!(first.status.success(), "{}", stderr(&first));
    let metrics = std::fs::read_to_string(dir.join("metrics.csv")).unwrap();
    // What a kill before the first checkpoint leaves: the scenario and a partial metrics file.
    std::fs::remove_dir_all(dir.join("checkpoint")).unwrap();
    std::fs::write(dir.join("metrics.csv"), metrics.lines().take(2).collect::<Vec<_>>().join("\n") + "\n").unwrap();
    let resumed = readerlab(&["train", "--resume", out, "--quiet"], "");
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert!(stderr(&resumed).contains("afresh") && stderr(&resumed).contains("seed 9"), "{}", stderr(&resumed));
    // Every column but the wall time (not the last one since the stability signals were appended).
    let wall = metrics.lines().next().unwrap().split(',').position(|c| c == "wall_time_s").unwrap();
    let without_time =
        |m: &str| m.lines().map(|l| l.split(',').enumerate().filter(|&(i, _)| i != wall).map(|(_, v)| v).collect::<Vec<_>>().join(",")).collect::<Vec<_>>();
    assert_eq!(without_time(&std::fs::read_to_string(dir.join("metrics.csv")).unwrap()), without_time(&metrics));
    let _ = std::fs::remove_dir_all(&dir);
}

/// A panic prints one line that says it is a bug, with the command, and exits 70.
#[test]
fn a_panic_is_one_line_and_exit_70() {
    let output = Command::new(env!("CARGO_BIN_EXE_readerlab")).args(["tasks"]).env("READERLAB_FORCE_PANIC", "1").env("RUST_BACKTRACE", "1").output().unwrap();
    let err = stderr(&output);
    assert_eq!(output.status.code(), Some(70), "{err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{err}");
    assert!(err.contains("bug in readerlab") && err.contains("readerlab tasks") && !err.contains("backtrace"), "{err}");
}

/// Small input faults, each with a message that says what is wrong.
#[test]
fn small_input_faults_say_what_is_wrong() {
    let output = readerlab(&["train", "scenarios/po_mountain_car.toml", "--seed", "-1"], "");
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("expected a whole number"), "{}", stderr(&output));
    let output = readerlab(&["experiment", "nope.toml"], "");
    assert_input_error(&output, &["cannot read experiment file", "nope.toml"]);
    let output = readerlab(&["train", "scenarios/po_mountain_car.toml", "--set", "task.time_limit.x=1"], "");
    assert_input_error(&output, &["which is an integer"]);
    let set = std::env::temp_dir().join(format!("readerlab-cli-empty-{}", std::process::id()));
    let output = readerlab(
        &["demos", "record", "--scenario", "scenarios/po_mountain_car.toml", "--source", "scripted", "--episodes", "0", "--out", set.to_str().unwrap()],
        "",
    );
    assert_input_error(&output, &["--episodes"]);
    assert!(!set.exists(), "nothing is written for an empty set");
}

/// Every command stops quietly when its reader closes standard output (`| head -1`).
#[test]
fn a_closed_standard_output_ends_commands_quietly() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-pipe-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let mut args = vec!["train", "scenarios/po_mountain_car.toml", "--demos", "1", "--out", out, "--quiet", "--set", "train.episodes=2"];
    args.extend_from_slice(TINY);
    assert!(readerlab(&args, "").status.success());
    let experiment = root().join("scenarios/experiments/po_mountain_car_demos.toml");
    for command in [vec!["eval", out, "--episodes", "5"], vec!["tasks", "--json"], vec!["experiment", experiment.to_str().unwrap(), "--list"]] {
        let mut child =
            Command::new(env!("CARGO_BIN_EXE_readerlab")).args(&command).current_dir(root()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
        drop(child.stdout.take());
        let output = child.wait_with_output().unwrap();
        let err = stderr(&output);
        assert!(output.status.success() && !err.contains("panicked") && !err.contains("bug"), "{command:?}: {:?} {err}", output.status);
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// A 400-episode tiny run training into `dir`, once it has written three rows, and its arguments.
fn long_run(dir: &std::path::Path) -> (std::process::Child, Vec<String>) {
    let mut args = vec!["train", "scenarios/po_mountain_car.toml", "--demos", "1", "--out", dir.to_str().unwrap(), "--quiet", "--set", "train.episodes=400"];
    args.extend_from_slice(TINY);
    let args: Vec<String> = args.into_iter().map(String::from).collect();
    let child = Command::new(env!("CARGO_BIN_EXE_readerlab")).args(&args).current_dir(root()).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while std::fs::read_to_string(dir.join("metrics.csv")).map(|m| m.lines().count()).unwrap_or(0) < 4 {
        assert!(std::time::Instant::now() < deadline, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    (child, args)
}

#[test]
fn ctrl_c_writes_a_checkpoint_and_exits_cleanly() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-interrupt-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let (child, _) = long_run(&dir);
    let metrics = dir.join("metrics.csv");
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&output.stderr);
    // Stopped, not finished: 130, as a shell reports an interrupted command.
    assert_eq!(output.status.code(), Some(130), "{err}");
    assert!(err.contains("stopped after episode") && err.contains("--resume"), "{err}");
    let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint/state.json")).unwrap()).unwrap();
    let episode = state["episode"].as_u64().unwrap();
    assert!((3..400).contains(&episode), "checkpoint at episode {episode}");
    assert_eq!(std::fs::read_to_string(&metrics).unwrap().lines().count() as u64, episode + 1);
    let _ = std::fs::remove_dir_all(&dir);
}

/// Issue 41, the lock: while a run trains, a second `train --out` on its folder, a
/// `train --resume` and an `eval` are each refused with one line naming the trainer's pid
/// (exit 2), and the run's rows stay one per episode against its checkpoint.
#[test]
fn a_run_folder_has_one_writer_at_a_time() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-lock-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.to_str().unwrap();
    let (child, args) = long_run(&dir);
    let metrics = dir.join("metrics.csv");
    let holder = format!("pid {}", child.id());
    let again: Vec<&str> = args.iter().map(String::as_str).collect();
    for attempt in [again, vec!["train", "--resume", out, "--quiet"], vec!["eval", out, "--episodes", "1"]] {
        let output = readerlab(&attempt, "");
        assert_input_error(&output, &["in use by another readerlab process", &holder]);
    }
    let status = Command::new("kill").args(["-INT", &child.id().to_string()]).status().unwrap();
    assert!(status.success());
    let output = child.wait_with_output().unwrap();
    assert_eq!(output.status.code(), Some(130), "{}", String::from_utf8_lossy(&output.stderr));
    let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(dir.join("checkpoint/state.json")).unwrap()).unwrap();
    assert_eq!(std::fs::read_to_string(&metrics).unwrap().lines().count() as u64, state["episode"].as_u64().unwrap() + 1);
    // Released with its holder: the checkpoint reads.
    let evaluated = readerlab(&["eval", out, "--episodes", "1"], "");
    assert!(evaluated.status.success(), "{}", stderr(&evaluated));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_experiment_runs_its_grid_skips_finished_runs_and_writes_its_report() {
    let runs = std::env::temp_dir().join(format!("readerlab-cli-experiment-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&runs);
    let file = root().join("tests/fixtures/experiments/tiny.toml");
    let runs_arg = runs.display().to_string();
    let args = ["experiment", file.to_str().unwrap(), "--jobs", "2", "--runs", &runs_arg];
    // A stale folder without a checkpoint (a run killed before its first one) starts afresh.
    let stale = runs.join("experiments/tiny/rdpgfd_demos.count_2/seed-1");
    std::fs::create_dir_all(&stale).unwrap();
    std::fs::write(stale.join("metrics.csv"), "half a row").unwrap();
    let output = readerlab(&args, "");
    assert!(output.status.success(), "{}", stderr(&output));
    assert!(stderr(&output).contains("4 runs, 0 finished, 4 to do"), "{}", stderr(&output));
    let exp = runs.join("experiments/tiny");
    for setting in ["reader_demos.count_2", "rdpgfd_demos.count_2"] {
        for seed in [0, 1] {
            let metrics = std::fs::read_to_string(exp.join(setting).join(format!("seed-{seed}/metrics.csv"))).unwrap();
            assert_eq!(metrics.lines().count(), 5, "{setting} seed {seed}: header and 4 episodes");
        }
    }
    let report = std::fs::read_to_string(exp.join("report/tiny.md")).unwrap();
    assert!(report.contains("| READER, demos.count=2 | 2/2 |") && report.contains("| RDPGfD, demos.count=2 | 2/2 |"), "{report}");
    assert!(report.contains("demonstration return (2 episodes)"), "{report}");
    // The findings section: every claim with its test, numbers and a verdict.
    assert!(report.contains("## The paper's findings"), "{report}");
    let verdict = |claim: &str| report.lines().find(|l| l.starts_with(&format!("| {claim} |"))).map(|l| l.rsplit("**").nth(1).unwrap_or_default().to_string());
    for claim in ["READER beats RDPGfD.", "READER ends above the demonstrations."] {
        let v = verdict(claim).unwrap_or_else(|| panic!("no finding `{claim}` in {report}"));
        assert!(["holds", "does not hold"].contains(&v.as_str()), "{claim}: {v}");
    }
    assert!(report.contains("READER, demos.count=2 ") && report.contains("(n = 2)"), "{report}");
    for figure in ["tiny.png", "tiny.svg", "tiny-priority.png", "tiny-priority.svg"] {
        let bytes = std::fs::read(exp.join("report").join(figure)).unwrap();
        assert!(bytes.len() > 1000, "{figure} is {} bytes", bytes.len());
    }
    // Everything finished: a second call trains nothing and gives the same report numbers.
    let again = readerlab(&args, "");
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(stderr(&again).contains("4 runs, 4 finished, 0 to do"), "{}", stderr(&again));
    // Another experiment with the same READER setting under another label
    // copies those finished runs instead of computing them again; its other setting is computed.
    let tiny = std::fs::read_to_string(&file).unwrap();
    let reader_set = tiny.lines().find(|l| l.starts_with("set = { \"task.time_limit\"")).unwrap();
    let other = runs.join("other.toml");
    let scenario = root().join("scenarios/po_mountain_car.toml");
    std::fs::write(
        &other,
        format!(
            "[experiment]\nname = \"other\"\nscenario = {:?}\nseeds = [1]\nepisodes = 4\n[grid]\n\"demos.count\" = [2]\n[[setting]]\nlabel = \"same READER\"\n{reader_set}\n[[setting]]\nlabel = \"more steps\"\n{}\n",
            scenario.display().to_string(),
            reader_set.replace("\"learner.learning_steps\" = 2", "\"learner.learning_steps\" = 3"),
        ),
    )
    .unwrap();
    let output = readerlab(&["experiment", other.to_str().unwrap(), "--runs", &runs_arg], "");
    assert!(output.status.success(), "{}", stderr(&output));
    let copied = runs.join("experiments/other/same_reader_demos.count_2/seed-1");
    let source = exp.join("reader_demos.count_2/seed-1");
    let reused = std::fs::read_to_string(copied.join("reused-from.txt")).unwrap();
    assert!(reused.starts_with(&source.display().to_string()), "{reused}");
    assert_eq!(std::fs::read(copied.join("metrics.csv")).unwrap(), std::fs::read(source.join("metrics.csv")).unwrap());
    let computed = runs.join("experiments/other/more_steps_demos.count_2/seed-1");
    assert!(computed.join("metrics.csv").is_file() && !computed.join("reused-from.txt").exists());
    // The same READER run with a longer budget trains on from that finished run (its networks and
    // replay are there) instead of starting again: its first 4 episodes are the source's.
    let longer = runs.join("longer.toml");
    std::fs::write(
        &longer,
        format!(
            "[experiment]\nname = \"longer\"\nscenario = {:?}\nseeds = [1]\nepisodes = 7\n[grid]\n\"demos.count\" = [2]\n[[setting]]\nlabel = \"READER\"\n{reader_set}\n[[finding]]\nclaim = \"c\"\nsetting = \"READER\"\nat_least = 0\n",
            scenario.display().to_string()
        ),
    )
    .unwrap();
    let output = readerlab(&["experiment", longer.to_str().unwrap(), "--runs", &runs_arg], "");
    assert!(output.status.success(), "{}", stderr(&output));
    let extended = runs.join("experiments/longer/reader_demos.count_2/seed-1");
    // From that run or its copy in `other` (the same 4 episodes, the tie going to the first path).
    let note = std::fs::read_to_string(extended.join("extended-from.txt")).unwrap();
    assert!(note.starts_with(&copied.display().to_string()) && note.contains("shorter budget"), "{note}");
    assert!(!extended.join("reused-from.txt").exists(), "an extended run is not a copy");
    let (mine, theirs) = (std::fs::read_to_string(extended.join("metrics.csv")).unwrap(), std::fs::read_to_string(source.join("metrics.csv")).unwrap());
    assert_eq!(mine.lines().count(), 8, "{mine}");
    assert!(mine.starts_with(&theirs), "the first episodes are the source's rows");
    assert!(std::fs::read_to_string(extended.join("scenario.toml")).unwrap().contains("episodes = 7"));
    // The file changed after its runs finished: they are not passed off as the new setting's.
    let changed = runs.join("tiny-changed.toml");
    let text = tiny.replace("../../../scenarios/po_mountain_car.toml", &scenario.display().to_string()).replacen(
        "\"learner.learning_steps\" = 2",
        "\"learner.learning_steps\" = 5",
        1,
    );
    std::fs::write(&changed, text).unwrap();
    let refused = readerlab(&["experiment", changed.to_str().unwrap(), "--runs", &runs_arg], "");
    assert_input_error(
        &refused,
        &["2 of 4 runs do not match", "reader_demos.count_2/seed-0", "learning_steps = 2", "learning_steps = 5", "Move the folder away"],
    );
    // The Slurm array: one task per run, each a `--run INDEX` of this experiment.
    let slurm = readerlab(&["experiment", file.to_str().unwrap(), "--runs", &runs_arg, "--slurm"], "");
    assert!(slurm.status.success(), "{}", stderr(&slurm));
    let script = std::fs::read_to_string(exp.join("slurm/array.sh")).unwrap();
    assert!(script.contains("#SBATCH --array=0-3") && script.contains("--run \"$SLURM_ARRAY_TASK_ID\""), "{script}");
    // A run index outside the plan is an input error.
    assert_input_error(&readerlab(&["experiment", file.to_str().unwrap(), "--runs", &runs_arg, "--run", "9"], ""), &["--run 9", "0..4"]);
    let _ = std::fs::remove_dir_all(&runs);
}

#[test]
fn a_malformed_experiment_names_the_file_and_the_key() {
    let dir = std::env::temp_dir().join(format!("readerlab-cli-bad-experiment-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    let scenario = root().join("scenarios/po_mountain_car.toml");
    std::fs::write(
        &file,
        format!("[experiment]\nname = \"bad\"\nscenario = {:?}\nseeds = [0]\n[grid]\n\"learner.batch_sise\" = [4]\n", scenario.display().to_string()),
    )
    .unwrap();
    assert_input_error(&readerlab(&["experiment", file.to_str().unwrap(), "--list"], ""), &["bad.toml", "batch_sise"]);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn an_experiment_waits_for_a_run_another_process_holds_and_reports_the_whole_grid() {
    let runs = std::env::temp_dir().join(format!("readerlab-cli-experiment-held-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&runs);
    let file = root().join("tests/fixtures/experiments/tiny.toml");
    let runs_arg = runs.display().to_string();
    let exp = runs.join("experiments/tiny");
    // Another process (here a `sleep`) holds the lock of one run, as a second `readerlab
    // experiment` of the same file would while training it.
    let mut holder = Command::new("sleep").arg("600").spawn().unwrap();
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname").unwrap();
    let held = exp.join("reader_demos.count_2/seed-0");
    std::fs::create_dir_all(held.parent().unwrap()).unwrap();
    std::fs::write(held.with_extension("lock"), format!("{} {}", holder.id(), host.trim())).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_readerlab"))
        .args(["experiment", file.to_str().unwrap(), "--jobs", "2", "--runs", &runs_arg])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let others = [("reader_demos.count_2", 1), ("rdpgfd_demos.count_2", 0), ("rdpgfd_demos.count_2", 1)];
    let finished = |setting: &str, seed: u32| {
        std::fs::read_to_string(exp.join(setting).join(format!("seed-{seed}/metrics.csv"))).map(|m| m.lines().count() == 5).unwrap_or(false)
    };
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(300);
    while !others.iter().all(|&(setting, seed)| finished(setting, seed)) {
        assert!(std::time::Instant::now() < deadline, "the runs nobody held did not finish");
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    // Its own runs are done and the held one is untouched: the call is waiting, not finished.
    std::thread::sleep(std::time::Duration::from_millis(500));
    assert!(!held.join("metrics.csv").exists(), "the held run was trained while its lock was held");
    // The holder stops without finishing the run: the waiting call carries it out itself.
    holder.kill().unwrap();
    holder.wait().unwrap();
    let output = child.wait_with_output().unwrap();
    let err = stderr(&output);
    assert!(output.status.success(), "{err}");
    assert!(err.contains("waiting for 1 run(s) being carried out by another process") && err.contains("reader_demos.count_2/seed-0"), "{err}");
    assert!(finished("reader_demos.count_2", 0), "{err}");
    let report = std::fs::read_to_string(exp.join("report/tiny.md")).unwrap();
    assert!(report.contains("| READER, demos.count=2 | 2/2 |") && report.contains("| RDPGfD, demos.count=2 | 2/2 |"), "{report}");
    let _ = std::fs::remove_dir_all(&runs);
}

/// `tools/runs_archive.sh park` keeps an interrupted experiment run whole: restored into an empty
/// runs folder (a fresh machine) it resumes where it stopped, and `save` removes the parked copy
/// once the run has finished and is archived.
#[test]
fn a_parked_run_resumes_on_a_fresh_runs_folder_and_save_unparks_it() {
    use std::os::unix::process::CommandExt;
    let base = std::env::temp_dir().join(format!("readerlab-cli-park-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&base);
    let (runs, parked, archive) = (base.join("runs"), base.join("parked"), base.join("archive"));
    let (runs, parked, archive) = (runs.to_str().unwrap(), parked.to_str().unwrap(), archive.to_str().unwrap());
    let file = root().join("tests/fixtures/experiments/tiny_long.toml");
    let file = file.to_str().unwrap();
    let bin = env!("CARGO_BIN_EXE_readerlab");
    let experiment = |extra: &[&str]| Command::new(bin).args(["experiment", file, "--runs", runs]).args(extra).current_dir(root()).output().unwrap();
    let tool = |args: &[&str]| {
        let output = Command::new("bash").arg("tools/runs_archive.sh").args(args).current_dir(root()).output().unwrap();
        assert!(output.status.success(), "runs_archive.sh {args:?}: {}", stderr(&output));
        String::from_utf8_lossy(&output.stdout).into_owned()
    };
    // Start the run and stop it with Ctrl-C (to the whole process group, as a terminal does).
    let child = Command::new(bin)
        .args(["experiment", file, "--runs", runs, "--run", "0"])
        .current_dir(root())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .process_group(0)
        .spawn()
        .unwrap();
    let run = Path::new(runs).join("experiments/tiny_long/reader_demos.count_2/seed-0");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while std::fs::read_to_string(run.join("metrics.csv")).map(|m| m.lines().count()).unwrap_or(0) < 5 {
        assert!(std::time::Instant::now() < deadline, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    assert!(Command::new("kill").args(["-s", "INT", "--", &format!("-{}", child.id())]).status().unwrap().success());
    let _ = child.wait_with_output().unwrap();
    // The experiment exits at the signal; its training process finishes the episode, writes its
    // checkpoint and says so in the run's log.
    let log = Path::new(runs).join("experiments/tiny_long/logs/reader_demos.count_2-seed-0.log");
    while !std::fs::read_to_string(&log).unwrap_or_default().contains("stopped after episode") {
        assert!(std::time::Instant::now() < deadline, "the run did not stop: {}", std::fs::read_to_string(&log).unwrap_or_default());
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let listed = String::from_utf8_lossy(&experiment(&["--list"]).stdout).into_owned();
    let episode: u32 =
        listed.split("Interrupted at episode ").nth(1).and_then(|r| r.split('\t').next()).and_then(|n| n.parse().ok()).unwrap_or_else(|| panic!("{listed}"));
    assert!((4..300).contains(&episode), "{listed}");

    let out = tool(&["park", "--runs", runs, "--parked", parked, "--bin", bin, file]);
    assert!(out.contains("parked 1 interrupted runs"), "{out}");
    let parked_run = Path::new(parked).join("tiny_long/reader_demos.count_2/seed-0");
    for kept in ["scenario.toml", "metrics.csv", "checkpoint/state.json", "checkpoint/policy.safetensors", "checkpoint/replay.bin"] {
        assert!(parked_run.join(kept).is_file(), "{kept} parked");
    }
    // A fresh machine: no runs folder. Restored, the run is interrupted where it was, and resumes.
    std::fs::remove_dir_all(runs).unwrap();
    let out = tool(&["restore", "--runs", runs, "--archive", archive, "--parked", parked]);
    assert!(out.contains("1 parked runs"), "{out}");
    let listed = String::from_utf8_lossy(&experiment(&["--list"]).stdout).into_owned();
    assert!(listed.contains(&format!("Interrupted at episode {episode}\t")), "{listed}");
    let resumed = experiment(&["--run", "0"]);
    assert!(resumed.status.success(), "{}", stderr(&resumed));
    assert_eq!(std::fs::read_to_string(run.join("metrics.csv")).unwrap().lines().count(), 301, "the run ends at its budget");

    let out = tool(&["save", "--runs", runs, "--archive", archive, "--parked", parked, "--bin", bin, file]);
    assert!(out.contains("saved 1 finished runs") && out.contains("removed 1 parked"), "{out}");
    assert!(!parked_run.exists(), "the parked copy is gone once the run is archived");
    assert!(Path::new(archive).join("tiny_long/reader_demos.count_2/seed-0/metrics.csv").is_file());
    let _ = std::fs::remove_dir_all(&base);
}
