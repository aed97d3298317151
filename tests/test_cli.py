"""The autobag-bt command: exit codes, outputs, and bad input changing nothing."""

import dataclasses
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import autobag_bt.trial.sweep  # noqa: F401  (imported before any test swaps sys.stderr)
from autobag_bt.cli import build_parser, main
from autobag_bt.perception.learned import DEFAULT_MODEL_DIR, UNetPerception, sha256
from autobag_bt.robot import registry as backend_registry
from autobag_bt.trial.compose import TrialConfig, make_model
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


def test_run_sees_through_the_shipped_model_by_default():
    args = build_parser().parse_args(["run", TREE])
    assert args.perception == "unet"
    model = make_model(TrialConfig(tree=TREE))
    assert isinstance(model, UNetPerception)
    assert model.describe()["sha256"] == sha256(DEFAULT_MODEL_DIR / "model.pt")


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
    assert (out / "autobag" / "default" / "tier2" / "seed001" / "result.json").exists()
    assert "| 1 | 2 | 2/2 |" in (out / "summary.md").read_text()
    assert {b.options["tier"] for b in scripted_backend} == {1, 2}
    # How each primitive ended, from the run logs: the scripted trial sends six, all done.
    kinds = [
        json.loads(x)["primitive"]["kind"]
        for x in (out / "autobag" / "default" / "tier1" / "seed000" / "log.jsonl").read_text().splitlines()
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
    assert setup["methods"]["autobag"]["tree"] == TREE and len(setup["methods"]["autobag"]["sha256"]) == 64
    del setup["methods"]
    assert setup == {
        "backend": "scripted",
        "perception": "oracle",
        "perception_options": {},
        "parameters": {},
        "time_limit": None,
        "bags": ["default"],
        "backend_options": {"friction": "shared"},  # the tier is per trial, in the rows
        "backend_config": {"bag": None, "friction": "shared", "seed": 0, "tier": 1},  # the first trial's, whole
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


def test_a_crash_during_the_trial_exits_3_and_leaves_a_result_and_the_robot_stopped(tmp_path, monkeypatch, capsys):
    class BrokenCamera(TruthBackend):
        looks = 0
        stops = 0

        def observe(self, **kw):
            self.looks += 1
            if self.looks > 2:  # after the reset's frame and the first look: the camera fails
                raise OSError("camera unplugged")
            return super().observe(**kw)

        def stop(self):
            self.stops += 1
            super().stop()

    backend = BrokenCamera(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"})
    rc, result = _run_on(backend, tmp_path, monkeypatch)
    err = capsys.readouterr().err
    assert rc == 3 and result["status"] == "error" and "OSError: camera unplugged" in result["message"]
    assert "autobag-bt run: the trial crashed: OSError: camera unplugged" in err and backend.stops >= 1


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


# -- bad input: exit 2 before anything runs or is written ------------------------------


def _usage_error(argv, capsys) -> str:
    """Run ``argv``, which argparse must refuse (exit 2); return its stderr."""
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2
    return capsys.readouterr().err


@pytest.fixture
def mujoco_never_built(monkeypatch):
    """``--backend mujoco`` whose scene must never be built (nor reset): the options are refused first."""
    pytest.importorskip("mujoco")
    from sim.backend import MujocoBackend

    def refuse(*args, **kwargs):
        raise AssertionError("the backend was built: a bad option must be refused first")

    monkeypatch.setattr(MujocoBackend, "__init__", refuse)
    monkeypatch.setattr(MujocoBackend, "reset", refuse)


@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("air=1", "unknown option 'air'. Options: bag, bending_yield, compression_yield, crease_recovery, friction"),
        ("grip=1", "unknown option 'grip'. Options: bag, bending_yield, compression_yield, crease_recovery, friction"),
        ("friction=1", "option friction: '1' is not one of 'own', 'shared'"),
        ("resolution=-5x10", "option resolution: -5x10 is out of range; valid: 64x48 to 1280x960 px"),
        ("resolution=1x1", "option resolution: 1x1 is out of range; valid: 64x48 to 1280x960 px"),
        ("resolution=0x0", "option resolution: 0x0 is out of range; valid: 64x48 to 1280x960 px"),
        ("resolution=0x100", "option resolution: 0x100 is out of range"),  # not YAML's hex 256
        ("video_fps=.inf", "option video_fps: inf is out of range; valid: 0 to 50 1/s"),
        ("video_fps=.nan", "option video_fps: nan is out of range; valid: 0 to 50 1/s"),
        ("video_fps", "--option expects KEY=VALUE, got 'video_fps'"),
    ],
)
def test_a_bad_backend_option_exits_2_naming_its_range_before_any_reset(
    tmp_path, capsys, mujoco_never_built, option, message
):
    out = tmp_path / "run"
    rc = main(["run", TREE, "--backend", "mujoco", "--perception", "oracle", "--out", str(out), "--option", option])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith(f"autobag-bt run: {message}")
    assert "Traceback" not in err and not out.exists()


def test_option_help_lists_every_field_with_type_unit_default_and_range(capsys, mujoco_never_built):
    assert main(["run", TREE, "--backend", "mujoco", "--option", "help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("Options of backend 'mujoco'")
    assert "  video_fps: float (1/s), default 10.0, valid 0 to 50. " in out
    assert "  resolution: WxH (px), default 160x120, valid 64x48 to 1280x960. " in out
    from sim.config import MujocoConfig

    for field in dataclasses.fields(MujocoConfig):  # every option, with its type, default and range
        assert f"\n  {field.name}: " in out and ", valid " in out.split(f"\n  {field.name}: ")[1].splitlines()[0]
    assert main(["evaluate", "--option", "help"]) == 0  # no tree needed, mujoco the default backend
    assert "friction: str, default own, valid one of 'own', 'shared'" in capsys.readouterr().out
    assert "required: FILE" in _usage_error(["run", "--perception", "oracle"], capsys)


def test_option_help_is_in_the_help_text(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", "--help"])
    assert exit_.value.code == 0
    assert "'--option help' lists" in " ".join(capsys.readouterr().out.split())


@pytest.mark.parametrize("seed", ["-1", "x"])
def test_a_negative_seed_is_refused_by_the_argument_parser(capsys, scripted_backend, seed):
    err = _usage_error(["run", TREE, "--backend", "scripted", "--perception", "oracle", "--seed", seed], capsys)
    assert "argument --seed:" in err and "an integer >= 0" in err
    assert not scripted_backend


@pytest.mark.parametrize("limit", ["nan", "-5", "0", "inf"])
def test_a_time_limit_that_is_not_a_positive_number_is_refused(capsys, scripted_backend, limit):
    for command in ("run", "evaluate"):
        err = _usage_error(
            [command, TREE, "--backend", "scripted", "--perception", "oracle", "--time-limit", limit], capsys
        )
        assert "argument --time-limit:" in err and "seconds > 0" in err
    assert not scripted_backend


def test_result_json_says_what_the_time_limit_counts(tmp_path, scripted_backend):
    out = tmp_path / "run"
    args = ["run", TREE, "--backend", "scripted", "--perception", "oracle", "--time-limit", "30", "--out", str(out)]
    assert main(args) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["time_limit_s"] == 30.0 and result["reset_s"] >= 0.0 and result["duration_s"] >= 0.0


def test_a_trial_config_with_a_nan_time_limit_is_refused(tmp_path, scripted_backend):
    from autobag_bt.trial.compose import TrialConfig, TrialSetupError, run_trial

    cfg = TrialConfig(TREE, backend="scripted", perception="oracle", out=tmp_path / "r", time_limit=float("nan"))
    with pytest.raises(TrialSetupError, match="time limit nan is out of range"):
        run_trial(cfg)
    assert not scripted_backend and not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("flag", "value", "phrase"),
    [
        ("--seeds", "0", "argument --seeds: 0 is out of range; valid: an integer >= 1"),
        ("--seeds", "-3", "argument --seeds: -3 is out of range; valid: an integer >= 1"),
        ("--first-seed", "-1", "argument --first-seed: -1 is out of range; valid: an integer >= 0"),
        ("--jobs", "0", "argument --jobs: 0 is out of range; valid: an integer >= 1"),
    ],
)
def test_evaluate_with_no_trials_is_refused(tmp_path, capsys, scripted_backend, flag, value, phrase):
    out = tmp_path / "eval"
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--out", str(out), flag, value]
    assert phrase in _usage_error(args, capsys)
    assert not out.exists() and not scripted_backend


def test_evaluate_checks_the_tree_and_options_before_any_trial(tmp_path, capsys, scripted_backend):
    bad = tmp_path / "bad.yaml"
    bad.write_text("version: 1\ntree: {type: Lift, height: 9.0}\n")
    out = tmp_path / "eval"
    args = ["evaluate", str(bad), "--backend", "scripted", "--perception", "oracle", "--jobs", "1", "--out", str(out)]
    assert main(args) == 2
    captured = capsys.readouterr()
    assert f"{bad}:2:" in captured.err and "summary:" not in captured.out
    assert not out.exists() and not scripted_backend
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--jobs", "2", "--out", str(out)]
    assert main([*args, "--option", "grip=1"]) == 2
    assert "unknown option 'grip'" in capsys.readouterr().err
    assert main([*args, "--option", "tier=3"]) == 2  # the sweep sets each trial's tier: it would be ignored
    assert "--option tier: a sweep sets each trial's tier and seed; use --tiers" in capsys.readouterr().err
    assert not out.exists() and not scripted_backend


def test_evaluate_of_no_seeds_through_the_api_is_refused_before_anything_is_written(tmp_path, scripted_backend):
    from autobag_bt.trial.compose import TrialConfig, TrialSetupError
    from autobag_bt.trial.sweep import evaluate

    base = TrialConfig(TREE, backend="scripted", perception="oracle")
    with pytest.raises(TrialSetupError, match="nothing to run"):
        evaluate(base, tiers=[1], seeds=range(0), out=tmp_path / "eval", progress=None)
    with pytest.raises(TrialSetupError, match="seed -1 is out of range"):
        evaluate(base, tiers=[1], seeds=[-1], out=tmp_path / "eval", progress=None)
    assert not (tmp_path / "eval").exists() and not scripted_backend


# -- output paths ----------------------------------------------------------------------


@pytest.fixture
def read_only_dir():
    """Make directories this process cannot write: mode 0555, or for root (who ignores the mode)
    the immutable attribute where ``chattr`` may set it; else the test is skipped."""
    immutable: list[Path] = []

    def make(path: Path) -> Path:
        path.mkdir()
        path.chmod(0o555)
        settable = os.access(path, os.W_OK) and shutil.which("chattr")
        if settable and subprocess.run(["chattr", "+i", str(path)], capture_output=True).returncode == 0:
            immutable.append(path)
        if os.access(path, os.W_OK):
            pytest.skip("a read-only directory cannot be made here (root, no chattr +i)")
        return path

    yield make
    for path in immutable:
        subprocess.run(["chattr", "-i", str(path)], check=True)


def _run(out, *more):
    return main(["run", TREE, "--backend", "scripted", "--perception", "oracle", "--out", str(out), *more])


def test_run_out_an_existing_file_exits_2_and_keeps_it(tmp_path, capsys, scripted_backend):
    target = tmp_path / "notes.txt"
    target.write_text("mine")
    assert _run(target) == 2
    assert capsys.readouterr().err == f"autobag-bt run: --out {target}: is a file, not a directory\n"
    assert target.read_text() == "mine" and not scripted_backend


def test_run_out_under_a_file_exits_2(tmp_path, capsys, scripted_backend):
    (tmp_path / "f").write_text("")
    assert _run(tmp_path / "f" / "run") == 2
    assert f"cannot be created: {tmp_path / 'f'} is a file" in capsys.readouterr().err and not scripted_backend


def test_run_out_a_read_only_directory_exits_2(tmp_path, capsys, scripted_backend, read_only_dir):
    ro = read_only_dir(tmp_path / "ro")
    assert _run(ro) == 2 and "is not writable" in capsys.readouterr().err
    assert _run(ro / "run") == 2 and not scripted_backend


def test_evaluate_out_under_a_file_or_read_only_exits_2(tmp_path, capsys, scripted_backend, read_only_dir):
    (tmp_path / "f").write_text("")
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--jobs", "1", "--out"]
    assert main([*args, str(tmp_path / "f" / "eval")]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err and not scripted_backend
    assert main([*args, str(read_only_dir(tmp_path / "ro"))]) == 2 and not scripted_backend
    assert "the directory is not writable" in capsys.readouterr().err


def test_dot_output_a_directory_or_under_a_file_exits_2(tmp_path, capsys, read_only_dir):
    assert main(["dot", TREE, "-o", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"autobag-bt dot: -o {tmp_path}: is a directory; give a file name\n"
    (tmp_path / "f").write_text("")
    assert main(["dot", TREE, "-o", str(tmp_path / "f" / "tree.png")]) == 2
    assert f"cannot be written: {tmp_path / 'f'} is a file" in capsys.readouterr().err
    assert main(["dot", TREE, "-o", str(tmp_path / "no" / "tree.svg")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert main(["dot", TREE, "-o", str(read_only_dir(tmp_path / "ro") / "tree.pdf")]) == 2
    assert "the directory" in capsys.readouterr().err


def test_dot_help_names_every_format(capsys):
    with pytest.raises(SystemExit):
        main(["dot", "--help"])
    text = capsys.readouterr().out
    assert all(suffix in text for suffix in (".dot", ".gv", ".png", ".svg", ".pdf"))


def _previous_run(out: Path) -> None:
    """What an earlier run left: a result and the step images of its actions."""
    (out / "steps").mkdir(parents=True)
    for name in ("007_Rotate.png", "008_Dilate.png"):
        (out / "steps" / name).write_bytes(b"old")
    (out / "result.json").write_text('{"status": "failure"}')
    (out / "log.jsonl").write_text("")


def test_a_run_directory_with_a_previous_run_is_refused_and_kept(tmp_path, capsys, scripted_backend):
    out = tmp_path / "run"
    _previous_run(out)
    assert _run(out) == 2
    assert "the directory is not empty (log.jsonl, result.json, steps/); pass --overwrite" in capsys.readouterr().err
    assert (out / "steps" / "007_Rotate.png").exists() and not scripted_backend


def test_overwrite_replaces_the_previous_run_and_nothing_else(tmp_path, scripted_backend):
    out = tmp_path / "run"
    _previous_run(out)
    assert _run(out, "--overwrite") == 0
    steps = sorted(p.name for p in (out / "steps").iterdir())
    assert "007_Rotate.png" not in steps and "008_Dilate.png" not in steps  # this run's are its own
    assert json.loads((out / "result.json").read_text())["status"] == "success"


def test_a_link_to_a_previous_run_is_checked_as_the_directory_it_names(tmp_path, capsys, scripted_backend):
    real = tmp_path / "real"
    _previous_run(real)
    (real / "thesis.tex").write_text("years of work")
    link = tmp_path / "link"
    link.symlink_to(real, target_is_directory=True)
    assert _run(link) == 2
    assert "the directory is not empty" in capsys.readouterr().err
    assert _run(link, "--overwrite") == 2
    assert "the directory also holds thesis.tex" in capsys.readouterr().err
    assert (real / "steps" / "007_Rotate.png").exists() and (real / "thesis.tex").exists() and not scripted_backend
    (real / "thesis.tex").unlink()
    assert _run(link, "--overwrite") == 0
    assert "007_Rotate.png" not in {p.name for p in (real / "steps").iterdir()}


def test_overwrite_refuses_a_directory_holding_more_than_a_run(tmp_path, capsys, scripted_backend):
    out = tmp_path / "work"
    _previous_run(out)
    (out / "thesis.tex").write_text("years of work")
    assert _run(out, "--overwrite") == 2
    assert "the directory also holds thesis.tex: move it away" in capsys.readouterr().err
    assert (out / "thesis.tex").exists() and (out / "steps" / "007_Rotate.png").exists() and not scripted_backend


def test_a_sweep_directory_with_trials_is_refused_unless_overwrite(tmp_path, capsys, scripted_backend):
    out = tmp_path / "eval"
    args = ["evaluate", TREE, "--backend", "scripted", "--perception", "oracle", "--tiers", "1", "--jobs", "1"]
    assert main([*args, "--seeds", "2", "--out", str(out)]) == 0
    made = len(scripted_backend)
    assert main([*args, "--seeds", "1", "--out", str(out)]) == 2
    assert "pass --overwrite to replace the sweep" in capsys.readouterr().err and len(scripted_backend) == made
    assert main([*args, "--seeds", "1", "--out", str(out), "--overwrite"]) == 0
    assert sorted(p.name for p in (out / "autobag" / "default" / "tier1").iterdir()) == ["seed000"]  # seed 1 is gone
    assert json.loads((out / "summary.json").read_text())["expected"] == 1
    (out / "notes.md").write_text("")
    assert main([*args, "--seeds", "1", "--out", str(out), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert "the directory also holds notes.md" in err and (out / "autobag" / "default" / "tier1" / "seed000").exists()


def test_two_runs_started_in_the_same_second_get_their_own_directories(tmp_path, monkeypatch, scripted_backend):
    import datetime

    from autobag_bt.trial import rundir

    class Frozen(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return cls(2024, 5, 1, 12, 0, 0)

    monkeypatch.setattr(rundir._dt, "datetime", Frozen)
    tree = str(Path(TREE).resolve())
    monkeypatch.chdir(tmp_path)
    for _ in range(2):
        assert main(["run", tree, "--backend", "scripted", "--perception", "oracle", "--seed", "0"]) == 0
    runs = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert runs == ["20240501-120000", "20240501-120000-2"]
    assert all((tmp_path / "runs" / r / "result.json").exists() for r in runs)


# -- messages --------------------------------------------------------------------------


def test_a_directory_as_the_tree_file_says_it_is_one(tmp_path, capsys, scripted_backend):
    assert main(["validate", str(tmp_path)]) == 2
    assert capsys.readouterr().err == f"{tmp_path}: is a directory, not a tree file\n"
    assert main(["run", str(tmp_path), "--backend", "scripted", "--perception", "oracle"]) == 2
    assert "is a directory, not a tree file" in capsys.readouterr().err


def test_set_inf_hints_at_yamls_spelling(tmp_path, capsys, scripted_backend):
    assert _run(tmp_path / "r", "--set", "S1=inf") == 2
    assert "got str 'inf' (YAML 1.2 writes infinity as .inf)" in capsys.readouterr().err


def test_nodes_markdown_and_parameters_together_are_refused(capsys):
    err = _usage_error(["nodes", "--markdown", "--parameters"], capsys)
    assert "--parameters" in err and "--markdown" in err


def test_dot_writes_no_glyph_a_font_may_lack(capsys):
    # py_trees marks memory composites with U+24C2 (circled M); Graphviz's PNG fonts draw it as a box.
    assert main(["dot", TREE]) == 0
    dot = capsys.readouterr().out
    assert "\u24c2" not in dot and "\u26a1" not in dot
    assert 'AutoBag [label="AutoBag\\n(memory)"' in dot


def _include_chain(folder: Path, files: int) -> Path:
    for i in range(files):
        include = f"include: [f{i + 1}.yaml]\n" if i < files - 1 else ""
        child = f"{{subtree: s{i + 1}}}" if i < files - 1 else "{type: Lift}"
        text = f"version: 1\n{include}subtrees:\n  s{i}: {{type: Inverter, name: Inv{i}, child: {child}}}\n"
        (folder / f"f{i}.yaml").write_text(text + ("tree: {subtree: s0}\n" if i == 0 else ""))
    return folder / "f0.yaml"


def test_a_chain_of_500_subtrees_exits_2_with_the_include_chain(tmp_path, capsys, scripted_backend):
    root = str(_include_chain(tmp_path, 500))
    for argv in (
        ["validate", root],
        ["dot", root],
        ["run", root, "--backend", "scripted", "--perception", "oracle", "--out", str(tmp_path / "r")],
    ):
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert f"includes nest more than 100 files deep: {tmp_path / 'f0.yaml'} -> {tmp_path / 'f1.yaml'}" in err
        assert len(err.splitlines()) == 1
    assert not scripted_backend and not (tmp_path / "r").exists()


def test_the_seed_is_given_with_seed_not_as_a_backend_option(tmp_path, capsys, scripted_backend):
    rc = main(
        [
            "run",
            TREE,
            "--backend",
            "scripted",
            "--perception",
            "oracle",
            "--option",
            "seed=3",
            "--out",
            str(tmp_path / "r"),
        ]
    )
    assert rc == 2 and "--option seed: give the seed with --seed" in capsys.readouterr().err and not scripted_backend


def test_a_backend_class_without_a_config_is_refused_naming_the_contract(tmp_path, monkeypatch, capsys):
    class Bare:
        def load(self):
            return lambda **options: None

    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"bare": Bare()})
    rc = main(["run", TREE, "--backend", "bare", "--perception", "oracle", "--out", str(tmp_path / "r")])
    err = capsys.readouterr().err
    assert rc == 2 and "backend 'bare' has no Config" in err and "sim/config.py" in err
