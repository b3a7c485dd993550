"""Every row of `bad_inputs_fmi3.toml` on every FMI 3.0 model it names: the status, the logged
reason, nothing lost.

The 3.0 twin of `test_bad_inputs.py` (issue 19: what the 2.0 FMUs refuse is refused the same way
through the 3.0 calls). Its own table, since 3.0's states and functions differ; the FMUs, the
logger and the instance factory are `fmi3_support`'s.
"""

import tomllib
from ctypes import (byref, c_bool, c_char_p, c_double, c_float, c_int32, c_size_t, c_uint8, c_uint32,
                    c_uint64)  # fmt: skip
from pathlib import Path

import pytest
from fmi3_support import (  # noqa: F401 (fmus3, log3 and make_slave3 are fixtures)
    CLOCKED_IDS,
    FMI3_IDS,
    PLAIN_IDS,
    SAMPLE_CLOCK,
    fmus3,
    log3,
    make_slave3,
)
from fmpy.fmi3 import fmi3Discard, fmi3Error, fmi3FMUState, fmi3OK, fmi3Warning
from test_bad_inputs import assert_kept, assert_refused

TABLE = Path(__file__).with_name("bad_inputs_fmi3.toml")
STATES = ("Instantiated", "ConfigurationMode", "InitializationMode", "EventMode", "StepMode",
          "ContinuousTimeMode", "Terminated")  # fmt: skip
STATUSES = {"Error": fmi3Error, "Discard": fmi3Discard}
# Step Mode is one step of this from t = 0: the sampling period (the loop steps whole ones),
# half of it for the clocked FMUs (so that the step ends before the next tick).
STEP = 1e-4
CLOCKED_STEP = 5e-5
# The models with a structural parameter, hence a Configuration Mode.
CONFIGURABLE = ("HddAdaptiveController", "HddAdaptiveControllerClocked")
GETTERS = {"Float64": ("fmi3GetFloat64", c_double), "Int32": ("fmi3GetInt32", c_int32),
           "UInt64": ("fmi3GetUInt64", c_uint64), "Boolean": ("fmi3GetBoolean", c_bool)}  # fmt: skip
ARRAYS = {"f64": c_double, "f32": c_float, "i32": c_int32, "u64": c_uint64, "bool": c_bool, "clock": c_bool}
FIELDS = {"function", "state", "models", "me", "args", "status", "log", "parameters", "inputs",
          "continuous_states"}  # fmt: skip


def load_rows():
    rows = tomllib.loads(TABLE.read_text())["case"]
    params = []
    for line, row in enumerate(rows, start=1):
        unknown = set(row) - FIELDS
        assert not unknown, f"row {line}: unknown fields {unknown}"
        assert row["function"].startswith("fmi3"), f"row {line}: {row['function']!r}"
        assert row["state"] in STATES, f"row {line}: state {row['state']!r}"
        assert row["status"] in STATUSES, f"row {line}: status {row['status']!r}"
        assert row["log"], f"row {line}: give the words the logged reason must contain"
        me = row.get("me", False)
        models = row.get("models", ["HddPlant"] if me else list(PLAIN_IDS))
        assert set(models) <= set(FMI3_IDS), f"row {line}: models {models}"
        if me:
            assert models == ["HddPlant"], f"row {line}: only HddPlant has Model Exchange"
        if row["state"] == "ContinuousTimeMode":
            assert me, f"row {line}: Continuous-Time Mode is Model Exchange's"
        if row["state"] == "EventMode":
            assert me or set(models) <= set(CLOCKED_IDS), f"row {line}: no Event Mode in {models}"
        if row["state"] == "ConfigurationMode":
            assert set(models) <= set(CONFIGURABLE), f"row {line}: no Configuration Mode"
        if "continuous_states" in row:
            assert row["state"] == "ContinuousTimeMode", f"row {line}: states are set there"
        if row["status"] == "Discard":
            assert row["state"] not in ("Instantiated", "ConfigurationMode"), f"row {line}"
        for model_id in models:
            tag = "ME" if me else "CS"
            params.append(pytest.param(row, model_id, id=f"{line}-{row['function']}-{model_id}-{tag}"))
    return params


