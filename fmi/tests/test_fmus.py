"""The EHSS FMUs (docs/fmi.md) in FMPy: they validate, load and run, and a master stepping the
plant and controller FMUs at the sample period reproduces ehss_sim's sampled trace."""

import ctypes
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

import fmpy
from fmpy.validation import validate_fmu
from fmpy import fmi2
from fmpy.fmi1 import FMICallException
from fmpy.logging import addLoggerProxy

REPOSITORY = pathlib.Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPOSITORY / "tests/consumer"))
from fmu_closed_loop import Fmu  # noqa: E402  (the consumer's FMU instance, shared)
FMU_DIR = pathlib.Path(os.environ.get("BACKSTEP_FMU_DIR", REPOSITORY / "build/fmi"))
EHSS_SIM = pathlib.Path(os.environ.get("BACKSTEP_EHSS_SIM", REPOSITORY / "build/apps/ehss_sim/ehss_sim"))
CONTROLLER = FMU_DIR / "backstep_ehss_controller.fmu"
PLANT = FMU_DIR / "backstep_ehss_plant.fmu"
SAMPLE_RATE_HZ = 5000.0
PERIOD_S = 1.0 / SAMPLE_RATE_HZ


def require(path):
    if not path.is_file():
        pytest.fail(f"{path} not found: build it (bash scripts/build.sh, BACKSTEP_BUILD_FMUS=ON) "
                    "or set BACKSTEP_FMU_DIR / BACKSTEP_EHSS_SIM")
    return path


class Unit(Fmu):
    """One FMU instance, its log kept."""

    def __init__(self, path, folder, name):
        self.log = []
        callbacks = fmi2.fmi2CallbackFunctions()
        callbacks.logger = fmi2.fmi2CallbackLoggerTYPE(self._keep)
        callbacks.allocateMemory = fmi2.fmi2CallbackAllocateMemoryTYPE(fmi2.calloc)
        callbacks.freeMemory = fmi2.fmi2CallbackFreeMemoryTYPE(fmi2.free)
        addLoggerProxy(ctypes.byref(callbacks))
        self._callbacks = callbacks  # alive as long as the instance
        super().__init__(path, folder / name, name, callbacks)

    def _keep(self, environment, instance, status, category, message):
        self.log.append(message.decode())


def scenario_parameters(noise, design="modular", integrator="arkode"):
    """The scenario both FMUs and ehss_sim run: a design at 5 kHz on the nominal rig."""
    return {"controller.design": design, "sampling.sample_rate_hz": SAMPLE_RATE_HZ,
            "sampling.noise": noise, "sampling.seed": "7", "sampling.integrator": integrator}


def ehss_sim_trace(folder, duration_s, noise, output_step_s, design="modular", integrator="arkode"):
    arguments = [str(require(EHSS_SIM)), "--design", design, "--sample-rate", str(SAMPLE_RATE_HZ),
                 "--duration", str(duration_s), "--output-step", repr(output_step_s), "--seed", "7",
                 "--integrator", integrator, "--out", "trace.csv"]
    if noise:
        arguments += ["--noise", "on"]
    completed = subprocess.run(arguments, cwd=folder, capture_output=True, text=True, timeout=600)
    assert completed.returncode == 0, completed.stderr
    data = np.genfromtxt(folder / "trace.csv", delimiter=",", names=True, comments="#")
    return data


