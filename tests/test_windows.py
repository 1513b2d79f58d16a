"""trav.deploy.windows.window_max by doubling equals a k x k max pool exactly, at every odd window
the map uses (geo_window / resolution rounded to odd), with -inf (unobserved cells) inside."""

from __future__ import annotations

import pytest
import torch
import torch.nn.functional as F

from trav.deploy.windows import window_max


@pytest.mark.parametrize("k", [3, 5, 7, 9, 11, 15, 17, 21])
def test_window_max_equals_max_pool(k):
    g = torch.Generator().manual_seed(k)
    x = torch.randn(2, 37, 37, generator=g)
    x[torch.rand(2, 37, 37, generator=g) < 0.3] = float("-inf")
    p = k // 2
    ref = F.max_pool2d(F.pad(x, (p, p, p, p), value=float("-inf"))[None], k, stride=1)[0]
    got = window_max(x, k)
    assert got.shape == x.shape and got.is_contiguous()
    assert torch.equal(got, ref)
