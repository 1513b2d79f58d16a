"""The geometric branch shared by ``ours`` and ``ralcf``: per-point step / slope of one scan,
the footprint baseline, and the scores the two methods make of them.

``ours`` (paper Sec. III-A-2): ``T_geo(p) = sum_g w_g exp(-max(0, g(p) - b_g) / c_g)`` with
``b_g`` the ``tau``-th percentile of ``g`` over the points inside the BEV footprint
(:func:`trav.geometry.geometric_score`).

``ralcf`` (Alamikkotervo et al. 2024, ``lidar_autolabeling.py`` of their code): a *height*
score against the trajectory's ground at the point's range and a *gradient* score; see
:func:`ralcf_point_scores` for how we adapt their ring-based terms to an unordered scan.
"""

from __future__ import annotations

import numpy as np

from trav.geometry import geometric_score, step_slope
from trav.geometry.transforms import invert_se3, transform_points


def ours_point_scores(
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
    step_rule: str = "point",
) -> dict[str, np.ndarray | float]:
    """Paper's ``T_geo`` per point, normalised to [0, 1] by ``w_step + w_slope``.

    The normalisation makes ``tau_pos`` / ``tau_neg`` (0.9 / 0.1) mean the same whether both
    terms are used (RELLIS-3D, weights 0.5 + 0.5) or only the step (KITTI-360 / campus: the
    paper says "only consider the step", i.e. ``w_slope = 0``; with ``w_step = 1`` the
    normalisation is the identity).

    Args:
        points: (N, 3+) LiDAR-frame points. in_footprint: (N,) bool (BEV footprint).
        step_rule: :func:`trav.geometry.step_slope`'s: ``"point"`` (the paper's per-point step)
            or ``"block"`` (the grid-level step trav used before; ``conf/labeler/ours.yaml``).
    Returns:
        dict with ``t_geo`` (N,) float64 in [0, 1] (NaN: too few neighbours / out of range),
        ``step`` (N,), ``slope`` (N,), ``b_step``, ``b_slope``.
    """
    out = geometric_score(points, in_footprint, tau=tau, c_step=c_step, c_slope=c_slope,
                          w_step=w_step, w_slope=w_slope, cell=cell, neighbourhood=neighbourhood,
                          max_range=max_range, step_rule=step_rule)
    total = float(w_step + w_slope)
    if total <= 0:
        raise ValueError("w_step + w_slope must be > 0")
    # same arithmetic as t_geo_unit (the map's caller); geometric_score also returns step/slope
    out["t_geo"] = np.asarray(out["t_geo"]) / total
    return out


def ralcf_point_scores(
    points: np.ndarray,
    in_footprint: np.ndarray,
    future_poses: np.ndarray,
    T_world_lidar: np.ndarray,
    *,
    h: float,
    height_std: float = 0.1,
    gradient_std: float = 0.05,
    tau: float = 90.0,
    cell: float = 0.2,
    neighbourhood: int = 1,
    max_range: float = 80.0,
    T_base_lidar: np.ndarray | None = None,
) -> np.ndarray:
    """RALCF's LiDAR label per point, in [0, 1] (NaN: undecided).

    RALCF works on scan rings: on each ring it takes the trajectory point as reference and
    scores the ring's points by (a) height above the reference, ``exp(-dz^2 / height_std^2)``
    (1 when lower), and (b) the accumulated height increase walking along the ring away from
    the trajectory, ``exp(-g^2 / gradient_std^2)``, ignoring increases no larger than those
    between the wheels; the point's label is the mean of the two (NaN if either is).

    Our scans are unordered, so we adapt both terms (the standard deviations are theirs,
    ``params_kitti360.yaml``: height 0.1 m, gradient 0.05 m):
    (a) the reference height of a point is the trajectory's ground (``pose z - h``, in the
        current LiDAR frame) at the same horizontal range, interpolated between future poses
        (a level LiDAR's ring is a range band);
    (b) the "gradient" is the local step (max - min z in a ``(2k+1)`` cell block,
        :func:`trav.geometry.step_slope`) above the footprint's ``tau``-percentile step (the
        "between the wheels" tolerance).

    Args:
        points: (N, 3+) in the geometry frame: the base frame with ``T_base_lidar``, else the
            LiDAR frame. in_footprint: (N,) bool. future_poses: (k, 4, 4) ``T_world_lidar``.
        T_world_lidar: (4, 4) current pose. h: sensor height (m; unused with ``T_base_lidar``).
        T_base_lidar: optional (4, 4) LiDAR -> base frame; the trajectory's ground is then the
            base origins of the future poses, in the current base frame.
    Returns:
        (N,) float64.
    """
    p = np.asarray(points)[:, :3].astype(np.float64)
    T_lidar_world = invert_se3(np.asarray(T_world_lidar, np.float64))
    fut = np.asarray(future_poses, np.float64)
    if T_base_lidar is not None:
        T_bl = np.asarray(T_base_lidar, np.float64)
        ground = (T_bl @ T_lidar_world @ fut @ invert_se3(T_bl))[:, :3, 3]
    else:
        ground = transform_points(T_lidar_world, fut[:, :3, 3])
        ground[:, 2] -= h  # drop along (approximately) the LiDAR z; exact for a level sensor
    g_rng = np.hypot(ground[:, 0], ground[:, 1])
    order = np.argsort(g_rng)
    rng = np.hypot(p[:, 0], p[:, 1])
    z_ref = np.interp(rng, g_rng[order], ground[order, 2])
    dz = p[:, 2] - z_ref
    height = np.where(dz > 0, np.exp(-(dz**2) / height_std**2), 1.0)

    # RALCF's own term (the height increase along a ring), not the paper's per-point step: the
    # grid-level max - min of the block, as in trav before issue 22
    step, _ = step_slope(p, cell=cell, neighbourhood=neighbourhood, max_range=max_range, step_rule="block")
    fin = np.asarray(in_footprint, bool) & np.isfinite(step)
    b = float(np.percentile(step[fin], tau)) if fin.any() else 0.0
    g = np.maximum(0.0, step - b)
    gradient = np.exp(-(g**2) / gradient_std**2)  # NaN where step is NaN
    return 0.5 * (height + gradient)
