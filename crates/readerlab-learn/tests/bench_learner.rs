//! Timing of the learning step on one and two threads (ignored by default; run with
//! `cargo test --release -p readerlab-learn --test bench_learner -- --ignored --nocapture`).
//! `READERLAB_BENCH_STEPS` sets the timed steps (default 20).

use readerlab_learn::bench::bench_learning_step;

#[test]
#[ignore = "timing; run in release with --ignored --nocapture"]
fn learning_step_one_and_two_threads() {
    let steps = std::env::var("READERLAB_BENCH_STEPS").ok().and_then(|s| s.parse().ok()).unwrap_or(20);
    for (t, obs, act) in [(200, 1, 1), (50, 24, 6)] {
        let (one, one_min) = bench_learning_step(t, obs, act, 1, steps);
        let (two, two_min) = bench_learning_step(t, obs, act, 2, steps);
        eprintln!(
            "learning step T={t} obs={obs} act={act}: 1 thread median {one:.2} ms (min {one_min:.2}), 2 threads median {two:.2} ms (min {two_min:.2}); speed-up {:.2}x median, {:.2}x min",
            one / two,
            one_min / two_min
        );
    }
}
