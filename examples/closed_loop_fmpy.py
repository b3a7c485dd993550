#!/usr/bin/env python3
"""The paper's HDD servo loop, co-simulated from Python with fmpy: copy this to start your own.

Two FMI 2.0 co-simulation FMUs are coupled at a fixed communication step h (a 10 kHz servo
rate by default):

    HddAdaptiveController (or HddPidController)  --u-->  HddPlant
              ^                                            |
              +-------------------- x, v ------------------+

At every communication point t_k = k*h the master follows FMI 2.0's co-simulation calling
sequence, controller first (Gauss-Seidel):

    get the plant's x, v -> set them on the controller -> controller doStep(t_k, h)
    -> get the controller's u -> set it on the plant -> plant doStep(t_k, h)

The controller's doStep(t_k, h) evaluates its law at t_k on the x, v just set and holds that u
over [t_k, t_k + h] (advancing its adaptation for the held signals), so the u read after it is
the force for the step just started; e and x_ref read with it belong to the same sample at t_k.
The plant then holds u and integrates its stiff friction dynamics to t_k + h. This is exactly the
sampled-data loop of the paper's experiment. (Stepping both FMUs in parallel on the previous
outputs, a Jacobi master, would give the plant u one step late; see the README.)

Build the FMUs first (`cargo xtask package-fmu` writes them to target/fmu/), then e.g.

    python examples/closed_loop_fmpy.py                      # adaptive law, 10 s, lambda = 1
    python examples/closed_loop_fmpy.py --lambda 5 --t-end 2
    python examples/closed_loop_fmpy.py --controller pid --plot pid.png

Needs fmpy; the plot also needs matplotlib (skipped with a message when it is missing).
"""

import argparse
import math
import shutil
import sys
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

DEFAULT_FMU_DIR = Path(__file__).resolve().parent.parent / "target" / "fmu"
CONTROLLERS = {"adaptive": "HddAdaptiveController", "pid": "HddPidController"}


class Fmu:
    """One FMU, extracted and instantiated, with its variables looked up by name."""

    def __init__(self, path, instance_name):
        self.description = read_model_description(str(path))
        self.unzipdir = extract(str(path))
        self.variables = {v.name: v for v in self.description.modelVariables}
        self.slave = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self.unzipdir,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self.slave.instantiate()

    def vr(self, *names):
        """Value references of the named variables (fmpy's get/set calls take these)."""
        return [self.variables[name].valueReference for name in names]

    def initialize(self, stop_time, **parameters):
        """Sets parameters by name between setupExperiment and initialization, as FMI requires."""
        self.slave.setupExperiment(startTime=0.0, stopTime=stop_time)
        for name, value in parameters.items():
            self.slave.setReal(self.vr(name), [value])
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.unzipdir, ignore_errors=True)


def run_closed_loop(plant, controller, step, t_end):
    """The master loop of the module docstring; returns the signals at every t_k.

    The controller also steps at the last point t_n (to compute u there), so it is initialized
    with a stop time one step past t_end; the plant is not stepped there.
    """
    steps = round(t_end / step)
    # Value references are looked up once; the loop then only moves numbers.
    plant_outputs = plant.vr("x", "v")
    plant_input = plant.vr("u")
    controller_inputs = controller.vr("x", "v")
    controller_outputs = controller.vr("u", "e", "x_ref")
    trace = {"t": [], "x": [], "xd": [], "e": [], "u": []}
    for k in range(steps + 1):
        t = k * step
        x, v = plant.slave.getReal(plant_outputs)
        controller.slave.setReal(controller_inputs, [x, v])
        controller.slave.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        u, e, xd = controller.slave.getReal(controller_outputs)  # the law at t_k, held over the step
        for name, value in zip(trace, (t, x, xd, e, u)):
            trace[name].append(value)
        if k < steps:  # the last point is only sampled
            plant.slave.setReal(plant_input, [u])
            plant.slave.doStep(currentCommunicationPoint=t, communicationStepSize=step)
    return trace


def plot(trace, title, path):
    """x_d, x and u against t, saved to `path`; returns False if matplotlib is missing."""
    try:
        import matplotlib

        matplotlib.use("Agg")  # files only, no display needed
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(8, 6))
    top.plot(trace["t"], trace["xd"], "k--", label="x_d (reference)")
    top.plot(trace["t"], trace["x"], label="x (plant)")
    top.set_ylabel("position [m]")
    top.margins(y=0.3)  # room for the legend above the peaks
    top.legend(loc="upper right", ncol=2)
    top.set_title(title)
    bottom.plot(trace["t"], trace["u"], color="tab:red")
    bottom.set_ylabel("control force u [N]")
    bottom.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def parse_args(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--t-end", type=float, default=10.0, help="end time [s] (default 10)")
    parser.add_argument("--step", type=float, default=1e-4,
                        help="communication step h [s] (default 1e-4)")  # fmt: skip
    parser.add_argument("--controller", choices=sorted(CONTROLLERS), default="adaptive")
    parser.add_argument("--lambda", dest="lam", type=float, default=None,
                        help="lambda of the adaptive law (default: the paper's 1)")  # fmt: skip
    parser.add_argument("--plot", type=Path, help="write a PNG of x_d, x and u")
    parser.add_argument("--fmu-dir", type=Path, default=DEFAULT_FMU_DIR,
                        help=f"folder with the FMUs (default {DEFAULT_FMU_DIR})")  # fmt: skip
    args = parser.parse_args(argv)
    if args.t_end <= 0 or args.step <= 0:
        parser.error("--t-end and --step must be > 0")
    if args.lam is not None and args.controller != "adaptive":
        parser.error("--lambda belongs to the adaptive controller")
    return args


def main(argv=None):
    args = parse_args(argv)
    controller_id = CONTROLLERS[args.controller]
    paths = {m: args.fmu_dir / f"{m}.fmu" for m in ("HddPlant", controller_id)}
    missing = [str(p) for p in paths.values() if not p.is_file()]
    if missing:
        sys.exit(f"missing {', '.join(missing)}: run `cargo xtask package-fmu` first")

    plant = Fmu(paths["HddPlant"], "plant")
    controller = Fmu(paths[controller_id], "controller")
    try:
        plant.initialize(args.t_end)  # the paper's plant: every parameter at its start value
        parameters = {} if args.lam is None else {"lambda": args.lam}
        # One step past t_end: the controller's doStep at the last point computes u there.
        controller.initialize(args.t_end + args.step, **parameters)
        trace = run_closed_loop(plant, controller, args.step, args.t_end)
    finally:
        controller.close()
        plant.close()

    # RMS over every communication point, as the paper's error figures are read.
    rms_error = math.sqrt(sum(e * e for e in trace["e"]) / len(trace["e"]))
    peak_u = max(abs(u) for u in trace["u"])
    law = args.controller + (f" (lambda = {args.lam:g})" if args.lam is not None else "")
    print(f"controller: {law}, step {args.step:g} s, t = 0 ... {args.t_end:g} s")
    print(f"RMS tracking error: {rms_error!r} m")
    print(f"peak |u|: {peak_u!r} N")
    if args.plot is not None:
        if plot(trace, f"HDD servo, {law} controller", args.plot):
            print(f"plot: {args.plot}")
        else:
            print("plot skipped: matplotlib is not installed (pip install matplotlib)")


if __name__ == "__main__":
    main()
