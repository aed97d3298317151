"""The backend protocol, camera mapping, calibration, refusal, determinism and faults."""

import threading

import numpy as np
import pytest

import sim.episode.reset
import sim.episode.tiers
from autobag_bt.perception.segmentation import SegClass
from autobag_bt.primitives import Flip, InsertObjects, Recenter, Shake
from autobag_bt.robot.backend import Backend, CancelToken, OutcomeStatus
from autobag_bt.robot.registry import load_backend
from sim.demo import bag_centre, demo_primitive
from sim.episode.reset import TierMismatchError
from sim.physics.bag import get_bag
from sim.physics.control import REST_HOLD
from sim.physics.monitor import PhysicsError
from sim.physics.scene import PERCEPTION_RESOLUTION, project
from tests.sim.conftest import run

pytestmark = pytest.mark.sim


def test_registered_and_implements_the_protocol():
    b = load_backend("mujoco", bag="train2", resolution="160x120")
    try:
        assert isinstance(b, Backend) and b.name == "mujoco"
        obs = b.reset(seed=3, tier=2)
        assert obs.rgb.shape == (120, 160, 3) and obs.rgb.dtype == np.uint8
        full = b.observe(uv=True, ground_truth=True)
        assert full.index == obs.index + 1
        assert full.uv.shape == obs.rgb.shape and full.labels.shape == obs.rgb.shape[:2]
        assert (full.labels == SegClass.BAG).sum() > 100
    finally:
        b.close()


def test_camera_maps_table_points_to_where_they_are_rendered(backend):
    cam = backend.camera
    assert (cam.width, cam.height) == PERCEPTION_RESOLUTION
    pts = np.array([[0.0, 0.0], [0.3, -0.2], [-0.4, 0.3]])
    uv = cam.table_to_pixel(pts)
    uv3 = project(np.hstack([pts, np.zeros((3, 1))]), cam.width, cam.height)
    assert np.allclose(uv, uv3, atol=1e-9)
    assert np.allclose(cam.pixel_to_table(uv), pts)


def test_calibration_is_positive_and_above_what_a_trial_shows(backend):
    cal = backend.calibration
    backend.reset(seed=0, tier=2)
    st = backend.bag_state()
    assert st["bag_area_px"] <= 1.1 * cal.max_area_px
    assert st["rim_hull_px"] < cal.max_rim_hull_px


def test_refuses_outside_the_workspace(backend):
    backend.reset(seed=0, tier=2)
    out = run(backend, Recenter(point=(-40.0, 60.0)))
    assert out.status is OutcomeStatus.REFUSED and "outside the workspace" in out.message


def test_refuses_an_object_the_scene_does_not_have(backend):
    backend.reset(seed=0, tier=2)
    before = backend.scene.object_positions().copy()
    centre = backend.camera.table_to_pixel(np.array([0.0, 0.0]))
    out = run(backend, InsertObjects(targets=(tuple(centre),), first_object=2))
    assert out.status is OutcomeStatus.REFUSED and "takes objects 2-2 but the scene has 2" in out.message
    assert np.array_equal(backend.scene.object_positions(), before)


def test_grasp_over_bare_table_misses(backend):
    backend.reset(seed=0, tier=2)
    empty = backend.camera.table_to_pixel(np.array([0.40, 0.30]))
    out = run(backend, Recenter(point=tuple(empty)))
    assert out.status is OutcomeStatus.MISSED_GRASP
    assert out.data["right_grasped_vertices"] == 0
    assert all(g.grasp is None for g in backend.grippers.values())


def test_grasp_with_the_bag_between_the_jaws_holds(backend):
    backend.reset(seed=0, tier=2)
    start = bag_centre(backend)
    target = np.array([0.0, 0.0])
    grasp_xy = start + 0.05 * (target - start) / max(np.linalg.norm(target - start), 1e-6)
    out = run(backend, Recenter(point=tuple(backend.camera.table_to_pixel(grasp_xy))))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.data["right_grasped_vertices"] + out.data.get("left_grasped_vertices", 0) > 0
    # The bag came along: its centre moved towards the table centre.
    assert np.linalg.norm(bag_centre(backend)) < np.linalg.norm(start) or np.linalg.norm(start) < 0.05


