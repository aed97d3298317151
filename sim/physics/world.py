"""The simulated cell as one object: the physics in dm_control's terms.

:class:`Physics` owns the MuJoCo scene of one bag and everything that acts on it each
step (grippers, air, table friction, the fault monitor, the controller that steps
them), the per-phase settings (self-collision, time step), and the cell's geometric
ground truth. It knows nothing of primitives' outcomes, snapshots or the overhead
camera's frames: the backend adapter (:mod:`sim.backend`) does that, and the episode
(:mod:`sim.episode`) makes initial states on it.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np

from autobag_bt.primitives import Arm, Lift
from sim.physics import geometry
from sim.physics.air import AirModel, AirParams, FrictionParams, TableFriction
from sim.physics.arms import ARMS, HOME, FloatingArms, GripParams, Gripper, tool_frame
from sim.physics.bag import BagSpec
from sim.physics.control import Controller
from sim.physics.film import CompressionYield
from sim.physics.monitor import MonitorLimits, PhysicsMonitor
from sim.physics.scene import TABLE_SIZE, TIMESTEP, build_scene

SELF_COLLISION_POLICIES = ("auto", "always", "never")
"""``always``: the film collides with itself in every phase; ``auto``: only in
:data:`SELF_COLLISION_PHASES`; ``never``."""
SELF_COLLISION_PHASES = frozenset(
    {
        "Compress",
        "Flip",
        "Dilate",
        "PinPull",
        "InsertObjects",
        "SideInsert",
        "HandleFling",
        "HeldInsert",
        "Lift",
        "settle",
    }
)
"""Primitives (and settling) during which, under the ``auto`` policy, the film collides
with itself: whenever the opening or the layers' order matters."""
CONTACT_TIMESTEP = 5e-3
"""Physics step (s) of primitives whose fingers push or press the film."""
CONTACT_PHASES = frozenset({"Dilate"})
"""Primitives stepped at :data:`CONTACT_TIMESTEP`."""
_SELFCOLLIDE_ON = 4  # mjFLEXSELF_AUTO


