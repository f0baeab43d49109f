"""Truth models that the simulator integrates and the controller never sees."""

from rlc.plants.base import Plant
from rlc.plants.two_link import TorqueDisturbance, TwoLinkArm, TwoLinkParameters

__all__ = ["Plant", "TorqueDisturbance", "TwoLinkArm", "TwoLinkParameters"]
