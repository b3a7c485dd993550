//! Accuracy per cost (issue 8, item 4): the same ODE — the plant with the paper's closed-loop
//! `u` held over each 1e-4 s communication step — solved side by side in one run by our
//! integrator at three tolerances, SUNDIALS CVODE (when installed), scipy's Radau (when
//! `HDD_BENCH_PYTHON` names a Python with scipy) and a fixed-step RK4 at its largest stable
//! step. Every solver restarts at each communication point, as an FMU wrapping it must.
//!
//! Error: the final state against our integrator at 1000× tighter tolerances than its
//! tightest setting, per state relative to its typical size (1 m, 5 m/s, 1e-5 m), max over
//! the states. Cost: the best of a few timed runs, per communication step. A bench binary,
//! not criterion: each run is long, and what matters is the ratio between solvers.

use fmu_bench::cvode::{Cvode, CvodeError};
use fmu_bench::results::{duration, write, Point, Row};
use fmu_bench::solvers::{scaled_error, Problem};
use fmu_bench::workload::{quick, Controls};
use hdd_servo_fmu::plant::default_tolerances;
use std::process::Command;
use std::time::Instant;

const H: f64 = 1e-4;
/// Tolerance settings: the plant's default tolerances (rtol 1e-6) scaled by these.
const FACTORS: [f64; 3] = [100.0, 1.0, 0.01];
/// The reference: 1000× tighter than the tightest setting.
const REFERENCE_FACTOR: f64 = 1e-5;

fn rtol(factor: f64) -> f64 {
    default_tolerances().relative * factor
}

/// `f`'s result and its best time over `repetitions` runs, in ns per communication step.
fn timed<T>(repetitions: usize, steps: usize, mut f: impl FnMut() -> T) -> (T, f64) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..repetitions {
        let start = Instant::now();
        last = Some(f());
        best = best.min(start.elapsed().as_secs_f64());
    }
    (last.expect("at least one run"), best * 1e9 / steps as f64)
}

