"""rlc — robust learning control for robot manipulators and a class of nonlinear systems.

Implements Xu, Viswanathan & Qu, "Robust learning control for robotic manipulators with an extension to a
class of non-linear systems", Int. J. Control 73(10), 2000: the inverse-dynamics partition (eqs. 7–10), the
learning law (eqs. 12, 20), the robust law (eqs. 17, 21, 34) and the three run modes (Theorems 1–3).
"""

from rlc.actuation import Actuator
from rlc.control.base import ControllerSpec
from rlc.control.online import OnlineController
from rlc.control.rlc import RLCGains
from rlc.diagnostics import two_link_truth
from rlc.partitions.two_link import TwoLinkPartition
from rlc.plants.two_link import TwoLinkArm, TwoLinkParameters
from rlc.sensing import PerfectSensor
from rlc.sim.keep import KeepEvery, KeepLogSpaced
from rlc.sim.modes import Align, Repetitive, Reset
from rlc.sim.runner import RunStart, SimulationOptions, simulate
from rlc.surface import SlidingSurface
from rlc.trajectory import FourierTrajectory, SineCubedTrajectory, classify
from rlc.truth import Truth

__version__ = "0.1.0"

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
