//! `towed-system`: runs the built-in scenario (steady state, then the paper's dynamic
//! experiment) and writes the time history as CSV. `towed-system --help` lists the options.

#![forbid(unsafe_code)]

use std::io::Write;
use std::process::ExitCode;
use std::time::Instant;

use towed_system::model::params::{FOOT, KNOT};
use towed_system::model::{Params, Scheme, Simulation};
use towed_system::scenario::{run, transfer_function, ShipMotion};

const HELP: &str = "\
towed-system: a ship towing a submerged body on an inextensible cable (Schram & Reyle 1968),
method of characteristics. With no options it runs the built-in scenario: a 400-ft faired
towline at 20 knots, steady state, then the paper's dynamic experiment (tow point oscillating
2.5 ft in X and 10 ft in Y, in phase, period 8 s), and prints the transfer function.

Frame: X towing direction, Y up, Z lateral; SI units in the output.

Options:
  --length M        towline length [m]                  (default 121.92 = 400 ft)
  --segments N      mesh segments                       (default 80)
  --speed KN        tow speed [knots]                   (default 20)
  --period S        period of the tow-point motion [s]  (default 8)
  --ax M            X amplitude of the tow point [m]    (default 0.762)
  --ay M            Y amplitude of the tow point [m]    (default 3.048)
  --az M            Z amplitude of the tow point [m]    (default 0)
  --duration S      simulated time [s]                  (default 120)
  --dt S            output (communication) step [s]     (default 0.05)
  --scheme NAME     second-order | paper                (default second-order)
  --max-substep S   largest substep [s]                 (default 0.02)
  --tolerance E     tolerance of the Newton solve, η = √E (default 1e-7)
  --output PATH     CSV time history                    (default out/default_run.csv)
  -h, --help        this text
";

struct Options {
    params: Params,
    motion: ShipMotion,
    duration: f64,
    dt: f64,
    output: String,
}

fn parse(args: &[String]) -> Result<Option<Options>, String> {
    let mut params = Params::default();
    let mut motion = ShipMotion::paper(20.0 * KNOT);
    let (mut duration, mut dt, mut output) = (120.0, 0.05, "out/default_run.csv".to_string());
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "-h" || a == "--help" {
            return Ok(None);
        }
        let val = it
            .next()
            .ok_or_else(|| format!("option {a} needs a value"))?;
        let num = || {
            val.parse::<f64>()
                .map_err(|_| format!("option {a}: '{val}' is not a number"))
        };
        match a.as_str() {
            "--length" => params.cable.length = num()?,
            "--segments" => {
                params.cable.segments = val
                    .parse()
                    .map_err(|_| format!("option {a}: '{val}' is not a whole number"))?
            }
            "--speed" => motion.speed = num()? * KNOT,
            "--period" => motion.period = num()?,
            "--ax" => motion.amplitude[0] = num()?,
            "--ay" => motion.amplitude[1] = num()?,
            "--az" => motion.amplitude[2] = num()?,
            "--duration" => duration = num()?,
            "--dt" => dt = num()?,
            "--max-substep" => params.solver.max_substep = num()?,
            "--tolerance" => params.solver.tolerance = num()?,
            "--scheme" => {
                params.solver.scheme = match val.as_str() {
                    "second-order" | "2" => Scheme::SecondOrder,
                    "paper" | "1" => Scheme::Paper,
                    _ => return Err(format!("unknown scheme '{val}' (second-order or paper)")),
                }
            }
            "--output" => output = val.clone(),
            _ => return Err(format!("unknown option {a} (see --help)")),
        }
    }
    if !(duration > 0.0 && duration.is_finite() && dt > 0.0 && dt <= duration) {
        return Err("--duration must be positive and --dt in (0, duration]".into());
    }
    if !(motion.period > 0.0 && motion.period.is_finite()) {
        return Err("--period must be positive".into());
    }
    params.validate().map_err(|e| e.to_string())?;
    Ok(Some(Options {
        params,
        motion,
        duration,
        dt,
        output,
    }))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let opts = match parse(&args) {
        Ok(Some(o)) => o,
        Ok(None) => {
            print!("{HELP}");
            return ExitCode::SUCCESS;
        }
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    match main_job(&opts) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}

