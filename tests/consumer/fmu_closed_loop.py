"""The consumer's motor (motor_plant.hpp) in closed loop with the controller FMU built for it
(backstep_add_controller_fmu in CMakeLists.txt), in FMPy: a master steps the FMU at its sample
period and integrates the motor between samples (RK4, 10 steps per sample, the command held).

    python3 fmu_closed_loop.py MOTOR_CONTROLLER.fmu [--compare TRACE.csv]

Exits 0 when the loop tracks its reference (max |z_1| over the last second below 1e-2) and, with
--compare (the trace of `consumer --sampled-trace`: the same loop on the library's dual path),
when every column is within 1e-9 of its largest |value| at every sample; 1 otherwise."""

import argparse
import math
import sys
import tempfile

import numpy as np
import fmpy
from fmpy import fmi2

# The motor as the consumer's own loop simulates it (main.cpp).
THETA = (-0.5, -0.3, -2.0)
B3 = 3.0
X0 = (0.2, 0.0, 0.0)
PERIOD_S = 1e-3
SUBSTEPS = 10
DURATION_S = 10.0
PARAMETERS = {"sample_period_s": PERIOD_S, "c[1]": 5.0, "c[2]": 5.0, "c[3]": 5.0, "Gamma[1]": 1.0,
              "Gamma[2]": 1.0, "Gamma[3]": 1.0, "gamma[1]": 1.0, "rho_hat0[1]": 1.0, "reference": "sine",
              "reference_amplitude": 0.5, "reference_frequency_rad_s": 1.0}
OUTPUTS = ["u", "z[1]", "z[2]", "z[3]", "Theta_hat[1]", "Theta_hat[2]", "Theta_hat[3]", "rho_hat[1]"]


def motor(x, u):
    """ẋ1 = x2, ẋ2 = x3 + θ1 x2 + θ2 tanh(5 x2), ẋ3 = b3 (1 + 0.1 x1²) u + θ3 x3."""
    return np.array([x[1], x[2] + x[1] * THETA[0] + math.tanh(5.0 * x[1]) * THETA[1],
                     B3 * (1.0 + 0.1 * x[0] * x[0]) * u + x[2] * THETA[2]])


def rk4(x, u, h):
    k1 = motor(x, u)
    k2 = motor(x + 0.5 * h * k1, u)
    k3 = motor(x + 0.5 * h * k2, u)
    k4 = motor(x + h * k3, u)
    return x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


class Fmu:
    """An FMU instance through FMPy's C calls, in initialization mode, its variables set by name."""

    def __init__(self, path, folder, name, callbacks=None):
        self.description = fmpy.read_model_description(str(path))
        self.variables = {v.name: v for v in self.description.modelVariables}
        unzipped = fmpy.extract(str(path), unzipdir=str(folder))
        self.slave = fmi2.FMU2Slave(guid=self.description.guid, unzipDirectory=unzipped,
                                    modelIdentifier=self.description.coSimulation.modelIdentifier,
                                    instanceName=name)
        if callbacks is None:
            self.slave.instantiate()
        else:
            self.slave.instantiate(callbacks=callbacks)
        self.slave.setupExperiment(startTime=0.0)
        self.slave.enterInitializationMode()

    def vr(self, name):
        return self.variables[name].valueReference

    def set(self, name, value):
        kind = self.variables[name].type
        if kind == "Real":
            self.slave.setReal([self.vr(name)], [float(value)])
        elif kind == "Integer":
            self.slave.setInteger([self.vr(name)], [int(value)])
        elif kind == "Boolean":
            self.slave.setBoolean([self.vr(name)], [bool(value)])
        else:
            self.slave.setString([self.vr(name)], [str(value)])

    def get(self, names):
        return self.slave.getReal([self.vr(n) for n in names])

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def closed_loop(path, folder, parameters=PARAMETERS, duration_s=DURATION_S):
    """Rows t, the FMU's outputs and the motor's state x[i] at each sample."""
    controller = Fmu(path, folder, "controller")
    for name, value in parameters.items():
        controller.set(name, value)
    controller.slave.exitInitializationMode()
    inputs = [controller.vr(f"x[{i}]") for i in (1, 2, 3)]
    x = np.array(X0)
    period_s = parameters.get("sample_period_s", PERIOD_S)
    rows = []
    try:
        for k in range(round(duration_s / period_s) + 1):
            t = k * period_s
            controller.slave.setReal(inputs, list(x))
            row = dict(zip(OUTPUTS, controller.get(OUTPUTS)))
            rows.append({"t": t, **row, **{f"x[{i + 1}]": x[i] for i in range(3)}})
            controller.slave.doStep(t, period_s)
            for _ in range(SUBSTEPS):
                x = rk4(x, row["u"], period_s / SUBSTEPS)
    finally:
        controller.close()
    return rows


def late_tracking_error(rows, duration_s=DURATION_S):
    return max(abs(r["z[1]"]) for r in rows if r["t"] >= duration_s - 1.0)


def worst_difference(rows, trace_path):
    """The largest |FMU - trace| over the samples, per column, in units of the column's scale."""
    trace = np.genfromtxt(trace_path, delimiter=",", names=True, deletechars="")
    if len(trace) != len(rows):
        raise ValueError(f"{trace_path} has {len(trace)} samples, the FMU loop {len(rows)}")
    worst = {}
    for name in OUTPUTS:
        expected = trace[name]
        scale = max(float(np.max(np.abs(expected))), 1e-300)
        worst[name] = max(abs(r[name] - e) for r, e in zip(rows, expected)) / scale
    return worst


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu")
    parser.add_argument("--compare", metavar="TRACE.csv")
    arguments = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        rows = closed_loop(arguments.fmu, folder)
    error = late_tracking_error(rows)
    print(f"FMU closed loop: {len(rows)} samples, max |z1| over the last second {error:.3e}")
    ok = error < 1e-2 and all(math.isfinite(v) for r in rows for v in r.values())
    if arguments.compare:
        worst = worst_difference(rows, arguments.compare)
        name = max(worst, key=worst.get)
        print(f"against the dual path's trace: worst {worst[name]:.2e} of the column's scale ({name})")
        ok = ok and worst[name] <= 1e-9
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
