"""Each FMU on its own under fmpy.simulate_fmu, against physics facts and independent numerics.

The plant is checked against scipy's Radau on the LuGre ODE (SPEC §1); the controllers against a
numpy transcription of SPEC §2–§4. fmpy's co-simulation loop sets the inputs at t_k, steps to
t_k+1, then records. So row 0 is the law at t_0 on the inputs of t_0 (read before any step), and
row k ≥ 1 is what a controller shows after its step from t_(k−1): the law outputs (u, e, r,
x_ref) of the sample at t_(k−1), i.e. the u held over that step, and the estimates at t_k.
"""

import math

import numpy as np
import pytest
from fmpy import simulate_fmu
from scipy.integrate import solve_ivp
from spec import defaults

# The plant's physical parameters as SPEC §1 gives them (the initial states are not needed here).
PLANT_DEFAULTS = {k: v for k, v in defaults("HddPlant").items() if k not in ("x0", "v0", "z0")}


def simulate(fmu, slave, stop_time, step, inputs=None, start_values=None, outputs=None):
    """simulate_fmu on an already instantiated slave, sampling every communication step."""
    return simulate_fmu(
        str(fmu.unzipdir),
        model_description=fmu.md,
        fmu_instance=slave,
        start_time=0.0,
        stop_time=stop_time,
        output_interval=step,
        input=inputs,
        start_values=start_values or {},
        output=outputs,
        terminate=True,
    )


def signals(t, **columns):
    """A structured input array for simulate_fmu."""
    dtype = [("time", np.float64)] + [(name, np.float64) for name in columns]
    table = np.zeros(len(t), dtype=dtype)
    table["time"] = t
    for name, values in columns.items():
        table[name] = np.broadcast_to(values, t.shape)
    return table


def assert_clean_log(log):
    assert log.problems() == [], log.dump()


# --- plant ----------------------------------------------------------------------------------


def lugre_rhs(t, y, u, p):
    """SPEC §1, written out independently of the Rust code."""
    x, v, z = y
    g = p["fc"] + (p["fs"] - p["fc"]) * math.exp(-((v / p["vs"]) ** 2))
    alpha = p["sigma0"] / g * (1.0 + p["kappa"] * x * x / (1.0 + x * x))
    z_dot = v - alpha * abs(v) * z
    friction = p["sigma0"] * z + p["sigma1"] * z_dot + p["sigma2"] * v
    v_dot = (u - friction - p["d_amp"] * math.sin(p["d_omega"] * t)) / p["m"]
    return [v, v_dot, z_dot]


def lugre_friction(y, p):
    x, v, z = y
    return p["sigma0"] * z + p["sigma1"] * lugre_rhs(0.0, y, 0.0, p)[2] + p["sigma2"] * v


def radau(y0, t0, t1, u, p, t_eval=None):
    """A tight-tolerance stiff reference solution with u held over [t0, t1]."""
    solution = solve_ivp(
        lugre_rhs, (t0, t1), y0, method="Radau", rtol=1e-11, atol=[1e-14, 1e-13, 1e-19],
        args=(u, p), t_eval=t_eval,
    )  # fmt: skip
    assert solution.success, solution.message
    return solution


def test_plant_outputs_at_start_are_the_initial_state_whatever_u(plant, make_slave, log):
    slave = make_slave(plant, log)
    y0 = (0.1, 0.02, 2e-6)
    plant.initialize(slave, x0=y0[0], v0=y0[1], z0=y0[2], u=5.0)
    friction = lugre_friction(y0, PLANT_DEFAULTS)
    first = plant.get(slave, "x", "v", "z", "friction")
    assert first == pytest.approx([*y0, friction], rel=1e-14, abs=0)
    plant.set(slave, u=-3.0, d_ext=7.0)
    # No direct feedthrough (SPEC §4): outputs move only by stepping.
    assert plant.get(slave, "x", "v", "z", "friction") == first
    assert_clean_log(log)


