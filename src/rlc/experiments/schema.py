"""Experiment configs: TOML files validated with pydantic before anything runs.

A config has a base (the sections ``[plant]``, ``[partition]``, ``[trajectory]``, ``[controller]``, ``[run]``,
``[disturbance]``, ``[actuator]``) and named ``[cases.<name>]`` that override any key of those sections. Every
case is merged onto the base and validated on its own; an error names the key path
(``cases.align.run.mode: ...``) and, for an unknown key, the closest valid one.

``[plant]``, ``[partition]``, ``[trajectory]`` and ``[controller]`` are unions discriminated by ``kind``: each kind
takes its own keys. ``plant.kind`` defaults to ``"two_link"``, ``partition.kind`` to the plant's kind,
``trajectory.kind`` to ``"sine_cubed"``, ``controller.kind`` to ``"rlc"``. A case that changes a section's
``kind`` replaces that section of the base instead of merging into it.

Defaults come from the library's own dataclasses (one source). Units are those of the plant's channels (rad,
s, N·m, kg, m for the arms) unless a key names its own (``amplitude_deg``, ``sample_period_s``).
"""

from __future__ import annotations

import ast
import copy
import difflib
import functools
import math
import re
import tomllib
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, Union

import tomli_w
from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationError, field_validator, model_validator

PLAIN_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")
"""A name that is one plain folder name: an experiment's ``name`` (``runs/<name>``) and a case's."""
CASE_NAME = PLAIN_NAME
SECTIONS = ("plant", "partition", "trajectory", "controller", "run", "disturbance", "sensor", "actuator")
ROBOT_PLANTS = ("two_link", "serial")
"""Plant kinds whose output is joint angles: ``run.epsilon_rad`` is accepted for them."""


class ConfigError(ValueError):
    """A config that cannot run; ``str(error)`` names the key path and the reason."""

    def __init__(self, path: str, reason: str) -> None:
        super().__init__(f"{path}: {reason}" if path else reason)
        self.path = path
        self.reason = reason


LIBRARY = Path(__file__).resolve().parents[1]
RLC_GAINS = ("control/rlc.py", "RLCGains")
ILC_GAINS = ("control/baselines.py", "ILCGains")
COMPUTED_TORQUE = ("control/baselines.py", "TwoLinkComputedTorque")
ADAPTIVE = ("control/baselines.py", "TwoLinkAdaptive")
ARM = ("models/two_link.py", "TwoLinkParameters")
"""Where the library's parameter dataclasses are (file under ``rlc/``, class)."""


def default_of(where: tuple[str, str], name: str) -> Any:
    """The default of field ``name`` of the library dataclass ``where`` = (file, class): the library is the one
    source of defaults. Read from the class's source (literal defaults), so that a config is validated without
    importing the compiled kernels (``tests/test_schema.py`` checks them against the imported classes)."""
    defaults = _source_defaults(*where)
    if name not in defaults:
        raise KeyError(f"{where[1]} has no literal default for {name!r}")
    return defaults[name]


@functools.lru_cache(maxsize=None)
def _source_defaults(file: str, class_name: str) -> dict[str, Any]:
    tree = ast.parse((LIBRARY / file).read_text(encoding="utf-8"))
    cls = next(node for node in tree.body if isinstance(node, ast.ClassDef) and node.name == class_name)
    out = {}
    for node in cls.body:
        if isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and node.value is not None:
            try:
                out[node.target.id] = ast.literal_eval(node.value)
            except ValueError:
                continue
    return out


def key(default: Any, description: str, unit: str = "", **constraints: Any) -> Any:
    """A config key: default, one-line description and unit (shown by ``rlc config schema``)."""
    extra = {"unit": unit} if unit else {}
    return Field(default, description=description, json_schema_extra=extra, **constraints)


Finite = {"allow_inf_nan": False}


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


FAMILIES: dict[str, list[type[BaseModel]]] = {}
"""The member models of each section that is a union by ``kind``."""


class _Kinded(_Section):
    """A member of a union by ``kind``: a key of a sibling kind is named as such."""

    @model_validator(mode="before")
    @classmethod
    def _sibling_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        section = next((name for name, members in FAMILIES.items() if cls in members), None)
        if section is None:
            return data
        own = set(cls.model_fields)
        kind = cls.model_fields["kind"].default
        for name in data:
            if name in own:
                continue
            owner = next((m.model_fields["kind"].default for m in FAMILIES[section] if name in m.model_fields), None)
            if owner is not None and section == "plant":
                raise ValueError(f"{name!r} belongs to {section} kind {owner!r}, not {kind!r}")
            if owner is not None:
                raise ValueError(f"{name!r} is not a key of {section} kind {kind!r} (it takes "
                                 f"{sorted(own - {'kind'})}; {name!r} belongs to kind {owner!r})")
        return data


# --- plant -------------------------------------------------------------------------------------------------

def _arm(name: str) -> Any:
    value = default_of(ARM, name)
    units = {"m1": "kg", "m2": "kg", "l1": "m", "l2": "m", "lc1": "m", "lc2": "m", "inertia1": "kg·m²",
             "inertia2": "kg·m²", "f_c": "N·m", "f_s": "N·m", "f_v": "N·m·s/rad", "theta_s": "rad/s",
             "delta_s": "", "gravity": "m/s²"}
    descriptions = {"m1": "mass of link 1", "m2": "mass of link 2", "l1": "length of link 1",
                    "l2": "length of link 2 (does not enter the dynamics)", "lc1": "joint 1 to the centre of mass of link 1",
                    "lc2": "joint 2 to the centre of mass of link 2", "inertia1": "inertia of link 1 about its centre of mass",
                    "inertia2": "inertia of link 2 about its centre of mass", "f_c": "Coulomb friction level",
                    "f_s": "static friction level (>= f_c)", "f_v": "viscous friction",
                    "theta_s": "Stribeck velocity", "delta_s": "Stribeck exponent", "gravity": "gravitational acceleration"}
    positive = name in ("m1", "m2", "l1", "l2", "theta_s", "delta_s")
    return key(value, descriptions[name], units[name], **({"gt": 0.0} if positive else {"ge": 0.0}), le=1e6, **Finite)


