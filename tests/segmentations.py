"""Synthetic segmentation maps drawn with OpenCV, with geometry known in advance.

Shared test helpers: every ``draw_*`` function paints one class into a label map in
place and returns it, so shapes can be layered (bag first, then rim and handles); the
``*_bag`` functions return ready :class:`Segmentation` objects for common scenes.
Sizes follow OpenCV: ellipse ``axes`` are semi-axes in pixels, angles are in degrees,
measured from the image ``+u`` axis toward ``+v`` (clockwise on screen, as ``cv2.ellipse``).
Points are ``(u, v)`` = (column, row).
"""

from __future__ import annotations

import cv2
import numpy as np

from autobag_bt.perception.segmentation import SegClass, Segmentation
from autobag_bt.robot.backend import BagCalibration

SHAPE = (256, 256)
"""Default map size (rows, columns)."""

Point = tuple[float, float]


def blank(shape: tuple[int, int] = SHAPE) -> np.ndarray:
    """An all-background label map."""
    return np.zeros(shape, dtype=np.uint8)


def seg(labels: np.ndarray, index: int = 0) -> Segmentation:
    """Wrap a label map as a :class:`Segmentation`."""
    return Segmentation(labels=labels, index=index)


def calibration(max_area_px: float = 10_000.0, max_rim_hull_px: float = 5_000.0) -> BagCalibration:
    """A calibration with round numbers, so ratios are easy to check."""
    return BagCalibration(max_area_px=max_area_px, max_rim_hull_px=max_rim_hull_px)


def rect_corners(centre: Point, size: tuple[float, float], angle_deg: float = 0.0) -> np.ndarray:
    """The 4 corners (float, ``cv2.boxPoints`` order) of a rotated rectangle of ``size = (width, height)``."""
    return cv2.boxPoints((tuple(map(float, centre)), tuple(map(float, size)), float(angle_deg)))


def draw_rect(
    labels: np.ndarray,
    centre: Point,
    size: tuple[float, float],
    angle_deg: float = 0.0,
    cls: SegClass = SegClass.BAG,
) -> np.ndarray:
    """Fill a rotated rectangle ``size = (width, height)`` with ``cls``."""
    cv2.fillPoly(labels, [np.round(rect_corners(centre, size, angle_deg)).astype(np.int32)], int(cls))
    return labels


def draw_ellipse(
    labels: np.ndarray,
    centre: Point,
    axes: tuple[float, float],
    angle_deg: float = 0.0,
    cls: SegClass = SegClass.BAG,
    thickness: int = -1,
) -> np.ndarray:
    """Draw an ellipse of semi-axes ``axes`` (filled when ``thickness`` is -1)."""
    c = (round(centre[0]), round(centre[1]))
    ax = (round(axes[0]), round(axes[1]))
    cv2.ellipse(labels, c, ax, float(angle_deg), 0.0, 360.0, int(cls), thickness)
    return labels


def draw_rim_ring(
    labels: np.ndarray, centre: Point, axes: tuple[float, float], angle_deg: float = 0.0, thickness: int = 3
) -> np.ndarray:
    """Draw an elliptical rim ring of semi-axes ``axes`` and line ``thickness`` (centred on the ellipse)."""
    return draw_ellipse(labels, centre, axes, angle_deg, SegClass.RIM, thickness)


def draw_disc(labels: np.ndarray, centre: Point, radius: int, cls: SegClass = SegClass.HANDLE) -> np.ndarray:
    """Fill a disc, by default a handle blob."""
    cv2.circle(labels, (round(centre[0]), round(centre[1])), int(radius), int(cls), -1)
    return labels


def draw_handle_arc(labels: np.ndarray, centre: Point, radius: int, thickness: int = 4) -> np.ndarray:
    """Draw a loop handle as the upper half of a circle (its centroid lies off the handle)."""
    c = (round(centre[0]), round(centre[1]))
    cv2.ellipse(labels, c, (int(radius), int(radius)), 0.0, 180.0, 360.0, int(SegClass.HANDLE), thickness)
    return labels


