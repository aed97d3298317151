"""Perception service, skill runner, workspace, camera and backend registry."""

import numpy as np
import pytest

from autobag_bt.perception.oracle import OraclePerception
from autobag_bt.perception.registry import load_model
from autobag_bt.perception.service import PerceptionService
from autobag_bt.primitives import ALL_PRIMITIVES, Arm, Dilate, Fold, InsertObjects, Lift, PinPull, Recenter, Shake
from autobag_bt.robot.backend import CancelToken, Outcome, OutcomeStatus
from autobag_bt.robot.camera import CameraModel
from autobag_bt.robot.executor import PrimitiveExecutor
from autobag_bt.robot.registry import UnknownBackendError, load_backend
from autobag_bt.robot.workspace import Workspace
from tests.doubles import ScriptedBackend, bag_states, make_context


def backend(**kw):
    return ScriptedBackend(bag_states(), "flat", **kw)


def test_perception_runs_once_per_frame():
    b = backend()
    svc = PerceptionService(OraclePerception())
    obs = b.observe()
    assert svc.segment(obs) is svc.segment(obs)
    svc.segment(b.observe())
    assert svc.calls == 2


def test_oracle_refuses_frames_without_ground_truth():
    obs = backend().observe()
    obs = type(obs)(rgb=obs.rgb, camera=obs.camera, index=obs.index)
    with pytest.raises(ValueError, match="only the simulator"):
        OraclePerception().segment(obs)


def test_unknown_perception_model_lists_known():
    with pytest.raises(LookupError, match="Did you mean 'oracle'"):
        load_model("oracel")


def test_unknown_backend_lists_registered_and_how_to_register():
    with pytest.raises(UnknownBackendError, match="Registered backends: .*mujoco") as e:
        load_backend("mujocco")
    assert "Did you mean 'mujoco'" in str(e.value) and "entry-points" in str(e.value)


def test_workspace_refusal_is_recorded_and_never_sent():
    b = backend()
    runner = PrimitiveExecutor(b, threaded=False)
    outcome = runner.run(Shake(point=(-500.0, 10.0)), node="test")
    assert outcome.status is OutcomeStatus.REFUSED and "outside the workspace" in outcome.message
    assert b.executed == [] and runner.records[0].outcome is outcome


def test_planning_error_sends_the_robot_home_and_goes_on():
    b = backend(outcomes={"Shake": [OutcomeStatus.PLANNING_ERROR]})
    runner = PrimitiveExecutor(b, threaded=False)
    assert runner.run(Shake(point=(128.0, 128.0))).status is OutcomeStatus.PLANNING_ERROR
    assert b.homed == 1
    assert runner.run(Shake(point=(128.0, 128.0))).ok


def test_holding_follows_the_latest_report_and_homing_empties_it():
    b = backend(outcomes={"Lift": [OutcomeStatus.PLANNING_ERROR]})
    ctx = make_context(b)
    assert ctx.holding() == frozenset()
    b.holding = frozenset({Arm.LEFT})
    ctx.executor.run(Shake(point=(128.0, 128.0)))
    assert ctx.holding() == {Arm.LEFT}
    ctx.executor.run(Shake(point=(-500.0, 10.0)))  # refused: never moved, reports nothing
    assert ctx.holding() == {Arm.LEFT}
    outcome = ctx.executor.run(Lift())  # planning error: the protocol sends the robot home
    assert outcome.data["homed"] and outcome.holding == frozenset()
    assert ctx.holding() == frozenset()
    assert ctx.executor.records[-1].to_dict()["outcome"]["holding"] == []


def test_holding_is_unknown_hence_none_after_a_fault_or_a_silent_home():
    class Silent(ScriptedBackend):
        def home(self):  # homes (releasing any grasp) but does not say what it holds
            self.homed += 1
            return Outcome(OutcomeStatus.DONE)

    b = Silent(bag_states(), "flat", outcomes={"Lift": [OutcomeStatus.PLANNING_ERROR]})
    b.holding = frozenset({Arm.LEFT})
    ctx = make_context(b)
    ctx.executor.run(Shake(point=(128.0, 128.0)))
    assert ctx.holding() == {Arm.LEFT}
    assert ctx.executor.run(Lift()).holding == frozenset()  # homed: emptied though unreported
    assert ctx.holding() == frozenset()
    ctx.executor.run(Shake(point=(128.0, 128.0)))
    assert ctx.holding() == {Arm.LEFT}
    b.execute = lambda primitive, cancel: 1 / 0  # a backend bug: a fault, state unknown
    assert ctx.executor.run(Shake(point=(128.0, 128.0))).status is OutcomeStatus.FAULT
    assert ctx.holding() == frozenset()