class TwoLinkParametersConfig(_Section):
    """Physical parameters of the two-link arm (the paper's by default)."""

    m1: float = _arm("m1")
    m2: float = _arm("m2")
    l1: float = _arm("l1")
    l2: float = _arm("l2")
    lc1: float = _arm("lc1")
    lc2: float = _arm("lc2")
    inertia1: float = _arm("inertia1")
    inertia2: float = _arm("inertia2")
    f_c: float = _arm("f_c")
    f_s: float = _arm("f_s")
    f_v: float = _arm("f_v")
    theta_s: float = _arm("theta_s")
    delta_s: float = _arm("delta_s")
    gravity: float = _arm("gravity")


class TwoLinkPlantConfig(_Kinded):
    """The paper's two-link arm: nominal parameters (what the designer believes) and, in ``true_scale``,
    factors applied to the truth only (a model mismatch no controller knows, e.g. ``true_scale = { m2 = 1.5 }``)."""

    kind: Literal["two_link"] = key("two_link", "plant kind: the paper's two-link arm")
    friction: Literal["paper", "stribeck"] = key(default_of(ARM, "friction"),
                                                 "friction model: the paper's unsigned one or a signed Stribeck one")
    parameters: TwoLinkParametersConfig = key(TwoLinkParametersConfig(), "physical parameters (a table)")
    true_scale: dict[str, float] = key({}, "factor per parameter applied to the truth only, e.g. { m2 = 1.5 }")

    @field_validator("true_scale")
    @classmethod
    def _known_parameters(cls, value: dict[str, float]) -> dict[str, float]:
        for name, factor in value.items():
            if name not in TwoLinkParametersConfig.model_fields:
                raise ValueError(f"unknown parameter {name!r}{_suggest(name, TwoLinkParametersConfig.model_fields)}; "
                                 f"choose from {sorted(TwoLinkParametersConfig.model_fields)}")
            if not (math.isfinite(factor) and 0.0 < factor <= 1e3):
                raise ValueError(f"scale of {name} must be finite, > 0 and <= 1000, got {factor}")
        return value


class NormalFormPlantConfig(_Kinded):
    """A system of the class (22) of Section 5, described in Python (``rlc.systems.NormalFormSystem``)."""

    kind: Literal["normal_form"] = key("normal_form", "plant kind: a normal-form system (Section 5)")
    system: str | None = key(None, "'package.module:attribute' or 'file.py:attribute' (relative to the config "
                                   "file); naming a file runs its code, like an import")

    @model_validator(mode="after")
    def _named(self) -> "NormalFormPlantConfig":
        if not self.system:
            raise ValueError("kind 'normal_form' needs system = 'module:attribute' (or 'file.py:attribute')")
        return self


class SerialPlantConfig(_Kinded):
    """A serial arm from a URDF, simulated by MuJoCo or Pinocchio."""

    kind: Literal["serial"] = key("serial", "plant kind: a serial arm from a URDF")
    robot: str | None = key(None, "'panda', 'ur5', 'double_pendulum' or a .urdf path")
    lock: list[str] | None = key(None, "joints to lock (default: the shipped robot's, e.g. the Panda's fingers)")
    engine: Literal["mujoco", "pinocchio"] = key("mujoco", "the simulating engine")
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = key("implicitfast", "MuJoCo's integrator")
    joint_damping: float | list[float] = key(0.0, "viscous joint friction, unknown to the partition", "N·m·s/rad")
    joint_frictionloss: float | list[float] = key(0.0, "dry joint friction, unknown to the partition", "N·m")
    joint_armature: float | list[float] = key(0.0, "rotor inertia added to M, unknown to the partition", "kg·m²")

    @model_validator(mode="after")
    def _named(self) -> "SerialPlantConfig":
        if not self.robot:
            raise ValueError("kind 'serial' needs robot = 'panda', 'ur5', 'double_pendulum' or a URDF path")
        return self

    @field_validator("joint_damping", "joint_frictionloss", "joint_armature")
    @classmethod
    def _non_negative(cls, value: float | list[float]) -> float | list[float]:
        values = value if isinstance(value, list) else [value]
        if not values or not all(math.isfinite(v) and 0.0 <= v <= 1e6 for v in values):
            raise ValueError(f"entries must be finite, >= 0 and <= 1e6, got {value}")
        return value


def _kind_of(default: str):
    def kind(value: Any) -> str:
        if isinstance(value, dict):
            return value.get("kind", default)
        return getattr(value, "kind", default)
    return kind


FAMILIES["plant"] = [TwoLinkPlantConfig, NormalFormPlantConfig, SerialPlantConfig]
PlantConfig = Annotated[
    Union[Annotated[TwoLinkPlantConfig, Tag("two_link")], Annotated[NormalFormPlantConfig, Tag("normal_form")],
          Annotated[SerialPlantConfig, Tag("serial")]],
    Discriminator(_kind_of("two_link")),
]


# --- partition -----------------------------------------------------------------------------------------------

LIMIT = 1e6
"""The largest magnitude a physical value in a config may have (a larger one is a typo or an attack)."""


def bounded(value: Any) -> Any:
    """Refuse a number, or a (nested) list of numbers, that is not finite or exceeds ±:data:`LIMIT`."""
    flat = list(_flatten(value))
    if not all(isinstance(v, (int, float)) and math.isfinite(v) and abs(v) <= LIMIT for v in flat):
        raise ValueError(f"entries must be finite and within ±{LIMIT:g}, got {_short(value)}")
    return value


