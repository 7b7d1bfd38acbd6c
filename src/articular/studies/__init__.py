"""Variability and sensitivity studies (SPEC §8): designs, resumable runs, Sobol indices.

A study TOML names a registered evaluator (a function taking a dict of parameters and
returning a dict of scalar outputs; see :mod:`articular.studies.registry` for how a package
declares its own), its parameters and a design; :func:`run_study` runs
it on local processes or a dask cluster into a resumable SQLite store, and
:func:`write_report` turns the store into CSV tables and figures.
"""

from articular.studies.designs import Design, make_design
from articular.studies.execute import StudySummary, default_store_path, run_study
from articular.studies.registry import register_evaluator, registered_evaluators
from articular.studies.spec import StudySpec, load_study, parse_study
from articular.studies.store import StudyStore

__all__ = [
    "Design",
    "StudySpec",
    "StudyStore",
    "StudySummary",
    "default_store_path",
    "load_study",
    "make_design",
    "parse_study",
    "register_evaluator",
    "registered_evaluators",
    "run_study",
    "write_report",
]


def __getattr__(name: str):
    if name == "write_report":  # matplotlib only when reporting
        from articular.studies.report import write_report

        return write_report
    raise AttributeError(name)
