"""Build the library objects of one case from its validated config, with key paths on every error.

This is where combinations are checked: the surface must be Hurwitz (``partition.c1``), the trajectory must
fit the mode (``run.mode``), the period must be a whole number of samples (``run.sample_period_s``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from rlc.control.base import ControllerSpec
from rlc.control.baselines import ILCGains, TwoLinkAdaptive, TwoLinkComputedTorque
from rlc.control.rlc import RLCGains
from rlc.diagnostics import Truth, two_link_truth
from rlc.errors import RLCError
from rlc.experiments.schema import CaseConfig, ConfigError
from rlc.partitions.two_link import TwoLinkPartition
from rlc.plants.two_link import TorqueDisturbance, TwoLinkArm, TwoLinkParameters
from rlc.sim.runner import SimulationOptions
from rlc.surface import SlidingSurface
from rlc.trajectory import FourierTrajectory, SineCubedTrajectory, Trajectory, require_category


@dataclass(frozen=True)
class CaseSetup:
    """Everything :func:`rlc.simulate` needs for one case."""

    plant: TwoLinkArm
    partition: TwoLinkPartition
    trajectory: Trajectory
    controller: ControllerSpec
    options: SimulationOptions
    truth: Truth | None
    initial_state_error: Callable[[int], np.ndarray] | np.ndarray | None
    n_samples: int


@contextmanager
def _at(path: str) -> Iterator[None]:
    """Re-raise library errors as :class:`ConfigError` at ``path``."""
    try:
        yield
    except (RLCError, ValueError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(path, str(error)) from None


def build_case(name: str, case: CaseConfig, *, seed: int) -> CaseSetup:
    """Turn ``case`` into plant, partition, trajectory, gains and options; check the combinations."""
    prefix = f"cases.{name}"
    with _at(f"{prefix}.plant"):
        parameters = TwoLinkParameters(friction=case.plant.friction, **case.plant.parameters.model_dump())
        scaled = {key: getattr(parameters, key) * factor for key, factor in case.plant.true_scale.items()}
        d = case.disturbance
        plant = TwoLinkArm(
            parameters.with_changes(**scaled),
            disturbance=TorqueDisturbance(d.torque_amplitude, d.torque_frequency_hz, d.torque_repeatable, seed),
        )
    with _at(f"{prefix}.partition.c1"):
        SlidingSurface((case.partition.c1,))
    with _at(f"{prefix}.partition"):
        lam = None if case.partition.lambda_max == "model" else case.partition.lambda_max
        partition = TwoLinkPartition.from_model(
            parameters, c1=case.partition.c1, lambda_max=lam, extra_disturbance=case.partition.extra_disturbance_bound
        )
    with _at(f"{prefix}.trajectory"):
        t = case.trajectory
        if t.kind == "sine_cubed":
            trajectory: Trajectory = SineCubedTrajectory(
                tuple(np.deg2rad(t.amplitude_deg)), t.offset_rad, t.duration_s, t.periodic_extension
            )
        else:
            if not t.cosine_rad or not t.sine_rad:
                raise ConfigError(f"{prefix}.trajectory", "kind 'fourier' needs cosine_rad and sine_rad")
            trajectory = FourierTrajectory(
                tuple(map(tuple, t.cosine_rad)), tuple(map(tuple, t.sine_rad)), t.offset_rad, t.duration_s
            )
    with _at(f"{prefix}.controller"):
        controller = build_controller(case, parameters, partition)
    with _at(f"{prefix}.run"):
        r = case.run
        options = SimulationOptions(r.sample_period_s, r.substeps, r.state_limit, r.input_limit, r.torque_limit,
                                    r.limit_known)
    with _at(f"{prefix}.run.sample_period_s"):
        n_samples = options.samples_per_period(trajectory.duration)
    with _at(f"{prefix}.run.mode"):
        require_category(trajectory, mode=case.run.mode, order=plant.order)
    truth = two_link_truth(plant, partition, trajectory)
    return CaseSetup(plant, partition, trajectory, controller, options, truth, _initial_error(case, seed), n_samples)


def _nominal(parameters: TwoLinkParameters, model_error: float) -> TwoLinkParameters:
    """The designer's model with masses, inertias and friction scaled by ``1 + model_error``."""
    factor = 1.0 + model_error
    keys = ("m1", "m2", "inertia1", "inertia2", "f_c", "f_s", "f_v")
    return parameters.with_changes(**{key: getattr(parameters, key) * factor for key in keys})


def build_controller(case: CaseConfig, parameters: TwoLinkParameters, partition: TwoLinkPartition) -> ControllerSpec:
    """The control law of a case from its ``[controller]`` section and the nominal plant parameters."""
    c = case.controller
    if c.kind == "rlc":
        return RLCGains(c.beta_ff, c.beta_fb, c.switching, c.boundary_layer, c.learning_law, c.robust_part)
    if c.kind == "ilc":
        defaults = ILCGains()
        return ILCGains(defaults.kp if c.kp is None else c.kp, defaults.kd if c.kd is None else c.kd,
                        c.learn_p, c.learn_d, c.q_filter_hz)
    nominal = _nominal(parameters, c.model_error)
    if c.kind == "computed_torque":
        defaults = TwoLinkComputedTorque()
        return TwoLinkComputedTorque(nominal, defaults.kp if c.kp is None else c.kp,
                                     defaults.kd if c.kd is None else c.kd)
    defaults = TwoLinkAdaptive()
    return TwoLinkAdaptive(partition.surface.coefficients[0], defaults.kd if c.kd is None else c.kd,
                           c.adaptation_gain, nominal if c.initial == "nominal" else None, parameters.friction)


def _initial_error(case: CaseConfig, seed: int) -> Callable[[int], np.ndarray] | np.ndarray | None:
    fixed = case.disturbance.initial_state_error
    bound = case.disturbance.initial_state_error_bound
    if bound is None:
        return None if fixed is None else np.asarray(fixed, dtype=float)
    offset = np.zeros(4) if fixed is None else np.asarray(fixed, dtype=float)
    width = np.asarray(bound, dtype=float)

    def draw(iteration: int) -> np.ndarray:
        return offset + np.random.default_rng([seed, 1, iteration]).uniform(-width, width)

    return draw
