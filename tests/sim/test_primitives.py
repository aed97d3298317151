"""Physical behaviour of the primitives (the issue's list), on short horizons.

Each test builds the situation the paper describes from a seeded reset, runs the
primitive through :meth:`MujocoBackend.execute` and asserts on the bag's geometry.
"""

import numpy as np
import pytest

from autobag_bt.perception.metrics import compute_metrics
from autobag_bt.perception.segmentation import SegClass, Segmentation
from autobag_bt.primitives import Arm
from autobag_bt.robot.backend import OutcomeStatus
from sim.backend import MujocoBackend, pixel_of
from sim.config import MujocoConfig
from sim.demo import demo_primitive, hold_handles, opening_axes, opening_pixel
from sim.physics.geometry import self_intersections
from sim.skills.insertion import INSERT_RESIST, PULL_CLEARANCE
from tests.sim.conftest import run

pytestmark = pytest.mark.sim


def _angle(a, b):
    return float(np.degrees(np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))))


def test_shake_expands_a_compressed_bag(backend):
    # One swing of train1's tier-3 states at rest (seeds 0, 1, 2, 3, 5, 8) grew the bag's
    # visible area on all six, by 0.4-71 %, seed 2's by 25 % (docs/sim.md). Until tier 3's
    # recipe moved every vertex at one acceleration this was a strict expected failure.
    backend.reset(seed=2, tier=3)  # crumpled: picked up by a random spot and dropped
    before = backend.bag_state()["bag_area_px"]
    out = run(backend, demo_primitive(backend, "Shake", repetitions=1))
    assert out.status is OutcomeStatus.DONE, out.message
    assert backend.bag_state()["bag_area_px"] > 1.1 * before


def test_flip_turns_the_opening_on_some_seeds(backend):
    turns = []
    for seed in (0, 1, 2):
        backend.reset(seed=seed, tier=2)
        n0 = backend.bag_state()["opening_normal"]
        out = run(backend, demo_primitive(backend, "Flip"))
        n1 = backend.bag_state()["opening_normal"]
        turns.append(_angle(n0, n1) if out.status is OutcomeStatus.DONE else 0.0)
    assert max(turns) > 60.0, turns


def _rim_hull_px(b):
    """The paper's A_CH numerator: hull of the rim pixels the camera sees (ground-truth labels)."""
    obs = b.observe(ground_truth=True)
    return compute_metrics(Segmentation(labels=obs.labels, index=obs.index), b.calibration).hull_area_px


def test_dilate_inside_an_opening_enlarges_its_hull(backend):
    # Aimed at the opening's true centre (at the rim's height), the hull grows on each of
    # seeds 0-5 (by 1.09x to 2.4x). Seeds 3-5 reset and dilate fastest; two of them must
    # grow (the sim film's bending can stop a spread early).
    grew = []
    for seed in (3, 4, 5):
        backend.reset(seed=seed, tier=1)
        before = _rim_hull_px(backend)
        out = run(backend, demo_primitive(backend, "Dilate"))
        assert out.status is OutcomeStatus.DONE, out.message
        assert out.data["left_moved_m"] > 0.0 and out.data["right_moved_m"] > 0.0
        grew.append(_rim_hull_px(backend) > before)
    assert sum(grew) >= 2, grew


def _hold_both_handles(b):
    for arm in (Arm.LEFT, Arm.RIGHT):
        out = run(b, demo_primitive(b, "PinPull", pull_arm=arm))
        assert out.status is OutcomeStatus.DONE, out.message


def test_lifting_both_handles_lifts_the_whole_bag(backend):
    backend.reset(seed=0, tier=2)  # lying: the handles are on the table, where Pin-Pull grasps
    _hold_both_handles(backend)
    assert all(g.grasp is not None for g in backend.grippers.values())
    out = run(backend, demo_primitive(backend, "Lift"))
    assert out.status is OutcomeStatus.DONE, out.message
    assert backend.bag_lifted()


