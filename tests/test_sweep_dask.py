"""`examples/sweep_dask.py` on dask.distributed with two worker processes, against the packaged FMUs.

The script against the Rust sweep: the 20 drives `cargo xtask test` sweeps into
`HDD_RUST_SWEEP_DIR` before pytest (or, run by hand, one `cargo run -p fmu-build -- sweep` per
session), run again on a LocalCluster with two worker processes: with the `lab` engine (chunks
handed to `lab sweep-samples`, `HDD_LAB`) results.csv byte for byte, with the `fmpy` engine (the
loop in Python, an independent importer) every row equal to 1e-9 relative. And the fmpy engine on
its own: the rows it writes, the FMU's messages on refused samples, the Recorder's windows, that
the distributed run equals a serial one, and the `--scheduler` path; the lab engine's rows of the
same samples equal to it.
"""

import csv
import importlib.util
import json
import math
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
SCRIPT = REPO_ROOT / "examples" / "sweep_dask.py"
T_END = 0.2  # 2000 communication steps: short, but past the first transient
SETTINGS = {
    "t_end": T_END, "step": 1e-4, "controllers": ["adaptive", "pid"], "lambda": 1.0, "seed": 1,
    "method": "latin-hypercube", "samples": 6, "spread": ["m=±20%", "fc=±30%", "fs=±30%"],
}  # fmt: skip
# Four drives the FMUs accept, one breaking fc <= fs (refused at fmi2ExitInitializationMode),
# one with m < 0 (refused by fmi2SetReal).
SAMPLES = [
    (0, 1.0, 1.0, 1.5),
    (1, 1.2, 0.8, 1.4),
    (2, 0.85, 1.25, 1.9),
    (3, 1.6, 1.5, 1.5),
    (4, 1.1, 1.6, 1.5),
    (5, -0.5, 1.0, 1.5),
]
COLUMNS = (
    "sample,controller,status,rms_error,rms_error_after_5s,max_abs_error_after_2s,rms_u,"
    "max_abs_u,final_W_norm,final_sigma_hat,final_m_hat,final_phi_hat,reason"
)


