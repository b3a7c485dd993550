//! The FMI 3.0 FMUs under the master: the plain controllers under any [`Sequence`], exactly as
//! the 2.0 ones, or the clocked controllers driven through Event Mode (FMI 3.0.2 §4.2, §2.3.5):
//! at each tick `t_k` the controller is in Event Mode, its input clock is activated
//! (`fmi3SetClock`), `x`, `v` are set and `u` read, `fmi3UpdateDiscreteStates` takes the sample
//! and `fmi3EnterStepMode` returns to Step Mode; both FMUs then step to the next tick, in
//! either order, and the controller enters Event Mode there.

use crate::experiment::{Experiment, LoopRunner, RunKind};
use crate::importer::{Fmi3, ImportError, ValueReference};
use crate::{Controls, Fmus, MasterError, Pair, Schedule, Sequence};
use hdd_servo_fmu::closed_loop::LoopResult;
use hdd_servo_fmu::fmi::model::{Clocked, Model};
use hdd_servo_fmu::models::{adaptive::AdaptiveFmu, pid::PidFmu};
use std::path::Path;

/// Which FMU takes its step first between two ticks: with the law at the ticks, either gives
/// the same loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum StepOrder {
    #[default]
    PlantFirst,
    ControllerFirst,
}

/// How the 3.0 FMUs are run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Schedule3 {
    /// The plain 3.0 controllers (no Event Mode) under a 2.0 sequence.
    Plain(Sequence),
    /// The clocked controllers in Event Mode at each tick.
    EventMode(StepOrder),
}

impl Default for Schedule3 {
    /// What the clocked FMUs are for: the law at the ticks, the plant stepped first.
    fn default() -> Self {
        Self::EventMode(StepOrder::default())
    }
}

impl Schedule3 {
    pub fn name(self) -> String {
        match self {
            Self::Plain(sequence) => format!("plain, {}", sequence.name()),
            Self::EventMode(StepOrder::PlantFirst) => "clocked in Event Mode, plant first".into(),
            Self::EventMode(StepOrder::ControllerFirst) => {
                "clocked in Event Mode, controller first".into()
            }
        }
    }
}

/// A clocked controller's input clock.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Clock {
    vr: ValueReference,
    interval: f64,
}

/// The Event Mode schedule for one clocked controller.
struct EventMode {
    order: StepOrder,
    clock: ValueReference,
}

impl Schedule<Fmi3> for EventMode {
    /// The controller is in Event Mode at `t_k` (after initialization, or entered in
    /// [`Schedule::cross`]).
    fn sample(
        &self,
        pair: &mut Pair<'_, Fmi3>,
        t: f64,
        h: f64,
        x_v: [f64; 2],
        _last: bool,
    ) -> Result<Controls, ImportError> {
        let Pair {
            controller, ports, ..
        } = pair;
        controller.activate_clock(self.clock)?;
        controller.set_real(&ports.controller_in, &x_v)?;
        let [u, e, x_ref] = controller.get_real(&ports.controller_out)?;
        // After the tick: the estimates adapted over the held interval, up to t_k.
        let estimates = ports.estimates(controller)?;
        let states = controller.update_discrete_states()?;
        // The next tick must not fall inside the step the loop is about to take.
        if states
            .next_event_time
            .is_some_and(|next| next < t + 0.5 * h)
        {
            return Err(ImportError::Unhandled {
                instance: controller.instance_name(),
                function: "fmi3UpdateDiscreteStates",
                what: "a time event inside the communication step",
            });
        }
        controller.enter_step_mode()?;
        Ok(Controls {
            u,
            e,
            x_ref,
            estimates,
        })
    }

    fn cross(&self, pair: &mut Pair<'_, Fmi3>, t: f64, h: f64, u: f64) -> Result<(), ImportError> {
        let Pair {
            plant,
            controller,
            ports,
        } = pair;
        if self.order == StepOrder::ControllerFirst {
            controller.do_step(t, h)?;
        }
        plant.set_real(&ports.plant_u, &[u])?;
        plant.do_step(t, h)?;
        if self.order == StepOrder::PlantFirst {
            controller.do_step(t, h)?;
        }
        controller.enter_event_mode()
    }
}

