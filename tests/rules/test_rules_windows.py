"""The map's window sums against a brute force, at every window size including 1, and the
shapes they refuse (``trav/deploy/windows.py``).

``window_moments`` feeds the least-squares slope of the map's geometric layer: nine sums over
the k x k window around each cell, in window-local offsets. Here each sum is computed cell by
cell with Python loops over the window (zero padding outside the grid), on a random height
field with unobserved cells, and must agree exactly (float32 sums of small integers times
heights agree to rounding; the tolerance is float32's).
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from trav.deploy.windows import window_max, window_moments


def brute_moments(v: np.ndarray, e: np.ndarray, k: int) -> list[np.ndarray]:
    n, p = v.shape[0], k // 2
    out = np.zeros((9, n, n))
    for i in range(n):
        for j in range(n):
            for dy in range(-p, p + 1):
                for dx in range(-p, p + 1):
                    y, x = i + dy, j + dx
                    if 0 <= y < n and 0 <= x < n:
                        vv, ee = v[y, x], e[y, x]
                        out[:, i, j] += (vv, vv * dx, vv * dy, ee, vv * dx * dx, vv * dx * dy,
                                         vv * dy * dy, ee * dx, ee * dy)
    return list(out)


@pytest.mark.parametrize("k", [1, 3, 5, 7])
def test_window_moments_equal_a_brute_force(k):
    rng = np.random.default_rng(k)
    n = 9
    v = (rng.random((n, n)) < 0.7).astype(np.float32)
    e = (rng.normal(size=(n, n)) * v).astype(np.float32)
    got = window_moments(torch.from_numpy(v), torch.from_numpy(e), k)
    want = brute_moments(v, e, k)
    assert len(got) == 9
    for name, g, w in zip(("v", "v dx", "v dy", "e", "v dx^2", "v dx dy", "v dy^2", "e dx", "e dy"), got, want, strict=True):
        assert g.shape == (n, n), name
        np.testing.assert_allclose(g.numpy(), w, rtol=1e-5, atol=1e-5, err_msg=name)


def test_window_max_at_k_one_is_the_grid():
    x = torch.randn(2, 6, 6)
    assert torch.equal(window_max(x, 1), x)


@pytest.mark.parametrize("shape_v, shape_e, k", [
    ((4, 5), (4, 5), 3), ((4, 4), (4, 3), 3), ((2, 4, 4), (2, 4, 4), 3), ((4, 4), (4, 4), 2), ((4, 4), (4, 4), 0),
])
def test_window_moments_refuses_what_it_cannot_sum(shape_v, shape_e, k):
    with pytest.raises(ValueError) as err:
        window_moments(torch.zeros(shape_v), torch.zeros(shape_e), k)
    assert str(err.value) == (f"window_moments takes (n, n) v and e and an odd k >= 1, got {shape_v}, "
                              f"{shape_e}, k={k}")


@pytest.mark.parametrize("shape, k", [((4, 4), 3), ((2, 4, 5), 3), ((2, 4, 4), 4), ((2, 4, 4), -1)])
def test_window_max_refuses_what_it_cannot_reduce(shape, k):
    with pytest.raises(ValueError) as err:
        window_max(torch.zeros(shape), k)
    assert str(err.value) == f"window_max takes a (C, n, n) grid and an odd k >= 1, got {shape}, k={k}"