/// scipy's Radau through `scripts/radau.py`; `Err` says why it was skipped.
fn scipy(problem: &Problem<'_>) -> Result<Vec<([f64; 3], f64, f64)>, String> {
    let python = std::env::var_os("HDD_BENCH_PYTHON")
        .ok_or("HDD_BENCH_PYTHON is not set (cargo xtask bench sets it to the test venv)")?;
    let settings: Vec<_> = FACTORS
        .iter()
        .map(|&f| {
            let t = default_tolerances().scaled(f);
            serde_json::json!({"rtol": t.relative, "atol": t.absolute.as_slice()})
        })
        .collect();
    let input = serde_json::json!({
        "params": problem.params,
        "h": problem.h,
        "steps": problem.steps,
        "control_step": problem.controls.step,
        "u": problem.controls.u,
        "settings": settings,
    });
    let dir = fmu_bench::results::out_dir();
    std::fs::create_dir_all(&dir).map_err(|e| e.to_string())?;
    let path = dir.join("radau_problem.json");
    std::fs::write(&path, input.to_string()).map_err(|e| e.to_string())?;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/radau.py");
    let out = Command::new(python)
        .arg(script)
        .arg(&path)
        .output()
        .map_err(|e| format!("cannot run Python: {e}"))?;
    if !out.status.success() {
        return Err(format!(
            "radau.py failed: {}",
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    let results: Vec<serde_json::Value> =
        serde_json::from_slice(&out.stdout).map_err(|e| e.to_string())?;
    results
        .iter()
        .map(|r| {
            let f = |i: usize| r["final"][i].as_f64().ok_or("bad radau output");
            let rtol = r["rtol"].as_f64().ok_or("bad radau output")?;
            let seconds = r["seconds"].as_f64().ok_or("bad radau output")?;
            Ok((
                [f(0)?, f(1)?, f(2)?],
                rtol,
                seconds * 1e9 / problem.steps as f64,
            ))
        })
        .collect::<Result<_, &str>>()
        .map_err(str::to_owned)
}

fn main() {
    let quick = quick();
    let span = if quick { 0.02 } else { 1.0 };
    let repetitions = if quick { 1 } else { 3 };
    let steps = (span / H).round() as usize;
    let controls = Controls::paper(span);
    let problem = Problem::paper(&controls, H, steps);
    let reference = problem.ours(REFERENCE_FACTOR);
    // How far the reference itself is resolved: its distance to a run 10× looser bounds its
    // error. (Tighter still does not help: below rtol 1e-11 the round-off of x += h·k over
    // some 10⁵ internal steps grows instead.)
    let floor = scaled_error(reference, problem.ours(REFERENCE_FACTOR * 10.0));
    let mut points = Vec::new();
    let mut skipped = Vec::new();
    let mut add = |solver: &str, setting: String, state: [f64; 3], ns: f64| {
        points.push(Point {
            solver: solver.to_owned(),
            setting,
            error: scaled_error(state, reference),
            ns_per_step: ns,
        });
    };

    for factor in FACTORS {
        let (state, ns) = timed(repetitions, steps, || problem.ours(factor));
        add(
            "ours (Rosenbrock 2(3))",
            format!("rtol {:.0e}", rtol(factor)),
            state,
            ns,
        );
    }

    // The largest stable RK4 step: the fewest substeps per communication step that do not blow up.
    let stable = (1..=1000).find(|&n| problem.rk4(n).is_some());
    match stable {
        Some(n) => {
            for substeps in [n, 4 * n] {
                let (state, ns) = timed(repetitions, steps, || problem.rk4(substeps));
                let state = state.expect("stable at this step");
                let what = if substeps == n {
                    "largest stable"
                } else {
                    "a 4× smaller"
                };
                add(
                    "RK4, fixed step",
                    format!("dt = {:.2e} s ({what})", H / substeps as f64),
                    state,
                    ns,
                );
            }
        }
        None => skipped.push("RK4: unstable even at 1000 substeps per step".to_owned()),
    }

    match Cvode::load() {
        Ok(cvode) => {
            for factor in FACTORS {
                let (run, ns) = timed(repetitions, steps, || cvode.run(&problem, factor));
                match run {
                    Ok(run) => add(
                        "CVODE (BDF, DQ Jacobian)",
                        format!(
                            "rtol {:.0e}, {:.2} steps/comm. step",
                            rtol(factor),
                            run.internal_steps as f64 / steps as f64
                        ),
                        run.final_state,
                        ns,
                    ),
                    Err(e @ CvodeError::Call { .. }) => skipped.push(format!("CVODE: {e}")),
                    Err(e) => skipped.push(e.to_string()),
                }
            }
        }
        Err(e) => skipped.push(format!("CVODE skipped: {e}")),
    }

    #[cfg(feature = "diffsol")]
    for method in [
        fmu_bench::diffsol_solver::Method::Bdf,
        fmu_bench::diffsol_solver::Method::Esdirk34,
    ] {
        for factor in FACTORS {
            let (run, ns) = timed(repetitions, steps, || {
                fmu_bench::diffsol_solver::run(&problem, method, factor)
            });
            match run {
                Ok((state, internal)) => add(
                    method.name(),
                    format!(
                        "rtol {:.0e}, {:.2} steps/comm. step",
                        rtol(factor),
                        internal as f64 / steps as f64
                    ),
                    state,
                    ns,
                ),
                Err(e) => skipped.push(format!("{}: {e}", method.name())),
            }
        }
    }
    #[cfg(not(feature = "diffsol"))]
    skipped.push("diffsol skipped: built without the `diffsol` feature".to_owned());

    match scipy(&problem) {
        Ok(results) => {
            for (state, rtol, ns) in results {
                add(
                    "scipy Radau (Python)",
                    format!("rtol {rtol:.0e}"),
                    state,
                    ns,
                );
            }
        }
        Err(e) => skipped.push(format!("scipy Radau skipped: {e}")),
    }

    let baseline = points
        .iter()
        .find(|p| p.solver.starts_with("ours") && p.setting == "rtol 1e-6")
        .map(|p| p.ns_per_step)
        .expect("our default setting ran");
    let mut rows: Vec<Row> = points
        .iter()
        .map(|p| Row {
            item: 4,
            case: format!("{}, {}", p.solver, p.setting),
            value: duration(p.ns_per_step),
            note: format!(
                "per comm. step, {:.2}× ours at rtol 1e-6; error {:.1e}",
                p.ns_per_step / baseline,
                p.error
            ),
        })
        .collect();
    rows.push(Row {
        item: 4,
        case: format!("reference: ours at rtol {:.0e}", rtol(REFERENCE_FACTOR)),
        value: "-".into(),
        note: format!(
            "{span} s ({steps} comm. steps); differs from a 10× looser run by {floor:.1e}: \
             errors near that are not resolved"
        ),
    });
    rows.extend(skipped.iter().map(|s| Row {
        item: 4,
        case: "skipped".into(),
        value: "-".into(),
        note: s.clone(),
    }));
    for s in &skipped {
        eprintln!("accuracy: {s}");
    }
    for r in &rows {
        println!("{:<60} {:>10}  {}", r.case, r.value, r.note);
    }
    write("accuracy", &rows);
    write("work_precision", &points);
}
