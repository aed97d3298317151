"""The primitive executor: workspace refusals, planning errors, holding, faults, one primitive at a time."""

import pytest

from autobag_bt.primitives import Arm, Lift, Shake
from autobag_bt.robot.backend import CancelToken, Outcome, OutcomeStatus
from autobag_bt.robot.executor import PrimitiveExecutor
from tests.doubles import ScriptedBackend, bag_states, make_context


def backend(**kw):
    return ScriptedBackend(bag_states(), "flat", **kw)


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
