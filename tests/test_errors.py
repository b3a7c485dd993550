"""Wrong call sequences, NULL pointers and bad values: the right status and a logged reason."""

import math
import re
from ctypes import byref, c_char_p, c_double, c_int, c_size_t, c_uint, create_string_buffer

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    fmi2CoSimulation,
    fmi2Discard,
    fmi2DoStepStatus,
    fmi2Error,
    fmi2FMUstate,
    fmi2LastSuccessfulTime,
    fmi2ModelExchange,
    fmi2OK,
    fmi2PendingStatus,
    fmi2Terminated,
)

UNKNOWN_VR = 987654


def status(call, *args):
    """The fmi2Status of a raw fmpy call; fmpy raises on anything worse than fmi2Warning."""
    try:
        return call(*args)
    except FMICallException as e:
        return e.status


def reals(*values):
    return (c_double * len(values))(*values)


def vrs(*refs):
    return (c_uint * len(refs))(*refs)


def logged(log, level, *patterns):
    """Records at `level` whose message matches every regex (case-insensitive)."""
    return [
        r for r in log.find(level) if all(re.search(p, r.message, re.IGNORECASE) for p in patterns)
    ]


def assert_logged(log, level, *patterns):
    assert logged(log, level, *patterns), (
        f"no status-{level} message matching {patterns}; log was:\n{log.dump()}"
    )


def name_pattern(name):
    """The variable's name as a word (so `m` does not match inside `parameter`)."""
    return rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])"


@pytest.fixture
def fresh(make_slave, log):
    """An instantiated, not yet initialised instance."""
    return lambda fmu, **kw: make_slave(fmu, log, **kw)


@pytest.fixture
def ready(fresh):
    """An initialised instance (stepComplete at t = 0)."""

    def make(fmu, **values):
        slave = fresh(fmu)
        fmu.initialize(slave, **values)
        return slave

    return make


# --- call sequence --------------------------------------------------------------------------


def test_do_step_before_initialization_is_an_illegal_call(any_fmu, fresh, log):
    slave = fresh(any_fmu)
    assert status(slave.fmi2DoStep, slave.component, 0.0, 1e-4, 1) == fmi2Error
    assert_logged(log, fmi2Error, "illegal call sequence", "fmi2DoStep")


def test_errors_are_logged_with_debug_logging_off(any_fmu, make_slave, log):
    slave = make_slave(any_fmu, log, logging_on=False)
    any_fmu.initialize(slave)
    slave.doStep(0.0, 1e-4)
    assert log.records == [], "nothing but errors may be logged with loggingOn = false"
    assert status(slave.fmi2DoStep, slave.component, 5.0, 1e-4, 1) == fmi2Error
    assert_logged(log, fmi2Error, "currentCommunicationPoint")


def test_do_step_in_initialization_mode_is_an_illegal_call(any_fmu, fresh, log):
    slave = fresh(any_fmu)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    assert status(slave.fmi2DoStep, slave.component, 0.0, 1e-4, 1) == fmi2Error
    assert_logged(log, fmi2Error, "illegal call sequence")


def test_calls_after_terminate_are_illegal(any_fmu, ready, log):
    slave = ready(any_fmu)
    slave.doStep(0.0, 1e-4)
    slave.terminate()
    assert status(slave.fmi2DoStep, slave.component, 1e-4, 1e-4, 1) == fmi2Error
    assert_logged(log, fmi2Error, "illegal call sequence")


def test_exit_initialization_without_enter_is_illegal(any_fmu, fresh, log):
    slave = fresh(any_fmu)
    slave.setupExperiment(startTime=0.0)
    assert status(slave.fmi2ExitInitializationMode, slave.component) == fmi2Error
    assert_logged(log, fmi2Error, "illegal call sequence")


# --- variable access ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "model_id, output", [("HddPlant", "friction"), ("HddAdaptiveController", "W_norm")]
)
def test_setting_an_output_is_refused(model_id, output, fmus, ready, log):
    fmu = fmus[model_id]
    slave = ready(fmu)
    before = fmu.get(slave, output)
    assert (
        status(slave.fmi2SetReal, slave.component, vrs(*fmu.vr(output)), 1, reals(1.0)) == fmi2Error
    )
    assert_logged(log, fmi2Error, name_pattern(output))
    assert fmu.get(slave, output) == before


@pytest.mark.parametrize("function", ["fmi2GetReal", "fmi2SetReal"])
def test_unknown_value_reference_is_refused(function, any_fmu, ready, log):
    slave = ready(any_fmu)
    call = getattr(slave, function)
    assert status(call, slave.component, vrs(UNKNOWN_VR), 1, reals(0.0)) == fmi2Error
    assert_logged(log, fmi2Error, "unknown value reference", str(UNKNOWN_VR))


