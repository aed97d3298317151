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
from sim.physics.arms import tool_frame
from sim.physics.geometry import bag_mask
from sim.physics.scene import project
from sim.skills.base import MissedGraspError, SkillContext, rim_height


def handle_point(b: MujocoBackend, i: int) -> np.ndarray:
    """The handle vertex (x, y, z) nearest handle ``i``'s centre seen from above (0: the rest shape's -x side)."""
    h = b.positions()[b.scene.mesh.handles[i]]
    c = h[:, :2].mean(axis=0)
    return h[int(np.argmin(np.linalg.norm(h[:, :2] - c, axis=1)))]


def handle_centre(b: MujocoBackend, i: int) -> np.ndarray:
    """Table (x, y) of the film nearest handle ``i``'s centre (0: over the rest shape's -x side)."""
    return handle_point(b, i)[:2]


def film_pixel(b: MujocoBackend, point: np.ndarray) -> tuple[float, float]:
    """Pixel at which the camera sees a film point ``(x, y, z)`` (a depth camera maps it back)."""
    ((u, v),) = project(np.asarray(point, dtype=float)[None, :], *b.resolution)
    return float(u), float(v)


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


def opening_pixel(b: MujocoBackend, xy: np.ndarray) -> tuple[float, float]:
    """Pixel at which the camera sees the point over ``xy`` at the rim's height.

    Dilate and InsertObjects read their pixels as points in the opening, at the rim's
    height (:meth:`sim.skills.base.SkillContext.opening_xy`); a table point's pixel would be
    off by the camera's parallax.
    """
    return film_pixel(b, np.array([xy[0], xy[1], rim_height(b.positions(), b.scene.mesh, xy)]))


def bag_ends(b: MujocoBackend, inset: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """Flip's grasp points (Appendix): the bag's ends on the image row through its centre.

    Each end is ``inset`` metres inside the bag's outline.
    """
    w, h = b.resolution
    mask = bag_mask(b.positions(), b.scene.mesh, w, h)
    rows, cols = np.nonzero(mask)
    r = int(round(rows.mean()))
    on = np.flatnonzero(mask[r])
    k = inset / b.camera.metres_per_pixel()
    left = b.camera.pixel_to_table((on.min() + k, r))
    right = b.camera.pixel_to_table((on.max() - k, r))
    return np.asarray(left), np.asarray(right)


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
        # Between the centre and an end, where the outward motion stays over the table.
        c = bag_centre(b)
        for end in bag_ends(b):
            p = c + 0.4 * (end - c)
            cand = Fold(point=px(p), **fields)
            if b.workspace.check(cand, b.camera) is None:
                return cand
        return cand
    if kind == "Compress":
        return Compress(point=px(bottom_centre(b)), **fields)
    if kind == "Flip":
        lo, hi = bag_ends(b)
        return Flip(left=px(lo), right=px(hi), **fields)
    if kind == "Dilate":
        c, minor, theta = opening_axes(b)
        off = 0.02
        return Dilate(
            left=opening_pixel(b, c - off * minor), right=opening_pixel(b, c + off * minor), theta=theta, **fields
        )
    if kind == "PinPull":
        # The left arm pulls the handle with the smaller x; the right arm the other.
        hs = sorted((handle_point(b, 0), handle_point(b, 1)), key=lambda h: h[0])
        arm = Arm(fields.pop("pull_arm", Arm.LEFT))
        pull, pin = (hs[0], hs[1]) if arm is Arm.LEFT else (hs[1], hs[0])
        return PinPull(pin=px(pin[:2]), pull=film_pixel(b, pull), pull_arm=arm, **fields)
    if kind == "InsertObjects":
        # The paper divides the opening by the number of objects and aims at each part's centre.
        c, minor, _ = opening_axes(b)
        major = np.array([-minor[1], minor[0]])
        rim = b.positions()[b.scene.mesh.rim_ring][:, :2]
        # At most 1 cm off the centre: handles that fold over the opening block its ends.
        off = min(0.01, 0.25 * float(np.ptp((rim - c) @ major)))
        return InsertObjects(targets=(opening_pixel(b, c - off * major), opening_pixel(b, c + off * major)), **fields)
    if kind == "Lift":
        return Lift(**fields)
    raise ValueError(f"unknown primitive kind {kind!r}")


def hold_handles(b: MujocoBackend) -> dict[str, int]:
    """Grasp each handle near its top with the gripper on its side, wherever the handles are.

    A setup helper (the paper's Pin-Pull grasps at table height, which misses handles that
    stand up): it lets a test hold a standing bag by its handles.

    Returns:
        Tied vertices per gripper.

    Raises:
        sim.skills.base.MissedGraspError: If a gripper closes on nothing.

    """
    ctx = SkillContext(scene=b.scene, ctl=b.ctl, grippers=b.grippers, camera=b.camera)
    b.ctl.begin(None)
    hs = sorted((b.positions()[h] for h in b.scene.mesh.handles), key=lambda p: p[:, 0].mean())
    tied = {}
    for arm, h in zip(("left", "right"), hs, strict=True):
        top = h[int(np.argmax(h[:, 2]))]
        target = np.array([top[0], top[1], max(0.003, top[2] - 0.03)])
        ctx.approach({arm: (target, tool_frame(0.0))})
        g = b.grippers[arm].close()
        if g is None:
            raise MissedGraspError(f"the {arm} gripper found no handle at {np.round(target, 3).tolist()}")
        tied[arm] = len(g.vertices)
    return tied
