"""The packaged FMI 3.0 FMUs for the fmpy suite: unpacked once, instances with a recording logger,
and the two masters the loop tests drive them with.

`cargo xtask package-fmu` writes them into `target/fmu/fmi3/` beside the 2.0 ones. The FMI 3.0
logger (`fmi3LogMessageCallback`) is not variadic, so unlike the 2.0 one each collector is its
own ctypes callback and needs no router. Test modules import the fixtures by name.
"""

import threading
from ctypes import byref, c_bool, c_double, c_uint
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import numpy as np
import pytest
from conftest import ESTIMATES, LAW_SIGNALS, LogCollector, LogRecord
from fmpy.fmi3 import FMU3Model, FMU3Slave

PLAIN_IDS = ("HddPlant", "HddAdaptiveController", "HddPidController", "HddServoLoop")
CLOCKED_IDS = ("HddAdaptiveControllerClocked", "HddPidControllerClocked")
FMI3_IDS = PLAIN_IDS + CLOCKED_IDS
# The clocks' value references as agreed for issue 19: `sample` = 37 (adaptive), 14 (PID).
SAMPLE_CLOCK = {"HddAdaptiveControllerClocked": 37, "HddPidControllerClocked": 14}
# The clock's interval, SPEC §5's sampling period.
SAMPLE_PERIOD = 1e-4


class Log3:
    """The `logMessage` callback handed to fmi3Instantiate…; records (status, category, message)
    and answers the 2.0 collector's queries (fmi3Warning is fmi2Warning, 1)."""

    def __init__(self):
        self._lock = threading.Lock()
        self.records = []

    def __call__(self, environment, status, category, message):
        self.append(LogRecord(
            instance="",
            status=status,
            category=(category or b"").decode("utf-8", "replace"),
            message=(message or b"").decode("utf-8", "replace"),
        ))  # fmt: skip

    append = LogCollector.append
    clear = LogCollector.clear
    at_least = LogCollector.at_least
    problems = LogCollector.problems
    find = LogCollector.find
    dump = LogCollector.dump


@dataclass
class Fmu3:
    """One packaged FMI 3.0 FMU, unpacked, its model description indexed by variable name."""

    model_id: str
    path: Path
    unzipdir: Path = field(repr=False)
    md: object = field(repr=False)
    variables: dict = field(default_factory=dict, repr=False)

    def vr(self, *names):
        return [self.variables[n].valueReference for n in names]

    def set(self, slave, **values):
        """Sets variables by name through the setter of each one's declared type."""
        for name, value in values.items():
            variable = self.variables[name]
            vr = [variable.valueReference]
            if variable.type == "Boolean":
                slave.setBoolean(vr, [bool(value)])
            elif variable.type == "Int32":
                slave.setInt32(vr, [int(value)])
            elif variable.type == "UInt64":
                slave.setUInt64(vr, [int(value)])
            else:
                slave.setFloat64(vr, [float(value)])

    def initialize(self, slave, start_time=0.0, stop_time=None, **values):
        """The given start values in Instantiated, then enter and exit Initialization Mode."""
        self.set(slave, **values)
        slave.enterInitializationMode(startTime=start_time, stopTime=stop_time)
        slave.exitInitializationMode()


@pytest.fixture(scope="session")
def fmus3(fmu_dir, tmp_path_factory):
    """Every FMI 3.0 FMU, extracted once per session."""
    directory = Path(fmu_dir) / "fmi3"
    missing = [m for m in FMI3_IDS if not (directory / f"{m}.fmu").is_file()]
    if missing:
        pytest.fail(
            f"FMI 3.0 FMUs missing from {directory}: {', '.join(missing)}; "
            "run `cargo xtask package-fmu`",
            pytrace=False,
        )
    out = {}
    for model_id in FMI3_IDS:
        path = directory / f"{model_id}.fmu"
        unzipdir = Path(fmpy.extract(str(path), str(tmp_path_factory.mktemp(f"fmi3_{model_id}"))))
        md = fmpy.read_model_description(str(unzipdir), validate=False)
        out[model_id] = Fmu3(model_id, path, unzipdir, md, {v.name: v for v in md.modelVariables})
    return out


