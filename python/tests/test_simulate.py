"""backstep.ehss.simulate against ehss_sim: the same trace, the same refusals, the same
failures."""

import math

import numpy as np
import pytest

import backstep
from backstep import ehss


def read_csv(path):
    with open(path) as f:
        columns = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return columns, data


def rounded_like_the_csv(values):
    # ehss_sim writes every value as printf("%.12g") would.
    return np.array([float(f"{v:.12g}") for v in values])


PARITY_CASES = [
    ([], {}),
    (["--case", "sine"], {"case": "sine"}),
    (["--case", "sine", "--duration", "0.5", "--design", "robust", "--sample-rate", "5000", "--noise", "on",
      "--seed", "7"],
     {"case": "sine", "duration": 0.5, "design": "robust", "sample_rate": 5000, "noise": True, "seed": 7}),
    (["--case", "sine", "--duration", "0.5", "--design", "modular", "--sample-rate", "5000", "--noise", "on",
      "--seed", "7", "--delay-samples", "1"],
     {"case": "sine", "duration": 0.5, "design": "modular", "sample_rate": 5000, "noise": True, "seed": 7,
      "delay_samples": 1}),
    (["--duration", "0.3", "--design", "modular", "--sample-rate", "5000", "--noise", "on", "--sensors", "all",
      "--position-resolution", "0"],
     {"duration": 0.3, "design": "modular", "sample_rate": 5000, "noise": True, "sensors": ["x_L", "v_L", "P_L", "x_v", "v_v"],
      "position_resolution": 0.0}),
    (["--duration", "0.3", "--design", "modular", "--sample-rate", "5000", "--noise", "on", "--estimates", "true"],
     {"duration": 0.3, "design": "modular", "sample_rate": 5000, "noise": True, "estimates": "true"}),
    (["--duration", "0.3", "--design", "modular", "--sample-rate", "5000", "--noise", "on", "--integrator", "cvode"],
     {"duration": 0.3, "design": "modular", "sample_rate": 5000, "noise": True, "integrator": "cvode"}),
]


@pytest.mark.parametrize("arguments, kwargs", PARITY_CASES,
                         ids=["step", "sine", "sampled-robust-sine", "sampled-modular-sine", "every-sensor",
                              "oracle", "cvode-between-samples"])
def test_the_trace_equals_the_cli_csv_to_its_precision(ehss_sim, tmp_path, arguments, kwargs):
    status, err = ehss_sim([*arguments, "--out", "trace.csv"], tmp_path)
    assert status == 0, err
    columns, data = read_csv(tmp_path / "trace.csv")
    result = ehss.simulate(**kwargs)
    assert result.columns == columns
    assert len(result.trace["t"]) == data.shape[0]
    for i, name in enumerate(columns):
        assert np.array_equal(rounded_like_the_csv(result.trace[name]), data[:, i]), name
    # The metrics ehss_sim prints (%.3e) are the Python ones.
    assert f"max|e| = {result.metrics['max_abs_error_m']:.3e} m" in err
    integrator = "ARKODE" if kwargs.get("sample_rate") and kwargs.get("integrator") != "cvode" else "CVODE"
    assert f"{integrator}: {result.statistics['steps']} steps" in err


def test_the_result_carries_metrics_statistics_and_typed_columns():
    result = ehss.simulate(duration=0.05)
    assert set(result.trace) == set(result.columns)
    t = result.trace["t"]
    assert t.dtype == np.float64 and t.flags["C_CONTIGUOUS"]
    assert len(t) == 51 and t[0] == 0.0 and t[-1] == pytest.approx(0.05)
    e = result.trace["e"]
    assert result.metrics["max_abs_error_m"] == pytest.approx(np.max(np.abs(e)))
    assert result.metrics["final_abs_error_m"] == pytest.approx(abs(e[-1]))
    assert result.metrics["rows"] == 51
    assert result.metrics["rms_error_after_2s_m"] is None  # the run is shorter than 2 s
    stats = result.statistics
    assert stats["steps"] > 0 and stats["rhs_evaluations"] >= stats["steps"]
    assert stats["jacobian_evaluations"] > 0
    assert result.modes is None
    assert result.metrics["generated_law"] is True


def test_every_design_runs_on_its_generated_law_unless_the_dual_core_is_asked_for():
    for design, rate in (("thesis", None), ("robust", None), ("modular", 5000)):
        assert ehss.simulate(duration=0.02, design=design, sample_rate=rate).metrics["generated_law"] is True, design
        dual = ehss.simulate(duration=0.02, design=design, sample_rate=rate, controller="dual")
        assert dual.metrics["generated_law"] is False, design


