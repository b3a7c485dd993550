"""The packaged FMUs against the FMI 2.0 schema and rules (fmpy.validate_fmu) and SPEC §4."""

import ctypes
import math
import re
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import pytest
from fmpy.validation import validate_fmu
from spec import PARAMETERS

REPO_ROOT = Path(__file__).resolve().parent.parent

# SPEC §4, typed in from the table: name → unit (None: dimensionless or not checked).
INPUTS = {
    "HddPlant": {"u": "N", "d_ext": "N"},
    "HddAdaptiveController": {"x": "m", "v": "m/s", "xd": "m", "vd": "m/s", "ad": "m/s2"},
    "HddPidController": {"x": "m", "v": "m/s", "xd": "m", "vd": "m/s"},
    # SPEC §7: the loop's open inputs.
    "HddServoLoop": {"d_ext": "N", "xd": "m", "vd": "m/s", "ad": "m/s2"},
}
OUTPUTS = {
    "HddPlant": {"x": "m", "v": "m/s", "friction": "N", "z": "m"},
    "HddAdaptiveController": {
        "u": "N",
        "e": "m",
        "r": "m/s",
        "x_ref": "m",
        "W_norm": None,
        "sigma_hat": "N.s/m",
        "m_hat": "kg",
        "phi_hat": "N",
    },
    "HddPidController": {"u": "N", "e": "m", "x_ref": "m"},
}
# SPEC §7: the union of the plant's and the controllers' outputs.
OUTPUTS["HddServoLoop"] = {
    **OUTPUTS["HddPlant"], **OUTPUTS["HddAdaptiveController"], **OUTPUTS["HddPidController"]
}
# SI exponents (kg, m, s, rad) the declared units must have.
BASE_UNITS = {
    "kg": (1, 0, 0, 0),
    "s": (0, 0, 1, 0),
    "m": (0, 1, 0, 0),
    "m/s": (0, 1, -1, 0),
    "m/s2": (0, 1, -2, 0),
    "1/s": (0, 0, -1, 0),
    "rad/s": (0, 0, -1, 1),
    "N": (1, 1, -2, 0),
    "N/m": (1, 0, -2, 0),
    "N/(m.s)": (1, 0, -3, 0),
    "N.s/m": (1, 0, -1, 0),
}
FMI2_CS_FUNCTIONS = """
fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate
fmi2Reset fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger
fmi2SetBoolean fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate
fmi2SerializedFMUstateSize fmi2SerializeFMUstate fmi2DeSerializeFMUstate
fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives
fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus
fmi2GetBooleanStatus fmi2GetStringStatus
""".split()
# What FMI 2.0 adds for Model Exchange (standard §3.2.2); the one binary exports these too.
FMI2_ME_FUNCTIONS = """
fmi2EnterEventMode fmi2NewDiscreteStates fmi2EnterContinuousTimeMode fmi2CompletedIntegratorStep
fmi2SetTime fmi2SetContinuousStates fmi2GetDerivatives fmi2GetEventIndicators
fmi2GetContinuousStates fmi2GetNominalsOfContinuousStates
""".split()


def by_causality(fmu, causality):
    return {v.name: v for v in fmu.md.modelVariables if v.causality == causality}


def test_the_standard_has_34_cs_functions():
    assert len(set(FMI2_CS_FUNCTIONS)) == 34


def test_validate_fmu_finds_no_problems(any_fmu):
    problems = validate_fmu(str(any_fmu.path))
    assert problems == [], "\n".join(problems)


def test_identity_and_cs_capabilities(any_fmu):
    md = any_fmu.md
    assert md.fmiVersion == "2.0"
    # The plant also declares Model Exchange (tests/test_model_exchange.py).
    assert (md.modelExchange is not None) == (any_fmu.model_id == "HddPlant")
    cs = md.coSimulation
    assert cs is not None and cs.modelIdentifier == any_fmu.model_id
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate
    assert cs.canSerializeFMUstate
    assert md.description, "the model needs a description"
    assert md.logCategories, "log categories must be declared"


