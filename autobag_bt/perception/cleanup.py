"""Clean-up of a model's class map before the tree measures it: stray rim regions.

The tree's opening checks measure the convex hull of *every* rim pixel (Method, Bag
Opening Metrics), so a few rim pixels a model puts at the bag's outer edge, away from the
opening, open a hull far larger than the opening (a false "ready"). A bag has one rim,
seen as one ring or as a few arcs where the handles cross it; a stray region is much
smaller than the ring's largest piece.

:func:`drop_stray_rim` relabels rim regions (8-connected) smaller than a fraction of the
largest as bag. Not in the paper. The ``unet`` plugin applies it with its
``min_rim_region`` option (``--perception-option min_rim_region=F``, default from the
model's card, else 0: off); the oracle's map is never cleaned.
"""

from __future__ import annotations

import cv2
import numpy as np

from autobag_bt.perception.segmentation import SegClass


def drop_stray_rim(labels: np.ndarray, min_region: float) -> np.ndarray:
    """Relabel rim regions with fewer pixels than ``min_region`` x the largest rim region's as bag.

    Args:
        labels: ``(H, W)`` uint8 class map.
        min_region: The fraction, in ``[0, 1]``; 0 returns ``labels`` itself. The largest
            rim region is always kept.

    Returns:
        The cleaned class map (a new array where anything changed).

    Raises:
        ValueError: If ``min_region`` is outside ``[0, 1]``.

    """
    if not 0.0 <= min_region <= 1.0:
        raise ValueError(f"min_rim_region {min_region!r} is out of range; valid: a fraction in [0, 1]")
    if min_region == 0.0:
        return labels
    rim = (labels == int(SegClass.RIM)).view(np.uint8)
    n, regions, stats, _ = cv2.connectedComponentsWithStats(rim, connectivity=8)
    if n <= 2:  # no rim, or one region
        return labels
    sizes = stats[1:, cv2.CC_STAT_AREA]
    stray = np.concatenate(([False], sizes < min_region * sizes.max()))
    if not stray.any():
        return labels
    out = labels.copy()
    out[stray[regions]] = int(SegClass.BAG)
    return out