def test_presliding_push_below_stiction_settles_on_the_bristle_spring(plant, make_slave, log):
    u = 0.2  # well below fs = 1.5
    t = np.array([0.0, 0.1])
    result = simulate(
        plant, make_slave(plant, log), 0.1, 1e-4,
        inputs=signals(t, u=u, d_ext=0.0), start_values={"d_amp": 0.0},
        outputs=["x", "v", "z", "friction"],
    )  # fmt: skip
    assert len(result) == 1001
    end = result[-1]
    spring = u / PLANT_DEFAULTS["sigma0"]
    assert end["z"] == pytest.approx(spring, rel=1e-6)
    assert abs(end["v"]) < 1e-9
    # Force balance at rest: the bristles carry all of u.
    assert end["friction"] == pytest.approx(u, rel=1e-6)
    # x exceeds z only by the small creep while the bristles load (pre-sliding).
    assert spring <= end["x"] < 1.2 * spring
    assert_clean_log(log)


def test_sliding_under_a_large_push_matches_radau_and_coulomb_level(plant, make_slave, log):
    u, stop, step = 2.0, 1.0, 1e-3
    t = np.linspace(0.0, stop, 1001)
    result = simulate(
        plant, make_slave(plant, log), stop, step, inputs=signals(t, u=u, d_ext=0.0),
        outputs=["x", "v", "z", "friction"],
    )  # fmt: skip
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-12)
    ref = radau([0.0, 0.0, 0.0], 0.0, stop, u, PLANT_DEFAULTS, t_eval=t)
    np.testing.assert_allclose(result["x"], ref.y[0], rtol=0, atol=1e-5)
    np.testing.assert_allclose(result["v"], ref.y[1], rtol=0, atol=1e-4)
    np.testing.assert_allclose(result["z"], ref.y[2], rtol=0, atol=1e-9)
    friction = np.array([lugre_friction(y, PLANT_DEFAULTS) for y in ref.y.T])
    np.testing.assert_allclose(result["friction"], friction, rtol=0, atol=1e-3)
    end = result[-1]
    assert end["v"] > 0.5, "u = 2 > fs must break the bristles loose"
    # Sliding far above vs: friction ≈ fc + σ2·v, bristles at z = fc/σ0.
    assert end["friction"] == pytest.approx(1.0 + 0.4 * end["v"], abs=1e-3)
    assert end["z"] == pytest.approx(1.0 / PLANT_DEFAULTS["sigma0"], rel=1e-4)
    assert_clean_log(log)


def test_step_in_u_between_output_points_matches_radau(plant, make_slave, log):
    # fmpy adds a communication point at the input's discontinuity, so this also exercises
    # the variable communication step through simulate_fmu.
    t_step, u_after, stop, step = 0.0505, 2.0, 0.5, 1e-3
    inputs = signals(
        np.array([0.0, t_step, t_step, stop]), u=np.array([0.0, 0.0, u_after, u_after]), d_ext=0.0
    )
    result = simulate(plant, make_slave(plant, log), stop, step, inputs, outputs=["x", "v", "z"])
    times = result["time"]
    assert np.any(np.abs(times - t_step) < 1e-12), "no communication point at the step"
    before, after = times[times <= t_step], times[times > t_step]
    first = radau([0.0, 0.0, 0.0], 0.0, t_step, 0.0, PLANT_DEFAULTS, t_eval=before)
    y_step = radau([0.0, 0.0, 0.0], 0.0, t_step, 0.0, PLANT_DEFAULTS).y[:, -1]
    second = radau(y_step, t_step, stop, u_after, PLANT_DEFAULTS, t_eval=after)
    ref = np.hstack([first.y, second.y])
    np.testing.assert_allclose(result["x"], ref[0], rtol=0, atol=1e-5)
    np.testing.assert_allclose(result["v"], ref[1], rtol=0, atol=1e-4)
    np.testing.assert_allclose(result["z"], ref[2], rtol=0, atol=1e-9)
    # Before the step only the 0.1 N disturbance acts: the bristles hold the mass.
    assert np.max(np.abs(result["x"][times <= t_step])) < 1e-5
    assert result[-1]["v"] > 0.3
    assert_clean_log(log)


