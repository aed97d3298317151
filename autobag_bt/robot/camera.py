"""Overhead camera: the mapping between image pixels and the table plane.

Primitives are specified in pixels, as in the paper; backends move in metres. The
mapping is a planar homography between image pixels ``(u, v)`` (column, row) and table
coordinates ``(x, y)`` in metres, origin at the workspace centre, z up. A calibrated
real camera gives such a homography for the table plane; the simulator derives it from
its camera pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraModel:
    """Pixel <-> table-plane mapping of the overhead camera.

    Attributes:
        width: Image width in pixels.
        height: Image height in pixels.
        pixel_to_table_h: 3x3 homography taking homogeneous ``(u, v, 1)`` to table
            ``(x, y, 1)`` (metres).

    """

    width: int
    height: int
    pixel_to_table_h: np.ndarray

    @classmethod
    def top_down(cls, width: int, height: int, table_width: float, table_depth: float) -> CameraModel:
        """A camera looking straight down whose image spans the table exactly.

        Image columns run along +x, image rows along -y (row 0 is the far edge).

        Args:
            width: Image width (px).
            height: Image height (px).
            table_width: Extent along x (m) covered by the image width.
            table_depth: Extent along y (m) covered by the image height.

        Returns:
            The camera model.

        """
        sx = table_width / width
        sy = table_depth / height
        h = np.array([[sx, 0.0, -table_width / 2 + sx / 2], [0.0, -sy, table_depth / 2 - sy / 2], [0.0, 0.0, 1.0]])
        return cls(width=width, height=height, pixel_to_table_h=h)

    @property
    def table_to_pixel_h(self) -> np.ndarray:
        """Inverse homography, table (m) to pixels."""
        return np.linalg.inv(self.pixel_to_table_h)

    def pixel_to_table(self, uv: np.ndarray | tuple[float, float]) -> np.ndarray:
        """Map pixel coordinates to table coordinates.

        Args:
            uv: ``(u, v)`` or an ``(N, 2)`` array of pixels.

        Returns:
            ``(x, y)`` or ``(N, 2)`` in metres.

        """
        return _apply(self.pixel_to_table_h, uv)

    def table_to_pixel(self, xy: np.ndarray | tuple[float, float]) -> np.ndarray:
        """Map table coordinates (m) to pixel coordinates (float).

        Args:
            xy: ``(x, y)`` or an ``(N, 2)`` array in metres.

        Returns:
            ``(u, v)`` or ``(N, 2)`` pixels.

        """
        return _apply(self.table_to_pixel_h, xy)

    def metres_per_pixel(self) -> float:
        """Mean side length (m) of one pixel at the image centre."""
        c = np.array([self.width / 2, self.height / 2])
        p = self.pixel_to_table(np.stack([c, c + [1.0, 0.0], c + [0.0, 1.0]]))
        return float((np.linalg.norm(p[1] - p[0]) + np.linalg.norm(p[2] - p[0])) / 2)

    def pixel_area_m2(self) -> float:
        """Area (m^2) of one pixel at the image centre."""
        return self.metres_per_pixel() ** 2


def _apply(h: np.ndarray, pts: np.ndarray | tuple[float, float]) -> np.ndarray:
    a = np.asarray(pts, dtype=float)
    flat = a.reshape(-1, 2)
    hom = np.hstack([flat, np.ones((len(flat), 1))]) @ h.T
    out = hom[:, :2] / hom[:, 2:3]
    return out.reshape(a.shape)
