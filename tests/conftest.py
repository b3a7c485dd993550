"""Fixtures for the fmpy suite: the packaged FMUs, instances with a recording logger, native traces.

The FMUs are built by `cargo xtask package-fmu` into `target/fmu/`; the native closed-loop traces
come from `HDD_NATIVE_TRACE_DIR` (set by `cargo xtask test`) or, when pytest runs by hand, from one
`cargo run -p fmu-build -- reproduce --native` per session.
"""

import csv
import ctypes
import itertools
import json
import os
import subprocess
import threading
from ctypes import byref, c_void_p
from dataclasses import dataclass, field
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import calloc, free
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Warning,
)
from fmpy.logging import addLoggerProxy

REPO_ROOT = Path(__file__).resolve().parent.parent
MODEL_IDS = ("HddPlant", "HddAdaptiveController", "HddPidController", "HddServoLoop")
# Length of the native reference run [s]; the closed-loop tests compare over the same span.
NATIVE_T_END = 1.0


# --- logging --------------------------------------------------------------------------------
#
# fmi2CallbackLogger is variadic, so ctypes cannot receive it directly: fmpy's native proxy
# formats the message and forwards it to ONE process-wide Python function (the last one
# registered). Every collector therefore shares one router and is told apart by the
# componentEnvironment pointer the FMU hands back with each message.


@dataclass(frozen=True)
class LogRecord:
    instance: str
    status: int
    category: str
    message: str


class _LogRouter:
    """Forwards each message from fmpy's logger proxy to the collector owning its environment."""

    def __init__(self):
        self._lock = threading.Lock()
        self._collectors = {}
        self._ids = itertools.count(1)
        self.unrouted = []
        self.function = fmi2CallbackLoggerTYPE(self._route)

    def register(self, collector):
        with self._lock:
            env = next(self._ids)
            self._collectors[env] = collector
        return env

    def _route(self, env, instance, status, category, message):
        record = LogRecord(
            instance=(instance or b"").decode("utf-8", "replace"),
            status=status,
            category=(category or b"").decode("utf-8", "replace"),
            message=(message or b"").decode("utf-8", "replace"),
        )
        with self._lock:
            collector = self._collectors.get(env)
        if collector is None:
            self.unrouted.append(record)
        else:
            collector.append(record)


_ROUTER = _LogRouter()


class LogCollector:
    """The callbacks handed to fmi2Instantiate; records every (status, category, message)."""

    def __init__(self):
        self._lock = threading.Lock()
        self.records = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _ROUTER.function
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.callbacks.componentEnvironment = c_void_p(_ROUTER.register(self))
        self.arm()

    def arm(self):
        """(Re)points fmpy's proxy at the router; simulate_fmu(logger=...) would steal it."""
        addLoggerProxy(byref(self.callbacks))

    def append(self, record):
        with self._lock:
            self.records.append(record)

    def clear(self):
        with self._lock:
            self.records.clear()

    def at_least(self, status):
        with self._lock:
            return [r for r in self.records if r.status >= status]

    def problems(self):
        """Every warning or worse: a correct run logs none."""
        return self.at_least(fmi2Warning)

    def find(self, status, *fragments):
        """Records of exactly `status` whose message contains every fragment (case-insensitive)."""
        with self._lock:
            records = list(self.records)
        wanted = [f.lower() for f in fragments]
        return [
            r for r in records if r.status == status and all(f in r.message.lower() for f in wanted)
        ]

    def dump(self):
        with self._lock:
            return "\n".join(
                f"[{r.status}] {r.instance} {r.category}: {r.message}" for r in self.records
            )


@pytest.fixture
def log():
    return LogCollector()


# --- the packaged FMUs ----------------------------------------------------------------------


