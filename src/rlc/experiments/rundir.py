"""An output folder as a transaction: one writer at a time, each case renamed into place when complete.

A run writes into its output folder ``DIR`` as follows:

* ``DIR.lock`` (a hidden sibling, ``.<name>.lock``) is locked (``flock``) for the whole run and names the
  holder's PID: a second run into the same folder is refused while the first one lives; a killed run's lock
  is released by the system.
* A new or empty ``DIR`` is written in place. A ``DIR`` that holds a run is refused unless the run resumes it
  (``--resume DIR``) or replaces it (``--overwrite``): then the new run is written into a hidden sibling
  staging folder that is swapped with ``DIR`` in one rename only once the run is complete, so ``DIR`` holds the
  old run until the new one is whole. An interrupted replacement is kept as ``<DIR>.interrupted``.
* Each case is written into a temporary folder ``.<case>.partial-*`` inside the run folder and renamed (or
  swapped) onto ``<case>`` when complete; figures likewise as one folder; ``summary.json`` is written last.

So a crash, ``kill -9``, full disk or Ctrl-C at any moment leaves, per case, either its previous complete
record or its new complete record, never a mix.
"""

from __future__ import annotations

import errno
import fcntl
import os
import shutil
from collections.abc import Callable
from pathlib import Path

from rlc.atomic import deferred_interrupts, exchange, make_folder, temporary_folder
from rlc.errors import RecordError

NAME_MAX = 255
RUN_FILES = {"config.toml", "summary.json", "report.md", "comparison.csv", "comparison.json"}
"""Files an rlc run folder holds besides its case folders and ``figures/``."""


class FolderRefused(RecordError):
    """An output folder that cannot take this run (it holds another run, is locked, or is not a folder)."""


def check_output_path(path: Path, option: str = "--out") -> Path:
    """``path`` made absolute, refused (:class:`FolderRefused`) if it cannot be a folder: a component is longer
    than the system allows, an existing component is a regular file, or it names the root."""
    absolute = Path(os.path.abspath(path))
    parts = absolute.parts[1:]
    for index, part in enumerate(parts):
        limit = NAME_MAX - 40 if index == len(parts) - 1 else NAME_MAX
        if len(os.fsencode(part)) > limit:
            raise FolderRefused(f"{option} {path}: the name {part[:40]!r}... is {len(os.fsencode(part))} bytes; "
                                f"names are limited to {NAME_MAX} bytes (the output folder's to {NAME_MAX - 40}: "
                                "rlc adds a suffix to it)")
    if absolute == Path(absolute.anchor):
        raise FolderRefused(f"{option} {path}: the root folder cannot be an output folder")
    probe = absolute
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise FolderRefused(f"{option} {path}: {probe} is a file, not a folder")
    return absolute


def is_run_folder(path: Path) -> bool:
    """True if ``path`` holds an rlc run (its ``config.toml``) and nothing but what a run writes."""
    return (path / "config.toml").is_file() and not foreign_entries(path)


def foreign_entries(path: Path) -> list[str]:
    """Entries of ``path`` that an rlc run does not write."""
    foreign = []
    for entry in path.iterdir():
        name = entry.name
        if name in RUN_FILES or name == "figures" or name.startswith("."):
            continue
        if entry.is_dir() and ((entry / "trials.h5").exists() or (entry / "metrics.csv").exists()):
            continue
        foreign.append(name)
    return sorted(foreign)


class RunLock:
    """An exclusive ``flock`` on ``.<name>.lock`` beside a folder; the file names the holder's PID."""

    def __init__(self, folder: Path) -> None:
        self.path = folder.with_name(f".{folder.name}.lock")
        self._handle: int | None = None

    def acquire(self) -> None:
        """Lock, or raise :class:`FolderRefused` naming the PID that holds the lock."""
        make_folder(self.path.parent)
        while True:
            handle = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666)
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as error:
                os.close(handle)
                if error.errno not in (errno.EAGAIN, errno.EACCES):
                    raise
                raise FolderRefused(f"{self.path.parent / self.path.name[1:-5]}: another rlc run "
                                    f"({self._holder()}) is writing this folder; wait for it or choose "
                                    "another --out") from None
            if _same_file(handle, self.path):  # not unlinked by a previous holder meanwhile
                break
            os.close(handle)
        os.ftruncate(handle, 0)
        os.write(handle, f"{os.getpid()}\n".encode())
        self._handle = handle

    def _holder(self) -> str:
        try:
            pid = self.path.read_text(encoding="utf-8").strip()
        except OSError:
            pid = ""
        return f"PID {pid}" if pid.isdigit() else "PID unknown"

    def release(self) -> None:
        if self._handle is None:
            return
        try:
            self.path.unlink()
        except OSError:
            pass
        os.close(self._handle)
        self._handle = None


def _same_file(handle: int, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(handle), os.stat(path))
    except FileNotFoundError:
        return False


