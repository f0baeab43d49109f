"""Experiment configs: TOML files validated with pydantic before anything runs.

A config has a base (the sections ``[plant]``, ``[partition]``, ``[trajectory]``, ``[controller]``, ``[run]``,
``[disturbance]``) and named ``[cases.<name>]`` that override any key of those sections. Every case is merged
onto the base and validated on its own; an error names the key path (``cases.align.run.mode: ...``).

Units are those of the library (rad, s, N·m, kg, m) unless a key names its own (``amplitude_deg``).
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, Literal

import tomli_w
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

CASE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
SECTIONS = ("plant", "partition", "trajectory", "controller", "run", "disturbance")


class ConfigError(ValueError):
    """A config that cannot run; ``str(error)`` names the key path and the reason."""

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(f"{path}: {reason}" if path else reason)
        self.path = path
        self.reason = reason


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


Pair = tuple[float, float]
NonNegative = Field(ge=0.0, allow_inf_nan=False)


class TwoLinkParametersConfig(_Section):
    """Physical parameters of the two-link arm (paper §6 defaults); masses kg, lengths m, inertias kg·m²,
    friction N·m (``f_v`` N·m·s/rad), ``theta_s`` rad/s, ``gravity`` m/s²."""

    m1: float = Field(4.0, gt=0.0, allow_inf_nan=False)
    m2: float = Field(3.0, gt=0.0, allow_inf_nan=False)
    l1: float = Field(0.5, gt=0.0, allow_inf_nan=False)
    l2: float = Field(0.5, gt=0.0, allow_inf_nan=False)
    lc1: float = Field(0.3, ge=0.0, allow_inf_nan=False)
    lc2: float = Field(0.25, ge=0.0, allow_inf_nan=False)
    inertia1: float = Field(0.4, ge=0.0, allow_inf_nan=False)
    inertia2: float = Field(0.25, ge=0.0, allow_inf_nan=False)
    f_c: float = Field(3.5, ge=0.0, allow_inf_nan=False)
    f_s: float = Field(3.65, ge=0.0, allow_inf_nan=False)
    f_v: float = Field(1.06, ge=0.0, allow_inf_nan=False)
    theta_s: float = Field(0.1, gt=0.0, allow_inf_nan=False)
    delta_s: float = Field(0.05, gt=0.0, allow_inf_nan=False)
    gravity: float = Field(9.81, ge=0.0, allow_inf_nan=False)


PLANT_KEYS = {
    "two_link": {"friction", "parameters", "true_scale"},
    "normal_form": {"system"},
    "serial": {"robot", "lock", "engine", "integrator", "joint_damping", "joint_frictionloss", "joint_armature"},
}
"""The keys each plant kind takes (besides ``kind``)."""


class PlantConfig(_Section):
    """The plant: its nominal parameters (what the designer believes) and, in ``true_scale``, factors applied to
    the truth only (a model mismatch no controller knows, e.g. ``true_scale = { m2 = 1.5 }``)."""

    kind: Literal["two_link", "normal_form", "serial"] = "two_link"
    friction: Literal["paper", "stribeck"] = "paper"
    parameters: TwoLinkParametersConfig = TwoLinkParametersConfig()
    true_scale: dict[str, float] = Field(default_factory=dict)
    system: str | None = Field(None, description="normal_form: 'package.module:attribute' or 'file.py:attribute'")
    robot: str | None = Field(None, description="serial: 'panda', 'ur5', 'double_pendulum' or a URDF path")
    lock: list[str] | None = Field(None, description="serial: joints to lock (default: the robot's)")
    engine: Literal["mujoco", "pinocchio"] = Field("mujoco", description="serial: the simulating engine")
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = "implicitfast"
    joint_damping: float | list[float] = Field(0.0, description="serial: viscous joint friction, N·m·s/rad")
    joint_frictionloss: float | list[float] = Field(0.0, description="serial: dry joint friction, N·m")
    joint_armature: float | list[float] = Field(0.0, description="serial, MuJoCo only: rotor inertia, kg·m²")

    @model_validator(mode="after")
    def _kind_keys(self) -> "PlantConfig":
        own = PLANT_KEYS
        foreign = sorted(self.model_fields_set - own[self.kind] - {"kind"})
        if foreign:
            owner = next(kind for kind, keys in own.items() if foreign[0] in keys)
            raise ValueError(f"{foreign[0]!r} belongs to plant kind {owner!r}, not {self.kind!r}")
        if self.kind == "normal_form" and self.system is None:
            raise ValueError("kind 'normal_form' needs system = 'module:attribute' (or 'file.py:attribute')")
        if self.kind == "serial" and self.robot is None:
            raise ValueError("kind 'serial' needs robot = 'panda', 'ur5', 'double_pendulum' or a URDF path")
        return self

    def resolved(self) -> dict[str, Any]:
        """Only the keys of this kind, for the resolved TOML."""
        data = self.model_dump(mode="json")
        return {key: value for key, value in data.items() if key == "kind" or key in PLANT_KEYS[self.kind]}

    @field_validator("true_scale")
    @classmethod
    def _known_parameters(cls, value: dict[str, float]) -> dict[str, float]:
        for key, factor in value.items():
            if key not in TwoLinkParametersConfig.model_fields:
                raise ValueError(f"unknown parameter {key!r}; choose from {sorted(TwoLinkParametersConfig.model_fields)}")
            if not (math.isfinite(factor) and factor > 0.0):
                raise ValueError(f"scale of {key} must be finite and > 0, got {factor}")
        return value


class PartitionConfig(_Section):
    """The designer's knowledge: surface coefficient and bounds."""

    c1: float = Field(2.0, allow_inf_nan=False, description="sliding-surface coefficient, 1/s (Hurwitz: > 0)")
    coefficients: list[float] | None = Field(
        None, description="(c_1, ..., c_{m-1}) for a system of order m (replaces c1); Hurwitz")
    lambda_max: list[float] | Literal["model"] = Field(
        "model", description="(λ1, λ2) bounds on ‖∂M/∂q_l‖, kg·m²/rad, or 'model' to compute them"
    )
    extra_disturbance_bound: Pair = Field((0.0, 0.0), description="added to |d_j| ≤ f_s − f_c, N·m")
    torque_bound: float | list[float] = Field(1.0, description="serial: bound on the unmodelled torque per joint, N·m")
    safety: float = Field(1.2, gt=0.0, allow_inf_nan=False, description="serial: factor on the sampled ‖∂M/∂q_l‖")

    @field_validator("lambda_max", "extra_disturbance_bound")
    @classmethod
    def _non_negative(cls, value: Pair | list[float] | str) -> Pair | list[float] | str:
        if isinstance(value, (tuple, list)) and value and (min(value) < 0.0 or not all(map(math.isfinite, value))):
            raise ValueError(f"entries must be finite and >= 0, got {list(value)}")
        return value


