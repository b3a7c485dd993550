"""The SSP in a third-party tool: FMU Manipulation Toolbox builds one FMU from it.

`fmucontainer -container HddServoLoopPorts.ssp:0.0001` (the pinned `fmu-manipulation-toolbox`,
its linux64 runtime) reads the archive's `SystemStructure.ssd` (the only SSD it reads) and makes
a container FMU that embeds both FMUs and steps them every 1e-4 s. Its interface is the system's
connectors: inputs `d_ext`, `xd`, `vd`, `ad`, outputs every plant and controller output. From
`HddServoLoop.ssp` (the loop alone, which every engine loads) it builds a container with no
inputs or outputs (it turns its automatic wiring off for an SSP and reports the open inputs as
not connected; they keep their start values, 0), whose run test_ssp_engines.py measures. What its runtime does, measured below: after
initialization it copies every output to the inputs wired to it, then each internal step sets
the inputs, steps both FMUs, reads their outputs and copies them along the connections, i.e. a
Jacobi schedule. Unlike fmpy's SSP runner it starts from the initialized outputs, so the plant
gets u(0) over the first step; what remains against the exact loop is the one step of
measurement delay (test_ssp.py derives its size).

The container does not read the SSD's parameter binding; the FMUs' start values are the
paper's values (test_ssp.py checks the bound set against them), so it runs the paper's loop.
"""

import shutil
import subprocess
import sys
import time
from pathlib import Path

import fmpy
import numpy as np
import pytest
from conftest import Fmu, LogCollector
from fmpy.validation import validate_fmu

INTERNAL_STEP = 1e-4  # the container's step, as given to fmucontainer
T_END = 10.0  # the paper's experiment (SPEC §5)
SYSTEM_INPUTS = ("d_ext", "xd", "vd", "ad")
PLANT_OUTPUTS = ("x", "v", "friction", "z")
CONTROLLER_OUTPUTS = ("u", "e", "r", "x_ref", "W_norm", "sigma_hat", "m_hat", "phi_hat")
# The container runtime (2.0) logs three lines at start-up under the category "Error", the
# second with status fmi2Error although nothing failed (every call returns fmi2OK). These
# are tolerated, nothing else.
RUNTIME_BANNER = [
    (1, "FMUContainer 'V2.0'"),
    (3, "Solver configure...."),
    (1, "Container use PARALLEL mode with MONO thread."),
]


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def build_container(ssp, work):
    """`fmucontainer -container <ssp>:1e-4` in `work`; returns (container path, its report)."""
    shutil.copy(ssp, work / ssp.name)
    fmucontainer = Path(sys.executable).parent / "fmucontainer"
    command = [str(fmucontainer), "-container", f"{ssp.name}:{INTERNAL_STEP:g}",
               "-fmu-directory", str(work)]  # fmt: skip
    started = time.perf_counter()
    done = subprocess.run(command, cwd=work, capture_output=True, text=True)
    print(f"$ {' '.join(command)}  ({time.perf_counter() - started:.2f} s)")
    report = done.stdout + done.stderr
    path = work / ssp.with_suffix(".fmu").name
    assert done.returncode == 0 and path.is_file(), report
    return path, report


@pytest.fixture(scope="module")
def container(ssp_ports_path, tmp_path_factory):
    """The container FMU of `HddServoLoopPorts.ssp`, and fmucontainer's report."""
    return build_container(ssp_ports_path, tmp_path_factory.mktemp("container"))


@pytest.fixture(scope="module")
def container_fmu(container, tmp_path_factory):
    path, _ = container
    unzipdir = Path(fmpy.extract(str(path), str(tmp_path_factory.mktemp("container_fmu"))))
    md = fmpy.read_model_description(str(unzipdir), validate=False)
    return Fmu(md.coSimulation.modelIdentifier, path, unzipdir, md,
               {v.name: v for v in md.modelVariables})  # fmt: skip


@pytest.fixture
def simulate(container_fmu, make_slave):
    """`simulate(stop_time, step, inputs)`: fmpy.simulate_fmu on a fresh container instance,
    sampled every communication step; fails on any logged warning or error but the banner."""

    def run(stop_time, step, inputs=None):
        log = LogCollector()
        slave = make_slave(container_fmu, log, name="container", logging_on=False)
        result = fmpy.simulate_fmu(
            str(container_fmu.unzipdir),
            model_description=container_fmu.md,
            fmu_instance=slave,
            stop_time=stop_time,
            step_size=step,
            output_interval=step,
            input=inputs,
            terminate=True,
        )
        problems = [(r.status, r.message) for r in log.at_least(1)]
        assert [p for p in problems if p not in RUNTIME_BANNER] == [], log.dump()
        return result

    return run


def test_fmucontainer_finds_every_port_wired(container):
    _, report = container
    print(report)
    lines = report.splitlines()
    assert not [line for line in lines if line.startswith("ERROR")], report
    assert not [line for line in lines if "not connected" in line], report


