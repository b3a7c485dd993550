//! The ticks of a controller's sampling clock in its clocked FMI 3.0 FMU: which tick the law is
//! at, and what the sample taken there was taken on.
//!
//! A clocked controller runs its law exactly at the ticks `t_k = t_0 + k·T` of a periodic input
//! clock (`T` = [`SAMPLE_INTERVAL`]). The ticks are counted, not summed from the importer's steps,
//! so the law sees the very instants the native loop samples at (`SampledLoop::time`, the same
//! expression), whatever times the importer's `fmi3DoStep`s add up to.

use super::table::{Law, LawOutputs};
use crate::fmi::model::ModelError;
use crate::integrator::IntegrationError;
use crate::params::{check, ParameterError, Rule};
use serde::{Deserialize, Serialize};

/// The clock's interval `T`: the sampling period of SPEC §5, the `DefaultExperiment` step the
/// plain FMUs are stepped at. The 2.0 and plain 3.0 controllers have no period parameter (they
/// hold `u` over whatever communication step the importer takes); a constant-interval clock
/// (`intervalVariability="constant"`) cannot follow a parameter, so the clocked FMU fixes it.
pub const SAMPLE_INTERVAL: f64 = crate::fmi::description::STEP_SIZE;

/// Where a controller is between the ticks of its clock.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub enum Phase {
    /// No tick since initialization, as always in the plain FMUs: the 2.0 semantics.
    #[default]
    Unclocked,
    /// The clock is active at a tick (Event Mode after `fmi3SetClock`): the outputs are the law
    /// at the tick on the inputs as set.
    Ticked,
    /// The sample of the last tick is taken (`fmi3UpdateDiscreteStates`): the clocked outputs
    /// hold it, whatever inputs are set, until the next tick.
    Held,
}

/// A clock's ticks at `start + k·interval` and the sample of the last one. `S` is what a law
/// must keep of its sample beyond the held outputs, to adapt over the interval that follows.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sampling<S> {
    phase: Phase,
    /// `t_0`: the start time of the experiment.
    start: f64,
    /// `k` of the current tick, or of the held sample.
    tick: u64,
    /// What the held sample was taken on (meaningful in [`Phase::Held`] only).
    sample: S,
}

/// What a tick asks of the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Tick<S> {
    /// Nothing to adapt: the first tick, or the clock set again at the tick it is active at.
    Evaluate,
    /// The law adapts over `elapsed` seconds from the sample taken at `sampled_at` on `sample`,
    /// then evaluates at the new tick.
    AdaptThenEvaluate {
        sampled_at: f64,
        elapsed: f64,
        sample: S,
    },
}

/// A tick before the held sample: the clock cannot run backwards.
fn tick_in_the_past(t: f64, sampled_at: f64) -> ParameterError {
    ParameterError {
        name: "time of the clock tick",
        value: t,
        rule: Rule::Within(sampled_at, f64::MAX),
    }
}

impl<S: Copy + Default> Sampling<S> {
    /// No tick yet, tick 0 at `start`.
    pub fn new(start: f64) -> Self {
        Self {
            phase: Phase::Unclocked,
            start,
            tick: 0,
            sample: S::default(),
        }
    }

    #[cfg(test)]
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// `t_k`, the time of the current tick (or of the held sample), as the native loop writes it.
    pub fn time(&self, interval: f64) -> f64 {
        self.start + self.tick as f64 * interval
    }

    /// The clock ticks at `t` (the importer's time, within rounding of a tick): advances to the
    /// nearest tick `k` and says whether the law must first adapt over the held interval.
    pub fn tick(&mut self, t: f64, interval: f64) -> Result<Tick<S>, ParameterError> {
        let k = ((t - self.start) / interval).round().max(0.0) as u64;
        let action = match self.phase {
            Phase::Unclocked => Tick::Evaluate,
            Phase::Ticked if k == self.tick => Tick::Evaluate,
            Phase::Held if k == self.tick => Tick::Evaluate,
            Phase::Ticked | Phase::Held if k < self.tick => {
                return Err(tick_in_the_past(t, self.time(interval)));
            }
            // A tick that was active but never sampled adapts from nothing: the law
            // never held a `u` over the interval.
            Phase::Ticked => Tick::Evaluate,
            Phase::Held => Tick::AdaptThenEvaluate {
                sampled_at: self.time(interval),
                // (k − k_prev)·T is T itself, to the bit, when no tick was skipped.
                elapsed: (k - self.tick) as f64 * interval,
                sample: self.sample,
            },
        };
        self.tick = k;
        self.phase = Phase::Ticked;
        Ok(action)
    }

