"""Segmentation quality: per-class IoU from a confusion matrix over a whole set of frames.

IoU of class ``c`` is ``TP / (TP + FP + FN)`` summed over every pixel of every frame
(not a mean of per-frame IoUs, which small classes in few frames would swing). A class
absent from both prediction and reference has no IoU (``None``). The headline number is
the mean of the rim and handle IoUs, the two classes the tree's decisions and grasps
depend on (the bag and background classes are easy and would hide them).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from autobag_bt.perception.dataset import Dataset, Entry
from autobag_bt.perception.segmentation import SegClass

CLASS_NAMES = tuple(c.name.lower() for c in SegClass)
HEADLINE = (SegClass.RIM, SegClass.HANDLE)
"""The classes whose mean IoU selects the best epoch and heads every report."""


def confusion(pred: np.ndarray, ref: np.ndarray, classes: int = len(SegClass)) -> np.ndarray:
    """``(classes, classes)`` pixel counts, row: reference class, column: predicted class."""
    idx = ref.astype(np.int64).ravel() * classes + pred.astype(np.int64).ravel()
    return np.bincount(idx, minlength=classes * classes).reshape(classes, classes)


@dataclass(frozen=True)
class IouReport:
    """Per-class IoU of a set of frames.

    Attributes:
        iou: IoU by class name (``None`` for a class in neither prediction nor reference).
        rim_handle_mean: Mean of the rim and handle IoUs (``None`` if either is).
        frames: Frames measured.
        confusion: The summed confusion matrix (row: reference, column: prediction).
    """

    iou: dict[str, float | None]
    rim_handle_mean: float | None
    frames: int
    confusion: np.ndarray

    @classmethod
    def from_confusion(cls, cm: np.ndarray, frames: int) -> IouReport:
        """IoUs of a summed confusion matrix."""
        tp = np.diag(cm).astype(float)
        union = cm.sum(axis=0) + cm.sum(axis=1) - tp
        iou = {name: (float(tp[i] / union[i]) if union[i] else None) for i, name in enumerate(CLASS_NAMES)}
        head = [iou[CLASS_NAMES[c]] for c in HEADLINE]
        mean = None if any(v is None for v in head) else float(np.mean(head))
        return cls(iou=iou, rim_handle_mean=mean, frames=frames, confusion=cm)

    @property
    def score(self) -> float:
        """:attr:`rim_handle_mean`, or ``-inf`` when undefined (for choosing the best epoch)."""
        return -math.inf if self.rim_handle_mean is None else self.rim_handle_mean

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form."""
        return {
            "iou": dict(self.iou),
            "rim_handle_mean": self.rim_handle_mean,
            "frames": self.frames,
            "confusion": self.confusion.tolist(),
        }

    def table(self, title: str) -> str:
        """A plain-text table: one row per class, then the rim + handle mean."""
        rows = [title, f"  {'class':<16} IoU"]
        rows += [f"  {name:<16} {_fmt(v)}" for name, v in self.iou.items()]
        rows.append(f"  {'rim+handle mean':<16} {_fmt(self.rim_handle_mean)}  ({self.frames} frames)")
        return "\n".join(rows)


def _fmt(v: float | None) -> str:
    return "  n/a" if v is None else f"{v:.3f}"


def iou_of(pairs: Iterable[tuple[np.ndarray, np.ndarray]]) -> IouReport:
    """The :class:`IouReport` of ``(prediction, reference)`` class maps."""
    cm = np.zeros((len(SegClass), len(SegClass)), np.int64)
    n = 0
    for pred, ref in pairs:
        cm += confusion(pred, ref)
        n += 1
    return IouReport.from_confusion(cm, n)


def evaluate_dataset(
    segment: Callable[[np.ndarray], np.ndarray], data: Dataset, entries: Sequence[Entry]
) -> dict[str, IouReport]:
    """IoU of ``segment`` (RGB frame to class map) over ``entries`` of ``data``.

    Returns:
        ``{"labels": ...}``, against the UV labels (the training target), and
        ``"truth"`` too, against the simulator's ground truth, when every entry has it.
    """
    cms = {"labels": np.zeros((len(SegClass),) * 2, np.int64), "truth": np.zeros((len(SegClass),) * 2, np.int64)}
    with_truth = bool(entries) and all("truth" in e.files for e in entries)
    for e in entries:
        s = data.load(e)
        pred = segment(s.rgb)
        cms["labels"] += confusion(pred, s.labels)
        if with_truth and s.truth is not None:
            cms["truth"] += confusion(pred, s.truth)
    out = {"labels": IouReport.from_confusion(cms["labels"], len(entries))}
    if with_truth:
        out["truth"] = IouReport.from_confusion(cms["truth"], len(entries))
    return out
