"""The paper's three run modes as objects: where a trial starts and which clock it sees (Theorems 1–6).

All modes share one learning memory indexed by the sample within the period; they differ only in what happens
at a period boundary:

* :class:`Reset` — iterative with resetting (Theorem 1): every trial starts at ``x̄_d(0)`` plus an optional
  initial-state error (imperfect resetting); needs a category I trajectory;
* :class:`Align` — iterative with alignment (Theorem 2): trial ``i + 1`` starts where trial ``i`` ended,
  ``x̄_{i+1}(0) = x̄_i(T_f)``, and the task clock restarts at 0; needs category II;
* :class:`Repetitive` — one continuous run (Theorem 3, eq. 20): the clock runs on over the periods and the
  plant sees absolute time; needs category III.
"""

from __future__ import annotations

import abc
from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from rlc.errors import InvalidParameterError, ShapeError
from rlc.validation import finite_array

InitialError = np.ndarray | Callable[[int], np.ndarray] | None
"""An initial-state error: one array (m n,) for every trial, or a function of the iteration index returning
(m n,)."""


def _error_source(value: InitialError, nx: int) -> Callable[[int], np.ndarray]:
    """Normalise an :data:`InitialError` to a function of the iteration index, checked against ``nx``."""
    if value is None:
        zero = np.zeros(nx)
        return lambda i: zero
    if callable(value):
        return lambda i: finite_array(f"initial_state_error of iteration {i}", value(i), shape=(nx,))
    errors = finite_array("initial_state_error", value)
    if errors.shape != (nx,):
        raise ShapeError(f"initial_state_error must have shape ({nx},), got {errors.shape}")
    return lambda i: errors


@dataclass(frozen=True, eq=False)
class Mode(abc.ABC):
    """A run mode.

    Attributes
    ----------
    initial_error : ndarray or callable, optional
        Added to ``x̄_d(0)`` at the start of every trial (reset) or of the first one (align, repetitive).
    name : str
        ``"reset"``, ``"align"`` or ``"repetitive"``.
    category : int
        The trajectory category the mode needs (paper §2.2).
    continuing : bool
        Whether a period carries the state (and the sensor's and actuator's memories) over from the last one.
    """

    initial_error: InitialError = None
    name: ClassVar[str]
    category: ClassVar[int]
    continuing: ClassVar[bool]

    def errors(self, nx: int) -> Callable[[int], np.ndarray]:
        """The initial-state error as a function of the iteration, checked to have ``nx`` entries."""
        return _error_source(self.initial_error, nx)

    def clock(self, iteration: int, period: float) -> float:
        """Absolute time at the start of ``iteration``, s."""
        return 0.0

    def start(self, iteration: int, *, desired: np.ndarray, previous_end: np.ndarray | None,
              errors: Callable[[int], np.ndarray]) -> np.ndarray:
        """State at the start of ``iteration``: ``x̄_d(0) + error`` on a reset (or with no previous trial), else
        the previous trial's end."""
        if not self.continuing or previous_end is None:
            return desired + errors(iteration)
        return previous_end


class Reset(Mode):
    """Iterative mode with resetting (Theorem 1)."""

    name = "reset"
    category = 1
    continuing = False


class Align(Mode):
    """Iterative mode with alignment: each trial starts where the last ended (Theorem 2)."""

    name = "align"
    category = 2
    continuing = True


class Repetitive(Mode):
    """Repetitive mode: one continuous run over periods, on an absolute clock (Theorem 3)."""

    name = "repetitive"
    category = 3
    continuing = True

    def clock(self, iteration: int, period: float) -> float:
        return iteration * period


MODES: dict[str, type[Mode]] = {"reset": Reset, "align": Align, "repetitive": Repetitive}
"""Mode classes by name."""


def as_mode(mode: str | Mode) -> Mode:
    """A :class:`Mode` from itself or its name."""
    if isinstance(mode, Mode):
        return mode
    if mode not in MODES:
        raise InvalidParameterError(f"unknown mode {mode!r}; choose one of {sorted(MODES)}")
    return MODES[mode]()
