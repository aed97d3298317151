"""The control loop: gripper trajectories stepped through the physics, with every check.

:class:`Controller` owns one thing: advancing the simulation while the grippers follow
their targets. Each physics step it polls the cancel token, applies the air and table
friction forces, steps MuJoCo, lets over-pulled grasp layers slip, watches for faults
and, in real-time mode, waits for the wall clock. Motions are checked by the arm model
before they start; failures surface as exceptions (:class:`PlanningError`,
:class:`CancelledError`, :class:`GraspLostError`, :class:`~sim.physics.monitor.PhysicsError`) that the
backend maps to outcomes.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np

from autobag_bt.robot.backend import CancelToken
from sim.physics.air import AirModel, TableFriction
from sim.physics.arms import ArmModel, Gripper, rotation
from sim.physics.film import CompressionYield
from sim.physics.monitor import PhysicsMonitor
from sim.physics.scene import OBJECT_HEIGHT, OBJECT_MASS, Scene

Pose = tuple[np.ndarray, np.ndarray]
"""A TCP pose: position (3,) and rotation matrix (3, 3)."""


REST_SPEED = 0.01
"""Speed (m/s) under which every film vertex must stay for the bag to count as at rest."""
REST_HOLD = 0.3
"""How long (s) the bag must stay under :data:`REST_SPEED` to count as at rest."""


class PlanningError(RuntimeError):
    """A motion is unreachable or would collide; nothing moved."""


class CancelledError(RuntimeError):
    """The cancel token was set."""


class GraspLostError(RuntimeError):
    """A gripper that had to hold the bag or an object lost it."""


def min_jerk(s: float) -> float:
    """Minimum-jerk time scaling of ``s`` in [0, 1]."""
    s = min(1.0, max(0.0, s))
    return s * s * s * (10 - 15 * s + 6 * s * s)


def interpolate(a: Pose, b: Pose, s: float) -> Pose:
    """Pose a fraction ``s`` of the way from ``a`` to ``b`` (straight line, shortest rotation)."""
    pa, ra = a
    pb, rb = b
    rel = ra.T @ rb
    angle = math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1) / 2)))
    if angle < 1e-9:
        rot = rb
    else:
        axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
        n = np.linalg.norm(axis)
        if n < 1e-9:  # 180 degrees: take the eigenvector of rel for eigenvalue 1
            w, v = np.linalg.eigh((rel + rel.T) / 2)
            axis = v[:, int(np.argmax(w))]
        else:
            axis = axis / n
        rot = ra @ rotation(axis, angle * s)
    return pa + (pb - pa) * s, rot


def rotation_angle(a: np.ndarray, b: np.ndarray) -> float:
    """Angle (rad) between two orientations."""
    return math.acos(max(-1.0, min(1.0, (np.trace(a.T @ b) - 1) / 2)))


@dataclass
class StepStats:
    """Counters of one primitive's run."""

    steps: int = 0
    sim_time: float = 0.0
    slipped: dict[str, int] = field(default_factory=lambda: {"left": 0, "right": 0})


