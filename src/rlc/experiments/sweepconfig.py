"""The ``[sweep]`` section of an experiment config: the points of a parameter sweep or a Monte Carlo study.

A sweep config is an experiment config (one case, or ``sweep.case`` naming the one to sweep) with a ``[sweep]``
table:

* ``grid`` — key path → list of values; every combination is a point (``controller.beta_ff = [1, 2, 5]``);
* ``random`` — key path → distribution: ``{ distribution = "uniform", low, high }``, ``"normal"`` (``mean``,
  ``std``), ``"log-uniform"`` (``low``, ``high`` > 0) or ``"choice"`` (``values``); ``also`` lists further key
  paths that take the same draw (the Coulomb and static friction levels scaled together, say);
* ``samples`` — the random draws per grid point (needed with ``random``); ``seed`` seeds them: draw k comes from
  its own generator ``(seed, k)``, the same in every grid cell, so more samples extend a study without changing
  the first ones;
* ``keep`` — what each point keeps besides its row of the table: ``"summary"`` (nothing), ``"metrics"``
  (``points/<id>/metrics.csv``) or ``"all"`` (also ``points/<id>/trials.h5``, signals kept per ``run.keep_every``).

Key paths are those of a case (``plant.true_scale.m2``, ``run.sample_period_s``); a point's values override the
case's own. Every point is validated and built before anything runs, and an error names the key under
``sweep``. A point's id is a digest of its values, so ``--resume`` of a grown study runs only the new points.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from rlc.experiments.build import build_case
from rlc.experiments.schema import (CaseConfig, ConfigError, ExperimentConfig, _suggest, apply_overrides, as_typed,
                                   base_overrides, check_case_names, read_toml, resolve, set_key)
from rlc.experiments.sweepschema import (DISTRIBUTIONS, Choice, LogUniform, Normal, Scalar, SweepSection, Uniform,
                                         check_values)

GAIN_KEYS = ("run.sample_period_s", "controller.beta_ff")
"""The grid keys for which the sampled-data gain check predicts a limit, β_ff(T_s): (x, y) of the heat map."""
def _consistent(section: SweepSection) -> SweepSection:
    """The checks across keys of a validated ``[sweep]`` table, each naming its key."""
    if not section.grid and not section.random:
        raise ConfigError("sweep", "a sweep needs a grid (key path = [values]) or random keys (key path = "
                                   "{ distribution = ... }), or both")
    if section.random and section.samples is None:
        raise ConfigError("sweep.samples", "random keys need samples = <number of draws>")
    if section.samples is not None and not section.random:
        raise ConfigError("sweep.samples", "counts random draws: give random keys or drop samples")
    for key, values in section.grid.items():
        if not values:
            raise ConfigError(f"sweep.grid.{key}", "needs at least one value")
        try:
            check_values(values)
        except ValueError as error:
            raise ConfigError(f"sweep.grid.{key}", str(error)) from None
    return section


@dataclass(frozen=True)
class Point:
    """One point: its id and its values (key path → value, grid keys then random keys)."""

    id: str
    values: dict[str, Scalar]


@dataclass(frozen=True)
class Sweep:
    """A resolved sweep: the base experiment, the swept case, its points and each point's validated case."""

    experiment: ExperimentConfig
    case_name: str
    section: SweepSection
    points: tuple[Point, ...]
    cases: dict[str, CaseConfig]

    @property
    def base(self) -> CaseConfig:
        """The swept case without any point's values."""
        return self.experiment.cases[self.case_name]

    @property
    def keys(self) -> tuple[str, ...]:
        """The table's value columns: grid keys, then random keys."""
        return (*self.section.grid, *self.section.random)

    def overrides(self, point: Point) -> dict[str, Scalar]:
        """Every key path a point sets, the ``also`` keys of its random draws included."""
        out = dict(point.values)
        for key, distribution in self.section.random.items():
            for other in distribution.also:
                out[other] = point.values[key]
        return out

    def to_toml(self) -> str:
        """The resolved base experiment and the ``[sweep]`` section, enough to re-run the study."""
        import tomli_w

        section = self.section.model_dump(mode="json", exclude_none=True)
        section["random"] = {key: {k: v for k, v in d.items() if not (k == "also" and not v)}
                             for key, d in section["random"].items()}
        return self.experiment.to_toml() + "\n" + tomli_w.dumps({"sweep": section})


