"""Plant and controller FMUs coupled by a Python master equal the native closed loop (SPEC §5)."""

import numpy as np
import pytest
from conftest import GAUSS_SEIDEL, SEQUENCES

STEP = 1e-4
STEPS = 10000  # 1 s, the span of the native reference runs
STRIDE = 10  # the native traces hold every 1 ms

# Trace column ↔ FMU signal; xd is the controller's x_ref output.
COMMON = {"x": "x", "z": "z", "xd": "x_ref", "e": "e", "u": "u"}
ADAPTIVE = {**COMMON, "W_norm": "W_norm", "sigma_hat": "sigma_hat", "m_hat": "m_hat",
            "phi_hat": "phi_hat"}  # fmt: skip


# The README's table ("Using the FMUs in your tool"): the standard's sequence reproduces the
# native loop bit for bit; Set-then-Get to this fraction of each signal's largest |value| over
# the run (the law runs at the FMU's clock t_(k-1) + h instead of k·h: rounding of t only),
# and the bristle deflection z, a stiff state of scale 1e-5 m, to a larger fraction of its own.
SET_THEN_GET_RELATIVE = 1e-12
SET_THEN_GET_RELATIVE_Z = 1e-10


def assert_matches_native(fmu_trace, native, columns, sequence=GAUSS_SEIDEL):
    """Every signal at every recorded point: identical, or within the bound for `sequence`."""
    assert len(native["t"]) == STEPS // STRIDE + 1, "native trace must span 1 s at 1 ms"
    np.testing.assert_allclose(fmu_trace["t"], native["t"], rtol=0, atol=1e-12)
    for column, signal in columns.items():
        relative = (
            0.0 if sequence == GAUSS_SEIDEL
            else SET_THEN_GET_RELATIVE_Z if column == "z"
            else SET_THEN_GET_RELATIVE
        )  # fmt: skip
        diff = np.abs(fmu_trace[signal] - native[column])
        scale = float(np.max(np.abs(native[column])))
        worst = int(np.argmax(diff))
        print(f"{sequence} {column}: max |FMU - native| {diff[worst]:.3e} of scale {scale:.3e}")
        assert diff[worst] <= relative * scale, (
            f"{sequence} {column}: |FMU − native| = {diff[worst]:.3e} at t = "
            f"{native['t'][worst]}, more than {relative:g} of its scale {scale:.3e}"
        )


@pytest.mark.parametrize("sequence", SEQUENCES)
def test_adaptive_loop_through_fmus_equals_native(closed_loop, native_traces, log, sequence):
    # The standard's sequence (set x, v -> doStep -> get u) and Set-then-Get alike.
    trace = closed_loop("HddAdaptiveController", log, STEP, STEPS, STRIDE, sequence=sequence)
    assert_matches_native(trace, native_traces[1.0], ADAPTIVE, sequence)
    assert trace["u"][0] == 50.0  # SPEC §6
    assert log.problems() == [], log.dump()


@pytest.mark.parametrize("sequence", SEQUENCES)
def test_pid_loop_through_fmus_equals_native(closed_loop, native_traces, log, sequence):
    trace = closed_loop("HddPidController", log, STEP, STEPS, STRIDE, sequence=sequence)
    assert_matches_native(trace, native_traces["pid"], COMMON, sequence)
    assert trace["u"][0] == 50.0  # SPEC §6: −Kd·ė(0) = 50 as well
    assert log.problems() == [], log.dump()


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def test_lambda_set_by_start_value_reproduces_native_and_shrinks_the_error(
    closed_loop, native_traces, log
):
    native_rms = {lam: rms(native_traces[lam]["e"]) for lam in (1.0, 5.0)}
    # SPEC §5 claim 3, checked on the native numbers first: a larger λ tracks better.
    assert native_rms[5.0] < native_rms[1.0]
    fast = closed_loop("HddAdaptiveController", log, STEP, STEPS, STRIDE, **{"lambda": 5.0})
    assert_matches_native(fast, native_traces[5.0], ADAPTIVE)
    slow = closed_loop("HddAdaptiveController", log, STEP, STEPS, STRIDE, name="_1")
    assert rms(fast["e_all"]) < rms(slow["e_all"])
    # The recorded 1 ms grid gives the same ordering as every step.
    assert rms(fast["e"]) == pytest.approx(native_rms[5.0], rel=1e-9)
    assert log.problems() == [], log.dump()


def test_adaptive_beats_pid_and_stays_bounded(native_traces, closed_loop, log):
    # SPEC §5 claims 1–2 over the first second, through the FMUs.
    adaptive = closed_loop("HddAdaptiveController", log, STEP, STEPS, STRIDE)
    pid = closed_loop("HddPidController", log, STEP, STEPS, STRIDE, name="_pid")
    assert rms(adaptive["e_all"]) < rms(pid["e_all"])
    assert np.max(np.abs(adaptive["u"])) == pytest.approx(50.0, rel=1e-12)
    for name in ("W_norm", "sigma_hat", "m_hat", "phi_hat"):
        assert np.all(np.isfinite(adaptive[name])), name