@dataclass
class Fmu:
    """One packaged FMU, unpacked, with its model description indexed by variable name."""

    model_id: str
    path: Path
    unzipdir: Path = field(repr=False)
    md: object = field(repr=False)
    variables: dict = field(default_factory=dict, repr=False)

    def vr(self, *names):
        return [self.variables[n].valueReference for n in names]

    def start(self, name):
        return self.variables[name].start

    def set(self, slave, **values):
        """Sets variables by name, each through the setter of its declared type."""
        for name, value in values.items():
            variable = self.variables[name]
            vr = [variable.valueReference]
            if variable.type == "Boolean":
                slave.setBoolean(vr, [bool(value)])
            elif variable.type == "Integer":
                slave.setInteger(vr, [int(value)])
            else:
                slave.setReal(vr, [float(value)])

    def get(self, slave, *names):
        """Reads Real variables by name."""
        return slave.getReal(self.vr(*names))

    def initialize(self, slave, start_time=0.0, stop_time=None, tolerance=None, **values):
        """setupExperiment, the given start values, then enter and exit initialization."""
        slave.setupExperiment(tolerance=tolerance, startTime=start_time, stopTime=stop_time)
        self.set(slave, **values)
        slave.enterInitializationMode()
        slave.exitInitializationMode()


@pytest.fixture(scope="session")
def fmu_dir():
    """`HDD_FMU_DIR` as `cargo xtask test` sets it, else the packaging default."""
    return Path(os.environ.get("HDD_FMU_DIR") or REPO_ROOT / "target" / "fmu")


@pytest.fixture(scope="session")
def fmus(fmu_dir, tmp_path_factory):
    """Every FMU of MODEL_IDS, extracted once per session."""
    missing = [m for m in MODEL_IDS if not (fmu_dir / f"{m}.fmu").is_file()]
    if missing:
        pytest.fail(
            f"FMUs missing from {fmu_dir}: {', '.join(missing)}; run `cargo xtask package-fmu`",
            pytrace=False,
        )
    out = {}
    for model_id in MODEL_IDS:
        path = fmu_dir / f"{model_id}.fmu"
        unzipdir = Path(fmpy.extract(str(path), str(tmp_path_factory.mktemp(model_id))))
        md = fmpy.read_model_description(str(unzipdir), validate=False)
        variables = {v.name: v for v in md.modelVariables}
        out[model_id] = Fmu(model_id, path, unzipdir, md, variables)
    return out


def _packaged(fmu_dir, name):
    path = Path(fmu_dir) / name
    if not path.is_file():
        pytest.fail(f"{path} missing; run `cargo xtask package-fmu`", pytrace=False)
    return path


@pytest.fixture(scope="session")
def ssp_path(fmu_dir):
    """The packaged SSP system of the plant and the adaptive controller: the loop alone."""
    return _packaged(fmu_dir, "HddServoLoop.ssp")


@pytest.fixture(scope="session")
def ssp_ports_path(fmu_dir):
    """The same system with its own connectors: the open inputs and every output."""
    return _packaged(fmu_dir, "HddServoLoopPorts.ssp")


@pytest.fixture(params=MODEL_IDS)
def any_fmu(request, fmus):
    return fmus[request.param]


@pytest.fixture
def plant(fmus):
    return fmus["HddPlant"]


@pytest.fixture
def adaptive(fmus):
    return fmus["HddAdaptiveController"]


@pytest.fixture
def pid(fmus):
    return fmus["HddPidController"]


class SlaveFactory:
    """Creates FMU2Slave instances with a LogCollector; frees whatever is left at teardown."""

    def __init__(self):
        self._live = []

    def __call__(self, fmu, log, name=None, guid=None, instantiate=True, logging_on=True):
        slave = FMU2Slave(
            guid=fmu.md.guid if guid is None else guid,
            modelIdentifier=fmu.model_id,
            unzipDirectory=str(fmu.unzipdir),
            instanceName=name or fmu.model_id,
        )
        if instantiate:
            log.arm()
            try:
                slave.instantiate(callbacks=log.callbacks, loggingOn=logging_on)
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
def make_slave():
    factory = SlaveFactory()
    yield factory
    factory.close()