def test_value_reference_of_another_type_is_refused(adaptive, ready, log):
    slave = ready(adaptive)
    # `external_reference` is a Boolean: not readable as a Real, and `u` not as a Boolean.
    (flag,) = adaptive.vr("external_reference")
    assert status(slave.fmi2GetReal, slave.component, vrs(flag), 1, reals(0.0)) == fmi2Error
    assert_logged(log, fmi2Error, str(flag))
    log.clear()
    (u,) = adaptive.vr("u")
    value = (c_int * 1)()
    assert status(slave.fmi2GetBoolean, slave.component, vrs(u), 1, value) == fmi2Error
    assert_logged(log, fmi2Error, str(u))


def test_reading_a_real_as_string_is_refused(any_fmu, ready, log):
    slave = ready(any_fmu)
    (vr,) = any_fmu.vr(any_fmu.md.modelVariables[0].name)
    out = (c_char_p * 1)()
    assert status(slave.fmi2GetString, slave.component, vrs(vr), 1, out) == fmi2Error
    assert_logged(log, fmi2Error, str(vr))


# --- parameter values -----------------------------------------------------------------------


def set_then_exit(fmu, slave, name, value):
    """Sets `name` in initialization mode; the status of whichever call refuses it first."""
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    first = status(slave.fmi2SetReal, slave.component, vrs(*fmu.vr(name)), 1, reals(value))
    if first != fmi2OK:
        return "set", first
    return "exit", status(slave.fmi2ExitInitializationMode, slave.component)


@pytest.mark.parametrize(
    "model_id, name, value",
    [
        ("HddPlant", "sigma0", math.nan),
        ("HddPlant", "m", math.inf),
        ("HddAdaptiveController", "gamma", math.nan),
        ("HddPidController", "kd", math.nan),
    ],
)
def test_non_finite_parameter_is_refused(model_id, name, value, fmus, fresh, log):
    fmu = fmus[model_id]
    where, code = set_then_exit(fmu, fresh(fmu), name, value)
    assert code == fmi2Error, f"refused at {where} with {code}"
    assert_logged(log, fmi2Error, name_pattern(name), r"nan|inf|finite")


@pytest.mark.parametrize(
    "model_id, name, value",
    [
        ("HddPlant", "m", -1.0),
        ("HddPlant", "vs", 0.0),
        ("HddAdaptiveController", "lambda", -1.0),
        ("HddAdaptiveController", "rbf_width", 0.0),
        ("HddPidController", "u_max", -5.0),
    ],
)
def test_out_of_range_parameter_is_refused(model_id, name, value, fmus, fresh, log):
    fmu = fmus[model_id]
    where, code = set_then_exit(fmu, fresh(fmu), name, value)
    assert code == fmi2Error, f"refused at {where} with {code}"
    assert_logged(log, fmi2Error, name_pattern(name))


def test_coulomb_above_stiction_is_refused_at_exit_initialization(plant, fresh, log):
    slave = fresh(plant)
    # Each value is fine on its own; only together do they break fc ≤ fs.
    where, code = set_then_exit(plant, slave, "fc", 2.0)
    assert (where, code) == ("exit", fmi2Error)
    assert_logged(log, fmi2Error, name_pattern("fc"), name_pattern("fs"))


def test_rbf_nodes_out_of_range_is_refused(adaptive, fresh, log):
    slave = fresh(adaptive)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    (vr,) = adaptive.vr("rbf_nodes")
    code = status(slave.fmi2SetInteger, slave.component, vrs(vr), 1, (c_int * 1)(0))
    if code == fmi2OK:
        code = status(slave.fmi2ExitInitializationMode, slave.component)
    assert code == fmi2Error
    assert_logged(log, fmi2Error, name_pattern("rbf_nodes"))


def test_fixed_parameter_cannot_change_after_initialization(plant, ready, log):
    slave = ready(plant)
    slave.doStep(0.0, 1e-4)
    (vr,) = plant.vr("sigma0")
    assert plant.variables["sigma0"].variability == "fixed"
    assert status(slave.fmi2SetReal, slave.component, vrs(vr), 1, reals(2e5)) == fmi2Error
    assert_logged(log, fmi2Error, name_pattern("sigma0"))
    assert plant.get(slave, "sigma0") == [1e5]


