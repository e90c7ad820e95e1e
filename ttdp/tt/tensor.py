"""The TT container (cores ``(r_{k-1}, n_k, r_k)``, ``r_0 = r_d = 1``, and a grid) and its
entry-wise arithmetic: add, scale, hadamard, which its operators use.

The arithmetic lives here, not in :mod:`ttdp.tt.ops`, so that the container's operators need
no import of a module that imports the container (no import cycle).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .._validate import check_real
from .grid import Grid

__all__ = ["TT", "add", "scale", "hadamard", "check_tt", "common_grid"]


@dataclass(eq=False)
class TT:
    """A tensor train.

    Attributes:
        cores: list of ``d`` float tensors, core ``k`` of shape ``(r_{k-1}, n_k, r_k)``, all on one
            device with one dtype; ``r_0 = r_d = 1``.
        grid: the grid the tensor lives on (needed to evaluate at points, to save, and by
            TTGO); ``None`` for a plain tensor. Its shape must equal the TT's shape.

    Arithmetic operators (``+ - *`` with TTs or scalars, unary ``-``) call :func:`add`,
    :func:`scale` and :func:`hadamard`; ranks add under ``+`` and multiply under the Hadamard
    ``*``; use :func:`ttdp.tt.round` after.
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

    def __add__(self, other):
        return add(self, other)

    __radd__ = __add__

    def __sub__(self, other):
        return add(self, scale(other, -1.0) if isinstance(other, TT) else -other)

    def __rsub__(self, other):
        return add(scale(self, -1.0), other)

    def __neg__(self):
        return scale(self, -1.0)

    def __mul__(self, other):
        return hadamard(self, other) if isinstance(other, TT) else scale(self, other)

    __rmul__ = __mul__

    def __truediv__(self, other):
        if isinstance(other, TT):
            return NotImplemented
        return scale(self, 1.0 / other)


Scalar = float | int | torch.Tensor


def check_tt(name: str, x: object) -> TT:
    """``x`` if it is a TT; otherwise a TypeError naming the argument ``name``."""
    if not isinstance(x, TT):
        raise TypeError(f"argument '{name}': expected a TT, got {type(x).__name__}")
    return x


def common_grid(a: TT, b: TT) -> Grid | None:
    """Check two TTs can be combined entry-wise; return the grid of the result."""
    if a.shape != b.shape:
        raise ValueError(f"arguments 'a' and 'b': shapes differ, {a.shape} vs {b.shape}")
    if a.dtype != b.dtype or a.device != b.device:
        raise ValueError(
            f"arguments 'a' and 'b': a is {a.dtype} on {a.device}, b is {b.dtype} on {b.device}; "
            "convert one with .to(device, dtype)"
        )
    if a.grid is not None and b.grid is not None and a.grid != b.grid:
        k = next(i for i, (x, y) in enumerate(zip(a.grid.axes, b.grid.axes, strict=True)) if x != y)
        raise ValueError(
            f"arguments 'a' and 'b': grids differ at axis {k} "
            f"('{a.grid.axes[k].name}' vs '{b.grid.axes[k].name}'); use .with_grid() if the "
            "cores really live on the same grid"
        )
    return a.grid if a.grid is not None else b.grid


def add(a: TT | Scalar, b: TT | Scalar) -> TT:
    """Entry-wise sum of two TTs, or of a TT and a scalar.

    Cores are stacked block-diagonally, so ranks add (a scalar adds rank 1, zero adds nothing);
    call :func:`ttdp.tt.round` afterwards to recompress.

    Args:
        a, b: TTs of the same shape, dtype and device (grids equal, or ``None`` on one side),
            or one TT and a finite real scalar.

    Returns:
        TT on the common grid.
    """
    if not isinstance(a, TT) and isinstance(b, TT):
        a, b = b, a
    a = check_tt("a", a)
    if not isinstance(b, TT):
        v = check_real("b", b)
        if v == 0.0:
            return TT(list(a.cores), a.grid)
        # the constant as a rank-1 TT (as ttdp.tt.create.const builds it)
        ones = [torch.ones(1, n, 1, device=a.device, dtype=a.dtype) for n in a.shape]
        b = TT([ones[0] * v, *ones[1:]])
    grid = common_grid(a, b)
    if a.d == 1:
        return TT([a.cores[0] + b.cores[0]], grid)
    cores = [torch.cat([a.cores[0], b.cores[0]], dim=2)]
    for ca, cb in zip(a.cores[1:-1], b.cores[1:-1], strict=True):
        (ra, n, ra2), (rb, _, rb2) = ca.shape, cb.shape
        c = ca.new_zeros(ra + rb, n, ra2 + rb2)
        c[:ra, :, :ra2] = ca
        c[ra:, :, ra2:] = cb
        cores.append(c)
    cores.append(torch.cat([a.cores[-1], b.cores[-1]], dim=0))
    return TT(cores, grid)


def scale(a: TT, alpha: Scalar) -> TT:
    """``alpha * a`` (ranks unchanged).

    Args:
        a: tensor train.
        alpha: finite real scalar (number or one-element tensor).

    Returns:
        TT on ``a``'s grid; only core 0 is multiplied, the other cores are shared with ``a``.
    """
    a = check_tt("a", a)
    v = check_real("alpha", alpha)
    return TT([a.cores[0] * v, *a.cores[1:]], a.grid)


def hadamard(a: TT | Scalar, b: TT | Scalar) -> TT:
    """Entry-wise product of two TTs (ranks multiply), or of a TT and a scalar.

    Core ``k`` of the result is the Kronecker product of the slices,
    ``C_k[:, i, :] = A_k[:, i, :] (x) B_k[:, i, :]``.

    Args:
        a, b: TTs of the same shape, dtype and device (grids equal or ``None`` on one side),
            or one TT and a scalar.

    Returns:
        TT with ranks ``r_k(a) * r_k(b)`` on the common grid.
    """
    if not isinstance(a, TT) and isinstance(b, TT):
        a, b = b, a
    a = check_tt("a", a)
    if not isinstance(b, TT):
        return scale(a, b)
    grid = common_grid(a, b)
    cores = []
    for ca, cb in zip(a.cores, b.cores, strict=True):
        (ra, n, ra2), (rb, _, rb2) = ca.shape, cb.shape
        cores.append(torch.einsum("anb,cnd->acnbd", ca, cb).reshape(ra * rb, n, ra2 * rb2))
    return TT(cores, grid)
