"""Controllers built from a partition: the RLC law (eqs. 11, 12, 17, 20, 34)."""

from rlc.control.rlc import LEARNING_LAWS, RLCController, RLCGains

__all__ = ["LEARNING_LAWS", "RLCController", "RLCGains"]
