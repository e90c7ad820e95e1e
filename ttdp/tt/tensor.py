"""The TT container: a list of cores ``(r_{k-1}, n_k, r_k)``, ``r_0 = r_d = 1``, and its grid."""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .grid import Grid

__all__ = ["TT"]


@dataclass(eq=False)
class TT:
    """A tensor train.

    Attributes:
        cores: list of ``d`` float tensors, core ``k`` of shape ``(r_{k-1}, n_k, r_k)``, all on one
            device with one dtype; ``r_0 = r_d = 1``.
        grid: the grid the tensor lives on (needed to evaluate at points, to save, and by
            TTGO); ``None`` for a plain tensor. Its shape must equal the TT's shape.

    Arithmetic operators (``+ - *`` with TTs or scalars, unary ``-``) call :mod:`ttdp.tt.ops`;
    ranks add under ``+`` and multiply under the Hadamard ``*``; use :func:`ttdp.tt.round` after.
    """

    cores: list[torch.Tensor]
    grid: Grid | None = None

    def __post_init__(self) -> None:
        cores = list(self.cores)
        if len(cores) == 0:
            raise ValueError("argument 'cores': a TT needs at least one core")
        for k, c in enumerate(cores):
            if not isinstance(c, torch.Tensor):
                raise TypeError(
                    f"argument 'cores': core {k} must be a torch.Tensor, got {type(c).__name__}"
                )
        if self.grid is not None and not isinstance(self.grid, Grid):
            raise TypeError(
                f"argument 'grid': expected a Grid or None, got {type(self.grid).__name__}"
            )
        dev, dt = cores[0].device, cores[0].dtype
        if not cores[0].is_floating_point():
            raise TypeError(f"argument 'cores': expected floating cores, got dtype {dt}")
        prev = 1
        for k, c in enumerate(cores):
            if c.ndim != 3:
                raise ValueError(
                    f"argument 'cores': core {k} must be a 3-D tensor (r, n, r'), "
                    f"got {tuple(c.shape)}"
                )
            if c.shape[0] != prev:
                raise ValueError(
                    f"argument 'cores': core {k} has left rank {c.shape[0]}, expected {prev} "
                    f"(right rank of core {k - 1})"
                )
            if c.device != dev or c.dtype != dt:
                raise ValueError(
                    f"argument 'cores': core {k} is {c.dtype} on {c.device}, "
                    f"core 0 is {dt} on {dev}"
                )
            prev = c.shape[2]
        if prev != 1:
            raise ValueError(f"argument 'cores': last core must have right rank 1, got {prev}")
        if self.grid is not None and self.grid.shape != tuple(c.shape[1] for c in cores):
            raise ValueError(
                f"argument 'grid': grid shape {self.grid.shape} does not match TT shape "
                f"{tuple(c.shape[1] for c in cores)}"
            )
        self.cores = cores

    @property
    def d(self) -> int:
        """Number of dimensions."""
        return len(self.cores)

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(c.shape[1] for c in self.cores)

    @property
    def ranks(self) -> tuple[int, ...]:
        """``(r_0, ..., r_d)`` with ``r_0 = r_d = 1``."""
        return (1,) + tuple(c.shape[2] for c in self.cores)

    @property
    def max_rank(self) -> int:
        return max(self.ranks)

    @property
    def device(self) -> torch.device:
        return self.cores[0].device

    @property
    def dtype(self) -> torch.dtype:
        return self.cores[0].dtype

    @property
    def numel_cores(self) -> int:
        """Number of stored parameters (sum of core sizes)."""
        return sum(c.numel() for c in self.cores)

    def to(self, device: torch.device | str | None = None, dtype: torch.dtype | None = None) -> TT:
        """A copy (or self, if nothing changes) on ``device`` with ``dtype``."""
        return TT([c.to(device=device, dtype=dtype) for c in self.cores], self.grid)

    def clone(self) -> TT:
        return TT([c.clone() for c in self.cores], self.grid)

    def with_grid(self, grid: Grid | None) -> TT:
        """The same cores on another grid of the same shape."""
        return TT(self.cores, grid)

    def __repr__(self) -> str:
        return (
            f"TT(shape={self.shape}, ranks={self.ranks}, dtype={self.dtype}, "
            f"device={self.device})"
        )

    # Operators delegate to ops (imported lazily: ops imports this module).
    def __add__(self, other):
        from .ops import add

        return add(self, other)

    __radd__ = __add__

    def __sub__(self, other):
        from .ops import add, scale

        return add(self, scale(other, -1.0) if isinstance(other, TT) else -other)

    def __rsub__(self, other):
        from .ops import add, scale

        return add(scale(self, -1.0), other)

    def __neg__(self):
        from .ops import scale

        return scale(self, -1.0)

    def __mul__(self, other):
        from .ops import hadamard, scale

        return hadamard(self, other) if isinstance(other, TT) else scale(self, other)

    __rmul__ = __mul__

    def __truediv__(self, other):
        from .ops import scale

        if isinstance(other, TT):
            return NotImplemented
        return scale(self, 1.0 / other)
