"""Geometric ground truth of the simulated bag: opening, containment, interpenetration, masks.

Everything here reads vertex positions only (no rendering), so tests and the judge can
ask physical questions cheaply and independently of the renderer:

* :func:`opening`: centre, outward normal and area of the rim polygon (the paper's
  "opening": the surface enclosed by the rim; its orientation is the outward normal).
* :func:`inside_bag`: generalised winding number of points with respect to the bag's body
  closed by a lid over the rim: 1 inside, 0 outside.
* :func:`self_intersections`: mesh edges that cross a triangle (the layers passing through
  each other), adjacent pairs excluded.
* :func:`bag_mask` / :func:`rim_hull_px`: what the overhead camera sees of the whole bag
  and the convex hull of the rim, in pixels, with the camera's perspective.
"""

from __future__ import annotations

import cv2
import numpy as np

from sim.physics.bag import BagMesh
from sim.physics.scene import project


def opening(x: np.ndarray, mesh: BagMesh) -> tuple[np.ndarray, np.ndarray, float]:
    """Centre, outward unit normal and area (m^2) of the rim polygon.

    The normal is the rim polygon's Newell normal, oriented away from the bottom; a bag
    standing open has it pointing up (+z).
    """
    ring = x[mesh.rim_ring]
    centre = ring.mean(axis=0)
    nxt = np.roll(ring, -1, axis=0)
    newell = 0.5 * np.cross(ring - centre, nxt - centre).sum(axis=0)
    area = float(np.linalg.norm(newell))
    n = newell / area if area > 1e-12 else np.zeros(3)
    if np.dot(n, centre - x[mesh.bottom].mean(axis=0)) < 0:
        n = -n
    return centre, n, area


def closed_surface(x: np.ndarray, mesh: BagMesh) -> np.ndarray:
    """``(T, 3, 3)`` triangles of the bag body (tube and bottom) plus a fan lid over the rim."""
    tris = x[mesh.elements[mesh.body]]
    ring = x[mesh.rim_ring]
    c = ring.mean(axis=0)
    lid = np.stack([np.broadcast_to(c, ring.shape), ring, np.roll(ring, -1, axis=0)], axis=1)
    return np.concatenate([tris, lid])


def winding_number(points: np.ndarray, tris: np.ndarray) -> np.ndarray:
    """Generalised winding number of each point w.r.t. a triangle soup (Jacobson et al. 2013)."""
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    a = tris[None, :, 0, :] - p[:, None, :]
    b = tris[None, :, 1, :] - p[:, None, :]
    c = tris[None, :, 2, :] - p[:, None, :]
    la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
    det = np.einsum("ptk,ptk->pt", a, np.cross(b, c))
    den = (
        la * lb * lc
        + np.einsum("ptk,ptk->pt", a, b) * lc
        + np.einsum("ptk,ptk->pt", a, c) * lb
        + np.einsum("ptk,ptk->pt", b, c) * la
    )
    return (2 * np.arctan2(det, den)).sum(axis=1) / (4 * np.pi)


def inside_bag(points: np.ndarray, x: np.ndarray, mesh: BagMesh) -> np.ndarray:
    """``(K,)`` bool: which points are inside the bag (winding number > 0.5)."""
    return np.abs(winding_number(points, closed_surface(x, mesh))) > 0.5


def self_intersections(
    x: np.ndarray,
    mesh: BagMesh,
    edges: np.ndarray | None = None,
    body_only: bool = False,
    region: np.ndarray | None = None,
) -> int:
    """Number of (edge, triangle) pairs of the shell that cross, adjacent pairs excluded.

    A shell that does not pass through itself has none; every layer crossing makes some.

    Args:
        x: ``(N, 3)`` vertex positions.
        mesh: The shell.
        edges: Its edges (computed when omitted).
        body_only: Only the bag's body (tube and bottom: the layers that hold the contents),
            leaving out the handles, whose sealed tops fold tightly onto themselves.
        region: Optional ``(N,)`` bool vertex mask: only triangles and edges within it count.

    """
    el = mesh.elements[mesh.body] if body_only else mesh.elements
    e = mesh.edges() if edges is None else edges
    keep = np.zeros(mesh.nvert, dtype=bool)
    keep[el.ravel()] = True
    if region is not None:
        keep &= region
        el = el[keep[el].all(axis=1)]
    e = e[keep[e[:, 0]] & keep[e[:, 1]]]
    p0, p1 = x[e[:, 0]], x[e[:, 1]]
    v0, v1, v2 = x[el[:, 0]], x[el[:, 1]], x[el[:, 2]]
    # Prune by bounding boxes.
    emin, emax = np.minimum(p0, p1), np.maximum(p0, p1)
    tmin, tmax = np.minimum(np.minimum(v0, v1), v2), np.maximum(np.maximum(v0, v1), v2)
    count = 0
    chunk = 256
    for s in range(0, len(e), chunk):
        sl = slice(s, s + chunk)
        overlap = np.all((emin[sl, None, :] <= tmax[None]) & (emax[sl, None, :] >= tmin[None]), axis=2)
        ei, ti = np.nonzero(overlap)
        ei = ei + s
        shared = (e[ei, 0, None] == el[ti]).any(axis=1) | (e[ei, 1, None] == el[ti]).any(axis=1)
        ei, ti = ei[~shared], ti[~shared]
        if len(ei) == 0:
            continue
        o, dvec = p0[ei], p1[ei] - p0[ei]
        a, b, c = v0[ti], v1[ti], v2[ti]
        e1, e2 = b - a, c - a
        h = np.cross(dvec, e2)
        det = np.einsum("ij,ij->i", e1, h)
        ok = np.abs(det) > 1e-14
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        sv = o - a
        u = np.einsum("ij,ij->i", sv, h) * inv
        q = np.cross(sv, e1)
        v = np.einsum("ij,ij->i", dvec, q) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t >= 0) & (t <= 1)
        count += int(hit.sum())
    return count


def bag_mask(x: np.ndarray, mesh: BagMesh, width: int, height: int) -> np.ndarray:
    """``(H, W)`` bool: pixels the bag covers in the overhead view (occlusion-free union)."""
    uv = project(x, width, height)
    img = np.zeros((height, width), dtype=np.uint8)
    pts = np.round((uv[mesh.elements] + 0.5) * 16).astype(np.int32)  # 4 fractional bits
    cv2.fillPoly(img, list(pts), 1, lineType=cv2.LINE_8, shift=4)
    return img.astype(bool)


def rim_hull_px(x: np.ndarray, mesh: BagMesh, width: int, height: int) -> float:
    """Area (px) of the convex hull of the rim edge loop in the overhead view."""
    uv = project(x[mesh.rim_ring], width, height).astype(np.float32)
    return float(cv2.contourArea(cv2.convexHull(uv)))


def flat_area_m2(mesh: BagMesh) -> float:
    """Area (m^2) of the bag's outline laid flat: the flattened tube plus its two handles."""
    spec = mesh.spec
    handle_width = spec.gusset_depth / 2 * np.radians(spec.handle_angle) / 2
    return spec.flat_width * spec.body_height + 2 * handle_width * spec.handle_length
