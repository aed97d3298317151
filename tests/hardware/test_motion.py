"""The YuMi planner: each primitive's plan geometry, the check's refusals, and a fuzz of both."""

import math
import time

import numpy as np
import pytest

from autobag_bt.params import PAPER
from autobag_bt.primitives import (
    ALL_PRIMITIVES,
    Arm,
    Compress,
    Dilate,
    Flip,
    Fold,
    HandleFling,
    HeldInsert,
    InsertObjects,
    Lift,
    PinPull,
    Recenter,
    Rotate,
    Shake,
    SideInsert,
)
from autobag_bt.robot.camera import CameraModel
from hardware import frames, kinematics, motion
from hardware.config import ArmConfig, CellConfig, ControllerConfig, GripperConfig, MotionConfig, TableConfig
from hardware.motion import PlanError, check, plan
from hardware.steps import Grip, Guarded, Joints, Move, Pause, Plan, Pose, Rise, SyncMove

# Every value the tests rely on is spelled out here, so changed defaults in hardware.config do not move them.
TABLE = TableConfig(origin=(0.35, 0.0, 0.0), yaw=-math.pi / 2, width=0.90, depth=0.70, max_height=0.70, margin=0.01)
ARMS = {
    Arm.LEFT: ArmConfig(shoulder=(0.05355, 0.0725, 0.41492), reach=0.559, min_reach=0.10, arm_angle=-135.0),
    Arm.RIGHT: ArmConfig(shoulder=(0.05355, -0.0725, 0.41492), reach=0.559, min_reach=0.10, arm_angle=135.0),
}
CELL = CellConfig(
    controller=ControllerConfig(url="http://127.0.0.1"),
    arms=ARMS,
    motion=MotionConfig(
        tcp_speed=0.2,
        max_tcp_speed=0.5,
        ori_speed=180.0,
        max_ori_speed=400.0,
        guarded_step=0.005,
        approach_height=0.08,
        grasp_height=0.005,
    ),
    table=TABLE,
    gripper=GripperConfig(open_mm=20.0, grip_force=15.0),
    objects=((0.30, -0.25), (0.36, -0.25)),
)
CAM = CameraModel.top_down(160, 120, TABLE.width, TABLE.depth)
M = CELL.motion
DOWN = frames.top_down(TABLE, 0.0)


def px(x, y):
    u, v = CAM.table_to_pixel((x, y))
    return (float(u), float(v))


def tab(pose):
    return np.array(frames.base_to_table(TABLE, pose.position))


def moves(p, arm=None):
    return [s for s in p.steps if isinstance(s, Move) and (arm is None or s.arm is arm)]


def grips(p, arm=None):
    return [s for s in p.steps if isinstance(s, Grip) and (arm is None or s.arm is arm)]


def accepted(p):
    why = check(p, CELL)
    assert why is None, why
    return p


def assert_grasp_at(p, arm, xy, z=M.grasp_height):
    """The arm opens, comes down to ``xy`` at ``z`` and closes expecting the bag."""
    close = next(i for i, s in enumerate(p.steps) if isinstance(s, Grip) and s.arm is arm and s.action == "close")
    before = [s for s in p.steps[:close] if isinstance(s, (Move, SyncMove))]
    last = before[-1]
    pose = last.pose if isinstance(last, Move) else (last.left if arm is Arm.LEFT else last.right)
    assert tab(pose) == pytest.approx((*xy, z), abs=1e-9)
    g = p.steps[close]
    assert g.value == CELL.gripper.grip_force and g.expect_object
    assert arm in p.grasping


# --------------------------------------------------------------------------- one test a primitive


def test_recenter_grasps_lifts_carries_to_the_centre_and_places():
    p = accepted(plan(Recenter(px(-0.10, -0.05)), CAM, CELL))
    assert {s.arm for s in p.steps if hasattr(s, "arm")} == {Arm.LEFT}  # x < 0: the left arm; the right stays
    assert_grasp_at(p, Arm.LEFT, (-0.10, -0.05))
    pts = [tab(s.pose) for s in moves(p)]
    lift = PAPER.recenter.lift_height
    assert any(np.allclose(q, (-0.10, -0.05, lift)) for q in pts)
    assert any(np.allclose(q, (0.0, 0.0, lift)) for q in pts)
    place = next(i for i, q in enumerate(pts) if np.allclose(q, (0.0, 0.0, M.grasp_height)))
    assert place > 2 and grips(p)[-1].action == "open"
    assert p.holds_after == frozenset()


