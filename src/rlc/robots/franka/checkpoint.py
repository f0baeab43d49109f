"""Checkpoints of a learning memory written by a child process, so the 1 kHz loop never waits for a disk.

The controller's memory lives in shared memory. At the end of each period the loop sends a few bytes (the
memory's identity record) down a pipe; the child copies the shared array and writes it atomically
(:func:`rlc.control.memory_file.write_memory`). Copying 5 MB in the loop takes 7–10 ms on a 2-core machine and a
writer thread would hold the interpreter lock while the loop waits in libfranka, which keeps it: a process has
neither cost. The copy is taken while the next period has started, so a checkpoint may carry the learning of that
period's first few samples as well (each entry is one or the other, never torn). A failed write (full disk) is
reported back and leaves the previous checkpoint.
"""

from __future__ import annotations

import multiprocessing
from multiprocessing import shared_memory
from multiprocessing.connection import Connection
from pathlib import Path

import numpy as np


def _worker(name: str, shape: tuple[int, ...], path: str, connection: Connection) -> None:  # pragma: no cover
    """The child: write a checkpoint per request until told to stop (None) or the parent goes away."""
    from rlc.control.memory_file import write_memory

    block = shared_memory.SharedMemory(name=name)   # (a spawned child shares the parent's resource tracker)
    memory = np.ndarray(shape, dtype=np.float64, buffer=block.buf)
    try:
        while True:
            try:
                record = connection.recv()
            except (EOFError, OSError):
                return
            if record is None:
                return
            try:
                write_memory(path, memory.copy(), record)
                connection.send(("ok", record["iteration"], ""))
            except Exception as error:  # noqa: BLE001 - reported to the parent, which decides
                connection.send(("failed", record["iteration"], f"{type(error).__name__}: {error}"))
    finally:
        del memory
        block.close()


class Checkpointer:
    """Shared memory for a controller's memory and a child process that writes it to ``path`` on request.

    Parameters
    ----------
    path : path
        The checkpoint file (an rlc memory file).
    shape : tuple of int
        The memory's shape.

    Attributes
    ----------
    buffer : ndarray
        The shared array: pass it as the controller's ``memory_buffer``.
    """

    def __init__(self, path: str | Path, shape: tuple[int, ...]) -> None:
        self.path = Path(path)
        self.shape = tuple(int(s) for s in shape)
        size = max(8, int(np.prod(self.shape)) * 8)
        self._block = shared_memory.SharedMemory(create=True, size=size)
        self.buffer = np.ndarray(self.shape, dtype=np.float64, buffer=self._block.buf)
        self.buffer[...] = 0.0
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_worker, args=(self._block.name, self.shape, str(self.path), child),
                                        daemon=True, name="rlc-checkpoint")
        self._process.start()
        child.close()
        self.written: list[int] = []
        self.failures: list[str] = []
        self._gone = False

    def _child_gone(self) -> None:
        """Record once that the child died: no checkpoints from now on (the owner saves at the end). Called from
        the 1 kHz loop, so it never waits for the child: ``is_alive()`` reaps it if it has exited."""
        self._gone = True
        code = "unknown" if self._process.is_alive() else self._process.exitcode
        self.failures.append(
            f"the checkpoint process ended (exit code {code}): no more checkpoints in this run. "
            "A script that runs a session must keep its top level under `if __name__ == \"__main__\":` (the "
            "checkpoint process imports the script)")

    def request(self, record: dict[str, object]) -> None:
        """Ask for a checkpoint of the buffer with identity ``record`` (returns at once)."""
        if self._gone:
            return
        try:
            self._connection.send(record)
        except OSError:        # BrokenPipeError: the child is gone
            self._child_gone()

    def poll(self, *, ending: bool = False) -> None:
        """Collect the answers that arrived (``written`` iterations, ``failures`` messages); ``ending``: the child
        was told to stop, so its end is no failure."""
        while not self._gone and not self._connection.closed:
            try:
                if not self._connection.poll():
                    return
                status, iteration, message = self._connection.recv()
            except (EOFError, OSError):
                if not ending:
                    self._child_gone()
                return
            if status == "ok":
                self.written.append(int(iteration))
            else:
                self.failures.append(f"checkpoint after period {iteration} failed: {message}")

    def close(self, *, timeout: float = 30.0) -> None:
        """Wait for the pending checkpoints and stop the child (again: nothing)."""
        if self._connection.closed:
            return
        if not self._gone:
            try:
                self._connection.send(None)
            except OSError:
                pass
        self._process.join(timeout)
        if self._process.is_alive():
            self._process.kill()
            self._process.join(5.0)
        self.poll(ending=True)
        self._connection.close()

    def release(self) -> None:
        """Free the shared memory (after the controller that used the buffer is done)."""
        del self.buffer
        try:
            self._block.close()
        except BufferError:  # a view of the buffer is still alive somewhere: the mapping goes with the process
            pass
        self._block.unlink()