def test_planning_error_sends_the_grippers_home(backend):
    backend.reset(seed=0, tier=1)
    c = backend.camera.table_to_pixel(bag_centre(backend))
    out = run(backend, Flip(left=tuple(c), right=tuple(c + 1.0)))  # both grippers on one point: they would collide
    assert out.status is OutcomeStatus.PLANNING_ERROR and "too close" in out.message
    for name, g in backend.grippers.items():
        assert g.grasp is None
        assert abs(g.pos[0]) > 0.5, f"{name} gripper is not home"


def test_same_seed_same_trial(backend):
    a = backend.reset(seed=11, tier=2).rgb
    xa = backend.positions()
    out_a = run(backend, demo_primitive(backend, "Rotate"))
    pa = backend.positions()
    b = backend.reset(seed=11, tier=2).rgb
    xb = backend.positions()
    out_b = run(backend, demo_primitive(backend, "Rotate"))
    assert np.array_equal(a, b) and np.array_equal(xa, xb)
    assert out_a.status == out_b.status and np.array_equal(pa, backend.positions())
    c = backend.reset(seed=13, tier=2)
    assert not np.array_equal(xa, backend.positions())
    assert c.index > 0  # unique per backend session across resets: a perception cache keyed on it stays right


def _sabotage(backend, attempts, once_grasped=False):
    """Make the film tear in each of the first ``attempts`` runs of a primitive.

    It tears 50 steps in (a few vertices shot upwards: the film tears apart without a
    NaN), or with ``once_grasped`` the monitor finds runaway strain at the first step a
    gripper holds the bag (shot vertices would tear the grasp first). Returns the original
    step and a list of ``(timestep, vertex positions)`` each attempt started with.
    """
    sc, ctl = backend.scene, backend.ctl
    original = ctl.step
    seen = []
    torn = set()

    def sabotaged_step():
        if ctl.stats.steps == 0:  # a new attempt: ctl.begin reset the counters
            seen.append((sc.model.opt.timestep, backend.positions()))
        held = any(g.grasp is not None for g in backend.grippers.values())
        due = held if once_grasped else ctl.stats.steps == 50
        if due and len(seen) <= attempts and len(seen) not in torn:
            torn.add(len(seen))
            if once_grasped:
                raise PhysicsError("runaway strain (sabotaged) while the bag is held")
            sc.data.qvel[sc.vert_dof[:5, 2]] = 300.0
        original()

    ctl.step = sabotaged_step
    return original, seen


def test_runaway_strain_is_a_fault_and_the_state_is_restored(backend):
    backend.reset(seed=0, tier=2)
    before = backend.positions()
    slots = {a: sorted(g._free_slots) for a, g in backend.grippers.items()}
    sc = backend.scene
    original, seen = _sabotage(backend, attempts=2, once_grasped=True)
    try:
        out = run(backend, demo_primitive(backend, "Rotate"))
    finally:
        backend.ctl.step = original
    assert out.status is OutcomeStatus.FAULT
    # Both attempts grasped, then tore; the second restore hands back the grasp
    # bookkeeping from before the primitive, not what the retry changed in its lists.
    assert {a: sorted(g._free_slots) for a, g in backend.grippers.items()} == slots
    assert all(g.grasp is None for g in backend.grippers.values())
    assert "strain" in out.message or "speed" in out.message
    assert "also at 0.5x the time step" in out.message
    assert len(seen) == 2 and seen[1][0] == pytest.approx(seen[0][0] / 2)
    assert np.array_equal(backend.positions(), before)
    assert np.isfinite(sc.data.qpos).all()