class Controller:
    """Steps the scene while the grippers follow targets.

    Args:
        scene: The scene.
        grippers: The two grippers by name.
        arm_model: Kinematic checks of target poses.
        air: Air model.
        friction: Table friction.
        monitor: Fault monitor.
        realtime: Pace the simulation to the wall clock.
        film: The post-buckling film's update, run after every physics step.

    """

    def __init__(
        self,
        scene: Scene,
        grippers: dict[str, Gripper],
        arm_model: ArmModel,
        air: AirModel,
        friction: TableFriction,
        monitor: PhysicsMonitor,
        *,
        realtime: bool = False,
        film: CompressionYield | None = None,
    ) -> None:
        self.scene = scene
        self.film = film
        self.grippers = grippers
        self.arm_model = arm_model
        self.air = air
        self.friction = friction
        self.monitor = monitor
        self.realtime = realtime
        self.cancel: CancelToken | None = None
        self.must_hold: set[str] = set()
        """Grippers whose grasp (bag or object) may not be lost: losing it raises :class:`GraspLostError`."""
        self.stats = StepStats()
        self._wall0 = time.perf_counter()
        self._sim0 = scene.data.time
        self.stop_requested = False
        self.field: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
        """Optional extra force field ``field(x, v) -> (N, 3)`` on the bag (used to prepare initial states)."""
        self.on_step: Callable[[], None] | None = None
        """Optional observer called after every physics step (the motion recorder)."""
        m = scene.model
        supports = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("table", "floor")]
        if min(supports) < 0:
            raise ValueError("the scene has no 'table' or 'floor' geom")
        # Per geom id, padded by one entry for the -1 of a contact's flex side.
        self._object_of_geom = np.full(m.ngeom + 1, -1)
        for k, geoms in enumerate(scene.object_geoms):
            self._object_of_geom[list(geoms)] = k
        self._is_support = np.zeros(m.ngeom + 1, dtype=bool)
        self._is_support[supports] = True

    def begin(self, cancel: CancelToken | None) -> None:
        """Start a primitive: reset the counters and the real-time reference."""
        self.cancel = cancel
        self.stats = StepStats()
        self.must_hold = set()
        self._wall0 = time.perf_counter()
        self._sim0 = self.scene.data.time
        self.stop_requested = False

    # ---------------------------------------------------------------- stepping

    def step(self) -> None:
        """One physics step with forces, slip, fault checks and cancellation."""
        if self.stop_requested or (self.cancel is not None and self.cancel.cancelled):
            raise CancelledError("cancelled")
        sc = self.scene
        m, d = sc.model, sc.data
        for g in self.grippers.values():
            g.drive(m.opt.timestep)
        x, v = sc.positions, sc.velocities
        ob = sc.object_body
        self.friction.object_loads(
            x, d.xpos[ob], d.xmat[ob][:, [2, 5, 8]], OBJECT_HEIGHT, OBJECT_MASS, self.objects_on_film()
        )
        held = 0.0
        if self.friction.params.share_weight:
            held = sum(g.held_weight() for g in self.grippers.values() if g.grasp is not None)
        f = self.air.forces(x, v, m.opt.timestep) + self.friction.forces(x, v, held=held)
        if self.field is not None:
            f = f + self.field(x, v)
        d.qfrc_applied[sc.vert_dof] = f
        mujoco.mj_step(m, d)
        if self.film is not None:
            self.film.apply(m, d)
        for name, g in self.grippers.items():
            if g.grasp is not None:
                lost = g.slip(m.opt.timestep)
                self.stats.slipped[name] += len(lost)
            if name in self.must_hold and g.grasp is None and g.held_object is None:
                raise GraspLostError(f"the {name} gripper lost its grasp")
        self.monitor.check()
        if self.on_step is not None:
            self.on_step()
        self.stats.steps += 1
        self.stats.sim_time = d.time - self._sim0
        if self.realtime:
            ahead = self.stats.sim_time - (time.perf_counter() - self._wall0)
            if ahead > 0.002:
                time.sleep(ahead)

    def objects_on_film(self) -> np.ndarray:
        """``(K,)`` bool: objects standing on the bag's film, by the contacts of the last step.

        An object touching the film and not the table or the floor itself: its weight
        rests on the film, whose friction on the table then holds it back.
        """
        d = self.scene.data
        out = np.zeros(len(self.scene.object_body), dtype=bool)
        if d.ncon == 0:
            return out
        pairs = d.contact.geom[: d.ncon]
        film = (d.contact.flex[: d.ncon] >= 0).any(axis=1)
        obj = self._object_of_geom[pairs].max(axis=1)  # the object in each contact, -1 for none
        out[obj[film & (obj >= 0)]] = True
        out[obj[self._is_support[pairs].any(axis=1) & (obj >= 0)]] = False  # on the table itself
        return out

    def wait(self, duration: float) -> None:
        """Hold every gripper still for ``duration`` seconds."""
        for _ in range(max(1, round(duration / self.scene.model.opt.timestep))):
            self.step()

    def settle(self, max_time: float, speed: float = REST_SPEED, hold: float = REST_HOLD) -> float:
        """Hold every gripper still until the bag is at rest, at most ``max_time`` seconds.

        At rest: no film vertex faster than ``speed`` for ``hold`` seconds in a row. A
        camera sees the bag once it has come to rest, as a robot that waits for the film
        to stop moving would; the fixed waits inside the primitives end long before that
        (a squeezed bag let go moves on for seconds).

        Returns:
            The simulated time waited (s); ``max_time`` (or a step more) if the bag did not
            come to rest.

        """
        dt = self.scene.model.opt.timestep
        waited = still = 0.0
        while waited < max_time:
            self.step()
            waited += dt
            fastest = float(np.linalg.norm(self.scene.velocities, axis=1).max())
            still = still + dt if fastest < speed else 0.0
            if still >= hold:
                break
        return waited

    # ----------------------------------------------------------------- motions

    def poses(self) -> dict[str, Pose]:
        """Current commanded pose of each gripper."""
        return {k: (g.pos, g.rot) for k, g in self.grippers.items()}

    def check(self, targets: dict[str, Pose]) -> None:
        """Raise :class:`PlanningError` if the arm model refuses these poses (others kept)."""
        full = self.poses()
        full.update(targets)
        reason = self.arm_model.check(full)
        if reason is not None:
            raise PlanningError(reason)

    def follow(
        self,
        path: Callable[[float], dict[str, Pose]],
        duration: float,
        stop: Callable[[], bool] | None = None,
    ) -> float:
        """Track a time-parametrised path of targets.

        Args:
            path: Targets at time ``t`` in ``[0, duration]``.
            duration: Length of the path (s).
            stop: Checked every step; when true the motion ends where it is.

        Returns:
            The time (s) the motion ran.

        """
        dt = self.scene.model.opt.timestep
        n = max(1, math.ceil(duration / dt))
        t = 0.0
        for i in range(1, n + 1):
            t = min(duration, i * dt)
            for arm, (p, r) in path(t).items():
                self.grippers[arm].set_target(p, r)
            self.step()
            if stop is not None and stop():
                break
        return t

    def move(
        self,
        targets: dict[str, Pose],
        speed: float = 0.5,
        angular_speed: float = 2.0,
        min_time: float = 0.15,
        stop: Callable[[], bool] | None = None,
    ) -> float:
        """Move grippers in straight lines (min-jerk timing) to targets, all arriving together.

        Args:
            targets: Final TCP pose per gripper (the others stay).
            speed: Peak-average linear speed (m/s).
            angular_speed: Average angular speed (rad/s).
            min_time: Shortest duration (s).
            stop: Optional early-stop condition, checked every step.

        Returns:
            The time (s) the motion ran.

        Raises:
            PlanningError: If a target or the midpoint is refused by the arm model.

        """
        start = {k: (self.grippers[k].pos, self.grippers[k].rot) for k in targets}
        self.check(targets)
        self.check({k: interpolate(start[k], targets[k], 0.5) for k in targets})
        duration = min_time
        for k, (p, r) in targets.items():
            duration = max(
                duration,
                float(np.linalg.norm(p - start[k][0])) / speed,
                rotation_angle(start[k][1], r) / angular_speed,
            )

        def path(t: float) -> dict[str, Pose]:
            s = min_jerk(t / duration)
            return {k: interpolate(start[k], targets[k], s) for k in targets}

        return self.follow(path, duration, stop)
