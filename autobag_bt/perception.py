"""Perception service: 4-class segmentation of an overhead frame, computed once per frame.

Classes follow the paper (Method, Self-Supervised Learning for Perception): background,
bag, rim, handles. A :class:`SegmentationModel` maps an RGB image to a class map; the
:class:`PerceptionService` wraps one and caches its answer per
:attr:`~autobag_bt.backend.Observation.index`, so every leaf that ticks on the same
frame shares one inference.

Models are found by name in :data:`MODELS`. ``oracle`` returns the simulator's ground
truth and must be asked for explicitly: it measures the controller apart from perception.
The learned U-Net registers itself here when its package is installed.
"""

from __future__ import annotations

import difflib
import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from autobag_bt.backend import Observation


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
    """Anything that segments an observation."""

    def segment(self, observation: Observation) -> np.ndarray:
        """Return the ``(H, W)`` uint8 class map of the frame."""
        ...


class OraclePerception:
    """Ground truth from the simulator (``Observation.labels``); for controller studies only."""

    name = "oracle"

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


class PerceptionService:
    """Segments each frame once and shares the result.

    Args:
        model: The segmentation model.

    """

    def __init__(self, model: SegmentationModel) -> None:
        self.model = model
        self.needs_ground_truth = isinstance(model, OraclePerception)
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


MODELS: dict[str, Callable[..., SegmentationModel]] = {"oracle": OraclePerception}
"""Perception models by name. Packages add theirs with :func:`register_model`."""


def register_model(name: str, factory: Callable[..., SegmentationModel]) -> None:
    """Make a model available to ``--perception NAME``."""
    MODELS[name] = factory


def load_model(name: str, **options: object) -> SegmentationModel:
    """Create a perception model by name.

    Raises:
        LookupError: If unknown; the message lists the known names.

    """
    if name not in MODELS:
        close = difflib.get_close_matches(name, MODELS, n=1)
        hint = f" Did you mean '{close[0]}'?" if close else ""
        raise LookupError(f"No perception model named '{name}'.{hint} Known: {', '.join(sorted(MODELS))}.")
    return MODELS[name](**options)