def test_the_modular_design_reports_each_estimate_with_its_sigma_and_the_rigs_value():
    result = ehss.simulate(duration=0.3, design="modular", sample_rate=5000, noise=True, estimates="true")
    assert sorted(result.estimates) == sorted(["theta1", "theta2", "theta3", "theta4", "theta5", "theta6",
                                               "b2", "b3", "b5"])
    for name, e in result.estimates.items():
        assert e["value"] == e["truth"], name  # the oracle holds the rig's parameters
        assert e["sd"] == 0.0 and not e["at_bound"], name
    adapting = ehss.simulate(duration=0.3, design="modular", sample_rate=5000, noise=True)
    assert all(e["sd"] > 0.0 for e in adapting.estimates.values())
    assert "b3_sd" in adapting.columns and "v_L_meas" not in adapting.columns
    assert ehss.simulate(duration=0.05).estimates == {}


def test_a_pandas_frame_when_asked_for():
    pandas = pytest.importorskip("pandas")
    result = ehss.simulate(case="sine", duration=0.02, as_frame=True)
    assert isinstance(result.trace, pandas.DataFrame)
    assert list(result.trace.columns) == result.columns
    assert len(result.trace) == 21


def test_the_sine_takes_its_amplitude_and_frequency():
    result = ehss.simulate(case="sine", sine_amplitude=0.02, sine_frequency=10.0, duration=0.5)
    t, y_r = result.trace["t"], result.trace["y_r"]
    assert np.allclose(y_r, 0.02 * np.sin(10.0 * t), rtol=0, atol=1e-12)


def test_modes_are_the_linearized_loop_every_10_ms():
    result = ehss.simulate(duration=0.05, modes=True)
    t = result.modes["t"]
    assert np.allclose(t, np.arange(len(t)) * 0.01)
    assert np.all(result.modes["fastest_rad_s"] > 0)


def test_parameter_sets_are_table_4_2_its_nominal_set_and_the_scaling():
    sets = ehss.parameter_sets()
    table, nominal = sets["table_4_2"], sets["nominal"]
    assert table["ram_area_m2"] == 0.002 and table["supply_pressure_pa"] == 21e6
    assert nominal["ram_area_m2"] == pytest.approx(0.9 * table["ram_area_m2"])
    assert nominal["mass_kg"] == pytest.approx(0.8 * table["mass_kg"])
    assert nominal["supply_pressure_pa"] == table["supply_pressure_pa"]  # known
    assert sets["scaling"] == {"length_m": 0.1, "spool_m": 1e-3, "rate_rad_s": 100.0}


