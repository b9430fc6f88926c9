"""One schema, three front ends: every scenario field with a flag has the same default and the
same rule in ehss_sim's flags, in a scenario file and in the Python keywords. The fields are
iterated from the library's schema, so a new field is tested here without a change."""

import pytest

import backstep
from backstep import _core, ehss

FIELDS = _core.scenario_fields()


def test_the_schema_lists_ehss_sims_scenario_flags():
    keywords = {f["keyword"] for f in FIELDS}
    assert {"case", "gains", "gamma", "sample_rate", "noise", "sensors", "rtol", "max_steps"} <= keywords
    for field in FIELDS:
        assert field["help"] and field["key"] and field["kind"]


def flag_of(field):
    return "--" + field["keyword"].replace("_", "-")


def python_value(field, text):
    """A flag's text as the Python argument of the field's kind."""
    kind = field["kind"]
    if kind == "real":
        return float(text)
    if kind == "reals":
        return [float(item) for item in text.split(",")]
    if kind == "integer":
        return int(text)
    if kind == "boolean":
        return text == "on"
    return text


@pytest.mark.parametrize("field", FIELDS, ids=[f["keyword"] for f in FIELDS])
def test_every_default_round_trips_through_all_three_front_ends(ehss_sim, tmp_path, field):
    default = field["default"]
    status, defaults_text = ehss_sim(["--print-scenario"], tmp_path, stdout=True)
    assert status == 0
    # The CLI given the default prints the defaults' file...
    status, text = ehss_sim(["--print-scenario", flag_of(field), default], tmp_path, stdout=True)
    assert status == 0, text
    assert text == defaults_text
    # ... so does Python given the default, in its own type ...
    assert ehss.scenario_toml(**{field["keyword"]: python_value(field, default)}) == defaults_text
    # ... and the file reads back to itself.
    (tmp_path / "defaults.toml").write_text(defaults_text)
    status, text = ehss_sim(["--print-scenario", "--scenario", "defaults.toml"], tmp_path, stdout=True)
    assert status == 0 and text == defaults_text


def outside(field):
    """A value just outside the field's rule: (flag text, TOML value), or None without a rule."""
    kind = field["kind"]
    if kind == "integer":
        return str(field["lo"] - 1), str(field["lo"] - 1)
    if kind not in ("real", "reals"):
        return None
    bad = {"positive": "0", "non_negative": "-0.5", "at_least_one": "0.5", "fraction": "1"}.get(field["rule"])
    if bad is None:
        return None
    toml = repr(float(bad))  # a TOML float: "0.0", "-0.5"
    if kind == "reals":
        rest = field["size"] - 1
        return ",".join([bad] + ["1"] * rest), "[" + ", ".join([toml] + ["1.0"] * rest) + "]"
    return bad, toml


RULED = [f for f in FIELDS if outside(f) is not None]


@pytest.mark.parametrize("field", RULED, ids=[f["keyword"] for f in RULED])
def test_every_range_refusal_appears_in_all_three_front_ends(ehss_sim, tmp_path, field):
    text, toml_value = outside(field)
    # The command line: exit 2, one line naming the flag.
    status, err = ehss_sim([flag_of(field), text, "--out", "a.csv"], tmp_path)
    assert status == 2, err
    assert flag_of(field) + ":" in err, err
    assert not (tmp_path / "a.csv").exists()
    # A scenario file: exit 2 naming the file's key.
    section, key = field["key"].rsplit(".", 1)
    (tmp_path / "bad.toml").write_text(f"[{section}]\n{key} = {toml_value}\n")
    status, err = ehss_sim(["--scenario", "bad.toml", "--out", "a.csv"], tmp_path)
    assert status == 2, err
    assert field["key"] + ":" in err, err
    # Python: InvalidArgument naming the keyword.
    with pytest.raises(backstep.InvalidArgument) as caught:
        ehss.scenario_toml(**{field["keyword"]: python_value(field, text)})
    assert caught.value.argument == field["keyword"]
    assert str(caught.value).startswith(field["keyword"] + ": ")


def test_the_python_scenario_is_the_one_the_command_line_prints(ehss_sim, tmp_path):
    status, text = ehss_sim(["--print-scenario", "--case", "sine", "--sample-rate", "5000", "--design", "modular",
                             "--noise", "on", "--gains", "1,2,3,4,5"], tmp_path, stdout=True)
    assert status == 0
    assert ehss.scenario_toml("sine", sample_rate=5000, design="modular", noise=True, gains=(1, 2, 3, 4, 5)) == text


@pytest.mark.parametrize("keyword", ["max_rows", "max_samples"])
def test_the_run_limits_default_as_ehss_sims_flags_do(ehss_sim, tmp_path, keyword):
    import inspect
    import re
    status, text = ehss_sim(["--help"], tmp_path, stdout=True)
    assert status == 0
    flag = "--" + keyword.replace("_", "-")
    cli_default = int(re.search(re.escape(flag) + r" INT:\S*=(\d+)", text).group(1))
    assert inspect.signature(ehss.simulate).parameters[keyword].default == cli_default
