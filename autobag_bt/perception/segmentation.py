"""The segmentation the tree sees through: four pixel classes and a class map.

Classes follow the paper (Method, Self-Supervised Learning for Perception): background,
bag, rim, handles. A :class:`SegmentationModel` maps an observation to a class map;
:class:`~autobag_bt.perception.service.PerceptionService` wraps one for the tree.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from autobag_bt.robot.backend import Observation


class SegClass(enum.IntEnum):
    """Pixel classes of the segmentation."""

    BACKGROUND = 0
    BAG = 1
    RIM = 2
    HANDLE = 3


@dataclass(frozen=True)
class Segmentation:
    """A class map and the frame it came from.

    Attributes:
        labels: ``(H, W)`` uint8 of :class:`SegClass` values.
        index: :attr:`Observation.index` of the frame.

    """

    labels: np.ndarray
    index: int

    def mask(self, *classes: SegClass) -> np.ndarray:
        """Boolean mask of the given classes."""
        return np.isin(self.labels, [int(c) for c in classes])

    # Comparisons use plain ints: comparing an array with an IntEnum is ~10x slower.

    @property
    def bag(self) -> np.ndarray:
        """Every pixel of the bag: bag, rim and handle classes."""
        return self.labels != int(SegClass.BACKGROUND)

    @property
    def rim(self) -> np.ndarray:
        """Rim pixels."""
        return self.labels == int(SegClass.RIM)

    @property
    def handles(self) -> np.ndarray:
        """Handle pixels."""
        return self.labels == int(SegClass.HANDLE)


@runtime_checkable
class SegmentationModel(Protocol):
    """Anything that segments an observation.

    Attributes:
        needs_ground_truth: Whether it reads the frame's ground-truth labels (the
            simulator's oracle), so frames must be captured with them.
        needs_uv: Whether it reads the frame's UV-light frame (the UV labelling), so
            frames must be captured with it. Optional: a model without the attribute
            reads the regular frame only.
    """

    needs_ground_truth: bool

    def segment(self, observation: Observation) -> np.ndarray:
        """Return the ``(H, W)`` uint8 class map of the frame."""
        ...
