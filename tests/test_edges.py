"""Claims made in the README and the FMUs' documentation that sit on an edge, tested at the edge.

- Every parameter of every FMU is `fixed`: declared so, and refused after initialization.
- The relative tolerance given to `fmi2SetupExperiment` reaches the plant's integrator.
- A communication point matches the instance's time to within 1e-9·max(1, |t|), no further.
"""

import math
from ctypes import c_double, c_int

import numpy as np
import pytest
from fmpy.fmi2 import fmi2Error, fmi2OK
from test_errors import assert_logged, name_pattern, status, vrs
from test_simulate import PLANT_DEFAULTS, radau


def _typed_value(variable):
    """A valid value of the variable's type: its own start value."""
    if variable.type == "Boolean":
        return variable.start in (True, "true", "1", 1)
    if variable.type == "Integer":
        return int(variable.start)
    return float(variable.start)


@pytest.mark.parametrize("model_id", ["HddPlant", "HddAdaptiveController", "HddPidController"])
def test_every_parameter_is_fixed_and_refused_after_initialization(model_id, fmus, make_slave, log):
    fmu = fmus[model_id]
    parameters = [v for v in fmu.md.modelVariables if v.causality == "parameter"]
    assert parameters, "the FMU declares parameters"
    assert [v.name for v in parameters if v.variability != "fixed"] == []
    slave = make_slave(fmu, log)
    fmu.initialize(slave)
    for variable in parameters:
        log.clear()
        value = _typed_value(variable)
        vr = vrs(variable.valueReference)
        if variable.type == "Boolean":
            call, values = slave.fmi2SetBoolean, (c_int * 1)(int(value))
        elif variable.type == "Integer":
            call, values = slave.fmi2SetInteger, (c_int * 1)(value)
        else:
            call, values = slave.fmi2SetReal, (c_double * 1)(value)
        # Even the value it already has: a fixed parameter is not written after initialization.
        assert status(call, slave.component, vr, 1, values) == fmi2Error, variable.name
        assert_logged(log, fmi2Error, name_pattern(variable.name), "fixed")
        # Back to a clean, initialised instance for the next parameter.
        slave.fmi2Reset(slave.component)
        fmu.initialize(slave)


# --- the importer's tolerance --------------------------------------------------------------


def _plant_run(plant, slave, tolerance, step, steps):
    """The plant under u_k = 2·sin(5·t_k) held per step; returns the state after each step."""
    plant.initialize(slave, tolerance=tolerance)
    states, t = [], 0.0
    for _ in range(steps):
        plant.set(slave, u=2.0 * math.sin(5.0 * t))
        slave.doStep(t, step)
        t += step
        states.append(plant.get(slave, "x", "v", "z"))
    return np.array(states)


def _reference(step, steps):
    y, out = [0.0, 0.0, 0.0], []
    for k in range(steps):
        t = k * step
        y = radau(y, t, t + step, 2.0 * math.sin(5.0 * t), PLANT_DEFAULTS).y[:, -1]
        out.append(y)
    return np.array(out)


def test_setup_experiment_tolerance_reaches_the_integrator(plant, make_slave, log):
    step, steps = 1e-2, 100
    reference = _reference(step, steps)
    errors = {}
    for tolerance in (1e-3, None, 1e-6, 1e-9):
        slave = make_slave(plant, log, name=f"tol{tolerance}")
        states = _plant_run(plant, slave, tolerance, step, steps)
        errors[tolerance] = np.max(np.abs(states[:, 0] - reference[:, 0]))
    # No tolerance means the plant's own 1e-6: identical runs, bit for bit.
    assert errors[None] == errors[1e-6]
    # Each tighter setting gives a strictly more accurate x, against an independent solver.
    assert errors[1e-3] > 10 * errors[1e-6] > 0, errors
    assert errors[1e-6] > 10 * errors[1e-9], errors
    assert log.problems() == [], log.dump()


def test_a_non_positive_tolerance_is_refused_with_a_reason(plant, make_slave, log):
    slave = make_slave(plant, log)
    code = status(
        slave.fmi2SetupExperiment, slave.component, 1, c_double(-1e-6), c_double(0.0), 0,
        c_double(0.0),
    )  # fmt: skip
    assert code == fmi2Error
    assert_logged(log, fmi2Error, "tolerance")


# --- communication-point matching -----------------------------------------------------------


@pytest.mark.parametrize("start", [0.0, 1e3])
@pytest.mark.parametrize(
    "offset, accepted",
    [(0.5, True), (-0.5, True), (2.0, False), (-2.0, False)],
    ids=["+0.5tol", "-0.5tol", "+2tol", "-2tol"],
)
def test_communication_point_tolerance_edge(start, offset, accepted, plant, make_slave, log):
    tolerance = 1e-9 * max(1.0, abs(start))
    slave = make_slave(plant, log)
    plant.initialize(slave, start_time=start)
    step = 1e-3
    assert status(slave.fmi2DoStep, slave.component, c_double(start), c_double(step), 1) == fmi2OK
    t = start + step + offset * tolerance
    code = status(slave.fmi2DoStep, slave.component, c_double(t), c_double(step), 1)
    if accepted:
        assert code == fmi2OK, log.dump()
        assert log.problems() == [], log.dump()
    else:
        assert code == fmi2Error
        assert_logged(log, fmi2Error, "communication point|current time|time")
