"""FMU state get/set, serialisation and reset: continuations must be bit-for-bit identical."""

import math
from ctypes import byref

import pytest
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import fmi2Error

STEP = 1e-3


def inputs_at(model_id, t):
    """Smooth, non-trivial inputs for each model (the controllers track their internal sine)."""
    if model_id == "HddPlant":
        return {
            "u": 2.0 * math.sin(5.0 * t) + 0.3 * math.sin(37.0 * t),
            "d_ext": 0.05 * math.cos(11.0 * t),
        }
    if model_id == "HddServoLoop":  # the loop closes itself: only its disturbance is open
        return {"d_ext": 0.5 * math.cos(11.0 * t)}
    return {"x": 0.8 * math.sin(5.0 * t + 0.3) - 0.1, "v": 4.0 * math.cos(5.0 * t + 0.3)}


def outputs_of(fmu):
    return [u.variable.name for u in fmu.md.outputs]


def run(fmu, slave, k0, steps):
    """Steps from t = k0·STEP; returns the outputs after each step."""
    names = outputs_of(fmu)
    rows = []
    for k in range(k0, k0 + steps):
        t = k * STEP
        fmu.set(slave, **inputs_at(fmu.model_id, t))
        slave.doStep(t, STEP)
        rows.append(tuple(fmu.get(slave, *names)))
    assert all(math.isfinite(v) for row in rows for v in row)
    return rows


@pytest.fixture
def started(make_slave, log):
    """`started(fmu, name="")`: an initialised instance that has run 300 steps."""

    def make(fmu, name="", **values):
        slave = make_slave(fmu, log, name=f"{fmu.model_id}{name}")
        fmu.initialize(slave, **values)
        run(fmu, slave, 0, 300)
        return slave

    return make


def test_get_and_set_state_continue_identically(any_fmu, started, log):
    slave = started(any_fmu)
    names = outputs_of(any_fmu)
    at_snapshot = any_fmu.get(slave, *names)
    state = slave.getFMUstate()
    first = run(any_fmu, slave, 300, 200)
    slave.setFMUstate(state)
    # The state holds the inputs too, so even fed-through outputs are restored.
    assert any_fmu.get(slave, *names) == at_snapshot
    second = run(any_fmu, slave, 300, 200)
    assert second == first
    slave.freeFMUstate(state)
    assert log.problems() == [], log.dump()


def test_get_state_into_an_existing_state_overwrites_it(any_fmu, started, log):
    slave = started(any_fmu)
    state = slave.getFMUstate()
    run(any_fmu, slave, 300, 100)
    # fmi2GetFMUstate with a non-NULL *FMUstate updates that state in place.
    slave.fmi2GetFMUstate(slave.component, byref(state))
    first = run(any_fmu, slave, 400, 100)
    slave.setFMUstate(state)
    assert run(any_fmu, slave, 400, 100) == first
    slave.freeFMUstate(state)
    assert log.problems() == [], log.dump()


def serialize_at_300(fmu, slave):
    state = slave.getFMUstate()
    data = slave.serializeFMUstate(state)
    again = slave.serializeFMUstate(state)
    slave.freeFMUstate(state)
    assert data == again, "serialising one state twice must give the same bytes"
    return data


def test_serialized_state_restores_the_same_instance(any_fmu, started, log):
    slave = started(any_fmu)
    data = serialize_at_300(any_fmu, slave)
    first = run(any_fmu, slave, 300, 200)
    state = slave.deSerializeFMUstate(data)
    slave.setFMUstate(state)
    slave.freeFMUstate(state)
    assert run(any_fmu, slave, 300, 200) == first
    assert log.problems() == [], log.dump()


# A parameter each model takes, set differently on the receiving instance; the state carries it.
OTHER_PARAMETERS = {
    "HddPlant": {"m": 2.0, "d_amp": 0.0},
    "HddAdaptiveController": {"lambda": 3.0, "k": 2.0},
    "HddPidController": {"kp": 1.0, "ki": 0.0},
    "HddServoLoop": {"m": 2.0, "lambda": 3.0, "sample_period": 1e-3},
}


def test_serialized_state_moves_to_another_instance(any_fmu, started, make_slave, log):
    source = started(any_fmu, "_source")
    data = serialize_at_300(any_fmu, source)
    first = run(any_fmu, source, 300, 200)
    target = make_slave(any_fmu, log, name=f"{any_fmu.model_id}_target")
    any_fmu.initialize(target, **OTHER_PARAMETERS[any_fmu.model_id])
    state = target.deSerializeFMUstate(data)
    target.setFMUstate(state)
    target.freeFMUstate(state)
    for name in OTHER_PARAMETERS[any_fmu.model_id]:
        assert any_fmu.get(target, name) == [float(any_fmu.start(name))], name
    assert run(any_fmu, target, 300, 200) == first
    assert log.problems() == [], log.dump()


def bad_buffers(data, foreign):
    middle = len(data) // 2
    return {
        "empty": b"",
        "truncated_to_half": data[:middle],
        "one_byte_short": data[:-1],
        "one_byte_long": data + b"\x00",
        "first_byte_flipped": bytes([data[0] ^ 0xFF]) + data[1:],
        "middle_byte_flipped": data[:middle] + bytes([data[middle] ^ 0x01]) + data[middle + 1 :],
        "last_byte_flipped": data[:-1] + bytes([data[-1] ^ 0x01]),
        "zeros": bytes(len(data)),
        "foreign_model": foreign,
    }


BAD_BUFFER_KINDS = list(bad_buffers(b"0123", b"x"))


@pytest.mark.parametrize("kind", BAD_BUFFER_KINDS)
@pytest.mark.parametrize("model_id", ["HddPlant", "HddAdaptiveController"])
def test_bad_serialized_state_is_refused_with_error_and_reason(kind, model_id, fmus, started, log):
    fmu = fmus[model_id]
    other = fmus["HddAdaptiveController" if model_id == "HddPlant" else "HddPlant"]
    slave = started(fmu)
    data = serialize_at_300(fmu, slave)
    foreign = serialize_at_300(other, started(other))
    bad = bad_buffers(data, foreign)[kind]
    assert bad != data
    log.clear()
    with pytest.raises(FMICallException) as raised:
        slave.deSerializeFMUstate(bad)
    assert raised.value.status == fmi2Error
    errors = log.find(fmi2Error)
    assert errors, f"no error logged for a {kind} buffer"
    assert all(r.message.strip() for r in errors)


def test_reset_returns_to_the_instantiated_state(any_fmu, make_slave, log):
    values = OTHER_PARAMETERS[any_fmu.model_id]
    slave = make_slave(any_fmu, log)
    any_fmu.initialize(slave, **values)
    first = run(any_fmu, slave, 0, 200)
    slave.reset()
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    # As after instantiation, every variable is back at its start value.
    for name in values:
        assert any_fmu.get(slave, name) == [float(any_fmu.start(name))], name
    any_fmu.set(slave, **values)
    slave.exitInitializationMode()
    assert run(any_fmu, slave, 0, 200) == first
    slave.reset()
    any_fmu.initialize(slave)
    defaults = run(any_fmu, slave, 0, 200)
    fresh = make_slave(any_fmu, log, name="fresh")
    any_fmu.initialize(fresh)
    assert run(any_fmu, fresh, 0, 200) == defaults
    assert defaults != first, "the parameters must have changed the run"
    assert log.problems() == [], log.dump()
