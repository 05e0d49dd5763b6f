use towed_system::model::*;
fn main() {
    for scheme in [Scheme::Paper, Scheme::SecondOrder] {
    for (m, seg, dt) in [(4082.0, 80, 0.005), (4082.0, 80, 0.001), (4082.0, 20, 0.02)] {
        let mut p = Params::default();
        p.solver.scheme = scheme;
        p.cable.segments = seg;
        p.body.mass = m;
        p.solver.max_substep = dt;
        let v = [10.2889, 0.0, 0.0];
        let mut sim = Simulation::new(p, v).unwrap();
        let t00 = sim.state().tension[0];
        let d0 = sim.outputs().body_depth;
        let mut ts = vec![];
        let mut passes = 0;
        let t = std::time::Instant::now();
        for _ in 0..600 {
            match sim.step(0.1, v, v) { Ok(r) => {passes += r.corrector_passes; ts.push(sim.state().tension[0]-t00)}, Err(e) => { println!("{e}"); break; } }
        }
        println!("{scheme:?} m {m} seg {seg} dt {dt}: passes {passes} wall {:?} dT0 {:?} ddepth {:e}", t.elapsed(), ts.iter().step_by(100).map(|x| *x as i64).collect::<Vec<_>>(), sim.outputs().body_depth - d0);
    }}
}
