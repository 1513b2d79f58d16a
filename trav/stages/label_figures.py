"""The paper's Fig. 1/3-style picture of one labelled frame, as a grid readable at its saved size.

Top row, what went in and came out: the footprint with the + / - prompts, the sparse LiDAR
labels (P+ green, P- red), the dense label, and the ground truth where the frame has one.
Bottom row: the segmenter's candidate masks, each titled with its score and the share of the
P- points it covers; the chosen one is framed and says why it was chosen (the paper's
retrieval strategy keeps the lowest activation over P-, which need not be the highest score).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from trav.data import Frame
from trav.labelers.base import LabelResult
from trav.viz import FOOTPRINT_BLUE, overlay_gt, overlay_mask, save_figure

#: why a candidate is kept, by the labeler's ``retrieval`` setting
CHOSEN_BECAUSE = {
    "lowest_negative_activation": "lowest activation over P-",
    "highest_score": "highest score",
}
PANEL_IN = 4.2  # inches per panel width (saved at 110 dpi: ~460 px)


def negative_share(mask: np.ndarray, uv: np.ndarray) -> float:
    """Share of the (M, 2) pixel points ``uv`` that fall inside the (H, W) bool ``mask``."""
    if len(uv) == 0:
        return float("nan")
    h, w = mask.shape
    u = np.clip(np.round(uv[:, 0]).astype(int), 0, w - 1)
    v = np.clip(np.round(uv[:, 1]).astype(int), 0, h - 1)
    return float(mask[v, u].mean())


def label_figure(frame: Frame, result: LabelResult, path: str | Path, title: str = "",
                 chosen_because: str | None = None) -> None:
    """Write the figure of ``result`` (a label of ``frame``) to ``path`` (PNG).

    ``chosen_because``: the labeler's ``retrieval`` setting (a key of :data:`CHOSEN_BECAUSE`)
    or a phrase; None for labelers that keep the highest score.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dbg = result.debug
    cands = dbg.get("candidates")
    n_c = 0 if cands is None else len(cands)
    top = 3 + (frame.gt is not None)
    cols = max(top, n_c)
    rows = 1 + (n_c > 0)
    h, w = frame.image.shape[:2]
    fig, axes = plt.subplots(rows, cols, figsize=(PANEL_IN * cols, (PANEL_IN * h / w + 0.5) * rows), squeeze=False)
    img = frame.image
    neg_uv = result.sparse_uv[result.sparse_labels == 0] if len(result.sparse_uv) else np.zeros((0, 2))

    ax = axes[0, 0]
    fp = dbg.get("footprint")
    ax.imshow(overlay_mask(img, fp, FOOTPRINT_BLUE, 0.45) if fp is not None else img)
    for name, color, marker in (("pos_prompts", "lime", "o"), ("neg_prompts", "red", "x")):
        p = dbg.get(name)
        if p is not None and len(p):
            ax.scatter(p[:, 0], p[:, 1], c=color, marker=marker, s=18, linewidths=1.2)
    ax.set_title("footprint (blue), + / - prompts")
    ax = axes[0, 1]
    sp = result.sparse_uv
    ax.imshow(img)
    if len(sp):
        ax.scatter(sp[:, 0], sp[:, 1], c=np.where(result.sparse_labels == 1, "lime", "red"), s=2)
    ax.set_title(f"sparse LiDAR labels: {int((result.sparse_labels == 1).sum())} P+ green, {len(neg_uv)} P- red")
    axes[0, 2].imshow(overlay_gt(img, result.dense))
    axes[0, 2].set_title("dense label (green 1, red 0)")
    if frame.gt is not None:
        axes[0, 3].imshow(overlay_gt(img, frame.gt))
        axes[0, 3].set_title("ground truth")

    chosen = int(dbg["chosen"]) if "chosen" in dbg else -1
    scores = dbg.get("scores")
    because = CHOSEN_BECAUSE.get(chosen_because or "highest_score", chosen_because)
    for c in range(n_c):
        ax = axes[1, c]
        ax.imshow(overlay_mask(img, cands[c], (255, 200, 0), 0.5))
        parts = [f"candidate {c}"]
        if scores is not None:
            parts.append(f"score {float(scores[c]):.2f}")
        share = negative_share(np.asarray(cands[c], bool), neg_uv)
        if share == share:  # not NaN
            parts.append(f"covers {100 * share:.0f}% of P-")
        ax.set_title(", ".join(parts))
        if c == chosen:
            ax.set_title(f"CHOSEN ({because})\n" + ", ".join(parts), color="darkgreen", fontweight="bold")
            for s in ax.spines.values():
                s.set_visible(True)
                s.set_color("darkgreen")
                s.set_linewidth(4)
    for a in axes.ravel():
        a.set_xticks([])
        a.set_yticks([])
        if not a.images:
            a.axis("off")
        elif a is not (axes[1, chosen] if 0 <= chosen < n_c else None):
            for s in a.spines.values():
                s.set_visible(False)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path)