# --- the co-simulation master -----------------------------------------------------------


LAW_SIGNALS = ("u", "e", "x_ref")
ESTIMATES = ("W_norm", "sigma_hat", "m_hat", "phi_hat")
# The calling sequences a master can follow at each communication point t_k (README table).
GAUSS_SEIDEL = "gauss-seidel"  # set x, v -> controller doStep -> get u -> set u -> plant doStep
SET_THEN_GET = "set-then-get"  # set x, v -> get u (no step between: outside FMI 2.0 CS) -> steps
SEQUENCES = (GAUSS_SEIDEL, SET_THEN_GET)


def run_closed_loop(
    plant, plant_slave, controller, controller_slave, step, steps, stride=1,
    sequence=GAUSS_SEIDEL,
):  # fmt: skip
    """Plant ↔ controller at a fixed communication step, as SPEC §4 describes the master.

    Per point t_k = k·step, by default the standard's sequence: the controller's estimates (at
    t_k) and the plant's x, v, z; x, v → controller; controller doStep(t_k) (also at the last
    point, so the controller needs no stop time there); its u, e, x_ref, the law at t_k held
    over the step; u → plant; plant doStep(t_k). `SET_THEN_GET` reads u right after setting x, v
    and steps the controller after. Returns {name: array} at every `stride`-th point plus
    `e_all`, the error at every point, for RMS values.
    """
    assert sequence in SEQUENCES, sequence
    estimates = ESTIMATES if "W_norm" in controller.variables else ()
    p_vr = (ctypes.c_uint * 3)(*plant.vr("x", "v", "z"))
    p_val = (ctypes.c_double * 3)()
    u_vr = (ctypes.c_uint * 1)(*plant.vr("u"))
    u_val = (ctypes.c_double * 1)()
    c_in_vr = (ctypes.c_uint * 2)(*controller.vr("x", "v"))
    c_in_val = (ctypes.c_double * 2)()
    law_vr = (ctypes.c_uint * 3)(*controller.vr(*LAW_SIGNALS))
    law_val = (ctypes.c_double * 3)()
    est_vr = (ctypes.c_uint * len(estimates))(*controller.vr(*estimates))
    est_val = (ctypes.c_double * len(estimates))()
    pc, cc = plant_slave.component, controller_slave.component
    rows, e_all = [], []
    for k in range(steps + 1):
        t = k * step
        if estimates:
            controller_slave.fmi2GetReal(cc, est_vr, len(estimates), est_val)
        plant_slave.fmi2GetReal(pc, p_vr, 3, p_val)
        c_in_val[0], c_in_val[1] = p_val[0], p_val[1]
        controller_slave.fmi2SetReal(cc, c_in_vr, 2, c_in_val)
        if sequence == GAUSS_SEIDEL:
            controller_slave.fmi2DoStep(cc, t, step, 1)
            controller_slave.fmi2GetReal(cc, law_vr, 3, law_val)
        else:
            controller_slave.fmi2GetReal(cc, law_vr, 3, law_val)
            if k < steps:
                controller_slave.fmi2DoStep(cc, t, step, 1)
        e_all.append(law_val[1])
        if k % stride == 0:
            rows.append((t, p_val[0], p_val[1], p_val[2], *law_val, *est_val))
        if k < steps:  # the last point is only sampled
            u_val[0] = law_val[0]
            plant_slave.fmi2SetReal(pc, u_vr, 1, u_val)
            plant_slave.fmi2DoStep(pc, t, step, 1)
    names = ("t", "x", "v", "z", *LAW_SIGNALS, *estimates)
    trace = {n: np.array(col) for n, col in zip(names, zip(*rows, strict=True), strict=True)}
    trace["e_all"] = np.array(e_all)
    return trace


