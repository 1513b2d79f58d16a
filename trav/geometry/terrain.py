"""Per-point geometric terrain terms (paper Sec. III-A-2, geometric branch).

``step`` (height spread) and ``slope`` (tilt of the local plane) are computed for every point
of a single LiDAR scan, in the LiDAR frame (x fwd, y left, z up), then turned into the
geometric traversability score ``T_geo`` against a baseline measured inside the footprint.

Neighbourhood: instead of a per-point radius search we bin points into an xy grid of ``cell``
metres and give every point the statistics of the ``(2k+1) x (2k+1)`` block of cells around
its own cell (``k = neighbourhood``), i.e. a square neighbourhood about ``(2k+1)*cell`` wide.
This approximates the radius search (all points of a cell share the result) and is chosen for
speed: all reductions are bincounts / ufunc.at over points and gathers over occupied cells.
"""

from __future__ import annotations

import numpy as np

# per-cell moment columns: n, Σx, Σy, Σz, Σxx, Σxy, Σxz, Σyy, Σyz, Σzz
_N_MOM = 10
#: ``step_slope``'s step rules (its docstring)
STEP_RULES = ("block", "point")


def _block_offsets(k: int, ny: int) -> np.ndarray:
    d = np.arange(-k, k + 1)
    return (d[:, None] * ny + d[None, :]).ravel()


def step_slope(
    points: np.ndarray,
    *,
    cell: float = 0.2,
    neighbourhood: int = 1,
    max_range: float = 80.0,
    min_neighbours: int = 3,
    step_rule: str = "point",
) -> tuple[np.ndarray, np.ndarray]:
    """Per-point step and slope from one scan.

    Args:
        points: (N, 3+) LiDAR-frame points (extra columns ignored).
        cell: xy cell size (metres).
        neighbourhood: ``k``, the block half-width in cells (block = (2k+1)^2 cells).
        max_range: points with horizontal range ``hypot(x, y)`` above this get NaN.
        min_neighbours: points whose block holds fewer points get NaN.
        step_rule: ``"block"``: a point's step is ``max z - min z`` over its block, the same for
            every point of a cell (a grid-level value: the ground beside a car takes the car's
            height); ``"point"``: the point's own height above the lowest point of its block,
            ``z_p - min z`` (the paper computes step "directly on each point ... rather than on
            grid-level representations", Sec. III-A-2: the car's points keep a large step, the
            ground at its foot gets ~0). The block, and so the slope, is the same for both.

    Returns:
        ``(step (N,) float64 metres >= 0, slope (N,) float64 radians in [0, pi/2])``;
        ``slope`` is the angle between the block covariance's smallest-eigenvalue eigenvector
        (the fitted plane's normal) and the z axis.
    """
    if step_rule not in STEP_RULES:
        raise ValueError(f"step_rule must be one of {STEP_RULES}, got {step_rule!r}")
    p = np.asarray(points)[:, :3].astype(np.float64, copy=False)
    N = len(p)
    step = np.full(N, np.nan)
    slope = np.full(N, np.nan)
    ok = np.isfinite(p).all(axis=1)
    ok[ok] = np.hypot(p[ok, 0], p[ok, 1]) <= max_range
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return step, slope
    q = p[idx]
    k = int(neighbourhood)
    ij = np.floor(q[:, :2] / cell).astype(np.int64)
    ij -= ij.min(axis=0) - k  # pad by k so block neighbours never leave the dense grid
    ny = int(ij[:, 1].max()) + k + 1
    nx = int(ij[:, 0].max()) + k + 1
    lin = ij[:, 0] * ny + ij[:, 1]

    # dense grid -> compact ids of occupied cells (a lookup table, no sort)
    occ_mask = np.zeros(nx * ny, bool)
    occ_mask[lin] = True
    occ = np.flatnonzero(occ_mask)
    M = len(occ)
    lut = np.full(nx * ny, M, dtype=np.int64)  # M = the "empty" row appended below
    lut[occ] = np.arange(M)
    cid = lut[lin]

    # raw moments in float64: at 80 m, x^2 ~ 6e3 so the E[xx] - E[x]^2 cancellation costs
    # ~1e-12 m^2, far below the ~1e-6 m^2 variance of even a very flat patch.
    x, y, z = q[:, 0], q[:, 1], q[:, 2]
    cols = (np.ones_like(x), x, y, z, x * x, x * y, x * z, y * y, y * z, z * z)
    mom = np.zeros((M + 1, _N_MOM))
    for j, w in enumerate(cols):
        mom[:M, j] = np.bincount(cid, weights=w, minlength=M)
    zmin = np.full(M + 1, np.inf)
    zmax = np.full(M + 1, -np.inf)
    np.minimum.at(zmin, cid, z)
    np.maximum.at(zmax, cid, z)

    # aggregate over the block of each occupied cell by gathering its neighbours
    S = np.zeros((M, _N_MOM))
    bmin = np.full(M, np.inf)
    bmax = np.full(M, -np.inf)
    for off in _block_offsets(k, ny):
        nb = lut[occ + off]
        S += mom[nb]
        np.minimum(bmin, zmin[nb], out=bmin)
        np.maximum(bmax, zmax[nb], out=bmax)

    n = S[:, 0]
    good = n >= max(min_neighbours, 1)
    Sg = S[good]
    ng = Sg[:, 0]
    mean = Sg[:, 1:4] / ng[:, None]
    C = np.empty((len(Sg), 3, 3))
    pairs = ((0, 0, 4), (0, 1, 5), (0, 2, 6), (1, 1, 7), (1, 2, 8), (2, 2, 9))
    for a, b, col in pairs:
        C[:, a, b] = C[:, b, a] = Sg[:, col] / ng - mean[:, a] * mean[:, b]
    _, vecs = np.linalg.eigh(C)  # ascending eigenvalues; [:, :, 0] = plane normal
    nz = np.abs(vecs[:, 2, 0])
    cell_slope = np.full(M, np.nan)
    cell_slope[good] = np.arccos(np.clip(nz, 0.0, 1.0))
    if step_rule == "point":
        cell_min = np.where(good, bmin, np.nan)
        step[idx] = z - cell_min[cid]
    else:
        step[idx] = np.where(good, bmax - bmin, np.nan)[cid]
    slope[idx] = cell_slope[cid]
    return step, slope


