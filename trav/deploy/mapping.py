"""A robot-centric traversability elevation map (paper Sec. IV-E: the network "integrated into
the elevation mapping framework [Miki et al.], in combination with the geometric
traversability layer").

A plain Python object, not ROS-bound: ``m = TraversabilityMap(...)``, then per scan
``m.update(frame, prediction)`` and ``m.layers()``. Everything is vectorised torch, so the same
code runs on CPU and CUDA (``device=``).

Grid and frames
---------------
* World frame ``G`` of the poses (``frame.pose = T_world_lidar``), z up. The grid is
  axis-aligned with ``G``'s x / y; cell ``(row i, col j)`` covers
  ``[ox + j r, ox + (j+1) r) x [oy + i r, oy + (i+1) r)`` with ``(ox, oy)`` =
  :attr:`TraversabilityMap.origin` (lower-left corner) and ``r`` = resolution, so rows grow
  with world y (flip vertically for an image with north up).
* The grid is centred on the robot's **base** (``calib.T_base_lidar``, gravity-aligned, origin
  on the ground) where the calibration gives one, else on the LiDAR. When the robot moves by
  whole cells the layers are shifted in place (one pre-allocated scratch copy, no new grid);
  a jump of a whole grid or more clears it and counts a re-centre (:attr:`recentres`).

Per scan (as elevation_mapping_cupy does, with its defaults where it has one)
---------------------------------------------------------------------------
1. NaN / inf points, points closer than ``min_range`` to the sensor (the robot's own body)
   and points above a height ramp over the base (ceilings, tree crowns) are dropped.
2. Each point's height variance is ``noise_factor * d^2`` (``d``: range from the sensor);
   the scan's points in a cell are merged by inverse-variance weighting, and the result is
   fused into the cell with a 1-D Kalman update. A measurement further than
   ``mahalanobis_thresh`` standard deviations from the cell only raises its variance by
   ``outlier_variance`` (moving objects and outliers fade instead of smearing the surface).
3. Geometric layer from the map itself: step (max - min elevation; ``step="cell"``: the
   cell's height above the window's lowest) and slope (least-squares
   plane over the observed cells) in a ``geo_window`` square around each cell, scored with the
   labeler's own ``T_geo`` (:func:`trav.geometry.terrain.t_geo_unit`, same ``c_*``, ``w_*``)
   against baselines ``b_g`` that say how rough the ground the robot drives on is (below).
   While no baseline can be had, the layer is unknown (NaN), never scored against 0.
   The layer is computed when it is read (:meth:`TraversabilityMap.layers`, ``b_step``, ...),
   from the state the last update left, so a reader gets exactly what an update-time layer
   would be, and scans fused between two reads (a 10 Hz LiDAR, a map published at 2 Hz) do
   not pay for it.

Baselines (``baseline=``; docs/deploy.md "The geometric layer's baseline")
-------------------------------------------------------------------------
The labeler's ``b_g`` is the ``tau``-th percentile of step / slope over the robot's *future*
footprint, which the LiDAR sees ahead. The map's analogue, the cells under the robot *now*,
are the ones a real LiDAR never sees: its minimum range and the robot's own body hide a
blind zone of a few metres around it (RELLIS-3D's Ouster: no ground within ~4 m). With
``b_g = 0`` the ordinary roughness of grass or gravel reads as a step. So:

* ``driven`` (default): the ``tau``-th percentile over the cells the robot has driven over
  (a per-cell flag that moves with the grid, set under the footprint every scan) within
  ``driven_radius`` of the base that the map had observed, i.e. as the map saw them before
  the robot got there (the map remembers them). The labeler's rule, looking back instead of
  ahead. With fewer than ``min_baseline_cells`` such cells (the first scans of a drive):
* ``ring``: over the observed cells within ``ring_radius`` of the base whose height is within
  ``ring_height`` of the base's ground height (the ground just outside the blind zone), the
  ``tau``-th percentile estimated from below the median, ``2 q50 - q(100 - tau)`` (for a
  symmetric spread it equals the ``tau``-th percentile): the height gate keeps the tops of
  bushes and rocks out, and the mirrored estimate ignores the upper half, where the ground
  cells whose window reaches an obstacle's flank or a curb lie.
* ``footprint``: the cells under the footprint now (the first version's rule; with a
  blind zone it has no cells until the robot has driven a footprint's length).
* ``zero``: ``b_g = 0``.
4. Semantic layer: per-cell running mean of the network's per-point probabilities.
5. Fused: ``w_geo * geo + (1 - w_geo) * sem`` where both exist, each alone where only one
   does (elevation_mapping_cupy's TravFusion: a weighted mean of the two).

Simplifications, said plainly: one height per cell (no multi-level / overhang handling beyond
the height ramp), no visibility clean-up of cells seen through, no drift compensation.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from trav.data import check_rigid
from trav.deploy.windows import window_max, window_moments
from trav.geometry.terrain import t_geo_unit

#: The layers :meth:`TraversabilityMap.layers` returns, each (n, n) float32.
LAYERS = ("elevation", "variance", "geo_trav", "sem_trav", "trav", "observed_count")

#: ``baseline=`` options (see the module docstring).
BASELINES = ("driven", "ring", "footprint", "zero")

#: ``step=`` options: ``window`` = max - min over the window (a robot centred on the cell: an
#: obstacle's neighbours within half a window read as its step); ``cell`` = the cell's height
#: above the window's lowest cell (the cell's own step; obstacles not widened).
STEPS = ("window", "cell")

# channels of the shifted state: Kalman mean / variance, semantic sum / count, scans seen,
# driven over (1 where the robot's footprint has been)
_ELEV, _VAR, _SEM_SUM, _SEM_CNT, _COUNT, _DRIVEN = range(6)


class TraversabilityMap:
    """Robot-centric 2.5D traversability grid (see the module docstring for the method).

    Args:
        size: side of the square grid (m). resolution: cell side (m).
        device: torch device of the layers (``"cpu"``, ``"cuda"``).
        noise_factor: per-point height variance = this * range^2 (m^2 / m^2).
        mahalanobis_thresh: gate of the Kalman update (standard deviations).
        outlier_variance: added to a cell's variance by a gated-out measurement (m^2).
        min_range: points closer to the sensor are dropped (m).
        max_height, ramp_slope, ramp_start: a point is dropped when its height above the
            base exceeds ``max_height + ramp_slope * max(0, horizontal distance - ramp_start)``.
        geo_window: side of the step / slope window (m; rounded to an odd number of cells).
        min_window_cells: fewer observed cells in the window give no geometric value.
        c_step, c_slope, w_step, w_slope, tau: the labeler's ``T_geo`` parameters.
        footprint_radius: radius (m) of the robot's footprint: the cells it drives over.
        baseline: how ``b_g`` is found: ``driven`` (falling back to ``ring``), ``ring``,
            ``footprint`` or ``zero`` (module docstring). :attr:`b_step`, :attr:`b_slope` hold
            the values of the last update's layer (NaN: none, the layer is unknown) and
            :attr:`baseline_source` the rule that gave them (``"none"``: no rule could).
        driven_radius: driven-over cells within this distance of the base give ``b_g`` (m).
        min_baseline_cells: a rule with fewer cells gives no baseline.
        ring_radius, ring_height: the ``ring`` rule's distance from the base (m) and height
            gate around the base's ground height (m).
        w_geo: weight of the geometric layer in the fused layer.
        step: the step statistic, ``window`` (max - min over the window: a robot centred on
            the cell) or ``cell`` (the cell's height above the window's lowest cell: obstacles
            are not widened by half a window; :data:`STEPS`, docs/deploy.md).
    """

    def __init__(self, *, size: float = 30.0, resolution: float = 0.1, device: str | torch.device = "cpu",
                 noise_factor: float = 0.05, mahalanobis_thresh: float = 2.0, outlier_variance: float = 0.01,
                 min_range: float = 0.5, max_height: float = 1.5, ramp_slope: float = 0.3,
                 ramp_start: float = 1.0, geo_window: float = 1.0, min_window_cells: int = 4,
                 c_step: float = 0.1, c_slope: float = 0.15, w_step: float = 0.5, w_slope: float = 0.5,
                 tau: float = 80.0, footprint_radius: float = 0.5, baseline: str = "driven",
                 driven_radius: float = 1.0, min_baseline_cells: int = 20, ring_radius: float = 6.0,
                 ring_height: float = 0.3, w_geo: float = 0.5, step: str = "window"):
        # the grid's n cells (below), not size < 3 x resolution: 3 x 0.1 > 0.3 in floats
        if resolution <= 0 or round(size / resolution) < 3:
            raise ValueError(f"map: need resolution > 0 and size >= 3 cells, got size={size}, resolution={resolution}")
        if baseline not in BASELINES:
            raise ValueError(f"map.baseline must be one of {', '.join(BASELINES)}, got {baseline!r}")
        if step not in STEPS:
            raise ValueError(f"map.step must be one of {', '.join(STEPS)}, got {step!r}")
        self.step = step
        if not 0.0 <= w_geo <= 1.0:
            raise ValueError(f"map.w_geo must be in [0, 1], got {w_geo}")
        self.resolution = float(resolution)
        self.n = int(round(size / resolution))
        self.device = torch.device(device)
        self.noise_factor, self.gate, self.outlier_variance = float(noise_factor), float(mahalanobis_thresh), float(outlier_variance)
        self.min_range, self.max_height = float(min_range), float(max_height)
        self.ramp_slope, self.ramp_start = float(ramp_slope), float(ramp_start)
        self.k = max(3, int(round(geo_window / resolution)) | 1)
        self.min_window_cells = int(min_window_cells)
        self.score = dict(c_step=float(c_step), c_slope=float(c_slope), w_step=float(w_step), w_slope=float(w_slope))
        self.tau, self.baseline, self.w_geo = float(tau), baseline, float(w_geo)
        n = self.n
        self._state = torch.zeros(6, n, n, device=self.device)
        self._scratch = torch.empty_like(self._state)
        self._acc = torch.zeros(4, n * n + 1, device=self.device)  # per-scan bins + a "dropped" bin
        self._geo = torch.full((n, n), float("nan"), device=self.device)
        rr = self.resolution * (torch.arange(n, device=self.device) - n // 2)
        d2 = rr[:, None] ** 2 + rr[None, :] ** 2
        self._footprint = d2 <= max(float(footprint_radius), self.resolution) ** 2
        rows = torch.nonzero(self._footprint.any(1)).squeeze(1)  # the footprint's bounding box
        self._fp_box = (slice(int(rows[0]), int(rows[-1]) + 1),) * 2
        self._footprint_patch = self._footprint[self._fp_box]
        self._near = d2 <= float(driven_radius) ** 2
        self._ring = d2 <= float(ring_radius) ** 2
        self.min_baseline_cells = max(1, int(min_baseline_cells))
        self.ring_height = float(ring_height)
        self._ix0: int | None = None  # global cell index of column 0 / row 0
        self._iy0: int | None = None
        self.base_z = 0.0
        self.recentres = 0
        self.updates = 0
        self._b = (float("nan"), float("nan"), "none")  # b_step, b_slope, rule of the last geometric layer
        self._geo_stale = False

    # ---- grid placement ----------------------------------------------------------------------

    @property
    def origin(self) -> tuple[float, float]:
        """World ``(x, y)`` of the grid's lower-left corner (cell (0, 0)'s corner), metres."""
        if self._ix0 is None:
            return (0.0, 0.0)
        return (self._ix0 * self.resolution, self._iy0 * self.resolution)

    def _move_to(self, x: float, y: float) -> None:
        ix0 = math.floor(x / self.resolution) - self.n // 2
        iy0 = math.floor(y / self.resolution) - self.n // 2
        if self._ix0 is None:
            self._ix0, self._iy0 = ix0, iy0
            return
        dx, dy = ix0 - self._ix0, iy0 - self._iy0
        self._ix0, self._iy0 = ix0, iy0
        if dx == 0 and dy == 0:
            return
        n = self.n
        if abs(dx) >= n or abs(dy) >= n:  # nothing of the old grid overlaps the new one
            self._state.zero_()
            self.recentres += 1
            return
        # new cell (i, j) is old cell (i + dy, j + dx): copy the overlap into the scratch grid,
        # zero only the strips that entered the grid, copy it back (no new grid, and _state
        # stays the same tensor)
        new, old = self._scratch, self._state
        i0, i1, j0, j1 = max(0, -dy), n - max(0, dy), max(0, -dx), n - max(0, dx)
        new[:, i0:i1, j0:j1] = old[:, max(0, dy) : n - max(0, -dy), max(0, dx) : n - max(0, -dx)]
        new[:, :i0].zero_()
        new[:, i1:].zero_()
        new[:, i0:i1, :j0].zero_()
        new[:, i0:i1, j1:].zero_()
        old.copy_(new)

    # ---- the update ---------------------------------------------------------------------------

    def update(self, frame, prediction=None) -> None:
        """Fuse one :class:`~trav.data.Frame` (its raw scan, ``pose`` and calib) and optionally
        its :class:`~trav.deploy.prediction.Prediction` (``point_prob`` aligned with
        ``frame.points``). A frame without a pose raises ``ValueError``."""
        if frame.pose is None:
            raise ValueError(f"frame {frame.key} has no pose: the map needs T_world_lidar (poses.txt)")
        prob = None if prediction is None else prediction.point_prob
        self.update_points(frame.points, frame.pose, prob, T_base_lidar=frame.calib.T_base_lidar,
                           lidar_height=frame.calib.lidar_height)

    def update_points(self, points, T_world_lidar: np.ndarray, point_prob=None, *,
                      T_base_lidar: np.ndarray | None = None, lidar_height: float | None = None) -> None:
        """Fuse one scan.

        Args:
            points: (N, 3+) LiDAR-frame points (numpy or tensor; NaN rows allowed, dropped).
            T_world_lidar: (4, 4) float64 pose of the scan.
            point_prob: optional (N,) traversability probability per point, NaN where unknown.
            T_base_lidar: optional (4, 4) LiDAR -> gravity-aligned base (grid centre, height
                filter). Without it the base is the LiDAR moved down by ``lidar_height``.
        """
        T = np.asarray(T_world_lidar, dtype=np.float64)
        check_rigid(T, "T_world_lidar (frame pose)")
        if T_base_lidar is not None:
            T_wb = T @ np.linalg.inv(np.asarray(T_base_lidar, dtype=np.float64))
            base = T_wb[:3, 3]
        else:
            base = T[:3, 3] - np.array([0.0, 0.0, float(lidar_height or 0.0)])
        self._move_to(float(base[0]), float(base[1]))
        # the geometric layer is computed when read (:meth:`_fresh`); from here on the state
        # differs from the one it was computed on (a shifted grid, then the fused scan)
        self._geo_stale = True
        ox, oy = self.origin
        dev = self.device
        # column-major (3, N): reductions and the rotation run along contiguous rows
        if torch.is_tensor(points):
            pc = points[:, :3].T.to(device=dev, dtype=torch.float32).contiguous()
        else:
            pc = torch.from_numpy(np.ascontiguousarray(np.asarray(points, dtype=np.float32)[:, :3].T)).to(dev)
        R = torch.as_tensor(T[:3, :3], dtype=torch.float32, device=dev)
        # translate in float64 on the host so world coordinates far from 0 keep cm precision
        t = torch.as_tensor(T[:3, 3] - np.array([ox, oy, 0.0]), dtype=torch.float32, device=dev)
        rng2 = (pc * pc).sum(0)
        w = torch.addmm(t[:, None], R, pc)  # (3, N): x, y from the grid origin, z world
        bx, by = float(base[0] - ox), float(base[1] - oy)
        self.base_z = float(base[2])
        dx, dy = w[0] - bx, w[1] - by
        ceiling = self.max_height + self.ramp_slope * torch.relu(torch.sqrt(dx * dx + dy * dy) - self.ramp_start)
        ij = torch.floor(w[:2] * (1.0 / self.resolution))
        n = self.n
        keep = ((rng2 >= self.min_range ** 2) & (w[2] - self.base_z <= ceiling)  # NaN rows fail every comparison
                & (ij[0] >= 0) & (ij[0] < n) & (ij[1] >= 0) & (ij[1] < n))
        drop = ~keep
        # every point goes to a bin; dropped ones to the extra bin n*n (no boolean gathers)
        # masked_fill rather than where-with-a-scalar: several times faster on CPU
        lin = (ij[1] * n + ij[0]).masked_fill_(drop, float(n * n)).long()
        inv_v = (1.0 / (self.noise_factor * rng2.clamp_min(self.min_range ** 2))).masked_fill_(drop, 0.0)
        acc = self._acc
        acc.zero_()
        acc[0].index_add_(0, lin, inv_v)
        acc[1].index_add_(0, lin, inv_v * w[2].masked_fill(drop, 0.0))
        # the Kalman update touches only the cells this scan hit (a spinning LiDAR's scan hits
        # ~8-13% of a 30 m grid): gather them, update, scatter back
        cells = torch.nonzero(acc[0, : n * n] > 0).squeeze(1)
        Wc, Zc = acc[0, cells], acc[1, cells]
        z_m, v_m = Zc / Wc, 1.0 / Wc
        st = self._state
        flat = st.view(6, n * n)
        h, v, cnt = flat[_ELEV, cells], flat[_VAR, cells], flat[_COUNT, cells]
        seen = cnt > 0
        fuse = seen & ((z_m - h).abs() <= self.gate * torch.sqrt(v + v_m))
        new_h = torch.where(fuse, (h * v_m + z_m * v) / (v + v_m).clamp_min(1e-12), torch.where(seen, h, z_m))
        new_v = torch.where(fuse, v * v_m / (v + v_m).clamp_min(1e-12),
                            torch.where(seen, v + self.outlier_variance, v_m))
        flat[_ELEV, cells] = new_h
        flat[_VAR, cells] = new_v
        flat[_COUNT, cells] = cnt + 1.0
        st[_DRIVEN][self._fp_box].masked_fill_(self._footprint_patch, 1.0)  # the base is the grid's centre cell
        if point_prob is not None:
            pp = torch.as_tensor(np.asarray(point_prob) if not torch.is_tensor(point_prob) else point_prob,
                                 dtype=torch.float32, device=dev)
            if pp.shape[0] != pc.shape[1]:
                raise ValueError(f"point_prob has {pp.shape[0]} rows but the scan {pc.shape[1]}: "
                                 "Prediction.point_prob must be aligned with frame.points")
            ok = keep & torch.isfinite(pp)
            acc[2].index_add_(0, lin, pp.masked_fill(~ok, 0.0))
            acc[3].index_add_(0, lin, ok.float())
            flat[_SEM_SUM, cells] += acc[2, cells]  # points with a probability lie in hit cells
            flat[_SEM_CNT, cells] += acc[3, cells]
        self.updates += 1

    # ---- the geometric layer (computed when read) ---------------------------------------------

    @property
    def b_step(self) -> float:
        """The step baseline ``b_g`` (m) of the geometric layer as of the last update (NaN: none)."""
        return self._fresh()[0]

    @property
    def b_slope(self) -> float:
        """The slope baseline ``b_g`` (rad) as of the last update (NaN: none)."""
        return self._fresh()[1]

    @property
    def baseline_source(self) -> str:
        """The rule that gave the baselines as of the last update (``"none"``: no rule could)."""
        return self._fresh()[2]

    def _fresh(self) -> tuple[float, float, str]:
        """Recompute the geometric layer if a scan was fused since it was last computed. It
        depends only on the current state (elevation, counts, driven-over cells, the base's
        height), so computing it at read time gives exactly the layer an update would have
        left, and scans that nobody reads in between cost nothing here."""
        if self._geo_stale:
            self._update_geometric()
            self._geo_stale = False
        return self._b

    def _update_geometric(self) -> None:
        """Step / slope in a k x k window over the observed cells, scored with ``T_geo``."""
        st = self._state
        valid = st[_COUNT] > 0
        vf = valid.float()
        E = (st[_ELEV] - self.base_z) * vf  # heights near 0: precise sums; 0 where unobserved
        k, r = self.k, self.resolution
        # masked_fill, not where with a scalar: the latter is ~10x slower on CPU
        zmax, neg_zmin = window_max(torch.stack([E, -E]).masked_fill_(~valid, float("-inf")), k)
        zmin = -neg_zmin
        S = window_moments(vf, E, k)
        cnt = S[0].clamp_min(1.0)
        mx, my, mz = S[1] / cnt, S[2] / cnt, S[3] / cnt
        cxx, cxy, cyy = S[4] / cnt - mx * mx, S[5] / cnt - mx * my, S[6] / cnt - my * my
        cxz, cyz = (S[7] / cnt - mx * mz) / r, (S[8] / cnt - my * mz) / r  # offsets in cells -> slope per metre
        det = cxx * cyy - cxy * cxy
        ok = valid & (S[0] >= self.min_window_cells) & (det > 1e-2)  # not collinear (det in cells^4)
        det = det.masked_fill(~ok, 1.0)
        a = (cxz * cyy - cyz * cxy) / det
        b = (cyz * cxx - cxz * cxy) / det
        slope = torch.atan(torch.sqrt(a * a + b * b)).masked_fill_(~ok, float("nan"))
        step = (zmax - zmin) if self.step == "window" else (E - zmin)
        step = step.masked_fill_(~ok, float("nan"))
        b_step, b_slope, source = self._baselines(step, slope, ok, E)
        self._b = (b_step, b_slope, source)
        if source == "none":  # no baseline: unknown, not scored against 0
            self._geo = torch.full_like(step, float("nan"))
            return
        self._geo = t_geo_unit(step, slope, b_step=b_step, b_slope=b_slope, **self.score)

    def _baselines(self, step: torch.Tensor, slope: torch.Tensor, ok: torch.Tensor,
                   E: torch.Tensor) -> tuple[float, float, str]:
        """``(b_step, b_slope, rule)`` by ``self.baseline`` (module docstring), NaN and
        ``"none"`` where no rule has enough cells; ``ok``: cells with a step / slope, ``E``:
        heights above the base's ground."""
        if self.baseline == "zero":
            return 0.0, 0.0, "zero"
        if self.baseline == "footprint":
            rules = [("footprint", self._footprint & ok, 1)]
        else:
            ring = self._ring & ok & (E.abs() <= self.ring_height)
            rules = [("ring", ring, self.min_baseline_cells)]
            if self.baseline == "driven":
                driven = (self._state[_DRIVEN] > 0) & self._near & ok
                rules.insert(0, ("driven", driven, self.min_baseline_cells))
        for name, cells, need in rules:
            if int(cells.sum()) < need:
                continue
            if name == "ring":  # tau-th percentile mirrored from below the median: 2 q50 - q(100 - tau)
                q = torch.tensor([0.5, 1.0 - self.tau / 100.0], device=self.device)
                a, b = torch.quantile(step[cells], q), torch.quantile(slope[cells], q)
                return float(2 * a[0] - a[1]), float(2 * b[0] - b[1]), name
            q = torch.tensor(self.tau / 100.0, device=self.device)
            return float(torch.quantile(step[cells], q)), float(torch.quantile(slope[cells], q)), name
        return float("nan"), float("nan"), "none"

    # ---- reading ------------------------------------------------------------------------------

    def layers(self) -> dict[str, np.ndarray]:
        """All layers as (n, n) float32 numpy arrays (rows = world y, columns = world x, see the
        module docstring), NaN where unknown; ``observed_count`` counts the scans that hit
        each cell. Also ``origin`` ((2,) float64, lower-left corner) and ``resolution``."""
        t = self.tensors()
        out = {k: v.detach().cpu().numpy().astype(np.float32) for k, v in t.items()}
        out["origin"] = np.asarray(self.origin, dtype=np.float64)
        out["resolution"] = np.float64(self.resolution)
        return out

    def tensors(self) -> dict[str, torch.Tensor]:
        """The :data:`LAYERS` as (n, n) tensors on the map's device (no host copy)."""
        self._fresh()
        st = self._state
        nan = torch.tensor(float("nan"), device=self.device)
        seen = st[_COUNT] > 0
        sem = torch.where(st[_SEM_CNT] > 0, st[_SEM_SUM] / st[_SEM_CNT].clamp_min(1.0), nan)
        geo = self._geo
        g_ok, s_ok = torch.isfinite(geo), torch.isfinite(sem)
        trav = torch.where(g_ok & s_ok, self.w_geo * geo + (1.0 - self.w_geo) * sem, torch.where(g_ok, geo, sem))
        return {"elevation": torch.where(seen, st[_ELEV], nan), "variance": torch.where(seen, st[_VAR], nan),
                "geo_trav": geo, "sem_trav": sem, "trav": trav, "observed_count": st[_COUNT].clone()}

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """(n, n) float64 world x and y of every cell centre (row i, column j)."""
        ox, oy = self.origin
        c = (np.arange(self.n) + 0.5) * self.resolution
        return np.meshgrid(ox + c, oy + c)
