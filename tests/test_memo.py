"""Set-up results cached by value: values hit the cache, anything that can change is computed afresh."""

from __future__ import annotations

from dataclasses import dataclass, field

from rlc.memo import by_value


@dataclass(frozen=True)
class Frozen:
    gain: float
    items: tuple = ()


@dataclass(frozen=True)
class FrozenWithList:
    items: list = field(default_factory=list)


@dataclass
class Mutable:
    gain: float


def test_values_are_cached_and_what_can_change_is_not():
    calls = []

    @by_value(maxsize=8)
    def compute(thing, n):
        calls.append((thing, n))
        return getattr(thing, "gain", None), n

    assert compute(Frozen(2.0, (1, 2)), 3) == compute(Frozen(2.0, (1, 2)), 3) == (2.0, 3)
    assert len(calls) == 1  # equal values: one computation
    changing = Mutable(1.0)
    assert compute(changing, 3) == (1.0, 3)
    changing.gain = 5.0
    assert compute(changing, 3) == (5.0, 3)  # a cache keyed by the object would have said 1.0
    compute(FrozenWithList([1]), 3)
    compute(FrozenWithList([1]), 3)  # unhashable field: computed each time, no TypeError
    assert len(calls) == 5