def test_rotate_turns_the_wrist_by_gamma_about_z_in_moves_of_at_most_90_deg():
    gamma = 2.0
    p = accepted(plan(Rotate(px(0.10, -0.05), gamma=gamma), CAM, CELL))
    ms = moves(p, Arm.RIGHT)
    assert len(ms) == len(p.steps) - len(grips(p))
    q0, q1 = ms[0].pose.orientation, ms[-1].pose.orientation
    j0, j1 = frames.jaw_axis(q0), frames.jaw_axis(q1)
    turned = math.atan2(j0[0] * j1[1] - j0[1] * j1[0], j0[0] * j1[0] + j0[1] * j1[1])
    assert turned == pytest.approx(gamma)
    assert frames.approach_axis(q1) == pytest.approx((0.0, 0.0, -1.0), abs=1e-9)
    for a, b in zip(ms, ms[1:], strict=False):
        assert frames.quat_angle(a.pose.orientation, b.pose.orientation) <= math.pi / 2 + 1e-9
    lifted = [s for s in ms if tab(s.pose)[2] == pytest.approx(PAPER.rotate.lift_height)]
    assert len(lifted) == 3  # lift, then the turn in two moves of 1 rad
    assert all(tab(s.pose)[:2] == pytest.approx((0.10, -0.05)) for s in ms)


def test_shake_swings_2ks_times_by_plus_minus_amplitude_at_the_frequency():
    sh = Shake(px(-0.05, -0.10))
    p = accepted(plan(sh, CAM, CELL))
    ms = moves(p, Arm.LEFT)
    up = [s for s in ms if tab(s.pose)[2] == pytest.approx(sh.lift_height)]
    q0 = up[0].pose.orientation
    axis = np.array(frames.jaw_axis(q0))
    swings = up[1 : 1 + 2 * sh.repetitions]
    assert len(up) == 2 * sh.repetitions + 2  # lift, the swings, back level
    for k, s in enumerate(swings):
        rel = frames.quat_multiply(s.pose.orientation, frames.quat_conjugate(q0))
        signed = 2 * math.atan2(np.dot(rel[1:], axis), rel[0])
        assert signed == pytest.approx(sh.amplitude if k % 2 == 0 else -sh.amplitude)
        assert s.ori_speed == pytest.approx(math.degrees(4 * sh.amplitude * sh.frequency))
        assert s.pose.position == up[0].pose.position  # the wrist turns about the TCP
    assert axis[2] == pytest.approx(0.0, abs=1e-12)  # about a horizontal axis
    assert up[-1].pose.orientation == q0
    assert tab(ms[-1].pose)[:2] == pytest.approx((0.0, 0.0))  # swung down to the centre, released
    # Faster than the wrist may turn: refused, naming the limit.
    fast = check(plan(Shake(sh.point, frequency=3.0), CAM, CELL), CELL)
    assert "Shake step" in fast and "max_ori_speed 400" in fast and "481" in fast


def test_fold_moves_outward_by_d_then_inward_and_down():
    fo = Fold(px(-0.10, -0.02))
    p = accepted(plan(fo, CAM, CELL))
    xy = np.array(CAM.pixel_to_table(fo.point))
    o = np.array(fo.outward(CAM))
    pts = [tab(s.pose) for s in moves(p)]
    out = xy + o * fo.distance
    i = next(i for i, q in enumerate(pts) if np.allclose(q, (*out, fo.lift_height)))
    back = pts[i + 1]
    assert np.dot(back[:2] - out, o) == pytest.approx(-fo.distance * (1 + motion.FOLD_BACK))
    assert back[2] < fo.lift_height
    # Near the edge the outward point stays inside the table, as in the simulator.
    edge = plan(Fold(px(-0.05, -0.10)), CAM, CELL)
    out_z = [tab(s.pose) for s in moves(edge) if tab(s.pose)[2] == pytest.approx(fo.lift_height)]
    assert out_z[-1][1] == pytest.approx(-(TABLE.depth / 2 - TABLE.margin))


