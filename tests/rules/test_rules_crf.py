"""The dense CRF's glue to pydensecrf and its backend choice, with a recording stand-in for
``pydensecrf.densecrf`` (the real module builds from source, ``pip install pydensecrf2``, and
is not installed on CI): what trav hands the C++ CRF (its size W x H, the unary
``-log([1 - p, p])`` as (2, H*W), both kernels' parameters, the iteration count) and how it
reads the posterior back. The agreement of the two backends on a toy image is in
``tests/test_labelers_ralcf.py`` (it runs where pydensecrf is installed)."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from trav.labelers.crf import _unary, dense_crf, have_pydensecrf


class _DenseCRF2D:
    """Records every call; ``inference`` returns a posterior whose class-1 row is 0..1 in
    C order, so a wrong reshape or the wrong row shows."""

    made: list[_DenseCRF2D] = []

    def __init__(self, w, h, n_labels):
        self.size, self.calls = (w, h, n_labels), []
        _DenseCRF2D.made.append(self)

    def setUnaryEnergy(self, u):
        self.calls.append(("unary", np.array(u)))

    def addPairwiseGaussian(self, **kw):
        self.calls.append(("gaussian", kw))

    def addPairwiseBilateral(self, **kw):
        self.calls.append(("bilateral", kw))

    def inference(self, n):
        self.calls.append(("inference", n))
        w, h, k = self.size
        q1 = np.linspace(0.0, 1.0, w * h, dtype=np.float32)
        return np.stack([1 - q1, q1])


@pytest.fixture
def fake_pydensecrf(monkeypatch):
    pkg, mod = types.ModuleType("pydensecrf"), types.ModuleType("pydensecrf.densecrf")
    mod.DenseCRF2D = _DenseCRF2D
    pkg.densecrf = mod
    monkeypatch.setitem(sys.modules, "pydensecrf", pkg)
    monkeypatch.setitem(sys.modules, "pydensecrf.densecrf", mod)
    _DenseCRF2D.made.clear()
    return _DenseCRF2D.made


def test_have_pydensecrf_follows_the_import(fake_pydensecrf, monkeypatch):
    assert have_pydensecrf()
    monkeypatch.setitem(sys.modules, "pydensecrf.densecrf", None)  # import raises ImportError
    assert not have_pydensecrf()


def test_unary_is_minus_log_of_both_classes_clipped():
    p = np.array([[0.0, 0.25], [0.5, 1.0]])
    u = _unary(p)
    assert u.shape == (2, 2, 2) and u.dtype == np.float32
    pc = np.clip(p, 1e-5, 1 - 1e-5).astype(np.float32)  # 1 - 1e-5 rounds in float32
    np.testing.assert_allclose(u[1], -np.log(pc), rtol=1e-5)
    np.testing.assert_allclose(u[0], -np.log(np.float32(1) - pc), rtol=1e-5)
    np.testing.assert_allclose(u[:, 0, 0], [0.0, -np.log(1e-5)], rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(_unary(p, eps=0.1)[1, 0, 0], -np.log(0.1), rtol=1e-6)


@pytest.mark.parametrize("backend", ["pydensecrf", "auto"])
def test_pydensecrf_gets_the_size_unary_kernels_and_iterations(fake_pydensecrf, backend):
    """A 3 x 5 image (H x W): DenseCRF2D(5, 3, 2); the unary is (2, 15) in C order of the
    (H, W) map with NaN read as 0.5; the kernels get their own keyword values; the result is
    the posterior's class-1 row as (3, 5) float32."""
    H, W = 3, 5
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (H, W, 3)).astype(np.uint8)
    prob = rng.uniform(0.05, 0.95, (H, W)).astype(np.float32)
    prob[1, 2] = np.nan
    q = dense_crf(image, prob, n_iter=7, pos_w=1.5, pos_xy_std=2.5, bi_w=6.0, bi_xy_std=11.0,
                  bi_rgb_std=9.0, backend=backend)
    (crf,) = fake_pydensecrf
    assert crf.size == (W, H, 2)
    kinds = [c[0] for c in crf.calls]
    assert kinds == ["unary", "gaussian", "bilateral", "inference"]
    u = crf.calls[0][1]
    p = prob.copy()
    p[1, 2] = 0.5
    assert u.shape == (2, H * W) and u.dtype == np.float32 and u.flags["C_CONTIGUOUS"]
    np.testing.assert_allclose(u, -np.log(np.stack([1 - p, p])).reshape(2, -1), rtol=1e-5)
    assert crf.calls[1][1] == {"sxy": 2.5, "compat": 1.5}
    bil = crf.calls[2][1]
    assert {k: v for k, v in bil.items() if k != "rgbim"} == {"sxy": 11.0, "srgb": 9.0, "compat": 6.0}
    np.testing.assert_array_equal(bil["rgbim"], image)
    assert bil["rgbim"].flags["C_CONTIGUOUS"]
    assert crf.calls[3] == ("inference", 7) and type(crf.calls[3][1]) is int
    assert q.shape == (H, W) and q.dtype == np.float32
    np.testing.assert_allclose(q, np.linspace(0, 1, H * W).reshape(H, W), rtol=1e-6)


