"""rlc — robust learning control for robot manipulators and a class of nonlinear systems.

Implements Xu, Viswanathan & Qu, "Robust learning control for robotic manipulators with an extension to a
class of non-linear systems", Int. J. Control 73(10), 2000: the inverse-dynamics partition (eqs. 7–10), the
learning law (eqs. 12, 20), the robust law (eqs. 17, 21, 34) and the three run modes (Theorems 1–3).
"""

import importlib

__version__ = "0.1.0"

_EXPORTS = {
    "Actuator": "rlc.actuation",
    "Align": "rlc.sim.modes",
    "ControllerSpec": "rlc.control.base",
    "FourierTrajectory": "rlc.trajectory",
    "KeepEvery": "rlc.sim.keep",
    "KeepLogSpaced": "rlc.sim.keep",
    "OnlineController": "rlc.control.online",
    "PerfectSensor": "rlc.sensing",
    "RLCGains": "rlc.control.rlc",
    "Repetitive": "rlc.sim.modes",
    "Reset": "rlc.sim.modes",
    "RunStart": "rlc.sim.runner",
    "SimulationOptions": "rlc.sim.runner",
    "SineCubedTrajectory": "rlc.trajectory",
    "SlidingSurface": "rlc.surface",
    "Truth": "rlc.truth",
    "TwoLinkArm": "rlc.plants.two_link",
    "TwoLinkParameters": "rlc.plants.two_link",
    "TwoLinkPartition": "rlc.partitions.two_link",
    "classify": "rlc.trajectory",
    "simulate": "rlc.sim.runner",
    "two_link_truth": "rlc.diagnostics",
}
"""Where each name of the package's surface lives: imported on first use, so that ``import rlc`` (and the
``rlc`` command) does not load the compiled kernels until a simulation needs them."""


def __getattr__(name: str) -> object:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'rlc' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = [
    "Actuator",
    "Align",
    "ControllerSpec",
    "FourierTrajectory",
    "KeepEvery",
    "KeepLogSpaced",
    "OnlineController",
    "PerfectSensor",
    "RLCGains",
    "Repetitive",
    "Reset",
    "RunStart",
    "SimulationOptions",
    "SineCubedTrajectory",
    "SlidingSurface",
    "Truth",
    "TwoLinkArm",
    "TwoLinkParameters",
    "TwoLinkPartition",
    "classify",
    "simulate",
    "two_link_truth",
]