def test_pin_pull_grasps_a_standing_handle_where_it_stands(backend):
    # A tier-1 bag stands with its handles up in the air (the sim's film is stiffer than
    # real film): a table-height grasp under a handle closed on nothing or on the wall.
    backend.reset(seed=0, tier=1)
    handles = backend.scene.mesh.labels == SegClass.HANDLE
    out = run(backend, demo_primitive(backend, "PinPull", pull_arm=Arm.LEFT))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.data["pull_grasp_z_m"] > 0.1
    g = backend.grippers["left"].grasp
    assert g is not None and handles[g.vertices].any()


def test_second_pin_pull_reaches_film_beside_the_held_gripper(backend):
    # A folded mouth can leave the second handle ~5 cm from the held one (tier-1 seed 9,
    # real-film handles): top down, the descending wrist passed the holding one within the
    # arm model's 6 cm and the pull was refused. It tilts away instead, and takes the film.
    backend.reset(seed=0, tier=1)
    first = run(backend, demo_primitive(backend, "PinPull", pull_arm=Arm.LEFT))
    assert first.status is OutcomeStatus.DONE, first.message
    assert first.holding == {Arm.LEFT}
    held = backend.grippers["left"]
    x = backend.positions()
    gap = np.linalg.norm(x[:, :2] - held.pos[:2], axis=1)
    beside = np.flatnonzero((gap > 0.04) & (gap < 0.05) & (x[:, 2] > 0.1))
    assert len(beside), "no film stands 4-5 cm from the held gripper"
    v = beside[np.argmax(x[beside, 2])]
    p = demo_primitive(backend, "PinPull", pull_arm=Arm.RIGHT)
    out = run(backend, type(p)(pin=p.pin, pull=pixel_of(backend, x[v, :2]), pull_arm=Arm.RIGHT))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.holding == {Arm.LEFT, Arm.RIGHT}
    assert 45.0 <= out.data["pull_tilt_deg"] < 85.0  # tilted (top down is 90)
    right = backend.grippers["right"]
    assert np.linalg.norm(held.wrist[:2] - right.wrist[:2]) > PULL_CLEARANCE - 0.01


@pytest.mark.parametrize(
    "lumping",
    [
        "uniform",
        pytest.param(
            "area",
            marks=pytest.mark.xfail(
                strict=True,
                reason="known weakness (docs/sim.md): with the film's mass lumped by area the bottle "
                "lowered into the held-open bag meets handle film fallen over the mouth (15.5 N) and "
                "the bag is pushed away",
            ),
        ),
    ],
)
def test_object_dropped_into_an_open_bag_stays_in_when_lifted(lumping):
    backend = MujocoBackend(MujocoConfig(bag="train1", mass_lumping=lumping))
    try:
        _drop_into_the_open_bag_and_lift(backend)
    finally:
        backend.close()


def _held_open_insertion(backend):
    """Set the bag to its open rest shape, let it go for 0.5 s; the insertion at its opening's centre."""
    backend.reset(seed=0, tier=2)  # any settled start: the bag is then set to its open rest shape
    # Held open: the rest shape is the bag opened as wide as it goes.
    x = backend.scene.rest.copy()
    x[:, 2] += backend.spec.radius + 5e-4
    backend.scene.set_positions(x)
    backend.ctl.wait(0.5)
    c, _, _ = opening_axes(backend)
    p = demo_primitive(backend, "InsertObjects")
    return type(p)(targets=(opening_pixel(backend, c),))


