"""Grasp-point selection: where each primitive grasps, from one segmentation (Appendix).

Pure functions of a :class:`~autobag_bt.perception.segmentation.Segmentation` (and, for the opening,
its :class:`~autobag_bt.perception.metrics.BagMetrics`). Sampling functions take a
:class:`numpy.random.Generator`, so a seeded run picks the same points. When the region a
rule needs is not in view, they raise :class:`NoGraspPointError`; leaves turn it into a
failure with that message.

Conventions (``docs/metrics.md``): points are pixels ``(u, v)`` = (column, row) as
:data:`~autobag_bt.primitives.Pixel`; "the bag" for grasping is the largest 8-connected
component of non-background pixels, so stray misclassified blobs are never grasped; a
"handle" is an 8-connected component of handle pixels with at least
``PAPER.thresholds.handle_min_pixels`` pixels; a region's "centre" is its centroid, moved
to the nearest pixel of the region when the centroid falls off it (a C-shaped bag, a loop
handle).

Execution (AutoBag): :func:`shake_point`, :func:`compress_point`, :func:`flip_points`,
:func:`bag_centre` (Recenter, Stage 2 Rotate), :func:`rotation_to_align_minor_axis`,
:func:`dilate_points`, :func:`insertion_targets`, :func:`next_insertion_target`
(:func:`insertion_offset`), :func:`pin_pull_points`.
Data collection: :func:`sample_on_bag` (Rotate, Compress), :func:`sample_on_boundary`
(Shake, Fold), :func:`flip_points`, :func:`bag_centre`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from autobag_bt.params import PAPER
from autobag_bt.perception.metrics import BagMetrics
from autobag_bt.perception.segmentation import Segmentation
from autobag_bt.primitives import Pixel
from autobag_bt.robot.camera import CameraModel

EDGE_INSET_PX = 3
"""Pixels a grasp is moved in from the bag's edge (Compress, Flip). Not in the paper: at
128-256 px frames a grasp on the outermost pixel often closes on the table."""


REGRASP_DISTANCE = 0.02
"""Table distance (m) within which a grasp counts as one that missed. Not in the paper: about
a parallel-jaw pad's width (2 cm), so a grasp nearer than that closes on much the same film."""


class NoGraspPointError(ValueError):
    """The region a grasp rule needs (bag, rim, handles) is not in the segmentation."""


@dataclass(frozen=True)
class Handle:
    """One visible handle.

    Attributes:
        centre: Centroid of the handle's pixels, moved onto the handle if off it.
        pixels: Its pixel count.

    """

    centre: Pixel
    pixels: int


@dataclass(frozen=True)
class PinPullPoints:
    """Where the two Pin-Pulls of bag lifting grasp.

    Attributes:
        left_point: The point with the smaller ``u``.
        right_point: The point with the larger ``u``.
        source: ``"handles"`` (two handle centres) or ``"endpoints"`` (the bag's left and
            right ends, :func:`flip_points`, when fewer than two handles are visible).

    """

    left_point: Pixel
    right_point: Pixel
    source: Literal["handles", "endpoints"]


# --- regions -------------------------------------------------------------------------


def _u8(mask: np.ndarray) -> np.ndarray:
    return mask.view(np.uint8) if mask.dtype == bool else mask.astype(np.uint8)


def _pixel(u: float, v: float) -> Pixel:
    return (float(u), float(v))


def _components(mask: np.ndarray) -> tuple[int, np.ndarray]:
    """8-connected components of a uint8 mask: count (background included) and label image."""
    return cv2.connectedComponents(mask, connectivity=8)


def _areas(lab: np.ndarray, n: int) -> np.ndarray:
    """Pixel count per label (``cv2.connectedComponentsWithStats`` is slower on these maps)."""
    return np.bincount(lab.ravel(), minlength=n)


def _centroid(mask: np.ndarray) -> Pixel:
    m = cv2.moments(mask)  # a 0/1 image: these are pixel moments
    return _pixel(m["m10"] / m["m00"], m["m01"] / m["m00"])


