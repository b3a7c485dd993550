"""Bad input that needs more than one call on an instance in a given state.

A single refused call (wrong state, NULL array, unknown or wrong-type value reference, bad
value, bad step) is a row of `bad_inputs.toml`, run by `test_bad_inputs.py`; this module keeps
the cases that need logic of their own: two values valid alone but not together, a stop time,
instantiation itself, a NULL instance, states that must exist first.
"""

import re
from ctypes import byref, c_double, c_size_t, c_uint, create_string_buffer

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2CoSimulation, fmi2Error, fmi2LastSuccessfulTime, fmi2ModelExchange, fmi2OK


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


# --- logging off -----------------------------------------------------------------------------


def test_errors_are_logged_with_debug_logging_off(any_fmu, make_slave, log):
    slave = make_slave(any_fmu, log, logging_on=False)
    any_fmu.initialize(slave)
    slave.doStep(0.0, 1e-4)
    assert log.records == [], "nothing but errors may be logged with loggingOn = false"
    assert status(slave.fmi2DoStep, slave.component, 5.0, 1e-4, 1) == fmi2Error
    assert_logged(log, fmi2Error, "currentCommunicationPoint")


# --- parameter values -----------------------------------------------------------------------


def set_then_exit(fmu, slave, name, value):
    """Sets `name` in initialization mode; the status of whichever call refuses it first."""
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    first = status(slave.fmi2SetReal, slave.component, vrs(*fmu.vr(name)), 1, reals(value))
    if first != fmi2OK:
        return "set", first
    return "exit", status(slave.fmi2ExitInitializationMode, slave.component)


def test_coulomb_above_stiction_is_refused_at_exit_initialization(plant, fresh, log):
    slave = fresh(plant)
    # Each value is fine on its own; only together do they break fc ≤ fs.
    where, code = set_then_exit(plant, slave, "fc", 2.0)
    assert (where, code) == ("exit", fmi2Error)
    assert_logged(log, fmi2Error, name_pattern("fc"), name_pattern("fs"))


# --- stepping -------------------------------------------------------------------------------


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


def test_last_successful_time_is_reported(any_fmu, ready, log):
    # The other status kinds answer fmi2Discard: rows of bad_inputs.toml.
    slave = ready(any_fmu)
    for k in range(7):
        slave.doStep(k * 1e-3, 1e-3)
    assert slave.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(7e-3, rel=1e-12)
    assert log.problems() == [], log.dump()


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


def test_debug_logging_accepts_every_declared_category(any_fmu, ready, log):
    # An undeclared one is refused: a row of bad_inputs.toml.
    slave = ready(any_fmu)
    declared = [c.name for c in any_fmu.md.logCategories]
    slave.setDebugLogging(True, declared)
    assert log.problems() == [], log.dump()


# --- NULL pointers --------------------------------------------------------------------------


def test_null_arrays_are_fine_when_nothing_is_asked_for(any_fmu, ready, log):
    # NULL arrays with nvr > 0 are refused: rows of bad_inputs.toml.
    slave = ready(any_fmu)
    c = slave.component
    for name in ("fmi2GetReal", "fmi2SetReal", "fmi2GetInteger", "fmi2GetBoolean"):
        assert slave._functions[name](c, None, 0, None) == fmi2OK, name
    assert log.problems() == [], log.dump()


def test_state_functions_refuse_a_null_size_and_a_short_buffer(plant, ready, log):
    # A NULL state is refused: rows of bad_inputs.toml. These need a real state.
    slave = ready(plant)
    c = slave.component
    state = slave.getFMUstate()
    size_function = slave._functions["fmi2SerializedFMUstateSize"]
    assert size_function(c, state, None) == fmi2Error
    assert_logged(log, fmi2Error, "null")
    log.clear()
    # A buffer smaller than the announced size is refused, not overrun.
    size = c_size_t(0)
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
