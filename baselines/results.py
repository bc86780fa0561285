"""Atomic writes, the one helper of every package: a temporary file in the same folder, flushed and fsynced, then
``os.replace`` (:func:`atomic_write`), so a killed run leaves either the previous file or the new one, never half of
one. Evaluations, training checkpoints, agents (:func:`replace_folder`: a whole folder), figures and benchmark
reports all write through it."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import shutil
import uuid
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import IO, Any

__all__ = ["atomic_write", "replace_folder", "write_csv", "write_figure", "write_json", "write_text"]


def atomic_write(path: str | Path, write: Callable[[IO[bytes]], None]) -> Path:
    """Calls ``write(f)`` on a temporary binary file beside ``path``, then renames it to ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # A unique name opened exclusively (like mkstemp, but with the umask's permissions, not 0600).
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(tmp, "xb") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    return path


def write_text(path: str | Path, text: str) -> Path:
    """A text file (UTF-8)."""
    data = text.encode()
    return atomic_write(path, lambda f: f.write(data))


def replace_folder(path: str | Path, fill: Callable[[Path], None]) -> Path:
    """Calls ``fill(tmp)`` on an empty temporary folder beside ``path`` (write its files with :func:`atomic_write`),
    then renames it to ``path``; a previous ``path`` is renamed aside first and removed after. A failure in ``fill``
    leaves ``path`` as it was; only a kill between the two renames leaves ``path`` missing (the previous folder is
    then ``.<name>.<hex>.old`` beside it)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tag = uuid.uuid4().hex
    tmp = path.with_name(f".{path.name}.{tag}.tmp")
    tmp.mkdir()
    try:
        fill(tmp)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = path.with_name(f".{path.name}.{tag}.old")
    if path.exists():
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)
    return path


def write_csv(path: str | Path, header: Sequence[str], rows: Iterable[Sequence[Any] | Mapping[str, Any]]) -> Path:
    """A CSV file of ``header`` and ``rows`` (sequences, or mappings keyed by the header); floats in full precision."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    for row in rows:
        writer.writerow([row.get(k, "") for k in header] if isinstance(row, Mapping) else row)
    data = buffer.getvalue().encode()
    return atomic_write(path, lambda f: f.write(data))


def write_json(path: str | Path, obj: Any) -> Path:
    """A JSON file (indented, keys in insertion order; non-JSON values as their ``str``)."""
    data = (json.dumps(obj, indent=2, default=str) + "\n").encode()
    return atomic_write(path, lambda f: f.write(data))


def write_figure(path: str | Path, fig: Any, dpi: int = 120) -> Path:
    """A matplotlib figure as PNG."""
    return atomic_write(path, lambda f: fig.savefig(f, format="png", dpi=dpi, bbox_inches="tight"))