/// The FMI 3.0 plant with the plain and the clocked controllers, run under one
/// [`Schedule3`].
pub struct Fmu3Loop {
    plain: Fmus<Fmi3>,
    clocked: Fmus<Fmi3>,
    /// The clocks of the clocked adaptive and PID controllers.
    clocks: [Clock; 2],
    schedule: Schedule3,
}

/// The input clock of the Event Mode FMU `controller`.
fn clock_of(fmus: &Fmus<Fmi3>, kind: RunKind) -> Result<Clock, MasterError> {
    let description = fmus.controller(kind).description();
    let no_clock = || MasterError::NoClock {
        model: description.model_identifier.clone(),
    };
    if !description.has_event_mode {
        return Err(no_clock());
    }
    description
        .clocks()
        .find(|c| c.causality == "input")
        .and_then(|c| {
            c.interval.map(|interval| Clock {
                vr: c.value_reference,
                interval,
            })
        })
        .ok_or_else(no_clock)
}

impl Fmu3Loop {
    /// Unpacks `<fmus>/<id>.fmu` (the folder of the FMI 3.0 FMUs, `target/fmu/fmi3/`) into
    /// `<unpack_root>/plain/<id>/` and `<unpack_root>/clocked/<id>/` and loads them.
    pub fn open(fmus: &Path, unpack_root: &Path) -> Result<Self, MasterError> {
        let plain = Fmus::open(
            fmus,
            &unpack_root.join("plain"),
            [AdaptiveFmu::MODEL_IDENTIFIER, PidFmu::MODEL_IDENTIFIER],
            false,
        )?;
        let clocked = Fmus::open(
            fmus,
            &unpack_root.join("clocked"),
            [AdaptiveFmu::CLOCKED_IDENTIFIER, PidFmu::CLOCKED_IDENTIFIER],
            true,
        )?;
        let clocks = [
            clock_of(&clocked, RunKind::Adaptive { lambda: 1.0 })?,
            clock_of(&clocked, RunKind::PAPER_PID)?,
        ];
        Ok(Self {
            plain,
            clocked,
            clocks,
            schedule: Schedule3::default(),
        })
    }

    pub fn schedule(&self) -> Schedule3 {
        self.schedule
    }

    pub fn set_schedule(&mut self, schedule: Schedule3) {
        self.schedule = schedule;
    }

    /// Every parameter name of the plant and the plain controllers, each once.
    pub fn parameter_names(&self) -> Vec<String> {
        self.plain.parameter_names()
    }

    /// The clock of the run's clocked controller, if the step is its interval.
    fn clock(&self, experiment: &Experiment) -> Result<Clock, MasterError> {
        let clock = match experiment.kind {
            RunKind::Adaptive { .. } => self.clocks[0],
            RunKind::Pid { .. } => self.clocks[1],
        };
        // Exactly: the ticks are counted as k·T, the plant's points as k·h.
        if experiment.step != clock.interval {
            return Err(MasterError::StepIsNotTheClockInterval {
                step: experiment.step,
                interval: clock.interval,
            });
        }
        Ok(clock)
    }
}

impl LoopRunner for Fmu3Loop {
    type Error = MasterError;

