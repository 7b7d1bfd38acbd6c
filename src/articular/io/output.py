"""Output folders: checked before anything is computed, so a bad ``--out`` costs nothing."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from articular.errors import InputError


def check_output_dir(path: str | Path, *, what: str = "--out") -> Path:
    """Prove ``path`` can be a results folder without creating it; return it absolute.

    The folder itself, or its nearest existing ancestor, must be a folder that accepts a new
    file (tested by creating and removing one: ``os.access`` says yes to root on a read-only
    file system). Nothing is left behind, so bad input elsewhere still leaves no trace.

    Raises
    ------
    InputError
        ``path`` or one of its ancestors is a file, or the folder that would hold it is not
        writable.
    """
    p = Path(path).expanduser().absolute()
    existing = p
    try:
        while not existing.exists():
            existing = existing.parent
    except OSError as exc:  # an ancestor that cannot be searched
        raise InputError(f"{what} {p}: cannot be checked ({exc.strerror or exc}); choose a folder you can "
                         "reach") from None
    if not existing.is_dir():
        where = "is a file" if existing == p else f"lies under {existing}, which is a file"
        raise InputError(f"{what} {p}: {where}, not a folder; give a folder for the results "
                         "(it is created if missing)")
    _probe(existing, p, what)
    return p


def _probe(folder: Path, asked: Path, what: str) -> None:
    if not folder.stat().st_mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH):
        # root may write anyway; a folder marked read-only (shared input data) is respected
        raise InputError(f"{what} {asked}: {folder} is marked read-only (no write permission bits); choose "
                         "another folder — input data folders are often read-only on purpose")
    try:
        fd, probe = tempfile.mkstemp(prefix=".articular-write-test-", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise InputError(f"{what} {asked}: {folder} is not writable ({exc.strerror or exc}); choose a writable "
                         "folder (input data folders are often read-only)") from None


def prepare_output_dir(path: str | Path, *, what: str = "--out") -> Path:
    """Create ``path`` if needed and prove it writable; return it as an absolute path.

    Writability is tested by creating (and removing) a file there: ``os.access`` says yes to
    root on a read-only folder, so it is not asked.

    Parameters
    ----------
    path
        The output folder.
    what
        How the user gave it (``"--out"``, ``"out_dir"``), for the message.

    Raises
    ------
    InputError
        ``path`` is an existing file, cannot be created, or cannot be written to.
    """
    p = check_output_dir(path, what=what)  # probes p itself when it exists
    if p.is_dir():
        return p
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{what} {p}: cannot create the folder ({exc.strerror or exc}); choose a writable "
                         "location") from None
    _probe(p, p, what)  # a new folder can inherit no write permission (umask, ACLs)
    return p


__all__ = ["check_output_dir", "prepare_output_dir"]
