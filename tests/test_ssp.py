"""`HddServoLoop.ssp` (SSP 1.0) is valid, runs in fmpy.ssp, and closes the paper's loop.

`HddServoLoop.ssp` is the loop alone (no connector on the system, which libcosim and ecos
refuse; test_ssp_engines.py runs it in four engines); `HddServoLoopPorts.ssp` is the same system
with the open inputs and every output as the system's own connectors (test_ssp_container.py).

What fmpy 0.3.32 does with an SSP (read from `fmpy/ssp/simulation.py` and `ssd.py`):

- `read_ssd` validates `SystemStructure.ssd` against the SSP 1.0 schema it ships, and every
  referenced `.ssv` against the ParameterValues schema; it parses the parameter bindings, but
  `simulate_ssp` never applies them: only a `parameter_set=` argument is applied, by matching
  names `<component>.<variable>` after `setupExperiment` and before initialization. It ignores
  the SSD's `DefaultExperiment` too (stop time 1 s, step stop/100 unless given). So the tests
  pass the bound set and the step explicitly, as an importer of this SSP must.
- Boolean parameters are applied as `value != 0.0` on the XML text, so `"false"` becomes true:
  the parameter set therefore holds Real and Integer values only.
- Every connector starts at 0.0, the system's inputs (`d_ext`, `xd`, `vd`, `ad`) of the ports
  archive too, which are the start values of the inputs they drive; `input=` would set them.
  An input that no connection drives must not be a connector: `get_connections` would drive it
  from the previous input's source, so the loop alone leaves the open inputs out. Each step, every component takes its inputs from the previous
  step's connection pass, steps, and writes its outputs; then the connections copy outputs to
  inputs (a Jacobi schedule). So the plant's `u` over [0, h] is 0.0 instead of u(0) = 50, and
  from then on the plant gets over [t_k+1, t_k+2] the u the controller computed at t_k from
  x(t_k): the loop has one step of dead time h compared with the native loop (and with a master
  that follows the standard's Gauss-Seidel sequence or reads the direct feedthrough).
- The result row labelled t_k holds the outputs read after the step, i.e. the values at t_k+1;
  time is accumulated (`time += step`) and the loop runs `while time < stop`, so 1 s at 1e-4
  takes 10001 steps.

The tests below prove the wiring exactly (an independent Python master with that schedule
reproduces the SSP run to 1e-12), then quantify how far the delayed loop is from the native one
and check that it still shows the paper's results.
"""

import copy
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd
from lxml import etree
from spec import defaults

STEP = 1e-4
T_END = 1.0  # the span of the native reference traces
STRIDE = 10  # the native traces hold every 1 ms
# Bound on |x_ssp − x_native| from fmpy's one-step delay (derived where it is tested).
MAX_DX = 1e-3
SCHEMA_DIR = Path(fmpy.__file__).parent / "ssp" / "schema"
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}
COMPONENTS = {"plant": "HddPlant", "controller": "HddAdaptiveController"}
# SPEC §4's loop, typed in: (start element, output) → (end element, input).
WIRING = {("controller", "u"): ("plant", "u"), ("plant", "x"): ("controller", "x"),
          ("plant", "v"): ("controller", "v")}  # fmt: skip


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


@pytest.fixture(scope="module")
def ssd(ssp_path):
    return read_ssd(str(ssp_path))  # validates against the SSP 1.0 schema


@pytest.fixture(scope="module")
def paper_set(ssd):
    """The parameter set the SSD binds to the system (fmpy reads, but does not apply, it)."""
    (binding,) = ssd.system.parameterBindings
    (parameter_set,) = binding.parameterValues
    return parameter_set


def with_value(parameter_set, name, value):
    changed = copy.deepcopy(parameter_set)
    (parameter,) = [p for p in changed.parameters if p.name == name]
    parameter.value = str(value)
    return changed


@pytest.fixture(scope="module")
def ssp_run(ssp_path, paper_set):
    return simulate_ssp(str(ssp_path), stop_time=T_END, step_size=STEP, parameter_set=paper_set)


# --- the files -------------------------------------------------------------------------------


def read_xml(ssp_path, name):
    with zipfile.ZipFile(ssp_path) as archive:
        return etree.fromstring(archive.read(name))


def connection_end(connection, side):
    """(element, connector) at the `start` or `end` of an ssd:Connection."""
    return connection.get(f"{side}Element"), connection.get(f"{side}Connector")


ARCHIVES = ["ssp_path", "ssp_ports_path"]