def test_compress_presses_kc_times_to_grasp_height_with_pauses():
    co = Compress(px(0.05, -0.10))
    p = accepted(plan(co, CAM, CELL))
    ms = moves(p, Arm.RIGHT)
    zs = [tab(s.pose)[2] for s in ms]
    assert sum(1 for z in zs if z == pytest.approx(co.lift_height)) == co.repetitions
    pauses = [s for s in p.steps if isinstance(s, Pause)]
    assert [s.seconds for s in pauses] == [co.pause] * co.repetitions
    for k, st in enumerate(p.steps):
        if isinstance(st, Pause):  # each pause follows a press down to grasp height
            assert tab(p.steps[k - 1].pose)[2] == pytest.approx(M.grasp_height)
            assert tab(p.steps[k - 2].pose)[2] == pytest.approx(co.lift_height)
    z = frames.approach_axis(ms[0].pose.orientation)
    assert math.asin(-z[2]) == pytest.approx(co.alpha)  # grasped at alpha from the horizontal
    assert_grasp_at(p, Arm.RIGHT, tuple(CAM.pixel_to_table(co.point)))


def test_flip_grasps_both_lifts_together_turns_each_180_about_its_approach_axis_and_places():
    fl = Flip(px(-0.12, -0.10), px(0.12, -0.10))
    p = accepted(plan(fl, CAM, CELL))
    assert not moves(p)  # both arms move only together
    syncs = [s for s in p.steps if isinstance(s, SyncMove)]
    assert_grasp_at(p, Arm.LEFT, (-0.12, -0.10))
    assert_grasp_at(p, Arm.RIGHT, (0.12, -0.10))
    up = [s for s in syncs if tab(s.left)[2] == pytest.approx(fl.lift_height)]
    assert len(up) == 3  # lift, then 180 deg in two moves
    assert tab(up[0].right)[2] == pytest.approx(fl.lift_height)
    for arm in (Arm.LEFT, Arm.RIGHT):
        a = up[0].left if arm is Arm.LEFT else up[0].right
        b = up[-1].left if arm is Arm.LEFT else up[-1].right
        assert frames.quat_angle(a.orientation, b.orientation) == pytest.approx(math.pi)
        assert frames.approach_axis(b.orientation) == pytest.approx(frames.approach_axis(a.orientation), abs=1e-9)
        z = frames.approach_axis(a.orientation)
        assert math.asin(-z[2]) == pytest.approx(fl.alpha)
    # The left wrist leans away from the right grasp point (table -x), the right's away from the left.
    assert frames.table_vector_to_base(TABLE, (1.0, 0.0))[1] * frames.approach_axis(up[0].left.orientation)[1] > 0
    assert p.grasping == {Arm.LEFT, Arm.RIGHT} and p.holds_after == frozenset()
    assert [g.action for g in grips(p)][-2:] == ["open", "open"]


