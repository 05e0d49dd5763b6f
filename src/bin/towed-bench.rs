//! `towed-bench`: speed of the dynamics core on the built-in scenario (the paper's dynamic
//! experiment): ns per node per substep, corrector passes per substep, real-time factor,
//! and the scaling with the number of segments. Run: `cargo run --release --bin towed-bench`
//! (`-- --quick` for a smoke run). Wall times are medians of several runs.

use std::time::Instant;

use towed_system::model::params::KNOT;
use towed_system::model::{Params, Scheme, Simulation};
use towed_system::scenario::ShipMotion;

struct Measure {
    wall: f64,
    substeps: u64,
    passes: u64,
    nodes: usize,
}

fn run_once(p: &Params, duration: f64, comm: f64) -> Measure {
    let motion = ShipMotion::paper(20.0 * KNOT);
    let mut sim = Simulation::new(p.clone(), motion.velocity(0.0)).expect("steady state");
    let steps = (duration / comm).round() as usize;
    let (mut substeps, mut passes) = (0u64, 0u64);
    let start = Instant::now();
    for k in 0..steps {
        let (t0, t1) = (k as f64 * comm, (k + 1) as f64 * comm);
        let r = sim.step(t1 - sim.time(), motion.velocity(t0), motion.velocity(t1)).expect("step");
        substeps += r.substeps as u64;
        passes += r.corrector_passes as u64;
    }
    Measure { wall: start.elapsed().as_secs_f64(), substeps, passes, nodes: p.cable.segments + 1 }
}

fn median(p: &Params, duration: f64, comm: f64, repeats: usize) -> Measure {
    let mut runs: Vec<Measure> = (0..repeats).map(|_| run_once(p, duration, comm)).collect();
    runs.sort_by(|a, b| a.wall.total_cmp(&b.wall));
    runs.swap_remove(repeats / 2)
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (duration, repeats) = if quick { (4.0, 1) } else { (60.0, 5) };
    println!("TowedSystem core benchmark: paper experiment, {duration} s simulated, comm step 0.1 s, median of {repeats}");
    println!("{:<12} {:>9} {:>9} {:>10} {:>14} {:>12} {:>10}", "scheme", "segments", "substep", "substeps", "passes/substep", "ns/node/sub", "x realtime");
    let mut cases: Vec<(Scheme, usize, f64)> = vec![(Scheme::SecondOrder, 80, 0.02), (Scheme::Paper, 80, 0.005), (Scheme::SecondOrder, 80, 0.005)];
    let scaling: &[usize] = if quick { &[20, 40] } else { &[20, 40, 80, 160, 320, 640, 1280] };
    for &n in scaling {
        cases.push((Scheme::SecondOrder, n, 1.0));
    }
    for (scheme, n, max_substep) in cases {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        p.cable.segments = n;
        p.solver.max_substep = max_substep;
        let dur = if n >= 640 && !quick { 10.0 } else { duration };
        let m = median(&p, dur, 0.1, repeats);
        let ns = m.wall * 1e9 / (m.substeps as f64 * m.nodes as f64);
        println!(
            "{:<12} {:>9} {:>9.5} {:>10} {:>14.2} {:>12.1} {:>10.0}",
            format!("{scheme:?}"),
            n,
            dur / m.substeps as f64,
            m.substeps,
            m.passes as f64 / m.substeps as f64,
            ns,
            dur / m.wall
        );
    }
}
