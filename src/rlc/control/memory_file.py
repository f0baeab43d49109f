"""A learning memory on disk with what it belongs to, refused on any difference.

A memory ``v`` (N, p) learned over ``iteration`` periods is only meaningful for the law, gains, partition, sampling
and task it was learned with. The file (an ``.npz``: ``memory`` and a JSON ``identity``) carries all of them; a
reader compares every identity entry but the iteration with its own and names the first that differs. The file is
written atomically (temporary name, fsync, rename): an interrupted write leaves the previous file.
"""

from __future__ import annotations

import dataclasses
import json
import math
import zipfile
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from rlc.atomic import atomic_path
from rlc.errors import RLCError

FORMAT = 1
"""Version of the file layout."""

COMPARED = ("format", "rlc_version", "law", "gains", "partition", "shape", "n_samples", "sample_period", "task")
"""Identity entries that must match for a memory to load (the ``iteration`` is carried, not compared)."""


class MemoryFileError(RLCError, ValueError):
    """A memory file that is unreadable, malformed, or learned for something else."""


def rlc_version() -> str:
    """The installed rlc version (``unknown`` when running from an uninstalled tree)."""
    try:
        return version("rlc")
    except PackageNotFoundError:  # pragma: no cover - rlc is installed in every supported set-up
        return "unknown"


def _plain(value: object) -> object:
    """``value`` with tuples as lists and floats that JSON can hold (inf/nan as strings)."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (float, np.floating)):
        value = float(value)
        return value if math.isfinite(value) else repr(value)
    if isinstance(value, np.integer):
        return int(value)
    return value


def gains_of(spec: object) -> dict[str, object]:
    """The parameters of a law as plain JSON values (its dataclass fields)."""
    if dataclasses.is_dataclass(spec):
        return _plain(dataclasses.asdict(spec))  # type: ignore[return-value]
    return {"repr": repr(spec)}


def identity(*, law: str, gains: dict[str, object], partition: str, shape: tuple[int, ...], n_samples: int,
             sample_period: float, task: str, iteration: int) -> dict[str, object]:
    """The identity record of a memory (see :data:`COMPARED`)."""
    return {"format": FORMAT, "rlc_version": rlc_version(), "law": law, "gains": gains, "partition": partition,
            "shape": [int(s) for s in shape], "n_samples": int(n_samples), "sample_period": float(sample_period),
            "task": task, "iteration": int(iteration)}


def write_memory(path: str | Path, memory: np.ndarray, record: dict[str, object]) -> None:
    """Write ``memory`` and its identity to ``path`` atomically; refuses a non-finite memory."""
    memory = np.asarray(memory, dtype=float)
    if not np.all(np.isfinite(memory)):
        raise MemoryFileError(f"{path}: refusing to save a memory with non-finite entries")
    if list(memory.shape) != record["shape"]:
        raise MemoryFileError(f"{path}: memory of shape {memory.shape} does not match its identity "
                              f"{record['shape']}")
    with atomic_path(path) as temporary, open(temporary, "wb") as stream:
        np.savez(stream, memory=memory, identity=np.array(json.dumps(record)))


def read_memory(path: str | Path) -> tuple[np.ndarray, dict[str, object]]:
    """The memory (N, p) and identity saved in ``path``, checked for layout, shape and finiteness."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as saved:
            if set(saved.files) != {"memory", "identity"}:
                raise MemoryFileError(f"{path}: not an rlc memory file (entries {sorted(saved.files)})")
            record = json.loads(str(saved["identity"]))
            memory = np.array(saved["memory"], dtype=float)
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as error:
        raise MemoryFileError(f"{path}: cannot read the memory file ({error})") from error
    if not isinstance(record, dict) or any(key not in record for key in (*COMPARED, "iteration")):
        raise MemoryFileError(f"{path}: the identity record is incomplete (needs {', '.join(COMPARED)}, iteration)")
    if memory.ndim != 2 or list(memory.shape) != record["shape"]:
        raise MemoryFileError(f"{path}: the memory has shape {memory.shape}, its identity says {record['shape']}")
    if not np.all(np.isfinite(memory)):
        raise MemoryFileError(f"{path}: the memory has non-finite entries")
    if not isinstance(record["iteration"], int) or record["iteration"] < 0:
        raise MemoryFileError(f"{path}: iteration must be a non-negative integer, got {record['iteration']!r}")
    return memory, record


def check_identity(path: str | Path, saved: dict[str, object], mine: dict[str, object]) -> None:
    """Raise :class:`MemoryFileError` naming the first compared entry in which ``saved`` differs from ``mine``."""
    for key in COMPARED:
        if saved[key] != mine[key]:
            if key == "gains" and isinstance(saved[key], dict) and isinstance(mine[key], dict):
                names = sorted(set(saved[key]) | set(mine[key]))  # type: ignore[arg-type]
                differing = [n for n in names if saved[key].get(n) != mine[key].get(n)]  # type: ignore[union-attr]
                detail = ", ".join(f"{n} = {saved[key].get(n)!r} (here {mine[key].get(n)!r})"  # type: ignore
                                   for n in differing)
                raise MemoryFileError(f"{path}: the memory was learned with other gains: {detail}")
            raise MemoryFileError(f"{path}: the saved memory's {key} is {saved[key]!r}, here it is {mine[key]!r}")
