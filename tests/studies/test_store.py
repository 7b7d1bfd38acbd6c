"""The SQLite store: resume after SIGKILL with no lost or duplicated rows and no orphaned workers."""

from __future__ import annotations

import csv
import json
import os
import signal
import sqlite3
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest

from articular.errors import InputError
from articular.studies import StudyStore, run_study

SLEEPY = """
[study]
name = "sleepy"
evaluator = "sleepy"
outputs = ["y", "y2"]
[parameters]
x1 = { uniform = [0.0, 1.0] }
x2 = { normal = [5.0, 1.0] }
bone = { choices = ["rigid", "soft"] }
sleep_s = 0.02
[design]
type = "sobol"
n = 64
seed = 3
"""


def _done(db) -> int:
    try:
        con = sqlite3.connect(f"file:{db}?mode=ro", uri=True, timeout=5)
        try:
            return con.execute("SELECT COUNT(*) FROM rows WHERE status = 'done'").fetchone()[0]
        finally:
            con.close()
    except sqlite3.OperationalError:
        return 0


def test_resume_after_sigkill(tmp_path):
    study = tmp_path / "sleepy.toml"
    study.write_text(SLEEPY)
    db = tmp_path / "killed" / "study.sqlite"
    cmd = [sys.executable, "-m", "articular.cli.study", "run", str(study), "--out", str(db.parent),
           "--workers", "2", "--chunk-size", "2", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, start_new_session=True)
    assert proc.stderr is not None
    try:
        deadline = time.monotonic() + 60
        while _done(db) < 10:
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline, "the study never got going"
            time.sleep(0.02)
        children = psutil.Process(proc.pid).children(recursive=True)  # pool workers, resource tracker
        assert len(children) >= 2
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
        # each worker waits on its parent's sentinel: all gone well within 10 s (CI load)
        gone, alive = psutil.wait_procs(children, timeout=10)
        assert not alive, f"left running after the parent was killed: {[c.pid for c in alive]}"
    finally:
        try:  # the killed run's orphaned pool workers (our own session)
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.stderr.close()
    assert proc.returncode == -signal.SIGKILL
    done_before = _done(db)
    assert 10 <= done_before < 64

    resumed = run_study(study, db, workers=2, progress=False)
    assert resumed.rows_total == 64 and resumed.rows_done == 64 and resumed.rows_failed == 0
    assert resumed.computed_this_run == 64 - done_before
    reference = run_study(study, tmp_path / "ref" / "study.sqlite", workers=1, progress=False)
    assert reference.rows_done == 64

    with StudyStore(db, readonly=True) as a, StudyStore(reference.store, readonly=True) as b:
        ra, rb = a.rows(), b.rows()
        ids = [r["row_id"] for r in ra]
        assert ids == list(range(64)) and len(set(ids)) == 64
        assert [r["parameters"] for r in ra] == [r["parameters"] for r in rb]
        assert [r["outputs"] for r in ra] == [r["outputs"] for r in rb]
        assert all(r["status"] == "done" and r["worker"] and r["finished"] >= r["started"] for r in ra)


def test_changed_study_is_refused_then_restarted(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(SLEEPY.replace("sleep_s = 0.02", "sleep_s = 0.0").replace("n = 64", "n = 8"))
    first = run_study(study, workers=1, progress=False)
    assert first.rows_done == 8 and first.store.endswith("s_study/study.sqlite")
    again = run_study(study, workers=1, progress=False)
    assert again.computed_this_run == 0 and again.rows_done == 8

    study.write_text(study.read_text().replace("seed = 3", "seed = 4"))
    with pytest.raises(InputError, match="study file changed.*--restart"):
        run_study(study, workers=1, progress=False)
    restarted = run_study(study, workers=1, progress=False, restart=True)
    assert restarted.computed_this_run == 8 and restarted.rows_total == 8


def test_exports(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(SLEEPY.replace("sleep_s = 0.02", "sleep_s = 0.0").replace("n = 64", "n = 16"))
    s = run_study(study, tmp_path / "st.sqlite", workers=1, progress=False)
    with StudyStore(s.store, readonly=True) as st:
        assert st.counts() == {"pending": 0, "done": 16, "failed": 0, "total": 16}
        assert st.name == "sleepy" and "evaluator" in st.spec_text
        cols = st.arrays()
        assert cols["x1"].dtype == float and cols["bone"].dtype == object and cols["y"].shape == (16,)
        recs = st.records()
        assert recs[0]["row_id"] == 0 and set(recs[0]) >= {"x1", "x2", "bone", "sleep_s", "y", "y2", "status"}
        np.testing.assert_allclose(cols["y"], cols["x1"] + cols["x2"])
        path = st.to_csv(tmp_path / "out.csv")
    with open(path) as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == ["row_id", "label", "status", "x1", "x2", "bone", "sleep_s", "y", "y2", "error"]
    assert len(rows) == 16 and float(rows[5]["y"]) == recs[5]["y"]  # full precision


def test_store_is_wal_and_rows_unique(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text(SLEEPY.replace("sleep_s = 0.02", "sleep_s = 0.0").replace("n = 64", "n = 4"))
    s = run_study(study, tmp_path / "st.sqlite", workers=1, progress=False)
    con = sqlite3.connect(s.store)
    assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    with pytest.raises(sqlite3.IntegrityError):
        con.execute("INSERT INTO rows (row_id, parameters) VALUES (0, '{}')")
    assert json.loads(con.execute("SELECT parameters FROM rows WHERE row_id = 0").fetchone()[0])["sleep_s"] == 0.0
    con.close()
    with pytest.raises(InputError, match="no study store"):
        StudyStore(tmp_path / "missing.sqlite", readonly=True)
