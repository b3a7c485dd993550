"""scipy's solve_ivp(Radau) on the plant ODE for the accuracy bench (fmu-bench/benches/accuracy.rs).

Reads the problem as JSON (argv[1]): the plant parameters, the held control force u on its
grid, the communication step h, the number of steps and the tolerance settings. Restarts
solve_ivp at every communication point, where u jumps, and times the whole run inside Python.
Writes one JSON object per setting to stdout: the final state and the seconds taken.
"""

import json
import math
import sys
import time

import numpy as np
from scipy.integrate import solve_ivp


def lugre(t, y, u, p):
    """Eq. 1-4 with u held (SPEC §1); the Jacobian is left to Radau's finite differences."""
    x, v, z = y
    g = p["coulomb"] + (p["stiction"] - p["coulomb"]) * math.exp(-((v / p["stribeck_velocity"]) ** 2))
    alpha = p["sigma0"] / g * (1.0 + p["kappa"] * x * x / (1.0 + x * x))
    z_dot = v - alpha * abs(v) * z
    friction = p["sigma0"] * z + p["sigma1"] * z_dot + p["sigma2"] * v
    d = p["disturbance_amplitude"] * math.sin(p["disturbance_omega"] * t)
    return [v, (u - friction - d) / p["mass"], z_dot]


def run(problem, rtol, atol):
    p, h, grid = problem["params"], problem["h"], problem["control_step"]
    u = problem["u"]
    y = np.zeros(3)
    start = time.perf_counter()
    for k in range(problem["steps"]):
        t = k * h
        held = u[min(int(math.floor(t / grid + 1e-9)), len(u) - 1)]
        sol = solve_ivp(lugre, (t, t + h), y, method="Radau", rtol=rtol, atol=atol, args=(held, p))
        if not sol.success:
            raise RuntimeError(f"Radau failed at t = {t}: {sol.message}")
        y = sol.y[:, -1]
    return y.tolist(), time.perf_counter() - start


def main():
    with open(sys.argv[1]) as f:
        problem = json.load(f)
    results = []
    for setting in problem["settings"]:
        final, seconds = run(problem, setting["rtol"], setting["atol"])
        results.append({"rtol": setting["rtol"], "final": final, "seconds": seconds})
    json.dump(results, sys.stdout)


if __name__ == "__main__":
    main()