def load_module():
    spec = importlib.util.spec_from_file_location("sweep_dask", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def samples_csv(tmp_path_factory):
    """samples.csv and design.json in the layout `cargo xtask sweep` writes (records.rs)."""
    folder = tmp_path_factory.mktemp("sweep_design")
    with open(folder / "samples.csv", "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(["sample", "m", "fc", "fs"])
        writer.writerows(SAMPLES)
    (folder / "design.json").write_text(json.dumps(SETTINGS, indent=2))
    return folder / "samples.csv"


def run_script(*args, cwd):
    command = [sys.executable, str(SCRIPT), *map(str, args)]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def local_run(samples_csv, fmu_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep_local")
    done = run_script(samples_csv, "--out", out, "--workers", 2, "--fmu-dir", fmu_dir,
                      "--engine", "fmpy", cwd=out)  # fmt: skip
    assert done.returncode == 0, done.stderr
    return out / "results.csv", done.stdout


def read_rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_every_sample_gets_a_row_per_controller_and_refusals_carry_the_fmus_message(local_run):
    results, stdout = local_run
    assert results.read_text().splitlines()[0] == COLUMNS
    rows = read_rows(results)
    assert [(int(r["sample"]), r["controller"]) for r in rows] == [
        (s[0], c) for s in SAMPLES for c in ("adaptive", "pid")
    ]
    by = {(int(r["sample"]), r["controller"]): r for r in rows}
    for controller, label in (("adaptive", "adaptive_lambda1"), ("pid", "pid")):
        fc = by[(4, controller)]
        assert fc["status"] == "failed"
        assert fc["reason"].startswith(
            f"fmi2ExitInitializationMode on `{label}/HddPlant` returned fmi2Error: "
        ), fc["reason"]
        assert "parameter `fc` = 1.6 must be <= `fs`" in fc["reason"]
        m = by[(5, controller)]
        assert m["status"] == "failed"
        assert m["reason"].startswith(f"fmi2SetReal on `{label}/HddPlant` returned fmi2Error: ")
        assert "parameter `m` = -0.5 must be > 0" in m["reason"]
        for failed in (fc, m):
            assert all(failed[c] == "" for c in COLUMNS.split(",")[3:-1]), failed
    for index in range(4):
        for controller in ("adaptive", "pid"):
            row = by[(index, controller)]
            assert row["status"] == "ok" and row["reason"] == "", row
            for metric in ("rms_error", "rms_u", "max_abs_u"):
                assert 0.0 < float(row[metric]) < math.inf, (metric, row)
            # The Recorder's windows: nothing at t >= 5 s (NaN), nothing at t >= 2 s (0.0).
            assert row["rms_error_after_5s"] == "NaN"
            assert float(row["max_abs_error_after_2s"]) == 0.0
            estimates = [row[f"final_{n}"] for n in ("W_norm", "sigma_hat", "m_hat", "phi_hat")]
            if controller == "adaptive":
                assert all(math.isfinite(float(e)) for e in estimates), row
                assert float(row["final_W_norm"]) > 0.0  # the network adapted
            else:
                assert estimates == ["", "", "", ""]
        # u saturates at the paper's u_max = 50 N in the first transient, for every drive.
        assert float(by[(index, "pid")]["max_abs_u"]) == pytest.approx(50.0, abs=0.1)
    # Different drives, different runs.
    assert by[(0, "adaptive")]["rms_error"] != by[(1, "adaptive")]["rms_error"]
    assert "samples: 6, runs: 12, failed: 4" in stdout


def test_each_worker_extracts_each_fmu_at_most_once(local_run):
    _, stdout = local_run
    line = next(l for l in stdout.splitlines() if l.startswith("FMUs extracted per worker: "))
    counts = json.loads(line.split(": ", 1)[1])
    assert len(counts) == 2, line
    # Three FMUs, whatever number of tasks a worker ran (every worker ran several).
    assert all(0 <= c <= 3 for c in counts) and sum(counts) >= 3, line


def test_the_distributed_rows_equal_a_serial_run_in_this_process(local_run, samples_csv, fmu_dir):
    results, _ = local_run
    module = load_module()
    samples = module.read_samples(samples_csv)
    settings = module.read_settings(samples_csv)
    serial = [row for i, p in samples for row in module.run_sample(i, p, settings, str(fmu_dir))]
    expected = [[module.cell(r.get(c)) for c in module.COLUMNS] for r in serial]
    with open(results, newline="") as f:
        written = list(csv.reader(f))[1:]
    assert written == expected


def test_scheduler_connects_to_an_existing_cluster(local_run, samples_csv, fmu_dir, tmp_path):
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:  # fmt: skip
        done = run_script(samples_csv, "--out", tmp_path, "--scheduler", cluster.scheduler_address,
                          "--fmu-dir", fmu_dir, "--engine", "fmpy", cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "results.csv").read_bytes() == local_run[0].read_bytes()


def test_the_recorder_takes_the_rust_recorders_windows():
    recorder = load_module().Recorder()
    # Samples at t = 0 … 6 s: e = t + 1, u = −2t; the W_norm estimate the last one.
    for k in range(7):
        recorder.push(float(k), k + 1.0, -2.0 * k, (0.1 * k, 0.0, 1.0, 0.5))
    m = recorder.metrics()
    assert m["rms_error"] == pytest.approx(math.sqrt(sum((k + 1) ** 2 for k in range(7)) / 7))
    assert m["rms_error_after_5s"] == pytest.approx(math.sqrt((36 + 49) / 2))  # t = 5, 6
    assert m["max_abs_error_after_2s"] == 7.0
    assert m["max_abs_u"] == 12.0
    assert m["rms_u"] == pytest.approx(math.sqrt(sum(4 * k * k for k in range(7)) / 7))
    assert m["final_W_norm"] == pytest.approx(0.6)
    # A sample a rounding error before 2 s counts, as in the Rust loop.
    late = load_module().Recorder()
    late.push(2.0 - 1e-12, 3.0, 0.0, None)
    assert late.metrics()["max_abs_error_after_2s"] == 3.0
    assert late.metrics()["final_W_norm"] is None


def test_bad_inputs_are_refused_with_the_reason(samples_csv, fmu_dir, tmp_path):
    no_design = tmp_path / "samples.csv"
    no_design.write_text(samples_csv.read_text())
    done = run_script(no_design, "--out", tmp_path / "o", "--fmu-dir", fmu_dir, cwd=tmp_path)
    assert done.returncode != 0 and "design.json" in done.stderr, done.stderr
    bad_header = tmp_path / "h" / "samples.csv"
    bad_header.parent.mkdir()
    bad_header.write_text("index,m\n0,1.0\n")
    (bad_header.parent / "design.json").write_text(json.dumps(SETTINGS))
    done = run_script(bad_header, "--out", tmp_path / "o", "--fmu-dir", fmu_dir, cwd=tmp_path)
    assert done.returncode != 0 and "expected a header `sample," in done.stderr, done.stderr
    done = run_script(samples_csv, "--out", tmp_path / "o", "--fmu-dir", tmp_path, cwd=tmp_path)
    assert done.returncode != 0 and "run `cargo xtask package-fmu` first" in done.stderr


RUST_SWEEP = {"samples": 20, "t_end": 0.2}  # Context::rust_sweep in fmu-build/src/testcmd.rs


@pytest.fixture(scope="module")
def rust_sweep(tmp_path_factory):
    """A Rust sweep's folder: samples.csv, design.json, results.csv."""
    given = os.environ.get("HDD_RUST_SWEEP_DIR")
    if given:
        return Path(given)
    out = tmp_path_factory.mktemp("rust_sweep")
    command = ["cargo", "run", "-q", "-p", "fmu-build", "--", "sweep", "--out", str(out),
               "--samples", str(RUST_SWEEP["samples"]), "--t-end", str(RUST_SWEEP["t_end"])]  # fmt: skip
    subprocess.run(command, cwd=REPO_ROOT, check=True, timeout=900)
    return out


def same_number(a, b):
    """Two results.csv cells: both empty, both NaN, or equal to 1e-9 relative."""
    if a == "" or b == "":
        return a == b
    x, y = float(a), float(b)
    if math.isnan(x) or math.isnan(y):
        return math.isnan(x) and math.isnan(y)
    return math.isclose(x, y, rel_tol=1e-9, abs_tol=0.0)


def test_the_dask_run_equals_the_rust_sweep_row_by_row(rust_sweep, fmu_dir, tmp_path):
    settings = json.loads((rust_sweep / "design.json").read_text())
    assert {k: settings[k] for k in RUST_SWEEP} == RUST_SWEEP, settings
    started = time.perf_counter()
    done = run_script(rust_sweep / "samples.csv", "--out", tmp_path, "--workers", 2,
                      "--fmu-dir", fmu_dir, "--engine", "fmpy", cwd=tmp_path)  # fmt: skip
    wall = time.perf_counter() - started
    assert done.returncode == 0, done.stderr
    print(f"sweep_dask.py --engine fmpy, {settings['samples']} drives on 2 workers: {wall:.1f} s")
    rust_text, dask_text = ((d / "results.csv").read_text() for d in (rust_sweep, tmp_path))
    assert rust_text.splitlines()[0] == dask_text.splitlines()[0] == COLUMNS
    rust, dask = read_rows(rust_sweep / "results.csv"), read_rows(tmp_path / "results.csv")
    keys = [(r["sample"], r["controller"]) for r in rust]
    assert keys == [(d["sample"], d["controller"]) for d in dask]
    assert len(keys) == 2 * settings["samples"]
    for r, d in zip(rust, dask):
        assert (r["status"], r["reason"]) == (d["status"], d["reason"]), (r, d)
        for column in COLUMNS.split(",")[3:-1]:
            assert same_number(r[column], d[column]), (column, r, d)
    statuses = {r["status"] for r in rust}
    # The comparison covers finished runs and refusals with the FMU's message alike.
    assert statuses == {"ok", "failed"}, statuses
    assert all("must be <= `fs`" in r["reason"] for r in rust if r["status"] == "failed")


@pytest.fixture(scope="module")
def lab():
    """The lab binary: `HDD_LAB` (which `cargo xtask test` sets), or the workspace's release build."""
    path = Path(os.environ.get("HDD_LAB") or REPO_ROOT / "target" / "release" / "lab")
    assert path.is_file(), f"no {path}: `cargo xtask sweep` (or `cargo build --release -p hdd-lab`) builds it"
    return path


def test_the_lab_engine_writes_the_rust_sweeps_results_byte_for_byte(rust_sweep, fmu_dir, lab, tmp_path):
    # Chunks of 3: seven tasks over two workers, the last one short.
    timing = tmp_path / "timing.json"
    done = run_script(rust_sweep / "samples.csv", "--out", tmp_path, "--workers", 2, "--fmu-dir", fmu_dir,
                      "--lab", lab, "--chunk", 3, "--timing", timing, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "7 tasks" in done.stdout, done.stdout
    assert (tmp_path / "results.csv").read_bytes() == (rust_sweep / "results.csv").read_bytes()
    measured = json.loads(timing.read_text())
    assert measured["samples"] == 20 and measured["threads"] == 2, measured
    assert measured["cpu_seconds"] > 0, measured
    assert measured["samples_per_cpu_second"] == pytest.approx(20 / measured["cpu_seconds"])
    print(f"sweep_dask.py --engine lab: {measured['samples_per_second_per_thread']:.1f} samples/s per worker, "
          f"{measured['cpu_seconds']:.2f} CPU s")  # fmt: skip


def test_a_workers_cpu_time_counts_the_programs_it_ran():
    dask_script = load_module()
    # What a chunk costs is spent in the `lab` process a worker waits for: a child burning
    # 0.3 s of CPU must show in the worker's count.
    burn = "import time\nend = time.process_time() + 0.3\nwhile time.process_time() < end: pass"
    before = dask_script.cpu_seconds()
    subprocess.run([sys.executable, "-c", burn], check=True)
    assert dask_script.cpu_seconds() - before >= 0.3


def test_the_lab_engine_gives_the_fmpy_engines_rows_and_refusals(local_run, samples_csv, fmu_dir, lab, tmp_path):
    done = run_script(samples_csv, "--out", tmp_path, "--workers", 2, "--fmu-dir", fmu_dir,
                      "--lab", lab, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "samples: 6, runs: 12, failed: 4" in done.stdout
    fmpy, ours = read_rows(local_run[0]), read_rows(tmp_path / "results.csv")
    assert [(r["sample"], r["controller"]) for r in fmpy] == [(r["sample"], r["controller"]) for r in ours]
    for f, o in zip(fmpy, ours):
        assert (f["status"], f["reason"]) == (o["status"], o["reason"]), (f, o)
        for column in COLUMNS.split(",")[3:-1]:
            assert same_number(f[column], o[column]), (column, f, o)


def test_the_lab_engine_says_what_to_build_when_the_binary_is_missing(samples_csv, fmu_dir, tmp_path):
    done = run_script(samples_csv, "--out", tmp_path, "--fmu-dir", fmu_dir, "--lab", tmp_path / "nope",
                      cwd=tmp_path)  # fmt: skip
    assert done.returncode != 0 and "cargo build --release -p hdd-lab" in done.stderr, done.stderr
