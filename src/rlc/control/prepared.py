"""A control law prepared for a run: what it is told of the loop, its typed parameters and its state.

Both the compiled simulation (:func:`rlc.sim.runner.simulate`) and the online controller
(:class:`rlc.control.online.OnlineController`) start a law this way: the initial memory checked (shape, finite)
and copied, the sampled-data gain analysis of the task if the law's gains come from it, the
:class:`~rlc.control.base.LawContext`, the law's kernel parameters and its state around the memory. The
simulation needs nothing more; the online controller adds its safety checks and per-sample entry points.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from rlc.control.base import ControllerSpec, LawContext
from rlc.errors import ShapeError
from rlc.partitions.base import Partition
from rlc.validation import finite_array


@dataclass(frozen=True, eq=False)
class PreparedLaw:
    """A law with its context, typed parameters and state (which holds the memory the law learns in).

    Attributes
    ----------
    spec : ControllerSpec
    context : LawContext
    params : NamedTuple
        :meth:`ControllerSpec.kernel_params` of the context.
    state : NamedTuple
        :meth:`ControllerSpec.init_state` around the initial memory; its ``memory`` changes as the law learns.
    """

    spec: ControllerSpec
    context: LawContext
    params: NamedTuple
    state: NamedTuple

    @property
    def memory(self) -> np.ndarray:
        """The law's memory (its own array), shape :meth:`ControllerSpec.memory_shape`."""
        return self.state.memory

    def begin_period(self, *, continuing: bool) -> None:
        """Start a period (as :meth:`rlc.control.online.OnlineController.begin_period`): the law resets what
        belongs to one period unless ``continuing``."""
        self.spec.begin_period(self.state, continuing=continuing)


def checked_memory(name: str, memory: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """A finite float copy of ``memory`` of shape ``shape``; ShapeError or NonFiniteError naming ``name``."""
    memory = np.asarray(memory, dtype=float)
    if memory.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {memory.shape}")
    return finite_array(name, memory).copy()


def prepare_law(spec: ControllerSpec, partition: Partition, *, n_samples: int, sample_period: float,
                known_limit: np.ndarray, known_delay: int = 0, memory: np.ndarray | None = None,
                reference: np.ndarray | None = None, memory_buffer: np.ndarray | None = None) -> PreparedLaw:
    """The law ``spec`` prepared for periods of ``n_samples`` samples of ``sample_period`` s.

    Parameters
    ----------
    spec : ControllerSpec
    partition : Partition
        What the law knows.
    n_samples : int
        Samples per period N.
    sample_period : float
        ``T_s``, s.
    known_limit : ndarray, shape (n,)
        The actuator limit the law knows (``inf`` where none), in the input's unit.
    known_delay : int
        Samples of delay between command and measurement the law knows of.
    memory : ndarray, optional
        Initial memory (checked and copied); the law's initial memory by default.
    reference : ndarray, shape (N+1, (m+1) n), optional
        The task, for laws whose gains come from the sampled-data analysis (``spec.needs_analysis``).
    memory_buffer : ndarray, optional
        An array of the memory's shape to learn in (filled with the initial memory): shared memory that another
        process checkpoints, say.
    """
    shape = spec.memory_shape(n_samples, partition)
    initial = spec.initial_memory(n_samples, partition) if memory is None else checked_memory("memory", memory, shape)
    if memory_buffer is not None:
        if memory_buffer.shape != shape or memory_buffer.dtype != np.float64 \
                or not memory_buffer.flags.c_contiguous or not memory_buffer.flags.writeable:
            raise ShapeError(f"memory_buffer must be a writeable C-contiguous float64 array of shape {shape}, got "
                             f"{memory_buffer.dtype} {memory_buffer.shape}")
        memory_buffer[...] = initial
        initial = memory_buffer
    analysis = None
    if spec.needs_analysis and reference is not None:
        analysis = spec.gain_analysis(partition, reference, sample_period=sample_period, delay=float(known_delay))
    context = LawContext(sample_period, n_samples, known_limit, int(known_delay), analysis)
    return PreparedLaw(spec, context, spec.kernel_params(context, partition),
                       spec.init_state(initial, partition, context))