    fn through(&self) -> &'static str {
        match self.schedule {
            Schedule3::Plain(_) => "fmu3",
            Schedule3::EventMode(_) => "fmu3-event-mode",
        }
    }

    fn check(&self, experiment: &Experiment) -> Result<(), MasterError> {
        match self.schedule {
            Schedule3::Plain(_) => self.plain.check(experiment),
            Schedule3::EventMode(_) => {
                self.clock(experiment)?;
                self.clocked.check(experiment)
            }
        }
    }

    fn run(
        &self,
        experiment: &Experiment,
        progress: &mut dyn FnMut(f64),
    ) -> Result<LoopResult, MasterError> {
        match self.schedule {
            Schedule3::Plain(sequence) => self.plain.run(&sequence, experiment, progress),
            Schedule3::EventMode(order) => {
                let clock = self.clock(experiment)?.vr;
                let schedule = EventMode { order, clock };
                self.clocked.run(&schedule, experiment, progress)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    //! The FMI 3.0 loops against the native one, on the packaged 3.0 FMUs: `HDD_FMU_DIR/fmi3`,
    //! or the workspace's `target/fmu/fmi3/` (`cargo xtask package-fmu` writes both).

    use super::*;
    use crate::experiment::NativeLoop;
    use crate::overrides::Override;
    use crate::tests::{
        assert_the_plant_refused_m, every_step, packaged, signals, target_dir, Fixture,
    };

    /// The three 3.0 schedules that must run the native loop bit for bit.
    const EXACT: [Schedule3; 3] = [
        Schedule3::Plain(Sequence::GaussSeidel),
        Schedule3::EventMode(StepOrder::PlantFirst),
        Schedule3::EventMode(StepOrder::ControllerFirst),
    ];

    /// The loaded 3.0 FMUs of one test, unpacked into their own folder, removed afterwards.
    impl Fixture<Fmu3Loop> {
        fn new(test: &str) -> Self {
            Self::open(&format!("fmi3-{test}"), |dir| {
                Fmu3Loop::open(&packaged().join("fmi3"), dir).unwrap()
            })
        }

        /// The FMUs, run with `schedule`.
        fn under(&mut self, schedule: Schedule3) -> &Fmu3Loop {
            let fmus = self.fmus_mut();
            fmus.set_schedule(schedule);
            fmus
        }

        /// Each exact schedule runs `experiment` as the native loop ran it (`native`).
        fn assert_exact(&mut self, experiment: &Experiment, native: &LoopResult, label: &str) {
            for schedule in EXACT {
                let label = format!("{label}, FMI 3.0 {}", schedule.name());
                let fmu = self.under(schedule).run(experiment, &mut |_| {}).unwrap();
                assert_bits(native, &fmu, &label);
            }
        }
    }

    /// Every signal of every sample and the figures of merit, as bits: equal or not.
    fn assert_bits(native: &LoopResult, fmu: &LoopResult, label: &str) {
        assert_eq!(native.trace.len(), fmu.trace.len(), "{label}");
        for (a, b) in native.trace.iter().zip(&fmu.trace) {
            assert_eq!(a.t.to_bits(), b.t.to_bits(), "{label}");
            for ((name, va), (_, vb)) in signals(a).into_iter().zip(signals(b)) {
                assert_eq!(
                    va.to_bits(),
                    vb.to_bits(),
                    "{label}: {name} at t = {}: native {va:e}, FMU {vb:e}",
                    a.t
                );
            }
        }
        let (m, n) = (&native.metrics, &fmu.metrics);
        for (name, a, b) in [
            ("rms_error", m.rms_error, n.rms_error),
            ("max_abs_u", m.max_abs_u, n.max_abs_u),
            ("final_W_norm", m.final_w_norm, n.final_w_norm),
            ("max_W_norm", m.max_w_norm, n.max_w_norm),
        ] {
            assert_eq!(a.to_bits(), b.to_bits(), "{label}: {name}");
        }
    }

    /// Over the paper's 10 s at 1e-4 with every step recorded, each exact schedule through the
    /// 3.0 FMUs gives the native loop's trace bit for bit.
    fn exact_under_every_schedule(kind: RunKind, test: &str) {
        let mut fixture = Fixture::new(test);
        let experiment = every_step(kind);
        let native = NativeLoop.run(&experiment, &mut |_| {}).unwrap();
        fixture.assert_exact(&experiment, &native, &kind.label());
    }

    #[test]
    fn the_adaptive_loop_through_the_3_0_fmus_is_the_native_loop_under_each_exact_schedule() {
        exact_under_every_schedule(RunKind::Adaptive { lambda: 1.0 }, "adaptive");
        // The estimates moved: the comparison is not between two idle traces.
        let mut fixture = Fixture::new("adaptive-moved");
        let fmu = fixture
            .under(Schedule3::default())
            .run(&every_step(RunKind::Adaptive { lambda: 1.0 }), &mut |_| {})
            .unwrap();
        assert!(fmu.metrics.max_w_norm > 0.0 && fmu.metrics.max_abs_phi_hat > 0.0);
    }

    #[test]
    fn the_pid_loop_through_the_3_0_fmus_is_the_native_loop_under_each_exact_schedule() {
        exact_under_every_schedule(RunKind::PAPER_PID, "pid");
    }

    /// A Jacobi master on the plain 3.0 FMUs delays the loop as on the 2.0 ones; so the
    /// exact schedules' agreement is no accident of a comparison that cannot fail.
    #[test]
    fn a_jacobi_master_on_the_plain_3_0_fmus_differs_from_the_native_loop() {
        let mut fixture = Fixture::new("jacobi");
        let experiment = Experiment {
            t_end: 1.0,
            ..every_step(RunKind::Adaptive { lambda: 1.0 })
        };
        let native = NativeLoop.run(&experiment, &mut |_| {}).unwrap();
        let jacobi = fixture
            .under(Schedule3::Plain(Sequence::Jacobi))
            .run(&experiment, &mut |_| {})
            .unwrap();
        let max_dx = native
            .trace
            .iter()
            .zip(&jacobi.trace)
            .map(|(a, b)| (a.x - b.x).abs())
            .fold(0.0, f64::max);
        assert!(max_dx > 1e-6, "max |dx| {max_dx:e}");
    }

    /// Start values reach the 3.0 FMU that has them, the structural `rbf_nodes` through
    /// Configuration Mode, and change the run as they change the native one.
    #[test]
    fn start_values_and_the_structural_parameter_reach_the_3_0_fmus() {
        let mut fixture = Fixture::new("starts");
        let parameters = ["sigma2=0.5", "kp=50", "rbf_nodes=7", "k=20", "d_amp=0"]
            .map(|p| Override::parse(p).unwrap())
            .to_vec();
        for kind in [RunKind::Adaptive { lambda: 5.0 }, RunKind::PAPER_PID] {
            let experiment = Experiment {
                t_end: 0.5,
                parameters: parameters.clone(),
                ..every_step(kind)
            };
            let native = NativeLoop.run(&experiment, &mut |_| {}).unwrap();
            let default = Experiment {
                parameters: Vec::new(),
                ..experiment.clone()
            };
            let default = NativeLoop.run(&default, &mut |_| {}).unwrap();
            assert!((native.metrics.rms_error - default.metrics.rms_error).abs() > 1e-6);
            let label = format!("{} with parameters", kind.label());
            fixture.assert_exact(&experiment, &native, &label);
        }
    }

    #[test]
    fn the_3_0_fmus_refuse_what_cannot_run_with_the_reason() {
        let mut fixture = Fixture::new("refused");
        let paper = Experiment::paper(RunKind::Adaptive { lambda: 1.0 });
        // The clocked controllers tick at their clock's interval only.
        let coarse = Experiment {
            step: 1e-3,
            ..paper.clone()
        };
        let clocked = fixture.under(Schedule3::default());
        match clocked.check(&coarse) {
            Err(MasterError::StepIsNotTheClockInterval { step, interval }) => {
                assert_eq!((step, interval), (1e-3, 1e-4));
            }
            other => panic!("expected the step to be refused, got {other:?}"),
        }
        assert!(clocked.run(&coarse, &mut |_| {}).is_err());
        // The plain ones hold u over any step.
        let plain = fixture.under(Schedule3::Plain(Sequence::GaussSeidel));
        plain.check(&coarse).unwrap();
        // The FMU itself refuses m = -1: its 3.0 status and logged reason come back.
        let bad = Experiment {
            parameters: vec![Override::parse("m=-1").unwrap()],
            ..paper
        };
        for schedule in EXACT {
            assert_the_plant_refused_m(fixture.under(schedule).check(&bad), "fmi3SetFloat64");
        }
    }

    /// The 2.0 importer refuses a 3.0 FMU (and the 3.0 one a 2.0 FMU) before loading its
    /// binary.
    #[test]
    fn each_importer_loads_only_its_own_standard() {
        let dir = target_dir()
            .join("fmu-unpacked-tests")
            .join(format!("fmi3-standards-{}", std::process::id()));
        let three = crate::load::<crate::importer::Fmi2>(
            &packaged().join("fmi3").join("HddPlant.fmu"),
            &dir.join("3"),
        );
        assert!(matches!(
            three,
            Err(MasterError::Import(ImportError::WrongStandard { expected: "2.0", ref found, .. }))
                if found == "3.0"
        ));
        let two = crate::load::<Fmi3>(&packaged().join("HddPlant.fmu"), &dir.join("2"));
        assert!(matches!(
            two,
            Err(MasterError::Import(ImportError::WrongStandard {
                expected: "3.0",
                ..
            }))
        ));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