def test_held_input_over_any_mix_of_communication_steps_matches_radau(plant, make_slave, log):
    # SPEC §1: accurate for any step the importer picks, 1e-6 … 1e-1 s, varied at will.
    pattern = [0.1, 1e-6, 0.05, 1e-3, 1e-5, 0.02, 1e-4, 0.01, 0.003]
    steps = []
    while sum(steps) < 1.5:
        steps.extend(pattern)
    slave = make_slave(plant, log)
    plant.initialize(slave)
    p = dict(PLANT_DEFAULTS)
    y, t = [0.0, 0.0, 0.0], 0.0
    for h in steps:
        u = 2.0 * math.sin(5.0 * t)
        plant.set(slave, u=u)
        slave.doStep(t, h)
        y = radau(y, t, t + h, u, p).y[:, -1]
        t += h
        x, v, z = plant.get(slave, "x", "v", "z")
        assert abs(x - y[0]) < 1e-5, f"t = {t}: x {x} vs {y[0]}"
        assert abs(v - y[1]) < 1e-4, f"t = {t}: v {v} vs {y[1]}"
        assert abs(z - y[2]) < 1e-9, f"t = {t}: z {z} vs {y[2]}"
    assert abs(y[1]) > 0.1, "the reference must actually slide"
    assert_clean_log(log)


def test_external_disturbance_acts_against_u(plant, make_slave, log):
    # m·ẍ + h + d = u with d = d_ext: u and d_ext enter only as u − d_ext.
    t = np.array([0.0, 0.5])
    finals = []
    for u, d_ext in [(2.5, 0.5), (2.0, 0.0)]:
        result = simulate(
            plant, make_slave(plant, log), 0.5, 1e-3, inputs=signals(t, u=u, d_ext=d_ext),
            outputs=["x", "v"],
        )  # fmt: skip
        finals.append((result[-1]["x"], result[-1]["v"]))
    assert finals[0] == pytest.approx(finals[1], rel=1e-12)
    assert finals[0][1] > 0.1


# --- adaptive controller --------------------------------------------------------------------

# SPEC §2 (`lambda` is a Python keyword, hence `lambda_`); the reference mode is the test's.
ADAPTIVE_DEFAULTS = {
    ("lambda_" if k == "lambda" else k): v
    for k, v in defaults("HddAdaptiveController").items()
    if k != "external_reference"
}


def relax(p, a, c, h):
    """Exact solution over h of p' = −a·p + c with a, c held (the ZOH of eqs. 18–21)."""
    if a * h == 0.0:
        return p + c * h
    return c / a + (p - c / a) * math.exp(-a * h)


def adaptive_law(p, t, x, v, reference):
    """Eq. (8)–(10), (6) and the switching function: the signals one sample yields."""
    xd, vd, ad = reference
    e = x - xd
    e_dot = v - vd
    r = e_dot + p["lambda_"] * e
    xr_ddot = ad - p["lambda_"] * e_dot
    n = p["rbf_nodes"]
    cx = np.linspace(-p["rbf_x_span"], p["rbf_x_span"], n)
    cv = np.linspace(-p["rbf_v_span"], p["rbf_v_span"], n)
    dist2 = (x - cx)[:, None] ** 2 + (v - cv)[None, :] ** 2
    s = np.exp(-dist2 / p["rbf_width"] ** 2).ravel()
    eps = p["boundary_layer"]
    switch = math.tanh(r / eps) if eps > 0 else float(np.sign(r))
    return e, r, xr_ddot, s, switch


