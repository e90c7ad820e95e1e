"""Maximum-volume row selection: square maxvol (greedy row swaps) and rectangular maxvol.

Both work on batches of tall matrices ``(..., n, r)`` on the data's device and return row
indices ``piv`` and interpolation coefficients ``coef`` with ``a = coef @ a[piv]``. They run on
an orthonormal basis of the columns (a QR factor), so rank-deficient input (down to the zero
matrix) still yields distinct pivots and finite coefficients.
"""

from __future__ import annotations

import torch

from .._validate import check_int, check_positive, check_tensor

__all__ = ["maxvol", "rect_maxvol"]


def _flat(name: str, a: torch.Tensor) -> tuple[torch.Tensor, tuple[int, ...]]:
    check_tensor(name, a, floating=True)
    if a.ndim < 2:
        raise ValueError(f"argument '{name}': expected shape (..., n, r), got {tuple(a.shape)}")
    n, r = a.shape[-2], a.shape[-1]
    if r < 1 or n < r:
        raise ValueError(
            f"argument '{name}': expected a tall matrix (..., n, r) with n >= r >= 1, "
            f"got {tuple(a.shape)}"
        )
    if not bool(torch.isfinite(a).all()):
        raise ValueError(f"argument '{name}': contains NaN or inf")
    return a.reshape(-1, n, r), tuple(a.shape[:-2])


def _lu_start(q: torch.Tensor) -> torch.Tensor:
    """First ``r`` rows of the partial-pivoting LU permutation of each ``(n, r)`` matrix."""
    k, n, r = q.shape
    _, pivots = torch.linalg.lu_factor(q)  # (k, r), 1-based sequential row interchanges
    pivots = pivots.long() - 1
    perm = torch.arange(n, device=q.device).expand(k, n).clone()
    rows = torch.arange(k, device=q.device)
    for i in range(r):
        p = pivots[:, i]
        a, b = perm[rows, i].clone(), perm[rows, p].clone()
        perm[rows, i], perm[rows, p] = b, a
    return perm[:, :r]


def _basis(a: torch.Tensor) -> torch.Tensor:
    # Householder Q is orthonormal even when `a` is rank deficient (it then spans col(a) plus
    # arbitrary directions), so its maximum-volume submatrix is always nonsingular.
    q, _ = torch.linalg.qr(a)
    return q


def _coefficients(q: torch.Tensor, piv: torch.Tensor) -> torch.Tensor:
    sub = torch.gather(q, 1, piv[:, :, None].expand(-1, -1, q.shape[2]))  # (k, r, r)
    return torch.linalg.solve(sub.mT, q.mT).mT  # q @ inv(sub)


def _swap_iterations(
    b: torch.Tensor, piv: torch.Tensor, tol: float, max_iters: int
) -> tuple[torch.Tensor, torch.Tensor]:
    k, n, r = b.shape
    rows = torch.arange(k, device=b.device)
    for _ in range(max_iters):
        val, flat = b.abs().reshape(k, -1).max(dim=1)
        active = val > tol
        if not bool(active.any()):
            break
        i, j = flat // r, flat % r
        bj = b[rows, :, j]  # (k, n): column j
        bi = b[rows, i, :].clone()  # (k, r): row i
        bij = b[rows, i, j]
        bi[rows, j] -= 1.0
        upd = bj[:, :, None] * (bi / bij[:, None])[:, None, :]
        b = torch.where(active[:, None, None], b - upd, b)
        piv = torch.where(active[:, None], piv.scatter(1, j[:, None], i[:, None]), piv)
    return piv, b


def maxvol(
    a: torch.Tensor, *, tol: float = 1.05, max_iters: int = 100
) -> tuple[torch.Tensor, torch.Tensor]:
    """Rows of a tall matrix spanning a (locally) maximum-volume square submatrix.

    Starts from the partial-pivoting LU rows of an orthonormal column basis ``q`` of ``a`` and
    swaps rows greedily while some interpolation coefficient exceeds ``tol`` in modulus
    (each swap multiplies ``|det q[piv]|`` by that coefficient).

    Args:
        a: ``(..., n, r)`` float, ``n >= r``; any rank, including rank deficient.
        tol: stop when every ``|coef| <= tol`` (``>= 1``; 1.05 is customary).
        max_iters: most swaps per matrix.

    Returns:
        ``(piv, coef)``: ``piv`` ``(..., r)`` long distinct row indices; ``coef`` ``(..., n, r)``
        with ``coef[..., piv, :] = I`` and ``a = coef @ a[..., piv, :]`` (for full-rank ``a``,
        ``coef = a @ inv(a[piv])``).
    """
    af, batch = _flat("a", a)
    tol = check_positive("tol", tol)
    if tol < 1.0:
        raise ValueError(f"argument 'tol': expected a number >= 1, got {tol}")
    check_int("max_iters", max_iters, minimum=0)
    q = _basis(af)
    piv = _lu_start(q)
    piv, coef = _swap_iterations(_coefficients(q, piv), piv, tol, max_iters)
    n, r = af.shape[1], af.shape[2]
    return piv.reshape(*batch, r), coef.reshape(*batch, n, r)


def rect_maxvol(
    a: torch.Tensor, count: int, *, tol: float = 1.05, max_iters: int = 100
) -> tuple[torch.Tensor, torch.Tensor]:
    """``count >= r`` rows of a tall matrix: square maxvol, then greedy additions.

    Each added row is the one with the largest coefficient norm ``||coef_i||`` (the row worst
    represented by the rows chosen so far), which maximizes the growth of the rectangular
    volume ``det(q[piv]^T q[piv])`` (Mikhalev & Oseledets, "Rectangular maximum-volume
    submatrices and their applications", 2018).

    Args:
        a: ``(..., n, r)`` float, ``n >= r``; any rank.
        count: number of rows, ``r <= count <= n``.
        tol: passed to :func:`maxvol` for the square start.
        max_iters: passed to :func:`maxvol`.

    Returns:
        ``(piv, coef)``: ``piv`` ``(..., count)`` long distinct row indices (the first ``r`` are
        the square maxvol rows); ``coef`` ``(..., n, count)`` with ``a = coef @ a[..., piv, :]``
        (the minimum-norm coefficients ``q @ pinv(q[piv])``).
    """
    af, batch = _flat("a", a)
    k, n, r = af.shape
    check_int("count", count, minimum=r)
    if count > n:
        raise ValueError(f"argument 'count': expected at most n = {n} rows, got {count}")
    q = _basis(af)
    piv, _ = maxvol(q, tol=tol, max_iters=max_iters)
    rows = torch.arange(k, device=af.device)
    c = _coefficients(q, piv)
    taken = torch.zeros(k, n, dtype=torch.bool, device=af.device)
    taken[rows[:, None], piv] = True
    for _ in range(count - r):
        norms = (c * c).sum(-1).masked_fill(taken, -1.0)
        i = norms.argmax(dim=1)
        ci = c[rows, i, :]  # (k, m)
        w = (c @ ci[:, :, None])[:, :, 0] / (1.0 + (ci * ci).sum(-1, keepdim=True))  # (k, n)
        c = torch.cat([c - w[:, :, None] * ci[:, None, :], w[:, :, None]], dim=2)
        taken[rows, i] = True
        piv = torch.cat([piv, i[:, None]], dim=1)
    return piv.reshape(*batch, count), c.reshape(*batch, n, count)
