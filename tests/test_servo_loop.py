"""`HddServoLoop.fmu`, the paper's closed loop in one FMU, in three importers: fmpy, libcosim, ecos.

Each runs the FMU alone over the paper's 10 s with one communication step for every sampling
period (h = T_s = 1e-4 s) and with h = 10·T_s (the FMU samples inside the step), and must give
the native loop (`closed_loop::run`, the `reproduce --native` trace on its 1 ms grid) bit for bit:
the loop FMU samples at the absolute instants k·T_s whatever the importer's clock says.

- fmpy: `simulate_fmu(path, stop_time=10, step_size=h, output_interval=h)`;
- libcosim: `CosimExecution.from_step_size(h in ns)`, `add_local_slave(CosimLocalSlave(path))`,
  a time-series observer, `simulate_until(10 s)`;
- ecos: an `EcosSimulationStructure` with the one model, `step()` and `get_real("loop::x")`.
"""

import time

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import fmi2Error

T_END = 10.0
PERIOD = 1e-4
GRID = 1e-3  # the native trace's spacing
SIGNALS = ("x", "u")  # compared in every engine; fmpy compares every native column too
NATIVE_COLUMNS = {"x": "x", "x_ref": "xd", "e": "e", "u": "u", "W_norm": "W_norm",
                  "sigma_hat": "sigma_hat", "m_hat": "m_hat", "phi_hat": "phi_hat", "z": "z"}  # fmt: skip


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.fixture(scope="module")
def loop_fmu(fmus):
    return fmus["HddServoLoop"]


def fmpy_run(loop_fmu, h, stop_time=T_END, **start_values):
    """{signal: values at t = 0, h, …} from fmpy.simulate_fmu."""
    result = fmpy.simulate_fmu(str(loop_fmu.path), stop_time=stop_time, step_size=h,
                               output_interval=h, start_values=start_values,
                               output=list(NATIVE_COLUMNS))  # fmt: skip
    assert len(result) == round(stop_time / h) + 1
    return {name: result[name] for name in NATIVE_COLUMNS}


def libcosim_run(loop_fmu, h):
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    log_output_level(CosimLogLevel.WARNING)
    steps = round(T_END / h)
    execution = CosimExecution.from_step_size(step_size=round(h * 1e9))
    index = execution.add_local_slave(CosimLocalSlave(fmu_path=str(loop_fmu.path),
                                                      instance_name="loop"))  # fmt: skip
    observer = CosimObserver.create_time_series(buffer_size=steps + 10)
    execution.add_observer(observer)
    refs = dict(zip(SIGNALS, loop_fmu.vr(*SIGNALS), strict=True))
    for vr in refs.values():
        observer.start_time_series(index, vr, CosimVariableType.REAL)
    assert execution.simulate_until(round(T_END * 1e9))
    out = {}
    for name, vr in refs.items():
        # libcosimpy 0.0.6 never returns step 0's sample (it counts samples by nonzero step
        # numbers): steps 1… here, the initialized value from fmpy's run below.
        _, step_numbers, values = observer.time_series_real_samples(index, vr, from_step=1,
                                                                    sample_count=steps)  # fmt: skip
        assert list(step_numbers) == list(range(1, steps + 1)), name
        out[name] = np.array(values)
    return out


def ecos_run(loop_fmu, h):
    from ecospy import EcosSimulation, EcosSimulationStructure

    steps = round(T_END / h)
    out = {name: np.empty(steps + 1) for name in SIGNALS}
    structure = EcosSimulationStructure()
    structure.add_model("loop", str(loop_fmu.path))
    with EcosSimulation(structure=structure, step_size=h) as sim:
        sim.init()
        for k in range(steps + 1):
            if k:
                sim.step()
            for name in SIGNALS:
                out[name][k] = sim.get_real(f"loop::{name}")
        assert sim.get_time() == pytest.approx(T_END)
        sim.terminate()
    return out