def adaptive_reference(p, t, x, v, external=None):
    """Rows as fmpy records them (see the module doc), from a numpy transcription of SPEC §2."""
    sigma_hat = m_hat = phi_hat = 0.0
    w = np.zeros(p["rbf_nodes"] ** 2)
    h = t[1] - t[0]
    laws, estimates = [], []
    for k, tk in enumerate(t):
        if external is None:
            a, om = p["ref_amplitude"], p["ref_omega"]
            ref = (
                a * math.sin(om * tk),
                a * om * math.cos(om * tk),
                -a * om * om * math.sin(om * tk),
            )
        else:
            ref = tuple(col[k] for col in external)
        # The law at t_k on the inputs set at t_k, with the estimates at t_k.
        e, r, xr_ddot, s, sw = adaptive_law(p, tk, x[k], v[k], ref)
        u = -p["k"] * r + sigma_hat * v[k] + m_hat * xr_ddot - w @ s * sw - phi_hat * sw
        if p["u_max"] > 0:
            u = min(max(u, -p["u_max"]), p["u_max"])
        laws.append((u, e, r, ref[0]))
        estimates.append((np.linalg.norm(w), sigma_hat, m_hat, phi_hat))
        if k + 1 < len(t):
            # The step from t_k holds that sample's signals.
            abs_r = r * sw
            sigma_hat = relax(
                sigma_hat, p["k_sigma"] * p["sigma_sigma"], -p["k_sigma"] * v[k] * r, h
            )
            m_hat = relax(m_hat, p["k_m"] * p["sigma_m"], -p["k_m"] * xr_ddot * r, h)
            phi_hat = relax(phi_hat, p["k_phi"] * p["sigma_phi"], p["k_phi"] * abs_r, h)
            a_w = p["gamma"] * p["sigma_w"]
            w = np.array(
                [relax(wi, a_w, p["gamma"] * si * abs_r, h) for wi, si in zip(w, s, strict=True)]
            )
    rows = [laws[max(k - 1, 0)] + estimates[k] for k in range(len(t))]
    names = ("u", "e", "r", "x_ref", "W_norm", "sigma_hat", "m_hat", "phi_hat")
    return {n: np.array(col) for n, col in zip(names, zip(*rows, strict=True), strict=True)}


def test_adaptive_u_at_start_is_minus_k_r_for_zero_measurement(adaptive, make_slave, log):
    t = np.array([0.0, 0.01])
    result = simulate(
        adaptive, make_slave(adaptive, log), 0.01, 1e-3,
        inputs=signals(t, x=0.0, v=0.0, xd=0.0, vd=0.0, ad=0.0),
        outputs=["u", "e", "r", "x_ref", "W_norm", "sigma_hat", "m_hat", "phi_hat"],
    )  # fmt: skip
    first = result[0]
    # SPEC §6: r(0) = ė(0) = −A·ω = −5, zero estimates, so u(0) = −k·r(0) = 50.
    assert first["u"] == 50.0
    assert first["r"] == -5.0
    assert (first["e"], first["x_ref"]) == (0.0, 0.0)
    assert (first["W_norm"], first["sigma_hat"], first["m_hat"], first["phi_hat"]) == (0, 0, 0, 0)
    # The estimates move off zero once the loop has run.
    assert result[-1]["phi_hat"] > 0 and result[-1]["W_norm"] > 0
    assert_clean_log(log)


CASES = {
    "paper": ({}, False),
    "tuned": (dict(lambda_=2.5, k=4.0, gamma=3.0, sigma_w=0.3, k_sigma=2.0, k_m=0.5), False),
    "boundary_layer_and_limit": (dict(boundary_layer=0.2, u_max=12.0, rbf_nodes=3), False),
    "external_reference": (dict(k_phi=2.0), True),
}


@pytest.mark.parametrize("case", CASES)
def test_adaptive_law_matches_a_numpy_transcription_of_spec(case, adaptive, make_slave, log):
    overrides, external = CASES[case]
    p = dict(ADAPTIVE_DEFAULTS, **overrides)
    step, stop = 1e-3, 2.0
    t = np.linspace(0.0, stop, round(stop / step) + 1)
    x = 0.8 * np.sin(5.0 * t + 0.3) - 0.1
    v = 4.0 * np.cos(5.0 * t + 0.3) + 0.3 * np.sin(40.0 * t)
    columns = dict(x=x, v=v, xd=0.0, vd=0.0, ad=0.0)
    ext = None
    if external:
        ext = (0.5 * np.sin(3.0 * t), 1.5 * np.cos(3.0 * t), -4.5 * np.sin(3.0 * t))
        columns.update(xd=ext[0], vd=ext[1], ad=ext[2])
    start_values = {("lambda" if k == "lambda_" else k): val for k, val in overrides.items()}
    if external:
        start_values["external_reference"] = True
    names = ["u", "e", "r", "x_ref", "W_norm", "sigma_hat", "m_hat", "phi_hat"]
    result = simulate(
        adaptive, make_slave(adaptive, log), stop, step, inputs=signals(t, **columns),
        start_values=start_values, outputs=names,
    )  # fmt: skip
    np.testing.assert_allclose(result["time"], t, rtol=0, atol=1e-12)
    expected = adaptive_reference(p, t, x, v, ext)
    for name in names:
        np.testing.assert_allclose(
            result[name], expected[name], rtol=1e-9, atol=1e-12, err_msg=name
        )
    if p["u_max"] > 0:
        assert np.max(np.abs(result["u"])) == p["u_max"], "the limit should be reached"
    assert_clean_log(log)