def test_dilate_spreads_the_arms_by_d_along_theta_rotated_into_the_base_frame():
    di = Dilate(px(-0.03, -0.12), px(0.03, -0.12), theta=0.3)
    p = accepted(plan(di, CAM, CELL))
    (g,) = [s for s in p.steps if isinstance(s, Guarded)]
    c, s = math.cos(di.theta), math.sin(di.theta)
    assert g.directions[Arm.LEFT] == pytest.approx(frames.table_vector_to_base(TABLE, (-c, -s)))
    assert g.directions[Arm.RIGHT] == pytest.approx(frames.table_vector_to_base(TABLE, (c, s)))
    assert g.distance == di.distance and g.torque_limit == di.torque_limit
    end = g.targets(g.distance)
    dl = tab(end[Arm.LEFT]) - tab(g.starts[Arm.LEFT])
    dr = tab(end[Arm.RIGHT]) - tab(g.starts[Arm.RIGHT])
    assert dl == pytest.approx((-di.distance * c, -di.distance * s, 0.0), abs=1e-12)
    assert dr == pytest.approx((di.distance * c, di.distance * s, 0.0), abs=1e-12)
    gap0 = math.dist(g.starts[Arm.LEFT].position, g.starts[Arm.RIGHT].position)
    assert math.dist(end[Arm.LEFT].position, end[Arm.RIGHT].position) == pytest.approx(gap0 + 2 * di.distance, abs=0.01)
    assert tab(g.starts[Arm.LEFT])[:2] == pytest.approx((-0.03, -0.12))
    # Fingers closed, pointing down at alpha towards each other, withdrawn after the spread.
    assert [gr.value for gr in grips(p)[:2]] == [0.0, 0.0]
    z = frames.approach_axis(g.starts[Arm.LEFT].orientation)
    assert math.asin(-z[2]) == pytest.approx(di.alpha)
    assert isinstance(p.steps[p.steps.index(g) + 1], Rise)
    assert p.holds_after == frozenset()
    # Pixels nearer than the arms may come are spread about their midpoint.
    near = plan(Dilate(px(-0.005, -0.12), px(0.005, -0.12)), CAM, CELL)
    (g2,) = [s for s in near.steps if isinstance(s, Guarded)]
    l2, r2 = tab(g2.starts[Arm.LEFT]), tab(g2.starts[Arm.RIGHT])
    assert math.dist(l2, r2) == pytest.approx(motion.MIN_TCP_GAP + motion.GAP_CLEARANCE)
    assert (l2 + r2)[:2] / 2 == pytest.approx((0.0, -0.12), abs=1e-9)
    # A backend that knows the rim's height from depth sends the fingers in there.
    high = plan(di, CAM, CELL, heights={Arm.LEFT: 0.12, Arm.RIGHT: 0.10})
    (g3,) = [s for s in high.steps if isinstance(s, Guarded)]
    assert tab(g3.starts[Arm.LEFT])[2] == pytest.approx(0.12) and tab(g3.starts[Arm.RIGHT])[2] == pytest.approx(0.10)


def test_pin_pull_pins_then_pulls_up_guarded_and_keeps_holding():
    pp = PinPull(pin=px(0.10, -0.12), pull=px(-0.10, -0.12), pull_arm=Arm.LEFT)
    p = accepted(plan(pp, CAM, CELL))
    pin_moves = moves(p, Arm.RIGHT)
    assert tab(pin_moves[1].pose) == pytest.approx((0.10, -0.12, M.grasp_height))  # pressed onto the table
    assert [g.value for g in grips(p, Arm.RIGHT)] == [0.0]  # fingers closed to press
    assert_grasp_at(p, Arm.LEFT, (-0.10, -0.12))
    (g,) = [s for s in p.steps if isinstance(s, Guarded)]
    assert set(g.starts) == {Arm.LEFT} and g.directions[Arm.LEFT] == (0.0, 0.0, 1.0)
    assert g.distance == pp.height and g.torque_limit == pp.torque_limit
    assert tab(g.targets(g.distance)[Arm.LEFT])[2] == pytest.approx(M.grasp_height + pp.height)
    close = max(i for i, s in enumerate(p.steps) if isinstance(s, Grip) and s.arm is Arm.LEFT)
    assert p.steps[close].action == "close"  # the pulling arm never opens again
    assert p.holds_after == {Arm.LEFT}
    # The second Pin-Pull: the left holds and pins by holding, so the pin point is ignored.
    p2 = accepted(plan(PinPull(pin=px(-0.10, -0.12), pull=px(0.10, -0.12), pull_arm=Arm.RIGHT), CAM, CELL, {Arm.LEFT}))
    assert not [s for s in p2.steps if getattr(s, "arm", None) is Arm.LEFT]
    assert p2.holds_after == {Arm.LEFT, Arm.RIGHT}
    # No pin point: only the pulling arm moves.
    p3 = accepted(plan(PinPull(pin=None, pull=px(-0.10, -0.12)), CAM, CELL))
    assert {s.arm for s in p3.steps if hasattr(s, "arm")} == {Arm.LEFT}
    with pytest.raises(PlanError, match="left arm holds the bag"):
        plan(PinPull(pin=None, pull=px(-0.10, -0.12), pull_arm=Arm.LEFT), CAM, CELL, {Arm.LEFT})


