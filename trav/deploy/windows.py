"""Sliding-window reductions over a square grid (the traversability map's geometric layer),
as separable passes of shifted slices: a handful of in-place adds per window row, the same
code on CPU and CUDA, and far faster on one CPU core than ``max_pool2d`` / a k x k conv."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def _max_run(x: torch.Tensor, k: int, dim: int, n: int) -> torch.Tensor:
    """Max over ``k`` consecutive entries along ``dim`` (``n`` outputs), by doubling: windows of
    1, 2, 4, ... entries, then the largest power of two twice, overlapping (max is exact, so
    this equals the k-step scan with ``log2 k + 1`` passes instead of ``k - 1``)."""
    run, w = x, 1
    while 2 * w <= k:
        m = run.shape[dim] - w
        run = torch.maximum(run.narrow(dim, 0, m), run.narrow(dim, w, m))
        w *= 2
    if w == k:
        return run.narrow(dim, 0, n)
    return torch.maximum(run.narrow(dim, 0, n), run.narrow(dim, k - w, n))


def window_max(x: torch.Tensor, k: int) -> torch.Tensor:
    """(C, n, n) -> (C, n, n): max over the k x k window centred on each cell (-inf outside), as
    two separable passes (a k x k max_pool2d is ~20x slower on one CPU core), each by doubling
    (:func:`_max_run`)."""
    if x.ndim != 3 or x.shape[1] != x.shape[2] or k < 1 or k % 2 == 0:
        raise ValueError(f"window_max takes a (C, n, n) grid and an odd k >= 1, got {tuple(x.shape)}, k={k}")
    n, p = x.shape[-1], k // 2
    xp = F.pad(x, (p, p, p, p), value=float("-inf"))
    rows = _max_run(xp, k, 2, n)
    return _max_run(rows, k, 1, n).contiguous()


def window_moments(v: torch.Tensor, e: torch.Tensor, k: int) -> torch.Tensor:
    """Sums over the k x k window centred on each cell, in window-local cell offsets
    ``(dx, dy)`` (so float32 stays exact): returns nine (n, n) tensors
    ``sum v, v dx, v dy, e, v dx^2, v dx dy, v dy^2, e dx, e dy`` for a validity mask ``v``
    and heights ``e`` (0 where not valid), both (n, n) float32; ``k`` odd. Separable: a row
    pass then a column pass. (With k = 1 the offset sums start from ``x * -0.0``, which adds
    exactly as 0.)"""
    if v.ndim != 2 or v.shape[0] != v.shape[1] or e.shape != v.shape or k < 1 or k % 2 == 0:
        raise ValueError(f"window_moments takes (n, n) v and e and an odd k >= 1, got "
                         f"{tuple(v.shape)}, {tuple(e.shape)}, k={k}")
    n, p = v.shape[0], k // 2
    f = F.pad(torch.stack([v, e]), (p, p, p, p))  # (2, n+2p, n+2p)
    # row pass: r1 = sum (v, e), rx = sum dx (v, e), rxx = sum dx^2 v   (in-place adds, no temps)
    # the first term initialises each sum (0 + x and 0 + d x round exactly as x and d x)
    first = f[:, :, 0:n]
    r1 = first.clone()
    rx = first * float(-p)
    rxx = first[0] * float(p * p)
    for d in range(-p + 1, p + 1):
        sl = f[:, :, d + p : d + p + n]
        r1.add_(sl)
        if d:
            rx.add_(sl, alpha=d)
            rxx.add_(sl[0], alpha=d * d)
    rows = torch.cat([r1[:1], rx[:1], rxx[None], r1[1:], rx[1:]])  # v, v dx, v dx^2, e, e dx
    sel = rows[[0, 1, 3]]
    c1 = rows[:, 0:n].clone()  # column weight 1
    cy = sel[:, 0:n] * float(-p)  # weight dy on v, v dx, e
    cyy = rows[0, 0:n] * float(p * p)  # weight dy^2 on v
    for d in range(-p + 1, p + 1):
        c1.add_(rows[:, d + p : d + p + n])
        if d:
            cy.add_(sel[:, d + p : d + p + n], alpha=d)
            cyy.add_(rows[0, d + p : d + p + n], alpha=d * d)
    return (c1[0], c1[1], cy[0], c1[3], c1[2], cy[1], cyy, c1[4], cy[2])
