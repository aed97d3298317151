"""Reading how each primitive ended out of a run log."""

import io
import json
import os
import time
from pathlib import Path

import pytest

from autobag_bt.robot import registry as backend_registry
from autobag_bt.trial.compose import TrialConfig
from autobag_bt.trial.result import RESET_FAILED
from autobag_bt.trial.sweep import Summary, evaluate, primitive_outcomes
from autobag_bt.trial.tables import markdown as table_markdown
from tests.doubles import BackendEntryPoint, ScriptedBackend, bag_states


@pytest.fixture
def scripted(monkeypatch):
    """A "scripted" backend, registered: the sweep checks each tier's set-up before it starts."""
    entry = BackendEntryPoint(lambda **o: ScriptedBackend(bag_states(), "upward"))
    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"scripted": entry})


def _action(kind, status):
    return json.dumps({"event": "action", "primitive": {"kind": kind}, "outcome": {"status": status}})


def test_primitive_outcomes_counts_kinds_and_statuses_and_survives_a_cut_line(tmp_path):
    log = tmp_path / "log.jsonl"
    lines = [json.dumps({"event": "start"}), _action("Flip", "missed_grasp"), _action("Flip", "done")]
    lines += [_action("Dilate", "done"), '{"event": "act']  # the last line cut short by a crash
    log.write_text("\n".join(lines) + "\n")
    assert primitive_outcomes(log) == {"Flip": {"missed_grasp": 1, "done": 1}, "Dilate": {"done": 1}}
    assert primitive_outcomes(tmp_path / "missing.jsonl") == {}


def test_summary_adds_up_primitive_outcomes_over_trials():
    s = Summary(expected=2)
    s.trials = [
        {"tier": 1, "seed": 0, "wall_s": 1.0, "primitives": {"Flip": {"done": 1, "missed_grasp": 2}}},
        {"tier": 1, "seed": 1, "wall_s": 1.0, "primitives": {"Flip": {"missed_grasp": 1}, "Lift": {"done": 1}}},
    ]
    rows = {r["primitive"]: r for r in s.primitive_rows()}
    assert rows["Flip"] == {"primitive": "Flip", "sent": 4, "done": 1, "missed_grasp": 3}
    assert rows["Lift"]["sent"] == 1
    md = s.markdown()
    assert "| primitive | sent | done | missed_grasp |" in md and "| Flip | 4 | 1 | 3 |" in md


def test_summary_json_is_strict_json_when_a_trial_has_an_infinite_elongation(tmp_path):
    # A tier-3 state whose rim is hidden has E_CH = inf in its tier check; json.dumps would
    # write a bare Infinity, which strict JSON readers refuse.
    s = Summary(expected=1)
    s.trials = [{"tier": 3, "seed": 0, "wall_s": 1.0, "tier_check": {"elongation": float("inf")}, "primitives": {}}]
    s.write(tmp_path)

    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    data = json.loads((tmp_path / "summary.json").read_text(), parse_constant=refuse)
    assert data["trials"][0]["tier_check"]["elongation"] == "inf"


def test_summary_counts_failures_in_no_mode_and_says_what_its_rates_count():
    s = Summary(expected=3)
    judged = {"tier": 2, "wall_s": 1.0, "status": "failure", "open_bag": False, "placed": 0, "contained": 0}
    judged |= {"success_n1": False, "success_n2": False, "actions": 4, "primitives": {}}
    s.trials = [
        {**judged, "seed": 0, "failure_mode": None},  # stopped on its own, budget left
        {**judged, "seed": 1, "failure_mode": "A", "actions": 15},
        {"tier": 2, "seed": 2, "wall_s": 1.0, "status": "error", "message": "crashed", "primitives": {}},
    ]
    (row,) = s.rows()
    assert row["failure_modes"]["A"] == 1 and row["other_failures"] == 1 and row["errors"] == 1
    assert row["started"] == 3 and row["no_state"] == 0
    md = s.markdown()
    assert "| 2 | 3 | 0/3 |" in md and "| 1/0/0/0/0 (+1 in no mode) | 1 |" in md
    assert "count over the trials that started" in md and "over the judged trials only" in md


def test_summary_counts_over_started_trials_and_names_those_without_a_state():
    s = Summary(expected=3)
    won = {"tier": 1, "wall_s": 1.0, "status": "success", "open_bag": True, "placed": 1, "contained": 1}
    won |= {"success_n1": True, "success_n2": False, "actions": 6, "failure_mode": None, "primitives": {}}
    no_state = {"tier": 1, "wall_s": 0.1, "status": "error", "primitives": {}}
    s.trials = [
        {**won, "seed": 0},
        {**no_state, "seed": 1, "message": f"{RESET_FAILED}: no tier-1 state for seed 1"},
        {**no_state, "seed": 2, "message": f"{RESET_FAILED}: no tier-1 state for seed 2"},
    ]
    (row,) = s.rows()
    assert (row["trials"], row["started"], row["no_state"], row["errors"]) == (3, 1, 2, 2)
    md = s.markdown()
    assert "| 1 | 3 | 1/1 (+2 no state) |" in md and "| 1/1 (+2 no state) | 0/1 (+2 no state) |" in md


