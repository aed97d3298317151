"""Segmentations drawn over frames, in the paper's colours: rim red, handles green, bag blue."""

from __future__ import annotations

import numpy as np

from autobag_bt.perception.segmentation import SegClass, Segmentation

#: Overlay colours (RGB) of the segmentation classes, as in the paper's figures:
#: rim red, handles green, rest of the bag blue.
CLASS_COLOURS = {
    SegClass.BACKGROUND: (0, 0, 0),
    SegClass.BAG: (60, 110, 255),
    SegClass.RIM: (255, 40, 40),
    SegClass.HANDLE: (40, 220, 40),
}


def overlay(rgb: np.ndarray, seg: Segmentation | None, alpha: float = 0.45) -> np.ndarray:
    """Segmentation colours blended over the frame."""
    if seg is None:
        return rgb.copy()
    colours = np.zeros_like(rgb)
    for cls, col in CLASS_COLOURS.items():
        colours[seg.labels == cls] = col
    mask = (seg.labels != SegClass.BACKGROUND)[..., None]
    return np.where(mask, (rgb * (1 - alpha) + colours * alpha).astype(np.uint8), rgb)
