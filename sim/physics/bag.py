"""A two-handle plastic shopping bag ("T-shirt bag") as one triangulated shell.

The mesh is the bag's *rest shape*: the bag standing open, a tube whose cross-section is
a stadium of perimeter ``2 * flat_width`` and depth ``gusset_depth``, closed by a flat
bottom cap (a shallow dome into the bag), with the tube's two rounded sides rising into
handle loops sealed at their tops. The rest shape is open on purpose: MuJoCo's shell bending is measured from the
rest configuration, so an open rest shape gives the film the slight "memory" a real
bag's creases and gussets give it (see ``docs/sim.md``: a bag whose rest shape is flat,
or whose bottom is a seam line, never stands). The states the trials start from are made
by physics from the rest shape (:mod:`sim.episode.initial`: squeezed, pressed flat, crumpled).

Every vertex has a label from :class:`autobag_bt.perception.segmentation.SegClass` (bag, rim band,
handle) and every triangle a material name (``bag_film``, ``bag_rim``, ``bag_handle``),
which is how the renderer paints the UV frame and how ground-truth labels are made.

Triangles are wound counter-clockwise seen from outside the bag, so their normals point
out of the bag (the air model's inflation pressure pushes along them).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from autobag_bt.perception.segmentation import SegClass

FILM_MATERIAL = "bag_film"
"""Material of plain film triangles."""
RIM_MATERIAL = "bag_rim"
"""Material of the rim band (UV-painted red in the paper)."""
HANDLE_MATERIAL = "bag_handle"
"""Material of the handles (UV-painted green in the paper)."""
PATTERNS = ("plain", "stripes", "dots", "logo", "checker")
"""Printed patterns a bag may carry (a hint for the renderer's texture)."""


MASS_LUMPING = ("area", "uniform")
"""How :class:`BagSpec` shares the film's mass among the vertices (:attr:`BagSpec.mass_lumping`)."""

HANDLE_PROFILES = ("tent", "flat")
"""Rest shapes of the handle loops (:attr:`BagSpec.handle_profile`)."""


@dataclass(frozen=True)
class BagSpec:
    """Parameters of one bag.

    Sizes follow the paper's bags (Physical Experiments: 28-30 cm x 49-54 cm laid flat).
    Film values: the real LDPE modulus with 2.5x the real thickness, because the bending
    stiffness of 20 um film at a 3-4 cm mesh cannot hold an opening (``docs/sim.md``,
    "Film model").

    Attributes:
        name: Registry name.
        flat_width: Width laid flat (m): half the tube's perimeter.
        flat_length: Length laid flat, handles included (m).
        gusset_depth: Front-to-back depth ``D`` of the opened bag (m); the cross-section is a
            stadium of that depth and perimeter ``2 * flat_width``, the bottom a flat cap.
        handle_length: Height of the handle loops above the rim (m).
        handle_angle: Arc (deg) of each rounded side that rises into a handle.
        rim_band: Height of the painted rim band below the rim edge (m).
        bottom_dome: Height (m) of the bottom's shallow dome into the bag.
        colour: Film RGBA (alpha < 1: translucent).
        pattern: Printed pattern, one of :data:`PATTERNS`.
        pattern_colour: RGB of the print.
        mass: Total mass (kg).
        young: Young's modulus (Pa).
        poisson: Poisson's ratio.
        thickness: Shell thickness used by the elasticity (m).
        handle_thickness: Shell thickness of the handles (m), or ``None`` for the body's
            ``thickness``. When set, :mod:`sim.physics.scene` makes the handles a second flex tied to
            the rim (MuJoCo's elasticity is per flex): handles of the real 20 um film give
            way under a pushing object, where body-thickness handles (~15x stiffer in
            bending) shove the whole 10 g bag (``docs/sim.md``).
        damping: Rayleigh damping of the elasticity (s).
        yield_strain: Plastic yield strains (stretching, bending); 0 is purely elastic.
            MuJoCo's stretching yield is symmetric (the film flows alike in tension and
            compression); ``compression_yield`` is the post-buckling one.
        compression_yield: Yield strain of the membrane in compression only
            (:mod:`sim.physics.film`): compressed past it, the film gives way and stays
            gathered (wrinkles the mesh cannot show); in tension it is elastic, and a
            gathered edge pulled taut goes back to its manufactured length. 0 is the linear
            membrane, as stiff in compression as in tension.
        crease_recovery: Rate (1/s) at which a bending crease whose edge is pulled taut
            relaxes back to the rest shape (with ``compression_yield``); 0 keeps creases.
        mass_lumping: How the film's mass is shared among the mesh vertices: ``"area"``,
            each vertex carries a third of every triangle around it (lumped mass, what a
            film of even thickness weighs); ``"uniform"``, every vertex the same (MuJoCo
            flexcomp's split, which on this mesh makes the rim and the handles, where the
            cells are small, 1.2-1.6x too heavy for their film; see ``docs/sim.md``).
        handle_profile: Rest shape of each handle loop: ``"tent"``, the rounded side's arc
            narrowing evenly to the sealed top (a curved shell all the way up); ``"flat"``,
            the arc flattened within the first handle row into a strap of two layers
            ``handle_gap`` apart, closing to the seal at the top (a real bag's handle: two
            flat layers, which fold where the tent's curvature would carry load).
        handle_gap: Gap (m) between a flat handle's two layers at its first row; it narrows
            evenly to 0 at the sealed top. Flat handles need the row under the seal still
            more than twice ``radius`` (the layers' contact distance) apart, so that the rest
            shape is free of contact: ``handle_gap / (handle_rows - 1) > 2 * radius``.
        radius: Collision radius of the shell (m).
        friction: Sliding friction of the film on the table.
        spacing: Target edge length around the tube (m).
        row_spacing: Target edge length up the tube (m).

    """

    name: str
    flat_width: float = 0.29
    flat_length: float = 0.52
    gusset_depth: float = 0.145
    handle_length: float = 0.15
    handle_angle: float = 120.0
    rim_band: float = 0.025
    bottom_dome: float = 0.015
    colour: tuple[float, float, float, float] = (0.92, 0.92, 0.90, 0.80)
    pattern: str = "plain"
    pattern_colour: tuple[float, float, float] = (0.2, 0.3, 0.7)
    mass: float = 0.010
    young: float = 2e8
    poisson: float = 0.3
    thickness: float = 5e-5
    handle_thickness: float | None = None
    damping: float = 2e-4
    yield_strain: tuple[float, float] = (0.0, 1e-3)
    compression_yield: float = 0.0
    crease_recovery: float = 0.0
    mass_lumping: str = "area"
    handle_profile: str = "tent"
    handle_gap: float = 0.015
    radius: float = 0.002
    friction: float = 0.6
    spacing: float = 0.028
    row_spacing: float = 0.04

    def __post_init__(self) -> None:
        if self.pattern not in PATTERNS:
            raise ValueError(f"bag {self.name!r}: unknown pattern {self.pattern!r}; choose one of {PATTERNS}")
        if not (0.05 < self.flat_width < 1.0 and self.handle_length < self.flat_length):
            raise ValueError(f"bag {self.name!r}: implausible size {self.flat_width} x {self.flat_length} m")
        if math.pi * self.gusset_depth > 2 * self.flat_width:
            raise ValueError(f"bag {self.name!r}: gusset depth {self.gusset_depth} m exceeds a round tube's")
        if not (self.young > 0 and math.isfinite(self.young)):
            raise ValueError(f"bag {self.name!r}: young must be a finite number > 0 Pa, got {self.young}")
        if not (self.thickness > 0 and math.isfinite(self.thickness)):
            raise ValueError(f"bag {self.name!r}: thickness must be a finite number > 0 m, got {self.thickness}")
        if self.handle_thickness is not None and not (
            self.handle_thickness > 0 and math.isfinite(self.handle_thickness)
        ):
            raise ValueError(f"bag {self.name!r}: handle_thickness must be > 0 m or None, got {self.handle_thickness}")
        if len(self.yield_strain) != 2 or not all(y >= 0 for y in self.yield_strain):
            got = self.yield_strain
            raise ValueError(f"bag {self.name!r}: yield_strain must be (stretching, bending) >= 0, got {got}")
        if not (0 <= self.compression_yield < 0.1):
            raise ValueError(f"bag {self.name!r}: compression_yield must be in [0, 0.1), got {self.compression_yield}")
        if self.compression_yield > 0 and self.yield_strain[0] > 0:
            raise ValueError(
                f"bag {self.name!r}: set either a symmetric stretching yield (yield_strain[0]) "
                "or compression_yield, not both"
            )
        if not (0 <= self.crease_recovery <= 1000):
            raise ValueError(f"bag {self.name!r}: crease_recovery must be in [0, 1000] 1/s, got {self.crease_recovery}")
        if self.mass_lumping not in MASS_LUMPING:
            raise ValueError(
                f"bag {self.name!r}: mass_lumping must be one of {MASS_LUMPING}, got {self.mass_lumping!r}"
            )
        if self.handle_profile not in HANDLE_PROFILES:
            raise ValueError(
                f"bag {self.name!r}: handle_profile must be one of {HANDLE_PROFILES}, got {self.handle_profile!r}"
            )
        steps = max(1, self.handle_rows - 1)  # the gap narrows in these steps to the seal
        last_gap = self.handle_gap / steps  # the row under the seal
        if self.handle_profile == "flat" and not (last_gap > 2 * self.radius and math.isfinite(last_gap)):
            raise ValueError(
                f"bag {self.name!r}: handle_gap {self.handle_gap} m leaves the flat handles' layers "
                f"{last_gap:.4f} m apart under the seal; they must stay more than twice the radius "
                f"({2 * self.radius} m) apart, so handle_gap must exceed {2 * self.radius * steps} m"
            )

    @property
    def handle_rows(self) -> int:
        """Rows of mesh cells up each handle, rim to seal."""
        return max(1, round(self.handle_length / self.row_spacing))

    @property
    def body_height(self) -> float:
        """Height of the rim above the bottom when the bag stands (m)."""
        return self.flat_length - self.handle_length

    def with_film(self, **changes: Any) -> BagSpec:
        """Copy with film or size parameters changed (e.g. ``thickness=2e-5``)."""
        return replace(self, **changes)


BAGS: dict[str, BagSpec] = {
    # The four training bags span the paper's size range; train1 is the smallest, which
    # the paper also evaluates on. The test bag has the size of the largest training bag
    # (train4) and a print no training bag has.
    "train1": BagSpec("train1", flat_width=0.28, flat_length=0.49, gusset_depth=0.14, colour=(0.93, 0.93, 0.91, 0.78)),
    "train2": BagSpec(
        "train2",
        flat_width=0.29,
        flat_length=0.51,
        colour=(0.70, 0.82, 0.95, 0.80),
        pattern="stripes",
        pattern_colour=(0.15, 0.25, 0.60),
    ),
    "train3": BagSpec(
        "train3",
        flat_width=0.29,
        flat_length=0.52,
        colour=(0.97, 0.92, 0.62, 0.80),
        pattern="dots",
        pattern_colour=(0.75, 0.35, 0.10),
    ),
    "train4": BagSpec(
        "train4",
        flat_width=0.30,
        flat_length=0.54,
        gusset_depth=0.15,
        colour=(0.95, 0.78, 0.84, 0.80),
        pattern="checker",
        pattern_colour=(0.55, 0.15, 0.35),
    ),
    "test": BagSpec(
        "test",
        flat_width=0.30,
        flat_length=0.54,
        gusset_depth=0.15,
        colour=(0.96, 0.96, 0.96, 0.78),
        pattern="logo",
        pattern_colour=(0.80, 0.10, 0.10),
    ),
}
"""The named bag set: four training bags and the unseen test bag."""


class UnknownBagError(KeyError):
    """No bag of that name in :data:`BAGS`."""

    def __str__(self) -> str:
        return str(self.args[0])


def get_bag(name: str | BagSpec) -> BagSpec:
    """Look a bag up by name.

    Args:
        name: A key of :data:`BAGS`, or a :class:`BagSpec` (returned unchanged).

    Returns:
        The bag's parameters.

    Raises:
        UnknownBagError: If the name is unknown; the message lists the known names.

    """
    if isinstance(name, BagSpec):
        return name
    if name not in BAGS:
        close = difflib.get_close_matches(name, BAGS, n=1)
        hint = f" Did you mean '{close[0]}'?" if close else ""
        raise UnknownBagError(f"No bag named '{name}'.{hint} Known bags: {', '.join(BAGS)}.")
    return BAGS[name]


@dataclass(frozen=True)
class BagMesh:
    """The generated shell.

    Attributes:
        spec: Parameters it was made from.
        points: ``(N, 3)`` rest-shape vertex positions (m), bag frame: bottom at z = 0,
            centred on the z axis, front panel facing -y, handles over the x = +-A/2 sides.
        elements: ``(T, 3)`` vertex indices per triangle, counter-clockwise from outside.
        labels: ``(N,)`` uint8 :class:`SegClass` value per vertex.
        materials: ``(T,)`` material name per triangle.
        texcoords: ``(N, 2)`` texture coordinates (unrolled perimeter, height).
        rim_ring: Vertex indices of the rim edge loop at the rim height, in order around
            the bag (under the handles too): the boundary of the opening.
        body: ``(T,)`` bool, triangles at or below the rim (tube and bottom); with a fan
            over :attr:`rim_ring` they close a volume (used for containment).
        bottom: Vertex indices of the bottom cap (border included).
        handles: Two arrays of vertex indices, one per handle (x < 0 first).

    """

    spec: BagSpec
    points: np.ndarray
    elements: np.ndarray
    labels: np.ndarray
    materials: tuple[str, ...]
    texcoords: np.ndarray
    rim_ring: np.ndarray
    body: np.ndarray
    bottom: np.ndarray
    handles: tuple[np.ndarray, np.ndarray] = field(repr=False)

    @property
    def nvert(self) -> int:
        """Number of vertices."""
        return len(self.points)

    def lumped_areas(self, elements: np.ndarray | None = None) -> np.ndarray:
        """``(N,)`` film area (m^2) each vertex stands for: a third of each triangle it is in.

        Args:
            elements: Indices of the triangles to count (default: all); a vertex in none
                of them gets 0.

        """
        tri = self.elements if elements is None else self.elements[elements]
        p = self.points
        area = 0.5 * np.linalg.norm(np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]), axis=1)
        out = np.zeros(self.nvert)
        for k in range(3):
            np.add.at(out, tri[:, k], area / 3.0)
        return out

    def edges(self) -> np.ndarray:
        """Unique undirected edges ``(E, 2)`` of the triangles."""
        e = np.concatenate([self.elements[:, [0, 1]], self.elements[:, [1, 2]], self.elements[:, [2, 0]]])
        return np.unique(np.sort(e, axis=1), axis=0)