def test_a_fault_is_run_again_at_half_the_step_from_the_restored_state(backend):
    # A blow-up of the explicit step, not of the motion: the same primitive from the same
    # state at half the step runs through (tier-3 seed 8's Compress faulted 15 times in
    # one trial at 10 ms, the tree sending it again each time).
    backend.reset(seed=0, tier=2)
    before = backend.positions()
    backend.motion_frames()  # what earlier tests filmed
    original, seen = _sabotage(backend, attempts=1)
    try:
        out = run(backend, demo_primitive(backend, "Rotate"))
    finally:
        backend.ctl.step = original
    assert out.status is OutcomeStatus.DONE, out.message
    (dt, first), (dt_retry, start_retry) = seen
    assert dt_retry == pytest.approx(dt / 2)
    assert np.array_equal(first, before) and np.array_equal(start_retry, before)  # restored, then run again
    retry = out.data["fault_retry"]
    assert retry["timestep_scale"] == 0.5
    first_message = retry["first_attempt"]
    assert ("strain" in first_message or "speed" in first_message) and "restored" in first_message
    assert retry["first_steps"] >= 50 and retry["first_sim_time_s"] == pytest.approx(retry["first_steps"] * dt)
    # The retry's own counters, every step of it at half the step; then back to normal.
    assert out.data["sim_time_s"] == pytest.approx(out.data["steps"] * dt / 2, rel=1e-3)
    assert backend.scene.model.opt.timestep == pytest.approx(dt)
    assert np.isfinite(backend.positions()).all()
    # The video has the retry only (10 frames a simulated second), not the torn attempt.
    frames = len(backend.motion_frames())
    assert abs(frames - 10 * out.data["sim_time_s"]) <= 2 < 10 * retry["first_sim_time_s"]


def test_cancel_stops_the_primitive(backend):
    backend.reset(seed=0, tier=2)
    token = CancelToken()
    timer = threading.Timer(0.5, token.cancel)
    timer.start()
    out = backend.execute(demo_primitive(backend, "Shake"), token)
    timer.join()
    assert out.status is OutcomeStatus.CANCELLED
    assert out.data["sim_time_s"] < Shake(point=(0, 0)).repetitions / Shake(point=(0, 0)).frequency
    backend.home()


