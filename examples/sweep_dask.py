#!/usr/bin/env python3
"""A robustness sweep of the HDD servo FMUs on a Dask cluster, at the project's own sweep's speed.

    python examples/sweep_dask.py SAMPLES_CSV --out DIR [--scheduler ADDRESS] [--workers N]
                                  [--fmu-dir DIR] [--engine lab|fmpy] [--lab PATH]
                                  [--chunk N] [--timing FILE.json]

SAMPLES_CSV is a `samples.csv` as `cargo xtask sweep` writes it: a header `sample,<name>,...`
and one row per drive with the values of the swept FMU parameters. The run settings travel
beside it in `design.json` (`t_end`, `step`, `controllers`, `lambda`). The samples run on
`dask.distributed` workers, once per controller, and `DIR/results.csv` gets one row per sample
and controller in the Rust sweep's format: RMS e over [0, t_end], RMS e over t >= 5 s, max |e|
after 2 s, RMS u, max |u|, the adaptive law's final estimates, the status and, when the FMU
refused a value or a step failed, the FMU's logged message as the reason.

Two engines run a worker's samples:

- `lab` (the default): each task hands a chunk of `--chunk` samples (default: two chunks per
  worker thread) to the project's sweep program, `lab sweep-samples` (built by `cargo xtask
  sweep`, or `cargo build --release -p hdd-lab`), on one thread. The rows are the ones `cargo
  xtask sweep` writes, byte for byte, at its speed per core. Every worker must see `--lab` and
  `--fmu-dir` at the same paths (a shared file system on a real cluster).
- `fmpy`: the loop in Python with fmpy, one call per FMU per communication step, for a cluster
  that has the FMUs but not the lab binary (about 15 times slower per core). Like fmpy's own
  parameter-variation example, the FMUs are extracted once per worker process and reused. Its
  loop is the standard's Gauss-Seidel sequence at every communication point t_k = k*h: get the
  plant's x, v -> set them on the controller -> controller doStep(t_k, h) -> get its u (the law
  at t_k, held over the step) -> set u on the plant -> plant doStep(t_k, h).

Without `--scheduler` the script starts a `LocalCluster` of `--workers` processes (default: one
per core) with one thread each. `--timing` writes the wall time of the runs (after the cluster is
up) as JSON: samples, threads, seconds, samples per second per thread; and the CPU time the
runs cost the whole cluster (every worker process with the programs it ran, the scheduler, and
this client), as cpu_seconds and samples per CPU second.
"""

import argparse
import atexit
import csv
import json
import math
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from ctypes import byref, c_void_p
from pathlib import Path

from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
    fmi2Real,
    fmi2True,
    fmi2ValueReference,
)
from fmpy.logging import addLoggerProxy

DEFAULT_FMU_DIR = Path(__file__).resolve().parent.parent / "target" / "fmu"
DEFAULT_LAB = Path(__file__).resolve().parent.parent / "target" / "release" / "lab"
PLANT = "HddPlant"
CONTROLLERS = {"adaptive": "HddAdaptiveController", "pid": "HddPidController"}
ESTIMATES = ("W_norm", "sigma_hat", "m_hat", "phi_hat")
# results.csv's columns, in the Rust sweep's order (lab/src/sweep/records.rs).
COLUMNS = (
    "sample", "controller", "status", "rms_error", "rms_error_after_5s", "max_abs_error_after_2s",
    "rms_u", "max_abs_u", "final_W_norm", "final_sigma_hat", "final_m_hat", "final_phi_hat",
    "reason",
)  # fmt: skip
STATUS_NAMES = {2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal", 5: "fmi2Pending"}
# The Recorder (src/closed_loop.rs) compares sample times with this slack for rounding of k*h.
SLACK = 1e-9


# --- on the workers: the FMUs, extracted once per process -----------------------------------

_EXTRACTED = {}
_EXTRACT_LOCK = threading.Lock()


class Extracted:
    """One FMU unpacked into a folder of this worker, with its variables by name."""

    def __init__(self, path):
        self.description = read_model_description(str(path))
        self.unzipdir = extract(str(path), unzipdir=tempfile.mkdtemp(prefix="sweep-fmu-"))
        atexit.register(shutil.rmtree, self.unzipdir, True)
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.parameters = {
            v.name for v in self.description.modelVariables if v.causality == "parameter"
        }

    def vr(self, *names):
        return [self.variables[name].valueReference for name in names]


def extracted(path):
    """The FMU at `path`, extracted on the first call in this process and cached after."""
    key = str(Path(path).resolve())
    with _EXTRACT_LOCK:
        if key not in _EXTRACTED:
            _EXTRACTED[key] = Extracted(key)
        return _EXTRACTED[key]


# The dask configuration the script runs its cluster with (see `main`).
QUIET_CLUSTER = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
    "distributed.worker.memory.monitor-interval": "1s",
}


