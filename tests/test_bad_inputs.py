"""Every row of `bad_inputs.toml` on every model it names: the status, the logged reason, nothing lost.

The table is the one place for a bad-input case that is a single call on an instance in a given
state; `test_errors.py` keeps the cases that need more than that.
"""

import re
import tomllib
from ctypes import byref, c_char_p, c_double, c_int, c_size_t, c_uint
from pathlib import Path

import pytest
from conftest import MODEL_IDS
from fmpy.fmi2 import fmi2Discard, fmi2Error, fmi2FMUstate, fmi2OK, fmi2Warning

TABLE = Path(__file__).with_name("bad_inputs.toml")
STATES = ("Instantiated", "InitializationMode", "StepComplete", "Terminated", "Error")
STATUSES = {"Error": fmi2Error, "Discard": fmi2Discard}
STEP = 1e-3  # StepComplete is one step of this from t = 0
GETTERS = {"Real": "fmi2GetReal", "Integer": "fmi2GetInteger", "Boolean": "fmi2GetBoolean"}
ARRAYS = {"real": c_double, "int": c_int, "bool": c_int}


def load_rows():
    rows = tomllib.loads(TABLE.read_text())["case"]
    params = []
    for line, row in enumerate(rows, start=1):
        unknown = set(row) - {"function", "state", "models", "args", "status", "log"}
        assert not unknown, f"row {line}: unknown fields {unknown}"
        assert row["state"] in STATES, f"row {line}: state {row['state']!r}"
        assert row["status"] in STATUSES, f"row {line}: status {row['status']!r}"
        assert row["log"], f"row {line}: give the words the logged reason must contain"
        models = row.get("models", list(MODEL_IDS))
        assert set(models) <= set(MODEL_IDS), f"row {line}: models {models}"
        if row["state"] == "Error":
            assert models == ["HddPlant"], f"row {line}: only HddPlant reaches Error"
        for model_id in models:
            params.append(pytest.param(row, model_id, id=f"{line}-{row['function']}-{model_id}"))
    return params


ROWS = load_rows()


def test_the_table_covers_what_it_promises():
    # Not a check of the FMUs: that the table keeps its scope as rows are edited.
    rows = tomllib.loads(TABLE.read_text())["case"]
    functions = {r["function"] for r in rows}
    for family in ("fmi2SetupExperiment", "fmi2EnterInitializationMode",
                   "fmi2ExitInitializationMode", "fmi2DoStep", "fmi2Terminate", "fmi2SetReal",
                   "fmi2GetRealStatus", "fmi2GetFMUstate", "fmi2SetDebugLogging"):  # fmt: skip
        assert family in functions, family
    assert {r["state"] for r in rows} == set(STATES)
    assert len(ROWS) >= 150, len(ROWS)


class Case:
    """One row on one model: the instance, put into the row's state, and the row's arguments."""

    def __init__(self, fmu, slave, row):
        self.fmu, self.slave, self.row = fmu, slave, row
        self.c = slave.component
        self.named = None  # the variable a {vr = "name"} argument names

    def arg(self, spec):
        if spec == "null":
            return None
        if isinstance(spec, (int, float)):
            return spec
        assert isinstance(spec, dict) and len(spec) == 1, f"bad argument {spec!r}"
        ((kind, value),) = spec.items()
        if kind == "vr":
            if isinstance(value, str):
                self.named = self.fmu.variables[value]
                value = self.named.valueReference
            return (c_uint * 1)(value)
        if kind in ARRAYS:
            return (ARRAYS[kind] * 1)(value)
        if kind == "string":
            return (c_char_p * 1)(value.encode())
        if kind == "strings":
            return (c_char_p * len(value))(*(v.encode() for v in value))
        if kind == "fmu_state":
            return byref(fmi2FMUstate())
        if kind == "size":
            return byref(c_size_t(value))
        raise AssertionError(f"bad argument {spec!r}")

    def raw(self, function, *args):
        return self.slave._functions[function](self.c, *args)

    def enter(self, state, log):
        """Moves the fresh instance into `state` with calls that must all succeed."""
        if state == "Instantiated":
            return
        assert self.raw("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == fmi2OK
        assert self.raw("fmi2EnterInitializationMode") == fmi2OK
        if state == "InitializationMode":
            return
        if state == "Error":
            (fc,) = self.fmu.vr("fc")
            assert self.raw("fmi2SetReal", (c_uint * 1)(fc), 1, (c_double * 1)(2.0)) == fmi2OK
            assert self.raw("fmi2ExitInitializationMode") == fmi2Error
            assert log.find(fmi2Error, "fc", "fs"), log.dump()
            return
        assert self.raw("fmi2ExitInitializationMode") == fmi2OK
        assert self.raw("fmi2DoStep", 0.0, STEP, 1) == fmi2OK
        if state == "Terminated":
            assert self.raw("fmi2Terminate") == fmi2OK

    def value(self):
        """The named variable's value, read with the getter of its declared type."""
        variable = self.named
        array = (c_int if variable.type in ("Integer", "Boolean") else c_double) * 1
        out = array()
        refs = (c_uint * 1)(variable.valueReference)
        assert self.raw(GETTERS[variable.type], refs, 1, out) == fmi2OK
        return out[0]

    def carries_on(self, state):
        """From a state that can go on, the instance initialises and steps as if nothing happened."""
        if state == "Instantiated":
            assert self.raw("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0) == fmi2OK
            assert self.raw("fmi2EnterInitializationMode") == fmi2OK
        if state in ("Instantiated", "InitializationMode"):
            assert self.raw("fmi2ExitInitializationMode") == fmi2OK
            assert self.raw("fmi2DoStep", 0.0, STEP, 1) == fmi2OK
        assert self.raw("fmi2DoStep", STEP, STEP, 1) == fmi2OK


def assert_refused(row, code, expected, log):
    """The row's call returned `expected` and logged, at that status, a message matching all
    the row's regexes (shared with `test_bad_inputs_fmi3.py`)."""
    assert code == expected, f"{row['function']} returned {code}, not {expected}; log:\n{log.dump()}"
    patterns = row["log"]
    matching = [
        r for r in log.find(expected)
        if all(re.search(p, r.message, re.IGNORECASE) for p in patterns)
    ]  # fmt: skip
    assert matching, f"no status-{expected} message matching {patterns}; log was:\n{log.dump()}"


def assert_kept(name, before, after):
    """A refused setter left the variable as it was (NaN stays NaN)."""
    assert after == before or (after != after and before != before), (
        f"`{name}` changed from {before} to {after}"
    )


@pytest.mark.parametrize("row, model_id", ROWS)
def test_bad_input_is_refused_with_its_reason_and_loses_nothing(row, model_id, fmus, make_slave, log):
    fmu = fmus[model_id]
    case = Case(fmu, make_slave(fmu, log), row)
    state = row["state"]
    case.enter(state, log)
    args = [case.arg(a) for a in row["args"]]
    before = case.value() if case.named is not None and row["function"].startswith("fmi2Set") else None
    log.clear()

    code = case.raw(row["function"], *args)

    expected = STATUSES[row["status"]]
    assert_refused(row, code, expected, log)
    if before is not None:
        assert_kept(case.named.name, before, case.value())
    if state in ("Instantiated", "InitializationMode", "StepComplete"):
        log.clear()
        case.carries_on(state)
        assert log.at_least(fmi2Warning) == [], log.dump()
