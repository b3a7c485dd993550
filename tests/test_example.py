"""`examples/closed_loop_fmpy.py`, run headless as a user would, agrees with the native loop."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parent.parent
EXAMPLE = REPO_ROOT / "examples" / "closed_loop_fmpy.py"
T_END = 0.5  # long enough for the transient and the adaptation, short for a test


@pytest.fixture(scope="module")
def native_summary(tmp_path_factory):
    """`reproduce`'s summary.json for the same horizon: {(controller, λ): run}."""
    out = tmp_path_factory.mktemp("native_example")
    command = [
        "cargo", "run", "-q", "-p", "fmu-build", "--", "reproduce", "--native", "--t-end",
        str(T_END), "--no-figures", "--out", str(out), "--controller", "both", "--lambda", "1,5",
    ]  # fmt: skip
    done = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True)
    if done.returncode != 0:
        pytest.fail(f"`{' '.join(command)}` failed:\n{done.stderr}", pytrace=False)
    runs = json.loads((out / "summary.json").read_text())["runs"]
    return {(r["controller"], r["lambda"]): r for r in runs}


def run_example(fmu_dir, *args, cwd):
    command = [sys.executable, str(EXAMPLE), "--t-end", str(T_END), "--fmu-dir", str(fmu_dir)]
    done = subprocess.run([*command, *args], cwd=cwd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def printed(stdout, label, unit):
    match = re.search(rf"^{re.escape(label)}: (\S+) {unit}$", stdout, re.MULTILINE)
    assert match, f"no `{label}` line in:\n{stdout}"
    return float(match.group(1))


@pytest.mark.parametrize(
    "args, key",
    [([], ("adaptive", 1.0)), (["--lambda", "5"], ("adaptive", 5.0)),
     (["--controller", "pid"], ("pid", None))],  # fmt: skip
    ids=["adaptive", "adaptive_lambda5", "pid"],
)
def test_example_prints_the_native_rms_error_and_peak_force(
    args, key, fmu_dir, native_summary, tmp_path
):
    stdout = run_example(fmu_dir, *args, cwd=tmp_path)
    native = native_summary[key]
    assert native["t_end"] == T_END and native["step"] == 1e-4
    # Same loop, same law, same floating-point operations: agreement to rounding.
    rms_error = printed(stdout, "RMS tracking error", "m")
    assert rms_error == pytest.approx(native["rms_error"], rel=1e-9)
    assert printed(stdout, "peak |u|", "N") == pytest.approx(native["max_abs_u"], rel=1e-9)


def test_larger_lambda_tracks_better_in_the_example(fmu_dir, tmp_path):
    # SPEC §5 claim 3, from the example's own output.
    slow = printed(run_example(fmu_dir, cwd=tmp_path), "RMS tracking error", "m")
    fast = printed(run_example(fmu_dir, "--lambda", "5", cwd=tmp_path), "RMS tracking error", "m")
    assert fast < slow


def test_plot_is_written_as_a_png_of_the_run(fmu_dir, tmp_path):
    # matplotlib is pinned in tests/requirements.txt, so this branch runs wherever the suite does.
    from PIL import Image

    png = tmp_path / "loop.png"
    stdout = run_example(fmu_dir, "--plot", str(png), cwd=tmp_path)
    assert f"plot: {png}" in stdout
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000, f"{len(data)} bytes: too small for two panels of curves"
    with Image.open(png) as image:
        assert image.size == (960, 720)  # figsize 8 × 6 in at 120 dpi
        pixels = image.convert("RGB")
        colours = pixels.getcolors(maxcolors=1 << 20)
    # Drawn, not blank: anti-aliased curves, text and the u trace in matplotlib's tab:red.
    assert len(colours) > 100, f"{len(colours)} colours"
    red = sum(n for n, rgb in colours if rgb == (214, 39, 40))
    assert red > 500, f"{red} pixels of the u trace"


def test_plot_without_matplotlib_is_skipped_with_a_reason(fmu_dir, tmp_path):
    # A module on PYTHONPATH that shadows matplotlib and fails to import, as a missing one does.
    shadow = tmp_path / "shadow"
    shadow.mkdir()
    (shadow / "matplotlib.py").write_text("raise ImportError('hidden by the test')\n")
    png = tmp_path / "loop.png"
    command = [sys.executable, str(EXAMPLE), "--t-end", "0.01", "--fmu-dir", str(fmu_dir),
               "--plot", str(png)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(shadow)}
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    assert "plot skipped: matplotlib is not installed" in done.stdout
    assert not png.exists()


def test_example_refuses_bad_options_and_missing_fmus(fmu_dir, tmp_path):
    base = [sys.executable, str(EXAMPLE)]
    for args, message in [
        (["--controller", "pid", "--lambda", "2"], "--lambda belongs to the adaptive controller"),
        (["--t-end", "0"], "must be > 0"),
        (["--fmu-dir", str(tmp_path)], "run `cargo xtask package-fmu` first"),
    ]:
        done = subprocess.run([*base, *args], cwd=tmp_path, capture_output=True, text=True)
        assert done.returncode != 0, args
        assert message in done.stderr, done.stderr
