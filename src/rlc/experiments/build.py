"""Build the library objects of one case from its validated config, with key paths on every error.

This is where combinations are checked: the surface must be Hurwitz (``partition.c1``), the trajectory must
fit the mode (``run.mode``), the period must be a whole number of samples (``run.sample_period_s``), and every
per-channel key (``actuator.torque_limit``, ``disturbance.initial_state_error``, ...) must have the plant's
number of channels or states.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rlc.actuation import Actuator, per_channel
from rlc.control.base import ControllerSpec
from rlc.control.rlc import RLCGains
from rlc.errors import RLCError
from rlc.experiments.estimate import check_memory, check_samples, keep_policy, kept_count, run_bytes
from rlc.experiments.schema import CaseConfig, ConfigError
from rlc.partitions.base import Partition
from rlc.plants.base import Plant
from rlc.sensing import EncoderSensor, PerfectSensor, Sensor
from rlc.sim.keep import KeepPolicy
from rlc.sim.modes import MODES, Mode
from rlc.sim.runner import SimulationOptions
from rlc.surface import SlidingSurface
from rlc.trajectory import FourierTrajectory, SineCubedTrajectory, Trajectory, check_channels, require_category
from rlc.truth import Truth


@dataclass(frozen=True)
class CaseSetup:
    """Everything :func:`rlc.simulate` needs for one case (see :meth:`simulate_kwargs`)."""

    plant: Plant
    partition: Partition
    trajectory: Trajectory
    controller: ControllerSpec
    mode: Mode
    options: SimulationOptions
    sensor: Sensor
    actuator: Actuator
    truth: Truth | None
    keep: KeepPolicy
    n_samples: int

    def simulate_kwargs(self) -> dict[str, object]:
        """The keyword arguments of :func:`rlc.simulate` for this case (all but ``iterations`` and ``start``)."""
        return {"controller": self.controller, "mode": self.mode, "options": self.options, "sensor": self.sensor,
                "actuator": self.actuator, "truth": self.truth, "keep": self.keep}


@contextmanager
def _at(path: str) -> Iterator[None]:
    """Re-raise library errors as :class:`ConfigError` at ``path``."""
    try:
        yield
    except ConfigError as error:
        if error.path.startswith("cases.") or error.path.startswith("--"):
            raise
        raise ConfigError(f"{path}.{error.path}" if error.path else path, error.reason) from None
    except (RLCError, ValueError) as error:
        raise ConfigError(path, str(error)) from None


def build_case(name: str, case: CaseConfig, *, seed: int) -> CaseSetup:
    """Turn ``case`` into plant, partition, trajectory, controller, mode and options; check the combinations."""
    prefix = f"cases.{name}"
    check_samples(prefix, case)
    with _at(f"{prefix}.partition.{'coefficients' if case.partition.coefficients is not None else 'c1'}"):
        surface = SlidingSurface(tuple(case.partition.coefficients or (case.partition.c1,)))
    with _at(f"{prefix}.trajectory"):
        trajectory = build_trajectory(case)
    kind = case.plant.kind
    if kind == "normal_form":
        plant, partition, truth, controller = _normal_form(prefix, case, surface, trajectory)
    elif kind == "serial":
        from rlc.experiments.serial import build_serial

        plant, partition, truth, controller = build_serial(
            prefix, case, surface, trajectory, at=_at, controller=lambda p: build_controller(case, None, p))
    else:
        plant, partition, truth, controller = _two_link(prefix, case, surface, trajectory, seed)
    with _at(f"{prefix}.trajectory"):
        check_channels(trajectory, plant.n_channels)
    with _at(f"{prefix}.run"):
        r = case.run
        options = SimulationOptions(r.sample_period_s, r.substeps, r.state_limit, r.input_limit)
    a = case.actuator
    for name in ("torque_limit", "rate_limit"):
        with _at(f"{prefix}.actuator.{name}"):
            per_channel(name, getattr(a, name), plant.n_channels)
    with _at(f"{prefix}.actuator"):
        actuator = Actuator(_tuple(a.torque_limit), a.limit_known, a.delay_samples, a.delay_known,
                            _tuple(a.rate_limit), a.lag_s)
    with _at(f"{prefix}.sensor"):
        sensor = _sensor(case, plant.n_channels, seed)
    with _at(f"{prefix}.run.sample_period_s"):
        n_samples = options.samples_per_period(trajectory.duration)
    with _at(f"{prefix}.run.mode"):
        require_category(trajectory, mode=case.run.mode, order=plant.order)
    with _at(f"{prefix}.disturbance"):
        mode = MODES[case.run.mode](initial_error=_initial_error(case, seed, plant.state_dim, prefix))
    if kind == "normal_form":
        from rlc.systems.assumptions import require_assumptions

        with _at(f"{prefix}.plant.system"):
            require_assumptions(load_system(case.plant.system), mode=case.run.mode, period=trajectory.duration)
    keep = keep_policy(case)
    with _at(f"{prefix}.controller"):
        memory_size = int(np.prod(controller.memory_shape(n_samples, partition)))
    kept = kept_count(keep, case.run.iterations)
    check_memory(prefix, kept=kept, iterations=case.run.iterations, estimate=run_bytes(
        n_samples=n_samples, state_dim=plant.state_dim, n_channels=plant.n_channels, memory_size=memory_size,
        n_learned=partition.n_learned, kept=kept, iterations=case.run.iterations))
    return CaseSetup(plant, partition, trajectory, controller, mode, options, sensor, actuator, truth, keep,
                     n_samples)


def _tuple(value: float | list[float] | None) -> tuple[float, ...] | None:
    return None if value is None else tuple(np.atleast_1d(value).astype(float))


def _sensor(case: CaseConfig, n_channels: int, seed: int) -> Sensor:
    """The case's sensor: exact unless a ``[sensor]`` key is set; per-channel keys checked against n."""
    s = case.sensor
    if s.is_perfect():
        return PerfectSensor()
    for name in ("resolution", "position_noise", "velocity_noise"):
        value = np.atleast_1d(getattr(s, name))
        if value.size not in (1, n_channels):
            raise ConfigError(name, f"needs 1 or {n_channels} entries (one per channel), got {value.size}")
    return EncoderSensor(_tuple(s.resolution), _tuple(s.position_noise), _tuple(s.velocity_noise), s.velocity,
                         s.velocity_cutoff_hz, s.delay_samples, s.delay_known, seed)


