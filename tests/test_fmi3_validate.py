"""The packaged FMI 3.0 FMUs against the FMI 3.0 schema and rules (fmpy.validate_fmu), and what a
first-class importer also relies on (FMI 3.0.2 §2.4, §2.5): one independent variable, clocks that
exist, array dimensions on structural parameters, the 3.0 platform folders, the same binary and
the same variable table as the FMI 2.0 FMU of each model.

The archives are `cargo xtask package-fmu`'s `target/fmu/fmi3/*.fmu` (under `HDD_FMU_DIR` as
tests/conftest.py finds the 2.0 ones). The model description is read back with the standard
library's XML parser, not fmpy's, for the checks fmpy does not make.
"""

import math
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

REPO_ROOT = Path(__file__).resolve().parent.parent
PLAIN_IDS = ("HddPlant", "HddAdaptiveController", "HddPidController", "HddServoLoop")
# The clocked FMU of each sampled law, and the plain FMU whose table it shares.
CLOCKED_IDS = {
    "HddAdaptiveControllerClocked": "HddAdaptiveController",
    "HddPidControllerClocked": "HddPidController",
}
FMI3_IDS = PLAIN_IDS + tuple(CLOCKED_IDS)
# FMI 3.0.2 §2.5.1.4: `<arch>-<sys>` platform tuples; the project builds these five.
PLATFORM_TUPLES = {
    "x86_64-linux": "so",
    "x86_64-windows": "dll",
    "aarch64-linux": "so",
    "x86_64-darwin": "dylib",
    "aarch64-darwin": "dylib",
}
# The value reference of `time`, the one independent variable (src/fmi3/mod.rs).
TIME_VALUE_REFERENCE = 1000
# The clocks: the controllers' sampling period, 1e-4 s, with the clock's value reference.
CLOCKS = {"HddAdaptiveControllerClocked": 37, "HddPidControllerClocked": 14}
SAMPLING_PERIOD = 1e-4
# Variable element names of FMI 3.0 (the schema's `fmi3Variable` choice) that our FMUs use.
TYPED = {"Float64", "Int32", "UInt64", "Boolean", "Clock"}


@pytest.fixture(scope="session")
def fmi3_dir(fmu_dir):
    path = Path(fmu_dir) / "fmi3"
    missing = [i for i in FMI3_IDS if not (path / f"{i}.fmu").is_file()]
    assert not missing, f"not packaged (run `cargo xtask package-fmu`): {missing} in {path}"
    return path


def archive_path(fmi3_dir, model_id):
    return fmi3_dir / f"{model_id}.fmu"


def description_of(fmi3_dir, model_id):
    """The archive's modelDescription.xml as an element tree, with variables by reference."""
    with zipfile.ZipFile(archive_path(fmi3_dir, model_id)) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    variables = {}
    for v in root.find("ModelVariables"):
        vr = int(v.get("valueReference"))
        assert vr not in variables, f"{model_id}: value reference {vr} twice"
        variables[vr] = v
    return root, variables


def references(text):
    return [int(vr) for vr in (text or "").split()]


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_validate_fmu_finds_no_problems(fmi3_dir, model_id):
    path = archive_path(fmi3_dir, model_id)
    problems = validate_fmu(str(path))
    # One line per FMU, for the record of what fmpy said (pytest -s shows it).
    print(f"fmpy.validate_fmu({path.name}): {problems}")
    assert problems == [], "\n".join(problems)


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_identity_and_capabilities(fmi3_dir, model_id):
    md = read_model_description(str(archive_path(fmi3_dir, model_id)), validate=False)
    assert md.fmiVersion == "3.0"
    assert md.modelName == model_id
    # fmpy keeps the instantiationToken where 2.0 has the GUID.
    assert md.guid and md.guid.startswith("{") and md.guid.endswith("}")
    cs = md.coSimulation
    assert cs is not None and cs.modelIdentifier == model_id
    assert cs.canHandleVariableCommunicationStepSize
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate
    clocked = model_id in CLOCKED_IDS
    # §4.4: an FMU with clocks must have Event Mode; the plain ones offer 2.0's semantics.
    assert cs.hasEventMode == clocked
    assert (md.modelExchange is not None) == (model_id == "HddPlant")
    assert [c.name for c in md.logCategories][:2] == ["logStatusWarning", "logStatusDiscard"]
    experiment = md.defaultExperiment
    assert float(experiment.stepSize) == SAMPLING_PERIOD
    assert float(experiment.stopTime) == 10.0


