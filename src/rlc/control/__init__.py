"""Controllers built from a partition: the RLC law (eqs. 11, 12, 17, 20, 34) and the baselines."""

from rlc.control.base import ControllerSpec, OnlineController
from rlc.control.rlc import LEARNING_LAWS, RLCGains

__all__ = ["LEARNING_LAWS", "ControllerSpec", "OnlineController", "RLCGains"]
