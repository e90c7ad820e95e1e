"""Grids: axes of nodes (continuous, periodic continuous, discrete) and point <-> index maps.

A function on a grid is a tensor whose entry ``i`` is the function at the node values
``grid.values(i)``. Continuous axes are interpolated linearly between neighbouring nodes
(periodic axes wrap from the last node to the first); discrete axes are looked up exactly.
The axes themselves are :mod:`ttdp.tt.axis` (re-exported here).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .axis import CHECK_BLOCK, DEFAULT_DTYPE, Axis, OutOfRange

__all__ = ["Axis", "Grid", "OutOfRange"]


@dataclass(frozen=True)
class Grid:
    """A tensor-product grid: one :class:`Axis` per tensor dimension, in TT order."""

    axes: tuple[Axis, ...]

    def __post_init__(self) -> None:
        axes = tuple(self.axes)
        if len(axes) == 0:
            raise ValueError("argument 'axes': a grid needs at least one axis")
        for k, a in enumerate(axes):
            if not isinstance(a, Axis):
                raise TypeError(f"argument 'axes': entry {k} is {type(a).__name__}, expected Axis")
        object.__setattr__(self, "axes", axes)

    @classmethod
    def of(cls, *axes: Axis) -> Grid:
        """``Grid.of(ax0, ax1, ...)``."""
        return cls(tuple(axes))

    @property
    def d(self) -> int:
        return len(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(a.n for a in self.axes)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    @property
    def discrete_mask(self) -> tuple[bool, ...]:
        return tuple(a.is_discrete for a in self.axes)

    def __len__(self) -> int:
        return len(self.axes)

    def __getitem__(self, k: int | slice) -> Axis | Grid:
        if isinstance(k, slice):
            return Grid(self.axes[k])
        return self.axes[k]

    def __add__(self, other: Grid) -> Grid:
        """Concatenate two grids (e.g. state grid + action grid)."""
        if not isinstance(other, Grid):
            return NotImplemented
        return Grid(self.axes + other.axes)

    def _check_width(self, name: str, x: torch.Tensor) -> None:
        if not isinstance(x, torch.Tensor) or x.ndim != 2 or x.shape[1] != self.d:
            got = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ValueError(f"argument '{name}': expected shape (N, {self.d}), got {got}")

    def values(self, indices: torch.Tensor, *, dtype: torch.dtype | None = None) -> torch.Tensor:
        """Grid points at integer multi-indices.

        Args:
            indices: ``(N, d)`` long.
            dtype: float dtype of the result (float64 default).

        Returns:
            ``(N, d)`` float tensor on ``indices.device``.
        """
        self._check_width("indices", indices)
        if indices.is_floating_point() or indices.is_complex() or indices.dtype == torch.bool:
            raise TypeError(f"argument 'indices': expected an integer tensor, got {indices.dtype}")
        if indices.numel():
            upper = torch.tensor(self.shape, device=indices.device)
            if bool((indices < 0).any()) or bool((indices >= upper).any()):
                raise ValueError(
                    f"argument 'indices': entries must lie in [0, n_k) for shape {self.shape}"
                )
        cols = [a.values(indices[:, k], dtype=dtype) for k, a in enumerate(self.axes)]
        return torch.stack(cols, dim=1) if cols else indices.to(dtype or DEFAULT_DTYPE)

    def locate(
        self, points: torch.Tensor, out_of_range: OutOfRange = "clamp", *, name: str = "points"
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Interpolation neighbours for points.

        Args:
            points: ``(N, d)`` float (discrete axes carry their values).
            out_of_range: ``"clamp"`` or ``"raise"`` (see :meth:`Axis.locate`).
            name: argument name used in error messages.

        Returns:
            ``(i0, i1, w)`` each ``(N, d)``: long, long, float (dtype of ``points``).

        Raises:
            ValueError: NaN, a value outside the range with ``"raise"``, or (in both modes) a
                value on a discrete axis that is not one of its choices.
        """
        self._check_width(name, points)
        if not points.is_floating_point():
            raise TypeError(f"argument '{name}': expected a floating tensor, got {points.dtype}")
        if bool(torch.isnan(points).any()):
            bad = torch.isnan(points).nonzero()[0].tolist()
            raise ValueError(f"argument '{name}': NaN at row {bad[0]}, axis {bad[1]}")
        out = [a.locate(points[:, k], out_of_range, label=f"argument '{name}', column {k}")
               for k, a in enumerate(self.axes)]
        return (
            torch.stack([o[0] for o in out], 1),
            torch.stack([o[1] for o in out], 1),
            torch.stack([o[2] for o in out], 1),
        )

    def nearest_indices(
        self, points: torch.Tensor, out_of_range: OutOfRange = "clamp", *, name: str = "points"
    ) -> torch.Tensor:
        """``(N, d)`` float points -> ``(N, d)`` long indices of the nearest nodes (discrete
        values must be choices, see :meth:`Axis.nearest_index`)."""
        self._check_width(name, points)
        return torch.stack(
            [a.nearest_index(points[:, k], out_of_range, label=f"argument '{name}', column {k}")
             for k, a in enumerate(self.axes)], 1
        )

    def check_discrete(self, name: str, points: torch.Tensor) -> torch.Tensor:
        """Raise ``ValueError`` unless every discrete column of ``points`` holds a choice.

        Args:
            name: argument name for the message (names the column, axis, row and value).
            points: ``(N, d)`` float, one column per axis of this grid.

        Returns:
            ``points`` unchanged.
        """
        self._check_width(name, points)
        for k, a in enumerate(self.axes):
            if not a.is_discrete:
                continue
            # In row blocks: the check's temporaries stay small whatever the batch size.
            for s in range(0, points.shape[0], CHECK_BLOCK):
                col = points[s : s + CHECK_BLOCK, k]
                _, bad = a._match(col)
                if bool(bad.any()):
                    a._raise_off_choice(col, bad, f"argument '{name}', column {k}", s)
        return points

    def random_indices(
        self,
        n: int,
        generator: torch.Generator | None = None,
        *,
        device: torch.device | str | None = None,
    ) -> torch.Tensor:
        """``n`` uniformly random multi-indices, ``(n, d)`` long (on the generator's device)."""
        dev = generator.device if generator is not None else device
        cols = [torch.randint(0, a.n, (n,), generator=generator, device=dev) for a in self.axes]
        return torch.stack(cols, 1)

    def random_points(
        self, n: int, generator: torch.Generator | None = None, *, beyond: float = 0.0
    ) -> torch.Tensor:
        """``(n, d)`` float64 points: continuous axes uniform on ``[lo - beyond * span,
        hi + beyond * span]`` (``span = hi - lo``), discrete axes uniform over their choices;
        drawn axis by axis from ``generator`` (CPU)."""
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ValueError(f"argument 'n': expected an int >= 1, got {n!r}")
        if not (isinstance(beyond, (int, float)) and math.isfinite(beyond) and beyond >= 0):
            raise ValueError(f"argument 'beyond': expected a finite number >= 0, got {beyond!r}")
        cols = []
        for ax in self.axes:
            if ax.is_discrete:
                k = torch.randint(0, ax.n, (n,), generator=generator)
                cols.append(ax.node_tensor(dtype=torch.float64)[k])
            else:
                span = ax.hi - ax.lo
                u = torch.rand(n, generator=generator, dtype=torch.float64)
                cols.append(ax.lo - beyond * span + (1 + 2 * beyond) * span * u)
        return torch.stack(cols, dim=1)

    def to_dict(self) -> dict:
        return {"axes": [a.to_dict() for a in self.axes]}

    @classmethod
    def from_dict(cls, d: dict) -> Grid:
        return cls(tuple(Axis.from_dict(a) for a in d["axes"]))
