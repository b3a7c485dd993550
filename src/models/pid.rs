//! `HddPidController`: the PID baseline (SPEC §3, §4) as a co-simulation FMU.
//!
//! `fmi2DoStep(t_k, h)` evaluates the law at `t_k` on the inputs set before it, holds that `u`
//! over `[t_k, t_k + h]` and integrates `e` over the step. Afterwards `u`, `e`, `x_ref` describe
//! the sample at `t_k` until an input is set; then (and before the first step) they are the law
//! at the current time on the inputs, with the integral at the current time (`table::LawOutputs`).
//!
//! In FMI 3.0 the same model is also the clocked FMU `HddPidControllerClocked` ([`Clocked`]):
//! the law runs at the ticks of the input clock `sample`, the outputs hold between them.

#[cfg(test)]
use super::clocked::Phase;
use super::clocked::{Sampling, Tick, SAMPLE_INTERVAL};
use super::table::{boolean_parameter, input, output, parameter, Law, LawOutputs, ReferenceInputs};
use crate::adaptive::Measurement;
use crate::fmi::model::{Clocked, InputClock, Model, ModelError, ValueReference, Variable};
use crate::integrator::IntegrationError;
use crate::params::{check, Rule};
use crate::pid::{PidController, PidEvaluation, PidParams};
use crate::reference::{Reference, ReferenceSample};
use serde::{Deserialize, Serialize};

/// The PID controller FMU: parameters and inputs as set, the controller and its time.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct PidFmu {
    params: PidParams,
    /// `ref_amplitude`, `ref_omega`, `external_reference` and the inputs `xd`, `vd`(, `ad`).
    reference: ReferenceInputs,
    /// Inputs `x`, `v`.
    measurement: Measurement,
    /// Time of the current communication point: the end of the last step.
    time: f64,
    /// Rebuilt from the parameters whenever one is set, so outputs before initialization
    /// already show the law as configured.
    controller: PidController,
    /// What `u`, `e`, `x_ref` show: the law held over the last step until an input is set,
    /// then the law at `time` on the inputs (see [`LawOutputs`]).
    law: LawOutputs<PidEvaluation>,
    /// The clocked FMU's ticks (never ticks in the plain FMUs); the held evaluation is the
    /// whole sample, so the sampling keeps nothing more of it.
    sampling: Sampling<()>,
}

/// The PID's evaluation is small: a held step keeps all of it.
impl Law for PidEvaluation {
    type Outputs = PidEvaluation;

    fn outputs(&self) -> PidEvaluation {
        *self
    }
}

impl PidFmu {
    /// The gains and the reference they select as set (the loop FMU builds its PID from them).
    pub(crate) fn settings(&self) -> (PidParams, Reference) {
        (self.params, self.reference.selected())
    }

    /// Stores an external-reference input and hands the reference to the controller.
    fn set_reference_input(
        &mut self,
        slot: fn(&mut ReferenceSample) -> &mut f64,
        name: &'static str,
        value: f64,
    ) -> Result<(), ModelError> {
        self.controller.reference = self.reference.set_input(slot, name, value)?;
        self.law.changed();
        Ok(())
    }

    /// [`Self::set_parameter`] for a Real parameter `name` = `value`, which must obey
    /// [`Rule::Magnitude`] too.
    /// Its own rules are checked first, so that they are the ones reported for values that
    /// break both.
    fn set_scaled(
        &mut self,
        name: &'static str,
        value: f64,
        change: impl FnOnce(&mut Self),
    ) -> Result<(), ModelError> {
        self.set_parameter_checked(change, Some((name, value)))
    }

    /// Applies a parameter change only if the controller it gives is valid.
    fn set_parameter(&mut self, change: impl FnOnce(&mut Self)) -> Result<(), ModelError> {
        self.set_parameter_checked(change, None)
    }