def build_trajectory(case: CaseConfig) -> Trajectory:
    """The desired trajectory of a case."""
    t = case.trajectory
    offset = tuple(t.offset if t.offset is not None else t.offset_rad)
    if t.kind == "sine_cubed":
        amplitude = tuple(t.amplitude) if t.amplitude is not None else tuple(np.deg2rad(t.amplitude_deg))
        return SineCubedTrajectory(amplitude, offset, t.duration_s, t.periodic_extension)
    if not t.cosine_rad or not t.sine_rad:
        raise ConfigError("", "kind 'fourier' needs cosine_rad and sine_rad")
    return FourierTrajectory(tuple(map(tuple, t.cosine_rad)), tuple(map(tuple, t.sine_rad)), offset, t.duration_s)


def system_file(case: CaseConfig) -> Path | None:
    """The Python file a normal-form case's ``plant.system = "file.py:attribute"`` names, or None."""
    reference = getattr(case.plant, "system", None)
    if not reference:
        return None
    module_name = reference.rpartition(":")[0]
    return Path(module_name) if module_name.endswith(".py") else None


def load_system(reference: str):
    """The :class:`~rlc.systems.NormalFormSystem` named by ``'package.module:attribute'`` or ``'file.py:attribute'``.

    A file is imported as the module named by its stem (``msd.py`` as ``msd``) with its folder on ``sys.path``,
    as ``import msd`` would: its Numba cache then serves both orders (``rlc run`` first, or a Python session
    that imports it first). Loading a file runs its code, like any import.
    """
    from rlc.systems.system import NormalFormSystem

    module_name, sep, attribute = reference.rpartition(":")
    if not sep or not module_name or not attribute:
        raise ConfigError("", f"expected 'module:attribute' or 'file.py:attribute', got {reference!r}")
    try:
        module = _import_file(Path(module_name)) if module_name.endswith(".py") else importlib.import_module(module_name)
    except ImportError as error:
        raise ConfigError("", f"cannot import {module_name!r}: {error}") from None
    except ConfigError:
        raise
    except Exception as error:  # the user's module failed while it ran
        raise ConfigError("", f"importing {module_name!r} failed: {type(error).__name__}: {error}") from None
    system = getattr(module, attribute, None)
    if not isinstance(system, NormalFormSystem):
        raise ConfigError("", f"{reference!r} is not a NormalFormSystem (got {type(system).__name__})")
    return system


def _import_file(path: Path):
    """Import the Python file ``path`` as the module of its stem (see :func:`load_system`)."""
    path = path.resolve()
    if not path.is_file():
        raise ConfigError("", f"no such file {path}")
    name = path.stem
    if not name.isidentifier():
        raise ConfigError("", f"{path.name}: a system file's name must be a Python module name (letters, digits, '_')")
    loaded = sys.modules.get(name)
    if loaded is not None:
        if Path(getattr(loaded, "__file__", "") or "").resolve() == path:
            return loaded
        raise ConfigError("", f"cannot import {path} as module {name!r}: another module of that name is already "
                              f"imported (from {getattr(loaded, '__file__', 'built in')}); rename the file")
    folder = str(path.parent)
    if folder not in sys.path:
        sys.path.insert(0, folder)
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        sys.modules.pop(name, None)
        raise
    return module


