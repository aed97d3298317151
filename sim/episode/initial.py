"""Seeded initial bag states for the paper's three tiers (Experiments, Protocol).

The paper starts each trial by "compressing and then adjusting" the bag into a tier:

* Tier 1: upward-facing, rim recognisable, small opening. Made here by standing the bag
  and squeezing its rim's front and back together, then letting go.
* Tier 2: expanded, slightly wrinkled, lying sideways. Made by laying the bag on its front
  or back, pressing it flat and letting go.
* Tier 3: compressed, handles possibly hidden. Made from a lying bag pressed flat, picked
  up by a random spot and dropped, then pushed together from its outline towards its
  centre by a smooth random force field.

Pose (yaw, offset), which face it lies on and the random fields all come from the seed,
so a seed fixes the trial. Each recipe runs ~2-3 s of simulated time with self-collision.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from sim.physics.world import Physics

Field = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""An extra force field ``field(x, v) -> (N, 3)`` on the bag's vertices (N)."""


def _rz(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rx(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _place(points: np.ndarray, rot: np.ndarray, offset: np.ndarray, radius: float) -> np.ndarray:
    p = points @ rot.T
    p[:, :2] -= p[:, :2].mean(axis=0)
    p[:, :2] += offset
    p[:, 2] -= p[:, 2].min() - radius - 5e-4
    return p


def _run(physics: Physics, duration: float, field: Field | None = None) -> None:
    """Step for ``duration`` with an optional extra force field ``field(x, v) -> (N, 3)``."""
    ctl = physics.ctl
    ctl.field = field
    try:
        ctl.wait(duration)
    finally:
        ctl.field = None


def _mass_ratio(physics: Physics) -> np.ndarray:
    """``(N, 1)`` each vertex's mass over the mean; all ones with ``mass_lumping="uniform"``.

    The recipes' fields are written for vertices of one mass, the mean. Tier 1's squeeze
    and tier 2's press push with their forces as written, and only their damping terms are
    multiplied by this, so that they brake every vertex at the same rate (a damping written
    for the mean mass is explicitly unstable on the lightest vertices: ``c dt / m`` far
    above 2).

    Tier 3's hands (the press before it, the lift by a spot, the gather) are multiplied
    whole by this (:func:`_scaled`): fields of accelerations, which move every vertex,
    light rim or heavy wall, as they would move one of the mean mass. Why each recipe is
    scaled as it is: ``docs/sim.md``, "Mass, lumped by area".
    """
    sc = physics.scene
    if sc.mesh.spec.mass_lumping == "uniform":
        return np.ones((sc.mesh.nvert, 1))
    return (sc.vertex_mass / sc.vertex_mass.mean())[:, None]


def _scaled(field: Field, scale: np.ndarray) -> Field:
    """``field`` with every vertex's force multiplied by ``scale`` (``(N, 1)``)."""

    def scaled(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        return field(x, v) * scale

    return scaled


def _press(height_end: float, duration: float, rate: np.ndarray, k: float = 0.5) -> Field:
    """A force field like a board lowered onto the bag to ``height_end`` over ``duration``.

    ``rate``: each vertex's damping scale, ``(N, 1)`` (:func:`_mass_ratio`, or ones
    where the whole field is scaled). The board's clock counts 5 ms a call while the
    scene steps 10 ms, so it comes down at half the rate ``duration`` names: in the
    recipes' 1 s run it reaches a sixth of the film's starting top height, not ``height_end``.
    """
    state = {"t": 0.0, "z0": None}

    def field(x: np.ndarray, v: np.ndarray) -> np.ndarray:
        if state["z0"] is None:
            state["z0"] = float(x[:, 2].max())
        state["t"] += 0.005
        h = max(height_end, state["z0"] * (1 - state["t"] / duration))
        f = np.zeros_like(x)
        up = x[:, 2] > h
        f[up, 2] = -(x[up, 2] - h) * k - 0.002 * rate[up, 0] * v[up, 2]
        return f

    return field


def initial_state(physics: Physics, tier: int, rng: np.random.Generator, strength: float = 1.0) -> None:
    """Put the bag into a seeded initial state of ``tier`` and let it settle.

    Args:
        physics: The cell (its scene at the model's reference state).
        tier: 1, 2 or 3.
        rng: The trial's random generator.
        strength: How hard to adjust (1: the plain recipe). The reset raises it when
            the tier classifier says a state missed its tier: tier 1 squeezes the mouth
            harder, tier 3 pushes the crumpled bag together harder.

    """
    sc = physics.scene
    mesh = sc.mesh
    r = mesh.spec.radius
    yaw = float(rng.uniform(-math.pi, math.pi))
    offset = rng.uniform(-0.04, 0.04, size=2)
    rest = mesh.points
    rate = _mass_ratio(physics)
    if tier == 1:
        sc.set_positions(_place(rest, _rz(yaw), offset, r))
        depth_axis = _rz(yaw)[:, 1]  # rest y: front (-) to back (+)
        # Squeeze the upper body front to back (more towards the rim), like a hand pressing
        # the mouth into a slit; the handles are left alone.
        h = mesh.spec.body_height
        upper = np.flatnonzero((rest[:, 2] > 0.4 * h) & (rest[:, 2] <= h + 1e-9))
        weight = ((rest[upper, 2] - 0.4 * h) / (0.6 * h))[:, None]
        squeeze = float(rng.uniform(0.5, 0.8)) * strength

        def field(x: np.ndarray, v: np.ndarray) -> np.ndarray:
            f = np.zeros_like(x)
            c = x[upper].mean(axis=0)
            along = (x[upper] - c) @ depth_axis
            pull = (-squeeze * along)[:, None] * depth_axis[None, :]
            f[upper] = 0.02 * weight * pull - 0.0005 * rate[upper] * v[upper]
            return f

        _run(physics, 0.8, field)
        _run(physics, 1.0)
        return
    face = math.pi / 2 if rng.random() < 0.5 else -math.pi / 2  # lie on the front or on the back
    sc.set_positions(_place(rest, _rz(yaw) @ _rz(math.pi / 2) @ _rx(face), offset, r))
    if tier == 2:
        _run(physics, 1.0, _press(0.012, 0.6, rate))
    else:
        # Tier 3's fields move every vertex at the same acceleration (see _mass_ratio).
        accel, rate = rate, np.ones_like(rate)
        _run(physics, 1.0, _scaled(_press(0.012, 0.6, rate), accel))
        # Picked up by a random spot and dropped: the bag lands crumpled.
        x0 = sc.positions
        spot = x0[int(rng.integers(len(x0)))]
        patch = np.linalg.norm(x0 - spot, axis=1) < 0.05
        lift_to = np.array([spot[0] * 0.5, spot[1] * 0.5, float(rng.uniform(0.35, 0.5))])
        clock = {"t": 0.0}

        def hold(x: np.ndarray, v: np.ndarray) -> np.ndarray:
            clock["t"] += sc.model.opt.timestep
            t = clock["t"]
            s = min(1.0, t / 0.8)
            target = spot + (lift_to - spot) * (s * s * (3 - 2 * s))
            f = np.zeros_like(x)
            f[patch] = 1.0 * (target - x[patch]) - 0.02 * rate[patch] * v[patch]
            return f

        _run(physics, 1.2, _scaled(hold, accel))
        # Pushed together from its outline towards its centre: compressed, as the
        # paper's example of a tier-3 state.
        k = 0.003 * strength * float(rng.uniform(0.8, 1.2))  # ~0.6 mN a vertex at 20 cm, like tier 1's squeeze

        def gather(x: np.ndarray, v: np.ndarray) -> np.ndarray:
            f = np.zeros_like(x)
            c = x[:, :2].mean(axis=0)
            f[:, :2] = -k * (x[:, :2] - c) - 0.0005 * rate * v[:, :2]
            return f

        _run(physics, 0.8 * strength, _scaled(gather, accel))
    _run(physics, 0.8)
