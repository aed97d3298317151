"""Segmentation labels from a UV-light frame, by colour thresholding (the paper's way).

The paper (Method, Self-Supervised Learning for Perception) paints the bag rim with red
and the handles with green UV-fluorescent paint and photographs each bag state twice:
under regular light (the training input) and under UV light, where everything is dark
except the paint. The labels come from colour thresholding the UV frame. The bag class
(the rest of the bag) comes from the regular frame: the paper assumes the bag can be
segmented from the workspace by colour.

Everything here is a pure function of images, so it labels simulator frames
(:class:`sim.render.overhead.SceneRenderer`) and real UV photographs alike. All thresholds live in
:class:`LabelThresholds`.

Pipeline for each paint: HSV threshold (hue band, minimum saturation and value) ->
morphological closing (dilate, then erode) that joins weakly glowing, broken paint
without growing it -> optional extra dilation -> removal of components smaller than a
few pixels (sensor noise, stray reflections).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import cv2
import numpy as np

from autobag_bt.perception.segmentation import SegClass


@dataclass(frozen=True)
class LabelThresholds:
    """Every threshold of the UV labelling, in OpenCV units.

    Hue is OpenCV's 0-179 (degrees / 2); saturation and value are 0-255; colour
    distances are CIELAB Delta E (L* 0-100). Pixel sizes suit 120-160 px frames; use
    :meth:`scaled` for other sizes.

    Attributes:
        rim_hue: Hue band of the rim paint (red), ``(low, high)``; ``low > high`` wraps
            through 0.
        handle_hue: Hue band of the handle paint (green).
        min_saturation: Least saturation of glowing paint (the dark scene is grey or
            violet; the glow is saturated).
        min_value: Least brightness of glowing paint.
        close_px: Side of the square closing kernel that joins broken glow (0: off).
        dilate_px: Side of an extra dilation kernel applied after closing (0: off). The
            labels then grow by ``dilate_px // 2`` px on every side.
        min_component_px: Smallest paint component kept (pixels).
        table_distance: Least CIELAB distance from the table colour for a bag pixel.
        max_chroma: Largest CIELAB chroma of a bag pixel. Films are pale, even tinted
            or printed ones (the training bags reach about 55); rejects strongly
            coloured objects. ``None`` disables it.
        bag_close_px: Closing kernel of the bag mask (bridges the print and glare).
        bag_min_component_px: Smallest bag component kept (pixels).
        bag_min_fraction: Smallest bag component kept, as a fraction of the largest
            one: the bag is one piece, an object beside it a smaller one (0: off).
        within_table: Keep only bag pixels inside the table top, the convex hull of the
            largest table-coloured region: the floor beyond the table's edge, which the
            frame may show, is neutral grey like the film.
        border_px: Width of the frame border read by :func:`estimate_table_colour`.

    """

    rim_hue: tuple[int, int] = (170, 10)
    handle_hue: tuple[int, int] = (40, 85)
    min_saturation: int = 120
    min_value: int = 60
    close_px: int = 3
    dilate_px: int = 0
    min_component_px: int = 6
    table_distance: float = 8.0
    max_chroma: float | None = 60.0
    bag_close_px: int = 5
    bag_min_component_px: int = 40
    bag_min_fraction: float = 0.25
    within_table: bool = True
    border_px: int = 3

    def scaled(self, factor: float) -> LabelThresholds:
        """The same thresholds for frames ``factor`` times as wide (kernels linear, areas squared)."""

        def odd(px: int) -> int:
            return 0 if px == 0 else max(1, round(px * factor)) | 1

        return dataclasses.replace(
            self,
            close_px=odd(self.close_px),
            dilate_px=odd(self.dilate_px),
            min_component_px=max(1, round(self.min_component_px * factor**2)),
            bag_close_px=odd(self.bag_close_px),
            bag_min_component_px=max(1, round(self.bag_min_component_px * factor**2)),
            border_px=max(1, round(self.border_px * factor)),
        )


DEFAULT_THRESHOLDS = LabelThresholds()
"""Thresholds tuned on :class:`sim.render.overhead.SceneRenderer` frames with the default UV style."""


def remove_small_components(mask: np.ndarray, min_px: int) -> np.ndarray:
    """Drop 8-connected components of a boolean mask smaller than ``min_px`` pixels.

    Args:
        mask: ``(H, W)`` boolean mask.
        min_px: Smallest component kept.

    Returns:
        The filtered boolean mask.

    """
    if min_px <= 1 or not mask.any():
        return mask.astype(bool)
    count, comp, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_px
    keep[0] = False
    return keep[comp]


def _morph(mask: np.ndarray, close_px: int, dilate_px: int) -> np.ndarray:
    out = mask.astype(np.uint8)
    if close_px > 1:
        out = cv2.morphologyEx(out, cv2.MORPH_CLOSE, np.ones((close_px, close_px), np.uint8))
    if dilate_px > 1:
        out = cv2.dilate(out, np.ones((dilate_px, dilate_px), np.uint8))
    return out.astype(bool)


def _hue_band(hsv: np.ndarray, hue: tuple[int, int], t: LabelThresholds) -> np.ndarray:
    low, high = hue
    if low <= high:
        return cv2.inRange(hsv, (low, t.min_saturation, t.min_value), (high, 255, 255)) > 0
    upper = cv2.inRange(hsv, (low, t.min_saturation, t.min_value), (179, 255, 255))
    lower = cv2.inRange(hsv, (0, t.min_saturation, t.min_value), (high, 255, 255))
    return (upper | lower) > 0


def paint_masks(uv_rgb: np.ndarray, thresholds: LabelThresholds = DEFAULT_THRESHOLDS) -> tuple[np.ndarray, np.ndarray]:
    """Rim and handle paint in a UV frame.

    Args:
        uv_rgb: ``(H, W, 3)`` uint8 RGB frame under UV light.
        thresholds: The thresholds.

    Returns:
        ``(rim, handle)`` boolean masks; where closing makes them touch, the pixel is handle.

    """
    _check_rgb(uv_rgb, "uv_rgb")
    t = thresholds
    hsv = cv2.cvtColor(uv_rgb, cv2.COLOR_RGB2HSV)
    masks = []
    for hue in (t.rim_hue, t.handle_hue):
        mask = _morph(_hue_band(hsv, hue, t), t.close_px, t.dilate_px)
        masks.append(remove_small_components(mask, t.min_component_px))
    rim, handle = masks
    return rim & ~handle, handle


def estimate_table_colour(rgb: np.ndarray, border_px: int = DEFAULT_THRESHOLDS.border_px) -> tuple[int, int, int]:
    """Median colour of the frame border, where only the table should be.

    Args:
        rgb: ``(H, W, 3)`` uint8 RGB frame.
        border_px: Width of the border strip.

    Returns:
        The RGB colour (0-255).

    """
    _check_rgb(rgb, "rgb")
    b = max(1, border_px)
    strip = np.concatenate(
        [rgb[:b].reshape(-1, 3), rgb[-b:].reshape(-1, 3), rgb[:, :b].reshape(-1, 3), rgb[:, -b:].reshape(-1, 3)]
    )
    r, g, bl = np.median(strip, axis=0)
    return int(r), int(g), int(bl)


def dominant_colour(rgb: np.ndarray) -> tuple[int, int, int]:
    """Per-channel median colour of a frame: the table's, which fills most of an overhead view.

    Args:
        rgb: ``(H, W, 3)`` uint8 RGB frame.

    Returns:
        The RGB colour (0-255).

    """
    _check_rgb(rgb, "rgb")
    r, g, b = np.median(rgb.reshape(-1, 3), axis=0)
    return int(r), int(g), int(b)


def table_region(near_table: np.ndarray) -> np.ndarray:
    """The table top: convex hull of the largest component of table-coloured pixels (all if there are none)."""
    count, comp, stats, _ = cv2.connectedComponentsWithStats(near_table.astype(np.uint8), connectivity=8)
    if count < 2:
        return np.ones(near_table.shape, bool)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    hull = cv2.convexHull(cv2.findNonZero((comp == largest).astype(np.uint8)))
    region = np.zeros(near_table.shape, np.uint8)
    cv2.fillConvexPoly(region, hull, 1)
    return region > 0


def keep_large_components(mask: np.ndarray, min_fraction: float) -> np.ndarray:
    """Drop 8-connected components smaller than ``min_fraction`` of the largest one."""
    if min_fraction <= 0 or not mask.any():
        return mask.astype(bool)
    count, comp, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    area = stats[:, cv2.CC_STAT_AREA].copy()
    area[0] = 0
    return (area >= min_fraction * area.max())[comp] & (comp > 0)


def bag_mask_from_rgb(
    rgb: np.ndarray,
    table_colour: tuple[int, int, int] | None = None,
    *,
    thresholds: LabelThresholds = DEFAULT_THRESHOLDS,
) -> np.ndarray:
    """The bag in a regular-light frame, by colour against the table.

    A pixel is bag when its CIELAB colour is at least ``table_distance`` from the table
    colour, (with ``max_chroma``) pale like a film and (with ``within_table``) on the
    table top; then closing bridges the print, and components that are small in pixels
    or beside the largest one are dropped.

    Args:
        rgb: ``(H, W, 3)`` uint8 RGB frame.
        table_colour: RGB (0-255) of the bare table; ``None`` takes the frame's median
            colour (:func:`dominant_colour`).
        thresholds: The thresholds.

    Returns:
        ``(H, W)`` boolean mask.

    """
    _check_rgb(rgb, "rgb")
    t = thresholds
    if table_colour is None:
        table_colour = dominant_colour(rgb)
    lab = cv2.cvtColor(rgb.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab)
    ref = cv2.cvtColor(np.array([[table_colour]], np.float32) / 255.0, cv2.COLOR_RGB2Lab)[0, 0]
    diff = lab - ref
    mask = np.einsum("ijk,ijk->ij", diff, diff) >= t.table_distance**2
    table = table_region(~mask) if t.within_table else np.ones(mask.shape, bool)
    if t.max_chroma is not None:
        ab = lab[..., 1:]
        mask &= np.einsum("ijk,ijk->ij", ab, ab) <= t.max_chroma**2
    mask = _morph(mask & table, t.bag_close_px, 0) & table
    mask = remove_small_components(mask, t.bag_min_component_px)
    return keep_large_components(mask, t.bag_min_fraction)


def labels_from_uv(
    uv_rgb: np.ndarray,
    *,
    bag_mask: np.ndarray | None = None,
    thresholds: LabelThresholds = DEFAULT_THRESHOLDS,
) -> np.ndarray:
    """The 4-class label map of a frame pair: bag from ``bag_mask``, rim and handles from the UV paint.

    Args:
        uv_rgb: ``(H, W, 3)`` uint8 RGB frame under UV light.
        bag_mask: ``(H, W)`` boolean bag mask, e.g. :func:`bag_mask_from_rgb` of the
            regular frame. ``None``: no :attr:`SegClass.BAG` pixels, only paint.
        thresholds: The thresholds.

    Returns:
        ``(H, W)`` uint8 :class:`~autobag_bt.perception.segmentation.SegClass` map; paint overrides the
        bag mask (rim and handles are bag even where the mask missed them).

    Raises:
        ValueError: If the shapes do not match.

    """
    rim, handle = paint_masks(uv_rgb, thresholds)
    labels = np.zeros(uv_rgb.shape[:2], dtype=np.uint8)
    if bag_mask is not None:
        if bag_mask.shape != labels.shape:
            raise ValueError(f"bag_mask shape {bag_mask.shape} does not match the UV frame {labels.shape}")
        labels[bag_mask.astype(bool)] = SegClass.BAG
    labels[rim] = SegClass.RIM
    labels[handle] = SegClass.HANDLE
    return labels


def _check_rgb(img: np.ndarray, name: str) -> None:
    if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
        raise ValueError(f"{name} must be an (H, W, 3) uint8 RGB image, got {img.shape} {img.dtype}")
