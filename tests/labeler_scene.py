"""A tiny ray-cast scene for the labeler tests, plus deterministic fake vision backends.

World (= LiDAR frame of frame 0; x fwd, y left, z up): flat ground at z = -1 (LiDAR 1 m up),
a grey road for |y| <= 3, green grass beyond (flat, but it looks different), and a box
``BOX`` standing 0.6 m tall beside the path whose colour is the road's minus 3 grey levels
(it looks like the ground but stands up; its scanned top is rough, like a bush's). The robot drives straight along +x at 1 m/s.
"""

from __future__ import annotations

import numpy as np
import torch

from tests.conftest import forward_calib_dict
from trav.data import Calib, Frame, Sequence, Trajectory
from trav.labelers.ours import OursLabeler
from trav.stages.context import Footprint
from trav.vision.base import Candidates, FeatureBackbone, PromptableSegmenter

W, H, F = 192, 128, 96.0
ROAD = np.array([128.0, 128.0, 128.0])
OBST = ROAD - 3.0
GRASS = np.array([60.0, 140.0, 60.0])
SKY = np.array([120.0, 170.0, 230.0])
BOX = ((6.0, 7.0), (1.2, 2.2), (-1.0, -0.4))  # x, y, z ranges (m)


def footprint() -> Footprint:
    """The footprint the labeler tests use: LiDAR 1 m up, 0.5 m radius, 100 future poses."""
    return Footprint(sensor_height=1.0, radius=0.5, n_future=100)


def ours(sam: PromptableSegmenter | None = None, **kw) -> OursLabeler:
    """``OursLabeler`` on the fake backends (``ColourSAM`` unless ``sam``) and :func:`footprint`;
    ``kw``: its settings."""
    return OursLabeler(segmenter=sam if sam is not None else ColourSAM(), features=ColourFeatures(),
                       footprint=footprint(), **kw)


def calib() -> Calib:
    d = forward_calib_dict(W, H, F)
    return Calib(np.array(d["K"]), np.array(d["T_cam_lidar"]), (W, H), lidar_height=1.0)


