"""HddPlant as Model Exchange under fmpy's CVODE against the co-simulation plant.

Both get u(t) = 2·sin(5t) sampled at t_k = k·h and held over each step (the ME run as an input
table with a jump at every t_k), over 2 s at h = 1e-4; the table printed has the largest
differences in x and v and both wall times, for each CVODE relative tolerance given.

    .venv/bin/python examples/model_exchange_fmpy.py [--fmu target/fmu/HddPlant.fmu] [--rtol 1e-6 1e-8 1e-10]
"""

import argparse
import time

import numpy as np
from fmpy import simulate_fmu


def table(times, values):
    return np.array(list(zip(times, values)), dtype=[("time", float), ("u", float)])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", default="target/fmu/HddPlant.fmu")
    parser.add_argument("--step", type=float, default=1e-4)
    parser.add_argument("--t-end", type=float, default=2.0)
    parser.add_argument("--rtol", type=float, nargs="+", default=[1e-6, 1e-8, 1e-10])
    args = parser.parse_args()
    h, t_end = args.step, args.t_end
    tk = np.arange(int(round(t_end / h)) + 1) * h
    start = time.perf_counter()
    cs = simulate_fmu(args.fmu, fmi_type="CoSimulation", stop_time=t_end, step_size=h,
                      output_interval=h, input=table(tk, 2.0 * np.sin(5.0 * tk)),
                      output=["x", "v"])  # fmt: skip
    cs_wall = time.perf_counter() - start
    held = table(np.repeat(tk, 2)[1:-1], np.repeat(2.0 * np.sin(5.0 * tk[:-1]), 2))
    print("| CVODE rtol | max abs(x_ME - x_CS) (m) | max abs(v_ME - v_CS) (m/s) | ME wall (s) | CS wall (s) |")
    print("| ---: | ---: | ---: | ---: | ---: |")
    for rtol in args.rtol:
        start = time.perf_counter()
        me = simulate_fmu(args.fmu, fmi_type="ModelExchange", stop_time=t_end, output_interval=h,
                          relative_tolerance=rtol, input=held, output=["x", "v"],
                          record_events=False)  # fmt: skip
        me_wall = time.perf_counter() - start
        dx = np.max(np.abs(me["x"] - cs["x"]))
        dv = np.max(np.abs(me["v"] - cs["v"]))
        print(f"| {rtol:g} | {dx:.2e} | {dv:.2e} | {me_wall:.1f} | {cs_wall:.1f} |", flush=True)


if __name__ == "__main__":
    main()