    /// [`Self::set_parameter`], then [`Rule::Magnitude`] on `scaled`, if given.
    fn set_parameter_checked(
        &mut self,
        change: impl FnOnce(&mut Self),
        scaled: Option<(&'static str, f64)>,
    ) -> Result<(), ModelError> {
        let mut next = self.clone();
        change(&mut next);
        next.controller = PidController::new(next.params, next.reference.selected())?;
        if let Some((name, value)) = scaled {
            check(name, value, Rule::Magnitude)?;
        }
        next.law.changed();
        *self = next;
        Ok(())
    }

    /// The law at the current time with the current inputs and integral.
    fn evaluation(&self) -> PidEvaluation {
        self.controller.evaluate(self.time, self.measurement)
    }

    /// One signal of the law the outputs show (held over the last step, or current).
    fn read_law(&self, signal: fn(&PidEvaluation) -> f64) -> f64 {
        self.law.read(signal, || self.evaluation())
    }
}

const X: ValueReference = 0;
const V: ValueReference = 1;
const XD: ValueReference = 2;
const VD: ValueReference = 3;
const U: ValueReference = 4;
const E: ValueReference = 5;
const X_REF: ValueReference = 6;
/// The clock `sample` (clocked FMI 3.0 FMU only).
const SAMPLE: ValueReference = 14;

// Feedthrough is declared for both reference modes, as in the adaptive controller.
static VARIABLES: [Variable<PidFmu>; 14] = [
    input(
        "x",
        X,
        Some("m"),
        "Measured actuator position x",
        |s| s.measurement.position,
        |s, v| s.law.set_input(&mut s.measurement.position, "x", v),
    ),
    input(
        "v",
        V,
        Some("m/s"),
        "Measured actuator velocity dx/dt",
        |s| s.measurement.velocity,
        |s, v| s.law.set_input(&mut s.measurement.velocity, "v", v),
    ),
    input(
        "xd",
        XD,
        Some("m"),
        "Desired position xd, used when external_reference = true",
        |s| s.reference.sample.position,
        |s, v| s.set_reference_input(|r| &mut r.position, "xd", v),
    ),
    input(
        "vd",
        VD,
        Some("m/s"),
        "Desired velocity dxd/dt, used when external_reference = true",
        |s| s.reference.sample.velocity,
        |s, v| s.set_reference_input(|r| &mut r.velocity, "vd", v),
    ),
    output(
        "u",
        U,
        Some("N"),
        "Control force u = -(kp*e + ki*integral(e dt) + kd*de/dt), after the limit u_max. After fmi2DoStep(t, h): the u held over [t, t+h], computed at t from the inputs set before the step; after setting an input: the law at the current time on the inputs",
        |s| s.read_law(|law| law.control),
        &[X, V, XD, VD],
    ),
    output(
        "e",
        E,
        Some("m"),
        "Tracking error e = x - xd of the sample u was computed from (see u)",
        |s| s.read_law(|law| law.error),
        &[X, XD],
    ),
    output(
        "x_ref",
        X_REF,
        Some("m"),
        "Desired position xd of the sample u was computed from (see u): ref_amplitude*sin(ref_omega*t), or the input xd",
        |s| s.read_law(|law| law.reference.position),
        &[XD],
    ),
    parameter(
        "kp",
        7,
        Some("N/m"),
        "Proportional gain Kp; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.kp,
        |s, v| s.set_scaled("kp", v, |s| s.params.kp = v),
    ),
    parameter(
        "ki",
        8,
        Some("N/(m.s)"),
        "Integral gain Ki; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.ki,
        |s, v| s.set_scaled("ki", v, |s| s.params.ki = v),
    ),
    parameter(
        "kd",
        9,
        Some("N.s/m"),
        "Derivative gain Kd; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.kd,
        |s, v| s.set_scaled("kd", v, |s| s.params.kd = v),
    ),
    parameter(
        "u_max",
        10,
        Some("N"),
        "Actuator limit |u| <= u_max, with conditional integration against windup; 0 means no limit; if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.params.u_max,
        |s, v| s.set_scaled("u_max", v, |s| s.params.u_max = v),
    ),
    parameter(
        "ref_amplitude",
        11,
        Some("m"),
        "Amplitude A of the internal reference xd = A*sin(omega*t); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.reference.amplitude,
        |s, v| s.set_scaled("ref_amplitude", v, |s| s.reference.amplitude = v),
    ),
    parameter(
        "ref_omega",
        12,
        Some("rad/s"),
        "Angular frequency omega of the internal reference xd = A*sin(omega*t); if not zero, of a magnitude within [1e-50, 1e50]",
        |s| s.reference.omega,
        |s, v| s.set_scaled("ref_omega", v, |s| s.reference.omega = v),
    ),
    boolean_parameter(
        "external_reference",
        13,
        "false: track the internal A*sin(omega*t); true: track the inputs xd, vd",
        |s| s.reference.external,
        |s, b| s.set_parameter(|s| s.reference.external = b),
    ),
];

impl Model for PidFmu {
    const MODEL_IDENTIFIER: &'static str = "HddPidController";
    const DESCRIPTION: &'static str =
        "PID position controller for a hard-disk-drive actuator, the baseline of the adaptive controller";
    /// The law's outputs see time through the internal reference xd = A*sin(omega*t).
    const TIME_DEPENDENT: &'static [ValueReference] = &[U, E, X_REF];