# --- PID ------------------------------------------------------------------------------------


def test_pid_law_matches_numpy(pid, make_slave, log):
    kp, ki, kd = 3.0, 7.0, 0.5
    step, stop = 1e-3, 1.0
    t = np.linspace(0.0, stop, round(stop / step) + 1)
    e = 0.3 * np.sin(7.0 * t) + 0.1
    e_dot = 2.1 * np.cos(7.0 * t)
    result = simulate(
        pid, make_slave(pid, log), stop, step,
        inputs=signals(t, x=e, v=e_dot, xd=0.0, vd=0.0),
        start_values=dict(kp=kp, ki=ki, kd=kd, external_reference=True),
        outputs=["u", "e", "x_ref"],
    )  # fmt: skip
    held = np.concatenate([[0], np.arange(len(t) - 1)])  # the sample at t_(k−1), see module doc
    integral = np.concatenate([[0.0], np.cumsum(e[:-1]) * step])  # ∫e dt at t_k
    expected_u = -(kp * e[held] + kd * e_dot[held] + ki * integral[held])
    np.testing.assert_allclose(result["e"], e[held], rtol=1e-15, atol=0)
    np.testing.assert_allclose(result["x_ref"], 0.0, atol=0)
    np.testing.assert_allclose(result["u"], expected_u, rtol=1e-12, atol=1e-12)
    assert_clean_log(log)


def test_pid_internal_reference_follows_the_sine(pid, make_slave, log):
    amplitude, omega = 0.7, 3.0
    step, stop = 1e-3, 0.5
    t = np.linspace(0.0, stop, round(stop / step) + 1)
    x = 0.2 * t
    result = simulate(
        pid, make_slave(pid, log), stop, step, inputs=signals(t, x=x, v=0.2, xd=9.0, vd=9.0),
        start_values=dict(ref_amplitude=amplitude, ref_omega=omega),
        outputs=["u", "e", "x_ref"],
    )  # fmt: skip
    held = np.concatenate([[0], np.arange(len(t) - 1)])
    x_ref = amplitude * np.sin(omega * t[held])  # of the sample the held u came from
    np.testing.assert_allclose(result["x_ref"], x_ref, rtol=0, atol=1e-15)
    np.testing.assert_allclose(result["e"], x[held] - x_ref, rtol=0, atol=1e-15)
    # u(0) = −(Kp·e + Kd·ė) with the defaults Kp = Kd = 10 and ė = 0.2 − A·ω.
    assert result[0]["u"] == pytest.approx(-(10 * 0.0 + 10 * (0.2 - amplitude * omega)), rel=1e-15)
    assert_clean_log(log)


def test_pid_output_respects_the_actuator_limit(pid, make_slave, log):
    t = np.array([0.0, 0.5])
    result = simulate(
        pid, make_slave(pid, log), 0.5, 1e-3, inputs=signals(t, x=2.0, v=0.0, xd=0.0, vd=0.0),
        start_values=dict(u_max=3.0), outputs=["u"],
    )  # fmt: skip
    assert np.max(np.abs(result["u"])) == 3.0
    assert np.all(np.abs(result["u"]) <= 3.0)
    assert_clean_log(log)
