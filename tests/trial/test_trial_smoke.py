"""A whole short AutoBag trial in MuJoCo, through the CLI, in CI time (the main job's smoke test)."""

import json

import pytest

pytest.importorskip("mujoco")

from autobag_bt.cli import main

pytestmark = pytest.mark.sim

RESULT_FIELDS = {
    "open_bag",
    "placed",
    "contained",
    "success_n1",
    "success_n2",
    "actions",
    "failure_mode",
    "tier",
    "bag",
    "seed",
    "tree",
    "status",
}


def test_short_trial_writes_a_complete_run_directory(tmp_path):
    out = tmp_path / "run"
    rc = main(
        [
            "run",
            "trees/autobag.yaml",
            "--backend",
            "mujoco",
            "--perception",
            "oracle",
            "--bag",
            "train1",
            "--tier",
            "2",
            "--seed",
            "0",
            "--set",
            "T=2",
            "--time-limit",
            "400",
            "--out",
            str(out),
        ]
    )
    result = json.loads((out / "result.json").read_text())
    assert rc == (0 if result["status"] == "success" else 1)
    assert set(result) >= RESULT_FIELDS, RESULT_FIELDS - set(result)
    assert result["status"] in ("success", "gave_up", "failure")  # ran to its end
    assert result["tier"] == 2 and result["bag"] == "train1" and result["seed"] == 0
    assert result["failure_mode"] in (None, "A", "B", "C", "D", "E")
    assert result["success_n2"] == (result["failure_mode"] is None)
    log = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    actions = [e for e in log if e["event"] == "action"]
    assert actions and all("metrics_after" in a for a in actions)
    assert [a["primitive"]["kind"] for a in actions][-1] in ("Lift", "PinPull")  # the formal lift was attempted
    assert (out / "steps" / "initial.png").exists() and (out / "trial.mp4").stat().st_size > 0