    fn variables() -> &'static [Variable<Self>] {
        &VARIABLES
    }

    fn new() -> Self {
        let params = PidParams::default();
        let reference = ReferenceInputs::paper();
        Self {
            params,
            reference,
            measurement: Measurement::default(),
            time: 0.0,
            // The defaults of SPEC §6 are valid (the controller's own tests check it), so this
            // cannot fail for any input an importer gives.
            controller: PidController::new(params, reference.selected())
                .expect("the default gains are valid"),
            law: LawOutputs::new(),
            sampling: Sampling::new(0.0),
        }
    }

    fn initialize(&mut self, start_time: f64, _tolerance: Option<f64>) -> Result<(), ModelError> {
        check("startTime", start_time, Rule::Finite)?;
        self.controller = PidController::new(self.params, self.reference.selected())?;
        self.time = start_time;
        self.sampling = Sampling::new(start_time);
        self.law.release();
        Ok(())
    }

    fn start_at(&mut self, start_time: f64) {
        self.time = start_time;
        self.law.changed();
    }

    /// Evaluates the law at `t` on the inputs as set, holds that `u` over `[t, t + h]` and
    /// integrates `e` to `t + h`; the law outputs then show the held evaluation.
    fn do_step(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        check("communicationStepSize", h, Rule::Positive)?;
        let (controller, measurement, time) = (&mut self.controller, self.measurement, self.time);
        self.law.step(|law, current| {
            // Only the law at `t` is exactly the law there; the one read is reused when `t`
            // is the FMU's time to the bit.
            if !current || t != time {
                *law = controller.evaluate(t, measurement);
            }
            controller.advance(law, h);
        });
        self.time = t + h;
        Ok(())
    }

    fn update_outputs(&mut self) {
        let (controller, time, measurement) = (&self.controller, self.time, self.measurement);
        self.law
            .compute(|law| *law = controller.evaluate(time, measurement));
    }

    const HIDDEN_STATES: &'static [&'static str] = &["integral of e"];

    /// The integral of `e` is in no output until the next step's `u`.
    fn hidden_states(&self) -> impl IntoIterator<Item = f64> {
        [self.controller.integral()]
    }

    fn validate_restored(&self) -> Result<(), ModelError> {
        self.params.validate()?;
        self.controller.params().validate()?;
        check("integral of e", self.controller.integral(), Rule::Finite)?;
        check("x", self.measurement.position, Rule::Finite)?;
        check("v", self.measurement.velocity, Rule::Finite)?;
        check("time", self.time, Rule::Finite)?;
        if let Some(held) = self.law.held() {
            held.validate()?;
        }
        self.sampling.validate()?;
        Ok(())
    }

    fn documentation() -> &'static str {
        DOCUMENTATION
    }
}

impl Clocked for PidFmu {
    const CLOCKED_IDENTIFIER: &'static str = "HddPidControllerClocked";
    const CLOCKED_DESCRIPTION: &'static str =
        "PID position controller for a hard-disk-drive actuator, the baseline of the adaptive controller, sampled at the ticks of a periodic input clock";
    const CLOCK: InputClock = InputClock {
        name: "sample",
        value_reference: SAMPLE,
        description: "The sampling instants t_k = startTime + k*1e-4 s: at each tick the law is evaluated on the inputs set in that Event Mode, u held until the next tick, and e integrated over the interval",
        interval: SAMPLE_INTERVAL,
    };
    const CLOCKED_VARIABLES: &'static [ValueReference] = &[U, E, X_REF];

