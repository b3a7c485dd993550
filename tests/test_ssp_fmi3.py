"""`fmi3/HddServoLoop.ssp`, the loop over the plain FMI 3.0 FMUs, and those FMUs alone, in ecos.

The archive is `HddServoLoop.ssp`'s system (the loop alone, no system connectors) over
`fmi3/HddPlant.fmu` and `fmi3/HddAdaptiveController.fmu`, less the structural parameter
`rbf_nodes` (SSP 1.0 has no Configuration Mode to set it in; it keeps the paper's 5).

- ecos (`ecospy`, which loads FMI 3.0 Co-Simulation FMUs) runs it as test_ssp_engines.py runs
  the 2.0 one: the same Jacobi schedule from the initialized outputs, so the same figures
  against the exact loop, and the 2.0 archive's run to the last bit.
- FMU Manipulation Toolbox's `fmucontainer` embeds the two 3.0 FMUs in its (FMI 2.0) container
  ("Try to embed FMU-3 into container FMI-2."); fmpy runs the container as the 2.0 one.
- Each plain 3.0 FMU alone in ecos (an `EcosSimulationStructure` of one model) gives what the
  2.0 FMU gives there, and the 3.0 `HddServoLoop.fmu` is the native loop bit for bit.

fmpy's SSP runner (`simulate_ssp`) and libcosim take FMI 2.0 FMUs only, so neither runs here.
"""

import zipfile
from pathlib import Path
from xml.etree import ElementTree

import fmpy
import numpy as np
import pytest
from fmi3_support import fmus3  # noqa: F401 (a fixture)
from fmpy.ssp.ssd import read_ssd
from test_servo_loop import assert_bitwise
from test_servo_loop import ecos_run as ecos_loop_run
from test_ssp_engines import README, container_x, ecos_x, on_grid, rms, timed

SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
CONNECTIONS = {("controller", "u", "plant", "u"), ("plant", "x", "controller", "x"),
               ("plant", "v", "controller", "v")}  # fmt: skip
ALONE_STEPS = 2000  # 0.2 s at 1e-4 s for each FMU alone
ALONE_INPUT = 0.25  # every Real input of an FMU run alone


@pytest.fixture(scope="session")
def ssp3_path(fmu_dir):
    path = Path(fmu_dir) / "fmi3" / "HddServoLoop.ssp"
    if not path.is_file():
        pytest.fail(f"{path} missing; run `cargo xtask package-fmu`", pytrace=False)
    return path


def embedded_descriptions(ssp):
    """{element: (its FMU's fmiVersion, {variable: causality}, {connector: kind})} of the
    archive's components."""
    out = {}
    with zipfile.ZipFile(ssp) as archive:
        root = ElementTree.fromstring(archive.read("SystemStructure.ssd"))
        for component in root.iter(f"{SSD}Component"):
            assert component.get("type") == "application/x-fmu-sharedlibrary"
            with zipfile.ZipFile(archive.open(component.get("source"))) as fmu:
                md = ElementTree.fromstring(fmu.read("modelDescription.xml"))
            variables = {v.get("name"): v.get("causality") for v in md.find("ModelVariables")}
            connectors = {c.get("name"): c.get("kind") for c in component.iter(f"{SSD}Connector")}
            out[component.get("name")] = (md.get("fmiVersion"), variables, connectors)
    return out


def test_fmi3_ssp_is_the_loop_over_the_fmi3_fmus(ssp3_path):
    ssd = read_ssd(str(ssp3_path))  # validates against the SSP 1.0 schema
    assert ssd.system.connectors == []
    wired = {(c.startElement, c.startConnector, c.endElement, c.endConnector)
             for c in ssd.system.connections}  # fmt: skip
    assert wired == CONNECTIONS
    parts = embedded_descriptions(ssp3_path)
    assert sorted(parts) == ["controller", "plant"]
    for element, (version, variables, connectors) in parts.items():
        assert version == "3.0", element
        # Each connector is the FMU's variable of that causality; the structural parameter
        # and the independent time are none.
        assert {n: variables.get(n) for n in connectors} == connectors, element
        assert "time" not in connectors and variables["time"] == "independent"
    assert parts["controller"][1]["rbf_nodes"] == "structuralParameter"
    assert "rbf_nodes" not in parts["controller"][2]
    for start, output, end, input_ in CONNECTIONS:
        assert parts[start][1][output] == "output" and parts[end][1][input_] == "input"
    (binding,) = ssd.system.parameterBindings
    (paper_set,) = binding.parameterValues
    names = {p.name for p in paper_set.parameters}
    assert "controller.lambda" in names and "controller.rbf_nodes" not in names


