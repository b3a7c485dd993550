"""HddPlant as FMI 2.0 Model Exchange, driven by fmpy and its CVODE (issue 10).

- the FMU declares both interfaces, validates, and the controllers stay co-simulation only;
- fmpy's `simulate_fmu(fmi_type='ModelExchange')` agrees with the co-simulation plant;
- the ME plant integrated by CVODE between communication points, closed with the CS adaptive
  controller, reproduces the paper's RMS error;
- `fmi2GetDirectionalDerivative` equals finite differences of `fmi2GetDerivatives`.
"""

import ctypes
import time
from ctypes import c_double, c_int, c_void_p

import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.sundials import CVodeSolver
from fmpy.sundials.libraries import sundials_cvode
from fmpy.validation import validate_fmu

STEP = 1e-4
T_COMPARE = 2.0
# SPEC §5 at λ = 1 through the CS FMUs (README results table, `cargo xtask reproduce`).
PAPER_RMS = 0.05602

# fmpy binds no CVodeSetStopTime; it keeps CVODE from stepping past a communication point,
# where the controller's u changes.
_set_stop_time = sundials_cvode.CVodeSetStopTime
_set_stop_time.argtypes = [c_void_p, c_double]
_set_stop_time.restype = c_int


def table(times, values):
    return np.array(list(zip(times, values)), dtype=[("time", float), ("u", float)])


def held_input(step, t_end):
    """u(t) = 2·sin(5t) sampled at t_k = k·step and held over [t_k, t_k+1): what a CS master
    gives the plant. A table with a jump at every t_k, which fmpy's ME loop treats as events."""
    tk = np.arange(int(round(t_end / step)) + 1) * step
    times = np.repeat(tk, 2)[1:-1]
    values = np.repeat(2.0 * np.sin(5.0 * tk[:-1]), 2)
    return table(times, values)


def test_the_plant_declares_both_interfaces_with_one_guid_and_validates(plant):
    assert validate_fmu(str(plant.path)) == []
    md = plant.md
    me, cs = md.modelExchange, md.coSimulation
    assert me is not None and cs is not None
    assert me.modelIdentifier == cs.modelIdentifier == "HddPlant"
    assert me.providesDirectionalDerivative and cs.providesDirectionalDerivative
    assert md.numberOfContinuousStates == 3
    assert md.numberOfEventIndicators == 1
    states = [d.variable.derivative.name for d in md.derivatives]
    assert states == ["x", "v", "z"]
    assert [d.variable.name for d in md.derivatives] == ["der(x)", "der(v)", "der(z)"]
    deps = {d.variable.name: sorted(v.name for v in d.dependencies) for d in md.derivatives}
    assert deps == {
        "der(x)": ["v"],
        "der(v)": sorted(["u", "d_ext", "x", "v", "z"]),
        "der(z)": sorted(["x", "v", "z"]),
    }


def test_the_controllers_stay_co_simulation_only(adaptive, pid):
    for fmu in (adaptive, pid):
        assert fmu.md.modelExchange is None
        assert not fmu.md.coSimulation.providesDirectionalDerivative


def test_nominals_fit_the_state_scales(plant, make_slave, log):
    model = FMU2Model(
        guid=plant.md.guid,
        modelIdentifier="HddPlant",
        unzipDirectory=str(plant.unzipdir),
        instanceName="nominals",
    )
    model.instantiate(callbacks=log.callbacks)
    try:
        nominal = (c_double * 3)()
        model.getNominalsOfContinuousStates(nominal, 3)
        # x ~ 0.1 m, v ~ 1 m/s, z ~ fs/sigma0 = 1.5e-5 m (SPEC §1).
        assert list(nominal) == [0.1, 1.0, 1e-5]
    finally:
        model.freeInstance()
    assert log.problems() == [], log.dump()


