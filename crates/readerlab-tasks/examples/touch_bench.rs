//! SequentialTouch control steps per second on one core, measured as `readerlab bench tasks`
//! does (the allocation-free API, pre-drawn actions in [-1, 1], resets at episode ends), and the
//! allocations per control step. Without the CLI's Rerun dependency tree, so it builds quickly:
//!
//! ```text
//! cargo run --release -p readerlab-tasks --example touch_bench -- [seconds]
//! ```

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Instant;

use readerlab_scenario::SequentialTouchConfig;
use readerlab_tasks::Task;
use readerlab_tasks::sequential_touch::{OBSERVATION_SIZE, SequentialTouch};

struct Counting;
static COUNTING: AtomicBool = AtomicBool::new(false);
static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        if COUNTING.load(Ordering::Relaxed) {
            ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}
#[global_allocator]
static GLOBAL: Counting = Counting;

fn main() {
    let seconds: f64 = std::env::args().nth(1).map(|s| s.parse().expect("seconds")).unwrap_or(3.0);
    let mut task = SequentialTouch::new(SequentialTouchConfig::default()).expect("the default task");
    let dim = 6;
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let actions: Vec<f32> = (0..4096 * dim)
        .map(|_| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        })
        .collect();
    let mut observation = vec![0.0f32; OBSERVATION_SIZE];

    // Allocations per control step, resets excluded.
    task.reset_into(Some(0), &mut observation);
    let (mut steps, mut allocations) = (0u64, 0u64);
    for action in actions.chunks_exact(dim).take(500) {
        ALLOCATIONS.store(0, Ordering::Relaxed);
        COUNTING.store(true, Ordering::Relaxed);
        let outcome = task.step_into(action, &mut observation).expect("a valid action");
        COUNTING.store(false, Ordering::Relaxed);
        allocations += ALLOCATIONS.load(Ordering::Relaxed);
        steps += 1;
        if outcome.done() {
            task.reset_into(None, &mut observation);
        }
    }
    println!("allocations per control step: {:.1} (over {steps} steps)", allocations as f64 / steps as f64);

    // Steps per second, resets included (as `readerlab bench tasks`).
    task.reset_into(Some(0), &mut observation);
    if let Ok(n) = std::env::var("TOUCH_BENCH_STEPS") {
        // A fixed amount of work (for instruction counts): this many steps.
        let n: usize = n.parse().expect("a step count");
        let start = Instant::now();
        for action in actions.chunks_exact(dim).cycle().take(n) {
            let outcome = task.step_into(action, &mut observation).expect("a valid action");
            if outcome.done() {
                task.reset_into(None, &mut observation);
            }
        }
        let rate = n as f64 / start.elapsed().as_secs_f64();
        println!("sequential-touch {rate:.0} control steps/s over {n} steps");
        return;
    }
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
            let rate = steps as f64 / elapsed;
            println!("sequential-touch {rate:.0} control steps/s (50-step episode {:.2} ms)", 50.0 / rate * 1e3);
            return;
        }
    }
}
