"""The tree's opening questions asked of a predicted class map and of a reference map.

IoU counts pixels; the tree only ever asks two questions of a frame, both on the rim's
convex hull (:meth:`~autobag_bt.perception.metrics.BagMetrics.opening`):

* *is there an upward opening* (the ``UpwardOpening`` condition): A_CH >= A1 and E_CH <= E1;
* *is the opening ready* (``OpeningReady``): A_CH >= A2 and E_CH <= E2.

:class:`DecisionTally` counts, over frames, how often a model's map answers them as the
reference does, and how it errs: a *false yes* (the model sees an opening the reference
does not, so the tree moves on too early) or a *false no* (the tree keeps working an
opening that is there). Training can select its epoch by :attr:`DecisionTally.score`, a
balanced agreement (``autobag-bt train --select decisions``), and
``benchmarks/perception_decisions.py`` prints the tally of a model on a dataset.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from autobag_bt.params import PAPER, Thresholds
from autobag_bt.perception.metrics import BagMetrics, compute_metrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.robot.backend import BagCalibration

UPWARD = "upward_opening"
READY = "opening_ready"
QUESTIONS = (UPWARD, READY)
"""The tree's two opening questions, by name."""

DESCRIPTIONS = {UPWARD: "upward opening (A_CH >= A1, E_CH <= E1)", READY: "opening ready (A_CH >= A2, E_CH <= E2)"}


def bounds(thresholds: Thresholds = PAPER.thresholds) -> dict[str, tuple[float, float]]:
    """Each question's ``(least A_CH, largest E_CH)`` under ``thresholds``."""
    return {UPWARD: (thresholds.A1, thresholds.E1), READY: (thresholds.A2, thresholds.E2)}


def answers(metrics: BagMetrics, thresholds: Thresholds = PAPER.thresholds) -> dict[str, bool]:
    """The tree's answer to each question on one frame's metrics."""
    return {q: metrics.opening(a, e) for q, (a, e) in bounds(thresholds).items()}


@dataclass
class _Counts:
    frames: int = 0
    reference_yes: int = 0
    agree: int = 0
    false_yes: int = 0
    false_no: int = 0

    def to_dict(self) -> dict[str, Any]:
        hit = self.reference_yes - self.false_no
        return {
            "frames": self.frames,
            "reference_yes": self.reference_yes,
            "agree": self.agree / self.frames if self.frames else None,
            "false_yes": self.false_yes,
            "false_no": self.false_no,
            "recall_of_yes": hit / self.reference_yes if self.reference_yes else None,
        }


@dataclass
class DecisionTally:
    """How a model's maps answer the tree's questions against reference maps, over frames.

    Args:
        thresholds: The tree's thresholds (the paper's by default).
    """

    thresholds: Thresholds = PAPER.thresholds
    counts: dict[str, _Counts] = field(default_factory=lambda: {q: _Counts() for q in QUESTIONS})

    def add(
        self, predicted: np.ndarray, reference: np.ndarray, calibration: BagCalibration
    ) -> tuple[BagMetrics, BagMetrics]:
        """Count one frame: ``(H, W)`` class maps of the model and of the reference, and the bag's normalisers.

        Returns:
            The metrics of the model's map and of the reference's.
        """
        mine_m = compute_metrics(Segmentation(predicted, 0), calibration)
        ref_m = compute_metrics(Segmentation(reference, 0), calibration)
        mine, ref = answers(mine_m, self.thresholds), answers(ref_m, self.thresholds)
        for q in QUESTIONS:
            c = self.counts[q]
            c.frames += 1
            c.reference_yes += ref[q]
            c.agree += mine[q] == ref[q]
            c.false_yes += mine[q] and not ref[q]
            c.false_no += ref[q] and not mine[q]
        return mine_m, ref_m

    @property
    def frames(self) -> int:
        """Frames counted."""
        return self.counts[UPWARD].frames

    @property
    def agreement(self) -> float:
        """The share of frame-questions answered as the reference answers them (both questions, every frame)."""
        total = sum(c.frames for c in self.counts.values())
        return sum(c.agree for c in self.counts.values()) / total if total else 0.0

    @property
    def score(self) -> float:
        """Balanced agreement over both questions' frames (0.5 for a model that always says no).

        The mean of the share of the reference's yes answered yes and the share of its no
        answered no. Plain agreement rewards silence: the reference says no on most frames, and a model that never
        sees an opening agrees on most of them while the tree, trusting it, would never leave Stage 1.
        A side with no frames counts as all answered right; no frames at all score 0.
        """
        if not self.frames:
            return 0.0
        yes = sum(c.reference_yes for c in self.counts.values())
        no = sum(c.frames - c.reference_yes for c in self.counts.values())
        false_no = sum(c.false_no for c in self.counts.values())
        false_yes = sum(c.false_yes for c in self.counts.values())
        hit = (yes - false_no) / yes if yes else 1.0
        reject = (no - false_yes) / no if no else 1.0
        return 0.5 * (hit + reject)

    def to_dict(self) -> dict[str, Any]:
        """Per question: frames, reference yes, agreement, false yes, false no, recall of the reference's yes."""
        return {q: c.to_dict() for q, c in self.counts.items()}
