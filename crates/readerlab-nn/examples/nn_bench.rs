//! Times one learning step of READER's networks (forward and backward of both, sampling,
//! Adam) at the reference sizes, on one thread and with the batch split across more.
//!
//! `cargo run --release -p readerlab-nn --example nn_bench [iters] [max threads]`
//! (defaults: 10 iterations, 1 and 2 threads).
use readerlab_nn::bench::{BenchConfig, run};

fn main() {
    let arg = |i: usize, default: usize| std::env::args().nth(i).and_then(|s| s.parse().ok()).unwrap_or(default);
    let (iters, max_threads) = (arg(1, 10), arg(2, 2).max(1));
    for (t, obs, act) in [(200, 1, 1), (50, 24, 6)] {
        let mut one = None;
        for threads in 1..=max_threads {
            let c = BenchConfig { iters, threads, ..BenchConfig::reader(t, obs, act) };
            let r = run(c);
            let base = *one.get_or_insert(r.total_ms);
            println!("{r}");
            if threads > 1 {
                println!("  {threads} threads vs 1: {:.2}x (median {:.2} ms vs {:.2} ms)", base / r.total_ms, r.total_ms, base);
            }
        }
    }
}