def point_id(values: dict[str, Scalar]) -> str:
    """The first 12 hex digits of the SHA-256 of the values (sorted JSON): the same values, the same id."""
    text = json.dumps(values, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:12]


def flatten(table: dict[str, Any], *, leaf, prefix: str = "") -> dict[str, Any]:
    """Nested tables as dotted key paths (``controller.beta_ff = [...]`` and ``"controller.beta_ff" = [...]``
    alike), stopping where ``leaf(value)`` is true."""
    out: dict[str, Any] = {}
    for name, value in table.items():
        path = f"{prefix}{name}"
        if leaf(value):
            out[path] = value
        elif isinstance(value, dict):
            out.update(flatten(value, leaf=leaf, prefix=f"{path}."))
        else:
            out[path] = value
    return out


def _section(raw: Any) -> SweepSection:
    if not isinstance(raw, dict):
        raise ConfigError("sweep", "must be a table")
    data = dict(raw)
    for name in ("grid", "random"):
        if name in data and not isinstance(data[name], dict):
            raise ConfigError(f"sweep.{name}", "must be a table of key paths")
    data["grid"] = flatten(data.get("grid", {}), leaf=lambda v: not isinstance(v, dict))
    data["random"] = flatten(data.get("random", {}), leaf=lambda v: isinstance(v, dict) and "distribution" in v)
    try:
        section = SweepSection.model_validate(data)
    except ValidationError as error:
        raise _section_error(error) from None
    return _consistent(section)


MODELS = {"uniform": Uniform, "normal": Normal, "log-uniform": LogUniform, "choice": Choice}


def _section_error(error: ValidationError) -> ConfigError:
    """The first problem (an unknown key before a missing one) as a :class:`ConfigError` under ``sweep``."""
    errors = error.errors()
    first = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = [str(part) for part in first["loc"]]
    tag = loc.pop(2) if loc[:1] == ["random"] and len(loc) >= 3 and loc[2] in DISTRIBUTIONS else None
    path = ".".join(["sweep", *loc])
    reason = first["msg"].removeprefix("Value error, ")
    if first["type"] == "union_tag_invalid":
        reason = f"unknown distribution {first['ctx'].get('tag')!r}; choose one of {list(DISTRIBUTIONS)}"
    elif first["type"] == "union_tag_not_found":
        reason = f"needs distribution = one of {list(DISTRIBUTIONS)}"
    elif first["type"] == "extra_forbidden":
        fields = MODELS[tag].model_fields if tag else SweepSection.model_fields
        reason = f"unknown key{_suggest(loc[-1], fields)}; valid keys here: {', '.join(sorted(fields))}"
    elif "input" in first and not isinstance(first["input"], dict):
        reason += f" (got {first['input']!r})"
    return ConfigError(path, reason)


def _points(section: SweepSection) -> list[dict[str, Scalar]]:
    """Every point's values: the grid's combinations (in key order), each with ``samples`` draws."""
    combinations = [dict(zip(section.grid, combo)) for combo in itertools.product(*section.grid.values())] \
        if section.grid else [{}]
    if not section.random:
        return combinations
    draws = []
    for k in range(section.samples):
        rng = np.random.default_rng([section.seed, k])
        draws.append({key: distribution.draw(rng) for key, distribution in section.random.items()})
    return [{**cell, **draw} for cell in combinations for draw in draws]


def _owner(section: SweepSection, path: str) -> str:
    """``sweep.grid.<key>`` or ``sweep.random.<key>`` of the key that sets ``path``."""
    if path in section.grid:
        return f"sweep.grid.{path}"
    for key, distribution in section.random.items():
        if path == key:
            return f"sweep.random.{key}"
        if path in distribution.also:
            return f"sweep.random.{key}.also"
    return "sweep"


def _point_error(error: ConfigError, case_name: str, section: SweepSection, overrides: dict[str, Scalar]
                 ) -> ConfigError:
    """A case error of a point as an error of the sweep key that caused it."""
    prefix = f"cases.{case_name}."
    rest = error.path[len(prefix):] if error.path.startswith(prefix) else ""
    for path, value in overrides.items():
        if rest and (rest == path or path.startswith(rest + ".") or rest.startswith(path + ".")):
            return ConfigError(_owner(section, path), f"value {value!r}: {error.reason.removeprefix('Value error, ')}")
    shown = ", ".join(f"{k} = {v!r}" for k, v in overrides.items())
    return ConfigError(error.path, f"{error.reason} (at the sweep point {shown})")