def geometric_baseline(values: np.ndarray, in_footprint: np.ndarray, tau: float = 80.0) -> float:
    """Paper's ``b_g``: the ``tau``-th percentile of the finite ``values`` (N,) of the points
    inside the footprint (``in_footprint`` (N,) bool); 0.0 when there are none."""
    v = np.asarray(values, dtype=np.float64)[np.asarray(in_footprint, bool)]
    v = v[np.isfinite(v)]
    return float(np.percentile(v, tau)) if len(v) else 0.0


def _is_tensor(x) -> bool:
    return type(x).__module__.startswith("torch")


def t_geo(
    step,
    slope,
    *,
    b_step,
    b_slope,
    c_step: float,
    c_slope: float,
    w_step: float,
    w_slope: float,
):
    """Geometric traversability score (paper's equation), one function for both callers:
    ``T_geo = sum_g w_g * exp(-max(0, g - b_g) / c_g)`` for g in {step, slope}.

    The labeler scores scan points (numpy); the traversability map
    (:mod:`trav.deploy.mapping`) scores map cells (torch tensors, CPU or CUDA), so the same
    numbers mean the same thing in both.

    Args:
        step: (N,) or (H, W) metres; slope: same shape, radians (may be ``None`` when
            ``w_slope == 0``). Numpy arrays or torch tensors.
        b_*: baselines (same units; float or 0-d tensor), c_*: scales (> 0), w_*: weights.
    Returns:
        float64 numpy array for numpy input, a tensor of the input's dtype and device for
        tensor input, in ``[0, w_step + w_slope]``; NaN where a used input is NaN. With
        ``w_slope == 0`` the slope term is skipped entirely (its NaNs do not propagate).
    """
    if _is_tensor(step):
        import torch

        exp, relu = torch.exp, torch.relu
    else:
        exp, relu = np.exp, (lambda v: np.maximum(0.0, v))
        step = np.asarray(step, dtype=np.float64)
        slope = None if slope is None else np.asarray(slope, dtype=np.float64)
    out = w_step * exp(-relu(step - b_step) / c_step)
    if w_slope != 0:
        if slope is None:
            raise ValueError("t_geo: slope is required when w_slope != 0")
        out = out + w_slope * exp(-relu(slope - b_slope) / c_slope)
    return out


def t_geo_unit(step, slope, *, w_step: float, w_slope: float, **kw):
    """:func:`t_geo` divided by ``w_step + w_slope``: in [0, 1] whichever terms are used, so
    thresholds (``tau_pos`` / ``tau_neg``, the map's fusion) mean the same for a step-only
    setting (KITTI-360 / campus, ``w_slope = 0``) and for step + slope (RELLIS-3D)."""
    total = float(w_step + w_slope)
    if total <= 0:
        raise ValueError("w_step + w_slope must be > 0")
    return t_geo(step, slope, w_step=w_step, w_slope=w_slope, **kw) / total


def geometric_score(
    points: np.ndarray,
    in_footprint: np.ndarray,
    *,
    tau: float = 80.0,
    c_step: float = 0.1,
    c_slope: float = 0.15,
    w_step: float = 0.5,
    w_slope: float = 0.5,
    cell: float = 0.2,
    neighbourhood: int = 1,
    max_range: float = 80.0,
    min_neighbours: int = 3,
    step_rule: str = "point",
) -> dict[str, np.ndarray | float]:
    """step/slope -> footprint baselines -> ``T_geo`` for one scan (defaults: RELLIS-3D values).

    Args:
        points: (N, 3+) LiDAR-frame points. in_footprint: (N,) bool, e.g. from
            :func:`trav.geometry.footprint.points_in_mask_bev`.
        step_rule: :func:`step_slope`'s (``"block"`` or ``"point"``).
    Returns:
        dict with ``step`` (N,), ``slope`` (N,), ``t_geo`` (N,) float64 and the float baselines
        ``b_step``, ``b_slope``.
    """
    step, slope = step_slope(
        points, cell=cell, neighbourhood=neighbourhood, max_range=max_range,
        min_neighbours=min_neighbours, step_rule=step_rule,
    )
    b_step = geometric_baseline(step, in_footprint, tau)
    b_slope = geometric_baseline(slope, in_footprint, tau)
    t = t_geo(step, slope, b_step=b_step, b_slope=b_slope, c_step=c_step, c_slope=c_slope,
              w_step=w_step, w_slope=w_slope)
    return {"step": step, "slope": slope, "t_geo": t, "b_step": b_step, "b_slope": b_slope}
