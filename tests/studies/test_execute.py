"""Execution back ends: serial, local processes and dask.distributed give the same rows."""

from __future__ import annotations

import time

import pytest

from articular.errors import InputError
from articular.studies import registry
from articular.studies.registry import register_evaluator
from articular.studies import StudyStore, parse_study, run_study

LINEAR = """
[study]
name = "lin"
evaluator = "linear"
outputs = ["y", "y2"]
[parameters]
x1 = { uniform = [0.0, 1.0] }
x2 = { normal = [2.0, 0.5], truncate = [1.0, 3.0] }
bone = { choices = ["rigid", "homogeneous"] }
fail_above = 3.6
[design]
type = "latin_hypercube"
n = 40
seed = 11
"""


def _rows(store):
    with StudyStore(store, readonly=True) as st:
        return [(r["row_id"], r["parameters"], r["status"], r["outputs"], r["error"]) for r in st.rows()]


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    path = tmp_path_factory.mktemp("ref") / "study.sqlite"
    summary = run_study(parse_study(LINEAR), path, workers=1, progress=False)
    return summary, _rows(path)


def test_failed_rows_are_recorded_not_fatal(reference):
    summary, rows = reference
    failed = [r for r in rows if r[2] == "failed"]
    assert summary.rows_total == 40 and summary.rows_failed == len(failed) > 0
    assert summary.rows_done == 40 - len(failed) and summary.rows_pending == 0
    assert all(r[4].startswith("ValueError: y = ") and r[3] == {} for r in failed)
    assert summary.outputs == ["y", "y2"] and summary.backend == "serial"


def test_processes_match_serial(reference, tmp_path):
    summary = run_study(parse_study(LINEAR), tmp_path / "p.sqlite", workers=2, chunk_size=3, progress=True)
    assert summary.backend == "processes" and summary.workers == 2
    assert _rows(tmp_path / "p.sqlite") == reference[1]


def test_retry_failed(tmp_path):
    spec = parse_study(LINEAR)
    first = run_study(spec, tmp_path / "s.sqlite", workers=1, progress=False)
    again = run_study(spec, tmp_path / "s.sqlite", workers=1, progress=False, retry_failed=True)
    assert again.computed_this_run == first.rows_failed and again.rows_failed == first.rows_failed


def test_missing_output_fails_the_row(tmp_path):
    spec = parse_study(LINEAR.replace('outputs = ["y", "y2"]', 'outputs = ["y", "nope"]'))
    s = run_study(spec, tmp_path / "m.sqlite", workers=1, progress=False)
    assert s.rows_failed == 40
    assert "returned no 'nope'" in _rows(tmp_path / "m.sqlite")[0][4]


def test_unreachable_scheduler_is_input_error(tmp_path):
    t0 = time.perf_counter()
    with pytest.raises(InputError, match=r"scheduler tcp://127\.0\.0\.1:1: cannot reach"):
        run_study(parse_study(LINEAR), tmp_path / "x.sqlite", scheduler="tcp://127.0.0.1:1", timeout=1.0)
    assert time.perf_counter() - t0 < 15
    assert not (tmp_path / "x.sqlite").exists()  # nothing started
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        run_study(parse_study(LINEAR), tmp_path / "x.sqlite", scheduler="127.0.0.1:8786")


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as c:
        yield c


def test_dask_scheduler_matches_local(reference, cluster, tmp_path):
    summary = run_study(parse_study(LINEAR), tmp_path / "d.sqlite", scheduler=cluster.scheduler_address,
                        progress=False, chunk_size=4)
    assert summary.backend == "dask" and summary.workers == 2
    rows = _rows(tmp_path / "d.sqlite")
    assert rows == reference[1]
    with StudyStore(tmp_path / "d.sqlite", readonly=True) as st:
        assert {r["worker"] for r in st.rows()} <= set(cluster.scheduler_info["workers"])


def test_dask_existing_client(reference, cluster, tmp_path):
    from distributed import Client

    with Client(cluster) as client:
        summary = run_study(parse_study(LINEAR), tmp_path / "c.sqlite", client=client, progress=False)
        assert client.status == "running"  # left open
    assert summary.backend == "dask" and _rows(tmp_path / "c.sqlite") == reference[1]


def test_evaluator_missing_on_workers(cluster, tmp_path, monkeypatch):
    from distributed import Client

    monkeypatch.setattr(registry, "_REGISTERED", {})
    register_evaluator("gone_on_workers", "gone_module_abc:f")  # registered here, installed nowhere
    spec = parse_study(LINEAR.replace('"linear"', '"gone_on_workers"'), check_evaluator=False)
    with Client(cluster) as client, pytest.raises(InputError, match="cannot be imported on the dask workers"):
        run_study(spec, tmp_path / "e.sqlite", client=client, progress=False)
