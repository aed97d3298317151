"""The MuJoCo backend: the simulated AutoBag cell behind the :class:`autobag_bt.robot.backend.Backend` protocol.

Registered as backend ``mujoco`` (``pyproject.toml`` entry point), configured by a
:class:`~sim.config.MujocoConfig`. It is an adapter: the cell itself is
:class:`sim.physics.world.Physics`, initial states come from :mod:`sim.episode`, the
primitives from :mod:`sim.skills`, the overhead frames from
:class:`sim.render.overhead.SceneRenderer`. What the adapter adds is the protocol's
contract: a primitive's failures are outcomes, never exceptions, and the grippers go
home after a failed one. It also implements
:class:`~autobag_bt.robot.capabilities.GroundTruth` (trials on it are judged
automatically), :class:`~autobag_bt.robot.capabilities.MotionSource`,
:class:`~autobag_bt.robot.capabilities.TrialInfo` and
:class:`~autobag_bt.robot.capabilities.AppearanceRandomiser` (data collection).

Trials are seeded: :meth:`MujocoBackend.reset` builds the initial bag state of one of the
paper's tiers from the seed alone (same seed, same trial). Physics faults never escape:
the state from before the primitive is restored (a snapshot) and, unless it was
cancelled, it is run once more at half the time step; if that faults too, the primitive
returns ``FAULT`` with that state restored.
"""

from __future__ import annotations

import contextlib
import copy
import time
from typing import Any

import mujoco
import numpy as np

from autobag_bt.primitives import Arm, InsertObjects, Primitive
from autobag_bt.robot.backend import BagCalibration, CancelToken, Observation, Outcome, OutcomeStatus
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.workspace import Workspace
from sim.config import MujocoConfig
from sim.episode.reset import TierMismatchError, reset_episode
from sim.physics import geometry
from sim.physics.control import CancelledError, GraspLostError, PlanningError
from sim.physics.monitor import PhysicsError
from sim.physics.scene import camera_model
from sim.physics.world import Physics
from sim.render.appearance import Appearance
from sim.render.overhead import SceneRenderer
from sim.render.recorder import MotionRecorder
from sim.skills import skill_for
from sim.skills.base import MissedGraspError, SkillContext

REST_MAX = 3.0
"""Longest wait (simulated s) after a primitive for the bag to come to rest before the next picture."""
FAULT_RETRY_TIMESTEP_SCALE = 0.5
"""A primitive that faults is run once more from the restored state with every physics step
(phase steps and the insertion's drop step) scaled by this. The blow-ups are the explicit
step's, not the motion's: the same motion from the same state faults again at the same
step and runs through at a finer one (docs/sim.md, "Faults and determinism")."""


