//! Target `plant_numerics`: random valid parameter sets, initial states and step sequences
//! through `Plant::advance` and, alongside, through the plant FMU's C functions.
//!
//! Invariants: a valid parameter set is accepted by both; every step either succeeds with a
//! finite state or fails with an error; the FMU returns the same outcome as the plain-Rust
//! plant with bit-identical outputs (they run the same code, so any difference is a bug in the
//! FMI layer's plumbing); an OK step never yields NaN or Inf; a failed step puts the FMU in
//! Error with a log line.

use crate::assert_no_panic;
use crate::common::{set_plant_params, Fmu};
use arbitrary::Arbitrary;
use hdd_servo_fmu::fmi::model::Model;
use hdd_servo_fmu::fmi::types::*;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::plant::{Plant, PlantParams, PlantState};

/// A positive factor `10^(k/32)`, from about 1e-4 to 1e4.
fn factor(k: i8) -> f64 {
    10f64.powf(f64::from(k) / 32.0)
}

#[derive(Arbitrary, Debug)]
pub struct Input {
    /// Factors on the paper's mass, σ0, σ1, σ2, fc, vs.
    scale: [i8; 6],
    /// fs = fc·(1 + this/64); κ and the disturbance.
    stiction_margin: u8,
    kappa: u8,
    d_amp: i8,
    d_omega: u8,
    x0: i16,
    v0: i16,
    z0: i16,
    /// Zero means plain LuGre; otherwise a position dependence κ.
    steps: Vec<Step>,
}

#[derive(Arbitrary, Debug, Clone, Copy)]
pub struct Step {
    /// h = 10^(-6 + k/64) s, from 1 µs to about 10 s.
    h: u16,
    /// u in N, up to ±3.2e4 in steps of 1/1024… through the exponent `u_exp`.
    u: i16,
    u_exp: u8,
    d_ext: i16,
}

impl Step {
    fn h(self) -> f64 {
        10f64.powf(-6.0 + f64::from(self.h % 448) / 64.0)
    }
    fn u(self) -> f64 {
        f64::from(self.u) * 10f64.powi(i32::from(self.u_exp % 13) - 6)
    }
    fn d_ext(self) -> f64 {
        f64::from(self.d_ext) / 1024.0
    }
}

pub fn run(data: &[u8]) {
    if let Some(input) = crate::decode::<Input>(data) {
        execute(&input);
    }
}

fn params(input: &Input) -> PlantParams {
    let d = PlantParams::default();
    let s = input.scale;
    let coulomb = d.coulomb * factor(s[4]);
    PlantParams {
        mass: d.mass * factor(s[0]),
        sigma0: d.sigma0 * factor(s[1]),
        sigma1: d.sigma1 * factor(s[2]),
        sigma2: d.sigma2 * factor(s[3]),
        coulomb,
        stiction: coulomb * (1.0 + f64::from(input.stiction_margin) / 64.0),
        stribeck_velocity: d.stribeck_velocity * factor(s[5]),
        kappa: f64::from(input.kappa) / 16.0,
        disturbance_amplitude: f64::from(input.d_amp) / 64.0,
        disturbance_omega: f64::from(input.d_omega),
    }
}

fn vr(name: &str) -> u32 {
    PlantFmu::variables()
        .iter()
        .find(|v| v.name == name)
        .unwrap_or_else(|| panic!("HddPlant has no `{name}`"))
        .value_reference
}

pub fn execute(input: &Input) {
    let p = params(input);
    let initial = PlantState {
        position: f64::from(input.x0) / 1024.0,
        velocity: f64::from(input.v0) / 1024.0,
        bristle_deflection: f64::from(input.z0) * 1e-9,
    };
    let mut plant = Plant::new(p, initial).expect("a valid parameter set is accepted");
    let fmu = Fmu::product::<PlantFmu>("numerics");
    set_plant_params(&fmu, &p);
    for (name, value) in [
        ("x0", initial.position),
        ("v0", initial.velocity),
        ("z0", initial.bristle_deflection),
    ] {
        assert_eq!(fmu.set_real(vr(name), value), fmi2OK, "{name} = {value}");
    }
    let fmu = fmu.initialized(0.0, None);
    let outputs = [vr("x"), vr("v"), vr("z")];
    let mut t = 0.0;
    for step in input.steps.iter().take(64) {
        let (h, u, d) = (step.h(), step.u(), step.d_ext());
        let native = plant.advance(t, h, u, d);
        assert_eq!(fmu.set_reals(&[vr("u"), vr("d_ext")], &[u, d]), fmi2OK);
        let status = fmu.step(t, h);
        match native {
            Ok(()) => {
                assert_eq!(
                    status,
                    fmi2OK,
                    "native succeeded, FMU: {:?}",
                    fmu.log.last()
                );
                let s = plant.state();
                let expected = [s.position, s.velocity, s.bristle_deflection];
                assert!(expected.iter().all(|v| v.is_finite()), "Ok with {s:?}");
                let got = fmu.reals(&outputs);
                for (g, e) in got.iter().zip(expected) {
                    assert_eq!(
                        g.to_bits(),
                        e.to_bits(),
                        "FMU {got:?} vs native {expected:?}"
                    );
                }
                assert!(fmu.real(vr("friction")).is_finite());
            }
            Err(e) => {
                assert_eq!(status, fmi2Error, "native failed with {e}, FMU did not");
                assert!(
                    fmu.logged_error("fmi2DoStep", &e.to_string()),
                    "{:?}",
                    fmu.log.last()
                );
                break;
            }
        }
        t += h;
    }
    assert_no_panic(&fmu.log, "plant numerics");
}
