"""Exception types of rlc.

Every check that refuses bad input raises one of these *before* any simulation starts, so a caller can tell
a wrong shape from a non-Hurwitz surface from a trajectory that does not fit the chosen mode. A run that
diverges raises :class:`DivergenceError`, which carries the iterations computed before the divergence.
"""

from __future__ import annotations

from typing import Any


class RLCError(Exception):
    """Base class of every error rlc raises on purpose."""


class InvalidParameterError(RLCError, ValueError):
    """A parameter is out of its admissible range (negative mass, zero sampling period, ...)."""


class NonFiniteError(InvalidParameterError):
    """A parameter or an array contains NaN or infinity."""


class ShapeError(RLCError, ValueError):
    """An array does not have the shape the operation needs."""


class NotHurwitzError(InvalidParameterError):
    """Sliding-surface coefficients that do not form a Hurwitz polynomial (eqs. 5 and 23)."""


class SamplingError(InvalidParameterError):
    """The sampling period or the integrator sub-steps do not fit the task (e.g. T_f not a multiple of T_s)."""


class TrajectoryCategoryError(RLCError, ValueError):
    """The desired trajectory's category (paper §2.2) does not fit the chosen mode."""


class DivergenceError(RLCError, RuntimeError):
    """A run whose state or input became non-finite or exceeded its bound.

    Attributes
    ----------
    mode : str
        The run mode (``"reset"``, ``"align"`` or ``"repetitive"``).
    iteration : int
        Index of the iteration (or period) in which the divergence happened, counted from 0.
    time : float
        Time within that iteration at which it was detected, in seconds.
    result : Any
        The run result holding every iteration completed before the divergent one.
    """

    def __init__(self, message: str, *, mode: str, iteration: int, time: float, result: Any) -> None:
        super().__init__(message)
        self.mode = mode
        self.iteration = iteration
        self.time = time
        self.result = result


class SlowPathWarning(UserWarning):
    """A run falls back to the plain-Python loop because some user function is not compiled with Numba."""


class RecordError(RLCError, ValueError):
    """A saved result (``trials.h5``, ``metrics.csv``, ``summary.json``) that cannot be read: missing, truncated,
    not written by rlc, or inconsistent. ``str(error)`` names the file and what is wrong with it."""


class FiguresFailed(Exception):
    """Some figures could not be drawn; the others are in place and the results they are drawn from are complete
    (``rlc plot`` draws them again). Not an :class:`RLCError`: it is never the input's fault. ``failures``: one
    line per figure task, saying what could not be drawn and why."""

    def __init__(self, failures: list[str]) -> None:
        super().__init__("; ".join(failures))
        self.failures = list(failures)

    def __reduce__(self):  # raised in a figure worker, re-raised in the run: keep the list
        return (FiguresFailed, (self.failures,))

    @staticmethod
    def line(task: str, error: BaseException) -> str:
        """One entry of ``failures``: what could not be drawn (``task``) and why (the first line of ``error``)."""
        text = str(error).splitlines()[0] if str(error) else ""
        return f"{task}: {type(error).__name__}" + (f": {text}" if text else "")
