"""backstep.distributed.robustness on a 2-worker LocalCluster gives the table of the same
draws run serially in this process."""

import pyarrow as pa
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from dask.distributed import Client, LocalCluster

import backstep
from backstep import distributed, ehss

DRAWS = 8


@pytest.fixture(scope="module")
def client():
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        with Client(cluster) as c:
            yield c


def serial_table(draws, **settings):
    rows = [row for draw in range(draws) for row in ehss.robustness_draw(draw, **settings)]
    return pa.Table.from_pylist(rows, schema=distributed.table_schema())


def test_eight_draws_on_two_workers_equal_the_same_draws_run_serially(client, tmp_path):
    assert len(client.scheduler_info()["workers"]) == 2
    arrived = []
    frame = distributed.robustness(DRAWS, client, out=str(tmp_path / "robustness.parquet"),
                                   on_draw=lambda draw, done, total: arrived.append((draw, done, total)))
    written = pq.read_table(tmp_path / "robustness.parquet")
    serial = serial_table(DRAWS)
    assert written.equals(serial)
    assert pa.Table.from_pandas(frame, schema=distributed.table_schema(), preserve_index=False).equals(serial)
    # Six continuous runs per draw, sorted by draw; each draw streamed once.
    assert written.num_rows == 6 * DRAWS
    assert written.column("draw").to_pylist() == sorted(written.column("draw").to_pylist())
    assert sorted(draw for draw, _, _ in arrived) == list(range(DRAWS))
    assert [done for _, done, _ in arrived] == list(range(1, DRAWS + 1))
    # The draws are different plants, and the runs completed with their metrics.
    assert len(set(written.column("plant_mass_kg").to_pylist())) == DRAWS
    statuses = written.column("status").to_pylist()
    for row in written.to_pylist():
        assert row["status"] in ("ok", "failed")
        assert (row["max_abs_e"] is not None) == (row["status"] == "ok")
    assert statuses.count("ok") > 0


def test_a_draw_is_the_same_alone_and_in_a_study():
    alone = ehss.robustness_draw(5)
    in_study = ehss.robustness(6, jobs=2)
    rows = [dict(zip(in_study, values)) for values in zip(*in_study.values())]
    assert [row for row in rows if row["draw"] == 5] == alone
    assert alone != ehss.robustness_draw(5, seed=ehss.DEFAULT_STUDY_SEED + 1)


def test_a_csv_table_and_sampled_draws(client, tmp_path):
    out = tmp_path / "robustness.csv"
    frame = distributed.robustness(1, client, sampled=True, out=str(out))
    table = pacsv.read_csv(out)
    # Step and sine: the thesis design adaptive and gamma = 0 and PID, continuous (6); the robust
    # design continuous (2); the robust design, the modular design and PID at 5 kHz with noise (6).
    assert table.num_rows == len(frame) == 14
    assert sorted(set(frame["sample_rate_hz"])) == [0.0, 5000.0]


def test_bad_arguments_are_refused_before_anything_runs(tmp_path):
    for kwargs, argument in [({"draws": 0}, "draws"), ({"draws": 2, "spread": 1.5}, "spread"),
                             ({"draws": 2, "seed": -1}, "seed"), ({"draws": 2, "n_workers": 0}, "n_workers"),
                             ({"draws": 2, "out": str(tmp_path / "no" / "such" / "t.parquet")}, "out"),
                             ({"draws": 2, "out": str(tmp_path)}, "out")]:
        with pytest.raises(backstep.InvalidArgument) as caught:
            distributed.robustness(**kwargs)
        assert caught.value.argument == argument, kwargs