    /// `fmi3UpdateDiscreteStates` of a law whose outputs `law` shows: when a tick is active,
    /// the outputs hold the law at the tick (`evaluate_into` computes it at `time` unless the
    /// slot has it) and `sample` is recorded. A law that `finite` refuses is not taken.
    pub fn take_sample<E: Law>(
        &mut self,
        law: &mut LawOutputs<E>,
        time: f64,
        evaluate_into: impl FnOnce(&mut E),
        finite: impl FnOnce(&E::Outputs) -> bool,
        sample: S,
    ) -> Result<(), ModelError> {
        if self.phase != Phase::Ticked {
            return Ok(());
        }
        law.take_sample(|slot, current| {
            if !current {
                evaluate_into(slot);
            }
        });
        if !law.held().is_some_and(finite) {
            law.release();
            return Err(IntegrationError::NonFinite { t: time }.into());
        }
        self.take(sample);
        Ok(())
    }

    /// The sample of the active tick is taken on `sample`. False (and nothing changes) when
    /// no tick is active.
    fn take(&mut self, sample: S) -> bool {
        if self.phase != Phase::Ticked {
            return false;
        }
        self.sample = sample;
        self.phase = Phase::Held;
        true
    }

    /// The sample as taken (meaningful in [`Phase::Held`] only).
    pub fn sample(&self) -> &S {
        &self.sample
    }

    /// Checks a sampling decoded from an FMU state.
    pub fn validate(&self) -> Result<(), ParameterError> {
        check("startTime", self.start, Rule::Finite)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_counted_so_their_times_are_the_native_loops_whatever_the_importer_sums() {
        let (start, interval) = (0.25, 1e-4);
        let mut sampling = Sampling::<u8>::new(start);
        let mut importer_time = start;
        for k in 0..2000u64 {
            let action = sampling.tick(importer_time, interval).unwrap();
            if k == 0 {
                assert_eq!(action, Tick::Evaluate);
            } else {
                let Tick::AdaptThenEvaluate {
                    sampled_at,
                    elapsed,
                    sample,
                } = action
                else {
                    panic!("tick {k}: {action:?}");
                };
                assert_eq!(
                    sampled_at.to_bits(),
                    (start + (k - 1) as f64 * interval).to_bits()
                );
                assert_eq!(elapsed.to_bits(), interval.to_bits());
                assert_eq!(sample, (k - 1) as u8);
            }
            assert_eq!(
                sampling.time(interval).to_bits(),
                (start + k as f64 * interval).to_bits()
            );
            assert!(sampling.take(k as u8));
            assert_eq!(sampling.phase(), Phase::Held);
            // The importer's sum drifts from k·T; the tick's time does not.
            importer_time += interval;
        }
        assert_ne!(
            importer_time.to_bits(),
            (start + 2000.0 * interval).to_bits()
        );
    }

    #[test]
    fn a_tick_set_again_adapts_nothing_and_one_in_the_past_is_refused() {
        let mut sampling = Sampling::<u8>::new(0.0);
        assert!(!sampling.take(1), "no tick is active before the first");
        sampling.tick(0.0, 0.5).unwrap();
        assert_eq!(sampling.tick(0.0, 0.5).unwrap(), Tick::Evaluate);
        assert!(sampling.take(1));
        assert!(!sampling.take(2), "a sample is taken once per tick");
        assert_eq!(*sampling.sample(), 1);
        sampling.tick(1.0, 0.5).unwrap();
        assert!(sampling.take(3));
        let err = sampling.tick(0.5, 0.5).unwrap_err();
        assert_eq!(err.rule, Rule::Within(1.0, f64::MAX));
        assert_eq!(
            sampling.phase(),
            Phase::Held,
            "a refused tick changes nothing"
        );
        // Two intervals since the sample: adapted over both.
        let action = sampling.tick(2.0, 0.5).unwrap();
        assert_eq!(
            action,
            Tick::AdaptThenEvaluate {
                sampled_at: 1.0,
                elapsed: 1.0,
                sample: 3
            }
        );
    }
}

/// The clocked controllers driven tick by tick against the native loop, through the hooks alone.
#[cfg(test)]
pub(crate) mod loop_tests {
    use super::SAMPLE_INTERVAL;
    use crate::adaptive::AdaptiveParams;
    use crate::closed_loop::{ControllerConfig, LoopConfig, Sample, SampledLoop};
    use crate::fmi::model::{Access, Clocked, Model, Variable};
    use crate::models::adaptive::AdaptiveFmu;
    use crate::models::pid::PidFmu;
    use crate::models::plant::PlantFmu;
    use crate::pid::PidParams;

