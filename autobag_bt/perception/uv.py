"""UV perception: the segmentation read off the UV-light frame, as during data collection.

The paper's robot collects its training data with UV-painted bags: the rim and handles
glow under UV light, so each state's labels come from thresholding the UV frame
(:mod:`autobag_bt.perception.uv_labels`). The same labelling segments the frames the
data-collection tree decides on (bag area, boundary, handles), on a real robot with UV
lights as in the simulator. It needs a UV frame with every observation, so it cannot see
an unpainted bag: trials of AutoBag use a learned model instead.
"""

from __future__ import annotations

import numpy as np

from autobag_bt.perception.uv_labels import DEFAULT_THRESHOLDS, LabelThresholds, bag_mask_from_rgb, labels_from_uv
from autobag_bt.robot.backend import Observation

REFERENCE_WIDTH = 160
"""Frame width the default thresholds are tuned for; other widths scale them."""


class UVPerception:
    """Segment each frame from its UV-light frame (rim and handles) and regular frame (bag).

    Args:
        thresholds: The labelling thresholds at :data:`REFERENCE_WIDTH`; frames of another
            width use them scaled (:meth:`LabelThresholds.scaled`).
    """

    name = "uv"
    needs_ground_truth = False
    needs_uv = True

    def __init__(self, thresholds: LabelThresholds = DEFAULT_THRESHOLDS) -> None:
        self.thresholds = thresholds
        self._scaled: dict[int, LabelThresholds] = {}

    def _for_width(self, width: int) -> LabelThresholds:
        if width not in self._scaled:
            self._scaled[width] = (
                self.thresholds if width == REFERENCE_WIDTH else self.thresholds.scaled(width / REFERENCE_WIDTH)
            )
        return self._scaled[width]

    def segment(self, observation: Observation) -> np.ndarray:
        """The ``(H, W)`` class map of the frame pair.

        Raises:
            ValueError: If the observation has no UV frame (the backend has no UV lights).
        """
        if observation.uv is None:
            raise ValueError(
                "uv perception needs a UV-light frame with every observation; this backend gave none "
                "(it needs UV lights and UV-painted bags)"
            )
        t = self._for_width(observation.rgb.shape[1])
        return labels_from_uv(observation.uv, bag_mask=bag_mask_from_rgb(observation.rgb, thresholds=t), thresholds=t)