class TrajectoryConfig(_Section):
    """The desired trajectory."""

    kind: Literal["sine_cubed", "fourier"] = "sine_cubed"
    amplitude_deg: list[float] = Field([10.0, 10.0], description="θ0 per joint for sine_cubed, degrees")
    offset_rad: list[float] = Field([-math.pi / 2.0, 0.0], description="constant offset per joint, rad")
    amplitude: list[float] | None = Field(None, description="sine_cubed amplitude per channel in the channel's "
                                                             "own unit (replaces amplitude_deg)")
    offset: list[float] | None = Field(None, description="offset per channel in its own unit (replaces offset_rad)")
    duration_s: float = Field(1.0, gt=0.0, allow_inf_nan=False, description="task period T_f, s")
    periodic_extension: bool = Field(False, description="sine_cubed repeated with period T_f (category III)")
    cosine_rad: list[list[float]] = Field(default_factory=list, description="fourier: (2, K) cosine coefficients")
    sine_rad: list[list[float]] = Field(default_factory=list, description="fourier: (2, K) sine coefficients")


CONTROLLER_KEYS = {
    "rlc": {"beta_ff", "beta_fb", "switching", "boundary_layer", "learning_law", "robust_part"},
    "ilc": {"kp", "kd", "learn_p", "learn_d", "q_filter_hz"},
    "computed_torque": {"kp", "kd", "model_error"},
    "adaptive": {"kd", "adaptation_gain", "initial", "model_error"},
}
"""The keys each controller kind takes (besides ``kind``)."""