def test_guids_differ_between_models(fmus):
    guids = [f.md.guid for f in fmus.values()]
    assert all(guids) and len(set(guids)) == len(guids)


def test_default_experiment(any_fmu):
    experiment = any_fmu.md.defaultExperiment
    assert experiment is not None
    assert float(experiment.startTime) == 0.0
    assert float(experiment.stopTime) == 10.0
    assert float(experiment.stepSize) == 1e-4


def test_inputs_match_spec(any_fmu):
    expected = INPUTS[any_fmu.model_id]
    inputs = by_causality(any_fmu, "input")
    assert set(inputs) == set(expected)
    for name, unit in expected.items():
        v = inputs[name]
        assert v.type == "Real", name
        assert v.variability == "continuous", name
        assert v.unit == unit, f"{name}: unit {v.unit!r}, SPEC {unit!r}"
        assert v.start is not None and float(v.start) == 0.0, f"{name}: start {v.start!r}"


def test_outputs_match_spec(any_fmu):
    expected = OUTPUTS[any_fmu.model_id]
    outputs = by_causality(any_fmu, "output")
    assert set(outputs) == set(expected)
    for name, unit in expected.items():
        v = outputs[name]
        assert v.type == "Real", name
        if unit is not None:
            assert v.unit == unit, f"{name}: unit {v.unit!r}, SPEC {unit!r}"


def test_parameters_match_spec_with_their_defaults(any_fmu):
    expected = PARAMETERS[any_fmu.model_id]
    params = by_causality(any_fmu, "parameter")
    missing = set(expected) - set(params)
    assert not missing, f"parameters missing: {sorted(missing)}"
    if any_fmu.model_id not in ("HddAdaptiveController", "HddServoLoop"):
        # SPEC lists these two completely; the adaptive one adds its initial estimates, and
        # the loop has them too.
        assert set(params) == set(expected)
    for name, (default, unit) in expected.items():
        v = params[name]
        assert v.variability in ("fixed", "tunable"), name
        if isinstance(default, bool):
            assert v.type == "Boolean", name
            assert v.start in ("true", "false"), f"{name}: start {v.start!r}"
            assert (v.start == "true") == default, name
        elif isinstance(default, int):
            assert v.type == "Integer", name
            assert int(v.start) == default, name
        else:
            assert v.type == "Real", name
            # The start value must round-trip to the model's own default.
            assert float(v.start) == pytest.approx(default, rel=1e-15, abs=0), name
        if unit is not None:
            assert v.unit == unit, f"{name}: unit {v.unit!r}, expected {unit!r}"


def test_adaptive_controller_has_initial_estimate_parameters_starting_at_zero(adaptive):
    params = by_causality(adaptive, "parameter")
    extra = set(params) - set(PARAMETERS["HddAdaptiveController"])
    # SPEC §2: σ̂(0) = m̂(0) = φ̂(0) = 0, Ŵ(0) = 0, one parameter each.
    assert len(extra) >= 4, f"initial estimates expected among parameters, extra: {extra}"
    for name in extra:
        assert params[name].type == "Real", name
        assert float(params[name].start) == 0.0, name


def test_every_variable_is_described(any_fmu):
    undocumented = [v.name for v in any_fmu.md.modelVariables if not (v.description or "").strip()]
    assert undocumented == []


def test_declared_units_are_defined_with_si_exponents(any_fmu):
    definitions = {u.name: u for u in any_fmu.md.unitDefinitions}
    used = {v.unit for v in any_fmu.md.modelVariables if v.unit is not None}
    assert used, "no variable declares a unit"
    assert used <= set(definitions), f"undefined units: {used - set(definitions)}"
    for name in used:
        base = definitions[name].baseUnit
        assert base is not None, name
        assert (base.kg, base.m, base.s, base.rad) == BASE_UNITS[name], name
        assert (base.K, base.A, base.mol, base.cd) == (0, 0, 0, 0), name
        assert (base.factor, base.offset) == (1.0, 0.0), name