def test_insert_objects_takes_each_known_object_to_its_target_and_lets_go_at_release_height():
    ins = InsertObjects(targets=(px(0.02, -0.15), px(0.04, -0.15)))
    p = accepted(plan(ins, CAM, CELL))
    closes = [i for i, s in enumerate(p.steps) if isinstance(s, Grip) and s.action == "close"]
    assert len(closes) == 2
    for k, i in enumerate(closes):
        arm = p.steps[i].arm
        assert arm is kinematics.nearer_arm(CELL.arms, frames.table_to_base(TABLE, CELL.objects[k]))
        assert tab(p.steps[i - 1].pose) == pytest.approx((*CELL.objects[k], motion.OBJECT_GRASP_Z))
        opened = next(j for j in range(i + 1, len(p.steps)) if isinstance(p.steps[j], Grip))
        assert p.steps[opened].action == "open"
        target = CAM.pixel_to_table(ins.targets[k])
        assert tab(p.steps[opened - 1].pose) == pytest.approx((*target, ins.release_height))
    one = plan(InsertObjects(targets=(px(0.03, -0.15),), first_object=1), CAM, CELL)
    first_close = next(i for i, s in enumerate(one.steps) if isinstance(s, Grip) and s.action == "close")
    assert tab(one.steps[first_close - 1].pose)[:2] == pytest.approx(CELL.objects[1])
    with pytest.raises(PlanError, match=r"InsertObjects: object 2 has no known position; the cell lists 2"):
        plan(InsertObjects(targets=(px(0.0, 0.0),), first_object=2), CAM, CELL)


def test_lift_raises_both_holding_arms_together_to_height():
    now = {
        Arm.LEFT: Pose(frames.table_to_base(TABLE, (-0.1, -0.12, 0.15)), DOWN),
        Arm.RIGHT: Pose(frames.table_to_base(TABLE, (0.1, -0.12, 0.15)), DOWN),
    }
    p = accepted(plan(Lift(), CAM, CELL, frozenset(Arm), poses=now))
    (s,) = p.steps
    assert isinstance(s, SyncMove)
    assert tab(s.left) == pytest.approx((-0.1, -0.12, PAPER.lift.height))
    assert tab(s.right) == pytest.approx((0.1, -0.12, PAPER.lift.height))
    assert p.holds_after == {Arm.LEFT, Arm.RIGHT}
    one = plan(Lift(height=0.1), CAM, CELL, frozenset({Arm.RIGHT}), poses=now)
    (m,) = one.steps
    assert m.arm is Arm.RIGHT and tab(m.pose)[2] == pytest.approx(0.15)  # a Lift never lowers
    with pytest.raises(PlanError, match="no arm holds the bag"):
        plan(Lift(), CAM, CELL)
    with pytest.raises(PlanError, match="pose of the left arm is needed"):
        plan(Lift(), CAM, CELL, frozenset({Arm.LEFT}))


# --------------------------------------------------------------------------- check


def test_check_names_primitive_step_arm_value_and_limit():
    why = check(plan(Recenter(px(-0.10, 0.30)), CAM, CELL), CELL)
    assert why.startswith("Recenter step 1 (Move): left arm target")
    assert "exceeds reach 0.559 m" in why and "\n" not in why
    why = check(plan(Recenter((math.nan, 10.0)), CAM, CELL), CELL)
    assert why.startswith("Recenter step 1 (Move): left arm position (nan") and "not finite" in why
    why = check(plan(Recenter(px(-0.10, -0.10), lift_height=0.9), CAM, CELL), CELL)
    assert "z=0.9000 m (table) is outside the table box 0 <= z <= 0.7 m" in why


def test_check_enforces_the_no_crossing_rule_for_an_arm_alone():
    # The right arm carries object 0 (on the right) over to the left side.
    why = check(plan(InsertObjects(targets=(px(-0.15, -0.15),)), CAM, CELL), CELL)
    assert "right arm target y=0.1500 m (base) crosses to the left arm's side" in why
    assert "no-crossing rule: y <= 0.05 m" in why
    # Synchronised arms are exempt from the sides but never cross each other.
    why = check(plan(Flip(px(0.12, -0.10), px(-0.12, -0.10)), CAM, CELL), CELL)
    assert why.startswith("Flip step 2 (SyncMove): left TCP y=-0.1200 m (base) lies 0.2400 m right of the right TCP")
    # Nor come within MIN_TCP_GAP: Dilate along theta = pi drives the fingers into each other.
    why = check(plan(Dilate(px(-0.03, -0.12), px(0.03, -0.12), theta=math.pi), CAM, CELL), CELL)
    assert "(Guarded): guarded target 3 of 20: the two TCPs are 0.0300 m apart" in why


