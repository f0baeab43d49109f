"""Results cached by the values of their arguments: set-up work done once per (trajectory, sampling), law, ...

:func:`by_value` caches a function's result for arguments that are values — numbers, strings, tuples of values
and frozen dataclasses whose fields hash — and calls it afresh for anything else (an object that can change
after it was seen, a dataclass holding a list): a cache keyed by such an object could hand back a result of
what it was before. Callers must treat a cached result as read-only (the kernels only read parameters).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable
from typing import TypeVar

Result = TypeVar("Result")


def _is_value(argument: object) -> bool:
    if argument is None or isinstance(argument, (bool, int, float, str, bytes)):
        return True
    if isinstance(argument, tuple):
        return all(_is_value(item) for item in argument)
    params = getattr(type(argument), "__dataclass_params__", None)
    return dataclasses.is_dataclass(argument) and params is not None and params.frozen


def by_value(maxsize: int) -> Callable[[Callable[..., Result]], Callable[..., Result]]:
    """Decorator: cache up to ``maxsize`` results of a function of positional arguments, for value arguments."""

    def decorate(function: Callable[..., Result]) -> Callable[..., Result]:
        cached = functools.lru_cache(maxsize=maxsize)(function)

        @functools.wraps(function)
        def call(*arguments: object) -> Result:
            if all(_is_value(argument) for argument in arguments):
                try:
                    hash(arguments)
                except TypeError:  # a frozen dataclass with an unhashable field
                    return function(*arguments)
                return cached(*arguments)
            return function(*arguments)

        call.cache_clear = cached.cache_clear  # type: ignore[attr-defined]
        return call

    return decorate
