"""The autobag-bt command: exit codes, outputs, and bad input changing nothing."""

import json
from pathlib import Path

import pytest

import autobag_bt.trial.sweep  # noqa: F401  (imported before any test swaps sys.stderr)
from autobag_bt.cli import main
from autobag_bt.robot import registry as backend_registry
from tests.doubles import BackendEntryPoint, TruthBackend, bag_states

TREE = "trees/autobag.yaml"


def test_validate_ok(capsys):
    assert main(["validate", TREE]) == 0
    assert "ok" in capsys.readouterr().out


def test_validate_bad_file_exits_2_with_file_and_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\ntree:\n  type: Sequense\n  memory: true\n  children: [{type: Lift}]\n")
    assert main(["validate", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:3" in err and "Sequence" in err


def test_dot_shows_every_primitive_and_both_decorators(capsys):
    assert main(["dot", TREE]) == 0
    dot = capsys.readouterr().out
    # Leaf types: one per primitive; insertion is one object per action (InsertObjects).
    for kind in ("Shake", "Compress", "Flip", "Rotate", "Dilate", "PinPull", "InsertNextObject", "Lift"):
        assert f"({kind})" in dot or f"label={kind}," in dot, kind
    assert "(ActionBudget)" in dot and "(RecentreGuard)" in dot and "(Repeat)" in dot


@pytest.mark.parametrize("suffix", [".dot", ".svg", ".png"])
def test_dot_writes_files(tmp_path, suffix):
    out = tmp_path / f"tree{suffix}"
    assert main(["dot", TREE, "-o", str(out)]) == 0
    assert out.stat().st_size > 100


def test_nodes_lists_every_leaf(capsys):
    assert main(["nodes"]) == 0
    out = capsys.readouterr().out
    for name in ("UpwardOpening", "OpeningReady", "BagAreaBelow", "Shake", "Dilate", "ActionBudget", "RecentreGuard"):
        assert name in out


def test_docs_node_catalogue_is_current(capsys):
    main(["nodes", "--markdown"])
    committed = (Path(__file__).resolve().parents[1] / "docs" / "nodes.md").read_text()
    assert capsys.readouterr().out == committed, "regenerate with: autobag-bt nodes --markdown > docs/nodes.md"


def test_docs_parameters_are_current(capsys):
    main(["nodes", "--parameters"])
    committed = (Path(__file__).resolve().parents[1] / "docs" / "parameters.md").read_text()
    assert capsys.readouterr().out == committed, "regenerate with: make docs"


@pytest.fixture
def scripted_backend(monkeypatch):
    made = []

    def factory(**options):
        b = TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"}, contained=1)
        b.options = options
        made.append(b)
        return b

    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"scripted": BackendEntryPoint(factory)})
    return made