def _stadium(spec: BagSpec) -> tuple[np.ndarray, np.ndarray, int, int]:
    """Ring of the tube cross-section: a stadium of perimeter ``2 * flat_width``.

    Returns:
        ``(xy, s, n_f, n_r)``: ``(N, 2)`` node positions counter-clockwise from above,
        starting at the front-left end of the front side; their perimeter coordinate;
        segments on the front (and back) side and on each rounded side (even).

    """
    r = spec.gusset_depth / 2
    ls = (spec.flat_width - math.pi * r) / 2  # half length of the straight parts
    half = math.radians(spec.handle_angle) / 2
    # Pieces walked counter-clockwise from the front-left corner c0: (kind, centre x, a0, a1) or line.
    pieces: list[tuple] = [
        ("arc", -ls, math.pi + half, 1.5 * math.pi),
        ("line", (-ls, -r), (ls, -r)),
        ("arc", ls, -0.5 * math.pi, -half),
        ("arc", ls, -half, half),
        ("arc", ls, half, 0.5 * math.pi),
        ("line", (ls, r), (-ls, r)),
        ("arc", -ls, 0.5 * math.pi, math.pi - half),
        ("arc", -ls, math.pi - half, math.pi + half),
    ]

    def length(p: tuple) -> float:
        if p[0] == "arc":
            return r * abs(p[3] - p[2])
        return float(np.hypot(p[2][0] - p[1][0], p[2][1] - p[1][1]))

    def at(p: tuple, t: float) -> tuple[float, float]:
        if p[0] == "arc":
            a = p[2] + t * (p[3] - p[2])
            return (p[1] + r * math.cos(a), r * math.sin(a))
        return (p[1][0] + t * (p[2][0] - p[1][0]), p[1][1] + t * (p[2][1] - p[1][1]))

    sides = [pieces[0:3], pieces[3:4], pieces[4:7], pieces[7:8]]
    front_len = sum(length(p) for p in sides[0])
    side_len = r * 2 * half
    n_f = max(1, round(front_len / spec.spacing))
    n_r = max(2, 2 * round(side_len / spec.spacing / 2))
    xy, s = [], []
    s0 = 0.0
    for side, n in zip(sides, (n_f, n_r, n_f, n_r), strict=True):
        lens = [length(p) for p in side]
        total = sum(lens)
        for k in range(n):
            d = total * k / n
            for p, lp in zip(side, lens, strict=True):
                if d <= lp + 1e-12:
                    xy.append(at(p, d / lp if lp > 0 else 0.0))
                    break
                d -= lp
            s.append(s0 + total * k / n)
        s0 += total
    return np.array(xy), np.array(s), n_f, n_r


