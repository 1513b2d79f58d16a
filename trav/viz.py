"""Pictures a person would rather look at than read: overlays, inspect panels, contact sheets.

All image inputs are (H, W, 3) uint8 RGB; masks are (H, W) bool; outputs are uint8 RGB or PNG
files written with matplotlib's Agg backend (no screen needed).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

TRAV_GREEN = (40, 200, 60)
NOT_RED = (220, 40, 40)
FOOTPRINT_BLUE = (30, 120, 255)


def colorize(values: np.ndarray, lo: float | None = None, hi: float | None = None, cmap: str = "turbo") -> np.ndarray:
    """(N,) floats -> (N, 3) uint8 RGB colours of a matplotlib colormap over [lo, hi]."""
    import matplotlib

    v = np.asarray(values, dtype=np.float64)
    if len(v) == 0:
        return np.zeros((0, 3), np.uint8)
    lo = np.nanmin(v) if lo is None else lo
    hi = np.nanmax(v) if hi is None else hi
    t = np.clip((v - lo) / max(hi - lo, 1e-9), 0, 1)
    return (matplotlib.colormaps[cmap](t)[:, :3] * 255).astype(np.uint8)


def overlay_mask(image: np.ndarray, mask: np.ndarray, color: tuple[int, int, int], alpha: float = 0.45) -> np.ndarray:
    """Blend ``color`` into ``image`` where ``mask`` is true; returns a new uint8 image."""
    out = image.copy()
    m = np.asarray(mask, bool)
    out[m] = (out[m] * (1 - alpha) + np.array(color) * alpha).astype(np.uint8)
    return out


def overlay_gt(image: np.ndarray, gt: np.ndarray, alpha: float = 0.45) -> np.ndarray:
    """Traversable (1) green, not traversable (0) red, ignore (255) untouched."""
    out = overlay_mask(image, gt == 1, TRAV_GREEN, alpha)
    return overlay_mask(out, gt == 0, NOT_RED, alpha)


def draw_points(image: np.ndarray, uv: np.ndarray, colors: np.ndarray, radius: int | None = None) -> np.ndarray:
    """Splat points (N, 2) pixel coords with (N, 3) uint8 colours as small squares."""
    out = image.copy()
    H, W = out.shape[:2]
    r = max(1, round(min(H, W) / 250)) if radius is None else radius
    u = np.round(uv[:, 0]).astype(int)
    v = np.round(uv[:, 1]).astype(int)
    for du in range(-r + 1, r):
        for dv in range(-r + 1, r):
            uu, vv = np.clip(u + du, 0, W - 1), np.clip(v + dv, 0, H - 1)
            out[vv, uu] = colors
    return out


EGO_MAGENTA = (230, 40, 230)


def ego_overlay(image: np.ndarray, ego: np.ndarray) -> np.ndarray:
    """The robot's own body (``ego`` (H, W) bool) hatched in magenta with its outline, so a
    person sees at a glance which pixels the labels ignore; returns a new uint8 image."""
    m = np.asarray(ego, bool)
    H, W = m.shape
    rr, cc = np.mgrid[:H, :W]
    hatch = m & (((rr + cc) // max(2, round(min(H, W) / 80))) % 2 == 0)
    out = overlay_mask(image, hatch, EGO_MAGENTA, 0.6)
    out[mask_outline(m, 1) & m] = EGO_MAGENTA
    return out


def mask_outline(mask: np.ndarray, thickness: int = 2) -> np.ndarray:
    """(H, W) bool -> (H, W) bool of the mask's boundary pixels."""
    m = mask.astype(np.uint8)
    k = np.ones((2 * thickness + 1,) * 2, np.uint8)
    return (cv2.dilate(m, k) - cv2.erode(m, k)).astype(bool)


def save_figure(fig, path: str | Path) -> None:
    import matplotlib.pyplot as plt

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def contact_sheet(tiles: list[np.ndarray], titles: list[str], path: str | Path, cols: int = 4, title: str = "") -> None:
    """Write a grid of RGB tiles with a caption each (matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(tiles)
    if n == 0:
        return
    cols = min(cols, n)
    rows = int(np.ceil(n / cols))
    h, w = tiles[0].shape[:2]
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 4 * rows * h / w + 0.4), squeeze=False)
    for ax in axes.ravel():
        ax.axis("off")
    for ax, tile, t in zip(axes.ravel(), tiles, titles, strict=False):
        ax.imshow(tile)
        ax.set_title(t, fontsize=9)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)