def test_summary_and_table_give_a_cell_the_same_numbers():
    base = {"method": "autobag", "bag": "train1", "tier": 1, "status": "failure", "open_bag": False}
    base |= {"success_n1": False, "success_n2": False, "failure_mode": "A", "primitives": {}}
    s = Summary(expected=3)
    s.trials = [
        {**base, "seed": i, "placed": p, "contained": p, "actions": a, "wall_s": w}
        for i, (p, a, w) in enumerate([(0, 15, 100.0), (1, 12, 200.0), (2, 18, 330.0)])
    ]
    (row,) = s.rows()
    # mean 1.0, sample std 1.0 (the population std would be 0.8)
    assert (row["placed"], row["contained"], row["actions"]) == ("1.0 ± 1.0", "1.0 ± 1.0", "15.0 ± 3.0")
    assert row["wall_s"] == "210.0 ± 115.3"
    assert "| 0/3 | 1.0 ± 1.0 | 1.0 ± 1.0 | 0/3 | 0/3 |" in table_markdown(s.trials, ["autobag"])
    assert "| 0/3 | 1.0 ± 1.0 | 1.0 ± 1.0 | 0/3 | 0/3 |" in s.markdown()


def die_on_seed_1(cfg):
    """A worker that dies natively on seed 1 and returns a judged trial otherwise."""
    if cfg.seed == 1:  # one action logged, then a native crash
        Path(cfg.out).mkdir(parents=True, exist_ok=True)
        (Path(cfg.out) / "log.jsonl").write_text(_action("Shake", "done") + "\n")
        os._exit(3)
    judged = {"open_bag": False, "placed": 0, "contained": 0, "success_n1": False, "success_n2": False, "actions": 15}
    return {"status": "failure", "seed": cfg.seed, "tier": cfg.backend_options.get("tier"), "wall_s": 0.1} | judged


def test_a_worker_that_dies_ends_the_sweep_with_its_trials_recorded_as_errors(tmp_path, scripted):
    base = TrialConfig(tree=Path("trees/autobag.yaml"), backend="scripted", perception="oracle")
    lines = io.StringIO()
    summary = evaluate(base, tiers=[1], seeds=range(4), jobs=2, out=tmp_path, progress=lines, worker=die_on_seed_1)
    assert sorted(t["seed"] for t in summary.trials) == [0, 1, 2, 3]  # none lost, none counted twice
    died = [t for t in summary.trials if "worker process died" in t.get("message", "")]
    # Seed 1's worker died; the others finished or went down with the pool (timing decides).
    assert 1 in {t["seed"] for t in died} and all(t["status"] == "error" for t in died)
    (crashed,) = [t for t in died if t["seed"] == 1]
    assert crashed["wall_s"] is None and crashed["primitives"] == {"Shake": {"done": 1}}  # its partial log
    assert json.loads((tmp_path / "summary.json").read_text())["rows"][0]["errors"] == len(died)
    assert "seed 1: error" in lines.getvalue()


def interrupted_on_seed_0(cfg):
    """A worker that marks each trial it starts; seed 0's is interrupted at once, the others end 0.3 s after it."""
    Path(cfg.out).mkdir(parents=True, exist_ok=True)
    (Path(cfg.out) / "started").write_text("")
    if cfg.seed == 0:
        return {"status": "interrupted", "seed": 0, "tier": 1, "wall_s": 0.0}
    first = Path(cfg.out).parent / "seed000" / "started"
    for _ in range(200):  # end after seed 0 has ended (worker start-up times differ)
        if first.exists():
            break
        time.sleep(0.05)
    time.sleep(0.3)
    return die_on_seed_1(cfg) if cfg.seed != 1 else {"status": "failure", "seed": 1, "tier": 1, "wall_s": 0.3}


def test_a_trial_interrupted_in_a_worker_ends_the_sweep_after_those_in_flight(tmp_path, scripted):
    base = TrialConfig(tree=Path("trees/autobag.yaml"), backend="scripted", perception="oracle")
    s = evaluate(base, tiers=[1], seeds=range(6), jobs=2, out=tmp_path, progress=None, worker=interrupted_on_seed_0)
    assert s.interrupted
    assert sorted(t["seed"] for t in s.trials) == [0, 1]  # seed 1 was in flight and is recorded
    started = sorted(int(p.parent.name[4:]) for p in tmp_path.glob("autobag/default/tier1/seed*/started"))
    assert started == [0, 1]  # nothing was queued behind them to run on after the interruption
    assert json.loads((tmp_path / "summary.json").read_text())["interrupted"] is True