def build_mesh(spec: BagSpec | str) -> BagMesh:
    """Generate the bag's shell.

    Args:
        spec: Bag parameters or a registry name.

    Returns:
        The mesh, labels and materials.

    """
    spec = get_bag(spec)
    body_h, rim_w, handle_h = spec.body_height, spec.rim_band, spec.handle_length
    ring_xy, ring_s, n_f, n_r = _stadium(spec)
    ring_n = len(ring_xy)
    perimeter = 2 * spec.flat_width
    total_h = body_h + handle_h

    # Rows of the tube: uniform up to the lower edge of the rim band, then the rim edge.
    n_lo = max(1, round((body_h - rim_w) / spec.row_spacing))
    row_z = np.concatenate([np.linspace(0.0, body_h - rim_w, n_lo + 1), [body_h]])
    top = len(row_z) - 1

    points: list[tuple[float, float, float]] = []
    tex: list[tuple[float, float]] = []
    labels: list[int] = []

    def add(p: tuple[float, float, float], uv: tuple[float, float], label: SegClass) -> int:
        points.append(p)
        tex.append(uv)
        labels.append(int(label))
        return len(points) - 1

    tube = np.empty((ring_n, len(row_z)), dtype=int)
    for k, z in enumerate(row_z):
        lab = SegClass.RIM if k >= top - 1 else SegClass.BAG
        for i in range(ring_n):
            tube[i, k] = add((*ring_xy[i], z), (ring_s[i] / perimeter, z / total_h), lab)

    elements: list[tuple[int, int, int]] = []
    materials: list[str] = []
    body: list[bool] = []

    def quad(corners: tuple[int, int, int, int], mat: str, in_body: bool, flip: bool = False, alt: bool = False):
        # corners: p00, p10 (along the tangent), p11, p01 (upward); CCW seen from outside.
        p00, p10, p11, p01 = corners
        tris = [(p00, p10, p01), (p10, p11, p01)] if alt else [(p00, p10, p11), (p00, p11, p01)]
        for t in tris:
            elements.append((t[0], t[2], t[1]) if flip else t)
            materials.append(mat)
            body.append(in_body)

    for k in range(top):
        mat = RIM_MATERIAL if k == top - 1 else FILM_MATERIAL
        for i in range(ring_n):
            j = (i + 1) % ring_n
            quad((tube[i, k], tube[j, k], tube[j, k + 1], tube[i, k + 1]), mat, True, alt=(i + k) % 2 == 1)

    # Bottom cap: a Coons patch over the four sides of the ring (front, right, back, left).
    ring0 = tube[:, 0]

    def front(i: int) -> int:
        return ring0[i]

    def right(j: int) -> int:
        return ring0[n_f + j]

    def back(i: int) -> int:
        return ring0[n_f + n_r + (n_f - i)]

    def left(j: int) -> int:
        return ring0[(2 * n_f + n_r + (n_r - j)) % ring_n]

    pts = np.array(points)
    cap = np.empty((n_f + 1, n_r + 1), dtype=int)
    for i in range(n_f + 1):
        for j in range(n_r + 1):
            if j == 0:
                cap[i, j] = front(i)
            elif j == n_r:
                cap[i, j] = back(i)
            elif i == 0:
                cap[i, j] = left(j)
            elif i == n_f:
                cap[i, j] = right(j)
            else:
                u, v = i / n_f, j / n_r
                xy = (
                    (1 - v) * pts[front(i)]
                    + v * pts[back(i)]
                    + (1 - u) * pts[left(j)]
                    + u * pts[right(j)]
                    - (1 - u) * (1 - v) * pts[front(0)]
                    - u * (1 - v) * pts[front(n_f)]
                    - (1 - u) * v * pts[back(0)]
                    - u * v * pts[back(n_f)]
                )
                # A shallow dome into the bag: the bottom's imperfection, so that it folds
                # when the bag is pressed flat (a perfectly flat disc never buckles here).
                z = spec.bottom_dome * math.sin(math.pi * u) * math.sin(math.pi * v)
                cap[i, j] = add((xy[0], xy[1], z), (0.5 + xy[0] / perimeter, 0.5 + xy[1] / perimeter), SegClass.BAG)
    for i in range(n_f):
        for j in range(n_r):
            corners = (cap[i, j], cap[i + 1, j], cap[i + 1, j + 1], cap[i, j + 1])
            quad(corners, FILM_MATERIAL, True, flip=True, alt=(i + j) % 2 == 1)

    # Handles: the ring's rounded sides continue upward; each band's front and back halves
    # are sealed together along the top edge, which lies over the side.
    m = n_r
    n_hrows = spec.handle_rows
    half_len = spec.gusset_depth / 2 * math.radians(spec.handle_angle) / 2
    handles = []
    for start in (2 * n_f + n_r, n_f):  # left (x < 0) first
        cols = [(start + j) % ring_n for j in range(m + 1)]
        base = ring_xy[cols]
        xc = base[:, 0].mean()
        sign = math.copysign(1.0, xc)
        top_xy = [(xc + sign * (k / (m // 2) - 0.5) * half_len, 0.0) for k in range(m // 2 + 1)]
        grid = np.empty((m + 1, n_hrows + 1), dtype=int)
        grid[:, 0] = tube[cols, top]
        top_ids: dict[int, int] = {}
        for kh in range(1, n_hrows + 1):
            t = kh / n_hrows
            z = body_h + t * handle_h
            for j in range(m + 1):
                pair = min(j, m - j)
                if spec.handle_profile == "flat":
                    # Flat from the first row up: two layers over the top line, each on its
                    # base point's side of the handle's mid-plane (y = 0; the fold vertex on
                    # it), their gap closing evenly to the seal.
                    gap = spec.handle_gap * (n_hrows - kh) / max(1, n_hrows - 1)
                    layer = 0.0 if j == m // 2 else math.copysign(0.5, base[j][1])
                    xy = np.array([top_xy[pair][0], layer * gap])
                else:
                    xy = (1 - t) * base[j] + t * np.array(top_xy[pair])
                uv = (ring_s[cols[j]] / perimeter, z / total_h)
                if kh < n_hrows:
                    grid[j, kh] = add((xy[0], xy[1], z), uv, SegClass.HANDLE)
                else:
                    if pair not in top_ids:
                        top_ids[pair] = add((xy[0], xy[1], z), uv, SegClass.HANDLE)
                    grid[j, kh] = top_ids[pair]
        for kh in range(n_hrows):
            for j in range(m):
                # Beside the gusset fold the last row must split from the fold vertex, or the
                # front and back triangles there would coincide.
                alt = (j + kh) % 2 == 1 or (kh == n_hrows - 1 and j in (m // 2 - 1, m // 2))
                corners = (grid[j, kh], grid[j + 1, kh], grid[j + 1, kh + 1], grid[j, kh + 1])
                quad(corners, HANDLE_MATERIAL, False, alt=alt)
        handles.append(np.unique(grid[:, 1:]))

    el = np.array(elements, dtype=int)
    return BagMesh(
        spec=spec,
        points=np.array(points, dtype=float),
        elements=el,
        labels=np.array(labels, dtype=np.uint8),
        materials=tuple(materials),
        texcoords=np.array(tex, dtype=float),
        rim_ring=tube[:, top].copy(),
        body=np.array(body),
        bottom=np.unique(cap),
        handles=(handles[0], handles[1]),
    )