class Slave3Factory:
    """FMU3Slave (or FMU3Model) instances with a Log3; frees whatever is left at teardown."""

    def __init__(self):
        self._live = []

    def __call__(self, fmu, log, name=None, event_mode=False, logging_on=True,
                 model_exchange=False):  # fmt: skip
        interface = fmu.md.modelExchange if model_exchange else fmu.md.coSimulation
        cls = FMU3Model if model_exchange else FMU3Slave
        slave = cls(
            guid=fmu.md.guid,
            modelIdentifier=interface.modelIdentifier,
            unzipDirectory=str(fmu.unzipdir),
            instanceName=name or fmu.model_id,
        )
        try:
            if model_exchange:
                slave.instantiate(loggingOn=logging_on, logMessage=log)
            else:
                slave.instantiate(loggingOn=logging_on, eventModeUsed=event_mode, logMessage=log)
        except Exception:
            slave.freeLibrary()
            raise
        self._live.append(slave)
        return slave

    def close(self):
        for slave in reversed(self._live):
            slave.freeInstance()
        self._live.clear()


@pytest.fixture
def make_slave3():
    factory = Slave3Factory()
    yield factory
    factory.close()


@pytest.fixture
def log3():
    return Log3()


def refs(values):
    return (c_uint * len(values))(*values)


def doubles(n):
    return (c_double * n)()


class Ports:
    """Fixed ctypes buffers for one FMU's Float64 variables, read and written by name through
    fmpy's `fmi3GetFloat64`/`fmi3SetFloat64` (each raises on a status above Warning)."""

    def __init__(self, fmu, slave, *names):
        self.slave, self.c = slave, slave.component
        self.n = len(names)
        self.vr = refs(fmu.vr(*names))
        self.values = doubles(self.n)

    def get(self):
        self.slave.fmi3GetFloat64(self.c, self.vr, self.n, self.values, self.n)
        return tuple(self.values)

    def set(self, *values):
        for i, value in enumerate(values):
            self.values[i] = value
        self.slave.fmi3SetFloat64(self.c, self.vr, self.n, self.values, self.n)


class Stepper:
    """`fmi3DoStep` through fmpy with fixed out-arguments; says whether it returned early."""

    def __init__(self, slave):
        self.slave, self.c = slave, slave.component
        self._flags = [c_bool() for _ in range(3)]
        self._last = c_double()

    def __call__(self, t, h):
        event, terminate, early = self._flags
        self.slave.fmi3DoStep(self.c, t, h, True, byref(event), byref(terminate), byref(early),
                              byref(self._last))  # fmt: skip
        assert not terminate.value, f"terminateSimulation at t = {t}"
        return early.value


class LoopPorts:
    """The buffers and steppers of one plant ↔ controller loop, as both masters use them."""

    def __init__(self, plant, plant_slave, controller, controller_slave):
        self.estimates = ESTIMATES if "W_norm" in controller.variables else ()
        self.plant_out = Ports(plant, plant_slave, "x", "v", "z")
        self.plant_u = Ports(plant, plant_slave, "u")
        self.measured = Ports(controller, controller_slave, "x", "v")
        self.law = Ports(controller, controller_slave, *LAW_SIGNALS)
        self.adapted = Ports(controller, controller_slave, *self.estimates)
        self.step_plant, self.step_controller = Stepper(plant_slave), Stepper(controller_slave)

    def read_estimates(self):
        return self.adapted.get() if self.estimates else ()

    def trace(self, rows, e_all):
        """{name: array} of the recorded rows, and `e_all`."""
        names = ("t", "x", "v", "z", *LAW_SIGNALS, *self.estimates)
        trace = {n: np.array(c) for n, c in zip(names, zip(*rows, strict=True), strict=True)}
        trace["e_all"] = np.array(e_all)
        return trace