def test_the_defaults_are_ralcfs_crf_settings(fake_pydensecrf):
    """RALCF's post-processing: Gaussian sxy 5 weight 3, bilateral sxy 25 srgb 3 weight 4,
    10 iterations (the module docstring). An int64 image reaches pydensecrf as uint8 (its
    ``rgbim`` must be)."""
    dense_crf(np.full((2, 2, 3), 7, np.int64), np.full((2, 2), 0.5), backend="pydensecrf")
    (crf,) = fake_pydensecrf
    rgb = crf.calls[2][1]["rgbim"]
    assert rgb.dtype == np.uint8 and (rgb == 7).all()
    assert crf.calls[1][1] == {"sxy": 5.0, "compat": 3.0}
    assert {k: v for k, v in crf.calls[2][1].items() if k != "rgbim"} == {"sxy": 25.0, "srgb": 3.0,
                                                                           "compat": 4.0}
    assert crf.calls[3] == ("inference", 10)


def test_auto_takes_torch_without_pydensecrf_and_torch_never_calls_it(fake_pydensecrf, monkeypatch):
    image = np.zeros((4, 4, 3), np.uint8)
    prob = np.full((4, 4), 0.8, np.float32)
    q = dense_crf(image, prob, backend="torch")
    assert fake_pydensecrf == [] and q.shape == (4, 4) and (q > 0.5).all()
    monkeypatch.setitem(sys.modules, "pydensecrf.densecrf", None)
    monkeypatch.setitem(sys.modules, "pydensecrf", None)
    np.testing.assert_array_equal(dense_crf(image, prob, backend="auto"), q)
    assert fake_pydensecrf == []
    with pytest.raises(ValueError, match="crf backend must be auto, pydensecrf or torch, got 'cuda'"):
        dense_crf(image, prob, backend="cuda")
    with pytest.raises(ValueError, match=r"image \(4, 4\) and prob \(3, 4\) differ in size"):
        dense_crf(image, prob[:3], backend="torch")


