"""TrialRunner: the run directory, and Ctrl-C leaving the robot stopped with nothing lost."""

import _thread
import json
import threading

from autobag_bt.loader import load_tree
from autobag_bt.runlog import RunLog
from autobag_bt.runner import TrialRunner
from tests.doubles import ScriptedBackend, bag_states, make_context

TREE = "trees/autobag.yaml"
OPEN = {"Rotate": "upward", "Dilate": "ready"}


def test_run_writes_result_log_and_step_images(tmp_path):
    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN)
    ctx = make_context(backend, threaded=True)
    result = TrialRunner(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None).run(extra={"seed": 3})
    ctx.skills.close()
    assert result.status == "success"
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "success" and data["seed"] == 3
    assert data["actions"] == 6 == len(backend.executed)
    lines = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    actions = [x for x in lines if x["event"] == "action"]
    assert [a["primitive"]["kind"] for a in actions] == backend.kinds()
    assert all(a["outcome"]["status"] == "done" for a in actions)
    assert all("A_CH" in a["metrics_after"] for a in actions)
    assert any(x["event"] == "tick" for x in lines) and lines[-1]["event"] == "end"
    assert len(list((tmp_path / "steps").glob("*.png"))) == 6
    assert (tmp_path / "tree.dot").read_text().startswith("digraph")
    import cv2

    video = cv2.VideoCapture(str(tmp_path / "trial.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 6


def test_ctrl_c_halts_the_skill_stops_the_robot_and_keeps_the_log(tmp_path):
    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN, block=True)
    ctx = make_context(backend, threaded=True)
    runner = TrialRunner(load_tree(TREE), ctx, log=RunLog(tmp_path), period=0.001, out=None)

    def press_ctrl_c():
        backend.started.wait(5.0)
        _thread.interrupt_main()

    threading.Thread(target=press_ctrl_c, daemon=True).start()
    result = runner.run()
    assert result.status == "interrupted"
    assert backend.stopped >= 1
    record = ctx.skills.records[0]
    assert record.outcome is not None and record.outcome.status.value == "cancelled"
    assert ctx.skills.active is None
    data = json.loads((tmp_path / "result.json").read_text())
    assert data["status"] == "interrupted"
    log = [json.loads(x) for x in (tmp_path / "log.jsonl").read_text().splitlines()]
    assert log[-1]["event"] == "end"
    assert any(x["event"] == "action" and x["outcome"]["status"] == "cancelled" for x in log)
    ctx.skills.close()


def test_status_lines_only_when_something_changes(tmp_path):
    import io

    backend = ScriptedBackend(bag_states(), "upward", transitions=OPEN)
    ctx = make_context(backend, threaded=True)
    out = io.StringIO()
    result = TrialRunner(load_tree(TREE), ctx, period=0.001, out=out).run()
    ctx.skills.close()
    lines = out.getvalue().splitlines()
    assert lines[-1].startswith("success")
    states = [line.split("  ", 1)[1] for line in lines[:-1]]
    assert states and all(a != b for a, b in zip(states, states[1:], strict=False))  # one line per change
    assert len(lines) - 1 <= result.ticks
