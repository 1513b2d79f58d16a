"""The appearance traps of ``dataset=synthetic_hard``: cast shadows (the shadow ray), the
train/test lighting split, tall grass that the LiDAR sees high, and the identity of the default
worlds (the traps off leave every written pixel, point and line as it was before they existed)."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from trav.datasets.synthetic import SynthParams, generate
from trav.datasets.synthetic.drive import camera_extrinsic, intrinsics
from trav.datasets.synthetic.generate import render_frame, sequence_world
from trav.datasets.synthetic.sensors import render_camera
from trav.datasets.synthetic.shadows import sun_map, sun_visibility
from trav.datasets.synthetic.textures import CLS, ontology
from trav.datasets.synthetic.traps import TEST_REGIMES, lighting_regime
from trav.datasets.synthetic.world import World

SUN = np.array([0.0, 0.6, 0.8])  # toward the sun: 53 deg up, over +y


def flat_world(sphere: bool) -> World:
    """A flat dirt plane, 20 m x 20 m, with (or without) a 1 m sphere 3 m up over the origin
    pushed toward the sun, so its shadow falls on the origin."""
    n = 401
    z = np.zeros((n, n), np.float32)
    w = World("offroad", -10.0, -10.0, 0.05, z, z.copy(), np.full((n, n), CLS["dirt"], np.uint8),
              np.zeros((n, n), np.uint8))
    if sphere:
        c = SUN * (3.0 / SUN[2])  # on the ray from the origin toward the sun, 3 m up
        w.add_spheres([(c[0], c[1], c[2], 1.0, CLS["rock"], 0)])
    w.light = {"sun_dir": SUN.tolist(), "sun_col": [1.0, 1.0, 1.0], "sun_int": 0.8, "ambient": 0.5,
               "ambient_col": [1.0, 1.0, 1.0], "sky_zenith": [0.3, 0.5, 0.8], "sky_horizon": [0.8, 0.8, 0.9],
               "exposure": 1.0, "haze_dist": 200.0, "cloud_seed": 0.0, "cloud_threshold": 0.3}
    w.finalize()
    return w


def test_shadow_ray_darkens_the_point_behind_an_occluder():
    """The ground point on the sun's side of a sphere is in its umbra; without the sphere, or
    far to the side, it sees the whole sun; the edge is soft (between 0 and 1)."""
    pts = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0]])
    up = np.tile([0.0, 0.0, 1.0], (2, 1))
    vis = sun_visibility(flat_world(True), pts, up, SUN, sun_radius_deg=1.0)
    assert vis[0] < 0.05 and vis[1] > 0.95
    assert sun_visibility(flat_world(False), pts, up, SUN)[0] > 0.95
    # across the shadow's edge (the sphere's radius 1 m, seen from 3.75 m away): soft, monotone
    xs = np.linspace(0.6, 1.5, 10)
    edge = sun_visibility(flat_world(True), np.stack([xs, 0 * xs, 0 * xs], 1), np.tile([0, 0, 1.0], (10, 1)),
                          SUN, sun_radius_deg=3.0)
    assert np.all(np.diff(edge) >= -1e-6) and edge[0] < 0.5 < edge[-1]
    assert ((edge > 0.05) & (edge < 0.95)).sum() >= 2


def test_shadow_ray_sees_the_heightfield():
    """A wall (a raised heightfield strip) between a point and the sun shades it too."""
    w = flat_world(False)
    rows = (w.grid()[1] > 1.0) & (w.grid()[1] < 1.5)  # a 2 m high wall 1-1.5 m toward the sun
    w.height[rows] = 2.0
    w.finalize()
    vis = sun_visibility(w, np.array([[0.0, 0.0, 0.0], [0.0, -6.0, 0.0]]), np.tile([0, 0, 1.0], (2, 1)), SUN)
    assert vis[0] < 0.05 and vis[1] > 0.95


def test_camera_pixel_in_a_cast_shadow_is_darker():
    """Rendered: the pixel that sees the shaded ground point is darker with the occluder than
    without it, and unchanged where shadows are off."""
    K = intrinsics((64, 48), 60.0)
    T_lidar_cam = np.linalg.inv(camera_extrinsic((0.0, 0.0, 0.0), 60.0))
    T_world_lidar = np.eye(4)
    T_world_lidar[:3, 3] = [0.0, -4.0, 6.0]  # behind the origin, looking along +y and down
    T_world_lidar[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    T = T_world_lidar @ T_lidar_cam
    p_cam = np.linalg.inv(T) @ np.array([0.0, 0.0, 0.0, 1.0])
    u, v = (K @ (p_cam[:3] / p_cam[2]))[:2].round().astype(int)
    assert 0 <= u < 64 and 0 <= v < 48
    shaded = {}
    for occ in (True, False):
        for sh in (True, False):
            img, _ = render_camera(flat_world(occ), T, K, (64, 48), np.random.default_rng(0), shadows=sh)
            shaded[occ, sh] = float(img[v, u].astype(float).mean())
    assert shaded[True, True] < 0.8 * shaded[False, True]
    assert shaded[False, True] == pytest.approx(shaded[False, False], abs=3)
    # the sunlight map used to score predictions in and out of shadow agrees, pixel for pixel
    sun = sun_map(flat_world(True), T, K, (64, 48))
    assert sun[v, u] < 0.05 and np.nanmax(sun) > 0.95
    assert np.isnan(sun_map(flat_world(True), T, K, (64, 48), max_range=1.0)).all()  # no hit: NaN


def tiny(**kw) -> SynthParams:
    base = dict(kind="offroad", num_sequences=3, test_sequences=2, frames_per_sequence=2, future_seconds=4.0,
                image_size=(96, 64), lidar_beams=16, lidar_azimuth_steps=256,
                camera_max_range=25.0, lidar_max_range=25.0)
    return SynthParams(**{**base, **kw})


def test_lighting_split_train_midday_test_evening_and_overcast():
    assert [lighting_regime("shift", i, 5, 2) for i in range(5)] == ["midday"] * 3 + list(TEST_REGIMES)
    assert lighting_regime("default", 4, 5, 2) == "default"
    p = tiny(lighting="shift")
    lights = [sequence_world(p, i)[0].light for i in range(3)]
    train, evening, overcast = lights
    elev = [np.degrees(np.arcsin(li["sun_dir"][2])) for li in lights]
    assert elev[0] >= 35 and elev[1] <= 14  # low evening sun: long shadows
    assert evening["exposure"] > train["exposure"]  # the camera opens up in the evening
    # overcast: the ambient dominates the sun and barely depends on the face's direction
    assert overcast["ambient"] > 5 * overcast["sun_int"] and overcast["ambient_tilt"] < 0.1
    assert train["sun_int"] > train["ambient"] * 0.8
    assert "lighting" in p.fields() and "lighting" not in tiny().fields()
    with pytest.raises(ValueError, match="dataset.lighting"):
        tiny(lighting="sunny")


def test_tall_grass_is_traversable_flat_for_the_camera_high_for_the_lidar():
    p = tiny(num_sequences=1, test_sequences=0, frames_per_sequence=3, tall_grass=40.0)
    assert "tall_grass" in p.traversable and "tall_grass" in ontology(p.optional_classes()).values()
    world, _, poses, idx = sequence_world(p, 0)
    assert world.meta["tall_grass"] > 3
    tg = world.cls == CLS["tall_grass"]
    assert tg.any() and np.allclose(world.height[tg], world.floor[tg])  # no height: flat
    above, seen = [], 0
    for k, j in enumerate(idx):
        _, pcls, pts, ptc = render_frame(p, world, poses[j], 0, k)
        seen += int((pcls == CLS["tall_grass"]).sum())
        T = poses[j]
        pw = pts[:, :3].astype(np.float64) @ T[:3, :3].T + T[:3, 3]
        m = ptc == CLS["tall_grass"]
        above.append(pw[m, 2] - world.height_at(pw[m, 0], pw[m, 1]))
    h = np.concatenate(above)
    assert seen > 0 and len(h) > 50
    blades = h > 0.1
    assert 0.3 < blades.mean() < 0.95  # sparse: some beams reach the ground
    assert np.quantile(h[blades], 0.05) > 0.12 and np.quantile(h[blades], 0.95) < 0.6
    assert (p.class_map()(np.array([CLS["tall_grass"]])) == 1).all()


#: groups whose floats differ in the last digit between machines with the same packages (the
#: camera extrinsic's cos/sin, the scan's ray casting): compared by value (`_float_summaries`)
FLOAT_GROUPS = ("calib.yaml", "lidar")


def _content_digests(root: Path) -> dict[str, str]:
    """{group: sha256[:16]} of a written world's content, one group per kind of file (the
    path with the sequence folder dropped: ``images``, ``lidar``, ``poses.txt``, ...), over
    (relative path, content) of its files in sorted order. A PNG's content is its decoded
    pixels (shape, dtype, bytes), so a change of the PNG encoder's compression (an OpenCV or
    zlib upgrade) does not count; every other file counts byte for byte."""
    import cv2

    groups: dict[str, hashlib._Hash] = {}
    for f in sorted(root.rglob("*")):
        if not f.is_file():
            continue
        rel = f.relative_to(root)
        key = rel.parts[1] if len(rel.parts) > 1 else rel.parts[0]
        if key in FLOAT_GROUPS:  # compared by value (_float_summaries), not hashed
            continue
        h = groups.setdefault(key, hashlib.sha256())
        h.update(str(rel).encode())
        if f.suffix == ".png":
            a = cv2.imread(str(f), cv2.IMREAD_UNCHANGED)
            h.update(f"{a.shape}{a.dtype}".encode())
            h.update(np.ascontiguousarray(a).tobytes())
        else:
            h.update(f.read_bytes())
    return {k: h.hexdigest()[:16] for k, h in groups.items()}


def _float_summaries(root: Path) -> dict[str, list[float]]:
    """calib.yaml: every number of the world's calib.yaml files (float64, in file and key order);
    lidar: the record count and 8 fixed random projections of all scan values (float64 sums of
    the float32 values times seeded N(0, 1) weights). A last-digit difference moves a projection
    by ~4e-4 at most (150,000 values, 1e-6 each); a 1 cm change of one coordinate by ~1e-2."""
    import yaml

    def numbers(x):
        if isinstance(x, dict):
            for k in sorted(x):
                yield from numbers(x[k])
        elif isinstance(x, list | tuple):
            for v in x:
                yield from numbers(v)
        elif isinstance(x, int | float) and not isinstance(x, bool):
            yield float(x)

    calib: list[float] = []
    scans: list[np.ndarray] = []
    for f in sorted(root.rglob("*")):
        rel = f.relative_to(root)
        if f.is_file() and len(rel.parts) > 1 and rel.parts[1] == "lidar":
            scans.append(np.fromfile(f, "<f4").astype(np.float64))
        elif f.is_file() and len(rel.parts) > 1 and rel.parts[1] == "calib.yaml":
            calib += list(numbers(yaml.safe_load(f.read_text())))
    a = np.concatenate(scans)
    w = np.random.default_rng(0).standard_normal((8, len(a)))
    return {"calib.yaml": calib, "lidar": [float(len(a)), *map(float, w @ a)]}


# The content of four tiny worlds per kind of file (see `_content_digests`), as written by the
# generator (GENERATOR_VERSION 3: the LiDAR's blind zone, the robot body box and min range; the
# traps off). A change here means the default worlds changed: bump GENERATOR_VERSION and update
# these only if that is meant (a NumPy upgrade may change the float bytes too). Repinned
# 2026-12-17 with numpy 2.4.6, opencv-python-headless 5.1.0, PyYAML 6.0.3. Version 3 moved
# `lidar`, `point_classes` (beams the body blocks) and `params.yaml` (its new keys); images,
# classes, gt and poses are unchanged. `calib.yaml` (every kind) and the off-road `lidar` already
# differed from the version-2 pins on this machine at the commit before (83b900d, unchanged
# generator code, same package versions): last-digit float differences between machines, most
# likely (the camera extrinsic's cos/sin). (The earlier pins hashed the PNG files' bytes and
# broke on a fresh install with unchanged generator code; that cause was not found, so these
# hash decoded pixels and name the group that differs.)
PINNED = {
    ("offroad", 0.0): {
        "classes": "6aa87061c1b13bf6",
        "classes.yaml": "273cc7edb18f2f1e",
        "frames.txt": "0650d5dcde2a04be",
        "gt": "90f988f00f4abc06",
        "images": "cdca8f34d9a6c006",
        "params.yaml": "7ffc281a25ad6eff",
        "point_classes": "f9b205a785ab0197",
        "poses.txt": "6d9031330865aa52",
        "splits.yaml": "2466a6fbefc77a3b",
    },
    ("urban", 0.0): {
        "classes": "619f6cd5e1bb8e84",
        "classes.yaml": "61bf9d4538aac958",
        "frames.txt": "634619c33284e144",
        "gt": "18e00450c385bb69",
        "images": "0db8cd1660b4644f",
        "params.yaml": "06672cbf40d3ff63",
        "point_classes": "e9c572e8ea4e7457",
        "poses.txt": "67000e3257a91c72",
        "splits.yaml": "18cdaee76e628070",
    },
    ("campus", 0.0): {
        "classes": "f8c514a4c0397e2b",
        "classes.yaml": "346f6b8be94a2bd7",
        "frames.txt": "5e3f1f1c28a9bbfd",
        "gt": "1ead77bbb333e38a",
        "images": "a4bf2c38cdb041c5",
        "params.yaml": "3797587a95d96d2c",
        "point_classes": "7341da320d72e463",
        "poses.txt": "9b38411ee7b63754",
        "splits.yaml": "f0b40d300e689f9b",
    },
    ("offroad", 60.0): {
        "classes": "71033b926aae155a",
        "classes.yaml": "7fbd4b4adc4e8e27",
        "frames.txt": "0650d5dcde2a04be",
        "gt": "1d5d6a86f8fdce1e",
        "images": "c98c2af612b434d5",
        "params.yaml": "34bc8289e2260f6f",
        "point_classes": "7d9241b29ad051f2",
        "poses.txt": "6d9031330865aa52",
        "splits.yaml": "2466a6fbefc77a3b",
    },
}

# calib.yaml (CALIB_NUMBERS) and the scans (PINNED_SCANS: count and projections) by value
# (`_float_summaries`), since 2026-12-22: their hashes differed
# between two machines with the same packages and unchanged generator code (see above), so a
# pinned hash failed on one of them. Pinned on an AMD EPYC machine with the packages above.
PINNED_SCANS = {
    ('offroad', 0.0): [37900.0, 63.60718246824324, -253.49848226706536, 1036.7388533876394, 810.0421109605219, 96.33190601727837, 211.44763762563534, 778.4188672616177, 177.3791806586335],
    ('urban', 0.0): [50096.0, 2638.8498566159965, -1629.1059663605681, 1396.4973604429665, -2043.1407568000848, -53.595413695091914, -137.0941313459109, 872.9791697637045, -2201.4681490800526],
    ('campus', 0.0): [40564.0, -902.8929825802796, 249.88484015845964, -1463.0812252642775, 1287.6505390335108, -584.8095464828498, -1309.0976339618576, -155.13685445944628, 648.0246840844211],
    ('offroad', 60.0): [37984.0, -829.7068609790583, -81.78070387357155, -13.859069150372093, 846.2242479038497, 447.18229861794435, 1331.9798254418504, 417.3933884176709, -257.67747959798214],
}
# every world's camera: the numbers of its two calib.yaml files
CALIB_NUMBERS = [57.20417244452209, 0.0, 47.5, 0.0, 57.20417244452209, 31.5, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, -0.17364817766693033, -0.0, -0.984807753012208, -0.2693950992536228, 0.984807753012208, 0.0, -0.17364817766693033, -0.1998156162519103, 0.0, 0.0, 0.0, 1.0, 96.0, 64.0, 1.0, 57.20417244452209, 0.0, 47.5, 0.0, 57.20417244452209, 31.5, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0, -0.17364817766693033, -0.0, -0.984807753012208, -0.2693950992536228, 0.984807753012208, 0.0, -0.17364817766693033, -0.1998156162519103, 0.0, 0.0, 0.0, 1.0, 96.0, 64.0, 1.0]


@pytest.mark.parametrize(("kind", "camouflage"), list(PINNED))
def test_default_worlds_are_content_identical(kind: str, camouflage: float, tmp_path: Path):
    p = SynthParams(kind=kind, num_sequences=2, test_sequences=1, frames_per_sequence=2, future_seconds=3.0,
                    image_size=(96, 64), lidar_beams=16, lidar_azimuth_steps=256, camera_max_range=25.0,
                    lidar_max_range=25.0, camouflage=camouflage)
    root = generate(p, tmp_path / "w", workers=1, progress=False)
    got, want = _content_digests(root), PINNED[kind, camouflage]
    changed = sorted(k for k in want.keys() | got.keys() if want.get(k) != got.get(k))
    sums, scans = _float_summaries(root), PINNED_SCANS[kind, camouflage]
    if len(sums["calib.yaml"]) != len(CALIB_NUMBERS) or not np.allclose(sums["calib.yaml"], CALIB_NUMBERS, rtol=1e-9, atol=1e-12):
        changed.append("calib.yaml")
    if sums["lidar"][0] != scans[0] or not np.allclose(sums["lidar"][1:], scans[1:], rtol=0, atol=5e-3):
        changed.append("lidar")
    assert not changed, f"the {kind} world (camouflage {camouflage}) changed in: {', '.join(changed)}"


def test_traps_off_leave_the_cache_key_alone_and_on_change_it():
    off = tiny()
    assert off.digest() == tiny(shadows=False, sun_radius_deg=1.0, lighting="default", tall_grass=0.0).digest()
    assert off.digest() == tiny(sun_radius_deg=2.0).digest()  # no shadows: the radius is unused
    keys = {tiny(shadows=True).digest(), tiny(shadows=True, sun_radius_deg=2.0).digest(),
            tiny(lighting="shift").digest(), tiny(tall_grass=5.0).digest(), off.digest()}
    assert len(keys) == 5
