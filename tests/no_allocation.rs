//! The hot loop allocates nothing: after construction, a step of many substeps makes no heap
//! allocation (counted by a wrapping global allocator), for both schemes. Only the measuring
//! thread's allocations count: the test harness's own threads allocate when they please
//! (which made the count fail now and then). Through the C ABI, an importer's step
//! (fmi2SetReal of the inputs, fmi2DoStep, fmi2GetReal of every output) allocates nothing
//! either.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

mod common;

use towed_system::model::{Params, Scheme, Simulation};
use towed_system::scenario::ShipMotion;

struct Counting;

thread_local! {
    /// Whether this thread's allocations are counted (const-initialised: no allocation).
    static COUNTED: Cell<bool> = const { Cell::new(false) };
    /// This thread's counted allocations (per thread: the tests run side by side).
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    if COUNTED.with(Cell::get) {
        ALLOCATIONS.with(|n| n.set(n.get() + 1));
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
        let before = ALLOCATIONS.with(Cell::get);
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
        let made = ALLOCATIONS.with(Cell::get) - before;
        println!("{scheme:?}: {made} allocations in 49 steps ({substeps} substeps)");
        assert_eq!(made, 0);
    }
}

#[test]
fn c_abi_steps_do_not_allocate() {
    let fmu = common::Fmu::new("no-allocation");
    fmu.init();
    let m = ShipMotion::paper(10.2889);
    let vrs = common::outputs();
    let mut out = vec![0.0; vrs.len()];
    let mut run = |k: usize| {
        let t = k as f64 * 0.1;
        assert_eq!(fmu.set_velocity(m.velocity(t + 0.1)), common::Status::Ok);
        assert_eq!(fmu.step(t, 0.1), common::Status::Ok);
        // SAFETY: a live instance; vrs and out hold vrs.len() elements.
        let s = unsafe { common::fmi2GetReal(fmu.c, vrs.as_ptr(), vrs.len(), out.as_mut_ptr()) };
        assert_eq!(s, common::Status::Ok);
    };
    run(0);
    let before = ALLOCATIONS.with(Cell::get);
    COUNTED.with(|c| c.set(true));
    for k in 1..30 {
        run(k);
    }
    COUNTED.with(|c| c.set(false));
    let made = ALLOCATIONS.with(Cell::get) - before;
    println!(
        "C ABI: {made} allocations in 29 steps ({} outputs read per step)",
        vrs.len()
    );
    assert_eq!(made, 0);
}