def _flatten(value: Any):
    if isinstance(value, (list, tuple)):
        for item in value:
            yield from _flatten(item)
    elif value is not None:
        yield value


class _Surface(_Kinded):
    c1: float = key(2.0, "sliding-surface coefficient of σ = c1 e + ė (Hurwitz: > 0)", "1/s", le=LIMIT, **Finite)
    coefficients: list[float] | None = key(None, "(c_1, ..., c_{m-1}) of σ for a system of order m (replaces c1); "
                                                 "Hurwitz")

    _bounded = field_validator("coefficients")(classmethod(lambda cls, v: bounded(v)))


def _non_negative_list(value: Any) -> Any:
    if isinstance(value, (tuple, list)) and value and (min(value) < 0.0 or not all(map(math.isfinite, value))):
        raise ValueError(f"entries must be finite and >= 0, got {_short(list(value))}")
    return bounded(value) if isinstance(value, (tuple, list)) else value


class TwoLinkPartitionConfig(_Surface):
    """The designer's knowledge of the two-link arm: surface and bounds (eqs. 30–33)."""

    kind: Literal["two_link"] = key("two_link", "partition kind (default: the plant's)")
    lambda_max: list[float] | Literal["model"] = key("model", "bounds (λ1, λ2) on ‖∂M/∂q_l‖, or 'model' to compute "
                                                              "them from the nominal parameters", "kg·m²/rad")
    extra_disturbance_bound: list[float] = key([0.0, 0.0], "added per joint to |d_j| <= f_s − f_c in l_g", "N·m")

    _check = field_validator("lambda_max", "extra_disturbance_bound")(classmethod(lambda cls, v: _non_negative_list(v)))


class NormalFormPartitionConfig(_Surface):
    """A normal-form system's partition: its knowledge is in the system; the config chooses the surface."""

    kind: Literal["normal_form"] = key("normal_form", "partition kind (default: the plant's)")


class SerialPartitionConfig(_Surface):
    """The regressor partition of a serial arm (from its Pinocchio model)."""

    kind: Literal["serial"] = key("serial", "partition kind (default: the plant's)")
    lambda_max: list[float] | Literal["model"] = key("model", "bounds λ_l on ‖∂M/∂q_l‖ per joint, or 'model' "
                                                              "(sampled over the joint range × safety)", "kg·m²/rad")
    torque_bound: float | list[float] = key(1.0, "bound on the torque the partition does not model, per joint",
                                            "N·m")
    safety: float = key(1.2, "factor on the sampled max ‖∂M/∂q_l‖", gt=0.0, le=100.0, **Finite)
    armature: float | list[float] = key(0.0, "rotor inertia per joint the designer knows of: the sampled-data gain "
                                             "check adds it to the nominal M (A does not model it)", "kg·m²")

    _check = field_validator("lambda_max")(classmethod(lambda cls, v: _non_negative_list(v)))

    @field_validator("torque_bound", "armature")
    @classmethod
    def _bound(cls, value: float | list[float]) -> float | list[float]:
        values = value if isinstance(value, list) else [value]
        if not values or not all(math.isfinite(v) and 0.0 <= v <= 1e6 for v in values):
            raise ValueError(f"entries must be finite, >= 0 and <= 1e6, got {value}")
        return value


FAMILIES["partition"] = [TwoLinkPartitionConfig, NormalFormPartitionConfig, SerialPartitionConfig]
PartitionConfig = Annotated[
    Union[Annotated[TwoLinkPartitionConfig, Tag("two_link")], Annotated[NormalFormPartitionConfig, Tag("normal_form")],
          Annotated[SerialPartitionConfig, Tag("serial")]],
    Discriminator(_kind_of("two_link")),
]


# --- trajectory ----------------------------------------------------------------------------------------------

class _Trajectory(_Kinded):
    offset_rad: list[float] = key([-math.pi / 2.0, 0.0], "constant offset per channel", "rad")
    offset: list[float] | None = key(None, "offset per channel in the channel's own unit (replaces offset_rad)")
    duration_s: float = key(1.0, "task period T_f", "s", gt=0.0, le=1e5, **Finite)

    _bounded = field_validator("offset_rad", "offset")(classmethod(lambda cls, v: bounded(v)))


class SineCubedConfig(_Trajectory):
    """The paper's profile ``θ0 sin³(πt/T_f) + offset``."""

    kind: Literal["sine_cubed"] = key("sine_cubed", "trajectory kind: θ0 sin³(πt/T_f) + offset")
    amplitude_deg: list[float] = key([10.0, 10.0], "θ0 per channel", "deg")
    amplitude: list[float] | None = key(None, "θ0 per channel in the channel's own unit (replaces amplitude_deg)")
    periodic_extension: bool = key(False, "repeat the profile with period T_f (category III, for repetitive mode)")

    _amplitudes = field_validator("amplitude_deg", "amplitude")(classmethod(lambda cls, v: bounded(v)))


class FourierConfig(_Trajectory):
    """A smooth periodic trajectory ``offset + Σ_k a_k cos(kωt) + b_k sin(kωt)``."""

    kind: Literal["fourier"] = key("fourier", "trajectory kind: a Fourier series of period T_f")
    cosine_rad: list[list[float]] = key([], "(n, K) cosine coefficients", "rad")
    sine_rad: list[list[float]] = key([], "(n, K) sine coefficients", "rad")

    _coefficients = field_validator("cosine_rad", "sine_rad")(classmethod(lambda cls, v: bounded(v)))


