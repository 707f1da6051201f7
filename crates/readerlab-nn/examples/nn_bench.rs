//! Times one forward + backward of READER's networks at the reference sizes.
//!
//! `cargo run --release -p readerlab-nn --example nn_bench [iters] [2]` (2: also with two threads)
use readerlab_nn::bench::{BenchConfig, run};

fn main() {
    let iters = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(10);
    let threads: Vec<usize> = match std::env::args().nth(2).as_deref() {
        Some("2") => vec![1, 2],
        _ => vec![1],
    };
    for (t, obs, act) in [(200, 1, 1), (50, 24, 6)] {
        for &th in &threads {
            let c = BenchConfig {
                iters,
                threads: th,
                ..BenchConfig::reader(t, obs, act)
            };
            println!("{}", run(c));
        }
    }
}
