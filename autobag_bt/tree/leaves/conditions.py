"""Condition leaves of the AutoBag flowchart (Method, AutoBag Algorithm; Fig. 4).

Every check of the current frame fails on an implausible segmentation (one that cannot
show a bag, :attr:`~autobag_bt.perception.metrics.BagMetrics.plausible`), whatever it
asks, and its ``feedback_message`` gives the reason: a garbage frame is neither "small"
nor "open".

The opening checks (:class:`UpwardOpening`, :class:`OpeningReady`) measure the convex hull
of the rim by default; ``source: bag`` measures the hull of the whole bag instead, its area
over the bag's flat area (the AB-P ablation, ``trees/ablations/ab_p.yaml``). A threshold of
0 (``min_hull_area``) or ``.inf`` (``max_elongation``) drops that half of the test (AB-A_CH,
AB-E_CH); the other half and the need for a hull with area remain.
"""

from __future__ import annotations

from typing import ClassVar

from autobag_bt.params import PAPER
from autobag_bt.perception.grasping import bag_offset, visible_handles
from autobag_bt.perception.metrics import HULL_SOURCES, BagMetrics, compute_metrics
from autobag_bt.tree.leaves.base import Condition
from autobag_bt.tree.nodes import NodeKind, ParamInfo, register_node

_T = PAPER.thresholds

_RATIO = {"minimum": 0.0, "maximum": 10.0}


class _FrameCondition(Condition):
    """A check of the current frame that fails, saying why, when the frame is implausible."""

    def check(self) -> tuple[bool, str]:
        """Fail with the reason on an implausible frame, else :meth:`judge` its metrics."""
        m = self.ctx.metrics()
        if not m.plausible:
            return False, f"perception invalid: {m.reason}"
        return self.judge(m)

    def judge(self, m: BagMetrics) -> tuple[bool, str]:
        """Evaluate the condition on a plausible frame whose metrics are ``m``."""
        raise NotImplementedError


@register_node(NodeKind.CONDITION)
class BagAreaBelow(_FrameCondition):
    """Bag area ratio S below a threshold (Stage 1: shake to expand when S < S1).

    S is the bag's pixel area divided by its area laid flat. Fails on an implausible frame:
    a garbage segmentation does not say the bag is small.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "threshold": ParamInfo(float, default_value=_T.S1, description="S^(1).", **_RATIO),
    }

    def judge(self, m: BagMetrics) -> tuple[bool, str]:  # noqa: D102
        s, t = m.area_ratio, self.get_input("threshold")
        return s < t, f"S={s:.3f} {'<' if s < t else '>='} {t:.3f}"


def _source() -> ParamInfo:
    return ParamInfo(
        str,
        default_value=HULL_SOURCES[0],
        choices=HULL_SOURCES,
        description="Hull measured: the rim's (AutoBag), or the whole bag's, area over its flat area (AB-P).",
    )


def _thresholds(a: float, e: float, stage: int) -> dict[str, ParamInfo]:
    return {
        "min_hull_area": ParamInfo(
            float, default_value=a, description=f"A_CH^({stage}); 0: no area condition (AB-A_CH).", **_RATIO
        ),
        "max_elongation": ParamInfo(
            float, default_value=e, description=f"E_CH^({stage}); .inf: no elongation condition (AB-E_CH).", minimum=1.0
        ),
        "source": _source(),
    }


class _OpeningCheck(_FrameCondition):
    """A_CH >= min_hull_area and E_CH <= max_elongation (no opening seen: A_CH 0, E_CH inf, fails).

    With ``source: bag`` A_CH and E_CH are those of the whole bag's hull
    (:func:`~autobag_bt.perception.metrics.compute_metrics` with ``hull="bag"``), which needs no rim.
    """

    def judge(self, m: BagMetrics) -> tuple[bool, str]:
        source = self.get_input("source")
        if source != "rim":
            assert self.ctx.calibration is not None
            m = compute_metrics(self.ctx.segmentation(), self.ctx.calibration, self.ctx.params.plausibility, source)
        a_min, e_max = self.get_input("min_hull_area"), self.get_input("max_elongation")
        holds = m.opening(a_min, e_max)
        why = f"A_CH={m.hull_area_ratio:.3f} (>= {a_min}), E_CH={m.elongation:.2f} (<= {e_max})"
        if source != "rim":
            why = f"{why} of the {source} hull"
        return holds, why if m.valid else f"{why}: {m.reason}"


@register_node(NodeKind.CONDITION)
class UpwardOpening(_OpeningCheck):
    """An upward-oriented opening likely exists: A_CH >= A1 and E_CH <= E1 (end of Stage 1)."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = _thresholds(_T.A1, _T.E1, 1)


@register_node(NodeKind.CONDITION)
class OpeningReady(_OpeningCheck):
    """The opening is large and round enough to insert: A_CH >= A2 and E_CH <= E2 (end of Stage 2)."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = _thresholds(_T.A2, _T.E2, 2)


@register_node(NodeKind.CONDITION)
class HandlesVisible(_FrameCondition):
    """At least one handle is visible: a connected handle region of at least ``min_pixels``.

    The same rule as the grasp selection of Shake and Pin-Pull, so "visible" means "graspable".
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "min_pixels": ParamInfo(int, default_value=_T.handle_min_pixels, minimum=1, unit="px"),
    }

    def judge(self, m: BagMetrics) -> tuple[bool, str]:  # noqa: D102
        handles = visible_handles(self.ctx.segmentation(), self.get_input("min_pixels"))
        return bool(handles), f"{len(handles)} handle(s) of >= {self.get_input('min_pixels')} px"


@register_node(NodeKind.CONDITION)
class BagOffCentre(_FrameCondition):
    """The bag's centroid is farther than ``max_offset`` from the workspace centre (or no bag is seen)."""

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "max_offset": ParamInfo(float, default_value=_T.off_centre, minimum=0.0, maximum=1.0, unit="m"),
    }

    def judge(self, m: BagMetrics) -> tuple[bool, str]:  # noqa: D102
        off = bag_offset(self.ctx.segmentation(), self.ctx.camera)
        limit = self.get_input("max_offset")
        if off is None:
            return True, "no bag in view"
        return off > limit, f"bag centre {off * 100:.1f} cm from centre (limit {limit * 100:.1f} cm)"


@register_node(NodeKind.LEAF)
class GiveUp(Condition):
    """Record that the tree gave up (``context.flags.gave_up = reason``) and succeed, so the formal lift can follow.

    The run's status is then ``gave_up`` rather than ``success``, and the exit code 1.
    """

    INPUT_PORTS: ClassVar[dict[str, ParamInfo]] = {
        "reason": ParamInfo(str, default_value="bag not opened within the action budget", description="Why."),
    }

    def check(self) -> tuple[bool, str]:  # noqa: D102
        self.ctx.flags.gave_up = self.get_input("reason")
        return True, f"gave up: {self.get_input('reason')}"