class Physics:
    """One bag on the table, two grippers, two objects, and the models that step them.

    Args:
        spec: The bag.
        friction: Table friction parameters.
        realtime: Pace the simulation to the wall clock.
        self_collision: One of :data:`SELF_COLLISION_POLICIES`.
        air: Air model parameters.
        grip: Grasp parameters.
    """

    def __init__(
        self,
        spec: BagSpec,
        *,
        friction: FrictionParams | None = None,
        realtime: bool = False,
        self_collision: str = "always",
        air: AirParams | None = None,
        grip: GripParams | None = None,
    ) -> None:
        if self_collision not in SELF_COLLISION_POLICIES:
            raise ValueError(f"self_collision must be one of {SELF_COLLISION_POLICIES}, got {self_collision!r}")
        self.spec = spec
        self.self_collision = self_collision
        self.scene = build_scene(spec)
        m = self.scene.model
        # mass_lumping="uniform": the friction and air models see one vertex mass, the
        # flexcomp's even split, as the film itself does; "area": each vertex's own.
        uniform = spec.mass_lumping == "uniform"
        self.vertex_mass: float | np.ndarray = (
            float(m.body_mass[self.scene.vert_body[0]]) if uniform else self.scene.vertex_mass
        )
        self.air = AirModel(self.scene.mesh, self.vertex_mass, air)
        self.friction = TableFriction(spec.radius, self.vertex_mass, (TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2), friction)
        self.grippers = {a: Gripper(a, self.scene, grip or GripParams()) for a in ARMS}
        self.monitor = PhysicsMonitor(self.scene, MonitorLimits())
        self.arm_model = FloatingArms()
        film = CompressionYield(m, self.scene.flexes, spec.crease_recovery) if spec.compression_yield > 0 else None
        self.ctl = Controller(
            self.scene,
            self.grippers,
            self.arm_model,
            self.air,
            self.friction,
            self.monitor,
            realtime=realtime,
            film=film,
        )
        self.timestep_scale = 1.0
        """Factor on every phase's step (the backend lowers it to run a faulted primitive again)."""

    @property
    def film(self) -> CompressionYield | None:
        """The post-buckling update the controller runs after every step, or ``None`` for the linear membrane."""
        return self.ctl.film

    # ---------------------------------------------------------------- state

    def clear(self) -> None:
        """Back to the model's reference state, grippers home and open, settling phase."""
        sc = self.scene
        m, d = sc.model, sc.data
        mujoco.mj_resetData(m, d)
        m.opt.timestep = TIMESTEP
        for g in self.grippers.values():
            g.grasp = None
            g.held_object = None
            g.closed = False
            g._free_slots = list(sc.grasp_eq[g.name])
            g.set_finger_contacts(False)
            g.teleport(np.array(HOME[g.name]), tool_frame(0.0))
        self.air.reset()
        self.friction.extra_normal = None
        mujoco.mj_forward(m, d)
        self.monitor.rebase()  # mj_resetData zeroed MuJoCo's warning counters
        self.ctl.begin(None)
        self.set_phase("settle")

    def set_phase(self, phase: str) -> None:
        """Self-collision and time step for ``phase`` (a primitive's kind, or ``"settle"``)."""
        m = self.scene.model
        policy = self.self_collision
        on = policy == "always" or (policy == "auto" and phase in SELF_COLLISION_PHASES)
        m.flex_selfcollide[list(self.scene.flexes)] = _SELFCOLLIDE_ON if on else 0
        # InsertObjects refines the step itself around each drop (sim.skills.insertion.DROP_TIMESTEP).
        # Settling keeps the finer step while objects are in the bag (a held bag swings on).
        if phase in (Lift.kind, "settle") and self.objects_in_bag() > 0 or phase in CONTACT_PHASES:
            m.opt.timestep = CONTACT_TIMESTEP * self.timestep_scale
        else:
            m.opt.timestep = TIMESTEP * self.timestep_scale

    def teleport_home(self) -> None:
        """Open both grippers and put them home at once (when moving them there failed)."""
        for g in self.grippers.values():
            g.open()
            g.teleport(np.array(HOME[g.name]), tool_frame(0.0))
        mujoco.mj_forward(self.scene.model, self.scene.data)

    def holding(self) -> frozenset[Arm]:
        """The grippers holding the bag now."""
        return frozenset(Arm(a) for a, g in self.grippers.items() if g.grasp is not None)

    # ---------------------------------------------------------- ground truth

    def objects_in_bag(self) -> int:
        """Objects whose centre is inside the bag (body closed by a lid over the rim)."""
        x = self.scene.positions
        return int(geometry.inside_bag(self.scene.object_positions(), x, self.scene.mesh).sum())

    def bag_lifted(self) -> bool:
        """Whether every bag vertex is off the table."""
        return bool(self.scene.positions[:, 2].min() > self.spec.radius + 0.005)

    def bag_in_workspace(self) -> bool:
        """Whether the bag's centre lies over the table."""
        c = self.scene.positions[:, :2].mean(axis=0)
        return bool(abs(c[0]) <= TABLE_SIZE[0] / 2 and abs(c[1]) <= TABLE_SIZE[1] / 2)

    def bag_state(self, width: int, height: int) -> dict[str, Any]:
        """Geometric ground truth of the bag now; pixel measures at a ``width x height`` overhead frame."""
        x = self.scene.positions
        centre, normal, area = geometry.opening(x, self.scene.mesh)
        return {
            "opening_centre": centre,
            "opening_normal": normal,
            "opening_area_m2": area,
            "rim_hull_px": geometry.rim_hull_px(x, self.scene.mesh, width, height),
            "bag_area_px": int(geometry.bag_mask(x, self.scene.mesh, width, height).sum()),
            "height_m": float(x[:, 2].max()),
            "objects_in_bag": self.objects_in_bag(),
            "lifted": self.bag_lifted(),
            "on_table": self.bag_in_workspace() and bool(x[:, 2].min() > -0.01),
        }