def test_motion_frames_are_recorded_at_the_simulated_rate_and_drained(backend):
    from autobag_bt.robot.capabilities import MotionSource

    assert isinstance(backend, MotionSource)
    backend.reset(seed=0, tier=2)
    assert backend.motion_frames() == []  # the reset's own settling is not filmed
    out = run(backend, demo_primitive(backend, "Rotate"))
    frames = backend.motion_frames()
    expected = out.data["sim_time_s"] * backend.video_fps
    assert abs(len(frames) - expected) <= 2, (len(frames), expected)
    assert frames[0].shape == (240, 320, 3) and frames[0].dtype == np.uint8
    assert np.abs(frames[0].astype(int) - frames[len(frames) // 2]).mean() > 0.5  # the scene moved
    assert backend.motion_frames() == []


def test_no_motion_frames_when_the_video_is_off():
    from sim.backend import MujocoBackend
    from sim.config import MujocoConfig

    b = MujocoBackend(MujocoConfig(bag="train1", video_fps=0))
    try:
        b.reset(seed=0, tier=2)
        run(b, demo_primitive(b, "Rotate"))
        assert b.motion_frames() == [] and b.ctl.on_step is None
    finally:
        b.close()
    with pytest.raises(ValueError, match="video_fps"):
        MujocoBackend(MujocoConfig(bag="train1", video_fps=-1))


def test_table_friction_is_chosen_by_name_as_the_cli_option_passes_it():
    b = load_backend("mujoco", bag="train1", friction="shared", video_fps="0")
    try:
        assert b.physics.friction.params.share_weight
    finally:
        b.close()
    with pytest.raises(ValueError, match=r"option friction: 'coulomb' is not one of 'own', 'shared'"):
        load_backend("mujoco", bag="train1", friction="coulomb")


def test_a_new_state_is_at_rest_when_its_tier_is_checked(backend):
    backend.reset(seed=1, tier=1)
    x0 = backend.positions()
    fastest = float(np.linalg.norm(backend.scene.velocities, axis=1).max())
    backend.ctl.wait(2.0)
    # Before the rest rule this state moved at up to 0.08 m/s and its A_CH fell from
    # 0.41 to 0.22 in the next 4 s.
    assert fastest < 0.01
    assert float(np.abs(backend.positions() - x0).max()) < 0.01


def test_a_seed_without_a_state_of_its_tier_is_refused_with_what_it_made(monkeypatch):
    real = sim.episode.tiers.classify
    seen = []

    def never_tier_1(state, labels, calibration, criteria=None):
        r = real(state, labels, calibration, criteria)
        seen.append(r.tier)
        return sim.episode.tiers.TierReport(
            2, r.tilt_deg, r.rim_pixels, r.handle_pixels, 0.0, 0.7, "lying sideways (test)"
        )

    monkeypatch.setattr(sim.episode.reset, "classify", never_tier_1)
    monkeypatch.setattr(sim.episode.reset, "TIER_ATTEMPTS", 2)
    b = load_backend("mujoco", bag="train1", video_fps="0")
    try:
        with pytest.raises(TierMismatchError) as e:
            b.reset(seed=1, tier=1)
        msg = str(e.value)
        assert "no tier-1 state in 2 attempts for seed 1" in msg
        assert "the last was tier 2 (lying sideways (test))" in msg and "another seed may have one" in msg
        assert len(seen) == 2  # every attempt was classified
        # what result.json keeps of the attempt: the classifier's check of the last state
        check = b.trial_info()["tier_check"]
        assert check == e.value.check and check["requested"] == 1 and check["attempts"] == 2 and check["tier"] == 2
    finally:
        b.close()


def test_settle_waits_for_rest_and_gives_up_at_its_limit(backend):
    backend.reset(seed=1, tier=1)  # a state that stays at rest (seed 0's wobbles on)
    assert backend.ctl.settle(2.0) < 1.0  # already at rest: the hold time and a twitch
    pos = backend.positions()
    pos[:, 2] += 0.05  # let go 5 cm above the table: it falls and moves for a while
    backend.scene.set_positions(pos)
    assert backend.ctl.settle(0.2) >= 0.2
    waited = backend.ctl.settle(4.0)  # 0.46 s measured (2.4 s with the masses split evenly)
    assert REST_HOLD + 0.05 < waited < 4.0  # it waited for the film to stop, then held still


def test_a_primitive_ends_with_the_bag_at_rest(backend):
    backend.reset(seed=0, tier=2)
    out = run(backend, demo_primitive(backend, "Recenter"))
    assert out.ok and 0.0 < out.data["settle_s"] <= 3.0
    if out.data["settle_s"] < 3.0:
        assert float(np.linalg.norm(backend.scene.velocities, axis=1).max()) < 0.01


@pytest.mark.parametrize(
    ("option", "bads", "refusal", "value", "compiled", "ratio"),
    [
        # The membrane stiffness goes as the thickness (0.7x the default 5e-5 m) ...
        (
            "thickness",
            ("thin", "0", "-5e-5", "inf"),
            r"> 0 to 0\.001",
            3.5e-5,
            "flex_stiffness",
            0.7,
        ),
        # ... and the bending stiffness (E t^3) as Young's modulus (a quarter of 2e8 Pa).
        (
            "young",
            ("stiff", "0", "-2e8", "nan"),
            r"> 0 to 1e\+11",
            5e7,
            "flex_bending",
            0.25,
        ),
    ],
)
def test_film_options_reach_the_compiled_model(option, bads, refusal, value, compiled, ratio):
    for bad in bads:
        with pytest.raises(ValueError, match=f"^option {option}: .*{refusal}") as refused:
            load_backend("mujoco", bag="train1", **{option: bad})
        assert bad in str(refused.value) or str(float(bad)) in str(refused.value)
    base = load_backend("mujoco", bag="train1", video_fps="0")
    b = None
    try:
        b = load_backend("mujoco", bag="train1", video_fps="0", **{option: str(value)})
        assert getattr(b.spec, option) == value and b.spec.handle_thickness is None
        for other in {"thickness", "young"} - {option}:
            assert getattr(b.spec, other) == getattr(base.spec, other)
        k0, k = getattr(base.scene.model, compiled), getattr(b.scene.model, compiled)
        assert np.allclose(k, ratio * k0) and np.abs(k0).max() > 0
    finally:
        if b is not None:
            b.close()
        base.close()


def test_bending_yield_is_a_backend_option_that_reaches_the_model():
    for bad in ("soft", "-1e-4"):
        with pytest.raises(ValueError, match="^option bending_yield: ") as refused:
            load_backend("mujoco", bag="train1", bending_yield=bad)
        assert str(float(bad) if bad != "soft" else bad) in str(refused.value) and "0 to 1" in str(refused.value)
    b = load_backend("mujoco", bag="train1", bending_yield="1e-4", video_fps="0")
    try:
        assert b.spec.yield_strain == (get_bag("train1").yield_strain[0], 1e-4)
        assert np.allclose(b.scene.model.flex_yield[0], b.spec.yield_strain)
    finally:
        b.close()


def test_the_film_mass_is_lumped_by_area_unless_the_option_asks_for_uniform():
    from sim.physics.scene import build_scene

    spec = get_bag("train1")
    sc = build_scene(spec)
    areas = sc.mesh.lumped_areas()
    m = sc.model.body_mass[sc.vert_body]
    assert spec.mass_lumping == "area"
    assert m.sum() == pytest.approx(spec.mass) and sc.vertex_mass.sum() == pytest.approx(spec.mass)
    assert np.allclose(m, spec.mass * areas / areas.sum())
    # The rim's small cells weigh less than the wall's large ones (uniform gave them the same).
    wall = np.flatnonzero(np.abs(sc.mesh.points[:, 2] - 0.15) < 0.03)
    assert sc.vertex_mass[sc.mesh.rim_ring].mean() < 0.8 * sc.vertex_mass[wall].mean()
    # Handles of their own flex: the copies of the rim vertices carry the handles' share.
    two = build_scene(spec.with_film(handle_thickness=2e-5))
    assert np.allclose(two.vertex_mass, sc.vertex_mass)
    copies = two.model.body_mass[[two.model.dof_bodyid[d] for d in two.copy_dof[:, 0]]]
    assert np.all(copies > 0) and two.model.body_mass[two.vert_body].sum() + copies.sum() == pytest.approx(spec.mass)
    b = load_backend("mujoco", bag="train1", mass_lumping="uniform", video_fps="0")
    try:
        vm = b.scene.model.body_mass[b.scene.vert_body]
        assert np.all(vm == vm[0]) and b.physics.friction.vertex_mass == vm[0]
    finally:
        b.close()
    with pytest.raises(ValueError, match="option mass_lumping: 'even' is not one of 'area', 'uniform'"):
        load_backend("mujoco", bag="train1", mass_lumping="even")


def test_the_handle_profile_option_reaches_the_mesh_and_is_checked():
    b = load_backend("mujoco", bag="train1", handle_profile="flat", video_fps="0")
    try:
        assert b.spec.handle_profile == "flat"
        h = b.scene.rest[np.concatenate(b.scene.mesh.handles)]
        assert np.abs(h[:, 1]).max() <= b.spec.handle_gap / 2 + 1e-9
    finally:
        b.close()
    with pytest.raises(ValueError, match="option handle_profile: 'round' is not one of 'tent', 'flat'"):
        load_backend("mujoco", bag="train1", handle_profile="round")