def test_plant_outputs_declare_no_direct_dependencies(plant):
    outputs = {u.variable.name: u for u in plant.md.outputs}
    assert set(outputs) == set(OUTPUTS["HddPlant"])
    # Dependencies on the continuous states, which Model Exchange exposes; none on an input.
    states = {"x": ["x"], "v": ["v"], "z": ["z"], "friction": ["v", "x", "z"]}
    for name, unknown in outputs.items():
        # A missing attribute would mean "depends on everything" (FMI 2.0 §2.2.8).
        deps = sorted(v.name for v in unknown.dependencies)
        assert deps == states[name], f"{name} depends on {unknown.dependencies}"
        assert not any(v.causality == "input" for v in unknown.dependencies), name


@pytest.mark.parametrize("model_id", ["HddAdaptiveController", "HddPidController"])
def test_controller_u_depends_directly_on_measured_x_and_v(fmus, model_id):
    fmu = fmus[model_id]
    outputs = {u.variable.name: u for u in fmu.md.outputs}
    assert set(outputs) == set(OUTPUTS[model_id])
    u = outputs["u"]
    assert u.dependencies is not None, "u must list its dependencies explicitly"
    names = {d.name for d in u.dependencies}
    assert {"x", "v"} <= names, f"u depends on {names}"
    assert all(d.causality == "input" for d in u.dependencies)
    # e = x − x_d feeds through x as well.
    assert "x" in {d.name for d in outputs["e"].dependencies or []}


def test_documentation_and_binary_are_packaged(any_fmu):
    with zipfile.ZipFile(any_fmu.path) as zf:
        names = set(zf.namelist())
        assert "modelDescription.xml" in names
        assert "documentation/index.html" in names
        html = zf.read("documentation/index.html").decode("utf-8")
    assert "<html" in html.lower() and len(html) > 200
    assert f"binaries/linux64/{any_fmu.model_id}.so" in names


# binaries/<folder>/<id>.<extension>: FMI 2.0.4's names for x86-64, FMI 3.0's tuples for Arm.
PLATFORM_BINARIES = {
    "linux64": "so",
    "win64": "dll",
    "aarch64-linux": "so",
    "darwin64": "dylib",
    "aarch64-darwin": "dylib",
}


def test_every_platform_binary_is_packaged_and_fmpy_sees_its_platforms(any_fmu):
    with zipfile.ZipFile(any_fmu.path) as zf:
        binaries = {n for n in zf.namelist() if n.startswith("binaries/")}
    expected = {f"binaries/{folder}/{any_fmu.model_id}.{ext}" for folder, ext in PLATFORM_BINARIES.items()}
    assert binaries == expected
    # fmpy 0.3.32 names FMI 2 platforms only; aarch64-linux it does not list (README, "Packaging").
    assert set(fmpy.supported_platforms(str(any_fmu.path))) == {"linux64", "win64", "darwin64"}


def test_identity_and_licence_attributes(any_fmu):
    md = any_fmu.md
    cargo_toml = (REPO_ROOT / "Cargo.toml").read_text(encoding="utf-8")
    package = cargo_toml.split("[package]", 1)[1].split("\n[", 1)[0]
    version = re.search(r'^version = "([^"]+)"', package, re.M).group(1)
    license = re.search(r'^license = "([^"]+)"', package, re.M).group(1)
    assert md.version == version
    assert md.author and md.author in package
    assert md.copyright.startswith("Copyright (c) ") and md.author in md.copyright
    assert md.license.startswith(license) and "documentation/licenses/" in md.license
    assert md.generationTool == f"hdd-servo-fmu {version} (cargo xtask codegen)"