def test_check_refuses_bad_speeds_grips_pauses_joints_and_stray_rises():
    pose = Pose(frames.table_to_base(TABLE, (-0.1, -0.1, 0.1)), DOWN)

    def one(step):
        return check(Plan("Test", [step]), CELL)

    assert one(Move(Arm.LEFT, pose, 0.2)) is None
    assert "TCP speed 0.6 m/s is outside > 0 to max_tcp_speed 0.5 m/s" in one(Move(Arm.LEFT, pose, 0.6))
    assert "TCP speed nan" in one(Move(Arm.LEFT, pose, math.nan))
    assert "reorientation speed 401" in one(Move(Arm.LEFT, pose, 0.2, 401.0))
    assert "not a unit quaternion" in one(Move(Arm.LEFT, Pose(pose.position, (1.0, 0.1, 0.0, 0.0)), 0.2))
    assert "gripper open value 26 mm is outside 0 to 25 mm" in one(Grip(Arm.LEFT, "open", 26.0))
    assert "close value 21 N" in one(Grip(Arm.LEFT, "close", 21.0))
    assert "not open, close or release" in one(Grip(Arm.LEFT, "squeeze", 1.0))
    assert "pause 11 s is outside 0 to 10 s" in one(Pause(11.0))
    assert one(Pause(0.9)) is None
    home = (0.0, -130.0, 30.0, 0.0, 40.0, 0.0, 0.0)
    assert one(Joints(Arm.LEFT, home, 60.0)) is None
    assert "left arm joint 2 at 50 deg" in one(Joints(Arm.LEFT, (0.0, 50.0, 0, 0, 0, 0, 0), 60.0))
    assert "joint speed 200" in one(Joints(Arm.LEFT, home, 200.0))
    assert "does not follow a guarded move" in one(Rise((Arm.LEFT,), 0.1, 0.1))
    g = Guarded({Arm.LEFT: pose}, {Arm.LEFT: (0.0, 0.0, 1.0)}, 0.02, 0.3, 0.1)
    assert check(Plan("Test", [g, Rise((Arm.LEFT,), 0.1, 0.1)]), CELL) is None
    assert "rise from guarded target" in check(Plan("Test", [g, Rise((Arm.LEFT,), 0.7, 0.1)]), CELL)
    bad = Guarded({Arm.LEFT: pose}, {Arm.LEFT: (0.0, 0.0, 2.0)}, 0.02, 0.3, 0.1)
    assert "not a finite unit vector" in one(bad)
    far = Guarded({Arm.LEFT: pose}, {Arm.LEFT: (0.0, 0.0, 1.0)}, 0.65, 0.3, 0.1)
    assert "guarded target 121 of 130: left arm target z=0.7050" in one(far)


def test_plan_errors_for_what_cannot_be_planned():
    with pytest.raises(PlanError, match="repetitions 21 is out of range"):
        plan(Shake(px(0, 0), repetitions=21), CAM, CELL)
    with pytest.raises(PlanError, match="repetitions must be a whole number"):
        plan(Compress(px(0, 0), repetitions=math.nan), CAM, CELL)
    with pytest.raises(PlanError, match="amplitude 2 rad is beyond one wrist swing"):
        plan(Shake(px(0, 0), amplitude=2.0), CAM, CELL)
    with pytest.raises(PlanError, match="Flip: rotation 7 rad is more than one turn"):
        plan(Flip(px(-0.1, 0), px(0.1, 0), rotation=7.0), CAM, CELL)
    with pytest.raises(PlanError, match="Dilate: the right arm holds the bag"):
        plan(Dilate(px(-0.1, 0), px(0.1, 0)), CAM, CELL, frozenset({Arm.RIGHT}))
    with pytest.raises(PlanError, match="Recenter: both arms hold the bag"):
        plan(Recenter(px(0, 0)), CAM, CELL, frozenset(Arm))
    assert issubclass(PlanError, ValueError)