def test_instantiation_tokens_differ_between_fmus(fmi3_dir):
    tokens = [
        read_model_description(str(archive_path(fmi3_dir, i)), validate=False).guid
        for i in FMI3_IDS
    ]
    assert len(set(tokens)) == len(tokens), tokens


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_exactly_one_independent_variable_time(fmi3_dir, model_id):
    _, variables = description_of(fmi3_dir, model_id)
    independent = [v for v in variables.values() if v.get("causality") == "independent"]
    assert len(independent) == 1, [v.get("name") for v in independent]
    time = independent[0]
    # §2.4.7.4: a floating-point variable without start or initial, continuous.
    assert time.tag == "Float64"
    assert time.get("name") == "time"
    assert int(time.get("valueReference")) == TIME_VALUE_REFERENCE
    assert time.get("start") is None and time.get("initial") is None
    assert time.get("variability") == "continuous"
    assert all(v.tag in TYPED for v in variables.values())


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_every_clocked_variable_has_its_clock(fmi3_dir, model_id):
    _, variables = description_of(fmi3_dir, model_id)
    clocks = {vr: v for vr, v in variables.items() if v.tag == "Clock"}
    clocked = {vr: v for vr, v in variables.items() if v.get("clocks") is not None}
    if model_id not in CLOCKED_IDS:
        assert clocks == {} and clocked == {}
        return
    assert list(clocks) == [CLOCKS[model_id]]
    clock = clocks[CLOCKS[model_id]]
    assert clock.get("causality") == "input"
    assert clock.get("intervalVariability") == "constant"
    assert float(clock.get("intervalDecimal")) == SAMPLING_PERIOD
    names = {v.get("name") for v in clocked.values()}
    # u and the signals it is computed from; the PID has no r.
    assert {"u", "e", "x_ref"} <= names
    for v in clocked.values():
        refs = references(v.get("clocks"))
        assert refs, v.get("name")
        for ref in refs:
            assert ref in variables, f"{v.get('name')}: clock {ref} does not exist"
            assert variables[ref].tag == "Clock", f"{v.get('name')}: {ref} is no Clock"
        # §2.4.7.4: a clocked variable is discrete or tunable.
        assert v.get("variability") in ("discrete", "tunable"), v.get("name")


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_dimensions_refer_to_structural_parameters(fmi3_dir, model_id):
    _, variables = description_of(fmi3_dir, model_id)
    arrays = [v for v in variables.values() if v.find("Dimension") is not None]
    for array in arrays:
        sizes = []
        for dimension in array.findall("Dimension"):
            vr = int(dimension.get("valueReference"))
            size = variables.get(vr)
            assert size is not None, f"{array.get('name')}: dimension {vr} does not exist"
            assert size.tag == "UInt64"
            assert size.get("causality") == "structuralParameter"
            assert size.get("variability") in ("fixed", "tunable")
            assert int(size.get("start")) > 0
            sizes.append(int(size.get("start")))
        start = array.get("start")
        if start is not None:
            assert len(start.split()) == math.prod(sizes), array.get("name")
    names = [a.get("name") for a in arrays]
    adaptive = model_id.startswith("HddAdaptiveController")
    assert names == (["W"] if adaptive else []), names


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_model_structure_refers_to_existing_variables(fmi3_dir, model_id):
    root, variables = description_of(fmi3_dir, model_id)
    structure = root.find("ModelStructure")
    states = {int(v.get("derivative")) for v in variables.values() if v.get("derivative")}
    outputs = [int(u.get("valueReference")) for u in structure.findall("Output")]
    expected = [vr for vr, v in variables.items() if v.get("causality") == "output"]
    assert sorted(outputs) == sorted(expected)
    for unknown in structure:
        vr = int(unknown.get("valueReference"))
        assert vr in variables, f"{unknown.tag} {vr}"
        # Our FMUs always state the dependencies (absent would mean "on every known").
        assert unknown.get("dependencies") is not None, f"{unknown.tag} {vr}"
        for dep in references(unknown.get("dependencies")):
            assert dep in variables, f"{unknown.tag} {vr} depends on a missing {dep}"
            # §2.4.8: only a continuous state depends on itself (implicitly; listing it is allowed).
            assert dep != vr or vr in states, f"{unknown.tag} {vr} depends on itself"
    indicators = [int(u.get("valueReference")) for u in structure.findall("EventIndicator")]
    assert indicators == ([3] if model_id == "HddPlant" else [])


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_archive_layout_uses_the_fmi3_platform_tuples(fmi3_dir, model_id):
    with zipfile.ZipFile(archive_path(fmi3_dir, model_id)) as archive:
        names = archive.namelist()
        binaries = sorted(n for n in names if n.startswith("binaries/"))
        for name in binaries:
            _, folder, file = name.split("/")
            assert folder in PLATFORM_TUPLES, name
            assert file == f"{model_id}.{PLATFORM_TUPLES[folder]}", name
        # The Linux x86-64 binary is always built (every other platform on the full build).
        assert f"binaries/x86_64-linux/{model_id}.so" in binaries
        assert "documentation/index.html" in names
        assert any(n.startswith("documentation/licenses/") for n in names)
        committed = (REPO_ROOT / "modelDescription" / "fmi3" / f"{model_id}.xml").read_bytes()
        assert archive.read("modelDescription.xml") == committed
        html = archive.read("documentation/index.html").decode()
        assert f"<title>{model_id}</title>" in html


