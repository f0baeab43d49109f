"""The keys of a ``[sweep]`` table (see :mod:`rlc.experiments.sweepconfig`) as pydantic models: the table and the
distributions of its random keys, with descriptions. Kept apart so that ``rlc config schema`` lists them without
importing NumPy or the compiled kernels.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

if TYPE_CHECKING:
    import numpy

Scalar = Union[bool, int, float, str]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _Distribution(_Strict):
    also: tuple[str, ...] = Field((), description="further key paths set to the same draw")


class _Interval(_Distribution):
    """A distribution on ``[low, high)``."""

    low: float = Field(allow_inf_nan=False, description="lower end of the interval, in the key's unit")
    high: float = Field(allow_inf_nan=False, description="upper end of the interval (> low)")

    @model_validator(mode="after")
    def _ordered(self) -> "_Interval":
        if not self.low < self.high:
            raise ValueError(f"needs low < high, got low = {self.low:g}, high = {self.high:g}")
        return self


class Uniform(_Interval):
    """Uniform on ``[low, high)``."""

    distribution: Literal["uniform"] = Field(description="selects this distribution")

    def draw(self, rng: numpy.random.Generator) -> float:
        return float(rng.uniform(self.low, self.high))


class Normal(_Distribution):
    """Gaussian with ``mean`` and standard deviation ``std``."""

    distribution: Literal["normal"] = Field(description="selects this distribution")
    mean: float = Field(allow_inf_nan=False, description="mean, in the key's unit")
    std: float = Field(gt=0.0, allow_inf_nan=False, description="standard deviation (> 0)")

    def draw(self, rng: numpy.random.Generator) -> float:
        return float(rng.normal(self.mean, self.std))


class LogUniform(_Interval):
    """``exp`` of a uniform draw on ``[log low, log high)``: every decade equally likely."""

    distribution: Literal["log-uniform"] = Field(description="selects this distribution")
    low: float = Field(gt=0.0, allow_inf_nan=False, description="lower end (> 0)")
    high: float = Field(gt=0.0, allow_inf_nan=False, description="upper end (> low)")

    def draw(self, rng: numpy.random.Generator) -> float:
        return float(math.exp(rng.uniform(math.log(self.low), math.log(self.high))))


class Choice(_Distribution):
    """One of ``values``, each equally likely."""

    distribution: Literal["choice"] = Field(description="selects this distribution")
    values: list[Scalar] = Field(min_length=1, description="the values, all numbers, all strings or all booleans")

    @model_validator(mode="after")
    def _one_type(self) -> "Choice":
        check_values(self.values)
        return self

    def draw(self, rng: numpy.random.Generator) -> Scalar:
        return self.values[int(rng.integers(len(self.values)))]


Distribution = Annotated[Union[Uniform, Normal, LogUniform, Choice], Field(discriminator="distribution")]
DISTRIBUTIONS = ("uniform", "normal", "log-uniform", "choice")


class SweepSection(_Strict):
    """The ``[sweep]`` table, its ``grid`` and ``random`` flattened to key paths."""

    grid: dict[str, list[Scalar]] = Field(default_factory=dict, description=(
        "key path → list of values (`controller.beta_ff = [1, 2, 5]`): every combination is a point"))
    random: dict[str, Distribution] = Field(default_factory=dict, description=(
        "key path → `{ distribution = \"uniform\" | \"normal\" | \"log-uniform\" | \"choice\", ... }`, "
        "see the distributions below"))
    samples: int | None = Field(None, ge=1, le=10_000_000, description="random draws per grid point (needed with "
                                                                       "`random`)")
    seed: int = Field(0, ge=0, description="seeds the draws: draw k comes from its own generator (seed, k)")
    keep: Literal["summary", "metrics", "all"] = Field("summary", description=(
        "what each point keeps besides its row: nothing, `points/<id>/metrics.csv`, or also its `trials.h5`"))
    case: str | None = Field(None, description="the case to sweep (needed when the experiment has several)")


def check_values(values: list[Scalar]) -> None:
    """Values of one kind (numbers, strings or booleans), numbers finite; ValueError otherwise."""
    kinds = {"number" if isinstance(v, (int, float)) and not isinstance(v, bool) else type(v).__name__
             for v in values}
    if len(kinds) > 1:
        raise ValueError(f"values must all be numbers, all strings or all booleans, got {values}")
    if any(isinstance(v, float) and not math.isfinite(v) for v in values):
        raise ValueError(f"values must be finite, got {values}")
