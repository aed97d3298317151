"""The MuJoCo backend: the simulated AutoBag cell behind the :class:`autobag_bt.robot.backend.Backend` protocol.

Registered as backend ``mujoco`` (``pyproject.toml`` entry point). It owns one scene
(:mod:`sim.scene`) for one bag, renders the overhead camera through
:class:`sim.render.SceneRenderer`, and executes every primitive physically
(:mod:`sim.skills`). It also implements :class:`autobag_bt.robot.capabilities.GroundTruth`, so trials
on it are judged automatically.

Trials are seeded: :meth:`MujocoBackend.reset` builds the initial bag state of one of the
paper's tiers from the seed alone (same seed, same trial). Physics faults never escape:
the state from before the primitive is restored and, unless it was cancelled, it is run
once more at half the time step; if that faults too, the primitive returns ``FAULT`` with
that state restored.
"""

from __future__ import annotations

import contextlib
import copy
import time
from typing import Any

import mujoco
import numpy as np

from autobag_bt.primitives import Arm, InsertObjects, Lift, Primitive
from autobag_bt.robot.backend import BagCalibration, CancelToken, Observation, Outcome, OutcomeStatus
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.workspace import Workspace
from sim import metrics
from sim.air import AirModel, AirParams, FrictionParams, TableFriction
from sim.arms import ARMS, HOME, FloatingArms, GripParams, Gripper, tool_frame
from sim.bag import BagSpec, get_bag
from sim.control import CancelledError, Controller, GraspLostError, PlanningError
from sim.monitor import MonitorLimits, PhysicsError, PhysicsMonitor
from sim.scene import PERCEPTION_RESOLUTION, TABLE_SIZE, TIMESTEP, build_scene, camera_model
from sim.skills import SELF_COLLISION_PHASES, MissedGraspError, SkillContext, skill_for

SELF_COLLISION_POLICIES = ("auto", "always", "never")
"""``auto``: self-collision only in :data:`sim.skills.SELF_COLLISION_PHASES`."""
TIERS = (1, 2, 3)
"""The paper's initial-state tiers (Experiments, Protocol)."""
FRICTION_MODELS = {"own": FrictionParams(), "shared": FrictionParams(share_weight=True)}
"""Named table-friction models (``--option friction=NAME``): ``own``, the default, caps each
touching vertex at ``mu`` times its own weight; ``shared`` adds the rest of the bag's weight
(see :class:`sim.air.FrictionParams`)."""
REST_MAX = 3.0
"""Longest wait (simulated s) after a primitive for the bag to come to rest before the next picture."""
RESET_REST_MAX = 8.0
"""Longest wait (simulated s) for a new initial state to come to rest before its tier is checked."""
CONTACT_TIMESTEP = 5e-3
"""Physics step (s) of primitives whose fingers push or press the film."""
CONTACT_PHASES = frozenset({"Dilate"})
FAULT_RETRY_TIMESTEP_SCALE = 0.5
"""A primitive that faults is run once more from the restored state with every physics step
(phase steps and the insertion's drop step) scaled by this. Its blow-ups are those of an
explicit step, not of the motion: repeated from the same state the same fault came back
every time (tier-3 seed 8's Compress, 15 times in one trial), and at 5 ms it ran through."""
_SELFCOLLIDE_ON = 4  # mjFLEXSELF_AUTO


def _parse_resolution(value: Any) -> tuple[int, int]:
    if isinstance(value, str):
        w, _, h = value.lower().partition("x")
        return int(w), int(h)
    w, h = value
    return int(w), int(h)


def _parse_bool(value: Any) -> bool:
    if isinstance(value, str):
        if value.lower() in ("1", "true", "yes", "on"):
            return True
        if value.lower() in ("0", "false", "no", "off"):
            return False
        raise ValueError(f"not a boolean: {value!r}")
    return bool(value)


TIER_ATTEMPTS = 8
"""Adjustments tried per reset until the state falls into the requested tier."""


class TierMismatchError(RuntimeError):
    """No initial state of the requested tier could be made for this seed."""