@pytest.fixture(scope="module")
def engines3(ssp3_path, ssp_path, tmp_path_factory):
    """{engine: (x on the 1 ms grid, wall time)} for the 3.0 archive, and ecos on the 2.0 one."""
    runs = {
        "ecos": lambda: on_grid(ecos_x(ssp3_path)),
        "fmucontainer": lambda: container_x(ssp3_path, tmp_path_factory.mktemp("container3")),
        "ecos, FMI 2.0": lambda: on_grid(ecos_x(ssp_path)),
    }
    return {name: timed(run) for name, run in runs.items()}


@pytest.mark.parametrize("engine", ["ecos", "fmucontainer"])
def test_engine_runs_the_fmi3_ssp_with_the_fmi2_figures(engine, engines3, native_10s):
    native, run = native_10s
    x, wall = engines3[engine]
    assert len(x) == len(native)
    max_dx = float(np.max(np.abs(x - native["x"])))
    e = x - native["xd"]
    print(f"{engine} (FMI 3.0): 10 s in {wall:.2f} s, max|Δx| = {max_dx:.3e} m, "
          f"RMS e {rms(e):.5f} (exact loop {rms(native['e']):.5f} on the grid)")  # fmt: skip
    assert (f"{max_dx:.1e}", f"{rms(e):.5f}") == README[engine]


def test_fmi3_ssp_runs_as_the_fmi2_ssp(engines3):
    """The same schedule over FMUs that compute the same: ecos gives both archives' x to the
    last bit, and the container of the 3.0 FMUs agrees with it to rounding."""
    reference, _ = engines3["ecos, FMI 2.0"]
    assert_bitwise("ecos, 3.0 vs 2.0 archive", engines3["ecos"][0], reference)
    worst = float(np.max(np.abs(engines3["fmucontainer"][0] - reference)))
    print(f"|x_fmucontainer(3.0) − x_ecos(2.0)| ≤ {worst:.1e} m")
    assert worst <= 1e-10


def ecos_alone(path, inputs, outputs):
    """Every output of the FMU alone in ecos at initialization and after each of ALONE_STEPS
    steps of 1e-4 s, with each input set to ALONE_INPUT after initialization."""
    from ecospy import EcosSimulation, EcosSimulationStructure

    structure = EcosSimulationStructure()
    structure.add_model("fmu", str(path))
    out = np.empty((ALONE_STEPS + 1, len(outputs)))
    with EcosSimulation(structure=structure, step_size=1e-4) as sim:
        sim.init()
        for name in inputs:
            sim.set_real(f"fmu::{name}", ALONE_INPUT)
        for k in range(ALONE_STEPS + 1):
            if k:
                sim.step()
            out[k] = [sim.get_real(f"fmu::{name}") for name in outputs]
        sim.terminate()
    return out


@pytest.mark.parametrize("model_id", ["HddPlant", "HddAdaptiveController", "HddPidController"])
def test_each_plain_fmi3_fmu_alone_in_ecos_is_the_fmi2_fmu(model_id, fmus, fmus3):
    fmu2, fmu3 = fmus[model_id], fmus3[model_id]
    scalars = [v for v in fmu3.md.modelVariables if v.type == "Float64" and not v.dimensions]
    inputs = [v.name for v in scalars if v.causality == "input"]
    outputs = [v.name for v in scalars if v.causality == "output"]
    assert inputs and outputs
    assert outputs == [v.name for v in fmu2.md.modelVariables if v.causality == "output"]
    # The 3.0 FMU answers its independent variable: ecos loaded the 3.0 one, not the 2.0 one.
    ours = ecos_alone(fmu3.path, inputs, outputs + ["time"])
    np.testing.assert_allclose(ours[:, -1], np.arange(ALONE_STEPS + 1) * 1e-4, atol=1e-12)
    ours = ours[:, :-1]
    theirs = ecos_alone(fmu2.path, inputs, outputs)
    moved = [n for i, n in enumerate(outputs) if np.ptp(ours[:, i]) > 0]
    print(f"{model_id} alone in ecos: {ALONE_STEPS} steps, outputs that moved: {moved}")
    assert moved, "the run exercised the FMU"
    for i, name in enumerate(outputs):
        assert_bitwise(f"{model_id}.{name}", ours[:, i], theirs[:, i])


def test_fmi3_loop_fmu_alone_in_ecos_is_the_native_loop(fmus3, native_10s):
    native, _ = native_10s
    loop = fmus3["HddServoLoop"]
    assert fmpy.read_model_description(str(loop.path)).fmiVersion == "3.0"
    by_ecos = ecos_loop_run(loop, 1e-4)
    for name in ("x", "u"):
        assert_bitwise(f"ecos FMI 3.0 loop {name}", by_ecos[name][::10], native[name])