def closed_loop(folder, duration_s, noise, design="modular", integrator="arkode"):
    """A master stepping the plant and the controller FMUs at the sample period: at each point
    the plant's readings go to the controller, whose command goes to the plant's next step."""
    plant = Unit(require(PLANT), folder, "plant")
    controller = Unit(require(CONTROLLER), folder, "controller")
    for unit in (plant, controller):
        for name, value in scenario_parameters(noise, design, integrator).items():
            unit.set(name, value)
        unit.slave.exitInitializationMode()
    measured = ["x_L_meas", "v_L_meas", "P_L_meas", "x_v_meas", "v_v_meas"]
    states = ["x_L", "v_L", "P_L", "x_v", "v_v"]
    outputs = [v.name for v in controller.description.modelVariables if v.causality == "output"]
    rows = []
    steps = round(duration_s / PERIOD_S)
    for k in range(steps + 1):
        t = k * PERIOD_S
        readings = plant.get(measured)
        controller.slave.setReal([controller.vr(n) for n in measured], readings)
        command = dict(zip(outputs, controller.get(outputs)))
        rows.append({"t": t, **dict(zip(states, plant.get(states))), **dict(zip(measured, readings)), **command})
        if k == steps:
            break
        plant.slave.setReal([plant.vr("u")], [command["u"]])
        plant.slave.doStep(t, PERIOD_S)
        controller.slave.doStep(t, PERIOD_S)
    plant.close()
    controller.close()
    return rows


def assert_matches(trace, rows, columns, tolerance=1e-9):
    """Every column at every row of the trace within `tolerance` × the column's largest |value|."""
    by_time = {round(r["t"] / PERIOD_S): r for r in rows}
    checked = 0
    for name in columns:
        expected = trace[name]
        scale = max(np.max(np.abs(expected)), 1e-300)
        for t, value in zip(trace["t"], expected):
            got = by_time[round(t / PERIOD_S)][name]
            assert abs(got - value) <= tolerance * scale, f"{name} at t = {t}: FMUs {got}, ehss_sim {value}"
            checked += 1
    assert checked > 100


# The trace's columns the two FMUs give (z, V and Q need the true state inside the controller).
SHARED_COLUMNS = ["y_r", "x_L", "v_L", "P_L", "x_v", "v_v", "u", "u_computed",
                  "theta1_hat", "theta2_hat", "theta3_hat", "theta4_hat", "theta5_hat", "theta6_hat",
                  "b2_hat", "b3_hat", "rho2_hat", "rho3_hat", "rho5_hat", "x_L_meas", "P_L_meas", "x_v_meas",
                  "theta1_sd", "theta2_sd", "theta3_sd", "theta4_sd", "theta5_sd", "theta6_sd",
                  "b2_sd", "b3_sd", "b5_sd", "b5_hat"]


@pytest.mark.parametrize("path", [CONTROLLER, PLANT], ids=["controller", "plant"])
def test_the_fmu_passes_fmpys_validation(path):
    assert validate_fmu(str(require(path))) == []


def test_the_plant_fmu_runs_in_simulate_fmu_and_its_spool_follows_a_constant_command():
    signal = np.array([(0.0, 1e-4), (0.05, 1e-4)], dtype=[("time", np.float64), ("u", np.float64)])
    result = fmpy.simulate_fmu(str(require(PLANT)), stop_time=0.05, step_size=PERIOD_S, output_interval=PERIOD_S,
                               input=signal, output=["x_v", "x_L"])
    assert np.all(np.isfinite(result["x_v"]))
    # The valve (255 rad/s, damping 0.6: 6.5 ms) has settled on the command after 50 ms; the load moves.
    assert result["x_v"][-1] == pytest.approx(1e-4, rel=1e-2)
    assert result["x_L"][-1] > 0.0


def test_the_controller_fmu_runs_in_simulate_fmu():
    result = fmpy.simulate_fmu(str(require(CONTROLLER)), stop_time=0.01, step_size=PERIOD_S,
                               output_interval=PERIOD_S, output=["u", "y_r", "b2_hat"])
    assert len(result) > 10
    assert np.all(np.isfinite(result["u"])) and np.all(np.isfinite(result["b2_hat"]))
    assert result["y_r"][-1] > 0.0  # the step's prefiltered reference rises


@pytest.mark.parametrize("design, integrator, noise", [
    ("modular", "arkode", False), ("modular", "arkode", True), ("robust", "cvode", True)],
    ids=["modular-noise-off", "modular-noise-on", "robust-cvode-noise-on"])