    fn row<M: Model>(name: &str) -> &'static Variable<M> {
        M::variables()
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("{} has no `{name}`", M::MODEL_IDENTIFIER))
    }

    /// A Real variable read through the table, as the FMI layer reads it.
    pub fn get<M: Model>(model: &M, name: &str) -> f64 {
        match row::<M>(name).access {
            Access::Real { get, .. } => get(model),
            _ => panic!("`{name}` is not Real"),
        }
    }

    /// A Real variable written through the table, as the FMI layer writes it.
    pub fn set<M: Model>(model: &mut M, name: &str, value: f64) {
        match row::<M>(name).access {
            Access::Real { set: Some(set), .. } => set(model, value).unwrap(),
            _ => panic!("`{name}` is not a settable Real"),
        }
    }

    /// Which FMU an importer steps first between two ticks.
    #[derive(Debug, Clone, Copy)]
    pub enum Order {
        PlantFirst,
        ControllerFirst,
    }

    /// A native sample's signal and the controller output that must show it.
    pub type Signal = (&'static str, fn(&Sample) -> f64);

    /// Drives the plant and the clocked controller `M` for `ticks` ticks as an Event Mode
    /// master does (tick, set `x`, `v`, read the law, take the sample; between ticks the
    /// plant in one step and the controller in `holds` steps, in `order`, the controller's
    /// inputs set again after the plant's step as a Jacobi master sets them) and asserts that
    /// every tick's `signals` equal the native loop's sample there, bit for bit.
    pub fn assert_native<M: Clocked>(
        config: ControllerConfig,
        signals: &[Signal],
        order: Order,
        holds: u32,
        ticks: u64,
    ) {
        let interval = SAMPLE_INTERVAL;
        let mut native = SampledLoop::new(&LoopConfig::paper(config), 0.0).unwrap();
        assert_eq!(native.period(), interval);
        let mut plant = PlantFmu::new();
        plant.initialize(0.0, None).unwrap();
        let mut controller = M::new();
        controller.initialize(0.0, None).unwrap();
        let mut checked = 0;
        for k in 0..ticks {
            let t = k as f64 * interval;
            controller.clock_ticked(t).unwrap();
            set(&mut controller, "x", get(&plant, "x"));
            set(&mut controller, "v", get(&plant, "v"));
            controller.update_outputs();
            let sample = native.sample();
            assert_eq!(
                get(&plant, "x").to_bits(),
                sample.x.to_bits(),
                "x at tick {k}"
            );
            for (name, signal) in signals {
                let (ours, theirs) = (get(&controller, name), signal(&sample));
                assert_eq!(
                    ours.to_bits(),
                    theirs.to_bits(),
                    "{name} at tick {k}: {ours} vs {theirs}"
                );
                checked += 1;
            }
            let u = get(&controller, "u");
            controller.clock_update(t).unwrap();
            assert_eq!(
                get(&controller, "u").to_bits(),
                u.to_bits(),
                "the sample holds u"
            );
            let step_plant = |plant: &mut PlantFmu| {
                set(plant, "u", u);
                plant.do_step(t, interval).unwrap();
            };
            let hold = |controller: &mut M| {
                let h = interval / f64::from(holds);
                for j in 0..holds {
                    controller.hold(t + f64::from(j) * h, h).unwrap();
                }
            };
            match order {
                Order::PlantFirst => {
                    step_plant(&mut plant);
                    hold(&mut controller);
                }
                Order::ControllerFirst => {
                    hold(&mut controller);
                    step_plant(&mut plant);
                }
            }
            // Continuous inputs set in Step Mode do not move the clocked outputs.
            set(&mut controller, "x", get(&plant, "x"));
            set(&mut controller, "v", get(&plant, "v"));
            assert_eq!(
                get(&controller, "u").to_bits(),
                u.to_bits(),
                "u held after tick {k}"
            );
            native.advance(1).unwrap();
        }
        assert_eq!(checked, ticks as usize * signals.len());
    }

    const ADAPTIVE_SIGNALS: &[Signal] = &[
        ("u", |s| s.u),
        ("e", |s| s.e),
        ("x_ref", |s| s.xd),
        ("W_norm", |s| s.w_norm),
        ("sigma_hat", |s| s.sigma_hat),
        ("m_hat", |s| s.m_hat),
        ("phi_hat", |s| s.phi_hat),
    ];

    const PID_SIGNALS: &[Signal] = &[("u", |s| s.u), ("e", |s| s.e), ("x_ref", |s| s.xd)];

    /// 2 s of the paper's loop: the estimates are well away from zero by then.
    const TICKS: u64 = 20_000;

    #[test]
    fn clocked_adaptive_controller_is_the_native_loop_plant_first() {
        let config = ControllerConfig::Adaptive(AdaptiveParams::default());
        assert_native::<AdaptiveFmu>(config, ADAPTIVE_SIGNALS, Order::PlantFirst, 1, TICKS);
    }

    #[test]
    fn clocked_adaptive_controller_is_the_native_loop_controller_first_in_three_steps() {
        let config = ControllerConfig::Adaptive(AdaptiveParams::default());
        assert_native::<AdaptiveFmu>(config, ADAPTIVE_SIGNALS, Order::ControllerFirst, 3, TICKS);
    }

    #[test]
    fn clocked_pid_controller_is_the_native_loop_plant_first() {
        let config = ControllerConfig::Pid(PidParams::default());
        assert_native::<PidFmu>(config, PID_SIGNALS, Order::PlantFirst, 1, TICKS);
    }

    #[test]
    fn clocked_pid_controller_is_the_native_loop_controller_first_in_three_steps() {
        let config = ControllerConfig::Pid(PidParams::default());
        assert_native::<PidFmu>(config, PID_SIGNALS, Order::ControllerFirst, 3, TICKS);
    }
}