def test_non_finite_input_is_refused(plant, ready, log):
    slave = ready(plant)
    (vr,) = plant.vr("u")
    code = status(slave.fmi2SetReal, slave.component, vrs(vr), 1, reals(math.nan))
    if code == fmi2OK:
        code = status(slave.fmi2DoStep, slave.component, 0.0, 1e-4, 1)
    assert code == fmi2Error
    assert_logged(log, fmi2Error, name_pattern("u"))


# --- stepping -------------------------------------------------------------------------------


@pytest.mark.parametrize("h", [0.0, -1e-4, math.nan, math.inf])
def test_non_positive_or_non_finite_step_is_refused(h, any_fmu, ready, log):
    slave = ready(any_fmu)
    assert status(slave.fmi2DoStep, slave.component, 0.0, h, 1) == fmi2Error
    assert log.find(fmi2Error), log.dump()


def test_communication_point_must_continue_the_last_step(any_fmu, ready, log):
    slave = ready(any_fmu)
    slave.doStep(0.0, 1e-3)
    assert status(slave.fmi2DoStep, slave.component, 0.5, 1e-3, 1) == fmi2Error
    assert_logged(log, fmi2Error, r"communication point|currentCommunicationPoint")


def test_communication_points_from_k_h_or_a_running_sum_are_both_accepted(any_fmu, ready, log):
    # The two usual ways a master computes t differ by rounding only; neither is a mismatch.
    h = 1e-4
    by_product = ready(any_fmu)
    for k in range(3000):
        by_product.doStep(k * h, h)
    by_sum = ready(any_fmu)
    t = 0.0
    for _ in range(3000):
        by_sum.doStep(t, h)
        t += h
    assert 3000 * h != t, "the two time bases must actually differ for this test"
    assert log.problems() == [], log.dump()


def test_stepping_past_stop_time_is_refused(plant, fresh, log):
    slave = fresh(plant)
    plant.initialize(slave, stop_time=0.01)
    h = 1e-4
    # Reaching stopTime exactly, by 100 steps of k·h, is fine …
    for k in range(100):
        slave.doStep(k * h, h)
    assert log.problems() == [], log.dump()
    # … going beyond it is not.
    assert status(slave.fmi2DoStep, slave.component, 100 * h, h, 1) == fmi2Error
    assert_logged(log, fmi2Error, r"stop ?time")


def test_last_successful_time_is_reported_and_other_real_status_kinds_discard(any_fmu, ready, log):
    slave = ready(any_fmu)
    for k in range(7):
        slave.doStep(k * 1e-3, 1e-3)
    assert slave.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(7e-3, rel=1e-12)
    value = c_double(-1.0)
    for kind in (fmi2DoStepStatus, fmi2PendingStatus, fmi2Terminated):
        log.clear()
        code = status(slave.fmi2GetRealStatus, slave.component, kind, byref(value))
        assert code == fmi2Discard, f"kind {kind}"
        assert log.find(fmi2Discard), f"kind {kind}: no reason logged"


def test_cancel_step_and_derivative_functions_are_refused(any_fmu, ready, log):
    # None of them is declared (no async steps, no derivatives), so they answer fmi2Error.
    slave = ready(any_fmu)
    (vr,) = any_fmu.vr(next(u.variable.name for u in any_fmu.md.outputs))
    order = (c_int * 1)(1)
    out = reals(0.0)
    calls = {
        "fmi2CancelStep": (slave.component,),
        "fmi2GetRealOutputDerivatives": (slave.component, vrs(vr), 1, order, out),
        "fmi2SetRealInputDerivatives": (slave.component, vrs(vr), 1, order, out),
        "fmi2GetDirectionalDerivative": (slave.component, vrs(vr), 1, vrs(vr), 1, out, out),
    }
    for name, args in calls.items():
        log.clear()
        assert status(getattr(slave, name), *args) == fmi2Error, name
        assert log.find(fmi2Error), f"{name}: no reason logged"


# --- instantiation and logging --------------------------------------------------------------


def test_wrong_guid_is_refused_at_instantiation(any_fmu, make_slave, log):
    with pytest.raises(Exception, match="Failed to instantiate"):
        make_slave(any_fmu, log, guid="{00000000-0000-0000-0000-000000000000}")
    assert_logged(log, fmi2Error, r"guid")


def raw_instantiate(slave, log, name=b"raw", kind=fmi2CoSimulation, guid=None, callbacks=True):
    log.arm()
    function = slave._functions["fmi2Instantiate"]
    return function(
        name,
        kind,
        (guid if guid is not None else slave.guid.encode()),
        slave.unzipDirectory.encode(),
        byref(log.callbacks) if callbacks else None,
        0,
        1,
    )


