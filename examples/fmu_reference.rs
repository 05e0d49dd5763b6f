//! Reference run of the core library (no FMI) for comparisons with the packaged FMU.
//!
//! ```sh
//! cargo run --release --example fmu_reference -- STEPS.csv [--scheme 1|2] [--segments N] > out.csv
//! ```
//!
//! `STEPS.csv` has a header line and one row per communication step:
//! `t,h,v0x,v0y,v0z,v1x,v1y,v1z` — the communication point and step size [s] as the importer
//! passes them (the step taken is [`communication_step`], as in the FMU), and the tow-point
//! velocity [m/s] at the start and at the end of the step. Without input derivatives the FMU
//! ramps from the simulation's tow-point velocity at the end of the last step to the newly set
//! input: a start velocity of `NaN` asks for exactly that (the end velocity of the last
//! substep, v0 + 1·(v1 − v0), can differ from v1 in the last bit). The steady state is
//! computed for the first row's start velocity with the built-in parameters (optionally
//! another scheme or mesh), starting at t = 0.
//!
//! Prints CSV to stdout: a header with the FMU's variable names, then one row at t = 0 and
//! one after each step, every number in Rust's shortest round-trip form. The columns are
//! mapped from [`Outputs`] here by hand, independently of the FMI layer's table.

use std::process::ExitCode;

use towed_system::model::{communication_step, Outputs, Params, Scheme, Simulation};

fn columns() -> Vec<String> {
    let mut c: Vec<String> = ["time", "towPoint.tension"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    for group in ["towPoint.force", "towPoint.position"] {
        for a in ["x", "y", "z"] {
            c.push(format!("{group}.{a}"));
        }
    }
    c.push("towPoint.elevationAngle".into());
    c.push("towPoint.lateralAngle".into());
    for group in ["body.position", "body.velocity"] {
        for a in ["x", "y", "z"] {
            c.push(format!("{group}.{a}"));
        }
    }
    for s in ["body.depth", "body.layback", "body.tension"] {
        c.push(s.into());
    }
    for k in 0..towed_system::model::STATIONS {
        for a in ["x", "y", "z"] {
            c.push(format!("cable.station[{k}].{a}"));
        }
    }
    c.push("solver.substeps".into());
    c
}

fn row(o: &Outputs) -> Vec<f64> {
    let mut r = vec![o.time, o.tow_tension];
    r.extend(o.tow_force);
    r.extend(o.tow_position);
    r.push(o.tow_elevation_angle);
    r.push(o.tow_lateral_angle);
    r.extend(o.body_position);
    r.extend(o.body_velocity);
    r.extend([o.body_depth, o.body_layback, o.body_tension]);
    for s in &o.stations {
        r.extend(s);
    }
    r.push(o.substeps as f64);
    r
}

fn print(values: &[f64]) {
    let s: Vec<String> = values.iter().map(|x| format!("{x:?}")).collect();
    println!("{}", s.join(","));
}

fn run() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut params = Params::default();
    let mut file = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--scheme" => {
                let code: i32 = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or("--scheme needs 1 or 2")?;
                params.solver.scheme = Scheme::from_code(code).ok_or("--scheme needs 1 or 2")?;
            }
            "--segments" => {
                params.cable.segments = it
                    .next()
                    .and_then(|s| s.parse().ok())
                    .ok_or("--segments needs N")?
            }
            _ if file.is_none() => file = Some(a.clone()),
            _ => return Err(format!("unexpected argument {a}")),
        }
    }
    let file = file.ok_or("usage: fmu_reference STEPS.csv [--scheme 1|2] [--segments N]")?;
    let text = std::fs::read_to_string(&file).map_err(|e| format!("{file}: {e}"))?;
    let mut steps = Vec::new();
    for (i, line) in text.lines().enumerate().skip(1) {
        let v: Vec<f64> = line
            .split(',')
            .map(|s| s.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|e| format!("{file}:{}: {e}", i + 1))?;
        if v.len() != 8 {
            return Err(format!("{file}:{}: expected 8 numbers", i + 1));
        }
        steps.push(v);
    }
    let first = steps.first().ok_or("no steps")?;
    if first[2].is_nan() {
        return Err("the first row needs a start velocity (the steady state's)".into());
    }
    let mut sim =
        Simulation::new(params, [first[2], first[3], first[4]]).map_err(|e| e.to_string())?;
    println!("{}", columns().join(","));
    print(&row(&sim.outputs()));
    for s in &steps {
        let h = communication_step(sim.time(), s[0], s[1]);
        let v0 = if s[2].is_nan() {
            sim.state().tow_velocity
        } else {
            [s[2], s[3], s[4]]
        };
        sim.step(h, v0, [s[5], s[6], s[7]])
            .map_err(|e| e.to_string())?;
        print(&row(&sim.outputs()));
    }
    Ok(())
}

fn main() -> ExitCode {
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("fmu_reference: {e}");
            ExitCode::FAILURE
        }
    }
}
