"""The training augmentation of :class:`~trav.datasets.datamodule.LabelledFrames` with its random
draws scripted, against crops, flips and colour changes worked out by hand: which range each
draw is taken from, where the crop lies, and what the flip and the jitter do to each map."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from trav.datasets.datamodule import LabelledFrames

H, W = 24, 32


class ScriptedRng:
    """Stands in for ``np.random.Generator``: returns the given draws and records each call."""

    def __init__(self, flip_draw: float, scale: float, ints=(0, 0), jitter=(0.0, 0.0, 0.0)):
        self.flip_draw, self.scale, self.ints, self.jit = flip_draw, scale, list(ints), jitter
        self.calls: list[tuple] = []

    def random(self):
        self.calls.append(("random",))
        return self.flip_draw

    def uniform(self, lo, hi, size=None):
        self.calls.append(("uniform", lo, hi, size))
        return self.scale if size is None else np.array(self.jit[:size])

    def integers(self, lo, hi=None):
        self.calls.append(("integers", lo, hi))
        return self.ints.pop(0)


def _frames(rng, crop_scale=(0.5, 1.0), jitter=0.0) -> LabelledFrames:
    fr = LabelledFrames.__new__(LabelledFrames)
    fr.crop_scale, fr.jitter, fr.rng = crop_scale, jitter, rng
    return fr


def _inputs():
    g = np.random.default_rng(0)
    image = g.integers(0, 256, (H, W, 3), dtype=np.uint8)
    lidar = g.normal(size=(5, H, W)).astype(np.float32)
    maps = {"dense": g.integers(0, 2, (H, W), dtype=np.uint8), "gt": g.integers(0, 2, (H, W), dtype=np.uint8)}
    maps["dense"][0, 0] = 255
    return image, lidar, maps


def test_flip_below_one_half_mirrors_and_negates_lidar_y():
    image, lidar, maps = _inputs()
    rng = ScriptedRng(flip_draw=0.2, scale=1.0)
    img, lid, m = _frames(rng, crop_scale=(1.0, 1.0))._augment(image, lidar.copy(), maps)
    np.testing.assert_array_equal(img, image[:, ::-1])
    expected = lidar[:, :, ::-1].copy()
    expected[1] = -expected[1]
    np.testing.assert_array_equal(lid, expected)
    for k in maps:
        np.testing.assert_array_equal(m[k], maps[k][:, ::-1])
    assert rng.calls == [("random",), ("uniform", 1.0, 1.0, None)]  # no crop at scale 1, no jitter
    assert lidar[1, 0, 0] == _inputs()[1][1, 0, 0]  # the caller's LiDAR array is not changed


@pytest.mark.parametrize("draw", [0.5, 0.9])
def test_no_flip_from_one_half_up(draw):
    image, lidar, maps = _inputs()
    img, lid, m = _frames(ScriptedRng(flip_draw=draw, scale=1.0), crop_scale=(1.0, 1.0))._augment(image, lidar, maps)
    np.testing.assert_array_equal(img, image)
    np.testing.assert_array_equal(lid, lidar)
    for k in maps:
        np.testing.assert_array_equal(m[k], maps[k])


def test_crop_is_drawn_inside_the_frame_and_resized_back():
    """Scale 0.5 of 24 x 32: a 12 x 16 window whose corner is drawn from [0, 13) x [0, 17);
    the scripted corner (3, 5) gives rows 3..14 and columns 5..20, resized back to 24 x 32
    (bilinear for the image, nearest for LiDAR and labels)."""
    image, lidar, maps = _inputs()
    rng = ScriptedRng(flip_draw=0.9, scale=0.5, ints=(3, 5))
    img, lid, m = _frames(rng, crop_scale=(0.4, 0.6))._augment(image, lidar, maps)
    assert rng.calls == [("random",), ("uniform", 0.4, 0.6, None), ("integers", 0, 13), ("integers", 0, 17)]
    win = (slice(3, 15), slice(5, 21))
    np.testing.assert_array_equal(img, cv2.resize(np.ascontiguousarray(image[win]), (W, H),
                                                  interpolation=cv2.INTER_LINEAR))
    for c in range(5):
        np.testing.assert_array_equal(lid[c], cv2.resize(np.ascontiguousarray(lidar[c][win]), (W, H),
                                                         interpolation=cv2.INTER_NEAREST))
    # nearest-neighbour labels keep their values: every output pixel is one of the window's
    for k in maps:
        assert m[k].shape == (H, W) and m[k].dtype == np.uint8
        np.testing.assert_array_equal(m[k], cv2.resize(np.ascontiguousarray(maps[k][win]), (W, H),
                                                       interpolation=cv2.INTER_NEAREST))
    # a label pixel in the window's corner is where nearest resizing puts it: (3, 5) -> (0, 0)
    assert m["dense"][0, 0] == maps["dense"][3, 5] and m["dense"][-1, -1] == maps["dense"][14, 20]


def test_the_corner_window_and_the_largest_corner_are_reachable():
    image, lidar, maps = _inputs()
    rng = ScriptedRng(flip_draw=0.9, scale=0.5, ints=(12, 16))  # the last corner of [0, 13) x [0, 17)
    img, _, m = _frames(rng)._augment(image, lidar, maps)
    np.testing.assert_array_equal(m["gt"], cv2.resize(np.ascontiguousarray(maps["gt"][12:24, 16:32]), (W, H),
                                                      interpolation=cv2.INTER_NEAREST))


def test_scale_0_999_is_not_cropped_but_0_99_is():
    image, lidar, maps = _inputs()
    img, _, _ = _frames(ScriptedRng(0.9, 0.999))._augment(image, lidar, maps)
    np.testing.assert_array_equal(img, image)
    rng = ScriptedRng(0.9, 0.99, ints=(0, 0))  # int(24 * 0.99) = 23, int(32 * 0.99) = 31
    _frames(rng)._augment(image, lidar, maps)
    assert rng.calls[2:] == [("integers", 0, 2), ("integers", 0, 2)]


def test_colour_jitter_by_hand():
    """Brightness b, contrast c, saturation s = 1 + the three draws from [-j, j]:
    x' = (x - mean) * c + mean * b (mean over the whole image), then
    x'' = g + (x' - g) * s with g the pixel's grey (mean of its RGB before the jitter);
    clipped to [0, 255] and truncated to uint8. LiDAR and labels are untouched."""
    image = np.array([[[100, 50, 0], [200, 250, 30]]], np.uint8)  # 1 x 2 pixels
    lidar = np.ones((5, 1, 2), np.float32)
    maps = {"dense": np.array([[1, 0]], np.uint8)}
    rng = ScriptedRng(0.9, 1.0, jitter=(0.1, -0.2, 0.5))
    img, lid, m = _frames(rng, crop_scale=(1.0, 1.0), jitter=0.3)._augment(image, lidar, maps)
    assert rng.calls[-1] == ("uniform", -0.3, 0.3, 3)
    b, c, s = 1.1, 0.8, 1.5
    mean = (100 + 50 + 0 + 200 + 250 + 30) / 6  # 105
    expected = []
    for px in image[0].astype(float):
        grey = px.mean()
        expected.append([min(255.0, max(0.0, grey + ((v - mean) * c + mean * b - grey) * s)) for v in px])
    np.testing.assert_array_equal(img[0], np.array(expected).astype(np.uint8))
    assert img.dtype == np.uint8 and img.flags["C_CONTIGUOUS"]
    np.testing.assert_array_equal(lid, lidar)
    np.testing.assert_array_equal(m["dense"], maps["dense"])
    # jitter 0: no colour draw at all
    rng0 = ScriptedRng(0.9, 1.0)
    out0, _, _ = _frames(rng0, crop_scale=(1.0, 1.0), jitter=0.0)._augment(image, lidar, maps)
    np.testing.assert_array_equal(out0, image)
    assert all(c[0] != "uniform" or c[3] is None for c in rng0.calls)


def test_augmented_arrays_are_contiguous():
    image, lidar, maps = _inputs()
    img, lid, m = _frames(ScriptedRng(0.2, 0.5, ints=(1, 1)), jitter=0.2)._augment(image, lidar, maps)
    assert img.flags["C_CONTIGUOUS"] and lid.flags["C_CONTIGUOUS"]
    assert all(v.flags["C_CONTIGUOUS"] for v in m.values())


def test_colour_jitter_clips_below_0_and_above_255():
    """b, c, s = 1.1, 0.8, 1.5 on three pixels (image mean 120): before the clip the values
    are 149 89 29 / 214 274 10 / -21 219 279, after it 149 89 29 / 214 255 10 / 0 219 255."""
    image = np.array([[[100, 50, 0], [200, 250, 30], [0, 200, 250]]], np.uint8)
    lidar = np.zeros((5, 1, 3), np.float32)
    rng = ScriptedRng(0.9, 1.0, jitter=(0.1, -0.2, 0.5))
    img, _, _ = _frames(rng, crop_scale=(1.0, 1.0), jitter=0.3)._augment(image, lidar, {})
    np.testing.assert_array_equal(img[0], [[149, 89, 29], [214, 255, 10], [0, 219, 255]])
    assert img.dtype == np.uint8
