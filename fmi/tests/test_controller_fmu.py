"""The controller FMU of a user's own plant (backstep_add_controller_fmu), built for the consumer
project's motor with damping and projection: it validates and runs in FMPy, tracks in closed loop,
keeps its estimates in their box, reads the reference from the host as it computes it, and refuses
bad parameters by name."""

import math

import numpy as np
import pytest

import fmpy
from fmpy.validation import validate_fmu

from test_fmus import FMU_DIR, Unit, failing, require

import fmu_closed_loop as motor  # the consumer's own master (tests/consumer, on the path test_fmus sets)

MOTOR = FMU_DIR / "backstep_motor_controller.fmu"


def test_the_fmu_passes_fmpys_validation_and_runs_in_simulate_fmu():
    assert validate_fmu(str(require(MOTOR))) == []
    result = fmpy.simulate_fmu(str(MOTOR), stop_time=0.05, step_size=1e-3, output_interval=1e-3,
                               output=["u", "y_r_used", "z[1]", "rho_hat[1]"])
    assert len(result) > 40
    assert all(np.all(np.isfinite(result[n])) for n in ("u", "z[1]", "rho_hat[1]"))
    # The default reference is the unit sine: y_r = sin t at the sample.
    assert result["y_r_used"][-1] == pytest.approx(math.sin(result["time"][-1]), rel=1e-9)


def test_the_motor_tracks_in_closed_loop_and_its_estimates_stay_in_their_box(tmp_path):
    box = {"Theta_min[1]": -0.1, "Theta_max[1]": 0.1, "Theta_min[3]": -1.0, "Theta_max[3]": 1.0,
           "rho_min[1]": 0.2, "rho_max[1]": 2.0}
    damping = {"kappa_w[2]": 0.5, "kappa_x[3]": 0.1}
    rows = motor.closed_loop(str(require(MOTOR)), str(tmp_path / "fmu"), {**motor.PARAMETERS, **box, **damping})
    assert motor.late_tracking_error(rows) < 1e-2
    for name in ("Theta_hat[1]", "Theta_hat[3]", "rho_hat[1]"):
        low, high = box[name.replace("_hat", "_min")], box[name.replace("_hat", "_max")]
        values = np.array([r[name] for r in rows])
        assert np.all((values >= low) & (values <= high)), name
    # The box acts: without it θ̂1 reaches -0.22 (the true θ1 is -0.5); with it θ̂1 rests on its
    # lower edge for a third of the run.
    assert sum(r["Theta_hat[1]"] == -0.1 for r in rows) > 1000


def test_the_reference_from_the_hosts_inputs_gives_the_same_loop_as_the_fmus_own(tmp_path):
    own = motor.closed_loop(str(require(MOTOR)), str(tmp_path / "own"), motor.PARAMETERS, duration_s=1.0)
    unit = Unit(MOTOR, tmp_path, "inputs")
    for name, value in {**motor.PARAMETERS, "reference": "inputs"}.items():
        unit.set(name, value)
    unit.slave.exitInitializationMode()
    x = np.array(motor.X0)
    worst = 0.0
    for row in own:
        t = row["t"]
        jet = [0.5 * math.sin(t), 0.5 * math.cos(t), -0.5 * math.sin(t), -0.5 * math.cos(t)]
        unit.slave.setReal([unit.vr(n) for n in ("y_r", "y_r_d1", "y_r_d2", "y_r_d3")], jet)
        unit.slave.setReal([unit.vr(f"x[{i}]") for i in (1, 2, 3)], list(x))
        got = dict(zip(motor.OUTPUTS, unit.get(motor.OUTPUTS)))
        worst = max(worst, max(abs(got[n] - row[n]) / max(1.0, abs(row[n])) for n in motor.OUTPUTS))
        unit.slave.doStep(t, motor.PERIOD_S)
        for _ in range(motor.SUBSTEPS):
            x = motor.rk4(x, got["u"], motor.PERIOD_S / motor.SUBSTEPS)
    unit.close()
    assert worst < 1e-12


@pytest.mark.parametrize("name, value, says", [
    ("c[2]", math.nan, "c[2]: must be positive and finite, got nan"),
    ("c[1]", -1.0, "c[1]: must be positive and finite, got -1"),
    ("Gamma[3]", -0.5, "Gamma[3]: must be non-negative and finite"),
    ("kappa_theta[1]", math.inf, "kappa_theta[1]: must be non-negative and finite, got inf"),
    ("rho_hat0[1]", -1.0, "rho_hat0[1]: must be positive (the sign of b_3), got -1"),
    ("rho_min[1]", math.nan, "rho_min[1]: must be a number or +-infinity"),
    ("sample_period_s", 0.0, "sample_period_s: must be positive and finite, got 0"),
    ("reference", "ramp", "reference: must be constant, sine, step or inputs, got \"ramp\""),
    ("reference_order", 3, "reference_order: must be in [4, 32], got 3"),
    ("x[2]", math.nan, "x[2]: must be finite"),
])
def test_a_bad_parameter_is_refused_through_the_status_and_the_logger_by_its_name(tmp_path, name, value, says):
    unit = Unit(require(MOTOR), tmp_path, "controller")
    message = failing(unit, lambda: unit.set(name, value))
    assert says in message, message
    unit.slave.freeInstance()


@pytest.mark.parametrize("name, value, says", [
    ("Theta_min[2]", 1.0, "Theta_min[2] exceeds Theta_max[2]"),
    ("rho_min[1]", -1.0, "bounds"),  # a box of 1/b_3 that reaches 0 loses b_3's known sign
])
def test_bounds_are_checked_at_initialization_by_name(tmp_path, name, value, says):
    unit = Unit(require(MOTOR), tmp_path, "controller")
    unit.set(name, value)
    if name == "Theta_min[2]":
        unit.set("Theta_max[2]", 0.5)
    message = failing(unit, unit.slave.exitInitializationMode)
    assert says in message, message
    unit.slave.freeInstance()


def test_a_communication_step_that_is_not_the_sample_period_is_refused_naming_it(tmp_path):
    unit = Unit(require(MOTOR), tmp_path, "controller")
    unit.slave.exitInitializationMode()
    message = failing(unit, lambda: unit.slave.doStep(0.0, 2e-3))
    assert "sample_period_s" in message and "communication step" in message, message
    unit.slave.doStep(0.0, 1e-3)  # the instance is still usable
    unit.close()
