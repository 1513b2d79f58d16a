"""pydensecrf's posterior read back as float32 whatever dtype the binding hands back (a
float64 one here; the recording stand-in of test_rules_crf.py otherwise)."""

from __future__ import annotations

import numpy as np

from tests.rules.test_rules_crf import _DenseCRF2D, fake_pydensecrf  # noqa: F401 (fixture)
from trav.labelers.crf import dense_crf


class _Float64CRF(_DenseCRF2D):
    def inference(self, n):
        return super().inference(n).astype(np.float64)


def test_a_float64_posterior_comes_back_float32(fake_pydensecrf, monkeypatch):  # noqa: F811
    import sys

    monkeypatch.setattr(sys.modules["pydensecrf.densecrf"], "DenseCRF2D", _Float64CRF)
    q = dense_crf(np.zeros((3, 5, 3), np.uint8), np.full((3, 5), 0.5), backend="pydensecrf")
    assert q.dtype == np.float32 and q.shape == (3, 5)
    np.testing.assert_allclose(q, np.linspace(0, 1, 15).reshape(3, 5), rtol=1e-6)


def test_the_default_backend_is_auto(fake_pydensecrf, monkeypatch):  # noqa: F811
    """Without ``backend`` the CRF takes pydensecrf where it imports, else the torch one."""
    import sys

    image, prob = np.zeros((3, 5, 3), np.uint8), np.full((3, 5), 0.8, np.float32)
    dense_crf(image, prob)
    assert len(fake_pydensecrf) == 1
    monkeypatch.setitem(sys.modules, "pydensecrf.densecrf", None)
    q = dense_crf(image, prob)
    assert len(fake_pydensecrf) == 1 and (q > 0.5).all()