class MujocoBackend:
    """Simulated AutoBag cell.

    Args:
        config: The cell's settings (:class:`~sim.config.MujocoConfig`; the defaults when
            ``None``); :func:`autobag_bt.robot.registry.load_backend` makes one from ``--option`` values.

    Raises:
        ValueError: For a film the bag's geometry does not allow (:class:`~sim.physics.bag.BagSpec`).
    """

    name = "mujoco"
    Config = MujocoConfig

    def __init__(self, config: MujocoConfig | None = None) -> None:
        self.config = config or MujocoConfig()
        self.spec = self.config.bag_spec()
        self.resolution = self.config.resolution
        self.video_fps = self.config.video_fps
        self.physics = Physics(
            self.spec,
            friction=self.config.friction_params,
            realtime=self.config.realtime,
            self_collision=self.config.self_collision,
        )
        self.scene = self.physics.scene
        self.ctl = self.physics.ctl
        self.grippers = self.physics.grippers
        self._workspace = Workspace()
        self._camera = camera_model(*self.resolution)
        self._renderer: SceneRenderer | None = None
        self._render_seed = 0
        self._recorder: MotionRecorder | None = None
        self._index = 0
        self._calibration: BagCalibration | None = None
        self.last_tier: int | None = None
        self.tier_report: dict[str, Any] | None = None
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
        :func:`sim.physics.geometry.flat_area_m2`) in pixels of the table plane. ``max_rim_hull_px``:
        the convex hull, seen by the camera, of the rim of the bag's rest shape standing
        at the table centre, which is the bag opened as wide as it goes (the paper has a
        person open the bag by hand for this).
        """
        if self._calibration is None:
            w, h = self.resolution
            area_px = geometry.flat_area_m2(self.scene.mesh) / self._camera.pixel_area_m2()
            rest = self.scene.rest.copy()
            hull_px = geometry.rim_hull_px(rest, self.scene.mesh, w, h)
            self._calibration = BagCalibration(max_area_px=float(area_px), max_rim_hull_px=float(hull_px))
        return self._calibration

    def reset(self, seed: int | None = None, tier: int | None = None) -> Observation:
        """Start a trial: a new seeded bag state of one of the paper's tiers (:func:`sim.episode.reset.reset_episode`).

        Args:
            seed: Trial seed (None: the configuration's seed, else 0).
            tier: Tier of the initial state; None: the configuration's, else drawn from the seed.

        Returns:
            The first observation.

        Raises:
            sim.episode.reset.TierMismatchError: If no state of the tier could be made.
        """
        seed = self.config.seed if seed is None else int(seed)
        seed = 0 if seed is None else seed
        self.tier_report = None
        try:
            episode = reset_episode(
                self.physics,
                seed=seed,
                tier=tier if tier is not None else self.config.tier,
                labels=lambda: self._get_renderer().labels(),
                calibration=self.calibration,
                frame_size=self.resolution,
            )
        except TierMismatchError as e:
            self.tier_report = e.check
            raise
        self.tier_report = episode.check
        if self._recorder is not None:
            self._recorder.restart()  # simulated time went back; the reset itself is not filmed
        self.last_tier = episode.tier
        self._reset_done = True
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        self._render_seed = seed
        return self.observe()

    def observe(
        self, *, uv: bool = False, ground_truth: bool = False, appearance: Appearance | None = None
    ) -> Observation:
        """Render the overhead camera (and the UV frame and ground-truth labels when asked).

        Args:
            uv: Also render the UV-light frame.
            ground_truth: Also render the exact label map.
            appearance: Render with this look (:class:`~sim.render.appearance.Appearance`;
                for data collection only: its camera pose error is not in :attr:`camera`).
        """
        if not self._reset_done:
            self.reset()
        r = self._get_renderer()
        if appearance is not None:
            frames = r.render_all(appearance)
            rgb, uvf, labels = frames.rgb, frames.uv, frames.labels
        elif uv or ground_truth:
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

    def observe_randomised(self, seed: int) -> tuple[Observation, dict[str, Any]]:
        """The current state with a look drawn from ``seed``: RGB, UV and ground truth, and the look's fields."""
        look = Appearance.sample(np.random.default_rng(seed))
        return self.observe(uv=True, ground_truth=True, appearance=look), look.to_dict()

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
            self.physics.timestep_scale = FAULT_RETRY_TIMESTEP_SCALE
            try:
                status, message, ctx, wall = self._attempt(primitive, cancel, snapshot)
            finally:
                self.physics.timestep_scale = 1.0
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
            max_stretch=round(self.physics.monitor.max_stretch_seen, 4),
            self_collision=bool(self.scene.model.flex_selfcollide[self.scene.flex]),
        )
        self.physics.set_phase("settle")
        return Outcome(status, message, data, self._holding())

    def _attempt(
        self, primitive: Primitive, cancel: CancelToken, snapshot: dict[str, Any]
    ) -> tuple[OutcomeStatus, str, SkillContext, float]:
        """Run the primitive's skill once: its status, message, context and wall time (s)."""
        self.physics.set_phase(primitive.kind)
        ctx = SkillContext(
            scene=self.scene,
            ctl=self.ctl,
            grippers=self.grippers,
            camera=self._camera,
            timestep_scale=self.physics.timestep_scale,
        )
        self.ctl.begin(cancel)
        wall0 = time.perf_counter()
        status, message = OutcomeStatus.DONE, ""
        self.physics.monitor.rebase()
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
        self.physics.monitor.rebase()  # its own check schedule, as a primitive's (execute)
        try:
            for g in self.grippers.values():
                g.open()
            ctx.home()
            self.physics.monitor.check(force=True)
        except (PlanningError, PhysicsError, CancelledError) as e:
            self.physics.teleport_home()
            return Outcome(OutcomeStatus.DONE, f"homed directly after: {e}", holding=self._holding())
        return Outcome(OutcomeStatus.DONE, holding=self._holding())

    def _holding(self) -> frozenset[Arm]:
        return self.physics.holding()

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
        return self.physics.objects_in_bag()

    def objects_in_opening(self) -> int:
        """Objects inside the bag now (before the lift this is the paper's #Placed)."""
        return self.physics.objects_in_bag()

    def bag_lifted(self) -> bool:
        """Whether every bag vertex is off the table."""
        return self.physics.bag_lifted()

    def bag_in_workspace(self) -> bool:
        """Whether the bag's centre lies over the table."""
        return self.physics.bag_in_workspace()

    def trial_info(self) -> dict[str, Any]:
        """What this trial is, for result.json: bag, tier and the tier classifier's check."""
        return {"bag": self.spec.name, "tier": self.last_tier, "tier_check": self.tier_report}

    def bag_state(self) -> dict[str, Any]:
        """Geometric ground truth of the bag now (for tests, logs and the judge)."""
        return self.physics.bag_state(*self.resolution)

    # -------------------------------------------------------------- internals

    def _get_renderer(self) -> Any:
        if self._renderer is None:
            w, h = self.resolution
            self._renderer = SceneRenderer(
                self.scene.model,
                self.scene.data,
                "overhead",
                w,
                h,
                flex=self.scene.flex_names,
                seed=self._render_seed,
            )
        return self._renderer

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
            "pressure": self.physics.air.pressure,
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
        self.physics.air.pressure = snap["pressure"]
        self.physics.friction.extra_normal = None
        mujoco.mj_forward(m, self.scene.data)
        self.physics.monitor.rebase()

    def _recover(self, ctx: SkillContext) -> None:
        """After a failed motion: open both grippers and send them home (the paper's protocol)."""
        self.physics.friction.extra_normal = None
        for g in self.grippers.values():
            g.open()
            g.set_finger_contacts(False)
        self.ctl.must_hold = set()
        try:
            self.ctl.cancel = None
            self.ctl.stop_requested = False
            ctx.home()
        except (PlanningError, PhysicsError, CancelledError):
            self.physics.teleport_home()
        with contextlib.suppress(PhysicsError, CancelledError):  # a dropped bag falls on: look once it rests
            self._come_to_rest(ctx)

    def _come_to_rest(self, ctx: SkillContext) -> None:
        """Let the bag come to rest before the next picture (grippers that hold keep holding)."""
        self.physics.set_phase("settle")
        ctx.data["settle_s"] = round(self.ctl.settle(REST_MAX), 2)
        # The schedule checks every few steps; the last ones since its check are checked
        # here, or a blow-up there (MuJoCo then resets the state) would pass unseen.
        self.physics.monitor.check(force=True)


def pixel_of(backend: MujocoBackend, xy: np.ndarray) -> tuple[float, float]:
    """Image pixel of a table point (helper for tests and examples)."""
    u, v = backend.camera.table_to_pixel(np.asarray(xy, dtype=float))
    return float(u), float(v)


__all__ = ["MujocoBackend", "pixel_of"]