def run_cs_and_me(plant, rtol):
    h, t_end = STEP, T_COMPARE
    tk = np.arange(int(round(t_end / h)) + 1) * h
    start = time.perf_counter()
    cs = simulate_fmu(str(plant.path), fmi_type="CoSimulation", stop_time=t_end, step_size=h,
                      output_interval=h, input=table(tk, 2.0 * np.sin(5.0 * tk)),
                      output=["x", "v", "z"])  # fmt: skip
    cs_wall = time.perf_counter() - start
    start = time.perf_counter()
    me = simulate_fmu(str(plant.path), fmi_type="ModelExchange", stop_time=t_end,
                      output_interval=h, relative_tolerance=rtol, input=held_input(h, t_end),
                      output=["x", "v", "z"], record_events=False)  # fmt: skip
    me_wall = time.perf_counter() - start
    return cs, me, cs_wall, me_wall


def test_fmpy_cvode_on_the_me_plant_agrees_with_the_cs_plant(plant):
    # CVODE's absolute tolerances are nominal·rtol: 1e-11 m in x at rtol = 1e-10.
    cs, me, cs_wall, me_wall = run_cs_and_me(plant, rtol=1e-10)
    assert len(me) == len(cs) == int(round(T_COMPARE / STEP)) + 1
    np.testing.assert_allclose(me["time"], cs["time"], rtol=0, atol=1e-9)
    dx = np.abs(me["x"] - cs["x"])
    print(f"\nME vs CS over {T_COMPARE} s at h = {STEP}: max|dx| = {dx.max():.3e} m, "
          f"max|dv| = {np.abs(me['v'] - cs['v']).max():.3e} m/s; "
          f"wall CS {cs_wall:.2f} s, ME {me_wall:.2f} s")  # fmt: skip
    assert dx.max() <= 1e-6
    # Not trivially equal: the plant moves by centimetres and reverses.
    assert np.ptp(cs["x"]) > 0.05 and np.any(np.diff(np.sign(cs["v"])) != 0)


class _HeldInputs:
    """fmpy's solver asks its input to apply itself; here u is set by the loop and held."""

    def apply(self, time, continuous=True, discrete=True, after_event=False):
        pass


def run_me_closed_loop(plant, adaptive, log, t_end, h=STEP, rtol=1e-8):
    """The SPEC §5 loop with the ME plant integrated by fmpy's CVODE between communication
    points (stopping at each, where u changes) and the CS adaptive controller."""
    model = FMU2Model(guid=plant.md.guid, modelIdentifier="HddPlant",
                      unzipDirectory=str(plant.unzipdir), instanceName="me_plant")  # fmt: skip
    controller = FMU2Slave(guid=adaptive.md.guid, modelIdentifier="HddAdaptiveController",
                           unzipDirectory=str(adaptive.unzipdir), instanceName="controller")  # fmt: skip
    model.instantiate(callbacks=log.callbacks)
    controller.instantiate(callbacks=log.callbacks)
    try:
        for fmu in (model, controller):
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()
        model.newDiscreteStates()
        model.enterContinuousTimeMode()
        solver = CVodeSolver(nx=3, nz=1, get_x=model.getContinuousStates,
                             set_x=model.setContinuousStates, get_dx=model.getDerivatives,
                             get_z=model.getEventIndicators,
                             get_nominals=model.getNominalsOfContinuousStates,
                             set_time=model.setTime, input=_HeldInputs(), startTime=0.0,
                             maxStep=h, relativeTolerance=rtol, maxNumSteps=100000)  # fmt: skip
        vr = {n: plant.variables[n].valueReference for n in ("u", "x", "v")}
        c_vr = {n: adaptive.variables[n].valueReference for n in ("x", "v", "u", "e")}
        steps = int(round(t_end / h))
        errors = np.empty(steps + 1)
        events = 0
        for k in range(steps + 1):
            t = k * h
            x, v = model.getReal([vr["x"], vr["v"]])
            controller.setReal([c_vr["x"], c_vr["v"]], [x, v])
            u, e = controller.getReal([c_vr["u"], c_vr["e"]])
            errors[k] = e
            if k == steps:
                break
            model.setReal([vr["u"]], [u])
            controller.doStep(t, h)
            t_next = (k + 1) * h
            now = t
            while now < t_next and not np.isclose(now, t_next, rtol=0, atol=1e-12):
                _set_stop_time(solver.cvode_mem, t_next)
                # fmpy's first flag also counts CVODE stopping at `t_next` as an event.
                _, roots, now = solver.step(now, t_next)
                model.setTime(now)
                if roots.any():
                    # The velocity reversal: an event iteration, then CVODE restarts there.
                    events += 1
                    model.enterEventMode()
                    model.newDiscreteStates()
                    model.enterContinuousTimeMode()
                    solver.reset(now)
            model.setTime(t_next)
        del solver
        return errors, events
    finally:
        model.terminate()
        model.freeInstance()
        controller.terminate()
        controller.freeInstance()


