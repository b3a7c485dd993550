"""The FMI 3.0 FMUs in closed loop through fmpy's FMI 3.0 classes (issue 19's validation).

- The plain controllers with the plain plant, in the standard's calling sequence, equal the same
  loop through the 2.0 FMUs and the native loop (`reproduce --native`) bit for bit.
- The clocked controllers, driven in Event Mode by a master written here from the standard's
  text (`fmi3_support.run_clocked_loop`), equal the native loop bit for bit, whether the plant
  or the controller is stepped first between ticks.
- A clocked controller refuses eventModeUsed = fmi3False; `fmpy.simulate_fmu` runs each plain
  3.0 FMU (Co-Simulation, and Model Exchange for the plant) and gets what it gets from the 2.0
  FMU.
"""

from ctypes import c_double, c_int, c_uint

import fmpy
import numpy as np
import pytest
from fmi3_support import (  # noqa: F401 (fmus3, log3 and make_slave3 are fixtures)
    CLOCKED_IDS,
    CONTROLLER_FIRST,
    PLAIN_IDS,
    PLANT_FIRST,
    SAMPLE_CLOCK,
    SAMPLE_PERIOD,
    fmus3,
    log3,
    make_slave3,
    run_clocked_loop,
    run_closed_loop3,
)
from fmpy.fmi3 import fmi3Error, fmi3IntervalUnchanged
from test_closed_loop import ADAPTIVE, COMMON, STEP, STEPS, STRIDE, assert_matches_native

# Each controller: its 2.0 identifier, its clocked one, its native trace and its columns.
CONTROLLERS = {
    "adaptive": ("HddAdaptiveController", "HddAdaptiveControllerClocked", 1.0, ADAPTIVE),
    "pid": ("HddPidController", "HddPidControllerClocked", "pid", COMMON),
}


def bits(values):
    return np.asarray(values, dtype=np.float64).view(np.uint64)


def assert_same_bits(ours, theirs, what):
    """Two traces of FMU outputs, every signal of `theirs`, identical to the last bit."""
    assert set(theirs) <= set(ours), (sorted(theirs), sorted(ours))
    for name in theirs:
        a, b = np.asarray(ours[name]), np.asarray(theirs[name])
        assert a.shape == b.shape, f"{what} {name}: {a.shape} vs {b.shape}"
        differ = np.flatnonzero(bits(a) != bits(b))
        assert differ.size == 0, (
            f"{what} {name}: {differ.size} values differ, first at index {differ[0]}: "
            f"{a[differ[0]]!r} vs {b[differ[0]]!r}"
        )


def plain_loop3(fmus3, make_slave3, log3, controller_id):
    plant, controller = fmus3["HddPlant"], fmus3[controller_id]
    plant_slave = make_slave3(plant, log3, name="plant")
    controller_slave = make_slave3(controller, log3, name="controller")
    plant.initialize(plant_slave)
    controller.initialize(controller_slave)
    return run_closed_loop3(plant, plant_slave, controller, controller_slave, STEP, STEPS, STRIDE)


@pytest.mark.parametrize("law", CONTROLLERS)
def test_plain_fmi3_loop_equals_the_fmi2_loop_and_native(
    law, closed_loop, native_traces, log, fmus3, make_slave3, log3
):
    plain, _, native, columns = CONTROLLERS[law]
    fmi2 = closed_loop(plain, log, STEP, STEPS, STRIDE)
    fmi3 = plain_loop3(fmus3, make_slave3, log3, plain)
    assert_same_bits(fmi3, fmi2, f"{law}: FMI 3.0 vs FMI 2.0")
    assert_matches_native(fmi3, native_traces[native], columns)
    assert fmi3["u"][0] == 50.0  # SPEC §6
    assert log3.problems() == [], log3.dump()
    assert log.problems() == [], log.dump()


def clocked_loop(fmus3, make_slave3, log3, clocked_id, order, controller_steps):
    plant, controller = fmus3["HddPlant"], fmus3[clocked_id]
    assert controller.vr("sample") == [SAMPLE_CLOCK[clocked_id]]
    assert controller.variables["sample"].type == "Clock"
    plant_slave = make_slave3(plant, log3, name="plant")
    controller_slave = make_slave3(controller, log3, name="controller", event_mode=True)
    plant.initialize(plant_slave)
    controller.initialize(controller_slave)
    # The clock as the XML and fmi3GetIntervalDecimal give it: constant, the native period,
    # clocking the law's outputs.
    clock = controller.variables["sample"]
    assert clock.intervalVariability == "constant"
    interval, qualifier = (c_double * 1)(), (c_int * 1)()
    controller_slave.fmi3GetIntervalDecimal(controller_slave.component,
                                            (c_uint * 1)(clock.valueReference), 1, interval,
                                            qualifier)  # fmt: skip
    assert (interval[0], qualifier[0]) == (SAMPLE_PERIOD, fmi3IntervalUnchanged)
    for name in ("u", "e", "x_ref"):
        assert [v.name for v in controller.variables[name].clocks or []] == ["sample"], name
    trace = run_clocked_loop(plant, plant_slave, controller, controller_slave, STEPS, STRIDE,
                             order, controller_steps)  # fmt: skip
    return trace, controller, controller_slave


