use readerlab_sim::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicU64, Ordering};
static N: AtomicU64 = AtomicU64::new(0);
struct C;
unsafe impl GlobalAlloc for C {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 { N.fetch_add(1, Ordering::Relaxed); unsafe { System.alloc(l) } }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) { unsafe { System.dealloc(p, l) } }
}
#[global_allocator]
static G: C = C;
fn main() {
    let mut cfg = SimConfig::default();
    cfg.self_collision = std::env::var("SC").is_err();
    let mut w = ArmWorld::new(ArmModel::bundled(), cfg).unwrap();
    w.reset(&[0.0; 6], &[[10.0, 0.0, 0.0]; 3]).unwrap();
    w.set_goals(&[-0.5, -0.3, 0.5, 0.5, 0.3, -0.5]);
    for _ in 0..10 { w.substep(); }
    println!("contacts at start: {:?}", w.link_contacts());
    let a = N.load(Ordering::Relaxed);
    for _ in 0..10 { w.substep(); }
    let b = N.load(Ordering::Relaxed);
    for _ in 0..10 { let _ = w.touching(); }
    let c = N.load(Ordering::Relaxed);
    println!("substep allocs per call: {}, touching allocs per call: {}", (b - a) / 10, (c - b) / 10);
}