def test_me_plant_under_cvode_with_the_cs_controller_reproduces_the_paper_rms(
    plant, adaptive, log
):
    start = time.perf_counter()
    errors, events = run_me_closed_loop(plant, adaptive, log, t_end=10.0)
    wall = time.perf_counter() - start
    rms = float(np.sqrt(np.mean(np.square(errors))))
    print(f"\nME plant + CS controller, 10 s: RMS e = {rms:.6f} m "
          f"({events} state events, {wall:.1f} s wall)")  # fmt: skip
    assert rms == pytest.approx(PAPER_RMS, rel=1e-3)
    assert events > 0, "the velocity reverses in the paper's loop"
    assert log.problems() == [], log.dump()


def test_directional_derivative_matches_finite_differences_through_fmpy(plant, log):
    model = FMU2Model(guid=plant.md.guid, modelIdentifier="HddPlant",
                      unzipDirectory=str(plant.unzipdir), instanceName="jacobian")  # fmt: skip
    model.instantiate(callbacks=log.callbacks)
    try:
        model.setupExperiment(startTime=0.0)
        model.enterInitializationMode()
        model.exitInitializationMode()
        model.newDiscreteStates()
        model.enterContinuousTimeMode()
        names = {v.name: v.valueReference for v in plant.md.modelVariables}
        states = [names[n] for n in ("x", "v", "z")]
        inputs = [names[n] for n in ("u", "d_ext")]
        derivatives = [names[n] for n in ("der(x)", "der(v)", "der(z)")]
        x0 = np.array([0.03, -0.25, -6e-6])
        u0 = np.array([1.2, 0.3])
        model.setTime(0.37)

        def f(x, u):
            x_c = (c_double * 3)(*x)
            model.setContinuousStates(x_c, 3)
            model.setReal(inputs, list(u))
            dx = (c_double * 3)()
            model.getDerivatives(dx, 3)
            return np.array(dx)

        f(x0, u0)
        jacobian = np.array(
            [model.getDirectionalDerivative(derivatives, [k], [1.0]) for k in states + inputs]
        ).T
        fd = np.empty((3, 5))
        for j, delta in enumerate([1e-7, 1e-7, 1e-12, 1e-6, 1e-6]):
            dxp, dup = np.zeros(3), np.zeros(2)
            if j < 3:
                dxp[j] = delta
            else:
                dup[j - 3] = delta
            fd[:, j] = (f(x0 + dxp, u0 + dup) - f(x0 - dxp, u0 - dup)) / (2 * delta)
        f(x0, u0)
        relative = np.abs(jacobian - fd) / np.maximum(np.abs(fd), 1.0)
        print(f"\ndirectional derivative vs central differences: max relative error "
              f"{relative.max():.2e}\nJ = {jacobian.tolist()}")  # fmt: skip
        assert relative.max() < 1e-6
        assert np.all(jacobian[:, 3] == [0.0, 1.0, 0.0])  # ∂ẋ/∂u = (0, 1/m, 0)
        assert np.all(jacobian[:, 4] == [0.0, -1.0, 0.0])
    finally:
        model.freeInstance()
    assert log.problems() == [], log.dump()