@pytest.fixture
def closed_loop(fmus, make_slave):
    """`closed_loop(controller_id, log, step, steps, stride, name, sequence, **values)`."""

    def run(
        controller_id, log, step=1e-4, steps=10000, stride=10, name="", sequence=GAUSS_SEIDEL,
        **values,
    ):  # fmt: skip
        plant = fmus["HddPlant"]
        controller = fmus[controller_id]
        plant_slave = make_slave(plant, log, name=f"plant{name}")
        controller_slave = make_slave(controller, log, name=f"controller{name}")
        plant.initialize(plant_slave)
        controller.initialize(controller_slave, **values)
        return run_closed_loop(
            plant, plant_slave, controller, controller_slave, step, steps, stride, sequence
        )

    return run


# --- the native reference traces ------------------------------------------------------------


def _read_trace(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    data = np.array([[float(v) for v in row] for row in body], dtype=np.float64)
    return {name: data[:, i] for i, name in enumerate(header)}


def _reproduce(out, *options, t_end=NATIVE_T_END):
    command = [
        "cargo", "run", "-q", "-p", "fmu-build", "--", "reproduce", "--native",
        "--t-end", str(t_end), "--no-figures", "--out", str(out), *options,
    ]  # fmt: skip
    done = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(
            f"`{' '.join(command)}` failed ({done.returncode}):\n{done.stderr}", pytrace=False
        )


@pytest.fixture(scope="session")
def native_10s(tmp_path_factory):
    """The exact loop over the paper's 10 s (SPEC §5): trace (every 1 ms) and its summary."""
    out = tmp_path_factory.mktemp("native_10s")
    _reproduce(out, "--controller", "adaptive", "--lambda", "1", t_end=10.0)
    (run,) = json.loads((out / "summary.json").read_text())["runs"]
    data = np.genfromtxt(out / run["trace"], delimiter=",", names=True)
    return data, run


def _adaptive_trace(directory, lam):
    """`adaptive_lambda<λ>.csv` as `reproduce` names it; `adaptive.csv` is the λ = 1 run."""
    names = [f"adaptive_lambda{lam:g}.csv"] + (["adaptive.csv"] if lam == 1.0 else [])
    for name in names:
        if (Path(directory) / name).is_file():
            return Path(directory) / name
    return None


@pytest.fixture(scope="session")
def native_trace_dir(tmp_path_factory):
    given = os.environ.get("HDD_NATIVE_TRACE_DIR")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("native")
    _reproduce(out, "--controller", "both", "--lambda", "1,5")
    return out


class NativeTraces:
    """`traces["pid"]`, `traces[λ]` (adaptive): {column: array}, each read on first use.

    A λ the given directory lacks (the xtask writes the default runs only) is run by
    `reproduce` into a directory of its own.
    """

    def __init__(self, directory, tmp_path_factory):
        self._directory = Path(directory)
        self._tmp = tmp_path_factory
        self._cache = {}

    def __getitem__(self, key):
        if key not in self._cache:
            self._cache[key] = _read_trace(self._path(key))
        return self._cache[key]

    def _path(self, key):
        if key == "pid":
            path = self._directory / "pid.csv"
            if not path.is_file():
                pytest.fail(f"no pid.csv in {self._directory}", pytrace=False)
            return path
        path = _adaptive_trace(self._directory, key)
        if path is None:
            extra = self._tmp.mktemp(f"native_lambda{key:g}")
            _reproduce(extra, "--controller", "adaptive", "--lambda", f"{key:g}")
            path = _adaptive_trace(extra, key)
        if path is None:
            pytest.fail(f"reproduce wrote no adaptive λ = {key:g} trace", pytrace=False)
        return path


@pytest.fixture(scope="session")
def native_traces(native_trace_dir, tmp_path_factory):
    return NativeTraces(native_trace_dir, tmp_path_factory)


@pytest.fixture
def master():
    """The bare closed-loop master, for tests that create and schedule the instances."""
    return run_closed_loop
