"""TrialLoop: the run directory, and Ctrl-C leaving the robot stopped with nothing lost."""

import _thread
import json
import signal
import threading

import numpy as np
import pytest

from autobag_bt.tree.loader import load_tree
from autobag_bt.trial.judge import Judge
from autobag_bt.trial.loop import TrialLoop
from autobag_bt.trial.runlog import STEP_HOLD_S, VIDEO_FPS, RunLog
from tests.doubles import ScriptedBackend, TruthBackend, bag_states, make_context

TREE = "trees/autobag.yaml"
OPEN = {"Rotate": "upward", "Dilate": "ready"}


def test_run_writes_result_log_and_step_images(tmp_path):
    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN)
    ctx = make_context(backend, threaded=True)
    result = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None).run(extra={"seed": 3})
    ctx.executor.close()
    assert result.status == "success"
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "success" and data["seed"] == 3
    assert data["actions"] == 7 == len(backend.executed)  # two insertions
    lines = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    actions = [x for x in lines if x["event"] == "action"]
    assert [a["primitive"]["kind"] for a in actions] == backend.kinds()
    assert all(a["outcome"]["status"] == "done" for a in actions)
    assert all("A_CH" in a["metrics_after"] for a in actions)
    assert lines[-1]["event"] == "end"
    ticks = [x for x in lines if x["event"] == "tick"]
    # Tick 1 looks for an initial opening; the memory Sequences never tick that check again,
    # so no later snapshot lists it as visited (though it is still SUCCESS).
    assert "Initial opening?" in ticks[0]["visited"]
    assert len(ticks) > 1 and all("Initial opening?" not in t["visited"] for t in ticks[1:])
    steps = tmp_path / "steps"
    assert (steps / "initial.png").exists() and (steps / "initial_labels.png").exists()
    assert len([p for p in steps.glob("0*.png") if not p.stem.endswith("_labels")]) == 7
    import cv2 as _cv2

    labels = _cv2.imread(str(steps / "006_Lift_labels.png"), _cv2.IMREAD_UNCHANGED)
    assert labels.dtype.name == "uint8" and set(np.unique(labels)) <= {0, 1, 2, 3}
    assert (tmp_path / "tree.dot").read_text().startswith("digraph")
    import cv2

    video = cv2.VideoCapture(str(tmp_path / "trial.mp4"))
    hold = round(VIDEO_FPS * STEP_HOLD_S)
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 8 * hold  # initial state + one per action, each held


