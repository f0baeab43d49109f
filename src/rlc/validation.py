"""Small input checks shared by every module: finite numbers, positive numbers, array shapes."""

from __future__ import annotations

import math

import numpy as np

from rlc.errors import InvalidParameterError, NonFiniteError, ShapeError


def finite_scalar(name: str, value: float) -> float:
    """Return ``value`` as a float, or raise :class:`NonFiniteError` if it is NaN or infinite."""
    try:
        number = float(value)
    except (TypeError, ValueError) as exc:
        raise InvalidParameterError(f"{name} must be a number, got {value!r}") from exc
    if not math.isfinite(number):
        raise NonFiniteError(f"{name} must be finite, got {number}")
    return number


def positive_scalar(name: str, value: float) -> float:
    """Return ``value`` as a float if finite and strictly positive, else raise."""
    number = finite_scalar(name, value)
    if number <= 0.0:
        raise InvalidParameterError(f"{name} must be > 0, got {number}")
    return number


def nonnegative_scalar(name: str, value: float) -> float:
    """Return ``value`` as a float if finite and >= 0, else raise."""
    number = finite_scalar(name, value)
    if number < 0.0:
        raise InvalidParameterError(f"{name} must be >= 0, got {number}")
    return number


def finite_array(name: str, value: object, *, shape: tuple[int | None, ...] | None = None) -> np.ndarray:
    """Return ``value`` as a float64 array, checking finiteness and (optionally) its shape.

    Parameters
    ----------
    name : str
        Name used in error messages.
    value : array_like
        The array to check.
    shape : tuple of int or None, optional
        Expected shape; ``None`` entries accept any length along that axis.
    """
    array = np.array(value, dtype=np.float64)
    if shape is not None:
        if array.ndim != len(shape) or any(
            expected is not None and actual != expected for actual, expected in zip(array.shape, shape)
        ):
            wanted = "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
            raise ShapeError(f"{name} must have shape {wanted}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} contains NaN or infinite values")
    return array