FAMILIES["trajectory"] = [SineCubedConfig, FourierConfig]
TrajectoryConfig = Annotated[
    Union[Annotated[SineCubedConfig, Tag("sine_cubed")], Annotated[FourierConfig, Tag("fourier")]],
    Discriminator(_kind_of("sine_cubed")),
]


# --- controller ----------------------------------------------------------------------------------------------

class RLCConfig(_Kinded):
    """The RLC law (eqs. 11, 12, 17, 34)."""

    kind: Literal["rlc"] = key("rlc", "controller kind: robust learning control")
    beta_ff: float = key(default_of(RLC_GAINS, "beta_ff"), "learning gain β_ff", ge=0.0, le=1e6, **Finite)
    beta_fb: float = key(default_of(RLC_GAINS, "beta_fb"), "feedback gain β_fb", ge=0.0, le=1e6, **Finite)
    switching: Literal["sgn", "sat", "tanh"] = key(default_of(RLC_GAINS, "switching"), "switching function of the "
                                                   "robust term")
    boundary_layer: float = key(default_of(RLC_GAINS, "boundary_layer"), "δ of sat(σ/δ) or tanh(σ/δ), in the unit "
                                "of σ", gt=0.0, le=1e6, **Finite)
    learning_law: Literal["literal", "shifted", "none"] = key(default_of(RLC_GAINS, "learning_law"),
                                                              "'shifted' (sampled-data), 'literal' (the paper's) "
                                                              "or 'none'")
    robust_part: Literal["eq17", "linear"] = key(default_of(RLC_GAINS, "robust_part"),
                                                 "'eq17' in full, or 'linear' (β_fb σ alone: learning alone)")
    gain_scaling: Literal["none", "auto"] = key(default_of(RLC_GAINS, "gain_scaling"),
                                                "'none': Γ = β_ff I (the paper); 'auto': a diagonal Γ from the "
                                                "regressor along the task and the sampled-data limit")
    q_filter_hz: float | None = key(default_of(RLC_GAINS, "q_filter_hz"), "zero-phase Q-filter of the memory after "
                                    "each period (none if unset)", "Hz", gt=0.0, le=1e6, **Finite)
    forgetting: float = key(default_of(RLC_GAINS, "forgetting"), "fraction of the memory forgotten each period",
                            ge=0.0, lt=1.0, **Finite)


class ILCConfig(_Kinded):
    """Classical ILC with PD feedback (baseline)."""

    kind: Literal["ilc"] = key("ilc", "controller kind: P/PD-type iterative learning control")
    kp: float = key(default_of(ILC_GAINS, "kp"), "proportional feedback gain", "N·m/rad", ge=0.0, le=1e6, **Finite)
    kd: float = key(default_of(ILC_GAINS, "kd"), "derivative feedback gain", "N·m·s/rad", ge=0.0, le=1e6, **Finite)
    learn_p: float = key(default_of(ILC_GAINS, "learn_p"), "learning gain on e", ge=0.0, le=1e6, **Finite)
    learn_d: float = key(default_of(ILC_GAINS, "learn_d"), "learning gain on ė (0: P-type)", ge=0.0, le=1e6, **Finite)
    q_filter_hz: float | None = key(default_of(ILC_GAINS, "q_filter_hz"), "zero-phase Q-filter cut-off (none if "
                                    "unset)", "Hz", gt=0.0, **Finite)


class ComputedTorqueConfig(_Kinded):
    """Computed torque with a nominal model (baseline, two-link arm)."""

    kind: Literal["computed_torque"] = key("computed_torque", "controller kind: computed torque")
    kp: float = key(default_of(COMPUTED_TORQUE, "kp"), "outer-loop gain", "1/s²", ge=0.0, le=1e6, **Finite)
    kd: float = key(default_of(COMPUTED_TORQUE, "kd"), "outer-loop gain", "1/s", ge=0.0, le=1e6, **Finite)
    model_error: float = key(0.0, "scales the nominal masses, inertias and friction (0.2: 20 % too large)", gt=-1.0,
                             le=100.0, **Finite)


class AdaptiveConfig(_Kinded):
    """Slotine–Li adaptive control (baseline, two-link arm)."""

    kind: Literal["adaptive"] = key("adaptive", "controller kind: Slotine–Li adaptive control")
    kd: float = key(default_of(ADAPTIVE, "kd"), "K_D", "N·m·s/rad", ge=0.0, le=1e6, **Finite)
    adaptation_gain: float = key(default_of(ADAPTIVE, "adaptation_gain"), "Γ = adaptation_gain · I",
                                 ge=0.0, le=1e6, **Finite)
    initial: Literal["nominal", "zero"] = key("nominal", "θ̂ at the first iteration: the nominal model or zeros")
    model_error: float = key(0.0, "scales the nominal masses, inertias and friction", gt=-1.0, le=100.0, **Finite)


FAMILIES["controller"] = [RLCConfig, ILCConfig, ComputedTorqueConfig, AdaptiveConfig]
ControllerConfig = Annotated[
    Union[Annotated[RLCConfig, Tag("rlc")], Annotated[ILCConfig, Tag("ilc")],
          Annotated[ComputedTorqueConfig, Tag("computed_torque")], Annotated[AdaptiveConfig, Tag("adaptive")]],
    Discriminator(_kind_of("rlc")),
]


# --- run, disturbance, actuator ------------------------------------------------------------------------------

