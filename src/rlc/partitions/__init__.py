"""Knowledge: the inverse-dynamics partition ``u = A(x̄,t) γ(t) + g − M σ̇`` (eqs. 7–10, 24–28)."""

from rlc.partitions.base import Partition
from rlc.partitions.two_link import TwoLinkPartition

__all__ = ["Partition", "TwoLinkPartition"]
