"""Which of the paper's tiers a simulated bag state belongs to (Experiments, Protocol).

The paper sorts initial states into three tiers by eye:

* Tier 1: upward-facing, rim recognisable, small opening (needs enlarging).
* Tier 2: expanded, slightly wrinkled, lying sideways (needs reorienting, then opening).
* Tier 3: anything more complex, e.g. compressed with no visible handles.

A state that is upright with its rim in view and already ready for insertion by the
controller's own test (A_CH at least A2 and E_CH at most E2) is in no tier (``tier`` 0,
"already open"): a reset asked for any tier adjusts again rather than start a tier-3
trial with a bag that is ready for insertion. An upright opening that is large by A_CH
but elongated (a slit) still needs Stage 2 and is tier 1.

:func:`classify` makes that judgement from the simulator's ground truth: the opening's
outward normal (rim polygon, :func:`sim.physics.geometry.opening`), how much rim the overhead
camera sees, and A_CH, E_CH and S measured on the ground-truth labels exactly as the controller
measures them (:func:`autobag_bt.perception.metrics.compute_metrics`), so that a state the controller
would already call ready is never filed as tier 1. The
thresholds are in :class:`TierCriteria`; :func:`sim.episode.initial.initial_state` recipes are
checked against them after every reset, so a trial asked for tier 2 really starts in one.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from autobag_bt.params import PAPER
from autobag_bt.perception.metrics import compute_metrics
from autobag_bt.perception.segmentation import SegClass, Segmentation
from autobag_bt.robot.backend import BagCalibration

_FRAME = (160, 120)
"""The frame size :attr:`TierCriteria.min_rim_pixels` is given at."""


@dataclass(frozen=True)
class TierCriteria:
    """Thresholds of the tier classifier.

    Attributes:
        upward_deg: The opening faces up if its normal is within this angle of +z.
        sideways_deg: It faces sideways if its normal is within this angle of horizontal.
        min_rim_pixels: Rim pixels the camera must see for the rim to be recognisable, at
            a 160 x 120 frame; other frame sizes scale it by their area.
        max_tier1_hull: Tier 1's opening is small: A_CH below A2 (it needs Stage 2),
            or elongated (below).
        max_ready_elongation: An upright opening with A_CH past A2 is ready (no tier)
            only if E_CH is at most this, E2; more elongated, it needs Stage 2: tier 1.
        min_tier2_area: Tier 2 is expanded: S at least S1 (Stage 1 would not shake it).
    """

    upward_deg: float = 40.0
    sideways_deg: float = 35.0
    min_rim_pixels: int = 30
    max_tier1_hull: float = PAPER.thresholds.A2
    max_ready_elongation: float = PAPER.thresholds.E2
    min_tier2_area: float = PAPER.thresholds.S1


@dataclass(frozen=True)
class TierReport:
    """A classified state.

    Attributes:
        tier: 1, 2 or 3; 0 for a bag in no tier (already open, or off the table).
        tilt_deg: Angle of the opening normal from +z (0 up, 90 sideways, 180 down).
        rim_pixels: Rim pixels in the overhead labels.
        handle_pixels: Handle pixels in the overhead labels.
        hull_area_ratio: A_CH of the ground-truth labels (rim hull over the calibration's).
        elongation: E_CH of the ground-truth labels.
        area_ratio: S of the ground-truth labels (bag area over the laid-flat area).
        reason: Why this tier.
    """

    tier: int
    tilt_deg: float
    rim_pixels: int
    handle_pixels: int
    hull_area_ratio: float
    area_ratio: float
    reason: str
    elongation: float = math.inf

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form for result.json."""
        return asdict(self)


def classify(
    state: dict[str, Any],
    labels: np.ndarray,
    calibration: BagCalibration,
    criteria: TierCriteria | None = None,
) -> TierReport:
    """Classify a bag state into a tier.

    Args:
        state: :meth:`sim.backend.MujocoBackend.bag_state` (its opening normal is used).
        labels: Ground-truth overhead labels of the same moment.
        calibration: The bag's normalisers.
        criteria: Thresholds (defaults: :class:`TierCriteria`).

    Returns:
        The tier and the measurements behind it.
    """
    c = criteria or TierCriteria()
    if not state.get("on_table", True):
        # A recipe can throw the bag off the table (a tier-3 drop can): no trial starts so.
        return TierReport(0, 0.0, 0, 0, 0.0, 0.0, reason="off the table")
    normal = np.asarray(state["opening_normal"], dtype=float)
    nz = float(normal[2]) if np.linalg.norm(normal) > 0 else 0.0
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, nz))))
    rim = int((labels == int(SegClass.RIM)).sum())
    min_rim = c.min_rim_pixels * labels.size / (_FRAME[0] * _FRAME[1])
    handles = int((labels == int(SegClass.HANDLE)).sum())
    m = compute_metrics(Segmentation(labels=labels, index=0), calibration)
    a_ch, e_ch, s = float(m.hull_area_ratio), float(m.elongation), float(m.area_ratio)
    measured = {
        "tilt_deg": tilt,
        "rim_pixels": rim,
        "handle_pixels": handles,
        "hull_area_ratio": a_ch,
        "area_ratio": s,
        "elongation": e_ch,
    }
    if tilt <= c.upward_deg and rim >= min_rim:
        up = f"opening up ({tilt:.0f} deg)"
        if a_ch < c.max_tier1_hull:
            return TierReport(1, reason=f"{up}, {rim} rim px, A_CH {a_ch:.2f} small", **measured)
        if e_ch > c.max_ready_elongation:  # large by its hull but a slit: Stage 2 has to round it
            why = f"{up}, {rim} rim px, A_CH {a_ch:.2f} but E_CH {e_ch:.2f} elongated"
            return TierReport(1, reason=why, **measured)
        # Ready by the controller's test: open already, simpler than tier 1, not the "more
        # complex" tier 3 (a crumpled bag that springs back upright).
        return TierReport(0, reason=f"already open: {up}, A_CH {a_ch:.2f}, E_CH {e_ch:.2f}", **measured)
    if abs(tilt - 90.0) <= c.sideways_deg and s >= c.min_tier2_area:
        return TierReport(2, reason=f"lying sideways ({tilt:.0f} deg), expanded (S {s:.2f})", **measured)
    why = []
    if tilt > c.upward_deg and abs(tilt - 90.0) > c.sideways_deg:
        why.append(f"opening at {tilt:.0f} deg")
    if s < c.min_tier2_area:
        why.append(f"compressed (S {s:.2f})")
    if rim < min_rim:
        why.append(f"rim hardly visible ({rim} px)")
    if handles == 0:
        why.append("no visible handles")
    return TierReport(3, reason=", ".join(why) or "not tier 1 or 2", **measured)
