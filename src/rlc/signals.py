"""Names and units of a plant's signals: the tracked output ``x_1``, its derivatives, the input and σ.

A plant of order m with n channels has the state ``x̄ = [x_1, ..., x_m]`` where ``x_{j+1} = ẋ_j``. Its
:class:`Signals` name each channel of ``x_1`` and of the input ``u`` and give their units; every other name and
unit follows: the j-th state block has the unit of ``x_1`` per ``s^(j−1)``, and σ (eq. 5/23, ``c_m = 1``) has
the unit of ``x_m``. Storage (``units`` attributes), figures, the progress bar and the report all read them, so a
third-order motor system says volts and rad/s², a carriage says m and N, an arm says rad and N·m.
"""

from __future__ import annotations

from dataclasses import dataclass

from rlc.errors import ShapeError


def _per_second(unit: str, power: int) -> str:
    """``unit`` divided by ``s^power`` (``rad``, ``rad/s``, ``rad/s²``, ``rad/s^3``)."""
    if power == 0:
        return unit
    suffix = {1: "s", 2: "s²"}.get(power, f"s^{power}")
    return f"{unit}/{suffix}"


def ascii_unit(unit: str) -> str:
    """An ASCII spelling of ``unit`` for readers that show only ASCII (HDF5 attributes in MATLAB): ``N*m``."""
    return unit.replace("·", "*").replace("²", "^2").replace("³", "^3").replace("γ", "gamma")


@dataclass(frozen=True)
class Signals:
    """Names and units of one plant's signals.

    Attributes
    ----------
    outputs : tuple of str
        Name of each channel of ``x_1`` (the tracked variable), length n: ``("q1", "q2")``.
    output_units : tuple of str
        Unit of each channel of ``x_1``: ``("rad", "rad")``.
    inputs : tuple of str
        Name of each input channel, length n: ``("u1", "u2")``.
    input_units : tuple of str
        Unit of each input channel: ``("N·m", "N·m")``.
    order : int
        m, the number of state blocks.
    """

    outputs: tuple[str, ...]
    output_units: tuple[str, ...]
    inputs: tuple[str, ...]
    input_units: tuple[str, ...]
    order: int

    def __post_init__(self) -> None:
        n = len(self.outputs)
        for name in ("output_units", "inputs", "input_units"):
            if len(getattr(self, name)) != n:
                raise ShapeError(f"signals: {name} needs {n} entries (one per channel), got {len(getattr(self, name))}")
        if self.order < 1:
            raise ShapeError(f"signals: order must be >= 1, got {self.order}")

    @classmethod
    def uniform(cls, n_channels: int, *, order: int, output: str, output_unit: str, input: str,
                input_unit: str) -> "Signals":
        """Channels named ``<output>1..n`` and ``<input>1..n`` that share one output unit and one input unit."""
        return cls(tuple(f"{output}{j + 1}" for j in range(n_channels)), (output_unit,) * n_channels,
                   tuple(f"{input}{j + 1}" for j in range(n_channels)), (input_unit,) * n_channels, order)

    @property
    def n_channels(self) -> int:
        """n."""
        return len(self.outputs)

    def state_names(self) -> tuple[str, ...]:
        """Name of every state entry, block by block: ``q1, q2, q1', q2'`` (a prime per derivative)."""
        return tuple(name + "'" * j for j in range(self.order) for name in self.outputs)

    def state_units(self) -> tuple[str, ...]:
        """Unit of every state entry: ``rad, rad, rad/s, rad/s``."""
        return tuple(_per_second(unit, j) for j in range(self.order) for unit in self.output_units)

    def sigma_units(self) -> tuple[str, ...]:
        """Unit of each channel of σ: the unit of ``x_m``."""
        return tuple(_per_second(unit, self.order - 1) for unit in self.output_units)

    def error_unit(self) -> str:
        """The unit of the tracking error if every channel shares it, else ``"mixed units"``."""
        return _common(self.output_units)

    def input_unit(self) -> str:
        """The input unit if every channel shares it, else ``"mixed units"``."""
        return _common(self.input_units)

    def sigma_unit(self) -> str:
        """The unit of σ if every channel shares it, else ``"mixed units"``."""
        return _common(self.sigma_units())


def _common(units: tuple[str, ...]) -> str:
    return units[0] if len(set(units)) == 1 else "mixed units"
