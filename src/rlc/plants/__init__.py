"""Truth models that the simulator integrates and the controller never sees."""

from rlc.plants.base import Plant
from rlc.plants.two_link import TwoLinkArm, TwoLinkParameters

__all__ = ["Plant", "TwoLinkArm", "TwoLinkParameters"]
