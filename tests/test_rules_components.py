"""Connected components and other small mask rules, by hand (issue 14's mutation survivors go
here when they need a new test)."""

from __future__ import annotations

import numpy as np

from trav.labelers.similarity import components_touching


def test_components_touching_keeps_the_8_connected_parts_that_share_a_seed_pixel():
    m = np.zeros((6, 8), bool)
    m[0:2, 0:2] = True          # A: touches the seed
    m[2, 2] = True              # joined to A diagonally (8-connectivity)
    m[4:6, 5:8] = True          # B: no seed pixel
    seed = np.zeros_like(m)
    seed[0, 0] = True
    seed[3, 3] = True           # a seed pixel on background selects nothing
    out = components_touching(m, seed)
    want = np.zeros_like(m)
    want[0:2, 0:2] = True
    want[2, 2] = True
    np.testing.assert_array_equal(out, want)
    assert out.dtype == bool
    # an empty mask stays empty; a mask with one component and no seed inside gives nothing
    assert not components_touching(np.zeros((3, 3), bool), np.ones((3, 3), bool)).any()
    assert not components_touching(m, np.zeros_like(m)).any()