def flat_bag(
    centre: Point = (128, 128), size: tuple[float, float] = (120, 60), angle_deg: float = 0.0, **kw: int
) -> Segmentation:
    """A bag laid flat: a plain rotated rectangle of bag pixels, no rim or handles."""
    return seg(draw_rect(blank(**kw), centre, size, angle_deg))


def open_bag(
    centre: Point = (128, 128),
    rim_axes: tuple[float, float] = (40, 10),
    angle_deg: float = 0.0,
    thickness: int = 3,
    margin: int = 8,
) -> Segmentation:
    """An upright bag seen from above: a filled ellipse of bag with an elliptical rim ring on it.

    The bag ellipse extends ``margin`` px beyond the rim on each axis.
    """
    labels = blank()
    draw_ellipse(labels, centre, (rim_axes[0] + margin, rim_axes[1] + margin), angle_deg)
    return seg(draw_rim_ring(labels, centre, rim_axes, angle_deg, thickness))


def lying_bag(
    centre: Point = (128, 128),
    size: tuple[float, float] = (140, 60),
    angle_deg: float = 0.0,
    rim_band: float = 10.0,
) -> Segmentation:
    """A bag lying on its side: a rectangle whose short side at local ``-u`` (the opening) is a rim band.

    With ``angle_deg = 0`` the rim is on the left and the bottom on the right.
    """
    labels = draw_rect(blank(), centre, size, angle_deg)
    t = np.radians(angle_deg)
    along = np.array([np.cos(t), np.sin(t)])
    band_centre = np.asarray(centre, float) - along * (size[0] / 2 - rim_band / 2)
    return seg(draw_rect(labels, tuple(band_centre), (rim_band, size[1]), angle_deg, SegClass.RIM))


def c_shaped_bag(centre: Point = (128, 128), radius: int = 60, thickness: int = 16) -> Segmentation:
    """A C-shaped bag (a thick arc open to the right) whose centroid lies off the bag."""
    labels = blank()
    c = (round(centre[0]), round(centre[1]))
    cv2.ellipse(labels, c, (radius, radius), 0.0, 60.0, 300.0, int(SegClass.BAG), thickness)
    return seg(labels)


def bag_with_handles(
    handle_centres: tuple[Point, ...] = ((88, 80), (168, 80)),
    handle_radius: int = 8,
    centre: Point = (128, 128),
    size: tuple[float, float] = (140, 80),
) -> Segmentation:
    """A flat rectangular bag with round handle blobs drawn at ``handle_centres``."""
    labels = draw_rect(blank(), centre, size)
    for c in handle_centres:
        draw_disc(labels, c, handle_radius)
    return seg(labels)


# --- maps no bag can give (perception failures) -------------------------------------------


def all_rim(shape: tuple[int, int] = SHAPE) -> Segmentation:
    """Every pixel labelled rim."""
    return seg(np.full(shape, int(SegClass.RIM), np.uint8))


def noise(seed: int = 0, shape: tuple[int, int] = SHAPE) -> Segmentation:
    """Every pixel an independent uniform draw of the four classes."""
    return seg(np.random.default_rng(seed).integers(0, len(SegClass), shape, dtype=np.uint8))


def checkerboard(
    square: int = 1,
    light: SegClass = SegClass.RIM,
    dark: SegClass = SegClass.BACKGROUND,
    shape: tuple[int, int] = SHAPE,
) -> Segmentation:
    """Squares of ``square`` px alternating between two classes."""
    v, u = np.indices(shape)
    return seg(np.where(((u // square + v // square) % 2) == 0, int(light), int(dark)).astype(np.uint8))


def one_pixel_bag(at: Point = (128, 128), cls: SegClass = SegClass.BAG, shape: tuple[int, int] = SHAPE) -> Segmentation:
    """A single non-background pixel."""
    labels = blank(shape)
    labels[round(at[1]), round(at[0])] = int(cls)
    return seg(labels)


def rim_beside_bag(gap: int = 20, rim_axes: tuple[float, float] = (30, 20)) -> Segmentation:
    """A flat bag on the left and a rim ring on the table ``gap`` px to its right, touching nothing."""
    labels = draw_rect(blank(), (70, 128), (80, 60))
    return seg(draw_rim_ring(labels, (110 + gap + rim_axes[0], 128), rim_axes))