class RunFolder:
    """The output folder of one run (see the module docstring).

    Parameters
    ----------
    path : Path
        ``DIR``.
    replace : bool
        ``--overwrite``: write into a staging folder, swapped with ``DIR`` by :meth:`commit`.
    in_place : bool
        ``--resume DIR`` into ``DIR``: update the cases of the run ``DIR`` holds.
    """

    def __init__(self, path: Path, *, replace: bool = False, in_place: bool = False) -> None:
        self.path = check_output_path(path)
        self.replace = False
        self.in_place = in_place
        self._wants_replace = replace
        self.lock = RunLock(self.path)
        self.work = self.path

    def open(self) -> None:
        """Lock, check what ``DIR`` holds against the options, and prepare where the run writes."""
        self.lock.acquire()
        try:
            self._prepare()
        except BaseException:
            self.lock.release()
            raise

    def _prepare(self) -> None:
        path = self.path
        for stale in path.parent.glob(f".{path.name}.staging-*"):
            shutil.rmtree(stale, ignore_errors=True)
        if path.exists() and not path.is_dir():
            raise FolderRefused(f"--out {path}: is a file, not a folder")
        holds = path.is_dir() and any(path.iterdir())
        if holds:
            foreign = foreign_entries(path)
            if foreign or not (path / "config.toml").is_file():
                raise FolderRefused(f"--out {path}: the folder is not empty and holds no rlc run "
                                    f"(it has {', '.join((foreign or sorted(p.name for p in path.iterdir()))[:5])}); "
                                    "choose another --out")
            for stale in path.glob(".*.partial-*"):
                shutil.rmtree(stale, ignore_errors=True)
        if self.in_place:
            return
        if holds and not self._wants_replace:
            raise FolderRefused(f"--out {path}: holds another run ({describe(path)}); pass --overwrite to replace "
                                f"it once this run is complete, or --resume {path} to continue it")
        if holds:
            self.replace = True
            self.work = temporary_folder(path.parent, f".{path.name}.staging-")
        else:
            make_folder(path)

    def write_case(self, name: str, writer: Callable[[Path], None]) -> Path:
        """Write case ``name`` with ``writer(folder)`` into a temporary folder, then rename it into place."""
        return self.write_folder(name, writer)

    def write_folder(self, name: str, writer: Callable[[Path], None]) -> Path:
        """Build the folder ``name`` of the run with ``writer(staging)`` and put it in place in one rename
        (a swap if it exists); Ctrl-C is held until it is in place, a failure leaves the old folder."""
        staging = stage_folder(self.work, name)
        try:
            with deferred_interrupts():
                writer(staging)
                publish_folder(staging, self.work / name)
        finally:
            if staging.exists():
                shutil.rmtree(staging, ignore_errors=True)
        return self.work / name

    def commit(self) -> None:
        """Put a replacing run in place of ``DIR`` (one swap); nothing to do for a run written in place."""
        if not self.replace:
            return
        with deferred_interrupts():
            exchange(self.work, self.path)
            shutil.rmtree(self.work, ignore_errors=True)
        self.work = self.path
        self.replace = False

    def abandon(self) -> Path | None:
        """An interrupted replacing run: keep what it wrote as ``<DIR>.interrupted`` (returned); ``DIR`` stays."""
        if not self.replace:
            return None
        kept = self.path.with_name(self.path.name + ".interrupted")
        with deferred_interrupts():
            if kept.exists():
                shutil.rmtree(kept)
            os.rename(self.work, kept)
        self.work = kept
        return kept

    def discard(self) -> None:
        """A replacing run that failed: delete its staging folder; ``DIR`` stays as it was."""
        if self.replace and self.work.exists():
            shutil.rmtree(self.work, ignore_errors=True)

    def close(self) -> None:
        self.lock.release()

    def __enter__(self) -> "RunFolder":
        self.open()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def stage_folder(parent: Path, name: str) -> Path:
    """A new temporary folder ``.<name>.partial-*`` in ``parent`` to build folder ``name`` in."""
    return temporary_folder(parent, f".{name[:100]}.partial-")


def publish_folder(staging: Path, target: Path) -> None:
    """Put a built folder in place of ``target`` in one rename (a swap, then the old one deleted, if it exists)."""
    _sync_folder(staging)
    if target.exists():
        exchange(staging, target)
        shutil.rmtree(staging, ignore_errors=True)
    else:
        os.rename(staging, target)


def _sync_folder(folder: Path) -> None:
    """fsync a folder's entries (so that a rename after it publishes complete files)."""
    try:
        handle = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(handle)
    except OSError:
        pass
    finally:
        os.close(handle)


def describe(path: Path) -> str:
    """What the run in ``path`` is, in a few words: ``complete, 6 cases`` or ``interrupted: no summary.json``."""
    from rlc.experiments.summary import read_summary

    try:
        summary = read_summary(path)
    except RecordError:
        return "its summary.json is unreadable"
    if summary is None:
        return "an unfinished run: no summary.json"
    return f"{summary['status']}, {len(summary['cases'])} case(s), ended {summary.get('end_utc', '?')}"