class ControllerConfig(_Section):
    """The control law: RLC (eqs. 12, 17, 34) or a baseline (see :mod:`rlc.control.baselines`).

    ``kind`` picks the law; each kind takes only its own keys (:data:`CONTROLLER_KEYS`). Unset gains take the
    law's defaults. ``model_error`` scales the nominal masses, inertias and friction a model-based law uses
    (0.2: 20 % too large).
    """

    kind: Literal["rlc", "ilc", "computed_torque", "adaptive"] = "rlc"
    beta_ff: float = Field(10.0, ge=0.0, allow_inf_nan=False)
    beta_fb: float = Field(10.0, ge=0.0, allow_inf_nan=False)
    switching: Literal["sgn", "sat", "tanh"] = "sat"
    boundary_layer: float = Field(0.1, gt=0.0, allow_inf_nan=False, description="δ, rad/s")
    learning_law: Literal["literal", "shifted", "none"] = "shifted"
    robust_part: Literal["eq17", "linear"] = "eq17"
    kp: float | None = Field(None, ge=0.0, allow_inf_nan=False)
    kd: float | None = Field(None, ge=0.0, allow_inf_nan=False)
    learn_p: float = Field(20.0, ge=0.0, allow_inf_nan=False)
    learn_d: float = Field(10.0, ge=0.0, allow_inf_nan=False)
    q_filter_hz: float | None = Field(None, gt=0.0, allow_inf_nan=False)
    adaptation_gain: float = Field(5.0, ge=0.0, allow_inf_nan=False)
    initial: Literal["nominal", "zero"] = "nominal"
    model_error: float = Field(0.0, gt=-1.0, allow_inf_nan=False)

    @model_validator(mode="after")
    def _keys_fit_kind(self) -> "ControllerConfig":
        foreign = sorted(self.model_fields_set - CONTROLLER_KEYS[self.kind] - {"kind"})
        if foreign:
            raise ValueError(f"{foreign[0]!r} is not a key of controller kind {self.kind!r} "
                             f"(it takes {sorted(CONTROLLER_KEYS[self.kind])})")
        return self

    def resolved(self) -> dict[str, Any]:
        """Only the keys of this kind, for the resolved TOML."""
        data = self.model_dump(mode="json")
        return {key: value for key, value in data.items() if key == "kind" or key in CONTROLLER_KEYS[self.kind]}


class RunConfig(_Section):
    """Mode, length and sampling of a run."""

    mode: Literal["reset", "align", "repetitive"] = "reset"
    iterations: int = Field(50, ge=1, le=1_000_000)
    sample_period_s: float = Field(1e-3, gt=0.0, le=1.0, allow_inf_nan=False)
    substeps: int = Field(2, ge=1, le=1000)
    epsilon_rad: float = Field(0.05, gt=0.0, allow_inf_nan=False, description="tracking accuracy ε, rad")
    state_limit: float = Field(1e3, gt=0.0, allow_inf_nan=False)
    input_limit: float = Field(1e6, gt=0.0, allow_inf_nan=False, description="N·m")
    torque_limit: Pair | None = Field(None, description="actuator saturation per joint, N·m")
    limit_known: bool = Field(False, description="whether the law knows the torque limit")
    keep_every: int = Field(1, ge=0, description="store signals of every k-th iteration, the first and the last (0: none)")

    @field_validator("torque_limit")
    @classmethod
    def _positive(cls, value: Pair | None) -> Pair | None:
        if value is not None and (min(value) <= 0.0 or not all(map(math.isfinite, value))):
            raise ValueError(f"entries must be finite and > 0, got {list(value)}")
        return value