def test_run_writes_result_json(tmp_path, scripted_backend):
    out = tmp_path / "run"
    rc = main(
        [
            "run",
            TREE,
            "--backend",
            "scripted",
            "--perception",
            "oracle",
            "--seed",
            "7",
            "--tier",
            "2",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    result = json.loads((out / "result.json").read_text())
    assert result["status"] == "success" and result["seed"] == 7 and result["actions"] == 7
    # the backend has ground truth, so the paper's measures are judged
    assert result["open_bag"] is True and result["placed"] == 2 and result["contained"] == 1
    assert result["success_n1"] and not result["success_n2"] and result["failure_mode"] == "D"
    assert scripted_backend[0].options == {"seed": 7, "tier": 2}
    assert scripted_backend[0].stopped >= 1  # close() leaves the robot stopped


def test_run_unknown_backend_lists_registered(tmp_path, scripted_backend, capsys):
    assert main(["run", TREE, "--backend", "scriptd", "--perception", "oracle", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "Did you mean 'scripted'" in err and "Registered backends: scripted" in err
    assert not (tmp_path / "r").exists()


def test_run_without_perception_says_how_to_choose(tmp_path, scripted_backend, capsys):
    assert main(["run", TREE, "--backend", "scripted", "--out", str(tmp_path / "r")]) == 2
    assert "--perception oracle" in capsys.readouterr().err
    assert not scripted_backend and not (tmp_path / "r").exists()


def test_run_bad_tree_runs_nothing(tmp_path, scripted_backend):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\ntree: {type: Lift, height: 9.0}\n")
    assert main(["run", str(bad), "--backend", "scripted", "--perception", "oracle", "--out", str(tmp_path / "r")]) == 2
    assert not scripted_backend and not (tmp_path / "r").exists()


def test_evaluate_summarises_tiers_in_the_papers_terms(tmp_path, scripted_backend, capsys):
    out = tmp_path / "eval"
    rc = main(
        [
            "evaluate",
            TREE,
            "--backend",
            "scripted",
            "--perception",
            "oracle",
            "--tiers",
            "1",
            "2",
            "--seeds",
            "2",
            "--jobs",
            "1",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["expected"] == 4 and len(summary["trials"]) == 4
    rows = {r["tier"]: r for r in summary["rows"]}
    assert rows[1]["open_bag"] == 2 and rows[1]["success_n1"] == 2 and rows[1]["success_n2"] == 0
    assert rows[1]["failure_modes"]["D"] == 2  # the double keeps one of two bottles
    assert (out / "tier2" / "seed001" / "result.json").exists()
    assert "| 1 | 2 | 2/2 |" in (out / "summary.md").read_text()
    assert {b.options["tier"] for b in scripted_backend} == {1, 2}
    # How each primitive ended, from the run logs: the scripted trial sends six, all done.
    kinds = [
        json.loads(x)["primitive"]["kind"]
        for x in (out / "tier1" / "seed000" / "log.jsonl").read_text().splitlines()
        if json.loads(x)["event"] == "action"
    ]
    prims = {r["primitive"]: r for r in summary["primitives"]}
    assert set(prims) == set(kinds) and sum(r["sent"] for r in prims.values()) == 4 * len(kinds)
    assert all(r["sent"] == r["done"] for r in prims.values())
    assert "| primitive | sent | done |" in (out / "summary.md").read_text()


def test_evaluate_summary_says_which_variant_it_measured(tmp_path, scripted_backend):
    out = tmp_path / "eval"
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--tiers", "1", "--seeds", "1"]
    rc = main([*args, "--jobs", "1", "--option", "friction=shared", "--out", str(out)])
    assert rc == 0
    setup = json.loads((out / "summary.json").read_text())["setup"]
    assert setup == {
        "tree": TREE,
        "backend": "scripted",
        "perception": "oracle",
        "parameters": {},
        "backend_options": {"friction": "shared"},  # the tier is per trial, in the rows
        "tiers": [1],
        "seeds": [0],
        "jobs": 1,
    }
    assert scripted_backend[0].options["friction"] == "shared"
    md = (out / "summary.md").read_text()
    assert f"Tree `{TREE}`" in md and "backend options `friction=shared`" in md


def test_evaluate_reports_progress_on_the_stderr_of_the_call(tmp_path, scripted_backend, capsys):
    # sys.stderr is looked up when evaluate runs, not when the module was imported (it is
    # imported at the top of this file, before capsys replaces sys.stderr).
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--tiers", "1", "--seeds", "2"]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path / "eval")]) == 0
    lines = [x for x in capsys.readouterr().err.splitlines() if x.startswith("[")]
    assert [x.split()[0] for x in lines] == ["[1/2", "[2/2"]
    assert "tier 1 seed 0" in lines[0] and "tier 1 seed 1" in lines[1]


def _run_on(backend, tmp_path, monkeypatch):
    """``autobag-bt run`` of the tree on ``backend`` (registered as "scripted"): exit code and result.json."""
    monkeypatch.setattr(
        backend_registry, "registered_backends", lambda: {"scripted": BackendEntryPoint(lambda **o: backend)}
    )
    out = tmp_path / "run"
    rc = main(["run", TREE, "--backend", "scripted", "--perception", "oracle", "--seed", "0", "--out", str(out)])
    return rc, json.loads((out / "result.json").read_text())


def test_run_whose_reset_fails_exits_3_and_says_why(tmp_path, monkeypatch, capsys):
    # A seed with no state of its tier (the sim's TierMismatchError): no trial ran, which
    # is not a trial that failed; `make run` must not pass it off as one.
    class NoState(TruthBackend):
        def reset(self, seed=None, tier=None):
            raise RuntimeError("no tier-3 state in 8 attempts for seed 0")

        def trial_info(self):
            return {"tier": None, "tier_check": {"requested": 3, "attempts": 8, "tier": 1}}

    rc, result = _run_on(NoState(bag_states(), "upward"), tmp_path, monkeypatch)
    assert rc == 3
    assert result["status"] == "error" and "no tier-3 state" in result["message"]
    # The paper's measures are there, unknown: no trial ran to judge.
    for key in ("open_bag", "placed", "contained", "success_n1", "success_n2", "failure_mode"):
        assert key in result and result[key] is None
    assert result["actions"] == 0
    assert result["tier_check"] == {"requested": 3, "attempts": 8, "tier": 1}  # what the reset made last
    assert "could not run" in capsys.readouterr().err


def test_ctrl_c_during_the_reset_leaves_a_result_and_stops(tmp_path, monkeypatch):
    class Slow(TruthBackend):
        def reset(self, seed=None, tier=None):
            raise KeyboardInterrupt

    rc, result = _run_on(Slow(bag_states(), "upward"), tmp_path, monkeypatch)
    assert rc == 1  # as a Ctrl-C during the run: a result, no traceback
    assert result["status"] == "interrupted" and result["failure_mode"] is None and result["open_bag"] is None


def test_evaluate_one_at_a_time_stops_at_an_interrupted_trial(tmp_path, scripted_backend, monkeypatch, capsys):
    import autobag_bt.trial.sweep as ev

    real, ran = ev._one, []

    def one(cfg):
        ran.append(cfg.seed)
        out = real(cfg)
        if cfg.seed == 1:  # as if Ctrl-C reached this trial's runner
            out["status"] = "interrupted"
        return out

    monkeypatch.setattr(ev, "_one", one)
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--tiers", "1", "--seeds", "4"]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path / "eval")]) == 1
    assert ran == [0, 1]  # seeds 2 and 3 never started
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert summary["interrupted"] is True and len(summary["trials"]) == 2
    assert "interrupted after 2 of 4 trials" in capsys.readouterr().err
    assert "2/4 trials, interrupted" in (tmp_path / "eval" / "summary.md").read_text()


def test_sigterm_during_the_reset_is_an_interrupted_result_and_the_handler_is_put_back(tmp_path, monkeypatch):
    import os
    import signal

    class Killed(TruthBackend):
        def reset(self, seed=None, tier=None):
            os.kill(os.getpid(), signal.SIGTERM)  # as `kill PID` while the bag settles
            raise AssertionError("SIGTERM did not interrupt the reset")

    def unconverted(signum, frame):  # what SIGTERM does unless the trial turns it into Ctrl-C
        raise RuntimeError("SIGTERM reached the default handling")

    before = signal.signal(signal.SIGTERM, unconverted)  # never the default: that would end pytest
    try:
        rc, result = _run_on(Killed(bag_states(), "upward"), tmp_path, monkeypatch)
        assert rc == 1 and signal.getsignal(signal.SIGTERM) is unconverted  # put back after the reset
        assert result["status"] == "interrupted"
    finally:
        signal.signal(signal.SIGTERM, before)


def test_a_failed_reset_of_a_backend_that_cannot_judge_writes_no_measures(tmp_path, monkeypatch):
    from tests.doubles import ScriptedBackend

    class NoJudge(ScriptedBackend):
        def reset(self, seed=None, tier=None):
            raise RuntimeError("camera not found")

        def trial_info(self):
            raise RuntimeError("no trial info either")  # must not stop result.json being written

    rc, result = _run_on(NoJudge(bag_states(), "upward"), tmp_path, monkeypatch)
    assert rc == 3
    assert result["status"] == "error" and "camera not found" in result["message"]
    assert "open_bag" not in result and "failure_mode" not in result and "tier_check" not in result


def test_evaluate_stops_when_ctrl_c_comes_before_a_trial_could_run(tmp_path, scripted_backend, monkeypatch):
    import autobag_bt.trial.sweep as ev

    real = ev._one

    def one(cfg):
        if cfg.seed == 1:
            raise KeyboardInterrupt  # e.g. while the backend loads
        return real(cfg)

    monkeypatch.setattr(ev, "_one", one)
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--tiers", "1", "--seeds", "3"]
    assert main([*args, "--jobs", "1", "--out", str(tmp_path / "eval")]) == 1
    summary = json.loads((tmp_path / "eval" / "summary.json").read_text())
    assert summary["interrupted"] is True and [t["seed"] for t in summary["trials"]] == [0, 1]
    assert summary["trials"][1]["status"] == "interrupted"
    assert summary["trials"][1]["message"] == "Ctrl-C before the trial could run"


def test_a_one_object_tree_is_judged_on_one_object(tmp_path, scripted_backend):
    # The scripted bag keeps 1 of the objects in: with --set objects=1 that is an n = 2
    # ("all contained") success, not mode D.
    out = tmp_path / "run"
    args = ["run", TREE, "--backend", "scripted", "--perception", "oracle", "--seed", "0", "--out", str(out)]
    main([*args, "--set", "objects=1"])
    result = json.loads((out / "result.json").read_text())
    assert result["objects"] == 1 and result["success_n2"] is True and result["failure_mode"] is None
    main([*args[:-1], str(tmp_path / "two")])
    two = json.loads((tmp_path / "two" / "result.json").read_text())
    assert two["objects"] == 2 and two["success_n2"] is False and two["failure_mode"] == "D"