class MujocoBackend:
    """Simulated AutoBag cell.

    Args:
        bag: Bag name (``train1`` .. ``train4``, ``test``) or a :class:`~sim.bag.BagSpec`.
        seed: Default seed of :meth:`reset` (None: 0).
        resolution: Perception frame ``(width, height)`` or ``"WxH"``.
        self_collision: ``always`` (default), ``auto`` (only in the phases that need it) or
            ``never``. With MuJoCo's passive flex contacts self-collision costs ~10-15 % of a
            step, while switching it on after a phase without it finds the layers already
            through each other and the penalty forces tear the film (a FAULT): see docs/sim.md.
        realtime: Pace the simulation to the wall clock.
        tier: Initial-state tier (1, 2, 3); None draws one from the seed.
        air: Air model parameters.
        friction: Table friction parameters, or the name of one of :data:`FRICTION_MODELS`.
        grip: Grasp parameters.
        video_fps: Frames per second of simulated time of the motion video
            (:meth:`motion_frames`, a three-quarter view of the cell while primitives
            run); 0 records none. Costs ~3-5 ms a frame on CPU.
        handle_thickness: Film thickness (m) of the handles, overriding the bag's
            :attr:`~sim.bag.BagSpec.handle_thickness` (``--option handle_thickness=2e-5``:
            handles of real film, a flex of their own).
        bending_yield: Plastic yield strain of the film in bending, overriding the bag's
            ``yield_strain[1]`` (``--option bending_yield=1e-4``; 0 is purely elastic).
        thickness: Film thickness (m) of the bag's body (and of handles without a
            thickness of their own), overriding :attr:`~sim.bag.BagSpec.thickness`
            (``--option thickness=3.5e-5``; the default is 2.5x real film, docs/sim.md).
        young: Young's modulus (Pa) of the film (body and handles), overriding
            :attr:`~sim.bag.BagSpec.young` (``--option young=5e6``). With ``thickness``
            it sets membrane and bending stiffness apart (``E t`` and ``E t^3``):
            docs/evaluation.md (seventeenth) softens the membrane at the default bending.
        mass_lumping: How the film's mass is shared among the vertices, overriding
            :attr:`~sim.bag.BagSpec.mass_lumping` (``--option mass_lumping=uniform``: every
            vertex the same, as before 2026-12-13's eleventh evaluation).
        handle_profile: Rest shape of the handle loops, overriding
            :attr:`~sim.bag.BagSpec.handle_profile` (``--option handle_profile=flat``).

    Raises:
        UnknownBagError: For an unknown bag name (the message lists the known ones).
        ValueError: For an unknown self-collision policy, tier or friction model, or a
            handle or body thickness or a Young's modulus that is not a positive number, a bending yield
            that is not a number >= 0, an unknown mass lumping or handle profile.

    """

    name = "mujoco"

    def __init__(
        self,
        bag: str | BagSpec = "train1",
        seed: int | None = None,
        resolution: tuple[int, int] | str = PERCEPTION_RESOLUTION,
        self_collision: str = "always",
        realtime: bool | str = False,
        tier: int | str | None = None,
        air: AirParams | None = None,
        friction: FrictionParams | str | None = None,
        grip: GripParams | None = None,
        video_fps: float | str = 10.0,
        handle_thickness: float | str | None = None,
        bending_yield: float | str | None = None,
        thickness: float | str | None = None,
        young: float | str | None = None,
        mass_lumping: str | None = None,
        handle_profile: str | None = None,
    ) -> None:
        self.video_fps = float(video_fps)
        if self.video_fps < 0:  # before the scene is built: bad input costs nothing
            raise ValueError(f"video_fps must be >= 0, got {video_fps!r}")
        self.spec = get_bag(bag)
        if thickness is not None:
            try:
                self.spec = self.spec.with_film(thickness=float(thickness))
            except ValueError as e:  # not a number, or not > 0 (BagSpec checks)
                raise ValueError(f"thickness must be a thickness in m > 0, got {thickness!r}") from e
        if young is not None:
            try:
                self.spec = self.spec.with_film(young=float(young))
            except ValueError as e:  # not a number, or not > 0 (BagSpec checks)
                raise ValueError(f"young must be a Young's modulus in Pa > 0, got {young!r}") from e
        if handle_thickness is not None:
            try:
                self.spec = self.spec.with_film(handle_thickness=float(handle_thickness))
            except ValueError as e:  # not a number, or not > 0
                raise ValueError(f"handle_thickness must be a thickness in m > 0, got {handle_thickness!r}") from e
        if bending_yield is not None:
            try:
                self.spec = self.spec.with_film(yield_strain=(self.spec.yield_strain[0], float(bending_yield)))
            except ValueError as e:  # not a number, or negative (BagSpec checks)
                raise ValueError(f"bending_yield must be a strain >= 0, got {bending_yield!r}") from e
        if mass_lumping is not None:
            self.spec = self.spec.with_film(mass_lumping=mass_lumping)  # BagSpec names the choices
        if handle_profile is not None:
            self.spec = self.spec.with_film(handle_profile=handle_profile)  # BagSpec names the choices
        if isinstance(friction, str):
            if friction not in FRICTION_MODELS:
                raise ValueError(f"friction must be one of {tuple(FRICTION_MODELS)}, got {friction!r}")
            friction = FRICTION_MODELS[friction]
        if self_collision not in SELF_COLLISION_POLICIES:
            raise ValueError(f"self_collision must be one of {SELF_COLLISION_POLICIES}, got {self_collision!r}")
        self.self_collision = self_collision
        self.seed = None if seed is None else int(seed)
        self.tier = None if tier is None else int(tier)
        if self.tier is not None and self.tier not in TIERS:
            raise ValueError(f"tier must be one of {TIERS}, got {tier!r}")
        self.realtime = _parse_bool(realtime)
        self.resolution = _parse_resolution(resolution)
        self.scene = build_scene(self.spec)
        m = self.scene.model
        # mass_lumping="uniform" keeps the one vertex mass the friction and air models had
        # before masses were lumped by area (its numbers reproduce); "area", each vertex's own.
        uniform = self.spec.mass_lumping == "uniform"
        self._vertex_mass: float | np.ndarray = (
            float(m.body_mass[self.scene.vert_body[0]]) if uniform else self.scene.vertex_mass
        )
        self.air = AirModel(self.scene.mesh, self._vertex_mass, air)
        self.friction = TableFriction(
            self.spec.radius, self._vertex_mass, (TABLE_SIZE[0] / 2, TABLE_SIZE[1] / 2), friction
        )
        self.grippers = {a: Gripper(a, self.scene, grip or GripParams()) for a in ARMS}
        self.monitor = PhysicsMonitor(self.scene, MonitorLimits())
        self.arm_model = FloatingArms()
        self.ctl = Controller(
            self.scene, self.grippers, self.arm_model, self.air, self.friction, self.monitor, realtime=self.realtime
        )
        self._workspace = Workspace()
        self._camera = camera_model(*self.resolution)
        self._renderer: Any = None
        self._recorder: Any = None
        self._timestep_scale = 1.0  # FAULT_RETRY_TIMESTEP_SCALE while a faulted primitive runs again
        self._index = 0
        self._calibration: BagCalibration | None = None
        self._spare = mujoco.MjData(m)
        self.last_tier: int | None = None
        self._reset_done = False

    # --------------------------------------------------------------- protocol

    @property
    def workspace(self) -> Workspace:
        """The 90 x 70 cm table's reachable box."""
        return self._workspace

    @property
    def camera(self) -> CameraModel:
        """Pixel <-> table mapping of the overhead camera at the perception resolution."""
        return self._camera

    @property
    def calibration(self) -> BagCalibration:
        """Normalisers of S and A_CH for this bag.

        ``max_area_px``: the bag's laid-flat outline (tube and handles,
        :func:`sim.metrics.flat_area_m2`) in pixels of the table plane. ``max_rim_hull_px``:
        the convex hull, seen by the camera, of the rim of the bag's rest shape standing
        at the table centre, which is the bag opened as wide as it goes (the paper has a
        person open the bag by hand for this).
        """
        if self._calibration is None:
            w, h = self.resolution
            area_px = metrics.flat_area_m2(self.scene.mesh) / self._camera.pixel_area_m2()
            rest = self.scene.rest.copy()
            hull_px = metrics.rim_hull_px(rest, self.scene.mesh, w, h)
            self._calibration = BagCalibration(max_area_px=float(area_px), max_rim_hull_px=float(hull_px))
        return self._calibration

    def reset(self, seed: int | None = None, tier: int | None = None) -> Observation:
        """Start a trial: a new seeded bag state of one of the paper's tiers.

        Args:
            seed: Trial seed (None: the constructor's seed, else 0).
            tier: Tier of the initial state; None: the constructor's, else drawn from the seed.

        Returns:
            The first observation.

        """
        seed = self.seed if seed is None else int(seed)
        seed = 0 if seed is None else seed
        rng = np.random.default_rng(seed)
        tier = tier if tier is not None else self.tier
        tier = int(rng.choice(TIERS)) if tier is None else int(tier)
        if tier not in TIERS:
            raise ValueError(f"tier must be one of {TIERS}, got {tier!r}")
        from sim.initial import initial_state
        from sim.tiers import classify

        # "We initialize the bag by compressing and then adjusting it to make it fall into
        # one of the tiers" (Protocol): make a state, classify it, adjust (a stronger
        # recipe, new random draws) until the classifier agrees.
        report = None
        last_error: Exception | None = None
        for attempt in range(TIER_ATTEMPTS):
            self._clear_scene()
            try:
                initial_state(self, tier, rng, strength=1.0 + 0.5 * attempt)
                # Classified at rest: a squeezed bag let go moves on for seconds, and the
                # controller's first picture must show the state whose tier was checked.
                self.ctl.settle(RESET_REST_MAX)
                self.monitor.check(force=True)
            except PhysicsError as e:  # this adjustment blew up: try the next one
                last_error = e
                continue
            report = classify(self.bag_state(), self._labels_now(), self.calibration)
            if report.tier == tier:
                break
        if report is None:
            raise TierMismatchError(f"every tier-{tier} adjustment for seed {seed} was unstable: {last_error}")
        self.tier_report = {"requested": tier, "attempts": attempt + 1, **report.to_dict()}
        if report.tier != tier:
            raise TierMismatchError(
                f"no tier-{tier} state in {TIER_ATTEMPTS} attempts for seed {seed}: "
                f"the last was tier {report.tier} ({report.reason}); another seed may have one "
                "(docs/sim.md, 'Initial states are checked against their tier')"
            )
        self.monitor.rebase()
        if self._recorder is not None:
            self._recorder.restart()  # simulated time went back; the reset itself is not filmed
        self.last_tier = tier
        self._index = 0
        self._reset_done = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._render_seed = seed
        return self.observe()

    def _clear_scene(self) -> None:
        """Back to the model's reference state, grippers home and open."""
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
        self._set_phase("settle")

    def _labels_now(self) -> np.ndarray:
        """Ground-truth overhead labels of the current state (for the tier check)."""
        return self._get_renderer().labels()

    def observe(self, *, uv: bool = False, ground_truth: bool = False) -> Observation:
        """Render the overhead camera (and the UV frame and ground-truth labels when asked)."""
        if not self._reset_done:
            self.reset()
        r = self._get_renderer()
        if uv or ground_truth:
            frames = r.render_all()
            rgb, uvf, labels = frames.rgb, frames.uv, frames.labels
        else:
            rgb, uvf, labels = r.rgb(), None, None
        obs = Observation(
            rgb=rgb,
            camera=self._camera,
            index=self._index,
            stamp=float(self.scene.data.time),
            uv=uvf if uv else None,
            labels=labels if ground_truth else None,
        )
        self._index += 1
        return obs

    def execute(self, primitive: Primitive, cancel: CancelToken) -> Outcome:
        """Run one primitive physically; never raises for failures of the motion or the physics."""
        if not self._reset_done:
            self.reset()
        reason = self._workspace.check(primitive, self._camera) or self._objects_check(primitive)
        if reason is not None:
            return Outcome(OutcomeStatus.REFUSED, reason)
        snapshot = self._snapshot()
        frames_before = self._recorder.frame_count() if self._recorder is not None else 0
        status, message, ctx, wall = self._attempt(primitive, cancel, snapshot)
        retried: dict[str, Any] | None = None
        stopped = (cancel is not None and cancel.cancelled) or self.ctl.stop_requested
        if status is OutcomeStatus.FAULT and not stopped:
            # The same state and motion at a finer step: the fault was the step's, not the motion's.
            if self._recorder is not None:
                self._recorder.rewind(frames_before)  # the torn attempt is not what happened
            retried = {
                "first_attempt": message,
                "timestep_scale": FAULT_RETRY_TIMESTEP_SCALE,
                "first_wall_time_s": round(wall, 4),
                "first_sim_time_s": round(float(self.ctl.stats.sim_time), 4),
                "first_steps": self.ctl.stats.steps,
            }
            self._timestep_scale = FAULT_RETRY_TIMESTEP_SCALE
            try:
                status, message, ctx, wall = self._attempt(primitive, cancel, snapshot)
            finally:
                self._timestep_scale = 1.0
            if status is OutcomeStatus.FAULT:
                message = f"{message} (also at {FAULT_RETRY_TIMESTEP_SCALE:g}x the time step)"
        sim_t = float(self.ctl.stats.sim_time)
        data = dict(ctx.data)
        if retried is not None:
            data["fault_retry"] = retried
        data.update(
            sim_time_s=round(sim_t, 4),
            wall_time_s=round(wall, 4),
            realtime_factor=round(sim_t / wall, 3) if wall > 0 else None,
            steps=self.ctl.stats.steps,
            slipped_layers=dict(self.ctl.stats.slipped),
            max_stretch=round(self.monitor.max_stretch_seen, 4),
            self_collision=bool(self.scene.model.flex_selfcollide[self.scene.flex]),
        )
        self._set_phase("settle")
        return Outcome(status, message, data, self._holding())

    def _attempt(
        self, primitive: Primitive, cancel: CancelToken, snapshot: dict[str, Any]
    ) -> tuple[OutcomeStatus, str, SkillContext, float]:
        """Run the primitive's skill once: its status, message, context and wall time (s)."""
        self._set_phase(primitive.kind)
        ctx = SkillContext(
            scene=self.scene,
            ctl=self.ctl,
            grippers=self.grippers,
            camera=self._camera,
            timestep_scale=self._timestep_scale,
        )
        self.ctl.begin(cancel)
        wall0 = time.perf_counter()
        status, message = OutcomeStatus.DONE, ""
        self.monitor.rebase()
        self._film(True)
        try:
            skill_for(primitive)(ctx, primitive)
            ctx.home(tuple(a for a, g in self.grippers.items() if g.grasp is None and g.held_object is None))
            self._come_to_rest(ctx)  # a slip or fault while it settles is this primitive's outcome
        except PlanningError as e:
            status, message = OutcomeStatus.PLANNING_ERROR, str(e)
            self._recover(ctx)
        except MissedGraspError as e:
            status, message = OutcomeStatus.MISSED_GRASP, str(e)
            self._recover(ctx)
        except GraspLostError as e:
            status, message = OutcomeStatus.OBJECT_DROPPED, str(e)
            self._recover(ctx)
        except CancelledError:
            status, message = OutcomeStatus.CANCELLED, "cancelled; the grippers stopped where they were"
        except PhysicsError as e:
            status, message = OutcomeStatus.FAULT, f"{e}; the state before {primitive.kind} was restored"
            self._restore(snapshot)
        finally:
            self._film(False)
        return status, message, ctx, time.perf_counter() - wall0

    def _objects_check(self, primitive: Primitive) -> str | None:
        """Why an insertion names objects the scene does not have, or ``None``."""
        if not isinstance(primitive, InsertObjects):
            return None
        n = len(self.scene.object_body)
        if primitive.objects.stop > n:
            taken = f"{primitive.objects.start}-{primitive.objects.stop - 1}"
            return f"InsertObjects takes objects {taken} but the scene has {n} (indices 0-{n - 1})"
        return None

    def home(self) -> Outcome:
        """Open both grippers and move them home."""
        ctx = SkillContext(scene=self.scene, ctl=self.ctl, grippers=self.grippers, camera=self._camera)
        self.ctl.begin(None)
        self.monitor.rebase()  # its own check schedule, as a primitive's (execute)
        try:
            for g in self.grippers.values():
                g.open()
            ctx.home()
            self.monitor.check(force=True)
        except (PlanningError, PhysicsError, CancelledError) as e:
            self._teleport_home()
            return Outcome(OutcomeStatus.DONE, f"homed directly after: {e}", holding=self._holding())
        return Outcome(OutcomeStatus.DONE, holding=self._holding())

    def _holding(self) -> frozenset[Arm]:
        return frozenset(Arm(a) for a, g in self.grippers.items() if g.grasp is not None)

    def stop(self) -> None:
        """Stop the running primitive at its next physics step (thread-safe, idempotent)."""
        self.ctl.stop_requested = True

    def motion_frames(self) -> list[np.ndarray]:
        """Frames of the cell recorded while primitives ran since the last call (see ``video_fps``)."""
        return self._recorder.drain() if self._recorder is not None else []

    def _film(self, on: bool) -> None:
        """Attach the motion recorder to the physics steps (made on first use, in the stepping thread)."""
        if not on or self.video_fps <= 0:
            self.ctl.on_step = None
            if self._recorder is not None:
                self._recorder.release()
            return
        if self._recorder is None:
            from sim.recorder import MotionRecorder

            self._recorder = MotionRecorder(self.scene.model, self.scene.data, fps=self.video_fps)
        self.ctl.on_step = self._recorder.on_step

    def close(self) -> None:
        """Free the renderers."""
        self.stop()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._recorder is not None:
            self._recorder.close()
            self._recorder = None

    def __enter__(self) -> MujocoBackend:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ---------------------------------------------------------- ground truth

    def positions(self) -> np.ndarray:
        """``(N, 3)`` bag vertex positions now."""
        return self.scene.positions

    def objects_in_bag(self) -> int:
        """Objects whose centre is inside the bag (body closed by a lid over the rim)."""
        x = self.scene.positions
        return int(metrics.inside_bag(self.scene.object_positions(), x, self.scene.mesh).sum())

    def objects_in_opening(self) -> int:
        """Objects inside the bag now (before the lift this is the paper's #Placed)."""
        return self.objects_in_bag()

    def bag_lifted(self) -> bool:
        """Whether every bag vertex is off the table."""
        return bool(self.scene.positions[:, 2].min() > self.spec.radius + 0.005)

    def bag_in_workspace(self) -> bool:
        """Whether the bag's centre lies over the table."""
        c = self.scene.positions[:, :2].mean(axis=0)
        return bool(abs(c[0]) <= TABLE_SIZE[0] / 2 and abs(c[1]) <= TABLE_SIZE[1] / 2)

    def trial_info(self) -> dict[str, Any]:
        """What this trial is, for result.json: bag, tier and the tier classifier's check."""
        return {"bag": self.spec.name, "tier": self.last_tier, "tier_check": getattr(self, "tier_report", None)}

    def bag_state(self) -> dict[str, Any]:
        """Geometric ground truth of the bag now (for tests, logs and the judge)."""
        x = self.scene.positions
        w, h = self.resolution
        centre, normal, area = metrics.opening(x, self.scene.mesh)
        return {
            "opening_centre": centre,
            "opening_normal": normal,
            "opening_area_m2": area,
            "rim_hull_px": metrics.rim_hull_px(x, self.scene.mesh, w, h),
            "bag_area_px": int(metrics.bag_mask(x, self.scene.mesh, w, h).sum()),
            "height_m": float(x[:, 2].max()),
            "objects_in_bag": self.objects_in_bag(),
            "lifted": self.bag_lifted(),
            "on_table": self.bag_in_workspace() and bool(x[:, 2].min() > -0.01),
        }

    # -------------------------------------------------------------- internals

    def _get_renderer(self) -> Any:
        if self._renderer is None:
            from sim.render import SceneRenderer

            w, h = self.resolution
            self._renderer = SceneRenderer(
                self.scene.model,
                self.scene.data,
                "overhead",
                w,
                h,
                flex=self.scene.flex_names,
                seed=getattr(self, "_render_seed", 0),
            )
        return self._renderer

    def _set_phase(self, phase: str) -> None:
        m = self.scene.model
        on = self.self_collision == "always" or (self.self_collision == "auto" and phase in SELF_COLLISION_PHASES)
        m.flex_selfcollide[list(self.scene.flexes)] = _SELFCOLLIDE_ON if on else 0
        # InsertObjects refines the step itself around each drop (sim.skills.DROP_TIMESTEP).
        # Settling keeps the finer step while objects are in the bag (a held bag swings on).
        if phase in (Lift.kind, "settle") and self.objects_in_bag() > 0 or phase in CONTACT_PHASES:
            m.opt.timestep = CONTACT_TIMESTEP * self._timestep_scale
        else:
            m.opt.timestep = TIMESTEP * self._timestep_scale

    def _snapshot(self) -> dict[str, Any]:
        m = self.scene.model
        snap = mujoco.MjData(m)
        mujoco.mj_copyData(snap, m, self.scene.data)
        return {
            "data": snap,
            "eq_obj2id": m.eq_obj2id.copy(),
            "eq_data": m.eq_data.copy(),
            "grippers": {
                a: (copy.deepcopy(g.grasp), g.held_object, g.closed, list(g._free_slots))
                for a, g in self.grippers.items()
            },
            "pressure": self.air.pressure,
        }

    def _restore(self, snap: dict[str, Any]) -> None:
        m = self.scene.model
        mujoco.mj_copyData(self.scene.data, m, snap["data"])
        m.eq_obj2id[:] = snap["eq_obj2id"]
        m.eq_data[:] = snap["eq_data"]
        for a, (grasp, held, closed, free) in snap["grippers"].items():
            g = self.grippers[a]
            # Copies: a faulted primitive is run again from this snapshot, and the grasp
            # bookkeeping is changed in place while it runs.
            g.grasp, g.held_object, g.closed, g._free_slots = copy.deepcopy(grasp), held, closed, list(free)
            g.set_finger_contacts(False)
        self.air.pressure = snap["pressure"]
        self.friction.extra_normal = None
        mujoco.mj_forward(m, self.scene.data)
        self.monitor.rebase()

    def _recover(self, ctx: SkillContext) -> None:
        """After a failed motion: open both grippers and send them home (the paper's protocol)."""
        self.friction.extra_normal = None
        for g in self.grippers.values():
            g.open()
            g.set_finger_contacts(False)
        self.ctl.must_hold = set()
        try:
            self.ctl.cancel = None
            self.ctl.stop_requested = False
            ctx.home()
        except (PlanningError, PhysicsError, CancelledError):
            self._teleport_home()
        with contextlib.suppress(PhysicsError, CancelledError):  # a dropped bag falls on: look once it rests
            self._come_to_rest(ctx)

    def _come_to_rest(self, ctx: SkillContext) -> None:
        """Let the bag come to rest before the next picture (grippers that hold keep holding)."""
        self._set_phase("settle")
        ctx.data["settle_s"] = round(self.ctl.settle(REST_MAX), 2)
        # The schedule checks every few steps; the last ones since its check are checked
        # here, or a blow-up there (MuJoCo then resets the state) would pass unseen.
        self.monitor.check(force=True)

    def _teleport_home(self) -> None:
        for g in self.grippers.values():
            g.open()
            g.teleport(np.array(HOME[g.name]), tool_frame(0.0))
        mujoco.mj_forward(self.scene.model, self.scene.data)


def pixel_of(backend: MujocoBackend, xy: np.ndarray) -> tuple[float, float]:
    """Image pixel of a table point (helper for tests and examples)."""
    u, v = backend.camera.table_to_pixel(np.asarray(xy, dtype=float))
    return float(u), float(v)


__all__ = ["MujocoBackend", "pixel_of"]
