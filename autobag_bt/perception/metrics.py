"""Bag opening metrics: S, A_CH and E_CH from one segmentation (Method, Bag Opening Metrics).

The paper measures the opening on the convex hull ``CH`` of the pixels the perception
model labels as rim:

* :math:`S`, the bag's pixel area over its area laid flat (Stage 1's test);
* :math:`A_{CH}`, the area of ``CH`` over the largest hull measured on a bag opened by
  hand (:class:`~autobag_bt.robot.backend.BagCalibration`);
* :math:`E_{CH}`, the ratio of the PCA major and minor axes of ``CH``.

PCA of the hull is taken over the *filled* hull region, computed exactly from the hull
polygon's second moments (``cv2.moments`` on the polygon): for an elliptical opening with
semi-axes ``a >= b`` this gives ``E_CH = a / b``, and it is the ellipse with these axes
that the paper overlays in Fig. 6. ``docs/metrics.md`` gives the reasons and the rules for
degenerate input. In short: no bag gives ``S = 0``; a rim whose hull has no area (no rim,
one pixel, two pixels, pixels on a line) gives ``A_CH = 0`` and ``E_CH = inf`` ("not
round", so every ``E_CH < E`` test fails) and ``valid = False``. No field is ever NaN.

A class map that cannot show one bag seen from above (an all-rim map, noise, a
one-pixel bag, a rim away from the bag) is *implausible*: its measures lie outside the
physical range of :class:`~autobag_bt.params.Plausibility`, and it gets
``plausible = False``, ``valid = False`` and a ``reason`` naming each limit it breaks.
The numbers are still computed, so a log shows what was seen.

The AB-P ablation (Experiments, Baselines and Ablations) measures the bag instead of the
rim: ``compute_metrics(..., hull="bag")`` fits the same convex hull, PCA and elongation to
*every* bag pixel and normalises the hull's area by the bag's flat area (S's normaliser),
so ``hull_area_ratio``, ``elongation`` and the opening geometry then describe the bag's
hull, AB-P's stand-in for the opening; a frame without rim is then still valid. The
rim-hull default is unchanged, and plausibility is judged on the frame alone, the same for
both.

All points are image pixels ``(u, v)`` = (column, row); directions are unit vectors in
that frame (``v`` points down the image).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any, Literal, NamedTuple

import cv2
import numpy as np

from autobag_bt.params import PAPER, Plausibility
from autobag_bt.perception.segmentation import SegClass, Segmentation
from autobag_bt.primitives import Pixel
from autobag_bt.robot.backend import BagCalibration

Direction = tuple[float, float]
"""A unit vector ``(du, dv)`` in the image frame."""

HullSource = Literal["rim", "bag"]
"""Which pixels the opening's convex hull is fitted to: the rim's (AutoBag) or every bag pixel (AB-P)."""

HULL_SOURCES: tuple[HullSource, ...] = ("rim", "bag")
"""The values of :data:`HullSource`, the default first."""


@dataclass(frozen=True, eq=False)
class BagMetrics:
    """The opening metrics of one frame, and the geometry they come from.

    Attributes:
        area_ratio: :math:`S`, bag pixels (bag, rim and handle classes) over
            ``max_area_px``. 0 when no bag is visible; may exceed 1 if the calibration
            underestimates the flat bag (beyond ``Plausibility.max_area_ratio`` the
            frame is implausible).
        hull_area_ratio: :math:`A_{CH}`, area (px^2) of the rim's convex hull over
            ``max_rim_hull_px``. 0 when the hull has no area; beyond
            ``Plausibility.max_hull_area_ratio`` the frame is implausible. With
            :attr:`hull_source` ``"bag"`` (AB-P), the bag's hull area over ``max_area_px``.
            This and the fields down to :attr:`minor_axis_length`, except the pixel counts
            and centroids, describe the hull of :attr:`hull_source`.
        elongation: :math:`E_{CH}`, ratio of the PCA major and minor axes of the filled
            rim hull, :math:`\\sqrt{\\lambda_1 / \\lambda_2}` for the eigenvalues
            :math:`\\lambda_1 \\ge \\lambda_2` of its second-moment matrix; at least 1.
            ``math.inf`` when the hull has no area.
        bag_pixels: Number of bag, rim and handle pixels.
        rim_pixels: Number of rim pixels.
        handle_pixels: Number of handle pixels.
        hull_area_px: Area of the rim hull in px^2 (``cv2.contourArea``).
        rim_hull: ``(N, 2)`` float hull vertices (``cv2.convexHull`` order), read-only;
            ``None`` without rim. With fewer than 3 non-collinear rim pixels it holds
            the 1 or 2 extreme points and :attr:`hull_area_px` is 0. With
            :attr:`hull_source` ``"bag"``, the bag's hull (``None`` without bag).
        opening_centre: Centroid of the filled hull, the centre of the opening
            (Dilate, insertion); ``None`` when the hull has no area.
        rim_centroid: Mean of the rim pixels; ``None`` without rim.
        bag_centroid: Mean of the bag pixels; ``None`` without bag. It may lie off the
            bag (a C-shaped bag); :func:`autobag_bt.perception.grasping.bag_centre` gives one on it.
        major_axis: Unit direction of the hull's PCA major axis, with ``du > 0`` (or
            ``dv > 0`` when vertical); ``None`` when the hull has no area.
        minor_axis: Unit direction of the minor axis, perpendicular to the major one,
            same sign rule; ``None`` when the hull has no area.
        major_axis_length: Full major axis length (px) of the ellipse with the hull's
            second moments, :math:`4 \\sqrt{\\lambda_1}`; 0 when the hull has no area.
        minor_axis_length: Same for the minor axis, :math:`4 \\sqrt{\\lambda_2}`.
        plausible: Whether the class map can show one bag seen from above: no bag at
            all, or a bag whose S, A_CH and rim lie within
            :class:`~autobag_bt.params.Plausibility`. When false the frame is a
            perception failure: :attr:`area_ratio` is no measure of the bag either (the
            tree's conditions fail on it).
        valid: Whether the frame is :attr:`plausible` and both a bag and a rim hull
            with area were seen, i.e. whether :attr:`hull_area_ratio`,
            :attr:`elongation` and the opening geometry describe an opening.
        reason: Why not :attr:`valid` (``""`` when valid); for an implausible frame,
            ``"implausible segmentation: "`` and every limit it breaks.
        hull_source: The pixels the hull was fitted to: ``"rim"`` (A_CH and E_CH as the
            paper defines them) or ``"bag"`` (AB-P: every bag pixel; then :attr:`valid`
            needs no rim, only a bag hull with area).

    """

    area_ratio: float
    hull_area_ratio: float
    elongation: float
    bag_pixels: int
    rim_pixels: int
    handle_pixels: int
    hull_area_px: float
    rim_hull: np.ndarray | None
    opening_centre: Pixel | None
    rim_centroid: Pixel | None
    bag_centroid: Pixel | None
    major_axis: Direction | None
    minor_axis: Direction | None
    major_axis_length: float
    minor_axis_length: float
    plausible: bool
    valid: bool
    reason: str
    hull_source: HullSource = "rim"

    def __post_init__(self) -> None:
        bad = [f.name for f in fields(self) if _has_nan(getattr(self, f.name))]
        if bad:
            raise ValueError(f"BagMetrics would carry NaN in {', '.join(bad)}; this is a bug in compute_metrics")

    def opening(self, min_hull_area: float, max_elongation: float) -> bool:
        """Whether the frame shows an opening this large and round.

        Valid, A_CH >= ``min_hull_area`` and E_CH <= ``max_elongation``: the rule of the
        tree's opening conditions (upward opening: A1, E1; ready: A2, E2).
        """
        return bool(self.valid and self.hull_area_ratio >= min_hull_area and self.elongation <= max_elongation)

    def to_dict(self) -> dict[str, Any]:
        """JSON-friendly form for run logs (``inf`` stays a float: ``json`` writes ``Infinity``)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = v.tolist() if isinstance(v, np.ndarray) else (list(v) if isinstance(v, tuple) else v)
        return out


def _has_nan(v: object) -> bool:
    if isinstance(v, float):
        return math.isnan(v)
    if isinstance(v, tuple):
        return any(_has_nan(x) for x in v)
    if isinstance(v, np.ndarray):
        return bool(np.isnan(v).any())
    return False


def _centroid(m: dict[str, float]) -> Pixel:
    return (m["m10"] / m["m00"], m["m01"] / m["m00"])


def _canonical(d: np.ndarray) -> Direction:
    """Unit vector with the sign fixed so that du > 0, or dv > 0 when du is 0."""
    d = d / np.linalg.norm(d)
    if d[0] < -1e-12 or (abs(d[0]) <= 1e-12 and d[1] < 0):
        d = -d
    return (float(d[0]) + 0.0, float(d[1]) + 0.0)


def rim_on_bag_fraction(seg: Segmentation) -> float:
    """Fraction of rim pixels in 8-connected rim regions that touch a bag or handle pixel.

    A region "touches" when one of its pixels has a bag- or handle-class pixel among its
    8 neighbours. A rim seen from above is the bag's edge and borders the bag's walls or
    inside; rim pixels in no such region are no rim of this bag.

    Args:
        seg: The frame's segmentation.

    Returns:
        The fraction in ``[0, 1]``; 1 when there is no rim pixel (nothing to judge).

    """
    rim = seg.rim
    n_rim = int(np.count_nonzero(rim))
    if not n_rim:
        return 1.0
    labels = seg.labels
    body = ((labels == int(SegClass.BAG)) | (labels == int(SegClass.HANDLE))).view(np.uint8)
    beside = rim & (cv2.dilate(body, np.ones((3, 3), np.uint8)) > 0)
    if np.count_nonzero(beside) == n_rim:  # every rim pixel borders the bag: no regions to trace
        return 1.0
    u, v, w, h = cv2.boundingRect(rim.view(np.uint8))  # trace regions in the rim's box only
    rim, beside = rim[v : v + h, u : u + w], beside[v : v + h, u : u + w]
    n, regions = cv2.connectedComponents(rim.view(np.uint8), connectivity=8)
    touching = np.zeros(n, bool)
    touching[regions[beside]] = True
    touching[0] = False
    return int(np.count_nonzero(touching[regions[rim]])) / n_rim


def _implausibility(
    seg: Segmentation,
    bag_pixels: int,
    area_ratio: float,
    hull_area_ratio: float,
    limits: Plausibility,
    *,
    rim: bool = True,
) -> str:
    """Each physical limit a segmented bag breaks, with the measured value, ``"; "``-joined; ``""`` if none.

    ``rim``: judge the rim too (whether it lies on the bag); off for metrics of the bag's
    own hull, which do not read the rim (AB-P, which does without rim perception).
    """
    if not bag_pixels:  # no bag in view: nothing to judge
        return ""
    broken = []
    if area_ratio < limits.min_area_ratio:
        broken.append(f"bag too small: {bag_pixels} px, S {area_ratio:.3g} below the minimum {limits.min_area_ratio:g}")
    if area_ratio > limits.max_area_ratio:
        broken.append(f"S {area_ratio:.2f} above the maximum {limits.max_area_ratio:g}")
    if hull_area_ratio > limits.max_hull_area_ratio:
        broken.append(f"A_CH {hull_area_ratio:.2f} above the maximum {limits.max_hull_area_ratio:g}")
    on_bag = rim_on_bag_fraction(seg) if rim else 1.0
    if on_bag < limits.min_rim_on_bag:
        broken.append(
            f"rim off the bag: {on_bag:.0%} of rim px in regions touching bag or handle px "
            f"(minimum {limits.min_rim_on_bag:.0%})"
        )
    return "; ".join(broken)


class _Hull(NamedTuple):
    """The convex hull of a set of pixels and the PCA of the filled hull (no hull: area 0, E inf)."""

    vertices: np.ndarray | None
    area: float
    centre: Pixel | None
    major: Direction | None
    minor: Direction | None
    major_len: float
    minor_len: float
    elongation: float


_NO_HULL = _Hull(None, 0.0, None, None, None, 0.0, 0.0, math.inf)


def _fit_hull(pts: np.ndarray) -> _Hull:
    """Fit the convex hull to ``(N, 2)`` pixel points (``N >= 1``) and take the PCA of its filled region."""
    hull = cv2.convexHull(pts)
    area = float(cv2.contourArea(hull))
    vertices = hull.reshape(-1, 2).astype(np.float64)
    vertices.flags.writeable = False
    if area <= 0.0:
        return _NO_HULL._replace(vertices=vertices)
    m = cv2.moments(hull)
    cov = np.array([[m["mu20"], m["mu11"]], [m["mu11"], m["mu02"]]]) / m["m00"]
    evals, evecs = np.linalg.eigh(cov)  # ascending
    lam_minor, lam_major = max(float(evals[0]), 0.0), float(evals[1])
    return _Hull(
        vertices=vertices,
        area=area,
        centre=_centroid(m),
        major=_canonical(evecs[:, 1]),
        minor=_canonical(evecs[:, 0]),
        major_len=4.0 * math.sqrt(lam_major),
        minor_len=4.0 * math.sqrt(lam_minor),
        elongation=math.sqrt(lam_major / lam_minor) if lam_minor > 0.0 else math.inf,
    )


def compute_metrics(
    seg: Segmentation,
    calibration: BagCalibration,
    limits: Plausibility = PAPER.plausibility,
    hull: HullSource = "rim",
) -> BagMetrics:
    """Compute S, A_CH and E_CH for one segmentation, and whether it is plausible.

    Args:
        seg: The frame's segmentation.
        calibration: The bag's normalisers (flat area, largest hand-opened rim hull).
        limits: The physical range of a bag's measures; a frame outside it is implausible.
        hull: What the hull measures are fitted to: ``"rim"``, the rim pixels, area over
            ``max_rim_hull_px`` (the paper's A_CH and E_CH); ``"bag"``, every bag pixel,
            area over ``max_area_px`` (the AB-P ablation). Plausibility is the same for both.

    Returns:
        The metrics; see :class:`BagMetrics` for the degenerate-input rules.

    Raises:
        ValueError: If ``hull`` is neither ``"rim"`` nor ``"bag"``.

    """
    if hull not in HULL_SOURCES:
        raise ValueError(f"hull must be one of {HULL_SOURCES}, got {hull!r}")
    labels = seg.labels
    rim_mask = seg.rim.view(np.uint8)
    bag_pixels = int(np.count_nonzero(labels))
    rim_pixels = int(np.count_nonzero(rim_mask))
    handle_pixels = int(np.count_nonzero(seg.handles))

    bag_centroid = None
    if bag_pixels:
        bag_centroid = _centroid(cv2.moments(seg.bag.view(np.uint8)))  # a 0/1 image: these are pixel moments

    rim_centroid = None
    rim = _NO_HULL
    if rim_pixels:
        pts = cv2.findNonZero(rim_mask).reshape(-1, 2)
        cu, cv = pts.mean(axis=0)
        rim_centroid = (float(cu), float(cv))
        rim = _fit_hull(pts)

    area_ratio = bag_pixels / calibration.max_area_px
    rim_hull_area_ratio = rim.area / calibration.max_rim_hull_px

    if hull == "bag":
        fitted = _fit_hull(cv2.findNonZero(seg.bag.view(np.uint8)).reshape(-1, 2)) if bag_pixels else _NO_HULL
        hull_area_ratio, n_fitted, what = fitted.area / calibration.max_area_px, bag_pixels, "bag"
    else:
        fitted, hull_area_ratio, n_fitted, what = rim, rim_hull_area_ratio, rim_pixels, "rim"
    # the limits of the hull the metrics are of: a bag-hull metric never fails on the rim
    implausible = _implausibility(seg, bag_pixels, area_ratio, hull_area_ratio, limits, rim=what == "rim")

    if implausible:
        valid, reason = False, f"implausible segmentation: {implausible}"
    elif not bag_pixels:
        valid, reason = False, "no bag pixels"
    elif not rim_pixels and hull == "rim":
        valid, reason = False, "no rim pixels"
    elif fitted.area <= 0.0:
        n = len(fitted.vertices) if fitted.vertices is not None else 0
        valid, reason = False, f"{what} hull has no area ({n_fitted} {what} px, {n} hull point{'s' * (n != 1)})"
    else:
        valid, reason = True, ""

    return BagMetrics(
        area_ratio=area_ratio,
        hull_area_ratio=hull_area_ratio,
        elongation=fitted.elongation,
        bag_pixels=bag_pixels,
        rim_pixels=rim_pixels,
        handle_pixels=handle_pixels,
        hull_area_px=fitted.area,
        rim_hull=fitted.vertices,
        opening_centre=fitted.centre,
        rim_centroid=rim_centroid,
        bag_centroid=bag_centroid,
        major_axis=fitted.major,
        minor_axis=fitted.minor,
        major_axis_length=fitted.major_len,
        minor_axis_length=fitted.minor_len,
        plausible=not implausible,
        valid=valid,
        reason=reason,
        hull_source=hull,
    )
