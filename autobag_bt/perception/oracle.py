"""The oracle: the simulator's ground-truth segmentation, for measuring the controller apart from perception."""

from __future__ import annotations

import numpy as np

from autobag_bt.robot.backend import Observation


class OraclePerception:
    """Ground truth from the simulator (``Observation.labels``); for controller studies only."""

    name = "oracle"
    needs_ground_truth = True
    needs_uv = False

    def segment(self, observation: Observation) -> np.ndarray:
        """Return the backend's ground-truth labels.

        Raises:
            ValueError: If the backend gives no ground truth (real robots do not).

        """
        if observation.labels is None:
            raise ValueError(
                "oracle perception needs ground-truth labels, which only the simulator gives; "
                "a real robot needs a learned segmentation model"
            )
        return observation.labels
