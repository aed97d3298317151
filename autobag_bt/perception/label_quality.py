"""How well one class map matches another over a whole set: confusion matrix, per-class IoU.

Used to measure the UV labels against the simulator's ground truth (the issue's
target: >= 0.90 IoU per class) and a trained model against its labels. Scores are
taken over the pooled pixels of the set (the confusion matrix summed over images), not
as a mean of per-image scores, so a frame where a class is a few pixels wide does not
weigh as much as one where it fills the view.

Rows of the matrix are the truth, columns the prediction. A class absent from both
truth and prediction has no score (``nan`` in arrays, ``None`` in dictionaries).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from autobag_bt.perception.segmentation import SegClass

UV_LABEL_TARGET_IOU = 0.90
"""The issue's target for the UV labels against ground truth: IoU per class."""


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    out = np.full(num.shape, np.nan)
    np.divide(num, den, out=out, where=den > 0)
    return out


def _jsonable(values: np.ndarray, names: Sequence[str]) -> dict[str, float | None]:
    return {n: (None if np.isnan(v) else round(float(v), 6)) for n, v in zip(names, values, strict=True)}


class ConfusionMatrix:
    """Pixel confusion matrix of class maps, accumulated image by image.

    Args:
        n_classes: Number of classes; class maps hold values ``0 .. n_classes - 1``.
        names: Name of each class (default ``"0"``, ``"1"``, ...), used by :meth:`to_dict`.

    Raises:
        ValueError: If ``n_classes < 1`` or the names do not match it.

    """

    def __init__(self, n_classes: int, names: Sequence[str] | None = None) -> None:
        if n_classes < 1:
            raise ValueError(f"n_classes must be >= 1, got {n_classes}")
        self.n_classes = int(n_classes)
        self.names = tuple(str(i) for i in range(n_classes)) if names is None else tuple(names)
        if len(self.names) != self.n_classes:
            raise ValueError(f"{len(self.names)} names for {n_classes} classes")
        self.matrix = np.zeros((n_classes, n_classes), dtype=np.int64)
        self.images = 0

    def add(self, pred: np.ndarray, truth: np.ndarray, mask: np.ndarray | None = None) -> None:
        """Count one image's pixels.

        Args:
            pred: ``(H, W)`` integer class map (labels or a model's prediction).
            truth: ``(H, W)`` integer class map of the same shape.
            mask: Optional ``(H, W)`` boolean map of the pixels to count.

        Raises:
            ValueError: If the shapes differ or a value is outside ``0 .. n_classes - 1``.

        """
        pred, truth = np.asarray(pred), np.asarray(truth)
        if pred.shape != truth.shape:
            raise ValueError(f"prediction shape {pred.shape} differs from truth shape {truth.shape}")
        if mask is not None:
            mask = np.asarray(mask, dtype=bool)
            if mask.shape != truth.shape:
                raise ValueError(f"mask shape {mask.shape} differs from truth shape {truth.shape}")
            pred, truth = pred[mask], truth[mask]
        p, t = pred.ravel().astype(np.int64), truth.ravel().astype(np.int64)
        for name, a in (("prediction", p), ("truth", t)):
            if a.size and (a.min() < 0 or a.max() >= self.n_classes):
                raise ValueError(
                    f"{name} holds class {int(a.min() if a.min() < 0 else a.max())}; valid: 0-{self.n_classes - 1}"
                )
        self.matrix += np.bincount(t * self.n_classes + p, minlength=self.n_classes**2).reshape(
            self.n_classes, self.n_classes
        )
        self.images += 1

    def merge(self, other: ConfusionMatrix) -> ConfusionMatrix:
        """Add another matrix's counts to this one (e.g. from a worker process); returns ``self``."""
        if other.n_classes != self.n_classes:
            raise ValueError(f"cannot merge {other.n_classes} classes into {self.n_classes}")
        self.matrix += other.matrix
        self.images += other.images
        return self

    @property
    def true_positives(self) -> np.ndarray:
        """Pixels of each class labelled as that class."""
        return np.diag(self.matrix)

    def iou(self) -> np.ndarray:
        """Intersection over union of each class, ``TP / (TP + FP + FN)``; ``nan`` where the class never occurs."""
        tp = self.true_positives
        return _ratio(tp, self.matrix.sum(0) + self.matrix.sum(1) - tp)

    def precision(self) -> np.ndarray:
        """Of the pixels predicted as each class, the fraction that is that class."""
        return _ratio(self.true_positives, self.matrix.sum(0))

    def recall(self) -> np.ndarray:
        """Of the pixels of each class, the fraction predicted as that class."""
        return _ratio(self.true_positives, self.matrix.sum(1))

    def mean_iou(self, classes: Sequence[int] | None = None) -> float:
        """Mean IoU over ``classes`` (default all) that occur; ``nan`` if none does."""
        iou = self.iou()
        sel = iou if classes is None else iou[list(classes)]
        sel = sel[~np.isnan(sel)]
        return float(sel.mean()) if sel.size else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly summary: per-class IoU, precision, recall and pixel counts, and the matrix."""
        return {
            "images": self.images,
            "pixels": int(self.matrix.sum()),
            "iou": _jsonable(self.iou(), self.names),
            "precision": _jsonable(self.precision(), self.names),
            "recall": _jsonable(self.recall(), self.names),
            "truth_pixels": {n: int(v) for n, v in zip(self.names, self.matrix.sum(1), strict=True)},
            "confusion": self.matrix.tolist(),
        }


SEG_CLASS_NAMES = tuple(c.name.lower() for c in SegClass)
"""Names of the :class:`SegClass` values in order: background, bag, rim, handle."""


class LabelQuality:
    """Quality of label maps against ground truth over a data set, overall and per group (e.g. bag).

    Args:
        target: The least IoU each class should reach (default :data:`UV_LABEL_TARGET_IOU`).

    """

    def __init__(self, target: float = UV_LABEL_TARGET_IOU) -> None:
        self.target = float(target)
        self.overall = ConfusionMatrix(len(SegClass), SEG_CLASS_NAMES)
        self.groups: dict[str, ConfusionMatrix] = {}

    def add(self, labels: np.ndarray, truth: np.ndarray, group: str | None = None) -> None:
        """Count one sample: its labels and the ground truth (:class:`SegClass` maps), optionally under a group."""
        self.overall.add(labels, truth)
        if group is not None:
            self.groups.setdefault(str(group), ConfusionMatrix(len(SegClass), SEG_CLASS_NAMES)).add(labels, truth)

    def report(self) -> dict[str, Any]:
        """The overall scores, each group's, the target and whether every class that occurs meets it."""
        iou = self.overall.iou()
        present = iou[~np.isnan(iou)]
        return {
            **self.overall.to_dict(),
            "target_iou": self.target,
            "meets_target": bool(present.size and (present >= self.target).all()),
            "groups": {g: cm.to_dict() for g, cm in sorted(self.groups.items())},
        }