def _box_hit(o: np.ndarray, d: np.ndarray) -> np.ndarray:
    """Slab test: (N,) ray parameter of the first hit of rays o + t d (N, 3) with BOX (inf: miss)."""
    lo = np.array([b[0] for b in BOX])
    hi = np.array([b[1] for b in BOX])
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (lo - o) / d, (hi - o) / d
    tmin = np.nanmax(np.minimum(t1, t2), axis=1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((tmax >= tmin) & (tmax > 0), tmin, np.inf)


def render(c: Calib, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """-> (image (H, W, 3) uint8, region (H, W) int: 0 sky, 1 road, 2 grass, 3 box)."""
    vv, uu = np.mgrid[0:H, 0:W]
    pix = np.stack([uu.ravel(), vv.ravel(), np.ones(H * W)], 1).astype(np.float64)
    d_cam = pix @ np.linalg.inv(c.K).T
    T_lc = c.T_lidar_cam
    d = d_cam @ T_lc[:3, :3].T
    o = np.broadcast_to(T_lc[:3, 3], d.shape)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_g = np.where(d[:, 2] < 0, (-1.0 - o[:, 2]) / d[:, 2], np.inf)
    t_b = _box_hit(o, d)
    g = o + np.where(np.isfinite(t_g), t_g, 0.0)[:, None] * d
    region = np.where(np.isfinite(t_g), np.where(np.abs(g[:, 1]) <= 3.0, 1, 2), 0)
    region = np.where(t_b < t_g, 3, region)
    colours = np.stack([SKY, ROAD, GRASS, OBST])[region]
    rng = np.random.default_rng(seed)
    img = np.clip(colours + rng.normal(0, 0.6, colours.shape), 0, 255)
    return img.reshape(H, W, 3).astype(np.uint8), region.reshape(H, W)


def scan(step: float = 0.1) -> np.ndarray:
    """(N, 4) float32 LiDAR points: ground grid (minus under the box) + the box's faces."""
    x, y = np.meshgrid(np.arange(1.5, 20.0, step), np.arange(-8.0, 8.0, step), indexing="ij")
    x, y = x.ravel(), y.ravel()
    (x0, x1), (y0, y1), (z0, z1) = BOX
    under = (x >= x0) & (x <= x1) & (y >= y0) & (y <= y1)
    ground = np.stack([x[~under], y[~under], np.full((~under).sum(), -1.0)], 1)
    s = step / 2
    bx, by = np.meshgrid(np.arange(x0, x1 + 1e-9, s), np.arange(y0, y1 + 1e-9, s), indexing="ij")
    # a rough top (like a bush's), so even the middle of it shows a step
    rough = np.random.default_rng(1).uniform(-0.3, 0.0, bx.size)
    top = np.stack([bx.ravel(), by.ravel(), z1 + rough], 1)
    fy, fz = np.meshgrid(np.arange(y0, y1 + 1e-9, s), np.arange(z0, z1 + 1e-9, s), indexing="ij")
    front = np.stack([np.full(fy.size, x0), fy.ravel(), fz.ravel()], 1)
    fx, fz2 = np.meshgrid(np.arange(x0, x1 + 1e-9, s), np.arange(z0, z1 + 1e-9, s), indexing="ij")
    side = np.stack([fx.ravel(), np.full(fx.size, y0), fz2.ravel()], 1)
    pts = np.concatenate([ground, top, front, side])
    return np.concatenate([pts, np.full((len(pts), 1), 0.5)], 1).astype(np.float32)


def trajectory(rate: float = 10.0, speed: float = 1.0, duration: float = 15.0) -> Trajectory:
    t = np.arange(0.0, duration, 1.0 / rate)
    poses = np.tile(np.eye(4), (len(t), 1, 1))
    poses[:, 0, 3] = speed * t
    return Trajectory(t, poses)


def sequence(*, traj: Trajectory | None = None, points: np.ndarray | None = None,
             no_poses: bool = False) -> tuple[Sequence, np.ndarray]:
    """A one-frame sequence at t = 0 (pose = identity). Returns (seq, region map)."""
    c = calib()
    img, region = render(c)
    pts = scan() if points is None else points
    tr = None if no_poses else (traj if traj is not None else trajectory())
    gt = np.where(region == 1, 1, np.where(region == 0, 255, 0)).astype(np.uint8)

    def load(i: int) -> Frame:
        pose = None if no_poses else seq.poses[i]
        return Frame(img, pts, c, pose, 0.0, "toy", i, "000000", gt=gt)

    seq = Sequence("toy", c, ["000000"], np.zeros(1), tr, load)
    return seq, region


class ColourSAM(PromptableSegmenter):
    """Deterministic colour-tolerance "SAM" with SAM-like multimask behaviour.

    Candidate k (fine -> coarse, tolerance ``TOL[k]`` grey levels): a pixel is inside when its
    colour lies within the tolerance of a positive prompt's colour, and (for the candidates in
    ``HONOUR_NEG``) when it is not closer in colour to a negative prompt's colour than to every
    positive's; only components holding a positive prompt count. The scores make the middle
    candidate SAM's favourite, so "highest score" and "lowest activation over negatives" differ.
    """

    TOL = (6.0, 20.0, 60.0)
    SCORES = (0.5, 0.9, 0.7)
    HONOUR_NEG = (True, False, False)

    def __init__(self) -> None:
        super().__init__()
        # what each _predict call got and gave: (pos, neg) prompts, (multimask, number of
        # negatives), the Candidates returned
        self.calls: list[tuple[np.ndarray, np.ndarray]] = []
        self.flags: list[tuple[bool, int]] = []
        self.results: list[Candidates] = []

    def _encode(self, image: np.ndarray) -> None:
        self.img = image.astype(np.float32)

    def _predict(self, pos: np.ndarray, neg: np.ndarray, multimask: bool) -> Candidates:
        import cv2

        self.calls.append((pos.copy(), neg.copy()))
        Hh, Ww = self.img.shape[:2]

        def colours(p):
            u = np.clip(np.rint(p[:, 0]).astype(int), 0, Ww - 1)
            v = np.clip(np.rint(p[:, 1]).astype(int), 0, Hh - 1)
            return self.img[v, u]

        def dist(cs):
            if len(cs) == 0:
                return np.full((Hh, Ww), np.inf, np.float32)
            return np.min(np.linalg.norm(self.img[None] - cs[:, None, None], axis=-1), axis=0)

        dp, dn = dist(colours(pos)), dist(colours(neg))
        logits = []
        for tol, honour in zip(self.TOL, self.HONOUR_NEG, strict=True):
            lg = tol - dp
            if honour and len(neg):
                lg = np.minimum(lg, (dn - dp) * 10.0)
            m = (lg > 0).astype(np.uint8)
            _, lab = cv2.connectedComponents(m, connectivity=8)
            keep = np.zeros(lab.max() + 1, bool)
            u = np.clip(np.rint(pos[:, 0]).astype(int), 0, Ww - 1)
            v = np.clip(np.rint(pos[:, 1]).astype(int), 0, Hh - 1)
            keep[lab[v, u]] = True
            keep[0] = False
            lg = np.where(keep[lab], np.abs(lg), -np.abs(lg) - 1e-3)
            logits.append(lg.astype(np.float32))
        lg = np.stack(logits)
        sc = np.array(self.SCORES, np.float32)
        if not multimask:
            lg, sc = lg[1:2], sc[1:2]
        out = Candidates(lg > 0, sc, lg)
        self.flags.append((multimask, len(neg)))
        self.results.append(out)
        return out


class ColourFeatures(FeatureBackbone):
    """A soft colour histogram as a (27, H/4, W/4) "feature" map: the affinity of each 4x4
    cell's mean colour to the 27 anchors {0, 128, 255}^3 (Gaussian, sigma 40 grey levels).
    Like a pre-trained backbone it tells road from grass and sky (low cosine) but not the
    road-coloured box from the road."""

    stride = 4
    channels = 27

    def _features(self, image: np.ndarray) -> torch.Tensor:
        x = torch.from_numpy(image).float().permute(2, 0, 1)[None]
        c = torch.nn.functional.avg_pool2d(x, 4)[0]  # (3, h, w)
        lv = torch.tensor([0.0, 128.0, 255.0])
        anchors = torch.stack(torch.meshgrid(lv, lv, lv, indexing="ij"), -1).view(-1, 3)  # (27, 3)
        d2 = ((c[None] - anchors[:, :, None, None]) ** 2).sum(1)
        return torch.exp(-d2 / (2 * 40.0**2))