def test_backend_exception_becomes_a_fault_outcome():
    class Broken(ScriptedBackend):
        def execute(self, primitive, cancel: CancelToken) -> Outcome:
            raise RuntimeError("controller lost")

    runner = PrimitiveExecutor(Broken(bag_states(), "flat"), threaded=True)
    outcome = runner.run(Shake(point=(128.0, 128.0)))
    runner.close()
    assert outcome.status is OutcomeStatus.FAULT and "controller lost" in outcome.message


def test_one_primitive_at_a_time():
    b = backend(block=True)
    runner = PrimitiveExecutor(b, threaded=True)
    runner.start(Shake(point=(128.0, 128.0)), node="first")
    with pytest.raises(RuntimeError, match="still running"):
        runner.start(Shake(point=(128.0, 128.0)), node="second")
    runner.close()
    assert runner.records[0].outcome.status is OutcomeStatus.CANCELLED


def test_camera_round_trip_and_scale():
    cam = CameraModel.top_down(160, 120, 0.9, 0.675)
    px = np.array([[0.0, 0.0], [159.0, 119.0], [80.0, 60.0]])
    assert np.allclose(cam.table_to_pixel(cam.pixel_to_table(px)), px)
    assert cam.metres_per_pixel() == pytest.approx(0.9 / 160)
    x, y = cam.pixel_to_table((0.0, 0.0))
    assert x < 0 < y  # row 0 is the far edge (+y), column 0 the left (-x)


def test_workspace_checks_every_point_a_primitive_visits():
    cam = CameraModel.top_down(160, 120, 0.9, 0.675)
    ws = Workspace()
    assert ws.check(Recenter(point=(80.0, 60.0)), cam) is None
    assert "outside" in ws.check(Fold(point=(150.0, 60.0)), cam)  # 28 cm outward from x = 0.4 m
    assert "outside" in ws.check(Lift(height=0.9), cam)
    wide = Dilate(left=(70.0, 60.0), right=(90.0, 60.0), distance=0.5)
    assert "outside" in ws.check(wide, cam)
    # A pin point off the table is refused; a holding gripper's (no pin point) is not visited.
    assert "outside" in ws.check(PinPull(pin=(1.0, 60.0), pull=(80.0, 60.0)), cam)
    assert ws.check(PinPull(pin=None, pull=(80.0, 60.0)), cam) is None


def test_every_primitive_serialises_with_its_kind():
    for cls in ALL_PRIMITIVES:
        assert cls.kind in {
            "Recenter",
            "Rotate",
            "Shake",
            "Fold",
            "Compress",
            "Flip",
            "Dilate",
            "PinPull",
            "InsertObjects",
            "Lift",
        }
    assert Shake(point=(1.0, 2.0)).to_dict() == {
        "kind": "Shake",
        "point": [1.0, 2.0],
        "repetitions": 3,
        "amplitude": 0.7,
        "frequency": 0.4,
        "lift_height": 0.45,
    }


def test_insertion_names_its_objects_and_refuses_a_negative_first():
    p = InsertObjects(targets=((1.0, 2.0),), first_object=1)
    assert list(p.objects) == [1] and p.to_dict()["first_object"] == 1
    assert list(InsertObjects(targets=((1.0, 2.0), (3.0, 4.0))).objects) == [0, 1]
    with pytest.raises(ValueError, match="first_object must be >= 0"):
        InsertObjects(targets=((1.0, 2.0),), first_object=-1)


def test_a_new_primitive_waits_for_a_cancelled_one_to_wind_down():
    import threading as th
    import time as tm

    class SlowStop(ScriptedBackend):
        def execute(self, primitive, cancel):
            self.executed.append(primitive)
            while not cancel.cancelled:
                tm.sleep(0.002)
            tm.sleep(0.2)  # a real arm takes a moment to stop
            return Outcome(OutcomeStatus.CANCELLED)

    b = SlowStop(bag_states(), "flat")
    runner = PrimitiveExecutor(b, threaded=True)
    first = runner.start(Shake(point=(128.0, 128.0)), node="first")
    th.Event().wait(0.05)
    first.cancel()
    second = runner.start(Shake(point=(128.0, 128.0)), node="second")  # no "still running" error
    assert first.done and first.outcome.status is OutcomeStatus.CANCELLED
    second.cancel()
    runner.close()
    assert len(b.executed) == 2