def _refuse_swept_overrides(section: SweepSection, overrides: list[tuple[list[str], Any]], case_name: str) -> None:
    """A ``--set`` of a key the sweep varies (in the base or the swept case ``case_name``) would override every
    point's value: refused, naming both."""
    swept = {*section.grid, *section.random, *(key for d in section.random.values() for key in d.also)}
    for parts, _ in overrides:
        if parts[0] == "cases" and parts[1] != case_name:
            continue  # another case's key: not swept
        typed = ".".join(parts[2:] if parts[0] == "cases" else parts)
        clash = next((key for key in sorted(swept) if key == typed or key.startswith(typed + ".")
                      or typed.startswith(key + ".")), None)
        if clash is not None:
            raise ConfigError(f"--set {'.'.join(parts)}", f"sets {clash!r}, which the sweep varies: give its values "
                                                         "in [sweep]")


def resolve_sweep(raw: dict[str, Any], *, build: bool = True, overrides: list[tuple[list[str], Any]] | None = None
                  ) -> Sweep:
    """Validate a raw sweep config: the experiment, the ``[sweep]`` table and every point (built as well,
    unless ``build`` is false). ``overrides``: the ``--set`` assignments applied to every case over its own values
    (:func:`~rlc.experiments.schema.base_overrides`).

    Raises
    ------
    ConfigError
        With the key path of the first problem (``sweep.grid.controller.beta_ff: value -1.0: ...``).
    """
    if "sweep" not in raw:
        raise ConfigError("sweep", "a sweep config needs a [sweep] table with grid and/or random keys")
    rest = {name: value for name, value in raw.items() if name != "sweep"}
    section = _section(raw["sweep"])
    experiment = resolve(rest, overrides=overrides or [])
    names = list(experiment.cases)
    case_name = section.case if section.case is not None else names[0]
    _refuse_swept_overrides(section, overrides or [], case_name)
    if section.case is None and len(names) > 1:
        raise ConfigError("sweep.case", f"the config has cases {names}: name the one to sweep")
    if case_name not in experiment.cases:
        raise ConfigError("sweep.case", f"no case {case_name!r}; the config has {names}")
    for key in section.random:
        if key in section.grid:
            raise ConfigError(f"sweep.random.{key}", "is a grid key too: give it one place")
    case_raw = dict(rest.get("cases", {}).get(case_name, {})) if "cases" in rest else {}
    top = {name: value for name, value in rest.items() if name != "cases"}
    points: list[Point] = []
    cases: dict[str, CaseConfig] = {}
    occurrences: dict[str, int] = {}
    template = Sweep(experiment, case_name, section, (), {})
    for values in _points(section):
        point = Point("", values)
        values_set = template.overrides(point)
        override = copy.deepcopy(case_raw)
        for path, value in values_set.items():
            set_key(override, path, copy.deepcopy(value))
        try:
            case = resolve({**top, "cases": {case_name: override}}, overrides=overrides or []).cases[case_name]
            if build:
                build_case(case_name, case, seed=experiment.seed)
        except ConfigError as error:
            raise _point_error(error, case_name, section, values_set) from None
        digest = point_id(values)
        count = occurrences.get(digest, 0)
        occurrences[digest] = count + 1
        identifier = digest if count == 0 else f"{digest}-{count}"
        points.append(Point(identifier, values))
        cases[identifier] = case
    return Sweep(experiment, case_name, section, tuple(points), cases)


def load_sweep(path: str | Path, *, overrides: list[str] | None = None, build: bool = True) -> Sweep:
    """Read, override (``--set``) and validate a sweep config. As for an experiment, a base ``--set``
    (``run.iterations=2``) applies over the case's own value, and one to a case must name a case of the config; a
    key the sweep varies is refused (its values are the ``[sweep]`` table's)."""
    raw = read_toml(path)
    assignments = overrides or []
    check_case_names(raw, assignments)
    base = base_overrides(assignments)
    try:
        return resolve_sweep(apply_overrides(raw, assignments), build=build, overrides=base)
    except ConfigError as error:
        raise as_typed(error, base) from None
