//! [`Policy::step`] allocates nothing once its [`PolicyState`] exists (its own binary: a
//! counting global allocator). Counts are per thread: the test harness's own thread allocates
//! while the test runs (a loaded machine once put 4 of its allocations inside the window).

use rand::SeedableRng;
use readerlab_nn::{NetConfig, Policy};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
thread_local! {
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: forwards to the system allocator.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn step_allocates_nothing() {
    for (od, ad, n) in [(1, 1, 1), (24, 6, 8)] {
        let cfg = NetConfig::new(od, ad);
        let pi = Policy::<f32>::new(cfg, &mut rand_chacha::ChaCha8Rng::seed_from_u64(3));
        let mut state = pi.new_state(n);
        let obs = vec![0.25f32; n * od];
        let mut mu = vec![0.0f32; n * ad];
        let before = ALLOCS.with(Cell::get);
        for s in 0..50 {
            if s % 7 == 3 {
                state.reset(s % n);
            }
            pi.step(&mut state, &obs, &mut mu);
        }
        let after = ALLOCS.with(Cell::get);
        assert_eq!(after - before, 0, "obs {od}, act {ad}, {n} envs");
        assert!(mu.iter().all(|v| v.is_finite()));
    }
}