def cpu_seconds():
    """The CPU time of this process and the children it has waited for (the lab's runs)."""
    own, children = (resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN))
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def cluster_cpu_seconds(client, local):
    """The CPU time so far of every worker, the scheduler and this client. A LocalCluster's
    scheduler and nannies live in this process, so they are counted once, with the client."""
    total = sum(client.run(cpu_seconds).values()) + cpu_seconds()
    if not local:
        total += client.run_on_scheduler(cpu_seconds)
    return total


def extractions():
    """How many FMUs this worker process extracted (the script reports it per worker)."""
    return len(_EXTRACTED)


class _LogRouter:
    """fmpy's logger proxy calls ONE Python function per process; this one hands each message
    to the run whose `componentEnvironment` it carries."""

    def __init__(self):
        self.lock = threading.Lock()
        self.runs = {}
        self.next_id = 1
        self.function = fmi2CallbackLoggerTYPE(self.route)

    def route(self, env, instance, status, category, message):
        with self.lock:
            records = self.runs.get(env)
        if records is not None:
            text = (message or b"").decode("utf-8", "replace")
            records.append((status, (instance or b"").decode("utf-8", "replace"), text))

    def callbacks(self):
        """Callbacks for one instance, and the list its log messages go to."""
        with self.lock:
            env, self.next_id = self.next_id, self.next_id + 1
            records = self.runs[env] = []
        callbacks = fmi2CallbackFunctions()
        callbacks.logger = self.function
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        callbacks.componentEnvironment = c_void_p(env)
        addLoggerProxy(byref(callbacks))
        return env, callbacks, records

    def release(self, env):
        with self.lock:
            self.runs.pop(env, None)


_ROUTER = None


def router():
    global _ROUTER
    with _EXTRACT_LOCK:
        if _ROUTER is None:
            _ROUTER = _LogRouter()
        return _ROUTER