def assert_bitwise(name, values, expected):
    values, expected = np.asarray(values), np.asarray(expected)
    assert values.shape == expected.shape, name
    differ = np.flatnonzero(values.view(np.uint64) != expected.view(np.uint64))
    assert differ.size == 0, (f"{name}: {differ.size} samples differ, first at {differ[0]}: "
                              f"{values[differ[0]]!r} vs {expected[differ[0]]!r}")  # fmt: skip


@pytest.mark.parametrize("periods", [1, 10])
def test_fmpy_libcosim_and_ecos_run_the_native_loop_bit_for_bit(loop_fmu, native_10s, periods):
    native, run = native_10s
    h = periods * PERIOD
    stride = round(GRID / h)
    started = time.perf_counter()
    by_fmpy = fmpy_run(loop_fmu, h)
    walls = {"fmpy": time.perf_counter() - started}
    for name, column in NATIVE_COLUMNS.items():
        assert_bitwise(f"fmpy {name}", by_fmpy[name][::stride], native[column])
    for engine, runner in [("libcosim", libcosim_run), ("ecos", ecos_run)]:
        started = time.perf_counter()
        result = runner(loop_fmu, h)
        walls[engine] = time.perf_counter() - started
        for name in SIGNALS:
            series = result[name]
            if engine == "libcosim":
                series = np.concatenate([[by_fmpy[name][0]], series])
            assert_bitwise(f"{engine} {name}", series[::stride], native[name])
    e = by_fmpy["x"][::stride] - native["xd"]
    print(f"h = {h:g}: " + ", ".join(f"{k} {v:.2f} s" for k, v in walls.items())
          + f"; max|Δx| 0, RMS e {rms(e):.5f} on the grid")  # fmt: skip
    if periods == 1:
        # Every sample, as the native loop's own figure is taken.
        assert rms(by_fmpy["e"]) == pytest.approx(run["rms_error"], rel=1e-12)
        assert f"{rms(by_fmpy['e']):.5f}" == "0.05602"


def test_the_pid_loop_is_the_native_pid_loop(loop_fmu, native_traces):
    native = native_traces["pid"]
    by_fmpy = fmpy_run(loop_fmu, GRID, stop_time=1.0, controller=1)
    for name in ("x", "x_ref", "e", "u", "z"):
        assert_bitwise(name, by_fmpy[name], native[NATIVE_COLUMNS[name]])
    # The PID has no estimates.
    assert not np.any(by_fmpy["W_norm"]) and not np.any(by_fmpy["phi_hat"])


def test_a_step_of_no_whole_number_of_periods_is_refused_with_its_reason(
    loop_fmu, make_slave, log
):
    slave = make_slave(loop_fmu, log)
    loop_fmu.initialize(slave)
    slave.doStep(0.0, 2 * PERIOD)
    log.clear()
    status = slave._functions["fmi2DoStep"](slave.component, 2 * PERIOD, 1.5 * PERIOD, 1)
    assert status == fmi2Error
    assert log.find(fmi2Error, "communicationStepSize", "whole number of sampling periods"), (
        log.dump()
    )


def test_the_sampling_period_is_a_parameter(loop_fmu, closed_loop, log):
    """T_s = 1 ms: the three FMUs in the standard's sequence at h = 1 ms, bit for bit (that
    master is the native loop at any h, test_closed_loop.py), at h = T_s and h = 5·T_s."""
    three = closed_loop("HddAdaptiveController", log, GRID, 1000, 1)
    for h, stride in [(GRID, 1), (5 * GRID, 5)]:
        one = fmpy_run(loop_fmu, h, stop_time=1.0, sample_period=GRID)
        for name in ("x", "u", "e"):
            assert_bitwise(f"{name} at h = {h:g}", one[name], three[name][::stride])
    fine = fmpy_run(loop_fmu, GRID, stop_time=1.0)
    assert np.max(np.abs(one["x"] - fine["x"][::5])) > 1e-6, "the period reached the loop"
