"""Which iterations keep their sampled signals (the metrics of every iteration are always kept).

* :class:`KeepEvery` — every k-th iteration, and always the first and the last (k = 0: none);
* :class:`KeepLogSpaced` — the first, the last and ``count`` iterations spaced logarithmically between: the
  fast early changes and the slow late ones, in bounded memory;
* :data:`KEEP_NONE` — none.
"""

from __future__ import annotations

import abc
import functools
from dataclasses import dataclass

import numpy as np

from rlc.errors import InvalidParameterError


class KeepPolicy(abc.ABC):
    """Decides, per iteration of a run, whether its signals are kept."""

    @abc.abstractmethod
    def keeps(self, index: int, total: int) -> bool:
        """Whether iteration ``index`` of ``total`` is kept: both count the whole history, so for a run resumed at
        iteration F for n more, ``index`` runs from F to F + n − 1 and ``total`` is F + n."""


@dataclass(frozen=True)
class KeepEvery(KeepPolicy):
    """Every ``every``-th iteration plus the first and the last; ``every = 0`` keeps none."""

    every: int = 1

    def __post_init__(self) -> None:
        if isinstance(self.every, bool) or not isinstance(self.every, (int, np.integer)) or self.every < 0:
            raise InvalidParameterError(f"keep every must be an integer >= 0, got {self.every!r}")

    def keeps(self, index: int, total: int) -> bool:
        if self.every == 0:
            return False
        return index == 0 or index == total - 1 or index % self.every == 0


@dataclass(frozen=True)
class KeepLogSpaced(KeepPolicy):
    """The first and the last iteration and ``count`` more, log-spaced in between (1, 2, 4, 9, 20, ...)."""

    count: int = 8

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, (int, np.integer)) or self.count < 0:
            raise InvalidParameterError(f"keep count must be an integer >= 0, got {self.count!r}")

    def chosen(self, total: int) -> frozenset[int]:
        """The kept indices of a run of ``total`` iterations."""
        return _log_spaced(self.count, total)

    def keeps(self, index: int, total: int) -> bool:
        return index in _log_spaced(self.count, total)


@functools.lru_cache(maxsize=64)
def _log_spaced(count: int, total: int) -> frozenset[int]:
    if total <= 0:
        return frozenset()
    spaced = np.round(np.geomspace(1, max(total - 1, 1), count + 2)).astype(int) if total > 1 else []
    return frozenset({0, total - 1, *(int(i) for i in spaced if 0 < i < total)})


KEEP_NONE = KeepEvery(0)
KEEP_ALL = KeepEvery(1)