def test_container_fmu_is_valid_with_the_systems_interface(container):
    path, _ = container
    assert validate_fmu(str(path)) == []
    md = fmpy.read_model_description(str(path), validate=True)
    by_causality = {}
    for variable in md.modelVariables:
        by_causality.setdefault(variable.causality, []).append(variable.name)
    assert sorted(by_causality["input"]) == sorted(SYSTEM_INPUTS)
    assert sorted(by_causality["output"]) == sorted(PLANT_OUTPUTS + CONTROLLER_OUTPUTS)
    assert md.coSimulation is not None


def jacobi_master(fmus, make_slave, log, stop_time, d_ext=0.0):
    """The container's schedule, written from the FMI side with fmpy (module docstring).

    Returns every output after every internal step, with the initialized outputs first, as the
    rows of fmpy.simulate_fmu are.
    """
    plant, controller = fmus["HddPlant"], fmus["HddAdaptiveController"]
    p = make_slave(plant, log, name="plant")
    c = make_slave(controller, log, name="controller")
    plant.initialize(p)
    controller.initialize(c)
    p_out, c_out = plant.vr(*PLANT_OUTPUTS), controller.vr(*CONTROLLER_OUTPUTS)
    y = p.getReal(p_out)
    c.setReal(controller.vr("x", "v"), y[:2])
    w = c.getReal(c_out)
    rows = [(*y, *w)]
    for k in range(round(stop_time / INTERNAL_STEP)):
        t = k * INTERNAL_STEP
        p.setReal(plant.vr("u", "d_ext"), [w[0], d_ext])
        c.setReal(controller.vr("x", "v"), y[:2])
        p.doStep(currentCommunicationPoint=t, communicationStepSize=INTERNAL_STEP)
        c.doStep(currentCommunicationPoint=t, communicationStepSize=INTERNAL_STEP)
        y, w = p.getReal(p_out), c.getReal(c_out)
        rows.append((*y, *w))
    columns = zip(*rows, strict=True)
    return dict(zip(PLANT_OUTPUTS + CONTROLLER_OUTPUTS, map(np.array, columns), strict=True))


def assert_same(result, reference):
    for name, expected in reference.items():
        assert len(result[name]) == len(expected), name
        diff = np.abs(result[name] - expected)
        worst = int(np.argmax(diff))
        assert diff[worst] <= 1e-12, f"{name}: |container − master| = {diff[worst]:.3e} at {worst}"


def test_container_runs_a_jacobi_schedule_from_the_initialized_outputs(
    simulate, fmus, make_slave, log
):
    result = simulate(1.0, INTERNAL_STEP)
    np.testing.assert_allclose(np.diff(result["time"]), INTERNAL_STEP, atol=1e-12)
    assert_same(result, jacobi_master(fmus, make_slave, log, 1.0))
    assert log.problems() == [], log.dump()


def test_system_input_d_ext_reaches_the_plant(simulate, fmus, make_slave, log):
    """A constant 0.5 N on the container's `d_ext` gives the master's run with that force."""
    columns = [("time", np.float64)] + [(name, np.float64) for name in SYSTEM_INPUTS]
    force = np.array([(0.0, 0.5, 0.0, 0.0, 0.0), (1.0, 0.5, 0.0, 0.0, 0.0)], dtype=columns)
    result = simulate(0.1, INTERNAL_STEP, inputs=force)
    assert_same(result, jacobi_master(fmus, make_slave, log, 0.1, d_ext=0.5))
    unforced = simulate(0.1, INTERNAL_STEP)
    assert np.max(np.abs(result["x"] - unforced["x"])) > 1e-6


def test_container_over_the_papers_10_s_is_the_exact_loop_within_the_jacobi_delay(
    simulate, native_10s
):
    """Figures of the README's SSP section, at the precision it states them.

    Measured: max |Δx| 2.8e-4 m over 10 s, RMS error (x − xd on the 1 ms grid) 0.05598 through
    the container against the exact loop's 0.05602 (every step; 0.05601 on the same grid).
    fmpy steps the container every 1 ms, the container its FMUs every 1e-4 s.
    """
    native, run = native_10s
    started = time.perf_counter()
    result = simulate(T_END, 1e-3)
    wall = time.perf_counter() - started
    assert len(result) == len(native)
    np.testing.assert_allclose(result["time"], native["t"], atol=1e-9)
    dx = result["x"] - native["x"]
    e = result["x"] - native["xd"]
    max_dx = float(np.max(np.abs(dx)))
    print(f"container, 10 s in {wall:.2f} s: max|Δx| = {max_dx:.3e} m, RMS e {rms(e):.5f} "
          f"(native {run['rms_error']:.5f} every step, {rms(native['e']):.5f} on the grid)")  # fmt: skip
    assert f"{max_dx:.0e}" == "3e-04"
    assert f"{rms(e):.5f}" == "0.05598"
    assert f"{run['rms_error']:.5f}" == "0.05602"
    assert f"{rms(native['e']):.5f}" == "0.05601"
