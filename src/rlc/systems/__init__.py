"""Systems of the class (22) (Section 5): a description bundles truth, designer knowledge and a state box.

Shipped examples: :mod:`rlc.systems.motor_link` (third order, one input, state-dependent input gain) and
:mod:`rlc.systems.coupled_stage` (two channels, second order, periodic parameters, aperiodic disturbance).
"""

from rlc.systems.system import NormalFormSystem

__all__ = ["NormalFormSystem"]
