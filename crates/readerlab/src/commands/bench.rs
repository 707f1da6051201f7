//! `readerlab bench`: measured performance, in release builds, on one core.

use std::time::Instant;

use readerlab_scenario::TaskConfig;

use crate::{CommandResult, failure::Failure};

/// Time readerlab's hot paths. `tasks`: environment steps per second for every task.
#[derive(clap::Args)]
pub struct Args {
    /// What to time.
    #[arg(value_enum)]
    what: What,
    /// Seconds to spend on each measurement.
    #[arg(long, default_value_t = 2.0)]
    seconds: f64,
    /// Print one JSON object per measurement instead of text.
    #[arg(long)]
    json: bool,
    /// learner: episode length T (the sizes default to both of the paper's: T=200 obs 1 act 1, T=50 obs 24 act 6).
    #[arg(long)]
    t: Option<usize>,
    /// learner: observation size.
    #[arg(long, default_value_t = 1)]
    obs: usize,
    /// learner: action size.
    #[arg(long, default_value_t = 1)]
    act: usize,
    /// learner: threads for the learning step.
    #[arg(long, default_value_t = 1)]
    threads: usize,
    /// learner: timed learning steps (after 3 warm-up steps).
    #[arg(long, default_value_t = 20)]
    steps: usize,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum What {
    /// Environment steps per second for each task (random actions, resets included).
    Tasks,
    /// Milliseconds per READER learning step at the paper's sizes (batch 32, n = 16, widths 64).
    Learner,
}

pub fn run(args: Args) -> CommandResult {
    if cfg!(debug_assertions) {
        eprintln!("warning: this is a debug build; time a release build (cargo run --release)");
    }
    match args.what {
        What::Learner => {
            let sizes = match args.t {
                Some(t) => vec![(t, args.obs, args.act)],
                None => vec![(200, 1, 1), (50, 24, 6)],
            };
            for (t, obs, act) in sizes {
                let (median, min) = readerlab_learn::bench::bench_learning_step(t, obs, act, args.threads.max(1), args.steps.max(1));
                if args.json {
                    println!("{}", serde_json::json!({"bench": "learner", "T": t, "obs": obs, "act": act, "threads": args.threads, "median_ms": median, "min_ms": min}));
                } else {
                    println!("readerlab T={t} obs={obs} act={act} batch=32 threads={}: median {median:.1} ms per learning step (min {min:.1})", args.threads);
                }
            }
        }
        What::Tasks => {
            for &(kind, _) in readerlab_tasks::TASK_KINDS {
                let config = TaskConfig::default_for(kind).ok_or_else(|| Failure::internal(format!("no default for {kind}")))?;
                let rate = steps_per_second(&config, args.seconds)?;
                let limit = config_time_limit(&config)?;
                // One episode of `time_limit` steps, in milliseconds, at this rate (resets included).
                let episode_ms = limit as f64 / rate * 1e3;
                if args.json {
                    println!("{}", serde_json::json!({"bench": "tasks", "task": kind, "steps_per_second": rate, "episode_ms": episode_ms, "time_limit": limit}));
                } else if rate >= 1e5 {
                    println!("{kind:<28} {:>8.2} M steps/s", rate / 1e6);
                } else {
                    println!("{kind:<28} {:>8.0}   steps/s  ({limit}-step episode {episode_ms:.2} ms)", rate);
                }
            }
        }
    }
    Ok(())
}

/// Steps per second through the allocation-free API with pre-drawn actions in [-1, 1], resetting
/// at episode ends, over at least `seconds`.
fn steps_per_second(config: &TaskConfig, seconds: f64) -> Result<f64, Failure> {
    let mut task = readerlab_tasks::build(config).map_err(|e| Failure::internal(format!("{}: {e}", config.kind())))?;
    let spec = task.spec().clone();
    let dim = spec.action.size();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let actions: Vec<f32> = (0..4096 * dim)
        .map(|_| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        })
        .collect();
    let mut observation = vec![0.0f32; spec.observation.size()];
    task.reset_into(Some(0), &mut observation);
    let mut steps = 0u64;
    let start = Instant::now();
    loop {
        for action in actions.chunks_exact(dim) {
            let outcome = task.step_into(action, &mut observation).expect("a valid action");
            if outcome.done() {
                task.reset_into(None, &mut observation);
            }
        }
        steps += (actions.len() / dim) as u64;
        let elapsed = start.elapsed().as_secs_f64();
        if elapsed >= seconds {
            std::hint::black_box(&observation);
            return Ok(steps as f64 / elapsed);
        }
    }
}

fn config_time_limit(config: &TaskConfig) -> Result<u32, Failure> {
    let task = readerlab_tasks::build(config).map_err(|e| Failure::internal(format!("{}: {e}", config.kind())))?;
    Ok(task.spec().time_limit)
}
