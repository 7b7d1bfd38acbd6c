"""Provenance of a run: what produced these numbers, from which files, with which engines.

Every pipeline stores :func:`provenance` under the ``"provenance"`` key of its
``summary.json``; the HTML report shows it. Inputs are identified by SHA-256 so that a
colleague can check she holds the same files.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import platform
import shutil
import subprocess
import sys
from collections.abc import Mapping, Sequence
from importlib import metadata
from pathlib import Path
from typing import Any


def file_sha256(path: str | Path, *, chunk: int = 1 << 20) -> str:
    """Hex SHA-256 of a file's bytes."""
    h = hashlib.sha256()
    with Path(path).open("rb") as fh:
        while block := fh.read(chunk):
            h.update(block)
    return h.hexdigest()


def _version(dist: str) -> str | None:
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def calculix_version(executable: str | None = None) -> str | None:
    """The version line CalculiX prints with ``-v`` (``None`` if it is not installed)."""
    exe = executable or shutil.which("ccx")
    if exe is None:
        return None
    try:
        out = subprocess.run([exe, "-v"], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        return None
    for line in (out.stdout + out.stderr).splitlines():
        if "version" in line.lower():
            return line.strip().rstrip(".")
    return None


def engine_versions(engines: Sequence[str]) -> dict[str, str | None]:
    """Versions of the peer engines a run used: ``"opensim"``, ``"calculix"``."""
    out: dict[str, str | None] = {}
    for e in engines:
        if e == "opensim":
            out[e] = _version("opensim")
        elif e == "calculix":
            out[e] = calculix_version()
        else:
            out[e] = _version(e)
    return out


def provenance(
    *,
    command: str,
    inputs: Mapping[str, str | Path | None] | None = None,
    parameters: Mapping[str, Any] | None = None,
    engines: Sequence[str] = (),
) -> dict[str, Any]:
    """A JSON-ready record of a run.

    Parameters
    ----------
    command
        The library verb or CLI command (``"articular gait"``).
    inputs
        ``{label: path}`` of the files read; each is recorded with its size and SHA-256
        (a missing path is recorded as such, not an error).
    parameters
        The options of the run (numbers, strings, lists).
    engines
        Peer engines used (``"opensim"``, ``"calculix"``).
    """
    files: dict[str, Any] = {}
    for label, p in (inputs or {}).items():
        if p is None:
            continue
        path = Path(p).expanduser()
        if path.is_file():
            files[label] = {"path": str(path.resolve()), "bytes": path.stat().st_size, "sha256": file_sha256(path)}
        else:
            files[label] = {"path": str(path), "bytes": None, "sha256": None}
    return {
        "command": command,
        "command_line": list(sys.argv),
        "created_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "articular_version": _version("articular") or "unknown",
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "libraries": {d: _version(d) for d in ("numpy", "scipy", "trimesh", "embreex", "vtk")},
        "engines": engine_versions(engines),
        "inputs": files,
        "parameters": dict(parameters or {}),
    }


__all__ = ["calculix_version", "engine_versions", "file_sha256", "provenance"]