# ---- refusals: where ehss_sim exits 2, simulate raises InvalidArgument naming the argument ----
# The rows of tests/test_ehss_sim_cli.cpp's refusal tables that have a Python counterpart, each
# run with --duration 0.01 / duration=0.01 unless it sets the duration. Left out: refusals of
# the command line's text itself (a flag missing its value, an unknown flag), --out (simulate
# writes no file) and --gamma 1e-400 (as a Python float that is already 0.0: no adaptation).
NAN, INF = math.nan, math.inf
REFUSALS = [
    ("--rtol abc", {"rtol": "abc"}, "rtol"),
    ("--atol abc", {"atol": "abc"}, "atol"),
    ("--rtol nan", {"rtol": NAN}, "rtol"),
    ("--output-step inf", {"output_step": INF}, "output_step"),
    ("--rtol 0", {"rtol": 0}, "rtol"),
    ("--atol -1e-9", {"atol": -1e-9}, "atol"),
    ("--output-step 0", {"output_step": 0.0}, "output_step"),
    ("--output-step 0.5", {"output_step": 0.5}, "output_step"),
    ("--gains 1,2,3,4", {"gains": (1, 2, 3, 4)}, "gains"),
    ("--gains 1,2,3,4", {"gains": "1,2,3,4"}, "gains"),
    ("--gains 1,2,3,4,5,6", {"gains": [1, 2, 3, 4, 5, 6]}, "gains"),
    ("--gains 1,2,0,4,5", {"gains": [1, 2, 0, 4, 5]}, "gains"),
    ("--gains 1,2,x,4,5", {"gains": "1,2,x,4,5"}, "gains"),
    ("--gains 1,2,x,4,5", {"gains": [1, 2, "x", 4, 5]}, "gains"),
    ("--gains 1,2,nan,4,5", {"gains": [1, 2, NAN, 4, 5]}, "gains"),
    ("--gains 1,2,3,4,1e-400", {"gains": [1, 2, 3, 4, 1e-400]}, "gains"),
    ("--gamma -1", {"gamma": -1}, "gamma"),
    ("--gamma 1e300", {"gamma": 1e300}, "gamma"),
    ("--gamma 1e-300", {"gamma": 1e-300}, "gamma"),
    ("--case ramp", {"case": "ramp"}, "case"),
    ("--plant toy", {"plant": "toy"}, "plant"),
    ("--controller fast", {"controller": "fast"}, "controller"),
    ("--design bold", {"design": "bold"}, "design"),
    ("--sample-rate -5", {"sample_rate": -5}, "sample_rate"),
    ("--sample-rate abc", {"sample_rate": "abc"}, "sample_rate"),
    ("--sample-rate inf", {"sample_rate": INF}, "sample_rate"),
    ("--sample-rate 10", {"sample_rate": 10}, "sample_rate"),  # period > duration
    ("--noise loud --sample-rate 5000", {"noise": "loud", "sample_rate": 5000}, "noise"),
    ("--noise on", {"noise": True}, "noise"),  # needs a sample rate
    ("--sine-frequency 10", {"sine_frequency": 10}, "sine_frequency"),  # a step
    ("--case sine --sine-amplitude 0", {"case": "sine", "sine_amplitude": 0}, "sine_amplitude"),
    ("--noise-scale -1 --sample-rate 5000", {"noise_scale": -1, "sample_rate": 5000}, "noise_scale"),
    ("--seed x --sample-rate 5000", {"seed": "x", "sample_rate": 5000}, "seed"),
    ("--seed -3 --sample-rate 5000", {"seed": -3, "sample_rate": 5000}, "seed"),
    ("--delay-samples -1 --sample-rate 5000", {"delay_samples": -1, "sample_rate": 5000}, "delay_samples"),
    ("--delay-samples 1.5 --sample-rate 5000", {"delay_samples": 1.5, "sample_rate": 5000}, "delay_samples"),
    ("--delay-samples 2", {"delay_samples": 2}, "delay_samples"),  # needs a sample rate
    ("--sensors x_L,speed --sample-rate 5000", {"sensors": "x_L,speed", "sample_rate": 5000}, "sensors"),
    ("--sensors P_L,x_v --sample-rate 5000", {"sensors": ["P_L", "x_v"], "sample_rate": 5000}, "sensors"),
    ("--position-resolution -1e-6", {"position_resolution": -1e-6}, "position_resolution"),
    ("--estimates true", {"estimates": "true"}, "estimates"),  # the modular design's oracle
    ("--spool-limit -1e-3", {"spool_limit": -1e-3}, "spool_limit"),
    ("--spool-limit nan", {"spool_limit": NAN}, "spool_limit"),
    ("--modes m.csv --sample-rate 5000", {"modes": True, "sample_rate": 5000}, "modes"),
    ("--max-steps 0", {"max_steps": 0}, "max_steps"),
    ("--max-steps 1.5", {"max_steps": 1.5}, "max_steps"),
    ("--atol 1e-320", {"atol": 1e-320}, "atol"),  # subnormal: out of range
    ("--rtol 1e400", {"rtol": INF}, "rtol"),
    ("--output-step 1e-12", {"output_step": 1e-12}, "max_rows"),
    ("--max-rows 10", {"max_rows": 10}, "max_rows"),
    ("--max-rows 0", {"max_rows": 0}, "max_rows"),
    ("--max-samples 0", {"max_samples": 0}, "max_samples"),
    ("--sample-rate 1000 --max-samples 10", {"sample_rate": 1000, "max_samples": 10}, "max_samples"),
    ("--seed 9223372036854775808 --sample-rate 5000", {"seed": 2**63, "sample_rate": 5000}, "seed"),
    ("--delay-samples 1000001 --sample-rate 5000", {"delay_samples": 1000001, "sample_rate": 5000}, "delay_samples"),
    # As is (no duration 0.01):
    ("--duration 1e20", {"duration": 1e20}, "max_rows"),
    ("--duration 1e20 --max-rows 1000000000000000", {"duration": 1e20, "max_rows": 10**15}, "max_rows"),
    ("--duration 1e300 --output-step 1e-300", {"duration": 1e300, "output_step": 1e-300}, "max_rows"),
    ("--output-step 5e-324", {"output_step": 5e-324}, "output_step"),
    ("--duration 1e400", {"duration": INF}, "duration"),
    ("--duration 0", {"duration": 0}, "duration"),
    # A sampled run beyond the sample limit is refused before it starts (it would run for weeks).
    ("--duration 0.02 --sample-rate 1e12", {"duration": 0.02, "sample_rate": 1e12}, "max_samples"),
]


