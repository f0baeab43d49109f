"""Atomic file writing: write to a temporary name in the same folder, flush, then rename.

An interrupted run never leaves a half-written file: readers see the old file or the new one. Files and
folders created here follow the process's umask (as ``open`` would), not the private mode of ``mkstemp``.
Writes that must not be cut by Ctrl-C run under :func:`deferred_interrupts`.
"""

from __future__ import annotations

import contextlib
import ctypes
import ctypes.util
import os
import signal
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path


def _umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """Mode of a new regular file under the current umask (``0o666 & ~umask``)."""
    return 0o666 & ~_umask()


def folder_mode() -> int:
    """Mode of a new folder under the current umask (``0o777 & ~umask``)."""
    return 0o777 & ~_umask()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, create_folder: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success rename it onto ``path``, else delete it.

    Use it for writers that need a file name (h5py, matplotlib): ``with atomic_path(p) as tmp: save(tmp)``.
    The file gets the mode the umask allows (``0o666 & ~umask``). The folder is created if missing, unless
    ``create_folder`` is False (then a missing folder is a ``FileNotFoundError``: for files written into a
    temporary folder that its owner may have removed, which must stay removed).
    """
    target = Path(path)
    if create_folder:
        target.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{target.name[:200]}.", suffix=".tmp", dir=target.parent)
    os.close(handle)
    temporary = Path(name)
    try:
        os.chmod(temporary, file_mode())
        yield temporary
        with open(temporary, "rb+") as stream:
            os.fsync(stream.fileno())
        os.replace(temporary, target)
    finally:
        if temporary.exists():
            temporary.unlink()


def write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (a full disk raises ``OSError`` naming the file)."""
    with atomic_path(path) as temporary:
        with open(temporary, "wb") as stream:
            stream.write(data)


def make_folder(path: str | os.PathLike[str]) -> Path:
    """Create ``path`` (and its parents) with the umask's mode; an existing folder is kept."""
    folder = Path(path)
    folder.mkdir(parents=True, exist_ok=True, mode=0o777)
    return folder


def temporary_folder(parent: str | os.PathLike[str], prefix: str) -> Path:
    """A new empty folder in ``parent`` named ``prefix`` plus a random suffix, with the umask's mode."""
    name = tempfile.mkdtemp(prefix=prefix, dir=parent)
    os.chmod(name, folder_mode())
    return Path(name)


_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


def _renameat2():
    """libc's ``renameat2`` or None (not Linux, or an old C library)."""
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        function = libc.renameat2
    except (OSError, AttributeError):
        return None
    function.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    function.restype = ctypes.c_int
    return function


_EXCHANGE = _renameat2()


def exchange(first: str | os.PathLike[str], second: str | os.PathLike[str]) -> None:
    """Swap two existing paths in one step (Linux ``renameat2(RENAME_EXCHANGE)``).

    Where the system cannot swap atomically, ``second`` is moved aside, ``first`` renamed onto it and the old
    ``second`` moved to ``first``: a crash in between leaves both under recognisable names, never a mix.
    """
    a, b = os.fsencode(os.fspath(first)), os.fsencode(os.fspath(second))
    if _EXCHANGE is not None and _EXCHANGE(_AT_FDCWD, a, _AT_FDCWD, b, _RENAME_EXCHANGE) == 0:
        return
    errno = ctypes.get_errno() if _EXCHANGE is not None else 0
    if errno not in (0, 22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: the file system cannot; else a real error
        raise OSError(errno, os.strerror(errno), os.fspath(second))
    aside = Path(os.fsdecode(b)).with_name(Path(os.fsdecode(b)).name + ".swap")
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)


@contextlib.contextmanager
def deferred_interrupts() -> Iterator[None]:
    """Hold Ctrl-C (SIGINT) while the block runs and raise ``KeyboardInterrupt`` after it, if one came.

    For writes that must complete once begun (a record and its rename). Outside the main thread it does
    nothing (signals are delivered to the main thread only).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda number, frame: received.append(number))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if received and previous not in (signal.SIG_IGN,):
        raise KeyboardInterrupt