ROWS = load_rows()


def test_the_table_covers_what_it_promises():
    # Not a check of the FMUs: that the table keeps its scope as rows are edited.
    rows = tomllib.loads(TABLE.read_text())["case"]
    functions = {r["function"] for r in rows}
    for family in ("fmi3EnterInitializationMode", "fmi3ExitInitializationMode",
                   "fmi3EnterConfigurationMode", "fmi3ExitConfigurationMode", "fmi3EnterEventMode",
                   "fmi3EnterStepMode", "fmi3EnterContinuousTimeMode", "fmi3DoStep",
                   "fmi3Terminate", "fmi3SetFloat64", "fmi3GetFloat64", "fmi3SetInt32",
                   "fmi3SetBoolean", "fmi3SetUInt64", "fmi3SetClock", "fmi3GetClock",
                   "fmi3UpdateDiscreteStates", "fmi3SetTime", "fmi3SetContinuousStates",
                   "fmi3GetContinuousStateDerivatives", "fmi3CompletedIntegratorStep",
                   "fmi3GetFMUState", "fmi3SetDebugLogging", "fmi3GetAdjointDerivative",
                   "fmi3GetOutputDerivatives", "fmi3ActivateModelPartition"):  # fmt: skip
        assert family in functions, family
    assert {r["state"] for r in rows} == set(STATES)
    # Every 3.0 model is named by some row, and the plant in both interfaces.
    named = {m for r in rows for m in r.get("models", ["HddPlant"] if r.get("me") else PLAIN_IDS)}
    assert named == set(FMI3_IDS), named
    assert any(r.get("me") for r in rows)
    assert len(ROWS) >= 100, len(ROWS)


