"""Air and table friction: the forces MuJoCo does not give a thin film.

MuJoCo has no air, yet the paper's primitives rely on it: a shaken bag billows open and
a bag pressed down mouth first inflates (Method, Action Primitives: Compress). This
module adds two external force fields on the bag's vertices, written into
``qfrc_applied`` every step (``docs/sim.md`` has the derivation and the parameters):

* :class:`AirModel`: quadratic *drag* on every triangle along its normal (a falling
  sheet of 23 g/m2 reaches ~0.6 m/s, as film does), and an *inflation pressure*: the
  gauge pressure of air rammed into the mouth, ``0.5 rho max(0, v_mouth . n_mouth)^2``
  times a gain, held as trapped air that leaks with a time constant; it pushes every
  body triangle outward along its normal.
* :class:`TableFriction`: Coulomb-capped viscous friction between film and table. The
  bag's contacts are MuJoCo *passive* contacts (a penalty force outside the constraint
  solver, 2-3x faster with self-collision), which are frictionless; this puts the
  friction back: each vertex resting on the table is slowed tangentially, by at most
  ``mu`` times its normal load (its weight and the press of a pinning finger); an object
  standing on the film adds the friction of its weight, braking the film under it as
  the object's mass (:meth:`TableFriction.forces`).

Forces are explicit; both fields limit themselves so that they can never reverse a
vertex's velocity within one step, except the object brake, which is sized for the
object's mass and acts only while the object touches the film it loads (the contact
makes the two move as one).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sim.physics.bag import BagMesh
from sim.physics.geometry import opening


@dataclass(frozen=True)
class AirParams:
    """Air model parameters.

    Attributes:
        density: Air density (kg/m^3).
        drag_coefficient: Normal drag coefficient of a film element (a flat plate: ~1.2).
        ram_gain: Multiplier on the dynamic pressure rammed into the mouth. 1 is the
            stagnation pressure; more stands for the air a real bag scoops while it
            crumples, which a 3 cm mesh cannot.
        leak_time: Time constant (s) of the trapped air's pressure decay.
        max_pressure: Upper bound of the gauge pressure (Pa).
        min_mouth_area: Mouth area (m^2) below which the mouth counts as closed (no ram).

    """

    density: float = 1.2
    drag_coefficient: float = 1.2
    ram_gain: float = 3.0
    leak_time: float = 0.4
    max_pressure: float = 4.0
    min_mouth_area: float = 2e-4


class AirModel:
    """Drag and inflation pressure on the bag shell.

    Args:
        mesh: The bag shell (its triangles, rim ring and body triangles are used).
        vertex_mass: Mass (kg) of every vertex, or ``(N,)`` each vertex's.
        params: Parameters.

    """

    def __init__(self, mesh: BagMesh, vertex_mass: float | np.ndarray, params: AirParams | None = None) -> None:
        self.params = params or AirParams()
        self.mesh = mesh
        self.vertex_mass = vertex_mass
        # Mass of each triangle's three corners (what the drag limit below may stop).
        self._corner_mass: float | np.ndarray = (
            3 * vertex_mass if np.ndim(vertex_mass) == 0 else np.asarray(vertex_mass)[mesh.elements].sum(axis=1)
        )
        self.elements = mesh.elements
        n, t = mesh.nvert, len(mesh.elements)
        # Scatter matrices: a third of each triangle's force to each of its corners.
        self._scatter = np.zeros((n, t))
        for k in range(3):
            self._scatter[mesh.elements[:, k], np.arange(t)] += 1.0 / 3.0
        self._body_scatter = self._scatter[:, mesh.body]
        self.rim = mesh.rim_ring
        self.pressure = 0.0
        """Current gauge pressure inside the bag (Pa)."""
        self.enabled = True

    def reset(self) -> None:
        """Forget trapped air."""
        self.pressure = 0.0

    def mouth(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Centre, outward unit normal and area of the opening (see :func:`sim.physics.geometry.opening`)."""
        return opening(x, self.mesh)

    def forces(self, x: np.ndarray, v: np.ndarray, dt: float) -> np.ndarray:
        """Forces on every vertex for this step.

        Args:
            x: ``(N, 3)`` vertex positions.
            v: ``(N, 3)`` vertex velocities.
            dt: Time step (s).

        Returns:
            ``(N, 3)`` forces (N).

        """
        if not self.enabled:
            return np.zeros_like(x)
        p = self.params
        el = self.elements
        a, b, c = x[el[:, 0]], x[el[:, 1]], x[el[:, 2]]
        cross = np.cross(b - a, c - a)
        area2 = np.linalg.norm(cross, axis=1)
        n = cross / np.maximum(area2, 1e-12)[:, None]
        area = 0.5 * area2
        vc = (v[el[:, 0]] + v[el[:, 1]] + v[el[:, 2]]) / 3.0
        vn = np.einsum("ij,ij->i", vc, n)
        drag = 0.5 * p.density * p.drag_coefficient * area * np.abs(vn) * vn
        # Never more than what stops the element's normal motion within one step.
        limit = 0.5 * self._corner_mass * np.abs(vn) / dt
        drag = np.clip(drag, -limit, limit)
        fe = -drag[:, None] * n

        centre, nm, marea = self.mouth(x)
        if marea > p.min_mouth_area:
            vm = v[self.rim].mean(axis=0)
            inflow = max(0.0, float(np.dot(vm, nm)))
            ram = p.ram_gain * 0.5 * p.density * inflow**2
        else:
            ram = 0.0
        self.pressure = min(p.max_pressure, max(ram, self.pressure * math.exp(-dt / p.leak_time)))
        f = self._scatter @ fe
        if self.pressure > 1e-6:
            # p * area * n on each body triangle: half the cross product is area * n.
            f += self._body_scatter @ (0.5 * cross[self.mesh.body] * self.pressure)
        return f


