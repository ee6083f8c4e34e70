"""Dask runs the same trials as the process pool: the same seeds give the same records.

Needs the optional ``[cluster]`` extra (``pip install ".[cluster]"``, which ``.ci/run`` installs);
without it the test is skipped, saying so."""

import json
import math

import pytest

pytest.importorskip(
    "distributed", reason='Dask is the optional cluster extra: pip install ".[cluster]"'
)

from quadload_drake import cli  # noqa: E402  (after the skip)
from quadload_drake.sweep import executors  # noqa: E402
from quadload_drake.sweep.folder import RECORDS  # noqa: E402

pytestmark = pytest.mark.slow  # a sweep or a whole mission


def assert_close(a, b, where="record"):
    """Equal structure, equal strings and flags, numbers equal within 1e-12 (relative or
    absolute)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            assert_close(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for i, (u, v) in enumerate(zip(a, b)):
            assert_close(u, v, f"{where}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        assert math.isclose(a, b, rel_tol=1e-12, abs_tol=1e-12), f"{where}: {a} != {b}"
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def test_a_local_dask_cluster_gives_the_pools_records(tmp_path):
    """Two real trials (the paper's tracker, the cheapest), two workers each way."""
    argv = [
        "sweep",
        "--trials",
        "2",
        "--jobs",
        "2",
        "--trackers",
        "paper",
        "--seed",
        "5",
        "--quiet",
    ]
    assert cli.main([*argv, "--dask", "local", "--out", str(tmp_path / "dask")]) == 0
    assert cli.main([*argv, "--out", str(tmp_path / "pool")]) == 0
    dask, pool = (
        [json.loads(line) for line in (tmp_path / name / RECORDS).read_text().splitlines()]
        for name in ("dask", "pool")
    )
    by_seed = lambda records: sorted(records, key=lambda r: r["seed"])  # noqa: E731  (completion order aside)
    assert len(dask) == 2 and "error" not in dask[0]
    assert_close(by_seed(dask), by_seed(pool))
    summary = json.loads((tmp_path / "dask" / "summary.json").read_text())
    assert summary["executor"] == "Dask LocalCluster, 2 worker processes"


def test_an_unreachable_scheduler_is_bad_input_and_nothing_is_written(
    tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT_S", 1)
    out = tmp_path / "A"
    assert (
        cli.main(["sweep", "--trials", "2", "--dask", "tcp://127.0.0.1:9", "--out", str(out)]) == 2
    )
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "cannot reach the Dask scheduler" in err
    assert not out.exists()