class Instance:
    """A fresh FMU2Slave of an extracted FMU whose log messages are kept."""

    def __init__(self, fmu, name):
        self.fmu = fmu
        self.name = name
        self.env, self.callbacks, self.log = router().callbacks()
        self.slave = FMU2Slave(
            guid=fmu.description.guid,
            unzipDirectory=fmu.unzipdir,
            modelIdentifier=fmu.description.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.slave.instantiate(callbacks=self.callbacks)

    def close(self):
        try:
            self.slave.terminate()
        except FMICallException:
            pass  # already in Error: freeing is all that is left
        self.slave.freeInstance()
        router().release(self.env)


def failure_reason(error, instances):
    """The Rust master's wording: `<function> on `<instance>` returned <status>: <FMU's message>`."""
    if not isinstance(error, FMICallException):
        return f"{type(error).__name__}: {error}"
    for instance in instances:
        logged = [r for r in instance.log if r[0] >= fmi2Error]
        if logged:
            status, name, message = logged[-1]
            return f"{error.function} on `{name}` returned {STATUS_NAMES.get(status, status)}: {message}"
    return str(error)


class Recorder:
    """The figures of merit of src/closed_loop.rs's `Recorder`, over the same samples t_k."""

    def __init__(self):
        self.count = 0
        self.sum_e2 = self.sum_u2 = self.late_sum_e2 = 0.0
        self.late_count = 0
        self.max_abs_error_after_2s = self.max_abs_u = 0.0
        self.final = None

    def push(self, t, e, u, estimates):
        self.sum_e2 += e * e
        self.sum_u2 += u * u
        if t >= 5.0 - SLACK:
            self.late_sum_e2 += e * e
            self.late_count += 1
        if t >= 2.0 - SLACK:
            self.max_abs_error_after_2s = max(self.max_abs_error_after_2s, abs(e))
        self.max_abs_u = max(self.max_abs_u, abs(u))
        self.final = estimates
        self.count += 1

    def metrics(self):
        n = max(self.count, 1)
        late = self.late_count
        final = self.final or (None,) * len(ESTIMATES)
        return {
            "rms_error": math.sqrt(self.sum_e2 / n),
            "rms_error_after_5s": math.sqrt(self.late_sum_e2 / late) if late else math.nan,
            "max_abs_error_after_2s": self.max_abs_error_after_2s,
            "rms_u": math.sqrt(self.sum_u2 / n),
            "max_abs_u": self.max_abs_u,
            **{f"final_{name}": value for name, value in zip(ESTIMATES, final)},
        }


def refs(value_references):
    """A C array of value references for fmpy's low-level calls."""
    return (fmi2ValueReference * len(value_references))(*value_references)


def closed_loop(plant_fmu, controller_fmu, controller, parameters, settings, label):
    """One run; returns its metrics, or raises what the FMUs raised (after freeing them)."""
    h = settings["step"]
    n = round(settings["t_end"] / h)
    stop = n * h  # t_end rounded to whole steps, as the Rust loops do
    plant = Instance(plant_fmu, f"{label}/{PLANT}")
    try:
        ctrl = Instance(controller_fmu, f"{label}/{CONTROLLERS[controller]}")
    except Exception:
        plant.close()
        raise
    try:
        starts = {"lambda": settings["lambda"]} if controller == "adaptive" else {}
        starts.update(parameters)
        unknown = [p for p in starts if p not in plant_fmu.parameters | controller_fmu.parameters]
        if unknown:
            raise KeyError(f"no parameter of the FMUs: {', '.join(unknown)}")
        for instance in (plant, ctrl):
            own = {k: v for k, v in starts.items() if k in instance.fmu.parameters}
            if own:
                instance.slave.setReal(instance.fmu.vr(*own), list(own.values()))
            instance.slave.setupExperiment(startTime=0.0, stopTime=stop)
        plant.slave.enterInitializationMode()
        ctrl.slave.enterInitializationMode()
        plant.slave.exitInitializationMode()
        ctrl.slave.exitInitializationMode()

        # fmpy's low-level calls on arrays made once (they still raise on an error status): the
        # controller's inputs are set straight from the plant's output array, and the plant's u
        # from the first element of the controller's.
        has_estimates = controller == "adaptive"
        names = ("u", "e", *(ESTIMATES if has_estimates else ()))
        plant_out, x_v = refs(plant_fmu.vr("x", "v")), (fmi2Real * 2)()
        plant_u = refs(plant_fmu.vr("u"))
        ctrl_in = refs(controller_fmu.vr("x", "v"))
        ctrl_out, out = refs(controller_fmu.vr(*names)), (fmi2Real * len(names))()
        p, c = plant.slave, ctrl.slave
        pc, cc = p.component, c.component
        recorder = Recorder()
        for k in range(n + 1):
            t = k * h
            p.fmi2GetReal(pc, plant_out, 2, x_v)
            c.fmi2SetReal(cc, ctrl_in, 2, x_v)
            if k < n:
                c.fmi2DoStep(cc, t, h, fmi2True)
                c.fmi2GetReal(cc, ctrl_out, len(out), out)
                p.fmi2SetReal(pc, plant_u, 1, out)  # out[0] is u
                p.fmi2DoStep(pc, t, h, fmi2True)
            else:
                # No step past the stop time: the last point reads the law at t_end right after
                # setting x, v, which the FMUs allow (and give the same value as after a step).
                c.fmi2GetReal(cc, ctrl_out, len(out), out)
            recorder.push(t, out[1], out[0], tuple(out[2:]) if has_estimates else None)
        return recorder.metrics()
    except Exception as error:
        error.reason = failure_reason(error, (plant, ctrl))
        raise
    finally:
        ctrl.close()
        plant.close()


def run_sample(index, parameters, settings, fmu_dir):
    """Every controller of `settings` on one drive: a results.csv row for each."""
    fmu_dir = Path(fmu_dir)
    rows = []
    for controller in settings["controllers"]:
        row = {"sample": index, "controller": controller}
        label = f"adaptive_lambda{settings['lambda']:g}" if controller == "adaptive" else "pid"
        try:
            plant_fmu = extracted(fmu_dir / f"{PLANT}.fmu")
            controller_fmu = extracted(fmu_dir / f"{CONTROLLERS[controller]}.fmu")
            metrics = closed_loop(plant_fmu, controller_fmu, controller, parameters, settings, label)
            row.update(status="ok", reason="", **metrics)
        except Exception as error:  # every failure is a row, never the end of the sweep
            reason = getattr(error, "reason", None) or f"{type(error).__name__}: {error}"
            row.update(status="failed", reason=reason)
        rows.append(row)
    return rows


def run_chunk(samples, settings, fmu_dir, lab):
    """The `lab` engine: samples [(index, {name: value})] through `lab sweep-samples` on one
    thread, in a scratch folder of this worker; returns the results.csv it wrote (header first)."""
    with tempfile.TemporaryDirectory(prefix="sweep-chunk-") as scratch:
        scratch = Path(scratch)
        names = list(samples[0][1])
        with open(scratch / "samples.csv", "w", newline="") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow(["sample", *names])
            # repr is the shortest text that reads back as the same float, as Rust writes it.
            writer.writerows([index, *(repr(values[n]) for n in names)] for index, values in samples)
        (scratch / "design.json").write_text(json.dumps(settings))
        command = [str(lab), "sweep-samples", str(scratch / "samples.csv"),
                   "--out", str(scratch / "results.csv"), "--fmu-dir", str(fmu_dir)]  # fmt: skip
        env = dict(os.environ, RAYON_NUM_THREADS="1")
        done = subprocess.run(command, capture_output=True, text=True, env=env)
        if done.returncode != 0:
            raise RuntimeError(f"`{' '.join(command)}` failed: {done.stderr.strip()}")
        return (scratch / "results.csv").read_text()


# --- on the client ---------------------------------------------------------------------------


def read_samples(path):
    """[(index, {name: value})] from samples.csv."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        if not header or header[0] != "sample":
            raise ValueError(f"{path}: expected a header `sample,<parameter>,...`, got {header}")
        names = header[1:]
        return [
            (int(row[0]), {name: float(value) for name, value in zip(names, row[1:])})
            for row in reader
        ]


def read_settings(samples_csv):
    path = Path(samples_csv).with_name("design.json")
    if not path.is_file():
        raise FileNotFoundError(f"{path}: the run settings `cargo xtask sweep` writes beside {samples_csv}")
    settings = json.loads(path.read_text())
    unknown = [c for c in settings["controllers"] if c not in CONTROLLERS]
    if unknown:
        raise ValueError(f"{path}: unknown controllers {unknown}")
    return settings


def cell(value):
    """A results.csv field: empty for no value, `NaN` as Rust writes it, else the float's repr."""
    if value is None:
        return ""
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else repr(value)
    return str(value)


def write_results(path, rows):
    order = list(CONTROLLERS)
    rows = sorted(rows, key=lambda r: (r["sample"], order.index(r["controller"])))
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(COLUMNS)
        for row in rows:
            writer.writerow([cell(row.get(c)) for c in COLUMNS])


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("samples_csv", type=Path, metavar="SAMPLES_CSV")
    parser.add_argument("--out", type=Path, required=True, help="folder for results.csv")
    parser.add_argument("--scheduler", metavar="ADDRESS",
                        help="connect to this Dask scheduler instead of starting a LocalCluster")  # fmt: skip
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="worker processes of the LocalCluster (default: one per core)")  # fmt: skip
    parser.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR,
                        help=f"folder with the FMUs, as the workers see it (default {DEFAULT_FMU_DIR})")  # fmt: skip
    parser.add_argument("--engine", choices=("lab", "fmpy"), default="lab",
                        help="lab: chunks through `lab sweep-samples` (default); fmpy: the loop in Python")  # fmt: skip
    parser.add_argument("--lab", type=Path, default=DEFAULT_LAB,
                        help=f"the lab binary, as the workers see it (default {DEFAULT_LAB})")  # fmt: skip
    parser.add_argument("--chunk", type=int,
                        help="samples per task of the lab engine (default: two tasks per worker thread)")  # fmt: skip
    parser.add_argument("--timing", type=Path, metavar="FILE.json",
                        help="write the wall time of the runs as JSON")  # fmt: skip
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be >= 1")
    if args.chunk is not None and args.chunk < 1:
        parser.error("--chunk must be >= 1")
    return args


