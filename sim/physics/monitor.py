"""Physics fault detection: NaN, runaway strain, runaway speed, solver warnings.

A flex can blow up without a NaN (its state stays finite while edges stretch far past
anything physical), so :class:`PhysicsMonitor` checks the film's strain and the
vertices' speed as well as finiteness, and MuJoCo's own bad-acceleration warning (after
which MuJoCo resets the state by itself). A violated check raises :class:`PhysicsError`
where it is detected; the backend turns it into a ``FAULT`` outcome and restores the
last good state, never returning an exploded bag (dm_control's ``PhysicsError`` idiom).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from sim.physics.scene import Scene


class PhysicsError(RuntimeError):
    """The simulation became invalid (NaN, runaway strain or speed, solver failure)."""


@dataclass(frozen=True)
class MonitorLimits:
    """Thresholds of :class:`PhysicsMonitor`.

    Attributes:
        max_stretch: Largest allowed edge length over rest length. LDPE yields at a few
            percent; 1.5 is far past anything physical.
        min_stretch: Smallest allowed ratio (an edge crushed to a fraction of its length).
        max_speed: Largest allowed vertex speed (m/s); the grippers move at < 2 m/s.
        every: Check every this many steps.

    """

    max_stretch: float = 1.5
    min_stretch: float = 0.05
    max_speed: float = 15.0
    every: int = 10


class PhysicsMonitor:
    """Checks a scene's state for instability.

    Args:
        scene: The scene.
        limits: Thresholds.

    """

    def __init__(self, scene: Scene, limits: MonitorLimits | None = None) -> None:
        self.scene = scene
        self.limits = limits or MonitorLimits()
        self._count = 0
        self._warnings = self._warning_count()
        self.max_stretch_seen = 1.0

    def _warning_count(self) -> int:
        w = self.scene.data.warning
        return int(w[mujoco.mjtWarning.mjWARN_BADQACC].number)

    def rebase(self) -> None:
        """Start afresh from the current state (after a reset, a state restore, a new primitive).

        Accepts the current warning counters (``mj_resetData`` zeroes them) and restarts the
        every-``limits.every``-steps schedule, so that whether a brief spike is seen depends
        on the state and the steps since the rebase, not on what ran before it: a backend
        reused across seeds decides as a fresh one does.
        """
        self._warnings = self._warning_count()
        self._count = 0
        self.max_stretch_seen = 1.0

    def strain(self) -> tuple[float, float]:
        """Largest and smallest edge length / rest length of the bag now."""
        sc = self.scene
        x = sc.positions
        ratio = np.linalg.norm(x[sc.edges[:, 0]] - x[sc.edges[:, 1]], axis=1) / sc.rest_len
        return float(ratio.max()), float(ratio.min())

    def check(self, force: bool = False) -> None:
        """Raise :class:`PhysicsError` if the state is invalid (every ``limits.every`` calls since the last rebase).

        Args:
            force: Check now regardless of the step counter.

        Raises:
            PhysicsError: With the reason and the simulation time.

        """
        self._count += 1
        if not force and self._count % self.limits.every:
            return
        d = self.scene.data
        t = d.time
        if self._warning_count() != self._warnings:
            self._warnings = self._warning_count()
            raise PhysicsError(f"MuJoCo reported a bad acceleration (state reset by MuJoCo) at t={t:.3f} s")
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise PhysicsError(f"non-finite state at t={t:.3f} s")
        hi, lo = self.strain()
        self.max_stretch_seen = max(self.max_stretch_seen, hi)
        if hi > self.limits.max_stretch or lo < self.limits.min_stretch:
            raise PhysicsError(f"runaway strain at t={t:.3f} s: edge length ratio {lo:.2f}..{hi:.2f} of rest")
        v = np.linalg.norm(self.scene.velocities, axis=1).max()
        if v > self.limits.max_speed:
            raise PhysicsError(f"runaway speed at t={t:.3f} s: a bag vertex moves at {v:.1f} m/s")
