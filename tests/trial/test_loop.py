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
from autobag_bt.trial.rundir import RUN_ENTRIES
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
    # --overwrite deletes exactly what a run writes: it must know every entry.
    assert {p.name for p in tmp_path.iterdir()} <= RUN_ENTRIES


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
    (action,) = _every_action_logged(tmp_path)  # the action the camera died after: no frame to show
    assert action["metrics_error"] == "OSError: camera lost" and action["image"] is None
    assert "camera lost" in action["image_error"]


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


def test_a_second_ctrl_c_while_the_verdict_is_drawn_up_still_leaves_a_judged_result(tmp_path):
    class OnceInterruptedJudge(Judge):
        calls = 0

        def verdict(self, flags, *, ended=True):
            self.calls += 1
            if self.calls == 1:
                raise KeyboardInterrupt
            return super().verdict(flags, ended=ended)

    backend = _CtrlC(bag_states(), "flat", transitions={"Flip": "sideways", "Shake": "flat"}, placed=0)
    ctx = make_context(backend)
    judge = OnceInterruptedJudge(backend, 2)
    result = TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None, judge=judge).run()
    ctx.executor.close()
    data = json.loads((tmp_path / "result.json").read_text())
    assert judge.calls == 2 and result.status == "interrupted" == data["status"] and data["open_bag"] is False


def test_spent_budget_ends_as_gave_up_not_success(tmp_path):
    backend = ScriptedBackend(
        bag_states(), "flat", transitions={"Shake": "flat", "Compress": "flat", "Flip": "sideways"}
    )
    ctx = make_context(backend, threaded=False)
    result = TrialLoop(load_tree(TREE), ctx, period=0.0, out=None).run()
    assert result.status == "gave_up" and result.flags.budget_exhausted is True
    assert result.actions == 15 + 3  # the budget's 15, then Pin-Pull, Pin-Pull, Lift


# --- An interrupt (SIGTERM or Ctrl-C) landing anywhere in the logging of an action ---------


def _every_action_logged(run_dir):
    """Check that every action of ``result.json`` is in ``log.jsonl`` once, in order; return the events."""
    data = json.loads((run_dir / "result.json").read_text())
    lines = [json.loads(x) for x in (run_dir / "log.jsonl").read_text().splitlines()]
    actions = [x for x in lines if x["event"] == "action"]
    assert [a["index"] for a in actions] == list(range(data["actions_total"]))
    assert sum(a["counted"] for a in actions) == data["actions"]
    assert lines[-1]["event"] == "end"
    return actions


def _video_frames(run_dir):
    import cv2

    video = cv2.VideoCapture(str(run_dir / "trial.mp4"))
    assert video.isOpened()  # finalised: a cut MPEG-4 file has no index and does not open
    n = 0
    while video.read()[0]:
        n += 1
    return n


class _InterruptOnce(RunLog):
    """A run log whose ``method`` raises KeyboardInterrupt once, the first time ``when(*args)`` holds."""

    def __init__(self, out_dir, method, when=lambda *a: True):
        super().__init__(out_dir)
        self.cut = False
        original = getattr(self, method)

        def cut_once(*args, **kwargs):
            if not self.cut and when(*args):
                self.cut = True
                raise KeyboardInterrupt("signal 15")
            return original(*args, **kwargs)

        setattr(self, method, cut_once)


def _run(backend, log):
    ctx = make_context(backend, threaded=True)
    result = TrialLoop(load_tree(TREE), ctx, log=log, period=0.001, out=None).run()
    ctx.executor.close()
    return result


def test_an_interrupt_in_a_step_image_still_logs_the_action(tmp_path):
    log = _InterruptOnce(tmp_path, "step_image", when=lambda index, *a: index == 0)
    result = _run(ScriptedBackend(bag_states(), "upward", transitions=OPEN), log)
    assert log.cut and result.status == "interrupted" and result.actions == 1
    (rotate,) = _every_action_logged(tmp_path)
    assert rotate["primitive"]["kind"] == "Rotate" and rotate["outcome"]["status"] == "done"
    assert "A_CH" in rotate["metrics_after"]
    assert rotate["image"] is None and rotate["image_error"].startswith("interrupted")
    assert _video_frames(tmp_path) == round(VIDEO_FPS * STEP_HOLD_S)  # the initial frame only


def test_an_interrupt_in_the_action_event_is_caught_up_on_at_the_end(tmp_path):
    log = _InterruptOnce(tmp_path, "event", when=lambda kind, *a: kind == "action")
    result = _run(ScriptedBackend(bag_states(), "upward", transitions=OPEN), log)
    assert log.cut and result.status == "interrupted" and result.actions == 1
    (rotate,) = _every_action_logged(tmp_path)
    assert rotate["image"] == "steps/000_Rotate.png" and (tmp_path / rotate["image"]).exists()