def chunks(samples, size):
    """The samples in index order, cut into runs of `size`."""
    ordered = sorted(samples, key=lambda s: s[0])
    return [ordered[i : i + size] for i in range(0, len(ordered), size)]


def main(argv=None):
    args = parse_args(argv)
    try:
        samples = read_samples(args.samples_csv)
        settings = read_settings(args.samples_csv)
    except (OSError, ValueError, KeyError) as error:
        sys.exit(f"error: {error}")
    needed = [PLANT, *(CONTROLLERS[c] for c in settings["controllers"])]
    missing = [m for m in needed if not (args.fmu_dir / f"{m}.fmu").is_file()]
    if missing and args.scheduler is None:
        sys.exit(f"missing {', '.join(missing)} in {args.fmu_dir}: run `cargo xtask package-fmu` first")
    if args.engine == "lab" and args.scheduler is None and not args.lab.is_file():
        sys.exit(f"missing {args.lab}: build it with `cargo build --release -p hdd-lab` "
                 "(`cargo xtask sweep` builds it), or give --engine fmpy")  # fmt: skip
    args.out.mkdir(parents=True, exist_ok=True)

    import dask
    from dask.distributed import Client, LocalCluster, as_completed

    # Each task runs for seconds, and no dashboard is up: the bookkeeping meant for short tasks
    # and for the dashboard (a 10 ms sampling profiler, a 20 ms tick, a 500 ms system monitor)
    # would cost the idle cluster 0.09 CPU s per second, a tenth of a core. A worker started
    # by a LocalCluster gets this configuration; give an external cluster's workers the same.
    dask.config.set(QUIET_CLUSTER)
    cluster = None
    if args.scheduler is None:
        cluster = LocalCluster(
            n_workers=args.workers, threads_per_worker=1, processes=True, dashboard_address=None
        )
    client = Client(args.scheduler or cluster)
    try:
        # The workers import this file as a module, so its extraction cache lives per worker
        # process (a function of a `__main__` script would be shipped by value with each task).
        client.upload_file(__file__)
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        module = __import__(Path(__file__).stem)
        fmu_dir = str(args.fmu_dir.resolve())
        threads = sum(client.nthreads().values())
        cpu_before = cluster_cpu_seconds(client, local=cluster is not None)
        started = time.perf_counter()
        if args.engine == "lab":
            size = args.chunk or max(1, math.ceil(len(samples) / (2 * threads)))
            tasks = chunks(samples, size)
            lab = str(args.lab.resolve())
            futures = [
                client.submit(module.run_chunk, chunk, settings, fmu_dir, lab, pure=False)
                for chunk in tasks
            ]
        else:
            tasks = samples
            futures = [
                client.submit(module.run_sample, index, params, settings, fmu_dir, pure=False)
                for index, params in samples
            ]
        # Results kept by task, so the lab's chunks join in sample order.
        results = {future.key: None for future in futures}
        for done, future in enumerate(as_completed(futures), start=1):
            results[future.key] = future.result()
            if done % max(1, len(futures) // 10) == 0 or done == len(futures):
                rate = done / (time.perf_counter() - started)
                print(f"{done}/{len(futures)} tasks, {rate:.2f} tasks/s", file=sys.stderr)
        wall = time.perf_counter() - started
        cpu = cluster_cpu_seconds(client, local=cluster is not None) - cpu_before
        per_worker = client.run(module.extractions) if args.engine == "fmpy" else None
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    path = args.out / "results.csv"
    if args.engine == "lab":
        texts = [results[future.key] for future in futures]
        header = texts[0].splitlines(keepends=True)[0]
        path.write_text(header + "".join(t[len(header) :] for t in texts))
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    else:
        rows = [row for future in futures for row in results[future.key]]
        write_results(path, rows)
    failed = sum(r["status"] == "failed" for r in rows)
    print(f"samples: {len(samples)}, runs: {len(rows)}, failed: {failed}")
    print(f"wall time: {wall:.3f} s ({len(samples) / wall:.3f} samples/s on {threads} threads, "
          f"{len(tasks)} tasks; {cpu:.3f} CPU s, {len(samples) / cpu:.3f} samples per CPU s)")  # fmt: skip
    if per_worker is not None:
        print(f"FMUs extracted per worker: {sorted(per_worker.values())}")
    if args.timing is not None:
        timing = {"samples": len(samples), "threads": threads, "seconds": wall,
                  "samples_per_second_per_thread": len(samples) / (wall * threads),
                  "cpu_seconds": cpu, "samples_per_cpu_second": len(samples) / cpu}  # fmt: skip
        args.timing.write_text(json.dumps(timing, indent=2) + "\n")
    print(f"results: {path}")


if __name__ == "__main__":
    main()