def test_licences_of_the_project_and_every_listed_component_are_packaged(any_fmu):
    with zipfile.ZipFile(any_fmu.path) as zf:
        names = set(zf.namelist())
        index = zf.read("documentation/licenses/README.txt").decode("utf-8")
        texts = {n: zf.read(n).decode("utf-8") for n in names if n.startswith("documentation/licenses/")}
    # Every block of the index: a folder with at least one non-empty text, each file listed there.
    blocks = re.findall(r"^(\S+)/\n((?:  .*\n)+)", index, re.M)
    assert len(blocks) >= 20, index[:500]
    for folder, body in blocks:
        files = re.findall(r"^  file: (\S+)", body, re.M)
        assert files, folder
        for name in files:
            text = texts.get(f"documentation/licenses/{folder}/{name}")
            assert text and text.strip(), f"{folder}/{name}"
    folders = {folder for folder, _ in blocks}
    # The project's own licence, the numerics it links, and the standard library.
    own = [f for f in folders if f.startswith("hdd-servo-fmu-")]
    assert len(own) == 1
    assert texts[f"documentation/licenses/{own[0]}/LICENSE-MIT"] == (REPO_ROOT / "LICENSE-MIT").read_text()
    assert any(f.startswith("nalgebra-") for f in folders)
    assert "rust-std" in folders
    # Proc macros run in the compiler and are not linked.
    assert not any(f.startswith("serde_derive-") for f in folders)


def test_binary_exports_all_cs_functions_and_reports_version(any_fmu):
    library = ctypes.CDLL(str(any_fmu.unzipdir / "binaries" / "linux64" / f"{any_fmu.model_id}.so"))
    missing = [f for f in FMI2_CS_FUNCTIONS if not hasattr(library, f)]
    assert missing == []
    library.fmi2GetVersion.restype = ctypes.c_char_p
    library.fmi2GetTypesPlatform.restype = ctypes.c_char_p
    assert library.fmi2GetVersion() == b"2.0"
    assert library.fmi2GetTypesPlatform() == b"default"


# What a Rust cdylib may link on Linux: glibc's parts and the unwinder (each with its loader).
C_RUNTIME = {
    "libc.so.6",
    "libm.so.6",
    "libpthread.so.0",
    "libdl.so.2",
    "librt.so.1",
    "libgcc_s.so.1",
}
# folder → (readelf's machine, the loader, glibc's first symbol version on that architecture)
LINUX_PLATFORMS = {
    "linux64": ("Advanced Micro Devices X86-64", "ld-linux-x86-64.so.2", "GLIBC_2.2.5"),
    "aarch64-linux": ("AArch64", "ld-linux-aarch64.so.1", "GLIBC_2.17"),
}


def readelf(*args):
    tool = shutil.which("readelf")
    assert tool, "readelf (binutils) is needed: the C toolchain of the C tests brings it"
    return subprocess.run([tool, "-W", *args], check=True, capture_output=True, text=True).stdout


@pytest.mark.parametrize("folder", sorted(LINUX_PLATFORMS))
def test_binary_loads_on_glibc_2_17_and_links_only_the_c_runtime(any_fmu, folder):
    """readelf, independently of the packager's own check: manylinux2014's glibc 2.17 baseline."""
    machine, loader, first_version = LINUX_PLATFORMS[folder]
    so = str(any_fmu.unzipdir / "binaries" / folder / f"{any_fmu.model_id}.so")
    assert re.search(rf"Machine:\s+{machine}$", readelf("-h", so), re.M)
    versions = set(re.findall(r"Name: (GLIBC_[0-9.]+)", readelf("--version-info", so)))
    assert first_version in versions, versions
    newest = max(tuple(int(p) for p in v[len("GLIBC_") :].split(".")) for v in versions)
    assert newest <= (2, 17), f"needs {sorted(versions)}"
    needed = set(re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", readelf("-d", so)))
    assert "libc.so.6" in needed and needed <= C_RUNTIME | {loader}, needed
    sections = readelf("-S", so)
    assert ".debug_" not in sections and ".symtab" not in sections
    exported = set(re.findall(r"\bGLOBAL\s+DEFAULT\s+\d+\s+(fmi2\w+)", readelf("--dyn-syms", so)))
    assert exported == set(FMI2_CS_FUNCTIONS) | set(FMI2_ME_FUNCTIONS)