# --------------------------------------------------------------------------- fuzz


def _pixel(rng):
    r = rng.random()
    if r < 0.3:  # where both arms reach the table
        return px(float(rng.uniform(-0.2, 0.2)), float(rng.uniform(-0.25, 0.0)))
    if r < 0.55:
        return (float(rng.uniform(0, 160)), float(rng.uniform(0, 120)))
    if r < 0.7:
        return (float(rng.uniform(-80, 240)), float(rng.uniform(-60, 180)))
    special = [math.nan, math.inf, -math.inf, 1e12, -1e12, 1e308, -5.0, 0.0]
    return tuple(float(rng.choice(special)) if rng.random() < 0.7 else float(rng.uniform(0, 160)) for _ in range(2))


def _num(rng, lo, hi):
    r = rng.random()
    if r < 0.7:
        return float(rng.uniform(lo, hi))
    return float(rng.choice([math.nan, math.inf, -math.inf, 1e9, -1e9, -abs(hi), 0.0, 10 * hi, 1e-12]))


def _count(rng, default):
    r = rng.random()
    if r < 0.8:
        return int(default)
    return rng.choice([0, 1, 5, 20, 21, -1, 1000, math.nan, 2.5, True])


def _primitive(rng, cls):
    p = lambda: _pixel(rng)  # noqa: E731
    if cls is Recenter:
        return Recenter(p(), lift_height=_num(rng, 0.0, 0.3))
    if cls is Rotate:
        return Rotate(p(), alpha=_num(rng, -0.3, 0.3) if rng.random() < 0.2 else 0.0, gamma=_num(rng, -4, 4),
                      lift_height=_num(rng, 0.0, 0.2))  # fmt: skip
    if cls is Shake:
        return Shake(p(), repetitions=_count(rng, 3), amplitude=_num(rng, -1.6, 1.6), frequency=_num(rng, 0, 1),
                     lift_height=_num(rng, 0.2, 0.6))  # fmt: skip
    if cls is Fold:
        return Fold(p(), distance=_num(rng, -0.3, 0.4), lift_height=_num(rng, 0.0, 0.3))
    if cls is Compress:
        return Compress(p(), repetitions=_count(rng, 4), pause=_num(rng, 0, 2), alpha=_num(rng, 0, 1.6),
                        lift_height=_num(rng, 0.1, 0.7))  # fmt: skip
    if cls is Flip:
        return Flip(p(), p(), alpha=_num(rng, 0, 1.6), rotation=_num(rng, -7, 7), lift_height=_num(rng, 0, 0.5))
    if cls is Dilate:
        return Dilate(p(), p(), alpha=_num(rng, 0, 1.6), theta=_num(rng, -4, 4), distance=_num(rng, -0.1, 0.3),
                      torque_limit=_num(rng, 0, 0.5))  # fmt: skip
    if cls is PinPull:
        pin = None if rng.random() < 0.3 else p()
        arm = Arm.LEFT if rng.random() < 0.5 else Arm.RIGHT
        return PinPull(pin, p(), arm, height=_num(rng, -0.1, 0.4), torque_limit=_num(rng, 0, 1))
    if cls is InsertObjects:
        n = int(rng.integers(0, 4))
        return InsertObjects(tuple(p() for _ in range(n)), release_height=_num(rng, 0, 0.4),
                             first_object=int(rng.integers(0, 3)))  # fmt: skip
    if cls is Lift:
        return Lift(height=_num(rng, 0, 0.8))
    raise AssertionError(cls)


def _poses(rng):
    out = {}
    for arm in Arm:
        if rng.random() < 0.9:
            xyz = (_num(rng, -0.3, 0.3), _num(rng, -0.3, 0.0), _num(rng, 0.0, 0.3))
            out[arm] = Pose(frames.table_to_base(TABLE, xyz), DOWN)
    return out


