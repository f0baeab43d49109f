"""The ``rlc`` command's start-up without garbage-collector passes over what it imports.

Importing Numba, pydantic and NumPy and Numba's first use create some 10⁶ objects that live as long as the
process. With the collector on, Python scans them again and again while they are created: in a warm
``rlc run`` of the paper experiment, 0.12–0.2 s of collections before the first case simulates (three full
collections of ~40 ms among them). The command's entry point holds the collector (:func:`hold_collection`);
each long command releases it once its modules are imported and Numba is up (:func:`release_collection`),
moving everything that exists then to the collector's permanent generation (``gc.freeze``), so later
collections scan only the objects of the work itself — shorter pauses in a long run or a robot's loop too. The
price: the start-up's own garbage (for the paper experiment some 1,700 objects, ~0.4 MB) is frozen with the rest
and kept for the life of the process; collecting it first would cost the 50 ms this saves.

A process that did not start through the entry point (a test, a notebook) is never touched. The module also
notes when the command started (:func:`command_started`), so that ``rlc run`` can say how long the whole command
took, its imports included.
"""

from __future__ import annotations

import gc
import time

_IMPORTED = time.perf_counter()
_HELD = {"by_entry_point": False, "command_started": None}


def hold_collection() -> None:
    """Stop garbage collection for the start-up (the command's entry point calls this first)."""
    _HELD["command_started"] = _IMPORTED  # the entry point imported this module before anything else of rlc
    if gc.isenabled():
        gc.disable()
        _HELD["by_entry_point"] = True


def release_collection() -> None:
    """The start-up is over: freeze what exists and collect again (nothing if :func:`hold_collection` did not
    stop the collector)."""
    if _HELD["by_entry_point"]:
        _HELD["by_entry_point"] = False
        gc.freeze()
        gc.enable()


def command_started() -> float | None:
    """``time.perf_counter()`` when the ``rlc`` command's process began importing rlc; None in a process that did
    not start through the entry point (a test invoking the CLI, a notebook)."""
    return _HELD["command_started"]