def test_instantiate_refuses_model_exchange_null_name_and_null_callbacks(any_fmu, make_slave, log):
    loader = make_slave(any_fmu, log, instantiate=False)
    try:
        if any_fmu.md.modelExchange is None:
            assert raw_instantiate(loader, log, kind=fmi2ModelExchange) is None
            assert log.find(fmi2Error), "model exchange: no reason logged"
        else:  # the plant offers both interfaces (tests/test_model_exchange.py)
            component = raw_instantiate(loader, log, kind=fmi2ModelExchange)
            assert component is not None
            loader._functions["fmi2FreeInstance"](component)
        assert raw_instantiate(loader, log, name=None) is None
        assert raw_instantiate(loader, log, callbacks=False) is None
        component = raw_instantiate(loader, log)
        assert component is not None
        loader._functions["fmi2FreeInstance"](component)
    finally:
        loader.freeLibrary()


def test_debug_logging_accepts_declared_categories_only(any_fmu, ready, log):
    slave = ready(any_fmu)
    declared = [c.name for c in any_fmu.md.logCategories]
    slave.setDebugLogging(True, declared)
    with pytest.raises(FMICallException) as raised:
        slave.setDebugLogging(True, ["noSuchCategory"])
    assert raised.value.status == fmi2Error
    assert_logged(log, fmi2Error, "noSuchCategory")


# --- NULL pointers --------------------------------------------------------------------------


def test_null_arrays_are_refused_with_a_reason(plant, ready, log):
    slave = ready(plant)
    c = slave.component
    get_real = slave._functions["fmi2GetReal"]
    set_real = slave._functions["fmi2SetReal"]
    (x,) = plant.vr("x")
    (u,) = plant.vr("u")
    cases = {
        "fmi2GetReal vr=NULL": (get_real, (c, None, 1, reals(0.0))),
        "fmi2GetReal value=NULL": (get_real, (c, vrs(x), 1, None)),
        "fmi2SetReal vr=NULL": (set_real, (c, None, 1, reals(1.0))),
        "fmi2SetReal value=NULL": (set_real, (c, vrs(u), 1, None)),
        "fmi2GetFMUstate state=NULL": (slave._functions["fmi2GetFMUstate"], (c, None)),
        "fmi2DeSerializeFMUstate bytes=NULL": (
            slave._functions["fmi2DeSerializeFMUstate"],
            (c, None, 16, byref(fmi2FMUstate())),
        ),
        "fmi2SetDebugLogging categories=NULL": (
            slave._functions["fmi2SetDebugLogging"],
            (c, 1, 1, None),
        ),
        "fmi2GetRealStatus value=NULL": (
            slave._functions["fmi2GetRealStatus"],
            (c, fmi2LastSuccessfulTime, None),
        ),
    }
    for label, (function, args) in cases.items():
        log.clear()
        assert function(*args) == fmi2Error, label
        assert log.find(fmi2Error), f"{label}: no reason logged"
    # nvr = 0 asks for nothing: NULL arrays are then fine.
    assert get_real(c, None, 0, None) == fmi2OK
    assert set_real(c, None, 0, None) == fmi2OK


def test_state_functions_refuse_null_state_and_size(plant, ready, log):
    slave = ready(plant)
    c = slave.component
    state = slave.getFMUstate()
    size_function = slave._functions["fmi2SerializedFMUstateSize"]
    assert size_function(c, state, None) == fmi2Error
    assert log.find(fmi2Error)
    log.clear()
    size = c_size_t(0)
    assert size_function(c, None, byref(size)) == fmi2Error
    assert log.find(fmi2Error)
    log.clear()
    assert slave._functions["fmi2SetFMUstate"](c, None) == fmi2Error
    assert log.find(fmi2Error)
    log.clear()
    # A buffer smaller than the announced size is refused, not overrun.
    assert size_function(c, state, byref(size)) == fmi2OK and size.value > 0
    serialize = slave._functions["fmi2SerializeFMUstate"]
    buffer = create_string_buffer(1)
    assert serialize(c, state, buffer, 1) == fmi2Error
    assert log.find(fmi2Error)
    slave.freeFMUstate(state)


def test_null_instance_is_refused_and_free_of_null_is_harmless(plant, ready, log):
    slave = ready(plant)
    do_step = slave._functions["fmi2DoStep"]
    assert do_step(None, 0.0, 1e-4, 1) == fmi2Error
    assert slave._functions["fmi2GetReal"](None, vrs(0), 1, reals(0.0)) == fmi2Error
    slave._functions["fmi2FreeInstance"](None)
    # The real instance is unaffected.
    slave.doStep(0.0, 1e-4)
    assert log.problems() == [], log.dump()