class DisturbanceConfig(_Section):
    """Non-repeatable effects: an external joint torque and initial-state errors."""

    torque_amplitude: Pair = Field((0.0, 0.0), description="|τ_j| bound, N·m")
    torque_frequency_hz: float = Field(1.0, ge=0.0, allow_inf_nan=False)
    torque_repeatable: bool = False
    initial_state_error: tuple[float, float, float, float] | None = Field(
        None, description="fixed error of x(0) = [q1, q2, q̇1, q̇2] (rad, rad/s), every trial"
    )
    initial_state_error_bound: tuple[float, float, float, float] | None = Field(
        None, description="uniform random error within ±bound, drawn afresh every trial (seeded)"
    )

    @field_validator("torque_amplitude", "initial_state_error_bound")
    @classmethod
    def _non_negative(cls, value: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if value is not None and (min(value) < 0.0 or not all(map(math.isfinite, value))):
            raise ValueError(f"entries must be finite and >= 0, got {list(value)}")
        return value


class CaseConfig(_Section):
    """One fully resolved case."""

    plant: PlantConfig = PlantConfig()
    partition: PartitionConfig = PartitionConfig()
    trajectory: TrajectoryConfig = TrajectoryConfig()
    controller: ControllerConfig = ControllerConfig()
    run: RunConfig = RunConfig()
    disturbance: DisturbanceConfig = DisturbanceConfig()


class ExperimentConfig(_Section):
    """A whole experiment: its name, seed and resolved cases (in run order)."""

    name: str = Field("experiment", min_length=1)
    description: str = ""
    seed: int = 0
    cases: dict[str, CaseConfig]

    def to_toml(self) -> str:
        """The resolved config as TOML: every case complete, enough to re-run exactly."""
        data = {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "cases": {name: _plain({**case.model_dump(mode="json"), "plant": case.plant.resolved(),
                                    "controller": case.controller.resolved()})
                      for name, case in self.cases.items()},
        }
        return tomli_w.dumps(data)


def _plain(value: Any) -> Any:
    """Drop None values (TOML has no null)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


def _deep_merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    merged = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _deep_merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def _format_validation(prefix: str, error: ValidationError) -> ConfigError:
    first = error.errors()[0]
    path = ".".join([prefix, *(str(part) for part in first["loc"])]).strip(".")
    reason = "unknown key" if first["type"] == "extra_forbidden" else first["msg"]
    if "input" in first and first["type"] != "extra_forbidden":
        reason += f" (got {first['input']!r})"
    more = len(error.errors()) - 1
    if more:
        reason += f"; and {more} more error(s)"
    return ConfigError(path, reason)


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (number, bool, array, quoted string) or else a bare string."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text


def apply_overrides(raw: dict[str, Any], assignments: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` assignments to a raw config dict (before validation)."""
    data = copy.deepcopy(raw)
    for assignment in assignments:
        key, sep, value = assignment.partition("=")
        if not sep or not key.strip():
            raise ConfigError("--set", f"expected key.path=value, got {assignment!r}")
        parts = key.strip().split(".")
        node = data
        for part in parts[:-1]:
            child = node.setdefault(part, {})
            if not isinstance(child, dict):
                raise ConfigError(key, f"{part!r} is a value, not a table")
            node = child
        node[parts[-1]] = parse_value(value.strip())
    return data


def resolve(raw: dict[str, Any]) -> ExperimentConfig:
    """Validate a raw config dict into an :class:`ExperimentConfig` (cases merged onto the base).

    Raises
    ------
    ConfigError
        With the key path of the first problem.
    """
    allowed = {"name", "description", "seed", "cases", *SECTIONS}
    for key in raw:
        if key not in allowed:
            raise ConfigError(key, f"unknown key; the top level takes {sorted(allowed)}")
    base = {key: raw[key] for key in SECTIONS if key in raw}
    for key, value in base.items():
        if not isinstance(value, dict):
            raise ConfigError(key, "must be a table")
    cases_raw = raw.get("cases", {"main": {}})
    if not isinstance(cases_raw, dict) or not cases_raw:
        raise ConfigError("cases", "must be a non-empty table of named cases")
    cases: dict[str, CaseConfig] = {}
    for name, override in cases_raw.items():
        if not CASE_NAME.match(name):
            raise ConfigError(f"cases.{name}", "case names take letters, digits, '_', '-' and '.'")
        if not isinstance(override, dict):
            raise ConfigError(f"cases.{name}", "must be a table")
        for key in override:
            if key not in SECTIONS:
                raise ConfigError(f"cases.{name}.{key}", f"unknown key; a case overrides {list(SECTIONS)}")
        try:
            cases[name] = CaseConfig.model_validate(_deep_merge(base, override))
        except ValidationError as error:
            raise _format_validation(f"cases.{name}", error) from None
    try:
        return ExperimentConfig.model_validate(
            {"name": raw.get("name", "experiment"), "description": raw.get("description", ""),
             "seed": raw.get("seed", 0), "cases": cases}
        )
    except ValidationError as error:
        raise _format_validation("", error) from None


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; a syntax error becomes a :class:`ConfigError` naming the file and line."""
    path = Path(path)
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise ConfigError(str(path), "no such config file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(str(path), f"not valid TOML: {error}") from None


def default_raw() -> dict[str, Any]:
    """The embedded default: the paper's Section 6 experiment."""
    text = resources.files("rlc.experiments").joinpath("defaults/paper.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def load(path: str | Path | None = None, *, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read, override and validate a config (the embedded paper experiment when ``path`` is None)."""
    raw = default_raw() if path is None else read_toml(path)
    return resolve(apply_overrides(raw, overrides or []))