def _assert_safe(p):
    hx, hy = TABLE.width / 2 - TABLE.margin, TABLE.depth / 2 - TABLE.margin
    pts = motion.targets(p, CELL)
    for arm, pose in pts:
        assert all(math.isfinite(v) for v in (*pose.position, *pose.orientation)), (p.kind, pose)
        assert frames.quat_norm_error(pose.orientation) <= 1e-6
        x, y, z = frames.base_to_table(TABLE, pose.position)
        assert abs(x) <= hx + 1e-6 and abs(y) <= hy + 1e-6 and -1e-6 <= z <= TABLE.max_height + 1e-6, (p.kind, x, y, z)
        assert (
            kinematics.reachable(CELL.arms[arm], pose.position)
            or kinematics.reach_violation(CELL.arms[arm], pose.position) is None
        )
        d = kinematics.shoulder_distance(CELL.arms[arm], pose.position)
        assert CELL.arms[arm].min_reach - 1e-9 <= d <= CELL.arms[arm].reach + 1e-9
    for s in p.steps:
        if isinstance(s, (Move, SyncMove, Guarded, Rise)):
            assert 0 < s.speed <= M.max_tcp_speed
        if isinstance(s, (Move, SyncMove)):
            assert 0 < s.ori_speed <= M.max_ori_speed
        if isinstance(s, Grip):
            assert 0 <= s.value <= 25
        if isinstance(s, Pause):
            assert 0 <= s.seconds <= 10
    return len(pts)


def test_fuzz_plan_and_check(record_property):
    rng = np.random.default_rng(20230529)
    counts = {"cases": 0, "accepted": 0, "refused_by_check": 0, "plan_error": 0, "targets": 0}
    kinds = motion.YUMI_PRIMITIVES  # the rest are refused whole (test_baseline_primitives_are_refused_by_name)
    per_kind = {cls.kind: [0, 0] for cls in kinds}
    t0 = time.perf_counter()
    for i in range(10_000):
        cls = kinds[i % len(kinds)]
        prim = _primitive(rng, cls)
        r = rng.random()
        holding = frozenset() if r < 0.75 else frozenset({Arm.LEFT}) if r < 0.85 else frozenset(Arm)
        if cls is Lift and rng.random() < 0.8:
            holding = frozenset(Arm) if rng.random() < 0.7 else frozenset({Arm.RIGHT})
        counts["cases"] += 1
        try:
            p = plan(prim, CAM, CELL, holding, poses=_poses(rng))
        except PlanError as e:
            assert str(e).startswith(prim.kind) and "\n" not in str(e)
            counts["plan_error"] += 1
            continue
        why = check(p, CELL)
        if why is None:
            counts["accepted"] += 1
            per_kind[prim.kind][0] += 1
            counts["targets"] += _assert_safe(p)
        else:
            assert why.startswith(f"{prim.kind} step ") and "\n" not in why
            counts["refused_by_check"] += 1
            per_kind[prim.kind][1] += 1
    elapsed = time.perf_counter() - t0
    record_property("fuzz", {**counts, "seconds": round(elapsed, 2), "per_kind": per_kind})
    print(f"fuzz: {counts} in {elapsed:.2f} s; accepted/refused per kind: {per_kind}")
    assert counts["accepted"] >= 400 and counts["refused_by_check"] >= 400
    for kind, (acc, ref) in per_kind.items():
        assert acc > 0 and ref > 0, kind  # every kind both passes and fails the check somewhere


def test_every_primitive_outside_the_yumi_set_is_refused_by_its_kind_in_one_line():
    others = [cls for cls in ALL_PRIMITIVES if cls not in motion.YUMI_PRIMITIVES]
    assert {cls.kind for cls in others} == {"SideInsert", "HandleFling", "HeldInsert"}
    made = {
        "SideInsert": lambda: SideInsert(entry=px(0.1, 0.0), toward=px(0.0, 0.0)),
        "HandleFling": lambda: HandleFling(left=px(-0.1, 0.0), right=px(0.1, 0.0)),
        "HeldInsert": lambda: HeldInsert(target=px(0.0, 0.0)),
    }
    for cls in others:
        with pytest.raises(PlanError) as e:
            plan(made[cls.kind](), CAM, CELL)
        assert str(e.value).startswith(f"{cls.kind}: no YuMi motion is defined") and "\n" not in str(e.value)