# Plant first with one controller step per interval; controller first in three, so the
# controller's clock is a sum of thirds that never lands on k·T exactly.
ORDERS = [(PLANT_FIRST, 1), (CONTROLLER_FIRST, 3)]


@pytest.mark.parametrize("order, controller_steps", ORDERS)
@pytest.mark.parametrize("law", CONTROLLERS)
def test_clocked_controller_in_event_mode_equals_native(
    law, order, controller_steps, native_traces, fmus3, make_slave3, log3
):
    _, clocked, native, columns = CONTROLLERS[law]
    trace, controller, slave = clocked_loop(fmus3, make_slave3, log3, clocked, order,
                                            controller_steps)  # fmt: skip
    assert_matches_native(trace, native_traces[native], columns)
    assert trace["u"][0] == 50.0  # SPEC §6
    if law == "adaptive":
        # The weights array beside the norm, after the last tick: W is rbf_nodes × rbf_nodes.
        (n,) = slave.getUInt64(controller.vr("rbf_nodes"))
        weights = np.array(slave.getFloat64(controller.vr("W"), nValues=n * n))
        norm = float(np.sqrt(np.sum(weights**2)))
        assert n == 5 and norm == pytest.approx(trace["W_norm"][-1], rel=1e-14)
    assert log3.problems() == [], log3.dump()


def test_the_clocked_orders_agree_bit_for_bit(fmus3, make_slave3, log3):
    # The same loop with the plant first and the controller first: the same doubles.
    _, clocked, _, _ = CONTROLLERS["adaptive"]
    first, _, _ = clocked_loop(fmus3, make_slave3, log3, clocked, PLANT_FIRST, 1)
    second, _, _ = clocked_loop(fmus3, make_slave3, log3, clocked, CONTROLLER_FIRST, 2)
    assert_same_bits(second, first, "controller first vs plant first")


@pytest.mark.parametrize("clocked_id", CLOCKED_IDS)
def test_clocked_fmu_refuses_instantiation_without_event_mode(fmus3, make_slave3, log3,
                                                              clocked_id):  # fmt: skip
    fmu = fmus3[clocked_id]
    with pytest.raises(Exception, match="Failed to instantiate"):
        make_slave3(fmu, log3, event_mode=False)
    refusals = log3.find(fmi3Error, "eventModeUsed")
    assert refusals, log3.dump()
    assert clocked_id in refusals[0].message
    # The same call with Event Mode gives an instance.
    make_slave3(fmu, log3, name="with_event_mode", event_mode=True)


# --- fmpy.simulate_fmu ------------------------------------------------------------------------

SIMULATION = {"stop_time": 0.1, "step_size": STEP, "output_interval": 1e-3}
# The plant alone is pushed by a constant force above its stiction (fs = 1.5 N), so it slides.
START_VALUES = {"HddPlant": {"u": 5.0}}


def outputs_of(fmu2):
    return [v.name for v in fmu2.md.modelVariables if v.causality == "output"]


def simulate(path, model_id, fmi_type="CoSimulation", **options):
    return fmpy.simulate_fmu(str(path), fmi_type=fmi_type,
                             start_values=START_VALUES.get(model_id, {}), **SIMULATION,
                             **options)  # fmt: skip


@pytest.mark.parametrize("model_id", PLAIN_IDS)
def test_simulate_fmu_runs_each_plain_fmi3_fmu_as_the_fmi2_one(fmus, fmus3, model_id):
    # simulate_fmu validates the model description first; then the same settings through the
    # 3.0 and the 2.0 FMU give the same doubles.
    output = outputs_of(fmus[model_id])
    fmi3 = simulate(fmus3[model_id].path, model_id, output=output)
    fmi2 = simulate(fmus[model_id].path, model_id, output=output)
    assert len(fmi3) == round(SIMULATION["stop_time"] / SIMULATION["output_interval"]) + 1
    columns = ("time", *output)
    ours, theirs = ({n: run[n] for n in columns} for run in (fmi3, fmi2))
    assert_same_bits(ours, theirs, f"simulate_fmu {model_id}")
    for name in output:
        assert np.all(np.isfinite(fmi3[name])), name
    if "u" in output:
        assert fmi3["u"][0] == 50.0  # SPEC §6, the controllers and the loop alike
    if model_id == "HddPlant":
        assert np.all(np.diff(fmi3["x"]) > 0), "u = 5 N pushes the actuator forward"


def test_simulate_fmu_runs_the_fmi3_plant_as_model_exchange(fmus, fmus3):
    output = ["x", "v"]
    exchange = simulate(fmus3["HddPlant"].path, "HddPlant", "ModelExchange", output=output,
                        relative_tolerance=1e-8)  # fmt: skip
    cosim = simulate(fmus3["HddPlant"].path, "HddPlant", output=output)
    np.testing.assert_array_equal(exchange["time"], cosim["time"])
    for name in output:
        scale = float(np.max(np.abs(cosim[name])))
        assert scale > 0
        # fmpy's CVode on the FMU's equations against the FMU's own integrator.
        np.testing.assert_allclose(exchange[name], cosim[name], rtol=0, atol=1e-5 * scale,
                                   err_msg=name)  # fmt: skip