def _bag(seg: Segmentation) -> tuple[np.ndarray, Pixel]:
    """Largest bag component as a uint8 mask, and its centroid.

    Raises:
        NoGraspPointError: If no bag pixel is visible.

    """
    mask = _u8(seg.bag)
    n, lab = _components(mask)
    if n < 2:
        raise NoGraspPointError("no bag pixels in the segmentation")
    if n > 2:
        mask = (lab == 1 + int(np.argmax(_areas(lab, n)[1:]))).view(np.uint8)
    return mask, _centroid(mask)


def on_mask(mask: np.ndarray, p: Pixel) -> bool:
    """Whether the pixel containing ``p`` is inside the image and set in ``mask``."""
    h, w = mask.shape
    u, v = round(p[0]), round(p[1])
    return bool(0 <= u < w and 0 <= v < h and mask[v, u])


def _nearest_on(mask: np.ndarray, p: Pixel) -> Pixel:
    """``p`` if its pixel is on ``mask``, else the centre of the nearest mask pixel (Euclidean)."""
    if on_mask(mask, p):
        return p
    pts = cv2.findNonZero(mask).reshape(-1, 2)
    i = int(np.argmin(((pts - np.asarray(p)) ** 2).sum(axis=1)))
    return _pixel(*pts[i])


def _away(pts: np.ndarray, avoid: Sequence[Pixel], avoid_px: float) -> np.ndarray:
    """``(N,)`` bool: which of the ``(N, 2)`` points lie at least ``avoid_px`` from every point of ``avoid``."""
    ok = np.ones(len(pts), dtype=bool)
    for a in avoid:
        ok &= np.hypot(pts[:, 0] - a[0], pts[:, 1] - a[1]) >= avoid_px
    return ok


def _boundary(mask: np.ndarray) -> np.ndarray:
    """Distinct ``(u, v)`` pixels of the mask's outer contours."""
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return np.unique(np.concatenate([c.reshape(-1, 2) for c in contours]), axis=0)


def visible_handles(seg: Segmentation, min_pixels: int = PAPER.thresholds.handle_min_pixels) -> list[Handle]:
    """The handles in view, largest first.

    Args:
        seg: The frame's segmentation.
        min_pixels: Fewest pixels of a connected handle region that counts as a handle.

    Returns:
        Handles, by decreasing pixel count (ties: smaller ``u`` first). Empty if none.

    """
    n, lab = _components(_u8(seg.handles))
    areas = _areas(lab, n) if n > 1 else []
    masks = [(lab == k).view(np.uint8) for k in range(1, n) if areas[k] >= min_pixels]
    handles = [Handle(_nearest_on(m, c), int(np.count_nonzero(m))) for m in masks for c in [_centroid(m)]]
    return sorted(handles, key=lambda h: (-h.pixels, h.centre[0]))


# --- sampling (data collection, Shake fallback) ----------------------------------------


