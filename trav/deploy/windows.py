"""Sliding-window reductions over a square grid (the traversability map's geometric layer),
as separable passes of shifted slices: a handful of in-place adds per window row, the same
code on CPU and CUDA, and far faster on one CPU core than ``max_pool2d`` / a k x k conv."""

from __future__ import annotations

import torch
import torch.nn.functional as F


def window_max(x: torch.Tensor, k: int) -> torch.Tensor:
    """(C, n, n) -> (C, n, n): max over the k x k window centred on each cell (-inf outside), as
    two separable passes of shifted slices (a k x k max_pool2d is ~20x slower on one CPU core)."""
    n, p = x.shape[-1], k // 2
    xp = F.pad(x, (p, p, p, p), value=float("-inf"))
    rows = xp[:, :, 0:n].clone()
    for d in range(1, k):
        torch.maximum(rows, xp[:, :, d : d + n], out=rows)
    out = rows[:, 0:n].clone()
    for d in range(1, k):
        torch.maximum(out, rows[:, d : d + n], out=out)
    return out


def window_moments(v: torch.Tensor, e: torch.Tensor, k: int) -> torch.Tensor:
    """Sums over the k x k window centred on each cell, in window-local cell offsets
    ``(dx, dy)`` (so float32 stays exact): returns nine (n, n) tensors
    ``sum v, v dx, v dy, e, v dx^2, v dx dy, v dy^2, e dx, e dy`` for a validity mask ``v``
    and heights ``e`` (0 where not valid). Separable: a row pass then a column pass."""
    n, p = v.shape[0], k // 2
    f = F.pad(torch.stack([v, e]), (p, p, p, p))  # (2, n+2p, n+2p)
    # row pass: r1 = sum (v, e), rx = sum dx (v, e), rxx = sum dx^2 v   (in-place adds, no temps)
    r1 = torch.zeros(2, n + 2 * p, n, device=v.device, dtype=v.dtype)
    rx, rxx = torch.zeros_like(r1), torch.zeros_like(r1[0])
    for d in range(-p, p + 1):
        sl = f[:, :, d + p : d + p + n]
        r1.add_(sl)
        if d:
            rx.add_(sl, alpha=d)
            rxx.add_(sl[0], alpha=d * d)
    rows = torch.cat([r1[:1], rx[:1], rxx[None], r1[1:], rx[1:]])  # v, v dx, v dx^2, e, e dx
    c1 = torch.zeros(5, n, n, device=v.device, dtype=v.dtype)  # column weight 1
    cy = torch.zeros(3, n, n, device=v.device, dtype=v.dtype)  # weight dy on v, v dx, e
    cyy = torch.zeros(n, n, device=v.device, dtype=v.dtype)  # weight dy^2 on v
    sel = rows[[0, 1, 3]]
    for d in range(-p, p + 1):
        c1.add_(rows[:, d + p : d + p + n])
        if d:
            cy.add_(sel[:, d + p : d + p + n], alpha=d)
            cyy.add_(rows[0, d + p : d + p + n], alpha=d * d)
    return (c1[0], c1[1], cy[0], c1[3], c1[2], cy[1], cyy, c1[4], cy[2])
