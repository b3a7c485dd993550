//! Numerics under abuse through the C functions: huge inputs and disturbances, tiny and
//! huge communication steps, a late start time, parameters at the edges of their valid
//! ranges. Each case either returns fmi2OK with a result that agrees with a run at 1000×
//! tighter tolerances, or fmi2Error with a log line saying why and `fmi2LastSuccessfulTime`
//! at the last good communication point — never NaN with fmi2OK, and never a hang.

#![cfg(not(all(target_arch = "aarch64", target_vendor = "apple")))]

mod common;

use common::{set_plant_params, vr_named, Fmu};
use hdd_servo_fmu::fmi::exports::fmi2GetRealStatus;
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::pid::PidFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::plant::{default_tolerances, Plant, PlantParams, PlantState};
use std::time::{Duration, Instant};

/// One abuse case: parameters, start time, then `(h, u, d_ext)` held over each step.
struct Case {
    name: &'static str,
    params: PlantParams,
    start: f64,
    steps: Vec<(f64, f64, f64)>,
}

/// What a case did.
#[derive(Debug, PartialEq)]
enum Outcome {
    /// Every step OK and within tolerance of the tighter run.
    Correct,
    /// A step failed with fmi2Error, explained in the log.
    Refused(String),
}

fn vr(name: &str) -> u32 {
    vr_named::<PlantFmu>(name)
}

/// Longest a single fmi2DoStep may take: the integrator's 5 s budget plus one check interval.
const HANG: Duration = Duration::from_secs(30);

fn last_successful_time(fmu: &Fmu) -> f64 {
    let mut t = f64::NAN;
    // SAFETY: a live instance and a writable slot.
    let status = unsafe { fmi2GetRealStatus(fmu.c, fmi2LastSuccessfulTime, &mut t) };
    assert_eq!(status, fmi2OK, "{:?}", fmu.log.last());
    t
}

fn run(case: &Case) -> Outcome {
    let p = case.params;
    let fmu = Fmu::product::<PlantFmu>(case.name);
    set_plant_params(&fmu, &p);
    let fmu = fmu.initialized(case.start, None);
    let mut reference =
        Plant::with_tolerances(p, PlantState::default(), default_tolerances().scaled(1e-3))
            .unwrap();
    let mut t = case.start;
    for &(h, u, d) in &case.steps {
        assert_eq!(fmu.set_reals(&[vr("u"), vr("d_ext")], &[u, d]), fmi2OK);
        let started = Instant::now();
        let status = fmu.step(t, h);
        let took = started.elapsed();
        assert!(took < HANG, "{}: one step took {took:?}", case.name);
        if status != fmi2OK {
            assert_eq!(status, fmi2Error, "{}", case.name);
            let entry = fmu.log.last().expect("a refused step is logged");
            assert!(
                entry.message.starts_with("fmi2DoStep: ") && entry.message.len() > 20,
                "{}: {entry:?}",
                case.name
            );
            assert_eq!(
                last_successful_time(&fmu),
                t,
                "{}: last successful time",
                case.name
            );
            return Outcome::Refused(entry.message);
        }
        let got = fmu.reals(&[vr("x"), vr("v"), vr("z"), vr("friction")]);
        assert!(
            got.iter().all(|v| v.is_finite()),
            "{}: fmi2OK with {got:?}",
            case.name
        );
        // The tighter run is the oracle; it may itself give up where the FMU did not.
        if reference.advance(t, h, u, d).is_ok() {
            let s = reference.state();
            let tol = default_tolerances();
            for (i, (what, g, e)) in [
                ("x", got[0], s.position),
                ("v", got[1], s.velocity),
                ("z", got[2], s.bristle_deflection),
            ]
            .into_iter()
            .enumerate()
            {
                // The error control bounds each internal step's local error by
                // atol + rtol·|y|; a handful of communication steps stays within 50 of those.
                let allowed = 50.0 * (tol.absolute[i] + tol.relative * e.abs());
                assert!(
                    (g - e).abs() <= allowed,
                    "{}: {what} = {g} against the tighter run's {e} at t = {}",
                    case.name,
                    t + h
                );
            }
        }
        t += h;
        assert_eq!(last_successful_time(&fmu).to_bits(), t.to_bits());
    }
    Outcome::Correct
}

fn paper() -> PlantParams {
    PlantParams::default()
}

fn steps(n: usize, h: f64, u: f64, d: f64) -> Vec<(f64, f64, f64)> {
    vec![(h, u, d); n]
}

#[test]
fn huge_control_forces_integrate_correctly() {
    for u in [1e12, -1e12] {
        let case = Case {
            name: "u = ±1e12",
            params: paper(),
            start: 0.0,
            steps: steps(10, 1e-3, u, 0.0),
        };
        assert_eq!(run(&case), Outcome::Correct, "u = {u}");
    }
}

#[test]
fn an_astronomic_disturbance_is_integrated_or_refused_with_a_reason() {
    let case = Case {
        name: "d_ext = 1e300",
        params: paper(),
        start: 0.0,
        steps: steps(3, 1e-3, 0.0, 1e300),
    };
    match run(&case) {
        Outcome::Correct => {}
        Outcome::Refused(message) => assert!(message.contains("integrator"), "{message}"),
    }
}