fn main_job(o: &Options) -> Result<(), Box<dyn std::error::Error>> {
    let p = &o.params;
    let sim = Simulation::new(p.clone(), [o.motion.speed, 0.0, 0.0])?;
    let out = sim.outputs();
    println!(
        "TowedSystem — steady towing ({} m line, {} segments, {:.2} kn, scheme {:?})",
        p.cable.length,
        p.cable.segments,
        o.motion.speed / KNOT,
        p.solver.scheme
    );
    println!("  top tension        {:>12.1} N", out.tow_tension);
    println!(
        "  top angle phi      {:>12.3} deg",
        out.tow_elevation_angle.to_degrees()
    );
    println!(
        "  body depth         {:>12.3} m  ({:.1} ft)",
        out.body_depth,
        out.body_depth / FOOT
    );
    println!(
        "  layback            {:>12.3} m  ({:.1} ft)",
        out.body_layback,
        out.body_layback / FOOT
    );
    println!("  tension at body    {:>12.1} N", out.body_tension);
    println!(
        "  body angle phi     {:>12.3} deg",
        sim.state().phi[0].to_degrees()
    );
    println!(
        "Dynamic run: tow point X {:.3} m, Y {:.3} m, Z {:.3} m, period {} s, {} s simulated, output every {} s",
        o.motion.amplitude[0], o.motion.amplitude[1], o.motion.amplitude[2], o.motion.period, o.duration, o.dt
    );
    let started = Instant::now();
    let mut last_print = 0.0;
    let mut shown = false;
    let samples = run(p, &o.motion, o.duration, o.dt, |f| {
        let el = started.elapsed().as_secs_f64();
        if el > 1.0 && el - last_print > 0.5 {
            last_print = el;
            shown = true;
            eprint!("\r  progress {:5.1} %", 100.0 * f);
            let _ = std::io::stderr().flush();
        }
    })?;
    if shown {
        eprintln!("\r  progress 100.0 %");
    }
    let wall = started.elapsed().as_secs_f64();
    let omega = 2.0 * std::f64::consts::PI / o.motion.period;
    // Skip the start-up transient: fit over the last half of the run (at least 2 periods).
    let from = (o.duration - (0.5 * o.duration).max(2.0 * o.motion.period)).max(0.0);
    let (ship, body, tf) = transfer_function(&samples, omega, from);
    println!(
        "  wall time          {:>12.3} s  ({:.0}x real time)",
        wall,
        o.duration / wall
    );
    println!("  ship amplitude     {:>12.4} m  (resultant)", ship);
    println!(
        "  body amplitude     {:>12.4} m  (resultant, fitted from t = {from} s)",
        body
    );
    println!("  transfer function  {:>12.4}", tf);
    if let Some(dir) = std::path::Path::new(&o.output).parent() {
        if !dir.as_os_str().is_empty() {
            std::fs::create_dir_all(dir)?;
        }
    }
    let mut f = std::io::BufWriter::new(std::fs::File::create(&o.output)?);
    writeln!(f, "time_s,tow_x_m,tow_y_m,tow_z_m,body_x_m,body_y_m,body_z_m,body_vx_mps,body_vy_mps,body_vz_mps,tow_tension_N,body_tension_N,tow_phi_rad")?;
    for s in &samples {
        writeln!(
            f,
            "{},{},{},{},{},{},{},{},{},{},{},{},{}",
            s.t,
            s.tow[0],
            s.tow[1],
            s.tow[2],
            s.body[0],
            s.body[1],
            s.body[2],
            s.body_velocity[0],
            s.body_velocity[1],
            s.body_velocity[2],
            s.tow_tension,
            s.body_tension,
            s.tow_phi
        )?;
    }
    println!("  time history       {}", o.output);
    Ok(())
}