def _image_and_prob(H: int, W: int):
    """A bright right half (the edge at W/2) and a soft label that puts the edge at W/3."""
    rng = np.random.default_rng(1)
    image = np.full((H, W, 3), 40, np.uint8)
    image[:, W // 2:] = 210
    image = np.clip(image + rng.integers(-10, 11, image.shape), 0, 255).astype(np.uint8)
    prob = np.where(np.arange(W)[None] >= W // 3, 0.7, 0.3).repeat(H, 0).astype(np.float32)
    return image, prob


@pytest.mark.parametrize("shape", [(32, 64), (64, 32), (4, 64), (64, 4)])
def test_torch_crf_above_max_side_is_the_crf_of_the_area_downsampled_frame_upsampled(shape):
    """Above ``max_side`` the torch backend works at scale s = max_side / long side: the image
    and the soft label area-downsampled to (round(H s), round(W s)) (at least 1 pixel), the
    kernels' pixel widths times s, and the posterior upsampled bilinearly to (H, W). Here
    max_side 16 gives s = 1/4 and the same CRF is run by hand at the low resolution (where
    s = 1) from cv2's own resizes; the thin frames round a side to 1 pixel."""
    import cv2

    H, W = shape
    image, prob = _image_and_prob(H, W)
    kw = {"n_iter": 4, "pos_w": 3.0, "bi_w": 4.0, "bi_rgb_std": 13.0, "backend": "torch", "taps": 2}
    got = dense_crf(image, prob, pos_xy_std=4.0, bi_xy_std=8.0, max_side=16, **kw)
    h, w = max(1, round(H / 4)), max(1, round(W / 4))
    small = dense_crf(cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA),
                      cv2.resize(prob, (w, h), interpolation=cv2.INTER_AREA),
                      pos_xy_std=1.0, bi_xy_std=2.0, max_side=10**6, **kw)
    assert small.shape == (h, w)
    want = cv2.resize(small, (W, H), interpolation=cv2.INTER_LINEAR)
    assert got.shape == (H, W) and got.dtype == np.float32
    np.testing.assert_allclose(got, want, atol=1e-5)
    # and the CRF did move the label (towards the image's edge at W/2)
    blurred = cv2.resize(cv2.resize(prob, (w, h), interpolation=cv2.INTER_AREA), (W, H))
    assert np.abs(got - blurred).max() > 0.05



def _mean_field_by_hand(image, prob, n_iter, kernels, taps):
    """The torch backend's model (module docstring), pixel by pixel with plain loops: for each
    kernel (weight, pixel std, colour std or None) the taps at offsets (-m..m) d, d = max(1,
    round(2 sigma / m)), inside the image; k_ij = exp(-|offset|^2 / (2 sigma^2) - |I_i -
    I_j|^2 / (2 srgb^2)); n_i = 1 / sqrt(sum_j k_ij); message_i = sum over kernels of w n_i
    sum_j k_ij n_j Q_j; Q = softmax(-U + message), U = -log([1 - p, p]) from p clipped to
    [1e-5, 1 - 1e-5]; Q starts at softmax(-U)."""
    H, W = prob.shape
    img = image.astype(np.float64)
    p = np.clip(prob.astype(np.float64), 1e-5, 1 - 1e-5)
    U = -np.log(np.stack([1 - p, p], -1))                       # (H, W, 2)

    def softmax(x):
        e = np.exp(x - x.max(-1, keepdims=True))
        return e / e.sum(-1, keepdims=True)

    taps_of = []
    for wt, sig, srgb in kernels:
        d = max(1, round(2 * sig / taps))
        offs = [(a * d, b * d) for a in range(-taps, taps + 1) for b in range(-taps, taps + 1)]
        k = {}
        for y in range(H):
            for x in range(W):
                for dy, dx in offs:
                    yy, xx = y + dy, x + dx
                    if 0 <= yy < H and 0 <= xx < W:
                        e = (dy * dy + dx * dx) / (2 * sig**2)
                        if srgb is not None:
                            e += ((img[y, x] - img[yy, xx]) ** 2).sum() / (2 * srgb**2)
                        k[(y, x, yy, xx)] = np.exp(-e)
        n = np.zeros((H, W))
        for (y, x, _, _), v in k.items():
            n[y, x] += v
        taps_of.append((wt, k, 1 / np.sqrt(n)))
    Q = softmax(-U)
    for _ in range(n_iter):
        msg = np.zeros((H, W, 2))
        for wt, k, n in taps_of:
            for (y, x, yy, xx), v in k.items():
                msg[y, x] += wt * n[y, x] * v * n[yy, xx] * Q[yy, xx]
        Q = softmax(-U + msg)
    return Q[..., 1]


@pytest.mark.parametrize("taps,pos_xy,bi_xy", [(2, 1.0, 2.0), (1, 1.0, 3.0)])
def test_torch_mean_field_equals_the_model_worked_out_pixel_by_pixel(taps, pos_xy, bi_xy):
    """A 6 x 7 frame at full resolution, two kernels of different weights (the bilateral one
    dilated: d = 2 or 6 > 1), three iterations: the torch backend's posterior equals the
    loops' to float32 precision."""
    rng = np.random.default_rng(3)
    image = rng.integers(90, 160, (6, 7, 3)).astype(np.uint8)
    prob = rng.uniform(0.1, 0.9, (6, 7)).astype(np.float32)
    got = dense_crf(image, prob, n_iter=3, pos_w=1.5, pos_xy_std=pos_xy, bi_w=2.5,
                    bi_xy_std=bi_xy, bi_rgb_std=20.0, backend="torch", taps=taps)
    want = _mean_field_by_hand(image, prob, 3, [(1.5, pos_xy, None), (2.5, bi_xy, 20.0)], taps)
    np.testing.assert_allclose(got, want, atol=2e-5)
    assert np.abs(want - prob).max() > 0.05  # the CRF moved the label


def test_torch_defaults_are_ralcfs_kernels_6_taps_and_a_256_px_working_side():
    """The torch backend's own settings (not in conf/: they set its approximation): 6 taps a
    side and a long side of at most 256 px; on a 300 x 40 frame both matter (s = 256 / 300;
    the 25 px bilateral kernel is sampled every 7 px with 6 taps, every 6 with 7)."""
    image, prob = _image_and_prob(40, 300)
    explicit = dense_crf(image, prob, n_iter=10, pos_w=3.0, pos_xy_std=5.0, bi_w=4.0, bi_xy_std=25.0,
                         bi_rgb_std=3.0, backend="torch", max_side=256, taps=6)
    np.testing.assert_array_equal(dense_crf(image, prob, backend="torch"), explicit)
    for other in ({"taps": 7}, {"max_side": 300}, {"n_iter": 11}):
        kw = {"backend": "torch", **other}
        assert np.abs(dense_crf(image, prob, **kw) - explicit).max() > 1e-4, other