def test_the_fmus_in_a_master_reproduce_ehss_sims_sampled_trace(tmp_path, design, integrator, noise):
    duration_s = 0.3
    trace = ehss_sim_trace(tmp_path, duration_s, noise, 1e-3, design, integrator)
    rows = closed_loop(tmp_path, duration_s, noise, design, integrator)
    columns = [c for c in SHARED_COLUMNS if c in trace.dtype.names]  # σ only for the modular design
    assert len(columns) >= 22
    assert_matches(trace, rows, columns)


def test_the_plant_fmu_driven_by_a_recorded_command_reproduces_the_plants_trajectory(tmp_path):
    duration_s = 0.2
    trace = ehss_sim_trace(tmp_path, duration_s, False, output_step_s=PERIOD_S)
    plant = Unit(require(PLANT), tmp_path, "plant")
    plant.set("sampling.sample_rate_hz", SAMPLE_RATE_HZ)
    plant.slave.exitInitializationMode()
    states = ["x_L", "v_L", "P_L", "x_v", "v_v"]
    rows = []
    for k, u in enumerate(trace["u"]):
        rows.append({"t": k * PERIOD_S, **dict(zip(states, plant.get(states)))})
        plant.slave.setReal([plant.vr("u")], [u])
        plant.slave.doStep(k * PERIOD_S, PERIOD_S)
    plant.close()
    # The command as the trace writes it has 12 digits: the integrator's step choices then differ,
    # and the trajectories agree to its tolerance (rtol 1e-8; measured 1.6e-8 of P_L's scale).
    assert_matches(trace, rows, states, tolerance=1e-7)


def failing(unit, action):
    with pytest.raises(FMICallException):
        action()
    return unit.log[-1]


@pytest.mark.parametrize("name, value, says", [
    ("plant.mass_kg", math.nan, "plant.mass_kg: must be a finite number, got nan"),
    ("sampling.noise_scale", -1.0, "sampling.noise_scale: must be >= 0"),
    ("controller.c[2]", 0.0, "controller.c[2]: entry 2 must be positive"),
    ("sampling.delay_samples", -1, "sampling.delay_samples: must be an integer from 0"),
    ("controller.design", "fast", "controller.design: must be one of thesis, robust, modular"),
    ("sampling.sensors", "x_L,q", "sampling.sensors:"),
])
def test_a_bad_parameter_is_refused_through_the_status_and_the_logger_by_its_name(tmp_path, name, value, says):
    unit = Unit(require(CONTROLLER), tmp_path, "controller")
    message = failing(unit, lambda: unit.set(name, value))
    assert says in message, message
    unit.slave.freeInstance()


@pytest.mark.parametrize("name, value", [
    ("sampling.sample_rate_hz", 0.0),  # continuous: an FMU is sampled
    ("plant.mass_kg", -1.0),           # the rig's rules join its parameters
])
def test_parameters_a_rule_joins_are_refused_at_initialization_by_name(tmp_path, name, value):
    unit = Unit(require(CONTROLLER), tmp_path, "controller")
    unit.set(name, value)
    message = failing(unit, unit.slave.exitInitializationMode)
    assert name in message, message
    unit.slave.freeInstance()


@pytest.mark.parametrize("path", [CONTROLLER, PLANT], ids=["controller", "plant"])
def test_a_communication_step_that_is_not_the_sample_period_is_refused_naming_it(tmp_path, path):
    unit = Unit(require(path), tmp_path, "unit")
    unit.slave.exitInitializationMode()
    message = failing(unit, lambda: unit.slave.doStep(0.0, 1e-3))
    assert "sampling.sample_rate_hz" in message and "communication step" in message, message
    unit.slave.doStep(0.0, PERIOD_S)  # the instance is still usable
    unit.close()