@pytest.mark.parametrize("arguments, kwargs, argument", REFUSALS, ids=[r[0] + " " + str(r[1]) for r in REFUSALS])
def test_a_refusal_of_the_cli_is_a_value_error_naming_the_argument(ehss_sim, tmp_path, arguments, kwargs, argument):
    cli_arguments = arguments.split() + ["--out", "a.csv"]
    if "duration" not in kwargs:
        cli_arguments += ["--duration", "0.01"]
        kwargs = {**kwargs, "duration": 0.01}
    status, err = ehss_sim(cli_arguments, tmp_path)
    assert status == 2, err
    assert "--" + argument.replace("_", "-") in err, err
    with pytest.raises(ValueError) as caught:
        ehss.simulate(**kwargs)
    assert isinstance(caught.value, backstep.InvalidArgument)
    assert caught.value.argument == argument
    assert str(caught.value).startswith(argument + ": "), str(caught.value)
    assert "179769" not in str(caught.value)  # no 309-digit DBL_MAX


def test_type_errors_of_python_arguments_are_value_errors_naming_them():
    for kwargs, argument in [({"case": 1}, "case"), ({"gains": 5}, "gains"), ({"gamma": True}, "gamma"),
                             ({"max_rows": 2**70}, "max_rows"), ({"seed": 2**64}, "seed"), ({"modes": 1}, "modes"),
                             ({"noise": None}, "noise"), ({"duration": "2"}, "duration")]:
        with pytest.raises(backstep.InvalidArgument) as caught:
            ehss.simulate(**kwargs)
        assert caught.value.argument == argument, kwargs


def test_every_scenario_flag_is_a_keyword_and_an_unknown_keyword_is_refused():
    for keyword in ("case", "gains", "sample_rate", "sensors", "spool_limit", "rtol", "max_steps", "integrator"):
        assert f"      {keyword}: " in ehss.simulate.__doc__, keyword
    with pytest.raises(backstep.InvalidArgument) as caught:
        ehss.simulate(sample_rat=5000)
    assert caught.value.argument == "sample_rat"
    assert "sample_rate" in str(caught.value)


def test_the_accepted_edge_values_run():
    # What ehss_sim accepts: γ = 0, the largest seed, sample rate 0 (continuous), both spellings.
    for kwargs in [{"gamma": 0}, {"seed": 2**63 - 1}, {"sample_rate": 0}, {"noise": "off"},
                   {"gains": "10,10,10,10,10"}, {"gains": np.full(5, 10.0)}, {"max_steps": np.int64(500000)},
                   {"spool_limit": 0}, {"spool_limit": None}]:
        result = ehss.simulate(duration=0.01, **kwargs)
        assert len(result.trace["t"]) == 11, kwargs


# ---- failures: where ehss_sim exits 3, SimulationError with the time and the reason ---------


@pytest.mark.parametrize("arguments, kwargs, reason", [
    (["--sample-rate", "5000"], {"sample_rate": 5000}, "diverged"),  # the thesis design, sampled
    (["--duration", "0.5", "--max-steps", "30"], {"duration": 0.5, "max_steps": 30}, "CVODE"),
], ids=["diverged", "step-limit"])
def test_a_failing_run_raises_with_the_time_and_reason_of_the_cli(ehss_sim, tmp_path, arguments, kwargs, reason):
    status, err = ehss_sim([*arguments, "--out", "trace.csv"], tmp_path)
    assert status == 3, err
    with pytest.raises(backstep.SimulationError) as caught:
        ehss.simulate(**kwargs)
    error = caught.value
    assert reason in error.reason
    assert f"after t = {error.time_s:g} s: {error.reason}" in err, (err, str(error))
    # The rows until the failure come with it.
    assert error.result.trace["t"][-1] == pytest.approx(error.time_s)
    assert 0 < error.time_s < kwargs.get("duration", 2.0)