def _drop_into_the_open_bag_and_lift(backend):
    sc = backend.scene
    p = _held_open_insertion(backend)
    counts = {"max": 0, "steps": 0}
    original = backend.ctl.step

    def watched():
        original()
        counts["steps"] += 1
        if counts["steps"] % 25 == 0:
            now = self_intersections(sc.positions, sc.mesh, sc.edges, body_only=True, region=below_rim)
            counts["max"] = max(counts["max"], now)

    # The layers that hold the object: the body below the rim band (the rim itself may
    # fold over for a moment, see docs/sim.md).
    below_rim = sc.mesh.labels == SegClass.BAG
    start = self_intersections(sc.positions, sc.mesh, sc.edges, body_only=True, region=below_rim)
    backend.ctl.step = watched
    try:
        out = run(backend, p)
    finally:
        backend.ctl.step = original
    assert out.status is OutcomeStatus.DONE, out.message
    assert backend.objects_in_bag() == 1
    # The bag's layers did not pass through each other while the object fell in.
    assert counts["max"] <= start, (start, counts["max"])
    hold_handles(backend)  # the handles of a standing bag stand up: grasp them where they are
    out = run(backend, demo_primitive(backend, "Lift"))
    assert out.status is OutcomeStatus.DONE, out.message
    assert backend.bag_lifted()
    assert backend.objects_in_bag() == 1


def test_flat_handles_let_the_object_into_the_open_bag_and_it_stays_in_when_lifted():
    # The same drop as above with the masses lumped by area, where tent handles fallen over
    # the mouth carry the bottle at 15.5 N: flat two-layer handles fold away under it.
    backend = MujocoBackend(MujocoConfig(bag="train1", handle_profile="flat"))
    try:
        p = _held_open_insertion(backend)
        rim_before = backend.positions()[backend.scene.mesh.rim_ring][:, :2].mean(axis=0)
        out = run(backend, p)
        assert out.status is OutcomeStatus.DONE, out.message
        assert out.data["peak_resistance_n"][0] < 3.0  # tent handles: 15.5 N
        assert backend.objects_in_bag() == 1
        rim_after = backend.positions()[backend.scene.mesh.rim_ring][:, :2].mean(axis=0)
        assert np.linalg.norm(rim_after - rim_before) < 0.08  # tent handles: pushed 16-55 cm
        _hold_both_handles(backend)  # lifted the paper's way: Pin-Pull each handle, then Lift
        out = run(backend, demo_primitive(backend, "Lift"))
        assert out.status is OutcomeStatus.DONE, out.message
        assert backend.bag_lifted()
        assert backend.objects_in_bag() == 1
    finally:
        backend.close()


def test_a_bag_holding_a_bottle_shoved_sideways_stops_as_coulomb_says():
    # The bottle's weight presses the film under it onto the table. Braked as if that film
    # carried only its own few mg, a bag holding two bottles slid 30 cm after the second
    # dropped in (docs/notes/2026-12-13-16-bottle-weight-brakes-film.md).
    backend = MujocoBackend(MujocoConfig(bag="train1", handle_profile="flat"))  # flat handles: the bottle goes in
    try:
        run(backend, _held_open_insertion(backend))
        assert backend.objects_in_bag() == 1
        backend.ctl.wait(1.0)
        # The first bottle stands on the film, which the table holds back; the second on
        # the table at its known pose, which loads no film.
        assert backend.ctl.objects_on_film().tolist() == [True, False]
        sc, m, d = backend.scene, backend.scene.model, backend.scene.data
        start = sc.positions[:, :2].mean(axis=0)
        speed = 0.3  # m/s along x: Coulomb (mu 0.6, all the weight) stops it in v^2 / 2 mu g = 8 mm
        d.qvel[sc.vert_dof[:, 0]] = speed
        d.qvel[sc.copy_dof[:, 0]] = speed
        dof = m.jnt_dofadr[m.body_jntadr[sc.object_body[0]]]
        d.qvel[dof] = speed  # the free joint's linear x velocity
        backend.ctl.wait(1.0)
        slid = float(np.linalg.norm(sc.positions[:, :2].mean(axis=0) - start))
        assert slid < 0.03, slid
        assert backend.objects_in_bag() == 1
    finally:
        backend.close()