class Case:
    """One row on one model: the instance, put into the row's state, and the row's arguments."""

    def __init__(self, fmu, slave, row, me):
        self.fmu, self.slave, self.row, self.me = fmu, slave, row, me
        self.c = slave.component
        self.clocked = fmu.model_id in CLOCKED_IDS
        self.named = None  # the variable a {vr = "name"} argument names
        self.keep = []  # ctypes objects the call's pointers point into
        self.h = CLOCKED_STEP if self.clocked else STEP

    def arg(self, spec):
        if spec == "null":
            return None
        if spec == "now":
            return self.h
        if isinstance(spec, (bool, int, float)):
            return spec
        assert isinstance(spec, dict) and len(spec) == 1, f"bad argument {spec!r}"
        ((kind, value),) = spec.items()
        if kind == "vr":
            if isinstance(value, str):
                self.named = self.fmu.variables[value]
                value = self.named.valueReference
            return (c_uint32 * 1)(value)
        if kind == "clock_vr":
            return (c_uint32 * 1)(SAMPLE_CLOCK[self.fmu.model_id])
        if kind in ARRAYS:
            values = value if isinstance(value, list) else [value]
            return (ARRAYS[kind] * len(values))(*values)
        if kind == "strings":
            return (c_char_p * len(value))(*(v.encode() for v in value))
        if kind == "fmu_state":
            return byref(fmi3FMUState())
        if kind == "out":
            out = {"bool": c_bool, "f64": c_double, "size": c_size_t}[value]()
            self.keep.append(out)
            return byref(out)
        raise AssertionError(f"bad argument {spec!r}")

    def raw(self, function, *args):
        return self.slave._functions[function](self.c, *args)

    def ok(self, function, *args):
        code = self.raw(function, *args)
        assert code == fmi3OK, f"{function} returned {code}"

    def tick(self):
        """In Event Mode at a clock tick: the clock activated, the tick handled."""
        clock = (c_uint32 * 1)(SAMPLE_CLOCK[self.fmu.model_id])
        self.ok("fmi3SetClock", clock, 1, (c_bool * 1)(True))
        self.update()

    def update(self):
        flags = [c_bool() for _ in range(5)]
        self.ok("fmi3UpdateDiscreteStates", *(byref(f) for f in flags), byref(c_double()))

    def step(self, t):
        flags = [c_bool() for _ in range(3)]
        self.ok("fmi3DoStep", t, self.h, True, *(byref(f) for f in flags), byref(c_double()))

    def set_float64(self, values):
        """Each `name = value` of the table `values` set with fmi3SetFloat64, which must accept it."""
        for name, value in values.items():
            refs = (c_uint32 * 1)(self.fmu.variables[name].valueReference)
            self.ok("fmi3SetFloat64", refs, 1, (c_double * 1)(value), 1)

    def prepare(self):
        """The row's inputs, and its continuous states, set in its state before the call: values
        the FMU accepts but which take the call outside the model's domain."""
        self.set_float64(self.row.get("inputs", {}))
        if "continuous_states" in self.row:
            n = self.fmu.md.numberOfContinuousStates
            states = (c_double * n)(*([self.row["continuous_states"]] * n))
            self.ok("fmi3SetContinuousStates", states, n)

    def saved_bytes(self):
        """The instance's FMU state as fmi3SerializeFMUState writes it."""
        state, size = fmi3FMUState(), c_size_t()
        self.ok("fmi3GetFMUState", byref(state))
        self.ok("fmi3SerializedFMUStateSize", state, byref(size))
        data = (c_uint8 * size.value)()
        self.ok("fmi3SerializeFMUState", state, data, size)
        self.ok("fmi3FreeFMUState", byref(state))
        return bytes(data)

    def enter(self, state):
        """Moves the fresh instance into `state` with calls that must all succeed."""
        if state == "Instantiated":
            return
        if state == "ConfigurationMode":
            self.ok("fmi3EnterConfigurationMode")
            return
        self.ok("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)
        self.set_float64(self.row.get("parameters", {}))
        if state == "InitializationMode":
            return
        self.ok("fmi3ExitInitializationMode")
        if state == "EventMode":
            return
        if self.me:
            self.update()
            self.ok("fmi3EnterContinuousTimeMode")
        else:
            if self.clocked:
                self.tick()
                self.ok("fmi3EnterStepMode")
            self.step(0.0)
        if state == "Terminated":
            self.ok("fmi3Terminate")

    def value(self):
        """The named variable's value, read with the getter of its declared type."""
        variable = self.named
        getter, kind = GETTERS[variable.type]
        out = (kind * 1)()
        refs = (c_uint32 * 1)(variable.valueReference)
        code = self.raw(getter, refs, 1, out, 1)
        assert code == fmi3OK, f"{getter} of {variable.name} returned {code}"
        return out[0]

    def refuses_as_terminated(self, log):
        """After an fmi3Error the instance is Terminated (FMI 3.0.2 §2.3.1): it refuses to
        initialise, and says so."""
        log.clear()
        code = self.raw("fmi3EnterInitializationMode", False, 0.0, 0.0, False, 0.0)
        assert code == fmi3Error, code
        assert log.find(fmi3Error, "illegal call sequence", "state Terminated"), log.dump()

    def carries_on(self):
        """From Instantiated, the instance initialises and runs as if nothing had happened."""
        self.enter("InitializationMode")
        self.ok("fmi3ExitInitializationMode")
        if self.me:
            self.update()
            self.ok("fmi3EnterContinuousTimeMode")
            self.ok("fmi3SetTime", self.h)
            n = self.fmu.md.numberOfContinuousStates
            self.ok("fmi3GetContinuousStateDerivatives", (c_double * n)(), n)
            return
        if self.clocked:
            self.tick()
            self.ok("fmi3EnterStepMode")
        self.step(0.0)
        self.step(self.h)


def instance_for(fmu, row, me, make_slave3, log3):
    slave = make_slave3(fmu, log3, event_mode=fmu.model_id in CLOCKED_IDS, model_exchange=me)
    return Case(fmu, slave, row, me)


@pytest.mark.parametrize("row, model_id", ROWS)
def test_bad_input_is_refused_with_its_reason_and_loses_nothing(row, model_id, fmus3, make_slave3,
                                                                log3):  # fmt: skip
    fmu, me = fmus3[model_id], row.get("me", False)
    case = instance_for(fmu, row, me, make_slave3, log3)
    state = row["state"]
    case.enter(state)
    case.prepare()
    args = [case.arg(a) for a in row["args"]]
    setter = row["function"].startswith("fmi3Set") and case.named is not None
    before = case.value() if setter else None
    expected = STATUSES[row["status"]]
    # A discarded call is not an error: the instance stays where it was, all of it.
    state_before = case.saved_bytes() if expected == fmi3Discard else None
    log3.clear()

    code = case.raw(row["function"], *args)

    assert_refused(row, code, expected, log3)
    if before is not None:
        assert_kept(case.named.name, before, case.value())
    if state_before is not None:
        assert case.saved_bytes() == state_before, "the discarded call changed the instance"
    if expected == fmi3Error:
        case.refuses_as_terminated(log3)
        log3.clear()
        case.ok("fmi3Reset")
    elif state != "Instantiated":
        log3.clear()
        case.ok("fmi3Reset")
    log3.clear()
    case.carries_on()
    assert log3.at_least(fmi3Warning) == [], log3.dump()


@pytest.mark.parametrize("model_id", CLOCKED_IDS)
def test_a_clocked_fmu_refuses_to_run_without_event_mode(model_id, fmus3, make_slave3, log3):
    # eventModeUsed = fmi3False: the clocked FMU cannot be instantiated (fmpy raises on NULL),
    # and says why; one instantiated right after, with Event Mode, works.
    with pytest.raises(Exception, match="instantiate"):
        make_slave3(fmus3[model_id], log3, event_mode=False)
    assert log3.find(fmi3Error, "event"), log3.dump()
    log3.clear()
    row = {"function": "fmi3DoStep"}
    instance_for(fmus3[model_id], row, False, make_slave3, log3).carries_on()
    assert log3.at_least(fmi3Warning) == [], log3.dump()


def test_model_exchange_discards_states_outside_the_domain(fmus3, make_slave3, log3):
    # FMI 3.0.2 §2.2.3: fmi3Discard when a function is evaluated outside its domain (the solver
    # retries with a smaller step); not an error, so the instance stays in Continuous-Time Mode
    # and evaluates again once the states are back in range.
    fmu = fmus3["HddPlant"]
    case = instance_for(fmu, {"function": "fmi3GetContinuousStateDerivatives"}, True, make_slave3,
                        log3)  # fmt: skip
    case.enter("ContinuousTimeMode")
    n = fmu.md.numberOfContinuousStates
    good = (c_double * n)()
    case.ok("fmi3GetContinuousStates", good, n)
    case.ok("fmi3SetContinuousStates", (c_double * n)(*([1e300] * n)), n)
    log3.clear()
    code = case.raw("fmi3GetContinuousStateDerivatives", (c_double * n)(), n)
    assert code == fmi3Discard, f"returned {code}; log:\n{log3.dump()}"
    assert log3.find(fmi3Discard, "fmi3GetContinuousStateDerivatives"), log3.dump()
    log3.clear()
    case.ok("fmi3SetContinuousStates", good, n)
    derivatives = (c_double * n)()
    case.ok("fmi3GetContinuousStateDerivatives", derivatives, n)
    assert all(d == d and abs(d) < float("inf") for d in derivatives), list(derivatives)
    assert log3.at_least(fmi3Warning) == [], log3.dump()