@pytest.mark.parametrize("archive", ARCHIVES)
def test_ssd_and_parameter_set_are_valid_ssp_1_0(archive, request):
    ssp_path = request.getfixturevalue(archive)
    for name, schema in [
        ("SystemStructure.ssd", "SystemStructureDescription.xsd"),
        ("resources/PaperExperiment.ssv", "SystemStructureParameterValues.xsd"),
    ]:
        xsd = etree.XMLSchema(etree.parse(str(SCHEMA_DIR / schema)))
        root = read_xml(ssp_path, name)
        assert xsd.validate(root), f"{name}: {xsd.error_log}"
        assert root.get("version") == "1.0"


@pytest.mark.parametrize("archive", ARCHIVES)
def test_system_wires_the_packaged_fmus_as_spec_4_says(archive, request, fmus):
    ssp_path = request.getfixturevalue(archive)
    ports = archive == "ssp_ports_path"
    root = read_xml(ssp_path, "SystemStructure.ssd")
    with zipfile.ZipFile(ssp_path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    (system,) = root.findall("ssd:System", NS)
    components = system.findall("ssd:Elements/ssd:Component", NS)
    assert {c.get("name"): c.get("source") for c in components} == {
        name: f"resources/{model_id}.fmu" for name, model_id in COMPONENTS.items()
    }
    defined_units = {u.get("name") for u in root.findall("ssd:Units/ssc:Unit", NS)}
    for component in components:
        assert component.get("type") == "application/x-fmu-sharedlibrary"
        fmu = fmus[COMPONENTS[component.get("name")]]
        assert entries[component.get("source")] == fmu.path.read_bytes(), "not this build's FMU"
        for connector in component.findall("ssd:Connectors/ssd:Connector", NS):
            variable = fmu.variables[connector.get("name")]
            assert connector.get("kind") == variable.causality, connector.get("name")
            (type_element,) = list(connector)
            assert etree.QName(type_element).localname == variable.type
            if variable.type == "Real":
                assert type_element.get("unit") == variable.unit
                assert variable.unit is None or variable.unit in defined_units
    all_connections = [
        (connection_end(c, "start"), connection_end(c, "end"))
        for c in system.findall("ssd:Connections/ssd:Connection", NS)
    ]
    loop = {start: end for start, end in all_connections if None not in (start[0], end[0])}
    assert loop == WIRING
    # Everything else joins a system connector to the component port of its name: each
    # component input is driven exactly once, each output leaves the system exactly once.
    # The loop alone has neither system connectors nor connections to them.
    system_kinds = {
        c.get("name"): c.get("kind") for c in system.findall("ssd:Connectors/ssd:Connector", NS)
    }
    assert set(system_kinds.values()) == ({"input", "output"} if ports else set())
    outer = [(s, e) for s, e in all_connections if None in (s[0], e[0])]
    assert len(outer) == len(system_kinds)
    for (start_element, start), (end_element, end) in outer:
        assert start == end
        assert system_kinds[start] == ("input" if start_element is None else "output")
    for component in components:
        name, fmu = component.get("name"), fmus[COMPONENTS[component.get("name")]]
        declared = {c.get("name") for c in component.findall("ssd:Connectors/ssd:Connector", NS)}
        for variable in fmu.variables.values():
            ends = [e for _, e in all_connections if e == (name, variable.name)]
            starts = [s for s, e in outer if s == (name, variable.name)]
            if variable.causality == "input":
                # Driven exactly once; the loop alone declares only the inputs it drives.
                expected = 1 if ports or variable.name in declared else 0
                assert len(ends) == expected, f"{name}.{variable.name} driven {len(ends)} times"
                assert ports or (variable.name in declared) == ((name, variable.name) in
                                                                WIRING.values())  # fmt: skip
            elif variable.causality == "output":
                assert variable.name in declared, f"{name}.{variable.name}"
                assert len(starts) == int(ports), f"{name}.{variable.name} leaves {len(starts)}×"
    (experiment,) = root.findall("ssd:DefaultExperiment", NS)
    assert (float(experiment.get("startTime")), float(experiment.get("stopTime"))) == (0.0, 10.0)


def test_bound_parameter_set_holds_the_papers_values(ssp_path, ssd, paper_set, fmus):
    root = read_xml(ssp_path, "SystemStructure.ssd")
    (binding,) = root.findall("ssd:System/ssd:ParameterBindings/ssd:ParameterBinding", NS)
    assert binding.get("source") == "resources/PaperExperiment.ssv"
    values = {p.name: p for p in paper_set.parameters}
    # SPEC §1–§2 (tests/spec.py): the values the paper states.
    paper = {f"plant.{k}": v for k, v in defaults("HddPlant").items()}
    paper.update({f"controller.{k}": v for k, v in defaults("HddAdaptiveController").items()})
    for name in ("controller.lambda", "controller.k", "controller.gamma", "controller.sigma_w",
                 "plant.sigma0", "plant.fs", "plant.vs", "plant.d_amp"):  # fmt: skip
        assert float(values[name].value) == paper[name], name
    parameter_connectors = {
        f"{element.name}.{connector.name}"
        for element in ssd.system.elements
        for connector in element.connectors
        if connector.kind == "parameter"
    }
    for name, parameter in values.items():
        assert name in parameter_connectors, f"{name} binds to no parameter connector"
        element, variable = name.split(".", 1)
        declared = fmus[COMPONENTS[element]].variables[variable]
        assert declared.causality == "parameter"
        assert parameter.type == declared.type != "Boolean"
        assert float(parameter.value) == float(declared.start), f"{name}: set ≠ FMU start value"


# --- the run ---------------------------------------------------------------------------------


def delayed_master(plant, plant_slave, controller, controller_slave, step, stop_time):
    """The SSP loop written from the FMI side, as fmpy 0.3.32 schedules it (module docstring).

    The signals between the FMUs are held in three variables that start at 0.0 and are
    updated only after both FMUs have stepped. Returns the plant's and the controller's outputs
    after every step, keyed like fmpy's result columns.
    """
    plant_out = ("x", "v", "friction", "z")
    controller_out = ("u", "e", "r", "x_ref", "W_norm", "sigma_hat", "m_hat", "phi_hat")
    u_to_plant, x_to_controller, v_to_controller = 0.0, 0.0, 0.0
    rows = []
    time = 0.0
    while time < stop_time:
        plant_slave.setReal(plant.vr("u"), [u_to_plant])
        plant_slave.doStep(currentCommunicationPoint=time, communicationStepSize=step)
        p = plant_slave.getReal(plant.vr(*plant_out))
        controller_slave.setReal(controller.vr("x", "v"), [x_to_controller, v_to_controller])
        controller_slave.doStep(currentCommunicationPoint=time, communicationStepSize=step)
        c = controller_slave.getReal(controller.vr(*controller_out))
        u_to_plant, x_to_controller, v_to_controller = c[0], p[0], p[1]
        rows.append((time, *p, *c))
        time += step
    names = (
        ["time"] + [f"plant.{n}" for n in plant_out] + [f"controller.{n}" for n in controller_out]
    )
    return {n: np.array(col) for n, col in zip(names, zip(*rows))}


@pytest.fixture
def run_delayed(fmus, make_slave, log):
    """`run_delayed(step, stop_time, **controller_values)` with fresh default instances."""

    def run(step=STEP, stop_time=T_END, **values):
        plant, controller = fmus["HddPlant"], fmus["HddAdaptiveController"]
        plant_slave = make_slave(plant, log, name="plant")
        controller_slave = make_slave(controller, log, name="controller")
        plant.initialize(plant_slave)
        controller.initialize(controller_slave, **values)
        return delayed_master(plant, plant_slave, controller, controller_slave, step, stop_time)

    return run


def assert_same_run(ssp, reference):
    assert len(ssp) == len(reference["time"])
    for name, expected in reference.items():
        diff = np.abs(ssp[name] - expected)
        worst = int(np.argmax(diff))
        assert diff[worst] <= 1e-12, f"{name}: |SSP − reference| = {diff[worst]:.3e} at row {worst}"


def test_fmpy_runs_the_ssp_on_its_delayed_connection_schedule(ssp_run, run_delayed, log):
    # 10001 steps: fmpy's accumulated time is just below 1.0 after 10000 of them.
    assert len(ssp_run) == round(T_END / STEP) + 1
    assert_same_run(ssp_run, run_delayed())
    # Row k shows the force copied for step k + 1. The first step ran with the connector's
    # 0.0, not u(0) = 50: only the 0.1 N disturbance moved the plant (50 N gives 50·h²/2).
    np.testing.assert_array_equal(ssp_run["plant.u"], ssp_run["controller.u"])
    assert abs(ssp_run["plant.x"][0]) < 1e-9 < 1e-7 < ssp_run["plant.x"][1]
    assert log.at_least(1) == [], log.dump()


def test_parameter_set_reaches_the_controller(ssp_path, paper_set, ssp_run, run_delayed):
    fast_set = with_value(paper_set, "controller.lambda", 5.0)
    fast = simulate_ssp(str(ssp_path), stop_time=T_END, step_size=STEP, parameter_set=fast_set)
    assert_same_run(fast, run_delayed(**{"lambda": 5.0}))
    # SPEC §5 claim 3 through the SSP: the larger λ tracks better.
    assert rms(tracking_error(fast)) < rms(tracking_error(ssp_run))


def tracking_error(result):
    """e = x − xd at t_k from row k: the sample the controller's step at t_k computed from."""
    return result["controller.e"]


def on_native_grid(result, column, initial):
    """`column` at t = 0, 1 ms, …, T_END: row k holds t_k+1, so 1 ms is row STRIDE − 1."""
    at = np.arange(STRIDE - 1, round(T_END / STEP), STRIDE)
    np.testing.assert_allclose(result["time"][at] + STEP, (at + 1) * STEP, atol=1e-12)
    return np.concatenate([[initial], result[column][at]])


def test_ssp_loop_differs_from_native_by_one_step_of_dead_time(
    ssp_run, ssp_path, paper_set, native_traces, closed_loop, log
):
    """How far fmpy's delayed loop is from the native one, and why that is the right size.

    Both perturbations are O(h). (1) The first step misses the impulse u(0)·h = 5e-3 N·s. Its
    effect on x, through the linearised error loop m·s² + k·s + k·λ (poles −1.13 and −8.87 s⁻¹
    for the paper's gains), peaks at 0.0835 s · u(0)·h/m ≈ 4.2e-4 m. (2) u reaches the plant
    one step late, which perturbs it by at most h·|u̇| ≈ k·h·(|ẍ| + λ·|ẋ|) ≈ 10·1e-4·(25 + 5) = 0.03 N at
    ω = 5 rad/s; through |m·(jω)² + k·jω + k·λ| ≈ 52 N/m that is ≤ 5.8e-4 m. Hence
    max |Δx| ≤ MAX_DX = 1e-3 m, and |RMS(e_ssp) − RMS(e_native)| ≤ RMS(Δx) ≤ max |Δx| (the RMS
    is a norm and xd is the same). Measured at h = 1e-4 over 1 s: max |Δx| ≈ 3.2e-4 m,
    RMS(Δx) ≈ 1.6e-4 m, RMS error 0.16838 against 0.16824 native (+0.08 %). Halving the rate
    doubles the gap (measured ratio 1.98), as O(h) terms must.
    """
    native = native_traces[1.0]
    x_ssp = on_native_grid(ssp_run, "plant.x", initial=native["x"][0])
    e_ssp = x_ssp - native["xd"]
    dx = x_ssp - native["x"]
    max_dx, rms_dx = float(np.max(np.abs(dx))), rms(dx)
    print(f"h = {STEP}: max|Δx| = {max_dx:.3e} m, RMS(Δx) = {rms_dx:.3e} m, "
          f"RMS e {rms(e_ssp):.6f} (SSP) vs {rms(native['e']):.6f} (native)")  # fmt: skip
    # Row k's x_ref is the reference of the sample at t_k the controller's step computed from.
    assert np.allclose(ssp_run["controller.x_ref"][::STRIDE], native["xd"], atol=1e-12)
    assert 1e-5 < max_dx <= MAX_DX, "the delay must show, and stay O(h)"
    # The README's figures, at the precision it states them: max |Δx| 3·10⁻⁴ m, RMS +0.08 %.
    assert f"{max_dx:.0e}" == "3e-04"
    rms_change_percent = 100 * (rms(e_ssp) / rms(native["e"]) - 1)
    assert f"{rms_change_percent:+.2f}" == "+0.08"

    # The same comparison at 2h, against a master that honours the feedthrough (which equals
    # the native loop, test_closed_loop.py): the gap doubles.
    coarse = 2 * STEP
    ssp_2h = simulate_ssp(str(ssp_path), stop_time=T_END, step_size=coarse, parameter_set=paper_set)
    direct_2h = closed_loop("HddAdaptiveController", log, coarse, round(T_END / coarse), 1)
    n = len(direct_2h["x"]) - 1
    dx_2h = ssp_2h["plant.x"][:n] - direct_2h["x"][1:]
    ratio = float(np.max(np.abs(dx_2h))) / max_dx
    print(f"h = {coarse}: max|Δx| = {np.max(np.abs(dx_2h)):.3e} m, ratio {ratio:.3f}")
    assert 1.7 < ratio < 2.3


def test_ssp_run_shows_the_papers_results(ssp_run, native_traces):
    """SPEC §5 claims 1–2 over the first second, through the SSP."""
    native = native_traces[1.0]
    e = on_native_grid(ssp_run, "plant.x", initial=native["x"][0]) - native["xd"]
    # The native adaptive RMS error at 1 s, up to the delay's bound; and better than the PID.
    assert rms(e) == pytest.approx(rms(native["e"]), abs=MAX_DX)
    assert rms(e) < rms(native_traces["pid"]["e"])
    # u(0) = 50. The missed first impulse and the stale measurement each shift r by about
    # h·u(0)/m = 5e-3 m/s, so the peak grows by at most k·2·5e-3 = 0.1 N.
    assert 50.0 <= np.max(np.abs(ssp_run["controller.u"])) <= 50.1
    for name in ("W_norm", "sigma_hat", "m_hat", "phi_hat"):
        estimate = ssp_run[f"controller.{name}"]
        assert np.all(np.isfinite(estimate)), name
        # O(h) apart from the native estimates, so as bounded as they are (Figs. 3–4).
        assert np.max(np.abs(estimate)) <= 1.01 * np.max(np.abs(native[name])) + 1e-3, name
