"""Primitives aimed from the simulator's ground truth, for tests, examples and the benchmark.

The controller aims primitives from perception; these helpers aim them from the bag's
true geometry instead (the handle centres, the bottom, the opening and its minor axis),
so the primitives themselves can be exercised without a perception model. Grasp points
follow the paper's Appendix rules where it gives them.
"""

from __future__ import annotations

import math

import numpy as np

from autobag_bt.primitives import (
    Arm,
    Compress,
    Dilate,
    Flip,
    Fold,
    InsertObjects,
    Lift,
    PinPull,
    Primitive,
    Recenter,
    Rotate,
    Shake,
)
from sim.backend import MujocoBackend, pixel_of


def handle_centre(b: MujocoBackend, i: int) -> np.ndarray:
    """Table (x, y) of handle ``i``'s centre (0: the handle over the rest shape's -x side)."""
    return b.positions()[b.scene.mesh.handles[i]][:, :2].mean(axis=0)


def bottom_centre(b: MujocoBackend) -> np.ndarray:
    """Table (x, y) of the bottom's centre."""
    return b.positions()[b.scene.mesh.bottom][:, :2].mean(axis=0)


def bag_centre(b: MujocoBackend) -> np.ndarray:
    """Table (x, y) of the bag's vertex centroid."""
    return b.positions()[:, :2].mean(axis=0)


def opening_axes(b: MujocoBackend) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre (x, y) of the rim, its minor-axis unit vector and the minor axis' angle (rad)."""
    rim = b.positions()[b.scene.mesh.rim_ring][:, :2]
    c = rim.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((rim - c).T))
    minor = vecs[:, 0]
    return c, minor, math.atan2(minor[1], minor[0])


def bag_ends(b: MujocoBackend, inset: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """Left and right ends of the bag along its long axis, ``inset`` inside (Flip's grasp points)."""
    x = b.positions()[:, :2]
    c = x.mean(axis=0)
    _, vecs = np.linalg.eigh(np.cov((x - c).T))
    axis = vecs[:, 1] if vecs[0, 1] >= 0 else -vecs[:, 1]
    s = (x - c) @ axis
    lo, hi = c + axis * (s.min() + inset), c + axis * (s.max() - inset)
    return (lo, hi) if lo[0] <= hi[0] else (hi, lo)


def demo_primitive(b: MujocoBackend, kind: str, **fields: object) -> Primitive:
    """A primitive of type ``kind`` aimed at the bag's current ground truth.

    Args:
        b: The backend.
        kind: Paper name (``"Shake"``, ``"Dilate"``, ...).
        **fields: Overrides of the primitive's fields (e.g. ``repetitions=1``).

    Returns:
        The primitive.

    Raises:
        ValueError: For an unknown kind.

    """

    def px(xy: np.ndarray) -> tuple[float, float]:
        return pixel_of(b, xy)

    if kind == "Recenter":
        return Recenter(point=px(bag_centre(b)), **fields)
    if kind == "Rotate":
        return Rotate(point=px(bag_centre(b)), **{"gamma": math.radians(45), **fields})
    if kind == "Shake":
        return Shake(point=px(handle_centre(b, 0)), **fields)
    if kind == "Fold":
        return Fold(point=px(handle_centre(b, 1)), **fields)
    if kind == "Compress":
        return Compress(point=px(bottom_centre(b)), **fields)
    if kind == "Flip":
        lo, hi = bag_ends(b)
        return Flip(left=px(lo), right=px(hi), **fields)
    if kind == "Dilate":
        c, minor, theta = opening_axes(b)
        off = 0.02
        return Dilate(left=px(c - off * minor), right=px(c + off * minor), theta=theta, **fields)
    if kind == "PinPull":
        # The left arm pulls the handle with the smaller x; the right arm the other.
        hs = sorted((handle_centre(b, 0), handle_centre(b, 1)), key=lambda h: h[0])
        arm = Arm(fields.pop("pull_arm", Arm.LEFT))
        pull, pin = (hs[0], hs[1]) if arm is Arm.LEFT else (hs[1], hs[0])
        return PinPull(pin=px(pin), pull=px(pull), pull_arm=arm, **fields)
    if kind == "InsertObjects":
        c, minor, _ = opening_axes(b)
        major = np.array([-minor[1], minor[0]])
        return InsertObjects(targets=(px(c - 0.03 * major), px(c + 0.03 * major)), **fields)
    if kind == "Lift":
        return Lift(**fields)
    raise ValueError(f"unknown primitive kind {kind!r}")
