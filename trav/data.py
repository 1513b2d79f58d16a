"""The data model every stage speaks: :class:`Calib`, :class:`Frame`, :class:`Trajectory`,
:class:`Sequence`.

Coordinate frames
-----------------
* **LiDAR frame** (``L``): the scanner's own frame, x forward, y left, z up (metres).
* **Camera frame** (``C``): OpenCV convention, x right, y down, z forward (metres).
* **World frame** (``G``): the frame of the drive's poses, z up (gravity-aligned where the
  source is; footprint projection drops ``h`` along world z).
* **Image**: pixel ``(u, v)``, u to the right (column), v down (row), origin at the centre of
  the top-left pixel.

A transform named ``T_a_b`` maps points from frame ``b`` into frame ``a``:
``p_a = T_a_b @ p_b`` (4x4 homogeneous, float64).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np


def check_rigid(T: np.ndarray, what: str, tol: float = 1e-4) -> None:
    """Raise ``ValueError`` unless ``T`` is a (4, 4) finite rigid transform (rotation with
    det +1, last row ``[0 0 0 1]``); ``what`` names it in the message."""
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"{what} must be 4x4, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{what} contains NaN or inf")
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise ValueError(f"{what} last row must be [0 0 0 1], got {T[3]}")
    R = T[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=tol) or np.linalg.det(R) <= 0:
        raise ValueError(f"{what} rotation is not a rotation (scaled, sheared or a reflection): "
                         f"det={np.linalg.det(R):.4f}")


#: accepted ``distortion_model`` names -> the model they mean (ROS CameraInfo names included)
DISTORTION_MODELS = {"plumb_bob": "plumb_bob", "rational_polynomial": "plumb_bob",
                     "equidistant": "equidistant", "fisheye": "equidistant"}


@dataclass(frozen=True)
class Calib:
    """Camera intrinsics and the camera-LiDAR extrinsic.

    Attributes:
        K: (3, 3) float64 pinhole intrinsics of the (rectified) image.
        T_cam_lidar: (4, 4) float64, maps LiDAR-frame points into the camera frame.
        image_size: ``(W, H)`` in pixels.
        dist: OpenCV distortion coefficients ``(k1, k2, p1, p2[, k3[, ...]])`` as float64,
            or ``None`` for an undistorted / rectified image.
        lidar_height: height ``h`` of the LiDAR above the ground (metres) when the source
            knows it (the synthetic world does), else ``None``; labelers fall back to config.
        T_base_lidar: optional (4, 4) float64 rigid transform from the LiDAR frame into a
            gravity-aligned robot **base frame** (x forward, y left, z up, origin on the ground
            under the robot), or ``None``. Where given, geometry (step/slope, footprint height,
            BEV, maps) runs in the base frame; without it the LiDAR frame is assumed level and
            forward-facing.
        distortion_model: ``"plumb_bob"`` (OpenCV's pinhole model; ``dist`` may hold its 4, 5,
            8 (rational) or 12/14 (thin-prism, tilt) coefficients; ROS's
            ``"rational_polynomial"`` is accepted as the same model) or ``"equidistant"``
            (fisheye, ``cv2.fisheye``: ``dist`` = ``(k1, k2, k3, k4)``, zeros meaning the
            ideal equidistant lens ``r = f * theta``; ``"fisheye"`` is accepted as the same).
    """

    K: np.ndarray
    T_cam_lidar: np.ndarray
    image_size: tuple[int, int]
    dist: np.ndarray | None = None
    lidar_height: float | None = None
    T_base_lidar: np.ndarray | None = None
    distortion_model: str = "plumb_bob"

    def __post_init__(self) -> None:
        K = np.asarray(self.K, dtype=np.float64)
        T = np.asarray(self.T_cam_lidar, dtype=np.float64)
        if K.shape != (3, 3):
            raise ValueError(f"Calib.K must be 3x3, got shape {K.shape}")
        if T.shape != (4, 4):
            raise ValueError(f"Calib.T_cam_lidar must be 4x4, got shape {T.shape}")
        if not (np.all(np.isfinite(K)) and np.all(np.isfinite(T))):
            raise ValueError("Calib.K / T_cam_lidar contain NaN or inf")
        check_rigid(T, "Calib.T_cam_lidar", tol=1e-3)  # printed calibrations carry ~1e-6 noise
        if K[0, 0] <= 0 or K[1, 1] <= 0:
            raise ValueError(f"Calib.K fx, fy must be > 0, got fx={K[0, 0]}, fy={K[1, 1]} "
                             "(K is [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] in pixels)")
        W, H = (int(x) for x in self.image_size)
        if W <= 0 or H <= 0:
            raise ValueError(f"Calib.image_size must be positive (W, H), got {self.image_size}")
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "T_cam_lidar", T)
        object.__setattr__(self, "image_size", (W, H))
        model = DISTORTION_MODELS.get(str(self.distortion_model))
        if model is None:
            raise ValueError(f"Calib.distortion_model {self.distortion_model!r} is not one of "
                             f"{sorted(DISTORTION_MODELS)}")
        object.__setattr__(self, "distortion_model", model)
        if model == "equidistant":
            d = np.zeros(4) if self.dist is None else np.asarray(self.dist, dtype=np.float64).ravel()
            if len(d) > 4 and np.any(d[4:] != 0):
                raise ValueError(f"Calib.dist of the equidistant model has 4 coefficients "
                                 f"(k1, k2, k3, k4), got {len(d)}: {d.tolist()}")
            object.__setattr__(self, "dist", np.pad(d[:4], (0, 4 - len(d[:4]))))
        elif self.dist is not None:
            d = np.asarray(self.dist, dtype=np.float64).ravel()
            if not np.all(np.isfinite(d)):
                raise ValueError("Calib.dist contains NaN or inf")
            object.__setattr__(self, "dist", d if np.any(d != 0) else None)
        if self.T_base_lidar is not None:
            Tb = np.asarray(self.T_base_lidar, dtype=np.float64)
            check_rigid(Tb, "Calib.T_base_lidar")
            object.__setattr__(self, "T_base_lidar", Tb)

    @property
    def width(self) -> int:
        return self.image_size[0]

    @property
    def height(self) -> int:
        return self.image_size[1]

    @property
    def T_lidar_cam(self) -> np.ndarray:
        return np.linalg.inv(self.T_cam_lidar)

    @property
    def T_geo_lidar(self) -> np.ndarray:
        """(4, 4) float64: LiDAR frame -> the frame geometry runs in (step/slope, footprint
        ground, BEV): ``T_base_lidar`` when given, else the identity (LiDAR frame)."""
        return np.eye(4) if self.T_base_lidar is None else self.T_base_lidar

    @property
    def is_fisheye(self) -> bool:
        return self.distortion_model == "equidistant"

    def scaled(self, sx: float, sy: float | None = None) -> Calib:
        """The calibration of the same camera with the image resized by ``(sx, sy)``."""
        sy = sx if sy is None else sy
        K = self.K.copy()
        K[0] *= sx
        K[1] *= sy
        W, H = self.image_size
        return Calib(K, self.T_cam_lidar, (round(W * sx), round(H * sy)), self.dist,
                     self.lidar_height, self.T_base_lidar, self.distortion_model)


def frame_key(sequence: str, frame_id: str) -> str:
    """A unique, filesystem-safe frame name: ``<sequence>_<frame_id>``."""
    return f"{sequence}_{frame_id}".replace("/", "-")


@dataclass
class Frame:
    """One time step of a drive.

    Attributes:
        image: (H, W, 3) uint8 RGB.
        points: (N, 4) float32 ``x, y, z, intensity`` in the LiDAR frame (intensity in the
            source's own units; the folder format and synthetic world use [0, 1]).
        calib: the sequence's :class:`Calib` (image size equals ``image.shape[1::-1]``).
        pose: (4, 4) float64 ``T_world_lidar`` at this frame's timestamp, or ``None`` when the
            drive has no poses (inspect and inference work; labeling needs poses).
        timestamp: seconds (float64), on the same clock as the sequence's trajectory.
        sequence: the sequence name (folder name).
        index: position of this frame in its sequence (0-based).
        frame_id: the source's own frame name (e.g. ``"000104"``).
        gt: optional (H, W) uint8 traversability ground truth: 1 traversable, 0 not, 255 ignore.
        pixel_classes: optional (H, W) int32 semantic class ids (the dataset's ontology).
        point_classes: optional (N,) int32 per-point class ids (same ontology as pixels).
        ego_mask: optional (H, W) bool, True on pixels that show the robot's own body (the
            sequence's static ``ego_mask.png``); labels, losses and metrics ignore them.
        no_returns: how many records of the raw scan were no-returns (NaN/inf or x=y=z=0)
            and are not in ``points`` (0 where the source has none or does not say).
    """

    image: np.ndarray
    points: np.ndarray
    calib: Calib
    pose: np.ndarray | None
    timestamp: float
    sequence: str
    index: int
    frame_id: str
    gt: np.ndarray | None = None
    pixel_classes: np.ndarray | None = None
    point_classes: np.ndarray | None = None
    ego_mask: np.ndarray | None = None
    no_returns: int = 0

    @property
    def key(self) -> str:
        """A unique, filesystem-safe name: ``<sequence>_<frame_id>``."""
        return frame_key(self.sequence, self.frame_id)


def _quat_to_rot(q_xyzw: np.ndarray) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return Rotation.from_quat(q_xyzw).as_matrix()


@dataclass
class Trajectory:
    """Timestamped poses of the LiDAR in the world, at their own rate.

    Attributes:
        times: (T,) float64 seconds, strictly increasing.
        poses: (T, 4, 4) float64 ``T_world_lidar``, each a rigid transform.
        max_gap_s: the longest time between two poses that :meth:`interpolate` bridges; a
            time inside a longer gap (a SLAM dropout, KITTI-360's holes) gets no pose.
            ``None``: bridge any gap.
    """

    times: np.ndarray
    poses: np.ndarray
    max_gap_s: float | None = None

    def __post_init__(self) -> None:
        self.times = np.asarray(self.times, dtype=np.float64).ravel()
        self.poses = np.asarray(self.poses, dtype=np.float64)
        if self.poses.ndim != 3 or self.poses.shape[1:] != (4, 4):
            raise ValueError(f"Trajectory.poses must be (T, 4, 4), got {self.poses.shape}")
        if len(self.times) != len(self.poses):
            raise ValueError(
                f"Trajectory has {len(self.times)} times but {len(self.poses)} poses"
            )
        if len(self.times) > 1 and np.any(np.diff(self.times) <= 0):
            raise ValueError("Trajectory.times must be strictly increasing")
        if not np.all(np.isfinite(self.poses)):
            raise ValueError("Trajectory.poses contain NaN or inf")
        R = self.poses[:, :3, :3]
        err = np.abs(np.einsum("tji,tjk->tik", R, R) - np.eye(3)).max(axis=(1, 2)) if len(R) else np.zeros(0)
        bad = (err > 1e-3) | (np.linalg.det(R) <= 0) | np.any(np.abs(self.poses[:, 3] - [0, 0, 0, 1]) > 1e-9, axis=1)
        if bad.any():
            b = int(np.flatnonzero(bad)[0])
            raise ValueError(f"pose {b} (t={self.times[b]:.6f} s) is not rigid: its rotation is not a "
                             f"rotation (scaled, sheared or a reflection: det={np.linalg.det(R[b]):.4f}) "
                             f"or its last row is not [0 0 0 1]; {int(bad.sum())} such poses")

    def gaps(self) -> np.ndarray:
        """(G, 2) float64 ``[t_start, t_end]`` of the gaps longer than ``max_gap_s``."""
        if self.max_gap_s is None or len(self.times) < 2:
            return np.zeros((0, 2))
        d = np.diff(self.times)
        g = np.flatnonzero(d > self.max_gap_s)
        return np.stack([self.times[g], self.times[g + 1]], axis=1)

    def __len__(self) -> int:
        return len(self.times)

    @classmethod
    def from_tum(cls, rows: np.ndarray) -> Trajectory:
        """From (T, 8) rows ``t tx ty tz qx qy qz qw`` (the TUM trajectory format)."""
        rows = np.asarray(rows, dtype=np.float64).reshape(-1, 8)
        poses = np.tile(np.eye(4), (len(rows), 1, 1))
        if len(rows):
            poses[:, :3, :3] = _quat_to_rot(rows[:, 4:8])
            poses[:, :3, 3] = rows[:, 1:4]
        return cls(rows[:, 0], poses)

    def to_tum(self) -> np.ndarray:
        from scipy.spatial.transform import Rotation

        q = Rotation.from_matrix(self.poses[:, :3, :3]).as_quat()
        return np.concatenate([self.times[:, None], self.poses[:, :3, 3], q], axis=1)

    def interpolate(self, t: np.ndarray | float, tol: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
        """Poses at times ``t``: linear in translation, SLERP in rotation.

        Returns ``(poses (M,4,4) float64, valid (M,) bool)``; a time outside the trajectory's
        span (beyond ``tol`` seconds) or strictly inside a gap longer than ``max_gap_s`` gets
        ``valid=False`` and an identity pose.
        """
        from scipy.spatial.transform import Rotation, Slerp

        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        out = np.tile(np.eye(4), (len(t), 1, 1))
        if len(self.times) == 0:
            return out, np.zeros(len(t), bool)
        valid = (t >= self.times[0] - tol) & (t <= self.times[-1] + tol)
        for a, b in self.gaps():
            valid &= ~((t > a + tol) & (t < b - tol))
        tc = np.clip(t, self.times[0], self.times[-1])
        if len(self.times) == 1:
            out[valid] = self.poses[0]
            return out, valid
        rot = Slerp(self.times, Rotation.from_matrix(self.poses[:, :3, :3]))(tc[valid])
        out[valid, :3, :3] = rot.as_matrix()
        for k in range(3):
            out[valid, k, 3] = np.interp(tc[valid], self.times, self.poses[:, k, 3])
        return out, valid


@dataclass
class Sequence:
    """An ordered drive whose poses are all known up front; frames load lazily.

    Attributes:
        name: sequence name (the folder name in the dataset).
        calib: :class:`Calib` shared by all frames.
        frame_ids: the source's frame names, in temporal order (length F).
        timestamps: (F,) float64 seconds.
        trajectory: the drive's :class:`Trajectory` (at its own rate) or ``None`` without poses.
        loader: ``loader(i) -> Frame`` reads frame ``i`` (images and scans only load here).
        meta: free-form facts about the source (kind of scene, class names, ...).
        inputs: optional ``inputs(i) -> list of paths`` the label of frame ``i`` depends on
            (image, scan, calibration, frame list, poses); :meth:`fingerprint` hashes them.

    ``poses`` and ``pose_valid`` give each frame's pose interpolated from the trajectory at
    its timestamp without loading anything; footprints of the future come from
    :meth:`future_poses`, i.e. from the trajectory itself.
    """

    name: str
    calib: Calib
    frame_ids: list[str]
    timestamps: np.ndarray
    trajectory: Trajectory | None
    loader: Callable[[int], Frame]
    meta: dict = field(default_factory=dict)
    inputs: Callable[[int], list] | None = None

    def __post_init__(self) -> None:
        self.timestamps = np.asarray(self.timestamps, dtype=np.float64).ravel()
        if len(self.timestamps) != len(self.frame_ids):
            raise ValueError(
                f"sequence {self.name}: {len(self.frame_ids)} frames but "
                f"{len(self.timestamps)} timestamps"
            )
        if len(self.timestamps) > 1 and np.any(np.diff(self.timestamps) <= 0):
            b = int(np.flatnonzero(np.diff(self.timestamps) <= 0)[0]) + 1
            raise ValueError(
                f"sequence {self.name}: timestamps must be strictly increasing; frame "
                f"{self.frame_ids[b]} at {self.timestamps[b]:.6f} s follows {self.timestamps[b - 1]:.6f} s"
            )
        if self.trajectory is not None:
            self._poses, self._valid = self.trajectory.interpolate(self.timestamps)
        else:
            self._poses = np.tile(np.eye(4), (len(self.frame_ids), 1, 1))
            self._valid = np.zeros(len(self.frame_ids), bool)

    def __len__(self) -> int:
        return len(self.frame_ids)

    def key(self, i: int) -> str:
        """:attr:`Frame.key` of frame ``i`` without loading it."""
        return frame_key(self.name, self.frame_ids[i])

    def fingerprint(self, i: int) -> str | None:
        """A cheap hash of frame ``i``'s input files (:func:`trav.io.file_fingerprint`), or
        ``None`` when the adapter does not say which files those are."""
        if self.inputs is None:
            return None
        from trav.io import file_fingerprint

        return file_fingerprint(self.inputs(i % len(self)))

    def __getitem__(self, i: int) -> Frame:
        if not -len(self) <= i < len(self):
            raise IndexError(f"sequence {self.name} has {len(self)} frames, asked for {i}")
        return self.loader(i % len(self))

    def __iter__(self) -> Iterator[Frame]:
        for i in range(len(self)):
            yield self[i]

    @property
    def has_poses(self) -> bool:
        return self.trajectory is not None and len(self.trajectory) > 0

    @property
    def poses(self) -> np.ndarray:
        """(F, 4, 4) float64 ``T_world_lidar`` per frame (identity where not ``pose_valid``)."""
        return self._poses

    @property
    def pose_valid(self) -> np.ndarray:
        """(F,) bool: the frame's timestamp lies inside the trajectory's time span."""
        return self._valid

    def future(self, i: int, n: int, horizon_s: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """The future trajectory of frame ``i``: ``(poses (k, 4, 4) T_world_lidar, times (k,)
        float64 s)``, the pose at frame ``i`` itself (at its timestamp) followed by the next
        ``n`` trajectory poses after it (``k <= n+1``; fewer near the end of the drive), and,
        with ``horizon_s``, only those within that many seconds (so the look-ahead means the
        same time whatever rate the poses were logged at). The one selection inspect and every
        labeler use. Empty when the drive has no poses or the frame has none."""
        if not self.has_poses or not self._valid[i]:
            return np.zeros((0, 4, 4)), np.zeros(0)
        traj = self.trajectory
        assert traj is not None
        t0 = float(self.timestamps[i])
        j = int(np.searchsorted(traj.times, t0 + 1e-6, side="left"))
        stop = j + int(n)
        if horizon_s is not None:
            stop = min(stop, int(np.searchsorted(traj.times, t0 + float(horizon_s) + 1e-9, side="right")))
        stop = max(stop, j)
        poses = np.concatenate([self._poses[i][None], traj.poses[j:stop]], axis=0)
        return poses, np.concatenate([[t0], traj.times[j:stop]])

    def future_poses(self, i: int, n: int, horizon_s: float | None = None) -> np.ndarray:
        """(k, 4, 4) ``T_world_lidar``: the poses of :meth:`future`."""
        return self.future(i, n, horizon_s)[0]
