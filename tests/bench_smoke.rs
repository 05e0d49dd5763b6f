//! The benchmark command keeps working: `towed-bench --quick` runs and prints every section
//! with finite, positive numbers (no timing is asserted: these machines are shared).

use std::process::Command;

use towed_system::model::simd::{Simd, SimdPath};

/// Runs `towed-bench ARGS`, which must succeed, and returns what it printed.
fn bench(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_towed-bench"))
        .args(args)
        .output()
        .expect("run towed-bench");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

#[test]
fn benchmark_quick_mode_prints_all_sections() {
    let text = bench(&["--quick"]);
    println!("{text}");
    let rows: Vec<&str> = text
        .lines()
        .filter(|l| l.starts_with("SecondOrder") || l.starts_with("Paper"))
        .collect();
    assert!(rows.len() >= 8, "{text}");
    assert!(rows.iter().any(|r| r.contains(" 3-D ")), "{text}");
    // The SIMD path's row pair: the default rows on the detected path and on the baseline.
    let simd = Simd::detect().path();
    let baseline_rows = rows.iter().filter(|r| r.contains(" Baseline ")).count();
    if simd == SimdPath::Baseline {
        assert_eq!(baseline_rows, rows.len(), "{text}");
    } else {
        assert_eq!(baseline_rows, 4, "{text}");
        assert_eq!(
            rows.len() - baseline_rows,
            rows.iter()
                .filter(|r| r.contains(&format!(" {simd:?} ")))
                .count(),
            "{text}"
        );
    }
    for row in rows {
        let motion = row.split_whitespace().nth(1);
        assert!(matches!(motion, Some("2-D" | "3-D")), "{row}");
        let path = row.split_whitespace().nth(2);
        assert!(matches!(path, Some("Baseline" | "Avx2")), "{row}");
        let nums: Vec<f64> = row
            .split_whitespace()
            .skip(3)
            .map(|x| x.parse::<f64>().expect(row))
            .collect();
        assert_eq!(nums.len(), 7, "{row}");
        assert!(nums.iter().all(|x| x.is_finite() && *x > 0.0), "{row}");
    }
    assert_eq!(text.matches("x real time").count(), 2, "{text}");
    assert!(text.contains("bytes per node"), "{text}");
}

#[test]
fn profile_mode_runs_one_case_and_refuses_bad_arguments() {
    for scheme in ["second-order", "paper"] {
        let text = bench(&["--profile", scheme, "0.1", "1"]);
        assert!(
            text.starts_with(scheme)
                && text.contains("substeps")
                && text.contains("ns per node per substep"),
            "{text}"
        );
    }
    for (args, path) in [
        (&["3d"][..], Simd::detect().path()),
        (&["3d", "baseline"], SimdPath::Baseline),
        (&["baseline"], SimdPath::Baseline),
    ] {
        let text = bench(&[&["--profile", "second-order", "0.1", "1"][..], args].concat());
        assert!(
            text.contains(&format!(
                "({path:?} SIMD path, 80 segments, solver.maxSubstep 0.02 s)"
            )),
            "{text}"
        );
    }
    // A short line of the work-precision table, its substep set by the Courant number.
    let text = bench(&[
        "--profile",
        "second-order",
        "0.1",
        "1",
        "segments=10",
        "max-substep=1",
    ]);
    assert!(
        text.contains("10 segments, solver.maxSubstep 1 s)"),
        "{text}"
    );
    for bad in [
        &["--profile"][..],
        &["--profile", "rk4", "0.1", "1"],
        &["--profile", "paper", "x", "1"],
        &["--profile", "paper", "0.1", "1", "4d"],
        &["--profile", "paper", "0.1", "1", "segments=1"],
        &["--profile", "paper", "0.1", "1", "segments=2.5"],
        &["--profile", "paper", "0.1", "1", "max-substep=0"],
        &["--profile", "paper", "0.1", "1", "segments"],
    ] {
        refuses(bad);
    }
}

/// `towed-bench ARGS` must exit with status 2 and print its usage.
fn refuses(bad: &[&str]) {
    let out = Command::new(env!("CARGO_BIN_EXE_towed-bench"))
        .args(bad)
        .output()
        .expect("run towed-bench");
    assert_eq!(out.status.code(), Some(2), "{bad:?}");
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("usage"),
        "{bad:?}"
    );
}

#[test]
fn profile_fmu_mode_runs_through_the_c_abi_and_refuses_bad_arguments() {
    for (args, steps, mesh) in [
        (&["0.1", "1"][..], "10 steps of 0.1 s", "(None)"),
        (
            &["0.05", "1", "6", "1.0"],
            "20 steps of 0.05 s",
            "(Some((6, 1.0)))",
        ),
    ] {
        let text = bench(&[&["--profile-fmu"][..], args].concat());
        let us: f64 = text
            .split(": ")
            .nth(1)
            .and_then(|t| t.split_whitespace().next())
            .and_then(|x| x.parse().ok())
            .expect(&text);
        assert!(
            text.starts_with(steps) && text.contains(mesh) && us.is_finite() && us > 0.0,
            "{text}"
        );
    }
    for bad in [
        &["--profile-fmu"][..],
        &["--profile-fmu", "0.1"],
        &["--profile-fmu", "0.1", "1", "6"],
        &["--profile-fmu", "x", "1"],
    ] {
        refuses(bad);
    }
}