    /// Integrates the held sample's `e` over the interval since it, then makes the outputs
    /// the law at the tick.
    fn clock_ticked(&mut self, t: f64) -> Result<(), ModelError> {
        let before = (self.sampling, self.controller);
        let tick = self.sampling.tick(t, SAMPLE_INTERVAL)?;
        if let (Tick::AdaptThenEvaluate { elapsed, .. }, Some(held)) = (tick, self.law.held()) {
            self.controller.advance(held, elapsed);
            if !self.controller.integral().is_finite() {
                (self.sampling, self.controller) = before;
                return Err(IntegrationError::NonFinite { t }.into());
            }
        }
        self.time = self.sampling.time(SAMPLE_INTERVAL);
        self.law.release();
        Ok(())
    }

    /// Holds the law at the tick on the inputs as set; a non-finite law is not taken.
    fn clock_update(&mut self, _t: f64) -> Result<(), ModelError> {
        let (controller, measurement, time) = (&self.controller, self.measurement, self.time);
        self.sampling.take_sample(
            &mut self.law,
            time,
            |law| *law = controller.evaluate(time, measurement),
            |held| held.validate().is_ok(),
            (),
        )
    }

    /// Only time passes; a step straight after a tick without `fmi3UpdateDiscreteStates`
    /// takes the tick's sample first.
    fn hold(&mut self, t: f64, h: f64) -> Result<(), ModelError> {
        check("communicationStepSize", h, Rule::Positive)?;
        self.clock_update(t)?;
        self.time = t + h;
        self.law.changed();
        Ok(())
    }

    fn clocked_documentation() -> &'static str {
        CLOCKED_DOCUMENTATION
    }
}