@pytest.mark.parametrize("model_id", FMI3_IDS)
def test_same_binary_and_table_as_the_fmi2_fmu(fmu_dir, fmi3_dir, model_id):
    plain_id = CLOCKED_IDS.get(model_id, model_id)
    fmi2_path = Path(fmu_dir) / f"{plain_id}.fmu"
    with zipfile.ZipFile(fmi2_path) as fmi2, zipfile.ZipFile(
        archive_path(fmi3_dir, model_id)
    ) as fmi3:
        assert fmi3.read(f"binaries/x86_64-linux/{model_id}.so") == fmi2.read(
            f"binaries/linux64/{plain_id}.so"
        )
        fmi2_root = ET.fromstring(fmi2.read("modelDescription.xml"))
    _, variables = description_of(fmi3_dir, model_id)
    fmi2_types = {"Real": {"Float64"}, "Integer": {"Int32", "UInt64"}, "Boolean": {"Boolean"}}
    rows = fmi2_root.find("ModelVariables").findall("ScalarVariable")
    for sv in rows:
        vr = int(sv.get("valueReference"))
        v = variables[vr]
        assert v.get("name") == sv.get("name"), vr
        # The same words, naming the 3.0 function where the 2.0 text names fmi2DoStep.
        assert v.get("description") == sv.get("description").replace("fmi2DoStep", "fmi3DoStep"), vr
        assert "fmi2" not in v.get("description"), vr
        (typed,) = list(sv)
        assert v.tag in fmi2_types[typed.tag], v.get("name")
        assert v.get("start") == typed.get("start"), v.get("name")
        assert v.get("unit") == typed.get("unit"), v.get("name")
    # 3.0 adds time, and the arrays and clock its table describes.
    added = {v.get("name") for vr, v in variables.items()} - {sv.get("name") for sv in rows}
    assert "time" in added
    assert added <= {"time", "W", "sample"}, added