#[test]
fn picosecond_and_hundred_second_steps() {
    let tiny = Case {
        name: "h = 1e-12",
        params: paper(),
        start: 0.0,
        steps: steps(100, 1e-12, 1.0, 0.0),
    };
    assert_eq!(run(&tiny), Outcome::Correct);
    let huge = Case {
        name: "h = 100 s",
        params: paper(),
        start: 0.0,
        steps: steps(1, 100.0, 0.5, 0.0),
    };
    match run(&huge) {
        Outcome::Correct => {}
        Outcome::Refused(message) => assert!(message.contains("integrator"), "{message}"),
    }
}

#[test]
fn a_start_at_a_billion_seconds() {
    let case = Case {
        name: "t0 = 1e9",
        params: paper(),
        start: 1e9,
        steps: steps(20, 1e-3, 2.0, 0.0),
    };
    match run(&case) {
        Outcome::Correct => {}
        // 1e9 s leaves about 1.2e-7 s of time resolution: a step-size underflow is honest.
        Outcome::Refused(message) => assert!(message.contains("underflow"), "{message}"),
    }
    // A step below the time resolution there changes nothing and is not an error.
    let below = Case {
        name: "t0 = 1e9, h = 1e-12",
        params: paper(),
        start: 1e9,
        steps: steps(3, 1e-12, 2.0, 0.0),
    };
    assert_eq!(run(&below), Outcome::Correct);
}

#[test]
fn parameters_at_the_edges_of_their_valid_ranges() {
    let p = paper();
    let edges = [
        (
            "fs = fc",
            PlantParams {
                stiction: p.coulomb,
                ..p
            },
        ),
        (
            "sigma1 = sigma2 = 0",
            PlantParams {
                sigma1: 0.0,
                sigma2: 0.0,
                ..p
            },
        ),
        ("kappa large", PlantParams { kappa: 1e3, ..p }),
        (
            "vs tiny",
            PlantParams {
                stribeck_velocity: 1e-12,
                ..p
            },
        ),
        (
            "vs huge",
            PlantParams {
                stribeck_velocity: 1e6,
                ..p
            },
        ),
        ("m tiny", PlantParams { mass: 1e-9, ..p }),
        ("m huge", PlantParams { mass: 1e12, ..p }),
        ("sigma0 huge", PlantParams { sigma0: 1e12, ..p }),
        ("sigma0 tiny", PlantParams { sigma0: 1e-6, ..p }),
        (
            "fc tiny",
            PlantParams {
                coulomb: 1e-12,
                stiction: 1e-12,
                ..p
            },
        ),
        (
            "d_omega huge",
            PlantParams {
                disturbance_omega: 1e6,
                ..p
            },
        ),
    ];
    // The absurd edges overflow the first step: refused where they are set.
    for (name, vr, value) in [("m", 6, 1e-300), ("sigma0", 7, 1e300)] {
        let fmu = Fmu::product::<PlantFmu>(name);
        assert_eq!(fmu.set_real(vr, value), fmi2Error, "{name} = {value}");
        assert!(
            fmu.logged_error("fmi2SetReal", "magnitude"),
            "{:?}",
            fmu.log.last()
        );
    }
    let mut refused = Vec::new();
    for (name, params) in edges {
        let case = Case {
            name,
            params,
            start: 0.0,
            steps: steps(10, 1e-3, 1.0, 0.0),
        };
        if let Outcome::Refused(message) = run(&case) {
            refused.push(format!("{name}: {message}"));
        }
    }
    // The physically meaningful edges must integrate; only the absurd ones may be refused.
    assert!(refused.is_empty(), "refused: {refused:#?}");
    eprintln!("refused edges: {refused:#?}");
}

#[test]
fn controllers_fed_absurd_measurements_never_return_nan_with_ok() {
    fn check<M: hdd_servo_fmu::fmi::model::Model>(outputs: &[&str]) {
        for x in [1e12, -1e12, 1e300, f64::MIN_POSITIVE / 4.0] {
            let fmu = Fmu::product::<M>("absurd").initialized(0.0, None);
            let inputs = [vr_named::<M>("x"), vr_named::<M>("v")];
            let outs: Vec<u32> = outputs.iter().map(|n| vr_named::<M>(n)).collect();
            let mut t = 0.0;
            for _ in 0..10 {
                assert_eq!(fmu.set_reals(&inputs, &[x, -x]), fmi2OK);
                let status = fmu.step(t, 1e-3);
                if status != fmi2OK {
                    // A result that would not be finite is discarded, the instance left at t.
                    assert_eq!(status, fmi2Discard, "{:?}", fmu.log.last());
                    assert!(
                        fmu.log
                            .last()
                            .is_some_and(|e| e.message.starts_with("fmi2DoStep: the step")),
                        "{:?}",
                        fmu.log.last()
                    );
                    break;
                }
                let values = fmu.reals(&outs);
                assert!(values.iter().all(|v| v.is_finite()), "x = {x}: {values:?}");
                t += 1e-3;
            }
        }
    }
    check::<AdaptiveFmu>(&["u", "e", "r", "W_norm", "sigma_hat", "m_hat", "phi_hat"]);
    check::<PidFmu>(&["u", "e"]);
}