@dataclass(frozen=True)
class FrictionParams:
    """Film-table friction parameters.

    Attributes:
        mu: Coulomb friction coefficient of film on the table.
        relax_time: Time (s) in which friction stops a sliding vertex when the Coulomb
            limit allows (the stiffness of this "static" friction; >= 2 steps).
        band: Height (m) above the flex radius within which a vertex touches the table.
        share_weight: Normal load of the touching vertices: ``True`` shares the bag's weight
            that the grippers do not carry among them (the walls of a standing bag rest on
            its bottom, the upper layer of a lying bag on the lower); ``False`` gives each
            only its own weight, which for a standing bag is about a tenth of ``m g``.

    """

    mu: float = 0.6
    relax_time: float = 0.02
    band: float = 0.0015
    share_weight: bool = False


class TableFriction:
    """Friction of the bag on the table top (z = 0 inside the table's footprint).

    Args:
        radius: Flex radius (m): a vertex at this height rests on the table.
        vertex_mass: Mass (kg) of every vertex, or ``(N,)`` each vertex's.
        half_extent: Half sizes ``(x, y)`` of the table top (m).
        params: Parameters.
        floor: Height (m) of the floor below the table.

    """

    def __init__(
        self,
        radius: float,
        vertex_mass: float | np.ndarray,
        half_extent: tuple[float, float],
        params: FrictionParams | None = None,
        floor: float = -0.75,
    ) -> None:
        self.params = params or FrictionParams()
        self.radius = radius
        self.vertex_mass = vertex_mass
        self.half = half_extent
        self.floor = floor
        self.extra_normal: np.ndarray | None = None
        """Optional ``(N,)`` additional normal load (N) per vertex, e.g. from a pinning finger."""
        self.load: np.ndarray | None = None
        """``(N,)`` weight (N) of objects standing on the film, per vertex under them (:meth:`object_loads`).

        It brakes the loaded vertices' common motion as the objects' mass (:meth:`forces`)."""

    def touching(self, x: np.ndarray) -> np.ndarray:
        """``(N,)`` bool: vertices resting on the table top (or on the floor, if the bag fell off)."""
        on_table = (
            (x[:, 2] < self.radius + self.params.band)
            & (np.abs(x[:, 0]) <= self.half[0])
            & (np.abs(x[:, 1]) <= self.half[1])
        )
        return on_table | (x[:, 2] < self.floor + self.radius + self.params.band)

    def object_loads(
        self,
        x: np.ndarray,
        centres: np.ndarray,
        axes: np.ndarray,
        length: float,
        mass: float,
        on_film: np.ndarray | None = None,
    ) -> None:
        """Set :attr:`load` from objects resting on the film: each one's weight over the vertices under it.

        Args:
            x: ``(N, 3)`` vertex positions.
            centres: ``(K, 3)`` object centres.
            axes: ``(K, 3)`` unit object axes.
            length: Object length (m).
            mass: Object mass (kg).
            on_film: ``(K,)`` bool, objects whose weight rests on the film: touching it and
                not the table or floor themselves (a bottle at its known pose loads no film
                lying beside it, a falling one none under it). ``None``: every object low
                enough.

        """
        load = np.zeros(len(x))
        low = x[:, 2] < self.radius + 0.015
        for k, (c, a) in enumerate(zip(centres, axes, strict=True)):
            if c[2] > length / 2 + 0.03:  # held or falling, not resting on the bottom
                continue
            if on_film is not None and not on_film[k]:
                continue
            rel = x[:, :2] - c[:2]
            axis = a[:2]
            s = np.clip(rel @ axis, -length / 2 * np.linalg.norm(axis), length / 2 * np.linalg.norm(axis))
            d = np.linalg.norm(rel - np.outer(s, axis / max(np.linalg.norm(axis), 1e-9)), axis=1)
            under = low & (d < 0.03)
            if under.any():
                load[under] += mass * 9.81 / under.sum()
        self.load = load

    def forces(self, x: np.ndarray, v: np.ndarray, gravity: float = 9.81, held: float = 0.0) -> np.ndarray:
        """Tangential friction forces on every vertex for this step.

        Args:
            x: ``(N, 3)`` vertex positions.
            v: ``(N, 3)`` vertex velocities.
            gravity: Gravitational acceleration (m/s^2).
            held: Weight (N) of film the grippers carry, from their ties' pull (with
                :attr:`FrictionParams.share_weight`, the rest of the bag's weight, between
                none and all of it, rests on the touching vertices).

        """
        f = np.zeros_like(x)
        on = self.touching(x)
        if not on.any():
            return f
        p = self.params
        vt = v[on, :2]
        speed = np.linalg.norm(vt, axis=1)
        scalar = np.ndim(self.vertex_mass) == 0
        mass = self.vertex_mass if scalar else np.asarray(self.vertex_mass)[on]
        normal = np.full(len(vt), self.vertex_mass * gravity) if scalar else mass * gravity
        if self.extra_normal is not None:
            normal = normal + self.extra_normal[on]
        viscous = mass / p.relax_time * speed
        mag = np.minimum(viscous, p.mu * normal)
        f[on, :2] = -vt * (mag / np.maximum(speed, 1e-9))[:, None]
        load = self.load[on] if self.load is not None else None
        if load is not None and load.sum() > 0.0:
            # An object resting on the film presses it onto the table with its weight, and
            # that friction stops the object too: the film under it is held to it by their
            # contact. So it brakes the loaded vertices' common motion (weighted by load) as
            # it would the mass carried, stopping it in relax_time at most, capped at mu
            # times the load. Braked as the vertices' own few mg instead, a bag holding
            # bottles would be held back by millinewtons where Coulomb allows most of a
            # newton (docs/sim.md, "Solver and contacts").
            f[on, :2] -= self._common_brake(vt, float(load.sum()), gravity, share=load)
        if p.share_weight:
            # The rest of the bag's weight (less what the grippers carry) reaches the table
            # through the touching vertices too: the walls of a standing bag rest on its
            # bottom. That load moves with the film it carries, so its friction acts on the
            # touching vertices' common motion (stopping it in relax_time at most, as for
            # the mass carried); per vertex, a force that large would make them chatter.
            weight = self.vertex_mass * len(x) * gravity if scalar else float(np.sum(self.vertex_mass)) * gravity
            own = len(vt) * self.vertex_mass * gravity if scalar else float(mass.sum()) * gravity
            # The ties' pull also carries the film's inertia while the grippers swing it; no
            # more than the bag's weight can rest on the table however they pull.
            extra = weight - min(max(held, 0.0), weight) - own
            if extra > 0.0:
                f[on, :2] -= self._common_brake(vt, extra, gravity)
        return f

    def _common_brake(self, vt: np.ndarray, load: float, gravity: float, share: np.ndarray | None = None) -> np.ndarray:
        """Forces that brake the common motion of film carrying ``load`` (N) as the mass it stands for.

        The common motion is the mean of ``vt`` (``(n, 2)`` tangential velocities),
        weighted by ``share`` (``(n,)``, e.g. each vertex's part of an object's weight;
        ``None``: evenly). It is stopped in ``relax_time`` at most, by at most ``mu *
        load``, shared among the vertices in the same proportions.

        Returns:
            ``(n, 2)`` forces, or ``(2,)`` for every vertex alike when ``share`` is ``None``.
        """
        p = self.params
        mean = vt.mean(axis=0) if share is None else (share[:, None] * vt).sum(axis=0) / load
        s = float(np.linalg.norm(mean))
        if s <= 1e-9:
            return np.zeros(2)
        total = min(load / gravity / p.relax_time * s, p.mu * load)
        if share is None:
            return mean / s * (total / len(vt))
        return np.outer(share / load, mean / s * total)