class RunConfig(_Section):
    """Mode, length and sampling of a run."""

    mode: Literal["reset", "align", "repetitive"] = key("reset", "iterative with resetting, with alignment, or "
                                                                 "repetitive")
    iterations: int = key(50, "trials (periods) to run", ge=1, le=1_000_000)
    sample_period_s: float = key(1e-3, "controller sampling period T_s (zero-order hold)", "s", gt=0.0, le=1.0,
                                 **Finite)
    substeps: int = key(2, "RK4 steps per sample", ge=1, le=1000)
    epsilon: float = key(0.05, "tracking accuracy ε, in the output's unit (epsilon_rad: the same, for robots)",
                         gt=0.0, le=1e6, **Finite)
    state_limit: float = key(1e3, "a state beyond this is divergence", gt=0.0, le=1e12, **Finite)
    input_limit: float = key(1e6, "a commanded input beyond this is divergence", gt=0.0, le=1e12, **Finite)
    keep_every: int | None = key(None, "store the signals of every k-th iteration, the first and the last (0: none) "
                                       "instead of the log-spaced default", ge=0, le=1_000_000)
    keep_log_spaced: int = key(8, "when keep_every is unset: store the first, the last and this many iterations "
                                  "log-spaced between", ge=0, le=10_000)


def _finite_non_negative(value: list[float] | None) -> list[float] | None:
    if value is not None and (not value or min(value) < 0.0 or not all(math.isfinite(v) and v <= 1e6 for v in value)):
        raise ValueError(f"entries must be finite, >= 0 and <= 1e6, got {value}")
    return value


class DisturbanceConfig(_Section):
    """Non-repeatable effects: an external joint torque (two-link arm) and initial-state errors."""

    torque_amplitude: list[float] | None = key(None, "|τ_j| bound of an external torque per joint (two-link arm)",
                                               "N·m")
    torque_frequency_hz: float = key(1.0, "frequency of the external torque", "Hz", ge=0.0, le=1e4, **Finite)
    torque_repeatable: bool = key(False, "the same torque phases every iteration (false: fresh ones)")
    initial_state_error: list[float] | None = key(None, "fixed error of x(0), one entry per state (m n), every trial")
    initial_state_error_bound: list[float] | None = key(None, "uniform random error of x(0) within ±bound (m n "
                                                              "entries), drawn afresh every trial (seeded)")

    _check = field_validator("torque_amplitude", "initial_state_error_bound")(
        classmethod(lambda cls, v: _finite_non_negative(v)))

    @field_validator("initial_state_error")
    @classmethod
    def _finite(cls, value: list[float] | None) -> list[float] | None:
        if value is not None and not all(math.isfinite(v) and abs(v) <= 1e6 for v in value):
            raise ValueError(f"entries must be finite and within ±1e6, got {value}")
        return value


class SensorConfig(_Section):
    """The measurement chain (the exact state if every key keeps its default)."""

    resolution: float | list[float] = key(0.0, "encoder quantum of the position per channel (0: none), in the "
                                               "output's unit (2π/2^19 rad: 19 bits)")
    position_noise: float | list[float] = key(0.0, "standard deviation of Gaussian noise on the position, per "
                                                   "channel")
    velocity_noise: float | list[float] = key(0.0, "standard deviation of noise on a measured velocity, per "
                                                   "channel")
    velocity: Literal["measured", "difference"] = key("measured", "'measured', or estimated from the quantized "
                                                                  "position: backward difference and low-pass")
    velocity_cutoff_hz: float = key(100.0, "cut-off of the velocity estimate's first-order low-pass", "Hz",
                                    gt=0.0, le=1e6, **Finite)
    delay_samples: int = key(0, "measurement delay d_y", "samples", ge=0, le=1000)
    delay_known: bool = key(True, "whether the law knows the delay (its learning lead grows by it)")

    @field_validator("resolution", "position_noise", "velocity_noise")
    @classmethod
    def _non_negative(cls, value: float | list[float]) -> float | list[float]:
        values = value if isinstance(value, list) else [value]
        if not values or not all(math.isfinite(v) and 0.0 <= v <= 1e6 for v in values):
            raise ValueError(f"entries must be finite, >= 0 and <= 1e6, got {value}")
        return value

    def is_perfect(self) -> bool:
        """True when every key has its default: the exact state is measured."""
        return self == SensorConfig()


class ActuatorConfig(_Section):
    """The actuator between controller and plant, and what the controller knows of it."""

    torque_limit: float | list[float] | None = key(None, "saturation per channel (one value or n), in the input's "
                                                         "unit; none if unset")
    limit_known: bool = key(False, "whether the law knows the limit (learning laws skip saturated samples)")
    delay_samples: int = key(0, "command delay d_u", "samples", ge=0, le=1000)
    delay_known: bool = key(True, "whether the law knows the delay (the shifted law's lead becomes 1 + d_u)")
    rate_limit: float | list[float] | None = key(None, "largest rate of change of the input per channel, in the "
                                                       "input's unit per second; none if unset")
    lag_s: float = key(0.0, "time constant of a first-order lag of the applied input (0: none)", "s", ge=0.0,
                       le=1e3, **Finite)

    @field_validator("torque_limit", "rate_limit")
    @classmethod
    def _positive(cls, value: float | list[float] | None) -> float | list[float] | None:
        values = value if isinstance(value, list) else [value]
        if value is not None and (not values or not all(math.isfinite(v) and 0.0 < v <= 1e9 for v in values)):
            raise ValueError(f"entries must be finite and > 0, got {value}")
        return value


