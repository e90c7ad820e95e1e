"""Pusher-slider parameters: geometry, friction, limit surface, switches, reward config, presets.

Parameters of the pusher-slider model (geometry, face switches, domain, reward, the weighted
block and the authors'-code compatibility options), as specified in ``docs/pusher_slider.md``.
The limit-surface constant ``c`` is derived from the geometry (uniform pressure: closed form;
off-centre load: planar Winkler pressure integrated by vectorized Gauss-Legendre quadrature).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from typing import Literal

import torch

from ..._validate import check_int, check_positive

__all__ = [
    "RewardConfig",
    "PusherSliderParams",
    "PAPER",
    "AUTHORS_CODE",
    "WEIGHTED",
    "PRESETS",
    "uniform_c",
    "centre_of_pressure",
    "pressure",
    "limit_surface_c",
    "with_load",
    "get_params",
]

RewardMode = Literal["paper", "authors"]


def _pair(name: str, value: tuple[float, float], *, increasing: bool = True) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise TypeError(
            f"argument '{name}': expected a pair of real numbers, got {value!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi)) or (increasing and not lo < hi):
        form = "finite (lo, hi) with lo < hi" if increasing else "two finite numbers"
        raise ValueError(f"argument '{name}': expected {form}, got {value!r}")
    return (lo, hi)


@dataclass(frozen=True)
class RewardConfig:
    """Stage reward of the pushing task (spec section 6). The DP maximizes it.

    Attributes:
        mode: ``"paper"`` (eq. (2): ``-||diag(w) q_s|| (1 + gamma1 [switch] + gamma2 ||v||)``,
            wrapped angle, units of metres and radians mixed as in the paper) or ``"authors"``
            ([A]'s dimensionless cost ``0.5 e_p/sigma_p + 0.5 e_theta/sigma_theta + switch``,
            negated, averaged over the current and the next state).
        gamma1_switch: paper reward weight of the face-switch indicator (relative factor).
        gamma2_velocity: paper reward weight of the pusher speed, per (m/s).
        weights: paper reward per-component weights ``(w_x, w_y, w_theta)`` applied as
            ``||diag(w) q_s||`` (1/m, 1/m, 1/rad scaled to the paper's unit mix at 1).
        sigma_p: authors cost position scale [m].
        sigma_theta: authors cost angle scale [rad].
        switch_cost: authors cost added for a face switch (dimensionless).
        boundary_weight: weight ``w_b`` of a smooth penalty near the edges of the block
            domain, subtracted in both modes: ``w_b * (relu(d) / m)^2`` summed over x and y,
            where ``d`` is how far the block centre is inside the outer band of width
            ``m = boundary_margin``. 0 (default) is the paper's and the authors' setup, where
            the DP only clamps next states into the grid; a positive weight makes the policy
            keep clear of the boundary, which evaluation episodes treat as failure. It is
            separable (a sum of univariate terms), so it adds little TT rank; a hard exit
            penalty was tried and multiplied the ranks (see the notes).
        boundary_margin: width of that band [m].
    """

    mode: RewardMode = "paper"
    gamma1_switch: float = 0.1
    gamma2_velocity: float = 0.001
    weights: tuple[float, float, float] = (1.0, 1.0, 1.0)
    sigma_p: float = 0.5 * 0.01
    sigma_theta: float = 0.01 * math.pi
    switch_cost: float = 1.0
    boundary_weight: float = 0.0
    boundary_margin: float = 0.1

    def __post_init__(self) -> None:
        if self.mode not in ("paper", "authors"):
            raise ValueError(f"argument 'mode': expected 'paper' or 'authors', got {self.mode!r}")
        check_positive("gamma1_switch", self.gamma1_switch, allow_zero=True)
        check_positive("gamma2_velocity", self.gamma2_velocity, allow_zero=True)
        w = tuple(float(v) for v in self.weights)
        if len(w) != 3:
            raise ValueError(
                f"argument 'weights': expected (w_x, w_y, w_theta), got {self.weights!r}"
            )
        for v in w:
            check_positive("weights", v, allow_zero=True)
        object.__setattr__(self, "weights", w)
        check_positive("sigma_p", self.sigma_p)
        check_positive("sigma_theta", self.sigma_theta)
        check_positive("switch_cost", self.switch_cost, allow_zero=True)
        check_positive("boundary_weight", self.boundary_weight, allow_zero=True)
        check_positive("boundary_margin", self.boundary_margin)


def uniform_c(half_side: float) -> float:
    """Limit-surface length of a square under uniform pressure (spec section 1).

    ``c = (1/A) int ||r|| dA = L (sqrt(2) + ln(1 + sqrt(2))) / 6`` with ``L = 2 a``.

    Args:
        half_side: ``a`` [m].

    Returns:
        ``c`` [m] (0.0459117 m for ``a = 0.06``).
    """
    side = 2.0 * check_positive("half_side", half_side)
    return side * (math.sqrt(2.0) + math.log1p(math.sqrt(2.0))) / 6.0


def centre_of_pressure(offset: tuple[float, float], mass_ratio: float) -> tuple[float, float]:
    """Centre of pressure of a uniform block carrying a point load (spec section 7b).

    Args:
        offset: body-frame position ``d = (d_x, d_y)`` of the extra mass [m].
        mass_ratio: extra mass / block mass (3 in the paper's experiment).

    Returns:
        ``rho = ratio / (1 + ratio) * d`` [m] (the combined centre of mass).
    """
    dx, dy = _pair("offset", offset, increasing=False)
    r = check_positive("mass_ratio", mass_ratio, allow_zero=True)
    f = r / (1.0 + r)
    return (f * dx, f * dy)


def pressure(points: torch.Tensor, half_side: float, rho: tuple[float, float]) -> torch.Tensor:
    """Planar (Winkler) support pressure over the base, normalised by ``N / A``.

    ``p(r) A / N = 1 + 3 (rho_x x + rho_y y) / a^2`` (spec section 7b): integrates to 1 over
    the square (mean 1) and has its first moment at ``rho``.

    Args:
        points: ``(..., 2)`` float body-frame points [m].
        half_side: ``a`` [m].
        rho: centre of pressure [m].

    Returns:
        ``(...)`` dimensionless pressure ratio, dtype of ``points``.
    """
    a2 = half_side * half_side
    return 1.0 + 3.0 * (rho[0] * points[..., 0] + rho[1] * points[..., 1]) / a2


def _gauss_legendre_01(n: int, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
    """Gauss-Legendre nodes and weights on [0, 1] (Golub-Welsch: eigen-decomposition of the
    Jacobi matrix of the Legendre polynomials, in float64)."""
    k = torch.arange(1, n, dtype=torch.float64)
    off = k / torch.sqrt(4.0 * k * k - 1.0)
    jac = torch.diag(off, 1) + torch.diag(off, -1)
    x, v = torch.linalg.eigh(jac)
    w = 2.0 * v[0] ** 2
    return ((x + 1.0) / 2.0).to(dtype), (w / 2.0).to(dtype)


def _in_kern(half_side: float, rho: tuple[float, float]) -> bool:
    return abs(rho[0]) + abs(rho[1]) <= half_side / 3.0 * (1.0 + 1e-12)


def limit_surface_c(
    half_side: float,
    rho: tuple[float, float] = (0.0, 0.0),
    *,
    n_quad: int = 48,
    dtype: torch.dtype = torch.float64,
) -> float:
    """``c_w = (1/N) int p(r) ||r - rho|| dA`` by vectorized torch quadrature (spec 1, 7b).

    The square is split into four triangles with apex at ``rho`` (one per side). Each triangle
    is mapped from the unit square by ``r = rho + u (e0 + v (e1 - e0))`` (Duffy map), under
    which ``||r - rho|| = u ||e0 + v (e1 - e0)||`` and the Jacobian ``u |det(e0, e1)|`` are
    smooth, so tensor Gauss-Legendre converges exponentially despite the cone at ``rho``.

    Args:
        half_side: ``a`` [m].
        rho: centre of pressure in the body frame [m]; must lie in the kern
            ``|rho_x| + |rho_y| <= a / 3`` (non-negative pressure).
        n_quad: Gauss-Legendre nodes per direction and triangle.
        dtype: float dtype of the computation.

    Returns:
        ``c_w`` [m]; equals :func:`uniform_c` to ~1e-15 relative at ``rho = 0``.
    """
    a = check_positive("half_side", half_side)
    check_int("n_quad", n_quad, minimum=2)
    rho = _pair("rho", rho, increasing=False)
    if not _in_kern(a, rho):
        raise ValueError(
            f"argument 'rho': the centre of pressure must lie in the kern |rho_x| + |rho_y| <= "
            f"a/3 = {a / 3.0:.6g} m (non-negative pressure), got {rho}"
        )
    t, wt = _gauss_legendre_01(n_quad, dtype)
    corners = torch.tensor([[-a, -a], [a, -a], [a, a], [-a, a]], dtype=dtype)
    r0 = torch.tensor(rho, dtype=dtype)
    e0 = corners - r0  # (4, 2): each side runs corner k -> corner k+1
    e1 = corners.roll(-1, 0) - r0
    det = (e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]).abs()  # (4,)
    u = t.view(-1, 1, 1)  # (n, 1, 1) radial
    v = t.view(1, -1, 1)  # (1, n, 1) along the side
    edge = e0.view(4, 1, 1, 2) + v.unsqueeze(0) * (e1 - e0).view(4, 1, 1, 2)  # (4, 1, n, 2)
    pts = r0 + u.unsqueeze(0) * edge  # (4, n, n, 2)
    dist = u.unsqueeze(0).squeeze(-1) * edge.norm(dim=-1)  # (4, n, n)
    jac = det.view(4, 1, 1) * u.view(1, -1, 1)
    wts = wt.view(1, -1, 1) * wt.view(1, 1, -1)
    integrand = pressure(pts, a, rho) * dist * jac * wts
    area = 4.0 * a * a
    return float(integrand.sum() / area)


@dataclass(frozen=True)
class PusherSliderParams:
    """Quasi-static pusher-slider model (spec sections 1-7, 11). Lengths in m, angles in rad.

    Attributes:
        half_side: ``a``, half side of the square slider [m].
        pusher_radius: ``r_p`` [m]; enters only through ``x_touch = -(a + r_p)``.
        mu_p: pusher-slider friction coefficient.
        mu_g: slider-ground friction; cancels in the model (kept for the MuJoCo check).
        contact_x: ``x_c``, contact x in the face frame used by the mechanics [m];
            ``None`` means ``-a`` (the face). The authors' code uses ``-(a + r_p)``.
        c_override: use this limit-surface length [m] instead of the one derived from the
            geometry and the load (e.g. to match another simulator); ``None`` derives it.
        contact_tol: in contact iff ``p_x >= x_touch - contact_tol`` [m].
        snap: clip ``p_x`` to ``[p_x_min, x_touch]`` after every step, which snaps an
            approaching pusher onto the face (spec 3, 5).
        clip_py: clip ``p_y`` to ``[-a, a]`` after every step (spec 5).
        wrap_angle: wrap ``s_theta`` to ``[-pi, pi)`` after every step (spec 5).
        switch_costs_step: a step with ``c_n != c_c`` only relocates the pusher (spec 4
            variant, robustness studies only); default: instant switch, push in the same step.
        dt: explicit-Euler time step [s].
        v_n_bounds: ``(lo, hi)`` of the normal pusher speed [m/s].
        v_t_bounds: ``(lo, hi)`` of the tangential pusher speed [m/s].
        s_x_bounds: block-centre x domain [m]; leaving it ends an evaluation episode.
        s_y_bounds: block-centre y domain [m].
        p_x_min: lowest pusher x in the face frame [m] (``-0.1``).
        load_offset: body-frame offset ``d`` of an extra point mass [m] (spec 7b);
            ``(0, 0)`` is the nominal, uniformly loaded block.
        load_mass_ratio: extra mass / block mass (3 in the paper).
        reward: stage reward configuration.
        c: derived limit-surface length [m] (read only).
        rho: derived centre of pressure in the body frame [m] (read only).
    """

    half_side: float = 0.06
    pusher_radius: float = 0.005
    mu_p: float = 0.3
    mu_g: float = 0.35
    contact_x: float | None = None
    c_override: float | None = None
    contact_tol: float = 1e-9
    snap: bool = True
    clip_py: bool = True
    wrap_angle: bool = True
    switch_costs_step: bool = False
    dt: float = 0.025
    v_n_bounds: tuple[float, float] = (0.0, 0.1)
    v_t_bounds: tuple[float, float] = (-0.1, 0.1)
    s_x_bounds: tuple[float, float] = (-0.5, 0.5)
    s_y_bounds: tuple[float, float] = (-0.5, 0.5)
    p_x_min: float = -0.1
    load_offset: tuple[float, float] = (0.0, 0.0)
    load_mass_ratio: float = 3.0
    reward: RewardConfig = field(default_factory=RewardConfig)
    c: float = field(init=False)
    rho: tuple[float, float] = field(init=False)

    def __post_init__(self) -> None:
        a = check_positive("half_side", self.half_side)
        check_positive("pusher_radius", self.pusher_radius, allow_zero=True)
        check_positive("mu_p", self.mu_p, allow_zero=True)
        check_positive("mu_g", self.mu_g, allow_zero=True)
        check_positive("contact_tol", self.contact_tol, allow_zero=True)
        check_positive("dt", self.dt)
        for name in ("snap", "clip_py", "wrap_angle", "switch_costs_step"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"argument '{name}': expected a bool, got {getattr(self, name)!r}")
        if self.contact_x is not None:
            xc = float(self.contact_x)
            if not (math.isfinite(xc) and xc < 0):
                raise ValueError(f"argument 'contact_x': expected a finite number < 0, got {xc!r}")
            object.__setattr__(self, "contact_x", xc)
        for name in ("v_n_bounds", "v_t_bounds", "s_x_bounds", "s_y_bounds"):
            object.__setattr__(self, name, _pair(name, getattr(self, name)))
        pxm = float(self.p_x_min)
        if not (math.isfinite(pxm) and pxm < self.x_touch):
            raise ValueError(
                f"argument 'p_x_min': expected a finite number < x_touch = {self.x_touch}, "
                f"got {pxm!r}"
            )
        object.__setattr__(self, "p_x_min", pxm)
        object.__setattr__(
            self, "load_offset", _pair("load_offset", self.load_offset, increasing=False)
        )
        if not isinstance(self.reward, RewardConfig):
            raise TypeError(f"argument 'reward': expected a RewardConfig, got {self.reward!r}")
        rho = centre_of_pressure(self.load_offset, self.load_mass_ratio)
        if not _in_kern(a, rho):
            raise ValueError(
                f"argument 'load_offset': the load must keep the centre of pressure in the kern, "
                f"i.e. |d_x| + |d_y| <= (1 + ratio)/ratio * a/3 = "
                f"{(1 + self.load_mass_ratio) / max(self.load_mass_ratio, 1e-300) * a / 3:.6g} m "
                f"(non-negative pressure; partial lift-off is not modelled), got {self.load_offset}"
            )
        object.__setattr__(self, "rho", rho)
        if self.c_override is not None:
            c = check_positive("c_override", self.c_override)
        elif rho == (0.0, 0.0):
            c = uniform_c(a)  # uniform pressure: exact, so a centred load equals the nominal model
        else:
            c = limit_surface_c(a, rho)
        object.__setattr__(self, "c", c)
        # The cone-slope denominators c^2 + y^2 -+ mu x y stay positive for every y iff
        # mu |x| < 2 c; |x_c - X| <= |x_c| + max(|rho_x|, |rho_y|) over the four faces.
        xmax = abs(self.x_c) + max(abs(rho[0]), abs(rho[1]))
        if self.mu_p * xmax >= 2.0 * c:
            raise ValueError(
                f"argument 'mu_p': the motion-cone formulas need mu_p * |x_c| < 2 c "
                f"(= {2 * c / xmax:.4g} here), got mu_p = {self.mu_p}"
            )

    @property
    def x_touch(self) -> float:
        """Pusher-centre x when touching the face, ``-(a + r_p)`` [m]."""
        return -(self.half_side + self.pusher_radius)

    @property
    def x_c(self) -> float:
        """Contact x used by the mechanics [m] (``contact_x`` or ``-a``)."""
        return -self.half_side if self.contact_x is None else self.contact_x

    @property
    def p_y_bounds(self) -> tuple[float, float]:
        """``(-a, a)`` [m]."""
        return (-self.half_side, self.half_side)

    @property
    def p_x_bounds(self) -> tuple[float, float]:
        """``(p_x_min, x_touch)`` [m]."""
        return (self.p_x_min, self.x_touch)

    @property
    def weighted(self) -> bool:
        """True if an off-centre load moves the centre of pressure."""
        return self.rho != (0.0, 0.0)

    def to_dict(self) -> dict:
        """Plain-data form (for result files); includes the derived ``c`` and ``rho``."""
        return asdict(self)

    def replace(self, **changes: object) -> PusherSliderParams:
        """A copy with fields replaced (derived fields recomputed)."""
        return replace(self, **changes)


PAPER = PusherSliderParams()
"""The spec's defaults (section 1): x_c = -a, tol 1e-9 with snapping, wrap, clip, paper reward."""

AUTHORS_CODE = PusherSliderParams(
    contact_x=-(0.06 + 0.005),
    contact_tol=5e-3,
    snap=False,
    clip_py=False,
    wrap_angle=False,
    reward=RewardConfig(mode="authors"),
)
"""Compat preset of spec section 11 (cross-checks against the authors' code only)."""


def with_load(
    params: PusherSliderParams = PAPER,
    offset: tuple[float, float] = (0.02, 0.0),
    mass_ratio: float = 3.0,
) -> PusherSliderParams:
    """The weighted block of spec section 7(b): ``params`` with an off-centre point load.

    Args:
        params: base parameters.
        offset: body-frame load position ``d`` [m]; default 2 cm toward face 2.
        mass_ratio: extra mass / block mass.

    Returns:
        New parameters with ``rho`` and ``c`` derived from the load; raises ``ValueError`` if
        ``|d_x| + |d_y|`` puts the centre of pressure outside the kern.
    """
    return replace(params, load_offset=tuple(offset), load_mass_ratio=mass_ratio)


WEIGHTED = with_load(PAPER)
"""Spec 7(b) default: 3x block mass at d = (0.02, 0) m (train on PAPER, evaluate on this)."""

PRESETS: dict[str, PusherSliderParams] = {
    "paper": PAPER,
    "authors_code": AUTHORS_CODE,
    "weighted": WEIGHTED,
}


def get_params(name: str) -> PusherSliderParams:
    """Named parameter preset: ``"paper"``, ``"authors_code"`` or ``"weighted"``."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"argument 'name': expected one of {sorted(PRESETS)}, got {name!r}"
        ) from None