const DOCUMENTATION: &str = r#"<h1>HddPidController</h1>
<p>The "conventional PID" the paper compares its adaptive controller with, on the same
reference. The defaults Kp = Ki = Kd = 10 give the same proportional and derivative gains as the
adaptive law's &minus;k&middot;r term at k = 10, &lambda; = 1.</p>
<h2>Equations</h2>
<pre>
e = x &minus; xd,   e' = x' &minus; xd'
u = &minus;(Kp&middot;e + Ki&middot;&int;e dt + Kd&middot;e'),   |u| &le; u_max when u_max &gt; 0
</pre>
<p>The reference is xd = A&middot;sin(&omega;&middot;t) (<code>ref_amplitude</code>,
<code>ref_omega</code>), or the inputs <code>xd</code>, <code>vd</code> when
<code>external_reference</code> is true. While the limit is active the integral is held in the
direction that would wind it up further.</p>
<h2>Co-simulation</h2>
<p>A sampled-data controller under the standard's calling sequence: at each communication point
t_k set <code>x</code>, <code>v</code>, call <code>fmi2DoStep(t_k, h)</code>, get <code>u</code>.
The step evaluates the law at t_k on the inputs set before it, holds that <code>u</code> over
[t_k, t_k+h] and integrates the held error exactly. After the step, and until an input is set,
<code>u</code>, <code>e</code> and <code>x_ref</code> describe the sample at t_k (<code>u</code>
is the value held over the step just taken). After <code>fmi2SetReal</code> of an input (and
before the first step) they are the law at the current time on the inputs as set, so reading
<code>u</code> right after setting <code>x</code>, <code>v</code> gives the same number as the
step that follows holds. An FMU state includes the held evaluation.</p>
"#;

const CLOCKED_DOCUMENTATION: &str = r#"<h1>HddPidControllerClocked</h1>
<p>The PID baseline of <code>HddPidController</code> (the same law, gains and variables), with
its sampling made visible: a periodic input clock <code>sample</code> (interval 1e-4 s,
<code>intervalVariability="constant"</code>) ticks at t_k = startTime + k&middot;1e-4 s, and
<code>u</code>, <code>e</code>, <code>x_ref</code> are clocked by it. The FMU has Event Mode
and must be instantiated with <code>eventModeUsed = fmi3True</code> (FMI 3.0.2 &sect;4.4); it
refuses otherwise.</p>
<h2>Calling sequence at a tick</h2>
<ol>
<li><code>fmi3DoStep</code> up to t_k (any steps; none may pass over a tick), then
<code>fmi3EnterEventMode</code>.</li>
<li><code>fmi3SetClock(sample, active)</code>: the held error of t_(k&minus;1) is integrated over
[t_(k&minus;1), t_k], exactly as the native loop does.</li>
<li><code>fmi3SetFloat64</code> of <code>x</code>, <code>v</code> (and <code>xd</code>,
<code>vd</code> with an external reference), then <code>fmi3GetFloat64</code> of
<code>u</code>: the law at t_k on the inputs as set.</li>
<li><code>fmi3UpdateDiscreteStates</code>: that sample is taken; then
<code>fmi3EnterStepMode</code>.</li>
</ol>
<p>Between ticks, in Step Mode, only time passes: <code>u</code>, <code>e</code>,
<code>x_ref</code> hold the sample of the last tick, whatever inputs are set. The law runs at
the ticks t_k themselves, counted from startTime, so the importer may step its FMUs in any
order between them and gets the native sampled-data loop bit for bit. A
<code>fmi3DoStep</code> straight after a tick without <code>fmi3UpdateDiscreteStates</code>
takes the tick's sample first. The period is SPEC &sect;5's 1e-4 s, not a parameter, as in
<code>HddAdaptiveControllerClocked</code>.</p>
"#;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::clocked::loop_tests::{get, set};

    #[test]
    fn fmi3_rows_are_where_the_contract_says() {
        let names: Vec<_> = PidFmu::CLOCKED_VARIABLES
            .iter()
            .map(|&vr| {
                VARIABLES
                    .iter()
                    .find(|v| v.value_reference == vr)
                    .unwrap()
                    .name
            })
            .collect();
        assert_eq!(names, ["u", "e", "x_ref"]);
        assert_eq!(PidFmu::CLOCK.value_reference, 14);
        assert!(VARIABLES.iter().all(|v| v.value_reference != 14));
        assert!(PidFmu::STRUCTURAL_PARAMETERS.is_empty() && PidFmu::arrays().is_empty());
    }

    #[test]
    fn a_law_that_is_not_finite_at_a_tick_is_not_sampled() {
        let mut fmu = PidFmu::new();
        fmu.initialize(0.0, None).unwrap();
        fmu.clock_ticked(0.0).unwrap();
        set(&mut fmu, "v", 1e308); // kd·ė overflows
        let err = fmu.clock_update(0.0).unwrap_err();
        assert!(matches!(
            err,
            ModelError::Integration(IntegrationError::NonFinite { .. })
        ));
        set(&mut fmu, "v", 0.0);
        fmu.clock_update(0.0).unwrap();
        assert_eq!(fmu.sampling.phase(), Phase::Held);
    }

    #[test]
    fn a_tick_whose_integral_is_not_finite_is_refused_and_changes_nothing() {
        // Only the integral term, on e = 1e308: u = 0 at the first tick, and the integral
        // over the ticks up to 1e30 s overflows.
        let mut fmu = PidFmu::new();
        set(&mut fmu, "kp", 0.0);
        set(&mut fmu, "kd", 0.0);
        fmu.initialize(0.0, None).unwrap();
        fmu.clock_ticked(0.0).unwrap();
        set(&mut fmu, "x", 1e308);
        fmu.clock_update(0.0).unwrap();
        assert_eq!(get(&fmu, "u"), 0.0);
        let before = fmu.clone();
        let err = fmu.clock_ticked(1e30).unwrap_err();
        assert!(matches!(
            err,
            ModelError::Integration(IntegrationError::NonFinite { .. })
        ));
        assert_eq!(fmu.controller, before.controller);
        assert_eq!(fmu.sampling, before.sampling);
        // A tick on time integrates it.
        fmu.clock_ticked(SAMPLE_INTERVAL).unwrap();
        assert_eq!(fmu.controller.integral(), 1e308 * SAMPLE_INTERVAL);
    }
}