class CaseConfig(_Section):
    """One fully resolved case."""

    plant: PlantConfig = key(TwoLinkPlantConfig(), "the truth the simulator integrates")
    partition: PartitionConfig = key(TwoLinkPartitionConfig(), "what the designer knows")
    trajectory: TrajectoryConfig = key(SineCubedConfig(), "the desired trajectory")
    controller: ControllerConfig = key(RLCConfig(), "the control law")
    run: RunConfig = key(RunConfig(), "mode, length and sampling")
    disturbance: DisturbanceConfig = key(DisturbanceConfig(), "non-repeatable effects")
    sensor: SensorConfig = key(SensorConfig(), "the measurement chain")
    actuator: ActuatorConfig = key(ActuatorConfig(), "delay, rate limit, saturation, lag and what the law knows")

    @model_validator(mode="before")
    @classmethod
    def _kinds_and_aliases(cls, data: Any) -> Any:
        """The partition's kind follows the plant's; ``run.epsilon_rad`` is ``run.epsilon`` for robots."""
        if not isinstance(data, dict):
            return data
        data = dict(data)
        plant = data.get("plant", {})
        plant_kind = plant.get("kind", "two_link") if isinstance(plant, dict) else getattr(plant, "kind", "two_link")
        partition = data.get("partition")
        if partition is None:
            data["partition"] = {"kind": plant_kind}
        elif isinstance(partition, dict) and "kind" not in partition:
            data["partition"] = {**partition, "kind": plant_kind}
        run = data.get("run")
        if isinstance(run, dict) and "epsilon_rad" in run:
            run = dict(run)
            if plant_kind not in ROBOT_PLANTS:
                raise ValueError("run.epsilon_rad is for robot plants; this plant's outputs have their own unit: "
                                 "use run.epsilon")
            if "epsilon" in run:
                raise ValueError("give run.epsilon or run.epsilon_rad, not both")
            run["epsilon"] = run.pop("epsilon_rad")
            data["run"] = run
        return data

    @model_validator(mode="after")
    def _partition_fits_plant(self) -> "CaseConfig":
        if self.partition.kind != self.plant.kind:
            raise ValueError(f"partition kind {self.partition.kind!r} does not fit plant kind {self.plant.kind!r}")
        return self


class ExperimentConfig(_Section):
    """A whole experiment: its name, seed and resolved cases (in run order)."""

    name: str = key("experiment", "the experiment's name: the output folder runs/<name> (letters, digits, '_', "
                                  "'-', '.'; up to 100)", min_length=1)
    description: str = key("", "one line for the report", max_length=10_000)
    seed: int = key(0, "seeds every random draw (disturbance phases, initial-state errors)", ge=0, le=2**63 - 1)
    cases: dict[str, CaseConfig]

    @field_validator("name")
    @classmethod
    def _plain_name(cls, value: str) -> str:
        if not PLAIN_NAME.match(value) or value in (".", ".."):
            raise ValueError(f"must be a plain folder name (letters, digits, '_', '-', '.'; up to 100, not "
                             f"starting with '.' or '-'), got {_short(value)}")
        return value

    @field_validator("description")
    @classmethod
    def _printable(cls, value: str) -> str:
        if "\x00" in value:
            raise ValueError("must not contain a NUL character")
        return value

    def to_toml(self) -> str:
        """The resolved config as TOML: every case complete, enough to re-run exactly."""
        data = {
            "name": self.name,
            "description": self.description,
            "seed": self.seed,
            "cases": {name: _plain(case.model_dump(mode="json")) for name, case in self.cases.items()},
        }
        return tomli_w.dumps(data)


def _plain(value: Any) -> Any:
    """Drop None values (TOML has no null)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_plain(v) for v in value]
    return value


KIND_SECTIONS = ("plant", "partition", "trajectory", "controller")


def _deep_merge(base: dict[str, Any], override: dict[str, Any], *, top: bool = False) -> dict[str, Any]:
    """``override`` merged onto ``base``; at the top level a section whose ``kind`` changes is replaced."""
    merged = copy.deepcopy(base)
    for name, value in override.items():
        current = merged.get(name)
        if top and name in KIND_SECTIONS and isinstance(value, dict) and isinstance(current, dict) \
                and "kind" in value and value["kind"] != _kind_of_table(name, current) \
                and _kind_of_table(name, current) is not None:
            merged[name] = copy.deepcopy(value)
        elif isinstance(value, dict) and isinstance(current, dict):
            merged[name] = _deep_merge(current, value)
        else:
            merged[name] = copy.deepcopy(value)
    return merged


def _suggest(name: str, options: Any) -> str:
    """`` (did you mean 'x'?)`` for the closest valid key, or nothing."""
    close = difflib.get_close_matches(str(name), [str(o) for o in options], n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


_UNION_TAGS = {"two_link", "normal_form", "serial", "sine_cubed", "fourier", "rlc", "ilc", "computed_torque",
               "adaptive"}


_UNION_MEMBER = re.compile(r"^((list|dict|literal|tuple|function-\w+|tagged-union|union)\[.*|float|int|str|bool|none)$")
"""Names pydantic gives the members of a union in an error's location: not part of the key path."""


