"""`HddServoLoop.ssp` as it is packaged, in four SSP engines, against the exact loop.

The engines, each on the same archive with no edit, over the paper's 10 s at h = 1e-4 s:

- libcosim (`libcosimpy`): `CosimExecution.from_ssp_file(path, step_size=100000)` (ns), a
  time-series observer on the plant's `x`, `simulate_until(10 s)`;
- ecos (`ecospy`): `EcosSimulation(step_size=1e-4, ssp_path=path)`, `init()`, `step()` and
  `get_real("plant::x")` 100 000 times;
- fmpy: `simulate_ssp(path, stop_time=10, step_size=1e-4, parameter_set=<the bound set>)`;
- FMU Manipulation Toolbox: `fmucontainer -container HddServoLoop.ssp:0.0001`, the container
  run by fmpy's `simulate_fmu` every 1 ms (the loop's signals are its locals `hddplant.x`, ...).

All four run a Jacobi schedule (both FMUs step on the other's previous outputs), so each is
the exact loop up to one step of measurement delay (test_ssp.py derives its O(h) bound).
libcosim, ecos and the container also start from the initialized outputs, so they agree with
one another to rounding; fmpy starts every connection at 0.0, so its plant misses u(0) over the
first step. The figures the README states are asserted at the precision it states them.

libcosim and ecos refuse a connection to or from the system's own connector (they read it as
one to a component with an empty name), which is why `HddServoLoop.ssp` has none; the same
system with them is `HddServoLoopPorts.ssp` (test_ssp_container.py).
"""

import time

import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd
from test_ssp_container import build_container

STEP = 1e-4
T_END = 10.0
GRID = 1e-3  # the native trace's spacing; every engine is compared on it
STRIDE = round(GRID / STEP)
PLANT_X = 2  # the plant's value reference of x (modelDescription/HddPlant.xml)


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def timed(run):
    started = time.perf_counter()
    x = run()
    return x, time.perf_counter() - started


def libcosim_x(ssp_path):
    """x at t = 0, 1e-4, …, 10 s (libcosim's time series observer records every step)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.WARNING)
    execution = CosimExecution.from_ssp_file(ssp_path=str(ssp_path), step_size=round(STEP * 1e9))
    plant = execution.slave_index_from_instance_name("plant")
    observer = CosimObserver.create_time_series(buffer_size=round(T_END / STEP) + 10)
    execution.add_observer(observer)
    observer.start_time_series(plant, PLANT_X, CosimVariableType.REAL)
    assert execution.simulate_until(round(T_END * 1e9))
    steps = round(T_END / STEP)
    # libcosimpy 0.0.6 counts the samples by their nonzero step numbers, so step 0's sample
    # never comes back: ask from step 1 and prepend x(0), the plant's x0 = 0.
    times, step_numbers, values = observer.time_series_real_samples(
        plant, PLANT_X, from_step=1, sample_count=steps
    )
    assert list(step_numbers) == list(range(1, steps + 1))
    np.testing.assert_allclose(np.array(times) * 1e-9, np.arange(1, steps + 1) * STEP, atol=1e-12)
    return np.concatenate([[0.0], values])


def ecos_x(ssp_path):
    """x at t = 0, 1e-4, …, 10 s, read after every step (ecos's CSV writer rounds to 7 digits)."""
    from ecospy import EcosSimulation

    steps = round(T_END / STEP)
    x = np.empty(steps + 1)
    with EcosSimulation(step_size=STEP, ssp_path=str(ssp_path)) as sim:
        sim.init()
        x[0] = sim.get_real("plant::x")
        for k in range(1, steps + 1):
            sim.step()
            x[k] = sim.get_real("plant::x")
        assert sim.get_time() == pytest.approx(T_END)
        sim.terminate()
    return x


def fmpy_x(ssp_path):
    """x at t = 0, 1e-4, …: fmpy's row k holds x(t_k+1), and x(0) = 0."""
    (binding,) = read_ssd(str(ssp_path)).system.parameterBindings
    (paper_set,) = binding.parameterValues
    result = simulate_ssp(str(ssp_path), stop_time=T_END, step_size=STEP, parameter_set=paper_set)
    return np.concatenate([[0.0], result["plant.x"]])


def container_x(ssp_path, tmp_path):
    """x at t = 0, 1 ms, …, 10 s from the container of the loop alone (its local hddplant.x)."""
    import fmpy

    path, _ = build_container(ssp_path, tmp_path)
    result = fmpy.simulate_fmu(str(path), stop_time=T_END, step_size=GRID, output_interval=GRID)
    np.testing.assert_allclose(result["time"], np.arange(len(result)) * GRID, atol=1e-9)
    return result["hddplant.x"]


def on_grid(x):
    """Every STRIDE-th sample of a per-step trace: the native trace's 1 ms grid."""
    return x[:: STRIDE][: round(T_END / GRID) + 1]


@pytest.fixture(scope="module")
def engines(ssp_path, tmp_path_factory):
    """{engine: (x on the 1 ms grid, wall time of the 10 s run)}."""
    runs = {
        "libcosim": lambda: on_grid(libcosim_x(ssp_path)),
        "ecos": lambda: on_grid(ecos_x(ssp_path)),
        "fmpy": lambda: on_grid(fmpy_x(ssp_path)),
        "fmucontainer": lambda: container_x(ssp_path, tmp_path_factory.mktemp("container")),
    }
    return {name: timed(run) for name, run in runs.items()}


# The README's figures ("Which artefact for which tool"): max |Δx| against the exact loop and
# RMS e = x − xd on the 1 ms grid (the exact loop's is 0.05601 there, 0.05602 over every step).
README = {
    "libcosim": ("2.7e-04", "0.05598"),
    "ecos": ("2.7e-04", "0.05598"),
    "fmpy": ("3.2e-04", "0.05606"),
    "fmucontainer": ("2.7e-04", "0.05598"),
}


@pytest.mark.parametrize("engine", list(README))
def test_engine_runs_the_packaged_ssp_within_the_jacobi_delay(engine, engines, native_10s):
    native, run = native_10s
    x, wall = engines[engine]
    assert len(x) == len(native)
    dx = x - native["x"]
    e = x - native["xd"]
    max_dx = float(np.max(np.abs(dx)))
    print(f"{engine}: 10 s in {wall:.2f} s, max|Δx| = {max_dx:.3e} m, RMS e {rms(e):.5f} "
          f"(exact loop {rms(native['e']):.5f} on the grid, {run['rms_error']:.5f} every step)")  # fmt: skip
    assert (f"{max_dx:.1e}", f"{rms(e):.5f}") == README[engine]
    assert f"{rms(native['e']):.5f}" == "0.05601"


def test_engines_that_start_from_the_initialized_outputs_agree(engines):
    """libcosim, ecos and the container run the same schedule: equal to rounding."""
    reference, _ = engines["ecos"]
    for engine in ("libcosim", "fmucontainer"):
        worst = float(np.max(np.abs(engines[engine][0] - reference)))
        print(f"|x_{engine} − x_ecos| ≤ {worst:.1e} m")
        assert worst <= 1e-10, engine
    # fmpy's first step without u(0) shows against them.
    assert float(np.max(np.abs(engines["fmpy"][0] - reference))) > 1e-6
