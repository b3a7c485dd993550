//! What the benches run: the paper's experiment (SPEC §5), its control force, and the loop
//! through the C ABI.

use crate::cabi::{vr, AbiError, Fmu};
use hdd_servo_fmu::adaptive::AdaptiveParams;
use hdd_servo_fmu::closed_loop::{run, ControllerConfig, LoopConfig};
use hdd_servo_fmu::models::adaptive::AdaptiveFmu;
use hdd_servo_fmu::models::plant::PlantFmu;
use hdd_servo_fmu::models::servo_loop::LoopFmu;
use hdd_servo_fmu::plant::{Plant, PlantState};

/// `HDD_BENCH_QUICK=1`: every span and repetition cut short, to prove the machinery in seconds.
pub fn quick() -> bool {
    std::env::var_os("HDD_BENCH_QUICK").is_some_and(|v| v == "1")
}

/// SPEC §5 with the adaptive law (10 s at h = 1e-4).
pub fn paper_config() -> LoopConfig {
    LoopConfig::paper(ControllerConfig::Adaptive(AdaptiveParams::default()))
}

/// The control force of the paper's closed loop at every step of its 1e-4 s grid.
pub struct Controls {
    pub step: f64,
    pub u: Vec<f64>,
}

impl Controls {
    /// Runs the native loop of [`paper_config`] up to `t_end` and keeps its `u`.
    pub fn paper(t_end: f64) -> Self {
        let config = LoopConfig {
            t_end,
            record_interval: 1e-4,
            ..paper_config()
        };
        let result = run(&config, |_| {}).expect("the paper's loop runs");
        Self {
            step: config.step,
            u: result.trace.iter().map(|s| s.u).collect(),
        }
    }

    /// `u` held from the grid point at or before `t` (the last one past the end).
    pub fn at(&self, t: f64) -> f64 {
        // The tiny offset keeps t = k·h on grid point k despite rounding.
        let k = ((t / self.step) + 1e-9).floor() as usize;
        self.u[k.min(self.u.len() - 1)]
    }

    /// The time the controls cover.
    pub fn span(&self) -> f64 {
        (self.u.len() - 1) as f64 * self.step
    }
}

/// The plant's `(x, v)` at every grid point, driven open-loop by `controls`.
pub fn measurements(controls: &Controls) -> Vec<[f64; 2]> {
    let mut plant = Plant::new(paper_config().plant, PlantState::default()).expect("valid");
    let mut out = Vec::with_capacity(controls.u.len());
    for (k, &u) in controls.u.iter().enumerate() {
        let s = *plant.state();
        out.push([s.position, s.velocity]);
        plant
            .advance(k as f64 * controls.step, controls.step, u, 0.0)
            .expect("the plant integrates");
    }
    out
}

/// Integrator counters of one native pass of the plant over `steps` steps of `h`.
#[derive(Debug, Clone, Copy)]
pub struct PlantCounters {
    pub steps: usize,
    pub accepted: u64,
    pub rejected: u64,
    pub jacobians: u64,
    /// Wall time of the pass (s): one timed run, not a statistic.
    pub seconds: f64,
}

/// The plant alone over `steps` communication steps of `h`, `u` held from `controls`.
pub fn native_plant_pass(controls: &Controls, h: f64, steps: usize) -> PlantCounters {
    let mut plant = Plant::new(paper_config().plant, PlantState::default()).expect("valid");
    let start = std::time::Instant::now();
    for k in 0..steps {
        let t = k as f64 * h;
        plant
            .advance(t, h, controls.at(t), 0.0)
            .expect("the plant integrates");
    }
    let seconds = start.elapsed().as_secs_f64();
    std::hint::black_box(plant.state());
    let s = plant.integrator().statistics;
    PlantCounters {
        steps,
        accepted: s.accepted,
        rejected: s.rejected,
        jacobians: s.jacobians,
        seconds,
    }
}

/// The two FMUs of the paper's loop, loaded from their packaged binaries.
pub struct LoopFmus {
    pub plant: Fmu,
    pub controller: Fmu,
    /// `HddServoLoop`: the same loop in one FMU.
    pub servo_loop: Fmu,
}

impl LoopFmus {
    pub fn load() -> Result<Self, AbiError> {
        Ok(Self {
            plant: Fmu::load::<PlantFmu>()?,
            controller: Fmu::load::<AdaptiveFmu>()?,
            servo_loop: Fmu::load::<LoopFmu>()?,
        })
    }

    /// The paper's loop as `HddServoLoop` runs it for an importer: `steps` steps of `h` (whole
    /// sampling periods of 1e-4 s), `e` read after each; returns the RMS of `e` over the points
    /// read, to check against the native loop.
    pub fn run_servo_loop(&self, h: f64, steps: usize) -> Result<f64, AbiError> {
        let mut servo_loop = self.servo_loop.instantiate::<LoopFmu>()?;
        servo_loop.initialize(0.0)?;
        let error = [vr::<LoopFmu>("e")?];
        let mut squares = 0.0;
        for k in 0..steps {
            let [e] = servo_loop.get_reals(&error)?;
            squares += e * e;
            servo_loop.do_step(k as f64 * h, h)?;
        }
        Ok((squares / steps as f64).sqrt())
    }

    /// The paper's loop through the C ABI for `steps` steps of `h`; returns the RMS of the
    /// controller's `e = x − x_d` over the communication points, to check it against the
    /// native loop. A master that logs the error reads it with `u`, in the same call.
    ///
    /// Per point: plant outputs → controller inputs → controller `fmi2DoStep` → controller
    /// `u` → plant input → plant `fmi2DoStep` (the controller's `u` after its step is the
    /// value it holds over the step).
    pub fn run(&self, h: f64, steps: usize) -> Result<f64, AbiError> {
        let mut plant = self.plant.instantiate::<PlantFmu>()?;
        let mut controller = self.controller.instantiate::<AdaptiveFmu>()?;
        plant.initialize(0.0)?;
        controller.initialize(0.0)?;
        let plant_y = [vr::<PlantFmu>("x")?, vr::<PlantFmu>("v")?];
        let plant_u = [vr::<PlantFmu>("u")?];
        let controller_y = [vr::<AdaptiveFmu>("x")?, vr::<AdaptiveFmu>("v")?];
        let controller_out = [vr::<AdaptiveFmu>("u")?, vr::<AdaptiveFmu>("e")?];
        let mut squares = 0.0;
        for k in 0..steps {
            let t = k as f64 * h;
            let y = plant.get_reals(&plant_y)?;
            controller.set_reals(&controller_y, &y)?;
            controller.do_step(t, h)?;
            let [u, e] = controller.get_reals(&controller_out)?;
            squares += e * e;
            plant.set_reals(&plant_u, &[u])?;
            plant.do_step(t, h)?;
        }
        Ok((squares / steps as f64).sqrt())
    }
}