def _model_at(path: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model whose keys are valid at ``path`` (tags of unions included), if any."""
    models: dict[str, type[BaseModel]] = {
        "plant.two_link": TwoLinkPlantConfig, "plant.normal_form": NormalFormPlantConfig,
        "plant.serial": SerialPlantConfig, "partition.two_link": TwoLinkPartitionConfig,
        "partition.normal_form": NormalFormPartitionConfig, "partition.serial": SerialPartitionConfig,
        "trajectory.sine_cubed": SineCubedConfig, "trajectory.fourier": FourierConfig,
        "controller.rlc": RLCConfig, "controller.ilc": ILCConfig, "controller.computed_torque": ComputedTorqueConfig,
        "controller.adaptive": AdaptiveConfig, "run": RunConfig, "disturbance": DisturbanceConfig,
        "actuator": ActuatorConfig, "sensor": SensorConfig, "plant.two_link.parameters": TwoLinkParametersConfig, "": CaseConfig,
    }
    return models.get(".".join(str(p) for p in path))


def _format_validation(prefix: str, error: ValidationError) -> ConfigError:
    first = error.errors()[0]
    loc = tuple(first["loc"])
    shown = [_key_text(part) for i, part in enumerate(loc)
             if not (i > 0 and str(loc[i - 1]) in KIND_SECTIONS and str(part) in _UNION_TAGS)
             and not _UNION_MEMBER.match(str(part))]
    path = ".".join([prefix, *shown]).strip(".")
    if first["type"] == "union_tag_invalid":
        context = first.get("ctx", {})
        tags = [tag.strip(" '") for tag in str(context.get("expected_tags", "")).split(",")]
        tag = context.get("tag", "")
        return ConfigError(f"{path}.kind", f"unknown kind {tag!r}{_suggest(tag, tags)}; choose one of {tags}")
    if first["type"] == "extra_forbidden":
        model = _model_at(loc[:-1])
        reason = "unknown key" + (_suggest(loc[-1], model.model_fields) if model is not None else "")
        if model is not None:
            reason += f"; valid keys here: {', '.join(sorted(model.model_fields))}"
    else:
        reason = first["msg"]
        if "input" in first and not isinstance(first["input"], dict):
            reason += f" (got {_short(first['input'])})"
    more = len(error.errors()) - 1
    if more:
        reason += f"; and {more} more error(s)"
    return ConfigError(path, reason)


def _key_text(name: Any) -> str:
    """A key as shown in a key path: as written, control characters escaped, at most 60 characters."""
    text = repr(str(name))[1:-1]
    return text if len(text) <= 60 else text[:57] + "..."


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 120 else text[:117] + "..."


def parse_value(text: str) -> Any:
    """A ``--set`` value: a TOML value (number, bool, array, quoted string) or else a bare string."""
    try:
        return tomllib.loads(f"value = {text}")["value"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        raise ConfigError("--set", f"the value {_short(text)} is nested too deeply") from None


def split_assignment(assignment: str) -> tuple[list[str], Any]:
    """``key.path=value`` as (key path parts, parsed value)."""
    name, sep, value = assignment.partition("=")
    parts = name.strip().split(".")
    if not sep or not name.strip() or not all(part.strip() for part in parts):
        raise ConfigError("--set", f"expected key.path=value, got {_short(assignment)}")
    return [part.strip() for part in parts], parse_value(value.strip())


def _assign(data: dict[str, Any], parts: list[str], value: Any, shown: str) -> None:
    node = data
    for part in parts[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ConfigError(shown, f"{part!r} is a value, not a table")
        node = child
    node[parts[-1]] = copy.deepcopy(value)


def set_key(table: dict[str, Any], path: str, value: Any) -> None:
    """Set the dotted key ``path`` of a raw config dict to ``value``, creating the tables on the way."""
    _assign(table, path.split("."), value, path)


def apply_overrides(raw: dict[str, Any], assignments: list[str]) -> dict[str, Any]:
    """Apply ``key.path=value`` assignments to a raw config dict (before validation)."""
    data = copy.deepcopy(raw)
    for assignment in assignments:
        parts, value = split_assignment(assignment)
        _assign(data, parts, value, ".".join(parts))
    return data


def base_overrides(assignments: list[str]) -> list[tuple[list[str], Any]]:
    """The assignments that must be applied to every merged case, in order: those to a base section
    (``run.iterations=2``: every case, over the case's own value) and those to one case
    (``cases.reset.run.iterations=3``: that case, over a base assignment)."""
    out = []
    for assignment in assignments:
        parts, value = split_assignment(assignment)
        if (parts[0] in SECTIONS and len(parts) > 1) or (parts[0] == "cases" and len(parts) > 3):
            out.append((parts, value))
    return out


def check_case_names(raw: dict[str, Any], assignments: list[str]) -> None:
    """Every ``--set cases.<name>…`` names a case of the config (a mistyped name would add a case of defaults)."""
    cases = raw.get("cases", {"main": {}})
    names = list(cases) if isinstance(cases, dict) else []
    for assignment in assignments:
        parts, _ = split_assignment(assignment)
        if parts[0] == "cases" and len(parts) > 1 and names and parts[1] not in names:
            raise ConfigError(f"cases.{parts[1]}", f"no such case{_suggest(parts[1], names)}; the config's cases: "
                                                   f"{', '.join(names)} (a case is added in the config file)")


def _apply_to_case(merged: dict[str, Any], base: dict[str, Any], overrides: list[tuple[list[str], Any]],
                   name: str) -> dict[str, Any]:
    """The ``--set`` assignments applied to one merged case: the base ones (unless the case replaced that section
    with another kind), then the ones to this case, so that the more specific one wins."""
    prefix = f"cases.{name}"
    for parts, value in overrides:
        if parts[0] == "cases":
            continue
        section = parts[0]
        if section in KIND_SECTIONS and parts[1:] != ["kind"] \
                and _kind_of_table(section, base.get(section)) != _kind_of_table(section, merged.get(section)):
            continue
        _assign(merged, parts, value, f"{prefix}.{'.'.join(parts)}")
    for parts, value in overrides:
        if parts[0] == "cases" and parts[1] == name:
            _assign(merged, parts[2:], value, ".".join(parts))
    return merged


_DEFAULT_KINDS = {"plant": "two_link", "trajectory": "sine_cubed", "controller": "rlc"}


def _kind_of_table(section: str, table: Any) -> Any:
    if isinstance(table, dict) and "kind" in table:
        return table["kind"]
    return _DEFAULT_KINDS.get(section)


def resolve(raw: dict[str, Any], *, overrides: list[tuple[list[str], Any]] | None = None,
            base_dir: str | Path | None = None) -> ExperimentConfig:
    """Validate a raw config dict into an :class:`ExperimentConfig` (cases merged onto the base).

    ``overrides`` (:func:`base_overrides`) are applied to every merged case, over the case's own values;
    ``base_dir`` is the folder a ``plant.system = "file.py:..."`` path is relative to (the config file's).

    Raises
    ------
    ConfigError
        With the key path of the first problem.
    """
    try:
        return _resolve(raw, overrides or [], Path(base_dir) if base_dir is not None else None)
    except RecursionError:
        raise ConfigError("", "the config is nested too deeply") from None


def _resolve(raw: dict[str, Any], overrides: list[tuple[list[str], Any]], base_dir: Path | None) -> ExperimentConfig:
    allowed = {"name", "description", "seed", "cases", *SECTIONS}
    for name in raw:
        if name not in allowed:
            raise ConfigError(_key_text(name), f"unknown key{_suggest(name, allowed)}; the top level takes "
                                            f"{sorted(allowed)}")
    base = {name: raw[name] for name in SECTIONS if name in raw}
    for name, value in base.items():
        if not isinstance(value, dict):
            raise ConfigError(name, "must be a table")
    cases_raw = raw.get("cases", {"main": {}})
    if not isinstance(cases_raw, dict) or not cases_raw:
        raise ConfigError("cases", "must be a non-empty table of named cases")
    cases: dict[str, CaseConfig] = {}
    for name, override in cases_raw.items():
        if not isinstance(name, str) or not CASE_NAME.match(name):
            raise ConfigError(f"cases.{_key_text(name)}", "a case name is a plain folder name: letters, digits, '_', '-' "
                                                       "and '.', up to 100, starting with a letter or digit")
        if not isinstance(override, dict):
            raise ConfigError(f"cases.{name}", "must be a table")
        for section in override:
            if section not in SECTIONS:
                raise ConfigError(f"cases.{name}.{_key_text(section)}",
                                  f"unknown key{_suggest(section, SECTIONS)}; a case overrides {list(SECTIONS)}")
        merged = _apply_to_case(_deep_merge(base, override, top=True), base, overrides, name)
        try:
            case = CaseConfig.model_validate(merged)
        except ValidationError as error:
            raise _format_validation(f"cases.{name}", error) from None
        cases[name] = _with_system_path(case, base_dir)
    try:
        return ExperimentConfig.model_validate(
            {"name": raw.get("name", "experiment"), "description": raw.get("description", ""),
             "seed": raw.get("seed", 0), "cases": cases}
        )
    except ValidationError as error:
        raise _format_validation("", error) from None


def _with_system_path(case: CaseConfig, base_dir: Path | None) -> CaseConfig:
    """A case whose ``plant.system = "file.py:attribute"`` names the file by its absolute path (a relative one
    is relative to ``base_dir``, the config file's folder)."""
    reference = getattr(case.plant, "system", None)
    module, sep, attribute = (reference or "").rpartition(":")
    if not sep or not module.endswith(".py"):
        return case
    path = Path(module)
    if not path.is_absolute():
        path = (base_dir if base_dir is not None else Path.cwd()) / path
    plant = case.plant.model_copy(update={"system": f"{path.resolve()}:{attribute}"})
    return case.model_copy(update={"plant": plant})


def read_toml(path: str | Path) -> dict[str, Any]:
    """Parse a TOML file; any problem (missing, a folder, not UTF-8, bad syntax, nested too deeply) becomes a
    :class:`ConfigError` naming the file and, for syntax, the line."""
    path = Path(path)
    shown = _key_text(path) if len(str(path)) <= 60 else str(path)
    try:
        with path.open("rb") as stream:
            return tomllib.load(stream)
    except FileNotFoundError:
        raise ConfigError(shown, "no such config file") from None
    except IsADirectoryError:
        raise ConfigError(shown, "is a folder, not a config file") from None
    except UnicodeDecodeError as error:
        raise ConfigError(shown, f"not UTF-8 text (byte {error.start}: {error.reason}); a config is a UTF-8 TOML "
                                 "file") from None
    except tomllib.TOMLDecodeError as error:
        raise ConfigError(shown, f"not valid TOML: {error}") from None
    except RecursionError:
        raise ConfigError(shown, "not a usable config: nested too deeply") from None
    except (OSError, ValueError) as error:
        raise ConfigError(shown, f"cannot read the config: {getattr(error, 'strerror', None) or error}") from None


def default_raw() -> dict[str, Any]:
    """The embedded default: the paper's Section 6 experiment."""
    text = resources.files("rlc.experiments").joinpath("defaults/paper.toml").read_text(encoding="utf-8")
    return tomllib.loads(text)


def load(path: str | Path | None = None, *, overrides: list[str] | None = None) -> ExperimentConfig:
    """Read, override and validate a config (the embedded paper experiment when ``path`` is None).

    An override of a base key (``run.iterations=2``) applies to every case, over the case's own value; one of a
    case's key (``cases.reset.run.iterations=2``) to that case only.
    """
    raw = default_raw() if path is None else read_toml(path)
    assignments = overrides or []
    check_case_names(raw, assignments)
    overrides = base_overrides(assignments)
    try:
        return resolve(apply_overrides(raw, assignments), overrides=overrides,
                       base_dir=None if path is None else Path(path).resolve().parent)
    except ConfigError as error:
        raise as_typed(error, overrides) from None


def as_typed(error: ConfigError, overrides: list[tuple[list[str], Any]]) -> ConfigError:
    """``error`` named by the ``--set`` key the user typed, where a base assignment (applied to every case) caused
    it: ``--set run.iteration (every case): unknown key ...`` rather than a case's path they never wrote."""
    parts = error.path.split(".")
    if len(parts) < 3 or parts[0] != "cases":
        return error
    within = parts[2:]
    if any(parts[:len(typed)] == typed for typed, _ in overrides):
        return error  # a --set of this case's own key is the later one: the case's path is what was typed
    for typed, _ in overrides:
        if typed[0] != "cases" and within[:len(typed)] == typed:
            return ConfigError(f"--set {'.'.join(within)} (every case; first refused in {parts[1]!r})", error.reason)
    return error
