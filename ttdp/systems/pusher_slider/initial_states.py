"""Initial-state distributions of the pushing evaluation protocol (spec sections 7 and 8).

Two seeded sets of 1,000 states (``central`` and ``full``) and the paper's real-robot start.
"""

from __future__ import annotations

import math
from typing import Literal

import torch

from ..._validate import check_int
from .params import PAPER, PusherSliderParams

__all__ = [
    "InitialSet",
    "INITIAL_SET_SEEDS",
    "SET_SIZE",
    "initial_states",
    "sample_initial_states",
    "paper_initial_state",
]

InitialSet = Literal["central", "full"]

INITIAL_SET_SEEDS: dict[str, int] = {"central": 20240, "full": 20241}
"""Fixed seeds of the two evaluation sets (so every result uses the same 1,000 states)."""

SET_SIZE = 1000
_PY_START = 0.03  # p_y uniform in [-0.03, 0.03] at the start of an episode


def sample_initial_states(
    n: int,
    which: InitialSet = "central",
    *,
    generator: torch.Generator | None = None,
    params: PusherSliderParams = PAPER,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """Draw ``n`` initial states from the spec's distribution.

    ``central``: ``s_x, s_y`` uniform in the central half of the block domain
    (``[-0.25, 0.25]`` m by default), ``s_theta`` uniform in ``[-pi/2, pi/2]``. ``full``: the
    whole block domain, ``s_theta`` in ``[-pi, pi)``. In both, ``c_c`` uniform in ``{0..3}``,
    ``p_x`` uniform in ``[p_x_min, x_touch]``, ``p_y`` uniform in ``[-0.03, 0.03]`` m.

    Args:
        n: number of states.
        which: ``"central"`` or ``"full"``.
        generator: CPU torch generator (the draw is made in float64 on the CPU, then moved).
        params: model parameters giving the domain.
        device: device of the result.
        dtype: float dtype of the result.

    Returns:
        ``(n, 6)`` float ``[m, m, rad, m, m, face]``.
    """
    check_int("n", n, minimum=1)
    if which not in ("central", "full"):
        raise ValueError(f"argument 'which': expected 'central' or 'full', got {which!r}")
    u = torch.rand(n, 5, generator=generator, dtype=torch.float64)
    face = torch.randint(0, 4, (n,), generator=generator).to(torch.float64)
    (x0, x1), (y0, y1) = params.s_x_bounds, params.s_y_bounds
    if which == "central":
        xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        x0, x1 = xm - 0.25 * (x1 - x0), xm + 0.25 * (x1 - x0)
        y0, y1 = ym - 0.25 * (y1 - y0), ym + 0.25 * (y1 - y0)
        t0, t1 = -math.pi / 2, math.pi / 2
    else:
        t0, t1 = -math.pi, math.pi
    lo = torch.tensor([x0, y0, t0, params.p_x_min, -_PY_START], dtype=torch.float64)
    hi = torch.tensor([x1, y1, t1, params.x_touch, _PY_START], dtype=torch.float64)
    x = lo + u * (hi - lo)
    if which == "full":
        # keep theta in [-pi, pi): u can round to 1 in float64 only in theory, but be exact
        x[:, 2] = torch.where(x[:, 2] >= math.pi, x[:, 2] - 2 * math.pi, x[:, 2])
    return torch.cat([x, face[:, None]], dim=1).to(device=device, dtype=dtype)


def initial_states(
    which: InitialSet = "central",
    n: int = 1000,
    seed: int | None = None,
    *,
    params: PusherSliderParams = PAPER,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """A seeded initial-state set of the evaluation protocol (spec section 8).

    Args:
        which: ``"central"`` or ``"full"``.
        n: number of states (1,000 in the protocol; a smaller ``n`` gives a prefix of the set).
        seed: generator seed; ``None`` uses the fixed seed of the set
            (:data:`INITIAL_SET_SEEDS`).
        params: model parameters giving the domain.
        device: device of the result.
        dtype: float dtype of the result.

    Returns:
        ``(n, 6)`` float ``[m, m, rad, m, m, face]``.
    """
    if which not in INITIAL_SET_SEEDS:
        raise ValueError(f"argument 'which': expected 'central' or 'full', got {which!r}")
    check_int("n", n, minimum=1)
    g = torch.Generator().manual_seed(INITIAL_SET_SEEDS[which] if seed is None else int(seed))
    # always draw at least the full set so that a smaller n is a prefix of it
    full = sample_initial_states(max(n, SET_SIZE), which, generator=g, params=params)
    return full[:n].to(device=device, dtype=dtype)


def paper_initial_state(
    params: PusherSliderParams = PAPER,
    *,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float64,
) -> torch.Tensor:
    """The real-robot start of the paper, ``q_s0 = (0.05 m, 0.16 m, 0)`` (spec section 7).

    The pusher starts separated on face 0: ``p_x = -0.08`` m, ``p_y = 0``.

    Returns:
        ``(1, 6)`` float state.
    """
    px = max(-0.08, params.p_x_min)
    return torch.tensor([[0.05, 0.16, 0.0, px, 0.0, 0.0]], device=device, dtype=dtype)
