use towed_system::model::*;
fn main() {
    let scheme = if std::env::args().nth(1).as_deref() == Some("paper") { Scheme::Paper } else { Scheme::SecondOrder };
    let mut p = Params::default();
    p.solver.scheme = scheme;
    p.solver.max_substep = 0.005;
    let v = [10.2889, 0.0, 0.0];
    let mut sim = Simulation::new(p, v).unwrap();
    for _ in 0..20 { sim.step(0.005, v, v).unwrap(); }
    eprintln!("----");
    let v2 = [10.5, 0.3, 0.0];
    sim.step(0.005, v2, v2).unwrap();
}
