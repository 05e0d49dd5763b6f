//! The hot loop allocates nothing: after construction, a step of many substeps makes no heap
//! allocation (counted by a wrapping global allocator), for both schemes. Only the measuring
//! thread's allocations count: the test harness's own threads allocate when they please
//! (which made the count fail now and then).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

use towed_system::model::{Params, Scheme, Simulation};
use towed_system::scenario::ShipMotion;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    /// Whether this thread's allocations are counted (const-initialised: no allocation).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
}

fn count() {
    if COUNTED.with(Cell::get) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards to the system allocator unchanged; only counts the calls.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn steps_do_not_allocate() {
    for scheme in [Scheme::SecondOrder, Scheme::Paper] {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        let m = ShipMotion::paper(10.2889);
        let mut sim = Simulation::new(p, m.velocity(0.0)).unwrap();
        sim.step(0.1, m.velocity(0.0), m.velocity(0.1)).unwrap();
        let before = ALLOCATIONS.load(Ordering::Relaxed);
        let mut substeps = 0;
        COUNTED.with(|c| c.set(true));
        for k in 1..50 {
            let t = k as f64 * 0.1;
            substeps += sim
                .step(0.1, m.velocity(t), m.velocity(t + 0.1))
                .unwrap()
                .substeps;
        }
        COUNTED.with(|c| c.set(false));
        let made = ALLOCATIONS.load(Ordering::Relaxed) - before;
        println!("{scheme:?}: {made} allocations in 49 steps ({substeps} substeps)");
        assert_eq!(made, 0);
    }
}
