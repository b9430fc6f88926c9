"""backstep.ehss.study against ehss_sim study's summary.csv."""

import csv

import pytest

from backstep import ehss

METRICS = ["max_abs_e", "rms_e", "rms_e_after_2s", "final_abs_e", "settling_time", "peak_abs_u", "peak_abs_PL"]


def test_the_design_study_equals_the_cli_summary(ehss_sim, tmp_path):
    status, err = ehss_sim(["study", "--out", "study", "--draws", "0", "--skip-sampled", "--jobs", "2"], tmp_path)
    assert status == 0, err
    with open(tmp_path / "study" / "summary.csv", newline="") as f:
        expected = list(csv.DictReader(f))
    table = ehss.study(jobs=2)
    rows = [dict(zip(table, values)) for values in zip(*table.values())]
    assert len(rows) == len(expected) == 16
    for row, cli in zip(rows, expected):
        assert row["run"] == cli["run"]
        for key in ["case", "design", "controller", "c", "group", "status"]:
            assert (row[key] or "") == cli[key], (row["run"], key)
        assert (row["gamma"] is None) == (cli["gamma"] == "")
        assert row["noise"] is False and cli["noise"] == "off"
        assert row["steps"] == int(cli["steps"])
        for key in METRICS:  # the CSV's %.4g, empty where the Python table has None
            assert ("" if row[key] is None else f"{row[key]:.4g}") == cli[key], (row["run"], key)
    assert "wall_s" not in table  # not reproducible: left out of the tables


def test_a_study_with_draws_appends_their_rows():
    pytest.importorskip("pandas")
    frame = ehss.study(jobs=2, draws=1, as_frame=True)
    assert len(frame) == 16 + 6
    assert frame["draw"].isna().sum() == 16
    assert list(frame.loc[frame["group"] == "robustness", "draw"]) == [0] * 6