def test_an_interrupt_in_the_motion_clip_keeps_the_frames_so_far_and_the_step_image(tmp_path):
    class CutClip(RunLog):
        cut = False

        def motion(self, frames, caption):
            if not self.cut:  # SIGTERM lands after the first frame of the first clip
                self.cut = True
                super().motion(frames[:1], caption)
                raise KeyboardInterrupt("signal 15")
            return super().motion(frames, caption)

    log = CutClip(tmp_path)
    result = _run(FilmingBackend(bag_states(), "upward", transitions=OPEN), log)
    assert log.cut and result.status == "interrupted"
    (rotate,) = _every_action_logged(tmp_path)
    assert rotate["motion_frames"] == 1
    assert rotate["motion_error"] == "interrupted (Ctrl-C or SIGTERM): 1 of 3 frames written"
    assert rotate["image"] == "steps/000_Rotate.png" and (tmp_path / rotate["image"]).exists()
    hold = round(VIDEO_FPS * STEP_HOLD_S)
    assert _video_frames(tmp_path) == hold + 1 + hold  # initial, the clip so far, Rotate's step image


def test_an_interrupt_while_the_motion_is_fetched_still_logs_the_action(tmp_path):
    class CutFetch(FilmingBackend):
        cut = False

        def motion_frames(self):
            if not self.cut:
                self.cut = True
                raise KeyboardInterrupt("signal 15")
            return super().motion_frames()

    backend = CutFetch(bag_states(), "upward", transitions=OPEN)
    result = _run(backend, RunLog(tmp_path))
    assert backend.cut and result.status == "interrupted"
    (rotate,) = _every_action_logged(tmp_path)
    assert rotate["motion_error"].startswith("interrupted") and "A_CH" in rotate["metrics_after"]
    assert rotate["image"] == "steps/000_Rotate.png"


def test_sigterm_while_an_action_is_logged_loses_no_action(tmp_path):
    import os

    class SigtermInImage(RunLog):
        sent = False

        def step_image(self, index, *args):
            if index == 1 and not self.sent:  # a real SIGTERM, mid-way through Dilate's image
                self.sent = True
                os.kill(os.getpid(), signal.SIGTERM)
            return super().step_image(index, *args)

    log = SigtermInImage(tmp_path)
    result = _run(ScriptedBackend(bag_states(), "upward", transitions=OPEN), log)
    assert log.sent and result.status == "interrupted"
    actions = _every_action_logged(tmp_path)
    assert [a["primitive"]["kind"] for a in actions[:2]] == ["Rotate", "Dilate"]
    assert actions[0]["image"] == "steps/000_Rotate.png"
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # the run's handler is gone again


@pytest.mark.filterwarnings("ignore::pytest.PytestUnraisableExceptionWarning")
def test_a_sigterm_whose_exception_python_ignored_still_ends_the_run(tmp_path):
    class Finaliser:
        def __del__(self):  # SIGTERM handled in a finaliser: Python only prints the KeyboardInterrupt
            signal.raise_signal(signal.SIGTERM)

    class SigtermInFinaliser(ScriptedBackend):
        def observe(self, **kw):
            if len(self.executed) == 1 and not hasattr(self, "sent"):
                self.sent = True
                Finaliser()  # dropped at once
            return super().observe(**kw)

    backend = SigtermInFinaliser(bag_states(), "upward", transitions=OPEN)
    result = _run(backend, RunLog(tmp_path))
    assert backend.sent and result.status == "interrupted" and result.ticks == 1  # not run to its end
    _every_action_logged(tmp_path)


def _spy_on_result_json(monkeypatch) -> dict:
    """What the run directory held when ``result.json`` was written (filled in by a patched ``write_json``)."""
    seen: dict = {}
    real = RunLog.write_json

    def spy(self, name, data):
        if name == "result.json":
            lines = (self.dir / "log.jsonl").read_text().splitlines()
            seen.update(
                log_closed=self._log.closed,
                video_open=self._video is not None,
                last_event=json.loads(lines[-1])["event"] if lines else None,
                files={p.relative_to(self.dir).as_posix() for p in self.dir.rglob("*") if p.is_file()},
            )
        return real(self, name, data)

    monkeypatch.setattr(RunLog, "write_json", spy)
    return seen


def test_result_json_is_the_last_file_written_once_the_log_and_video_are_complete(tmp_path, monkeypatch):
    # A sweep's --resume keeps a trial whose result.json is there: every other file must be complete by then.
    seen = _spy_on_result_json(monkeypatch)
    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN)
    ctx = make_context(backend, threaded=True)
    TrialLoop(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None).run()
    ctx.executor.close()
    assert (seen["log_closed"], seen["video_open"], seen["last_event"]) == (True, False, "end")
    files = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*") if p.is_file()}
    assert files - seen["files"] == {"result.json"}  # nothing was written after it, no temp file is left
    newest = max(p.stat().st_mtime_ns for p in tmp_path.rglob("*") if p.is_file())
    assert (tmp_path / "result.json").stat().st_mtime_ns == newest


def test_a_trial_whose_reset_failed_writes_result_json_last_too(tmp_path, monkeypatch):
    from autobag_bt.trial.compose import _no_trial

    seen = _spy_on_result_json(monkeypatch)
    _no_trial(ScriptedBackend(bag_states(), "upward"), tmp_path, {}, RuntimeError("no tier-3 state"))
    assert seen["log_closed"] and seen["files"] == {"log.jsonl"}
    assert json.loads((tmp_path / "result.json").read_text())["message"].startswith("reset failed")