def test_object_pushed_into_film_that_will_not_give_is_let_go_there(backend):
    # A tier-1 bag whose top is crumpled shut: a bottle driven on to the release height
    # stretched the film to 24 N and the walls, buckling, threw the bag (10 m/s; seed 1
    # before states were let come to rest; at rest seed 4 is such a bag, 15.3 N).
    # The second object alone (first_object=1), as the tree's per-object insertion sends it.
    backend.reset(seed=4, tier=1)
    c, _, _ = opening_axes(backend)
    p = demo_primitive(backend, "InsertObjects")
    p = type(p)(targets=(opening_pixel(backend, c),), first_object=1)
    before = backend.scene.object_positions().copy()
    out = run(backend, p)
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.data["released"] == [1]
    after = backend.scene.object_positions()
    assert np.allclose(after[0], before[0], atol=1e-3)  # the first object stayed at its known pose
    assert np.linalg.norm(after[1][:2] - before[1][:2]) > 0.1
    assert out.data["peak_resistance_n"][0] >= INSERT_RESIST
    assert out.data["release_bottom_m"][0] > p.release_height + 0.01, out.data["release_bottom_m"]


def test_dilate_whose_fingers_stop_at_once_still_withdraws_cleanly(backend):
    # Fingers that meet the walls at once must not be eased back towards each other
    # (that brought the TCPs within 3 cm: a planning error).
    backend.reset(seed=2, tier=1)
    out = run(backend, demo_primitive(backend, "Dilate", torque_limit=1e-6))
    assert out.status is OutcomeStatus.DONE, out.message
    assert out.data["left_stopped_on"] == out.data["right_stopped_on"] == "torque"
    assert out.data["left_moved_m"] < 0.005 and out.data["right_moved_m"] < 0.005


def _context_with_bag_at(backend, xy):
    """A skill context on tier-1 seed 0's bag moved so its centre is at ``xy`` (m), off the camera's axis."""
    from sim.skills.base import SkillContext

    backend.reset(seed=0, tier=1)
    sc = backend.scene
    sc.set_positions(sc.positions + np.array([*xy, 0.0]) - np.array([*sc.positions[:, :2].mean(0), 0.0]))
    return SkillContext(scene=sc, ctl=backend.ctl, grippers=backend.grippers, camera=backend.camera)


def test_points_in_the_opening_are_read_on_the_camera_ray_at_the_rims_height(backend):
    # The overhead camera is a pinhole 1.5 m up: a standing bag's rim 12 cm off its axis is
    # seen about 3 cm further out than it is, more than Dilate's 2 cm finger offset.
    from sim.physics.scene import project

    ctx = _context_with_bag_at(backend, (0.12, 0.0))
    sc = ctx.scene
    rim = sc.positions[sc.mesh.rim_ring]
    centre = np.array([*rim[:, :2].mean(axis=0), rim[:, 2].max()])
    (pixel,) = project(centre[None, :], *backend.resolution)
    xy, z = ctx.opening_xy(tuple(pixel))
    assert z == pytest.approx(centre[2], abs=0.02)
    assert np.linalg.norm(xy - centre[:2]) < 0.003
    assert np.linalg.norm(ctx.xy(tuple(pixel)) - centre[:2]) > 0.025  # the table point is not where the opening is


def test_a_pixel_on_a_standing_handle_is_read_where_the_film_is(backend):
    # Pin-Pull's pull point is the film the pixel sees (a depth camera's reading), not the
    # table point under it: a handle top 45 cm up is seen well outside where it stands.
    from sim.physics.scene import project

    ctx = _context_with_bag_at(backend, (0.10, 0.05))
    x = ctx.scene.positions
    top = x[int(np.argmax(x[:, 2]))]
    assert top[2] > 0.4
    (pixel,) = project(top[None, :], *backend.resolution)
    xy, z = ctx.surface_point(tuple(pixel))
    assert z == pytest.approx(top[2], abs=0.01)
    assert np.linalg.norm(xy - top[:2]) < 0.01
    assert np.linalg.norm(ctx.xy(tuple(pixel)) - top[:2]) > 0.03
    off = ctx.surface_point(tuple(project(np.array([[0.4, -0.3, 0.0]]), *backend.resolution)[0]))
    assert off[1] == 0.0 and np.allclose(off[0], (0.4, -0.3), atol=0.005)  # bare table: the table point
