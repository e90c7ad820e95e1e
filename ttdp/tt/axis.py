"""Axes of a grid: continuous (optionally periodic) nodes or discrete choices, and the maps
between values and node indices on one axis (:meth:`Axis.locate`, :meth:`Axis.nearest_index`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import torch

__all__ = ["Axis", "OutOfRange", "check_mode", "DEFAULT_DTYPE", "CHECK_BLOCK"]

OutOfRange = Literal["clamp", "raise"]
DEFAULT_DTYPE = torch.float64
"""dtype of node values when none is asked for."""
CHECK_BLOCK = 2**16
"""Points checked at once against discrete choices (bounds the temporary memory)."""


def check_mode(out_of_range: object) -> None:
    """Raise unless ``out_of_range`` is ``"clamp"`` or ``"raise"``."""
    if out_of_range not in ("clamp", "raise"):
        raise ValueError(
            f"argument 'out_of_range': expected 'clamp' or 'raise', got {out_of_range!r}"
        )


def _finite_floats(name: str, values: Sequence[float]) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        raise ValueError(f"axis '{name}': nodes must be real numbers, got {values!r}") from None
    if any(not math.isfinite(v) for v in out):
        raise ValueError(f"axis '{name}': nodes must be finite, got {values!r}")
    return out


@dataclass(frozen=True)
class Axis:
    """One grid axis.

    Attributes:
        nodes: node values, strictly increasing for continuous axes; for discrete axes the
            choices in index order (any distinct values).
        kind: ``"continuous"`` (interpolated) or ``"discrete"`` (exact lookup).
        period: for a periodic continuous axis, the period (nodes lie in
            ``[nodes[0], nodes[0] + period)`` and interpolation wraps from the last node to the
            first); ``None`` otherwise.
        name: label used in error messages and reports.
    """

    nodes: tuple[float, ...]
    kind: Literal["continuous", "discrete"] = "continuous"
    period: float | None = None
    name: str = ""
    _cache: dict = field(default_factory=dict, compare=False, repr=False, hash=False)

    def __post_init__(self) -> None:
        name = self.name or "?"
        object.__setattr__(self, "nodes", _finite_floats(name, self.nodes))
        nodes = self.nodes
        if self.kind not in ("continuous", "discrete"):
            raise ValueError(
                f"axis '{name}': kind must be 'continuous' or 'discrete', got {self.kind!r}"
            )
        if self.kind == "discrete":
            if len(nodes) == 0:
                raise ValueError(f"axis '{name}': a discrete axis needs at least one value")
            if len(set(nodes)) != len(nodes):
                raise ValueError(f"axis '{name}': discrete values must be distinct, got {nodes}")
            if self.period is not None:
                raise ValueError(f"axis '{name}': a discrete axis cannot be periodic")
            return
        if len(nodes) < 2:
            raise ValueError(
                f"axis '{name}': a continuous axis needs n >= 2 nodes, got {len(nodes)}"
            )
        if any(b <= a for a, b in zip(nodes, nodes[1:], strict=False)):
            raise ValueError(
                f"axis '{name}': nodes must be strictly increasing (sorted, no duplicates)"
            )
        if self.period is not None:
            p = float(self.period)
            if not math.isfinite(p) or p <= nodes[-1] - nodes[0]:
                raise ValueError(
                    f"axis '{name}': period must be finite and > nodes[-1] - nodes[0] "
                    f"= {nodes[-1] - nodes[0]}, got {self.period!r}"
                )
            object.__setattr__(self, "period", p)

    # ----- constructors -------------------------------------------------------------------
    @classmethod
    def uniform(
        cls, lo: float, hi: float, n: int, *, name: str = "", periodic: bool = False
    ) -> Axis:
        """``n`` equally spaced nodes on ``[lo, hi]``; if ``periodic``, on ``[lo, hi)`` with
        period ``hi - lo`` (e.g. an angle on ``[-pi, pi)``)."""
        label = name or "?"
        for v, what in ((lo, "lo"), (hi, "hi")):
            if not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ValueError(f"axis '{label}': {what} must be a finite number, got {v!r}")
        if isinstance(n, bool) or not isinstance(n, int) or n < 2:
            raise ValueError(f"axis '{label}': a continuous axis needs n >= 2 nodes, got {n!r}")
        if not hi > lo:
            raise ValueError(f"axis '{label}': need lo < hi, got lo={lo}, hi={hi}")
        lo, hi = float(lo), float(hi)
        if periodic:
            h = (hi - lo) / n
            return cls(tuple(lo + k * h for k in range(n)), "continuous", hi - lo, name)
        h = (hi - lo) / (n - 1)
        nodes = tuple(lo + k * h for k in range(n - 1)) + (hi,)
        return cls(nodes, "continuous", None, name)

    @classmethod
    def from_nodes(
        cls, nodes: Sequence[float], *, name: str = "", period: float | None = None
    ) -> Axis:
        """A continuous axis with explicit strictly increasing nodes (optionally periodic)."""
        return cls(tuple(nodes), "continuous", period, name)

    @classmethod
    def discrete(cls, values: Sequence[float], *, name: str = "") -> Axis:
        """A discrete axis whose index ``i`` stands for ``values[i]`` (no interpolation)."""
        return cls(tuple(values), "discrete", None, name)

    # ----- properties ---------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of nodes."""
        return len(self.nodes)

    @property
    def is_discrete(self) -> bool:
        return self.kind == "discrete"

    @property
    def periodic(self) -> bool:
        return self.period is not None

    @property
    def lo(self) -> float:
        return min(self.nodes) if self.is_discrete else self.nodes[0]

    @property
    def hi(self) -> float:
        """Upper end of the axis (``lo + period`` for a periodic axis)."""
        if self.is_discrete:
            return max(self.nodes)
        return self.nodes[0] + self.period if self.periodic else self.nodes[-1]

    @property
    def is_uniform(self) -> bool:
        """True if continuous nodes are equally spaced (and, if periodic, the wrap gap too)."""
        if "uniform" not in self._cache:
            ok = False
            if not self.is_discrete:
                gaps = [b - a for a, b in zip(self.nodes, self.nodes[1:], strict=False)]
                if self.periodic:
                    gaps.append(self.nodes[0] + self.period - self.nodes[-1])
                h = (self.hi - self.lo) / len(gaps)
                ok = all(abs(g - h) <= 1e-9 * max(1.0, abs(h)) for g in gaps)
            self._cache["uniform"] = ok
        return self._cache["uniform"]

    def node_tensor(
        self, *, device: torch.device | str | None = None, dtype: torch.dtype | None = None
    ) -> torch.Tensor:
        """Node values as a ``(n,)`` tensor (cached per device and dtype)."""
        dtype = dtype or DEFAULT_DTYPE
        key = ("nodes", str(torch.device(device) if device is not None else "cpu"), dtype)
        t = self._cache.get(key)
        if t is None:
            t = torch.tensor(self.nodes, dtype=torch.float64, device=device).to(dtype)
            self._cache[key] = t
        return t

    # ----- maps ---------------------------------------------------------------------------
    def values(self, idx: torch.Tensor, *, dtype: torch.dtype | None = None) -> torch.Tensor:
        """Node values at integer indices ``idx`` (any shape, long) -> same shape, float."""
        return self.node_tensor(device=idx.device, dtype=dtype)[idx]

    def nearest_index(
        self, x: torch.Tensor, out_of_range: OutOfRange = "clamp", *, label: str | None = None
    ) -> torch.Tensor:
        """Index of the nearest node for values ``x`` (any shape, float) -> long, same shape.

        On a discrete axis a value that is not one of the choices (within 1e-6 relative) raises
        ``ValueError`` in both modes: ``"clamp"`` only projects continuous values onto the range,
        and snapping e.g. face 1.5 to face 1 would be a silent wrong answer.

        Args:
            x: values.
            out_of_range: ``"clamp"`` or ``"raise"`` (continuous axes, see :meth:`locate`).
            label: what to call the input in an error (e.g. ``"argument 'states', column 5"``).
        """
        check_mode(out_of_range)
        if not self.is_discrete:
            i0, i1, w = self.locate(x, out_of_range)
            return torch.where(w > 0.5, i1, i0)
        idx, bad = self._match(x)
        if bool(bad.any()):
            self._raise_off_choice(x, bad, label, 0)
        return idx

    def _match(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Index of the matching choice and a mask of values matching none (discrete axis).

        One pass per choice (axes hold a few), so the memory is a few arrays of ``x``'s size
        rather than one per choice.
        """
        tol = 1e-6 * max(1.0, max(abs(v) for v in self.nodes))
        idx = torch.zeros(x.shape, dtype=torch.long, device=x.device)
        hit = torch.zeros(x.shape, dtype=torch.bool, device=x.device)
        for k, v in enumerate(self.nodes):
            m = (x - v).abs() <= tol  # NaN matches nothing
            idx.masked_fill_(m & ~hit, k)
            hit |= m
        return idx, ~hit

    def _raise_off_choice(
        self, x: torch.Tensor, bad: torch.Tensor, label: str | None, row0: int
    ) -> None:
        pos = bad.nonzero()[0]
        v = x[tuple(pos.tolist())].item()
        axis = f"axis '{self.name or '?'}'"
        where = f"{label} ({axis})" if label else axis
        row = f" at row {row0 + int(pos[0])}" if label and x.ndim >= 1 else ""
        raise ValueError(f"{where}: value {v}{row} is not one of the discrete choices {self.nodes}")

    def locate(
        self, x: torch.Tensor, out_of_range: OutOfRange = "clamp", *, label: str | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Neighbour indices and weight for linear interpolation at values ``x``.

        Args:
            x: values, any shape, float.
            out_of_range: ``"clamp"`` projects values outside ``[lo, hi]`` onto the nearest end
                (constant extrapolation); ``"raise"`` raises ``ValueError`` naming the axis.
                Periodic axes wrap and are never out of range.

        Returns:
            ``(i0, i1, w)``: long, long, float (dtype of ``x``), each the shape of ``x``, with
            ``f(x) = (1 - w) f[i0] + w f[i1]``. Discrete axes return the index of the choice with
            ``i1 = i0`` and ``w = 0``; a value that is not a choice raises ``ValueError`` (named
            by ``label``, see :meth:`nearest_index`).
        """
        check_mode(out_of_range)
        if self.is_discrete:
            idx = self.nearest_index(x, out_of_range, label=label)
            return idx, idx, torch.zeros_like(x)
        n = self.n
        lo = self.nodes[0]
        if self.periodic:
            # remainder(inf) is NaN: without this check the weights would silently be NaN.
            if not bool(torch.isfinite(x).all()):
                v = x[~torch.isfinite(x)].flatten()[0].item()
                raise ValueError(
                    f"axis '{self.name or '?'}': value {v} on a periodic axis (must be finite)"
                )
            if self.is_uniform:
                h = self.period / n
                u = torch.remainder((x - lo) / h, n)
                i0 = torch.floor(u).long().clamp_(0, n - 1)
                w = (u - i0.to(u.dtype)).clamp_(0.0, 1.0)
            else:
                xr = lo + torch.remainder(x - lo, self.period)
                nodes = self.node_tensor(device=x.device, dtype=x.dtype)
                i0 = (torch.searchsorted(nodes, xr.contiguous(), right=True) - 1).clamp_(0, n - 1)
                left = nodes[i0]
                nxt = torch.where(i0 == n - 1, nodes[0] + self.period, nodes[(i0 + 1) % n])
                w = ((xr - left) / (nxt - left)).clamp_(0.0, 1.0)
            return i0, (i0 + 1) % n, w
        hi = self.nodes[-1]
        if out_of_range == "clamp" and bool(torch.isnan(x).any()):
            # clamp() keeps NaN: the weights would silently be NaN.
            raise ValueError(f"axis '{self.name or '?'}': NaN value (must be a number)")
        if out_of_range == "raise":
            span = hi - lo
            bad = (x < lo - 1e-12 * span) | (x > hi + 1e-12 * span) | torch.isnan(x)
            if bool(bad.any()):
                v = x[bad].flatten()[0].item()
                raise ValueError(
                    f"axis '{self.name or '?'}': value {v} is outside the grid range [{lo}, {hi}]"
                )
        xc = x.clamp(lo, hi)
        if self.is_uniform:
            h = (hi - lo) / (n - 1)
            u = (xc - lo) / h
            i0 = torch.floor(u).long().clamp_(0, n - 2)
            w = (u - i0.to(u.dtype)).clamp_(0.0, 1.0)
        else:
            nodes = self.node_tensor(device=x.device, dtype=x.dtype)
            i0 = (torch.searchsorted(nodes, xc.contiguous(), right=True) - 1).clamp_(0, n - 2)
            left, right = nodes[i0], nodes[i0 + 1]
            w = ((xc - left) / (right - left)).clamp_(0.0, 1.0)
        return i0, i0 + 1, w

    # ----- serialization ------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "nodes": list(self.nodes),
            "kind": self.kind,
            "period": self.period,
            "name": self.name,
        }

    @classmethod
    def from_dict(cls, d: dict) -> Axis:
        return cls(tuple(d["nodes"]), d["kind"], d.get("period"), d.get("name", ""))
