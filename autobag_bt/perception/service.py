"""The perception service: each frame segmented once, shared by every leaf that looks.

It caches its model's answer per :attr:`~autobag_bt.robot.backend.Observation.index`, so
the conditions and actions that tick on the same frame share one inference.
"""

from __future__ import annotations

import numpy as np

from autobag_bt.perception.segmentation import Segmentation, SegmentationModel
from autobag_bt.robot.backend import Observation


class PerceptionService:
    """Segments each frame once and shares the result.

    Args:
        model: The segmentation model.

    """

    def __init__(self, model: SegmentationModel) -> None:
        self.model = model
        self.needs_ground_truth = bool(model.needs_ground_truth)
        self.needs_uv = bool(getattr(model, "needs_uv", False))
        self._cache: Segmentation | None = None
        self.calls = 0

    def segment(self, observation: Observation) -> Segmentation:
        """Segmentation of ``observation``, computed at most once per frame index."""
        if self._cache is None or self._cache.index != observation.index:
            self.calls += 1
            labels = np.asarray(self.model.segment(observation), dtype=np.uint8)
            if labels.shape != observation.rgb.shape[:2]:
                raise ValueError(f"segmentation shape {labels.shape} does not match frame {observation.rgb.shape[:2]}")
            self._cache = Segmentation(labels=labels, index=observation.index)
        return self._cache