def sample_on_bag(
    seg: Segmentation, rng: np.random.Generator, avoid: Sequence[Pixel] = (), avoid_px: float = 0.0
) -> Pixel:
    """A pixel drawn uniformly from the bag (data collection: Rotate, Compress).

    Args:
        seg: The frame's segmentation.
        rng: Random generator.
        avoid: Points to keep away from (grasps that missed).
        avoid_px: Distance (px) the pixel keeps from each of ``avoid``.

    Returns:
        The centre of a bag pixel.

    Raises:
        NoGraspPointError: If no bag is visible, or every bag pixel is near a point of ``avoid``.

    """
    mask, _ = _bag(seg)
    flat = np.flatnonzero(mask)
    if avoid:
        flat = flat[_away(np.stack([flat % mask.shape[1], flat // mask.shape[1]], axis=1), avoid, avoid_px)]
        if not len(flat):
            raise NoGraspPointError(f"every bag pixel lies within {avoid_px:.1f} px of a grasp that missed")
    i = int(rng.choice(flat))
    return _pixel(i % mask.shape[1], i // mask.shape[1])


def sample_on_boundary(
    seg: Segmentation, rng: np.random.Generator, avoid: Sequence[Pixel] = (), avoid_px: float = 0.0
) -> Pixel:
    """A pixel drawn uniformly from the bag's outer boundary (data collection: Shake, Fold).

    Args:
        seg: The frame's segmentation.
        rng: Random generator.
        avoid: Points to keep away from (grasps that missed).
        avoid_px: Distance (px) the pixel keeps from each of ``avoid``.

    Returns:
        The centre of a boundary pixel of the bag (each distinct pixel equally likely).

    Raises:
        NoGraspPointError: If no bag is visible, or every boundary pixel is near a point of ``avoid``.

    """
    pts = _boundary(_bag(seg)[0])
    if avoid:
        pts = pts[_away(pts, avoid, avoid_px)]
        if not len(pts):
            raise NoGraspPointError(f"every boundary pixel lies within {avoid_px:.1f} px of a grasp that missed")
    return _pixel(*pts[int(rng.integers(len(pts)))])


# --- execution: Stage 1 ---------------------------------------------------------------


def shake_point(
    seg: Segmentation, rng: np.random.Generator, min_handle_pixels: int = PAPER.thresholds.handle_min_pixels
) -> Pixel:
    """Shake grasp: the centre of the largest handle if one is visible, else a random boundary pixel.

    Args:
        seg: The frame's segmentation.
        rng: Random generator (used only without handles).
        min_handle_pixels: Fewest pixels of a handle region (see :func:`visible_handles`).

    Returns:
        The grasp pixel.

    Raises:
        NoGraspPointError: If neither a handle nor the bag is visible.

    """
    handles = visible_handles(seg, min_handle_pixels)
    return handles[0].centre if handles else sample_on_boundary(seg, rng)


def compress_point(
    seg: Segmentation, inset_px: float = EDGE_INSET_PX, avoid: Sequence[Pixel] = (), avoid_px: float = 0.0
) -> Pixel:
    """Compress grasp: the centre of the bag's bottom, inferred from the rim (Appendix heuristic).

    Fits the minimum-area rectangle to the bag's contour, takes the two corners farthest
    from the rim centroid, and walks from their midpoint toward :func:`bag_centre` until
    the point is on the bag at least ``inset_px`` from its edge (or, if the bag is too thin
    for that, merely on it). Without rim pixels the handles' centroid stands in for the
    rim (handles sit at the opening); with neither, there is no cue to the bottom and the
    bag centre is returned. Points within ``avoid_px`` of one of ``avoid`` (grasps that
    missed) do not count as on the bag: the walk goes on past them toward the centre.

    Args:
        seg: The frame's segmentation.
        inset_px: Distance (px) to the background the point should have; an edge pixel
            has 1.
        avoid: Points to keep away from.
        avoid_px: Distance (px) the point keeps from each of ``avoid``.

    Returns:
        The grasp pixel, on the bag.

    Raises:
        NoGraspPointError: If no bag is visible, or the whole walk (the bag centre
            included) lies near points of ``avoid``.

    """
    mask, _ = _bag(seg)
    centre = bag_centre(seg)

    def free(p: Pixel) -> Pixel:
        if avoid and not _away(np.asarray([p]), avoid, avoid_px)[0]:
            raise NoGraspPointError(f"the bottom's walk lies within {avoid_px:.1f} px of grasps that missed")
        return p

    top = seg.rim if seg.rim.any() else seg.handles
    if not top.any():
        return free(centre)
    ref = cv2.findNonZero(_u8(top)).reshape(-1, 2).mean(axis=0)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    corners = cv2.boxPoints(cv2.minAreaRect(max(contours, key=len)))
    far = np.argsort(-np.linalg.norm(corners - ref, axis=1), kind="stable")[:2]
    start = corners[far].mean(axis=0)
    dt = cv2.distanceTransform(mask, cv2.DIST_L2, 3)
    steps = max(2, math.ceil(np.linalg.norm(np.asarray(centre) - start)) + 1)
    path = start + np.linspace(0.0, 1.0, steps)[:, None] * (np.asarray(centre) - start)
    uv = np.clip(np.round(path).astype(int), 0, [mask.shape[1] - 1, mask.shape[0] - 1])
    depth = dt[uv[:, 1], uv[:, 0]]
    away = _away(uv, avoid, avoid_px)
    for ok in (depth >= inset_px, depth > 0):
        if (ok & away).any():
            return _pixel(*uv[int(np.argmax(ok & away))])
    return free(centre)


def flip_points(seg: Segmentation, inset_px: int = EDGE_INSET_PX) -> tuple[Pixel, Pixel]:
    """Flip grasps: the left and right ends of the bag on the row through its centroid.

    The extreme bag pixels of that row are each moved ``inset_px`` toward the other, but
    never past the middle of their own run of bag pixels, so both stay on the bag.

    Args:
        seg: The frame's segmentation.
        inset_px: Pixels to move in from each end.

    Returns:
        ``(left, right)``, left having the smaller ``u`` (equal for a one-pixel-wide row).

    Raises:
        NoGraspPointError: If no bag is visible.

    """
    mask, (_, cv) = _bag(seg)
    row = min(max(round(cv), 0), mask.shape[0] - 1)  # a connected region has pixels on every row it spans
    cols = np.flatnonzero(mask[row])
    gaps = np.flatnonzero(np.diff(cols) != 1)
    first_run = (gaps[0] + 1) if len(gaps) else len(cols)
    last_run = (len(cols) - 1 - gaps[-1]) if len(gaps) else len(cols)
    left = cols[0] + min(inset_px, (first_run - 1) // 2)
    right = cols[-1] - min(inset_px, (last_run - 1) // 2)
    return _pixel(left, row), _pixel(right, row)


def bag_centre(seg: Segmentation) -> Pixel:
    """Centre of the bag (Recenter; Stage 2 Rotate): its centroid, or the nearest bag pixel if off it.

    Args:
        seg: The frame's segmentation.

    Returns:
        A point on the bag.

    Raises:
        NoGraspPointError: If no bag is visible.

    """
    mask, c = _bag(seg)
    return _nearest_on(mask, c)


def bag_offset(seg: Segmentation, camera: CameraModel) -> float | None:
    """Table distance (m) of the bag's centroid from the workspace centre; ``None`` if no bag is seen."""
    try:
        _, c = _bag(seg)
    except NoGraspPointError:
        return None
    return float(np.hypot(*camera.pixel_to_table(c)))


# --- execution: Stage 2 and insertion ----------------------------------------------------


def _need_opening(metrics: BagMetrics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if not metrics.valid or metrics.opening_centre is None or metrics.major_axis is None or metrics.minor_axis is None:
        raise NoGraspPointError(f"no bag opening to act on ({metrics.reason or 'rim hull has no area'})")
    return np.asarray(metrics.opening_centre), np.asarray(metrics.major_axis), np.asarray(metrics.minor_axis)


def rotation_to_align_minor_axis(metrics: BagMetrics, camera: CameraModel | None = None) -> float:
    """Rotate's gamma: the z rotation that brings the opening's minor axis onto the horizontal.

    Sign: positive is counter-clockwise seen from above, i.e. about table ``+z``. Without
    ``camera`` the angle is measured in the image as displayed (``u`` right, ``v`` down),
    counter-clockwise on screen, which is ``+z`` for a top-down camera with square pixels
    and an unmirrored image (the simulator's). With ``camera`` the minor axis is mapped to
    the table at the opening centre and aligned with table ``x``, Dilate's theta = 0, which
    holds for any homography.

    Args:
        metrics: Metrics of the frame.
        camera: Optional pixel-to-table mapping.

    Returns:
        gamma (rad) in ``[-pi/2, pi/2)``: the axis is undirected, so this is the smallest
        rotation.

    Raises:
        NoGraspPointError: If the metrics have no opening (rim hull without area).

    """
    c, _, minor = _need_opening(metrics)
    if camera is None:
        phi = math.atan2(-minor[1], minor[0])
    else:
        dx, dy = camera.pixel_to_table(c + minor) - camera.pixel_to_table(c)
        phi = math.atan2(dy, dx)
    return (-phi + math.pi / 2) % math.pi - math.pi / 2


def dilate_points(
    seg: Segmentation, metrics: BagMetrics, offset_px: float, centre: Pixel | None = None
) -> tuple[Pixel, Pixel]:
    """Dilate grasps: the opening centre moved ``offset_px`` left and right along the image horizontal.

    Args:
        seg: The frame's segmentation (the points are checked to lie in its image).
        metrics: Metrics of the same frame; the opening centre is the rim hull's centroid.
        offset_px: Offset of each gripper (px), so the fingers do not collide.
        centre: Where to start instead of the opening centre (``metrics`` is then not
            read): the AB-P ablation dilates from :func:`bag_centre`.

    Returns:
        ``(left, right)``.

    Raises:
        NoGraspPointError: If there is no opening (and no ``centre``), or a point falls outside the image.
        ValueError: If ``offset_px`` is negative.

    """
    if offset_px < 0:
        raise ValueError(f"offset_px must be >= 0, got {offset_px}")
    cu, cv = centre if centre is not None else _need_opening(metrics)[0]
    left, right = _pixel(cu - offset_px, cv), _pixel(cu + offset_px, cv)
    h, w = seg.labels.shape
    if not (left[0] >= -0.5 and right[0] <= w - 0.5 and -0.5 <= cv <= h - 0.5):
        raise NoGraspPointError(f"dilate points {left}, {right} fall outside the {w}x{h} image")
    return left, right


def insertion_targets(metrics: BagMetrics, n: int) -> list[Pixel]:
    """Release points for ``n`` objects: the rim hull cut into ``n`` equal slabs along its major axis.

    The hull's extent along the PCA major axis is split into ``n`` equal lengths; each
    target is the centroid of the hull's part in one slab (``cv2.intersectConvexConvex``),
    which lies inside the hull since the parts are convex.

    Args:
        metrics: Metrics of the frame.
        n: Number of objects (>= 1).

    Returns:
        ``n`` pixels, ordered along the major axis (increasing ``u``, or ``v`` if vertical).

    Raises:
        NoGraspPointError: If there is no opening.
        ValueError: If ``n < 1``.

    """
    if n < 1:
        raise ValueError(f"need at least one object, got {n}")
    c, major, minor = _need_opening(metrics)
    hull = np.asarray(metrics.rim_hull, dtype=np.float32)
    t = (hull - c) @ major
    reach = float(np.abs((hull - c) @ minor).max()) + 1.0
    cuts = np.linspace(t.min(), t.max(), n + 1)
    targets = []
    for t0, t1 in zip(cuts[:-1], cuts[1:], strict=True):
        a, b, side = c + t0 * major, c + t1 * major, reach * minor
        slab = np.array([a - side, b - side, b + side, a + side])
        area, part = cv2.intersectConvexConvex(hull, slab.astype(np.float32))
        m = cv2.moments(part) if part is not None and area > 0 else None
        targets.append(_pixel(m["m10"] / m["m00"], m["m01"] / m["m00"]) if m else _pixel(*(c + (t0 + t1) / 2 * major)))
    return targets


def next_insertion_target(metrics: BagMetrics, n: int, taken: Sequence[Pixel] = ()) -> Pixel:
    """The release point of the next of ``n`` objects, given where the earlier ones went in.

    Each earlier release point is given relative to the opening centre of the frame it was
    aimed in, and carried with the opening: it is put at this frame's centre plus that
    offset (an object that pushed the bag in went with it). Of this frame's regions
    (:func:`insertion_targets`) the one whose centre lies farthest from all of them is the
    next. The regions' order alone cannot say which are taken: it follows the major axis,
    whose sign (``du > 0``) flips between frames when the axis is near vertical, which it
    is after Stage 2's Rotate, and a round hull's axis may turn by 90 deg. With nothing
    taken it is region 0, :func:`insertion_targets`' first.

    Args:
        metrics: Metrics of the frame.
        n: Number of objects (>= 1).
        taken: Earlier objects' release points, each minus the opening centre of its frame
            (px, :func:`insertion_offset`).

    Returns:
        The pixel.

    Raises:
        NoGraspPointError: If there is no opening.

    """
    targets = insertion_targets(metrics, n)
    if not taken:
        return targets[0]
    c, _, _ = _need_opening(metrics)
    where = [c + np.asarray(o, dtype=float) for o in taken]
    return max(targets, key=lambda t: min(float(np.linalg.norm(np.subtract(t, w))) for w in where))


def insertion_offset(metrics: BagMetrics, target: Pixel) -> Pixel:
    """``target`` relative to the frame's opening centre: how :func:`next_insertion_target` takes it.

    Raises:
        NoGraspPointError: If there is no opening.
    """
    c, _, _ = _need_opening(metrics)
    return _pixel(target[0] - c[0], target[1] - c[1])


def pin_pull_points(seg: Segmentation, min_handle_pixels: int = PAPER.thresholds.handle_min_pixels) -> PinPullPoints:
    """Bag lifting grasps: the two handle centres, or the bag's left and right ends.

    Args:
        seg: The frame's segmentation.
        min_handle_pixels: Fewest pixels of a handle region (see :func:`visible_handles`).

    Returns:
        The two points, left first, and where they came from.

    Raises:
        NoGraspPointError: If fewer than two handles and no bag are visible.

    """
    handles = visible_handles(seg, min_handle_pixels)
    if len(handles) >= 2:
        a, b = sorted((handles[0].centre, handles[1].centre))
        return PinPullPoints(a, b, "handles")
    left, right = flip_points(seg)
    return PinPullPoints(left, right, "endpoints")


def first_reachable(
    start: Pixel,
    toward: Pixel,
    reachable: Callable[[Pixel], bool],
    step_px: float = 1.0,
    max_fraction: float = 0.5,
) -> Pixel | None:
    """The first point from ``start`` toward ``toward`` that ``reachable`` accepts.

    Pin-Pull's pin is the bag's far end, which an insertion can push past the table's
    edge while the pull point stays in reach; pinning the bag a little further in serves the same purpose, and so does
    pulling a handle a little in from its centre. The walk stops ``max_fraction`` of the
    way, so a pin never comes near the pull.

    Args:
        start: Where to begin (returned if reachable).
        toward: The direction's end.
        reachable: Whether the robot may go to a pixel (e.g. on the bag and in the workspace).
        step_px: Spacing of the points tried.
        max_fraction: How far along the segment the walk may go (0-1).

    Returns:
        The point, or ``None`` if none is reachable.

    """
    a, b = np.asarray(start, float), np.asarray(toward, float)
    n = max(1, math.ceil(max_fraction * float(np.linalg.norm(b - a)) / step_px))
    for t in np.linspace(0.0, max_fraction, n + 1):
        p = _pixel(*(a + t * (b - a)))
        if reachable(p):
            return p
    return None


# --- data collection policy ------------------------------------------------------------------


# --- the baselines: Side Ins. ----------------------------------------------------------


@dataclass(frozen=True)
class SideOpening:
    """A sideways opening seen from above (the "Side Ins." baseline, Supplement).

    The rim's pixels are split at the median of their distance from the bag's centre
    along the line from it through the rim's centroid into the part farther from it and
    the part closer to it: a bag lying on its side shows its rim as a band across one end,
    whose outer edge (the bottom layer's, on the table) lies beyond its inner one (the top
    layer's). Measured along that line rather than as plain distance, so that the band's
    two ends, far from the centre across it, are not taken for its outer edge.

    Attributes:
        far: Centre of the rim part farther from the bag centre.
        near: Centre of the rim part closer to the bag centre.
        centre: The bag centre (:func:`bag_centre`).
    """

    far: Pixel
    near: Pixel
    centre: Pixel

    @property
    def pin(self) -> Pixel:
        """The paper's pin point: "the center of the rim farther from the bag center"."""
        return self.far

    @property
    def pull(self) -> Pixel:
        """The paper's pull point, midway between the near rim part's centre and the bag centre.

        "the midpoint between the center of the rim closer to the bag center and the bag center"
        """
        return _pixel((self.near[0] + self.centre[0]) / 2, (self.near[1] + self.centre[1]) / 2)


SIDE_MIN_OFFSET_PX = 2.0
"""Least distance (px) of the rim's centroid from the bag centre for a sideways opening to
have a direction. Not in the paper; 2 px (about 1.5 cm at 160 x 120): below that the rim
surrounds the centre (a bag standing up) and no side faces out."""


def _rim_pixels(seg: Segmentation) -> np.ndarray:
    vs, us = np.nonzero(seg.rim)
    if len(us) < 2:
        raise NoGraspPointError("no rim in view: no sideways opening to act on")
    return np.stack([us, vs], axis=1).astype(float)


def side_opening(seg: Segmentation) -> SideOpening:
    """The sideways opening's rim parts and the bag centre (Side Ins.'s Pin-Pull points).

    Raises:
        NoGraspPointError: If there is no rim or no bag in view.
    """
    rim = _rim_pixels(seg)
    c = np.asarray(bag_centre(seg), dtype=float)
    out = rim.mean(axis=0) - c
    n = float(np.linalg.norm(out))
    # Along the line out through the rim's centroid; plain distance where the rim surrounds the centre.
    dist = (rim - c) @ (out / n) if n >= SIDE_MIN_OFFSET_PX else np.linalg.norm(rim - c, axis=1)
    cut = float(np.median(dist))
    far, near = rim[dist > cut], rim[dist <= cut]
    if len(far) == 0:  # every rim pixel at one distance
        far = near
    return SideOpening(_pixel(*far.mean(axis=0)), _pixel(*near.mean(axis=0)), _pixel(*c))


def side_insertion_target(seg: Segmentation, n: int, k: int) -> tuple[Pixel, Pixel]:
    """Where object ``k`` of ``n`` enters a sideways opening, and the point its push heads for.

    The direction in is from the rim's centroid toward the bag centre; the rim is cut
    across it into ``n`` equal slabs, and object ``k`` enters at the centroid of the rim
    pixels in slab ``k`` (at the rim's centroid shifted to the slab's middle where the
    slab has none). Its push heads parallel to the direction in, so the objects go in
    side by side.

    Args:
        seg: The frame's segmentation.
        n: Objects sharing the opening (>= 1).
        k: Which of them (0 <= k < n).

    Returns:
        ``(entry, toward)`` pixels.

    Raises:
        NoGraspPointError: If there is no rim or no bag in view, or the rim's centroid is
            within :data:`SIDE_MIN_OFFSET_PX` of the bag centre (no side faces out).
        ValueError: If ``k`` is not in ``[0, n)``.
    """
    if not 0 <= k < n:
        raise ValueError(f"object {k} of {n}: need 0 <= k < n")
    rim = _rim_pixels(seg)
    c = np.asarray(bag_centre(seg), dtype=float)
    r = rim.mean(axis=0)
    inward = c - r
    gap = float(np.linalg.norm(inward))
    if gap < SIDE_MIN_OFFSET_PX:
        raise NoGraspPointError(
            f"the rim's centre is {gap:.1f} px from the bag's centre (< {SIDE_MIN_OFFSET_PX:g}): no side faces out"
        )
    u = inward / gap
    across = np.array([-u[1], u[0]])
    t = (rim - r) @ across
    cuts = np.linspace(t.min(), t.max(), n + 1)
    lo, hi = cuts[k], cuts[k + 1]
    inside = (t >= lo) & (t <= hi)
    entry = rim[inside].mean(axis=0) if inside.any() else r + across * (lo + hi) / 2
    return _pixel(*entry), _pixel(*(entry + inward))