def run_closed_loop3(plant, plant_slave, controller, controller_slave, step, steps, stride=1):
    """The FMI 2.0 suite's master (conftest's `run_closed_loop`, Gauss–Seidel) with FMI 3.0's
    calls: per point t_k = k·step the controller's estimates and the plant's x, v, z; x, v →
    controller; controller doStep(t_k); its u, e, x_ref; u → plant; plant doStep(t_k). The same
    {name: array} at every `stride`-th point plus `e_all`."""
    io = LoopPorts(plant, plant_slave, controller, controller_slave)
    rows, e_all = [], []
    for k in range(steps + 1):
        t = k * step
        est = io.read_estimates()
        x, v, z = io.plant_out.get()
        io.measured.set(x, v)
        assert not io.step_controller(t, step)
        signals = io.law.get()
        e_all.append(signals[1])
        if k % stride == 0:
            rows.append((t, x, v, z, *signals, *est))
        if k < steps:
            io.plant_u.set(signals[0])
            assert not io.step_plant(t, step)
    return io.trace(rows, e_all)


PLANT_FIRST = "plant-first"
CONTROLLER_FIRST = "controller-first"


def run_clocked_loop(plant, plant_slave, controller, controller_slave, steps, stride=1,
                     order=PLANT_FIRST, controller_steps=1):  # fmt: skip
    """The plain plant and a clocked controller, the controller in Event Mode at each tick, as
    the FMI 3.0.2 text lays it out: "fmi3EnterEventMode" when "an input Clock needs to be set"
    (Co-Simulation, State: Step Mode); in Event Mode "fmi3SetClock" activates the clock, the
    clocked variables are computed while it is active, and "each super-dense time instant
    concludes with a call to fmi3UpdateDiscreteStates", which deactivates it; then
    fmi3EnterStepMode (State: Event Mode). "During Step Mode, clocked variables can not be set
    or get", so u, e, x_ref are read at the tick only.

    The controller was instantiated with eventModeUsed = fmi3True and initialized, so it is in
    Event Mode at t_0 (fmi3ExitInitializationMode with eventModeUsed = fmi3True: Event Mode).
    Per tick t_k = k·T: (k > 0) enterEventMode; setClock(sample, active); the estimates; the
    plant's x, v, z → the controller's x, v; its u, e, x_ref; updateDiscreteStates (which must
    give the next tick as nextEventTime); enterStepMode. Between ticks the plant in one step of
    T and the controller in `controller_steps` steps, in `order`. Returns what
    `run_closed_loop3` does.
    """
    assert order in (PLANT_FIRST, CONTROLLER_FIRST), order
    period = SAMPLE_PERIOD
    io = LoopPorts(plant, plant_slave, controller, controller_slave)
    clock_vr = refs(controller.vr("sample"))
    active = (c_bool * 1)(True)
    c = controller_slave.component
    flags = [c_bool() for _ in range(5)]
    next_event = c_double()

    def hold_controller(t):
        h = period / controller_steps
        for j in range(controller_steps):
            assert not io.step_controller(t + j * h, h)

    def step_plant(t, u):
        io.plant_u.set(u)
        assert not io.step_plant(t, period)

    rows, e_all = [], []
    for k in range(steps + 1):
        t = k * period
        if k > 0:
            controller_slave.fmi3EnterEventMode(c)
        controller_slave.fmi3SetClock(c, clock_vr, 1, active)
        est = io.read_estimates()
        x, v, z = io.plant_out.get()
        io.measured.set(x, v)
        signals = io.law.get()
        controller_slave.fmi3UpdateDiscreteStates(c, *(byref(f) for f in flags), byref(next_event))
        need_update, terminate, _, _, next_defined = (f.value for f in flags)
        assert not need_update and not terminate, f"tick {k}"
        assert next_defined and abs(next_event.value - (k + 1) * period) <= 1e-12, next_event.value
        controller_slave.fmi3EnterStepMode(c)
        e_all.append(signals[1])
        if k % stride == 0:
            rows.append((t, x, v, z, *signals, *est))
        if k == steps:
            break
        if order == PLANT_FIRST:
            step_plant(t, signals[0])
            hold_controller(t)
        else:
            hold_controller(t)
            step_plant(t, signals[0])
    return io.trace(rows, e_all)