def _normal_form(prefix: str, case: CaseConfig, surface: SlidingSurface, trajectory: Trajectory):
    with _at(f"{prefix}.plant.system"):
        system = load_system(case.plant.system)
    with _at(f"{prefix}.partition.coefficients"):
        partition = system.partition(surface)
    if case.disturbance.torque_amplitude is not None:
        raise ConfigError(f"{prefix}.disturbance.torque_amplitude",
                          "a normal-form system carries its disturbance in its own d")
    with _at(f"{prefix}.controller"):
        controller = build_controller(case, None, partition)
    return system.plant(), partition, system.truth(partition, trajectory), controller


def _two_link(prefix: str, case: CaseConfig, surface: SlidingSurface, trajectory: Trajectory, seed: int):
    from rlc.diagnostics import two_link_truth
    from rlc.partitions.two_link import TwoLinkPartition
    from rlc.plants.two_link import TorqueDisturbance, TwoLinkArm, TwoLinkParameters

    with _at(f"{prefix}.plant"):
        parameters = TwoLinkParameters(friction=case.plant.friction, **case.plant.parameters.model_dump())
        scaled = {name: getattr(parameters, name) * factor for name, factor in case.plant.true_scale.items()}
    d = case.disturbance
    with _at(f"{prefix}.disturbance.torque_amplitude"):
        amplitude = (0.0, 0.0) if d.torque_amplitude is None else tuple(d.torque_amplitude)
        if len(amplitude) != 2:
            raise ConfigError("", f"needs 2 entries (one per joint), got {len(amplitude)}")
        disturbance = TorqueDisturbance(amplitude, d.torque_frequency_hz, d.torque_repeatable, seed)
    with _at(f"{prefix}.plant"):
        plant = TwoLinkArm(parameters.with_changes(**scaled), disturbance=disturbance)
    with _at(f"{prefix}.partition"):
        p = case.partition
        lam = None if p.lambda_max == "model" else tuple(p.lambda_max)
        if len(p.extra_disturbance_bound) != 2:
            raise ConfigError("extra_disturbance_bound", f"needs 2 entries, got {len(p.extra_disturbance_bound)}")
        partition = TwoLinkPartition.from_model(parameters, c1=surface.coefficients[0], lambda_max=lam,
                                                extra_disturbance=tuple(p.extra_disturbance_bound))
    with _at(f"{prefix}.controller"):
        controller = build_controller(case, parameters, partition)
    return plant, partition, two_link_truth(plant, partition, trajectory), controller


def _nominal(parameters, model_error: float):
    """The designer's model with masses, inertias and friction scaled by ``1 + model_error``."""
    factor = 1.0 + model_error
    names = ("m1", "m2", "inertia1", "inertia2", "f_c", "f_s", "f_v")
    return parameters.with_changes(**{name: getattr(parameters, name) * factor for name in names})


def build_controller(case: CaseConfig, parameters, partition: Partition) -> ControllerSpec:
    """The control law of a case from its ``[controller]`` section and the nominal plant parameters."""
    c = case.controller
    if c.kind == "rlc":
        return RLCGains(c.beta_ff, c.beta_fb, c.switching, c.boundary_layer, c.learning_law, c.robust_part,
                        c.gain_scaling, c.q_filter_hz, c.forgetting)
    from rlc.control.baselines import ILCGains, TwoLinkAdaptive, TwoLinkComputedTorque  # 10 ms an RLC run spares

    if c.kind == "ilc":
        return ILCGains(c.kp, c.kd, c.learn_p, c.learn_d, c.q_filter_hz)
    if parameters is None:
        raise ConfigError("kind", f"{c.kind!r} is built for the two-link arm")
    nominal = _nominal(parameters, c.model_error)
    if c.kind == "computed_torque":
        return TwoLinkComputedTorque(nominal, c.kp, c.kd)
    return TwoLinkAdaptive(partition.surface.coefficients[0], c.kd, c.adaptation_gain,
                           nominal if c.initial == "nominal" else None, parameters.friction)


def _initial_error(case: CaseConfig, seed: int, nx: int, prefix: str) -> Callable[[int], np.ndarray] | np.ndarray | None:
    d = case.disturbance
    for name, value in (("initial_state_error", d.initial_state_error),
                        ("initial_state_error_bound", d.initial_state_error_bound)):
        if value is not None and len(value) != nx:
            raise ConfigError(f"{prefix}.disturbance.{name}",
                              f"needs {nx} entries (one per state, [x_1, ..., x_m] of every channel), got {len(value)}")
    fixed, bound = d.initial_state_error, d.initial_state_error_bound
    if bound is None:
        return None if fixed is None else np.asarray(fixed, dtype=float)
    offset = np.zeros(nx) if fixed is None else np.asarray(fixed, dtype=float)
    width = np.asarray(bound, dtype=float)

    def draw(iteration: int) -> np.ndarray:
        return offset + np.random.default_rng([seed, 1, iteration]).uniform(-width, width)

    return draw
