"""The colour jitter's clip to [0, 255], both ends, on pixels the jitter pushes past them."""

from __future__ import annotations

import numpy as np

from tests.test_rules_augment import ScriptedRng, _frames


def test_colour_jitter_clips_below_0_and_above_255():
    """b, c, s = 1.1, 0.8, 1.5 on three pixels (image mean 120): before the clip the values
    are 149 89 29 / 214 274 10 / -21 219 279, after it 149 89 29 / 214 255 10 / 0 219 255."""
    image = np.array([[[100, 50, 0], [200, 250, 30], [0, 200, 250]]], np.uint8)
    lidar = np.zeros((5, 1, 3), np.float32)
    rng = ScriptedRng(0.9, 1.0, jitter=(0.1, -0.2, 0.5))
    img, _, _ = _frames(rng, crop_scale=(1.0, 1.0), jitter=0.3)._augment(image, lidar, {})
    np.testing.assert_array_equal(img[0], [[149, 89, 29], [214, 255, 10], [0, 219, 255]])
    assert img.dtype == np.uint8