class FilmingBackend(ScriptedBackend):
    """A scripted backend that also "films" each primitive: three frames of one colour."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.pending = []

    def execute(self, primitive, cancel):
        out = super().execute(primitive, cancel)
        self.pending += [np.full((60, 80, 3), (250, 200, 0), np.uint8)] * 3
        return out

    def motion_frames(self):
        out, self.pending = self.pending, []
        return out


def test_motion_frames_of_a_motion_source_go_into_the_video_between_decision_frames(tmp_path):
    import cv2

    from autobag_bt.robot.capabilities import MotionSource

    backend = FilmingBackend(bag_states(), "upward", transitions=OPEN)
    assert isinstance(backend, MotionSource)
    ctx = make_context(backend, threaded=True)
    TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None).run()
    ctx.executor.close()
    actions = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    actions = [a for a in actions if a["event"] == "action"]
    assert [a["motion_frames"] for a in actions] == [3] * 7
    assert backend.pending == []  # drained
    video = cv2.VideoCapture(str(tmp_path / "trial.mp4"))
    hold = round(VIDEO_FPS * STEP_HOLD_S)
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 8 * hold + 7 * 3
    for _ in range(hold):  # the initial decision frame
        video.read()
    ok, frame = video.read()  # the first motion frame: film on the left, under the caption bar
    assert ok
    h, w = frame.shape[:2]
    left = cv2.cvtColor(frame[30:, : w // 2 - 4], cv2.COLOR_BGR2RGB).reshape(-1, 3).mean(axis=0)
    assert np.allclose(left, (250, 200, 0), atol=25), left


@pytest.fixture
def sigint_handler():
    """Python's own SIGINT handler, as under a terminal.

    A process started in the background by a non-interactive shell ignores SIGINT, and
    then ``interrupt_main()`` does nothing.
    """
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_halts_the_skill_stops_the_robot_and_keeps_the_log(tmp_path, sigint_handler):
    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN, block=True)
    ctx = make_context(backend, threaded=True)
    runner = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None)

    def press_ctrl_c():
        backend.started.wait(5.0)
        _thread.interrupt_main()
        threading.Event().wait(20.0)
        backend.block = False  # never hang the suite, even if the interrupt got lost

    threading.Thread(target=press_ctrl_c, daemon=True).start()
    result = runner.run()
    assert result.status == "interrupted"
    assert backend.stopped >= 1
    assert runner.tree.root.status.value == "INVALID"  # every node halted, not just the primitive
    leaf = next(n for n in runner.tree.root.iterate() if n.name == "Align minor axis")
    assert leaf.status.value == "INVALID"  # terminate(INVALID) ran; the primitive itself is asserted below
    record = ctx.executor.records[0]
    assert record.outcome is not None and record.outcome.status.value == "cancelled"
    assert ctx.executor.active is None
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "interrupted"
    log = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert log[-1]["event"] == "end"
    assert any(x["event"] == "action" and x["outcome"]["status"] == "cancelled" for x in log)
    ctx.executor.close()


def test_status_lines_only_when_something_changes(tmp_path):
    import io

    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN)
    ctx = make_context(backend, threaded=True)
    out = io.StringIO()
    result = TrialLoop(load_tree(TREE), ctx, period=0.001, out=out).run()
    ctx.executor.close()
    lines = out.getvalue().splitlines()
    assert lines[-1].startswith("success")
    states = [line.split("  ", 1)[1] for line in lines[:-1]]
    assert states and all(a != b for a, b in zip(states, states[1:], strict=False))  # one line per change
    assert len(lines) - 1 <= result.ticks


class FailingObserve(ScriptedBackend):
    """The camera dies after the first action."""

    def observe(self, **kw):
        if self.executed:
            raise OSError("camera lost")
        return super().observe(**kw)


def test_an_error_still_writes_result_json_and_stops_the_robot(tmp_path):
    import pytest

    backend = FailingObserve(bag_states(), "upward", transitions=OPEN)
    ctx = make_context(backend, threaded=True)
    with pytest.raises(OSError, match="camera lost"):
        TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None).run()
    ctx.executor.close()
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "error" and "camera lost" in data["message"]
    assert backend.stopped >= 1
    assert json.loads((tmp_path / "log.jsonl").read_text().splitlines()[-1])["event"] == "end"


def test_time_limit_halts_the_run(tmp_path):
    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN, block=True)
    ctx = make_context(backend, threaded=True)
    result = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, time_limit=0.3, out=None).run()
    ctx.executor.close()
    assert result.status == "timeout"
    assert ctx.executor.records[0].outcome.status.value == "cancelled"


def test_a_timed_out_trial_keeps_its_measures_so_far_and_no_failure_mode(tmp_path):
    # Nothing in the trial ended it but the wall clock: "budget reached" (A) would be false.
    backend = TruthBackend(bag_states(), "upward", transitions=OPEN, block=True)
    ctx = make_context(backend, threaded=True)
    judge = Judge(backend, objects=2)
    runner = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, time_limit=0.3, out=None, judge=judge)
    runner.run()
    ctx.executor.close()
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "timeout"
    assert data["failure_mode"] is None and data["open_bag"] is False and data["success_n1"] is False


class _CtrlC(TruthBackend):
    """A judging backend on which Ctrl-C arrives once, a few frames into the trial (``pressed`` 1)."""

    pressed = 0

    def observe(self, **kw):
        if self.frames >= 3 and not self.pressed:
            self.pressed = 1
            raise KeyboardInterrupt
        return super().observe(**kw)


def test_an_interrupted_trial_has_no_failure_mode(tmp_path):
    backend = _CtrlC(bag_states(), "flat", transitions={"Flip": "sideways", "Shake": "flat"}, placed=0)
    ctx = make_context(backend)
    runner = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None, judge=Judge(backend, 2))
    result = runner.run()
    ctx.executor.close()
    data = json.loads((tmp_path / "result.json").read_text())
    assert result.status == "interrupted" and data["status"] == "interrupted"
    assert data["failure_mode"] is None and data["open_bag"] is False


def test_a_second_ctrl_c_during_clean_up_still_leaves_a_result(tmp_path, capsys):
    class TwiceCtrlC(_CtrlC):
        def stop(self):
            super().stop()
            if self.pressed == 1:  # the second, while the robot is being stopped
                self.pressed = 2
                raise KeyboardInterrupt

    backend = TwiceCtrlC(bag_states(), "flat", transitions={"Flip": "sideways", "Shake": "flat"}, placed=0)
    ctx = make_context(backend)
    result = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None).run()
    ctx.executor.close()
    assert result.status == "interrupted" and backend.pressed == 2 and backend.stopped >= 1
    assert json.loads((tmp_path / "result.json").read_text())["status"] == "interrupted"
    assert "Ctrl-C again" in capsys.readouterr().err


def test_spent_budget_ends_as_gave_up_not_success(tmp_path):
    backend = ScriptedBackend(
        bag_states(), "flat", transitions={"Shake": "flat", "Compress": "flat", "Flip": "sideways"}
    )
    ctx = make_context(backend, threaded=False)
    result = TrialLoop(load_tree(TREE), ctx, period=0.0, out=None).run()
    assert result.status == "gave_up" and result.flags.budget_exhausted is True
    assert result.actions == 15 + 3  # the budget's 15, then Pin-Pull, Pin-Pull, Lift
