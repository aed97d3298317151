"""Sweeps over methods and bags: the same seeds give the same results however they run, resume, bad input.

The backend is a scripted double whose results depend on bag, tier and seed only (no
physics): each worker process registers it itself (:func:`seeded_worker`), since a
worker is a fresh interpreter that the test's monkeypatch does not reach.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from autobag_bt.cli import main
from autobag_bt.robot import registry as backend_registry
from autobag_bt.robot.options import option
from autobag_bt.trial import sweep
from autobag_bt.trial.compose import TrialConfig, TrialSetupError
from autobag_bt.trial.tables import load_records
from tests.doubles import BackendEntryPoint, TruthBackend, bag_states

TREE = "trees/autobag.yaml"
REPO = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class SeededConfig:
    """The double's options; its bags are the simulator's names, so a wrong one is refused."""

    bag: str = option("train1", help="bag name", choices=("train1", "train2", "test"))
    seed: int | None = option(None, help="seed", minimum=0)
    tier: int | None = option(None, help="tier", minimum=1, maximum=3)


class SeededBackend(TruthBackend):
    """A scripted bag whose measures follow from (bag, tier, seed) alone, as a simulator's state does."""

    def __init__(self, bag: str = "train1", seed: int = 0, tier: int = 1) -> None:
        placed = (seed + tier + len(bag)) % 3
        contained = max(0, placed - seed % 2)
        super().__init__(
            bag_states(),
            "upward",
            transitions={"Rotate": "upward", "Dilate": "ready"},
            placed=placed,
            contained=contained,
            lifted=seed % 5 != 4,
        )
        self.facts = {"bag": bag, "tier": tier, "initial_state": f"{bag}/{tier}/{seed}/{placed}{contained}"}

    def trial_info(self) -> dict:
        return dict(self.facts)


class SeededEntryPoint(BackendEntryPoint):
    Config = SeededConfig


def install_backend() -> None:
    """Register the double as backend "seeded" in this process."""
    entry = SeededEntryPoint(lambda **o: SeededBackend(**o))
    backend_registry.registered_backends = lambda: {"seeded": entry}


def seeded_worker(cfg: TrialConfig) -> dict:
    """A sweep worker: the double registered, then the real trial runner (``SWEEP_TEST_DELAY`` s later)."""
    install_backend()
    if os.environ.get("SWEEP_TEST_PIDS"):
        Path(os.environ["SWEEP_TEST_PIDS"], str(os.getpid())).write_text("")
    time.sleep(float(os.environ.get("SWEEP_TEST_DELAY", "0")))
    return sweep._one(cfg)


@pytest.fixture
def seeded(monkeypatch):
    entry = SeededEntryPoint(lambda **o: SeededBackend(**o))
    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"seeded": entry})


def _methods(tmp_path: Path) -> dict[str, str]:
    variant = tmp_path / "trees" / "variant.yaml"
    variant.parent.mkdir(exist_ok=True)
    shutil.copy(TREE, variant)
    return {"autobag": TREE, "AB-P": str(variant)}


BASE = TrialConfig(tree=TREE, backend="seeded", perception="oracle")
PLAN = {"tiers": [1, 2], "seeds": range(2), "bags": ["train1", "test"]}
TRIALS = 2 * 2 * 2 * 2


def _by_key(out: Path) -> dict[tuple, dict]:
    trials = json.loads((out / "summary.json").read_text())["trials"]
    keys = [(t["method"], t["bag"], t["tier"], t["seed"]) for t in trials]
    assert len(keys) == len(set(keys))  # each trial once
    drop = {"wall_s", "duration_s", "reset_s", "ticks"}  # timing, not results
    return {k: {f: v for f, v in t.items() if f not in drop} for k, t in zip(keys, trials, strict=True)}


def _sweep(out: Path, methods: dict[str, str], **kw) -> sweep.Summary:
    return sweep.evaluate(BASE, methods=methods, out=out, progress=None, worker=seeded_worker, **PLAN, **kw)


def test_one_and_two_workers_give_the_same_results_and_every_method_the_same_states(tmp_path, seeded):
    methods = _methods(tmp_path)
    _sweep(tmp_path / "one", methods, jobs=1)
    _sweep(tmp_path / "two", methods, jobs=2)
    one, two = _by_key(tmp_path / "one"), _by_key(tmp_path / "two")
    assert len(one) == TRIALS and one.keys() == two.keys()
    for k in one:
        assert {f: v for f, v in one[k].items() if "out" not in f} == {
            f: v for f, v in two[k].items() if "out" not in f
        }, k
    assert (tmp_path / "one" / "results.csv").read_text() == (tmp_path / "two" / "results.csv").read_text()
    # The method changes nothing of the state a seed makes.
    for (method, bag, tier, seed), t in one.items():
        assert t["initial_state"] == one[("autobag", bag, tier, seed)]["initial_state"]
        assert (tmp_path / "one" / method / bag / f"tier{tier}" / f"seed{seed:03d}" / "result.json").is_file()
    results = (tmp_path / "one" / "autobag" / "train1" / "tier2" / "seed001" / "result.json").read_text()
    assert json.loads(results)["initial_state"] == "train1/2/1/00"
    rows = list(csv.DictReader((tmp_path / "one" / "results.csv").open()))
    assert len(rows) == 8 and {r["table"] for r in rows} == {"I", "II"}
    cell = next(r for r in rows if r["method"] == "autobag" and r["bag"] == "train1" and r["tier"] == "1")
    assert cell["paper_method"] == "AutoBag" and cell["paper_success_n1"] == "4" and cell["trials"] == "2"
    md = (tmp_path / "one" / "table.md").read_text()
    assert "## Table I: training bag `train1`" in md and "## Table II: test bag `test`" in md
    assert "| | AutoBag | paper | 5/6 | 1.6 ± 0.7 | 1.1 ± 0.8 | 4/6 | 3/6 | | |" in md
    assert (tmp_path / "one" / "results.png").stat().st_size > 1000
    records, order = load_records(tmp_path / "one")
    assert order == ["autobag", "AB-P"] and len(records) == TRIALS


def test_ray_tasks_give_the_same_results_as_one_worker(tmp_path, seeded):
    pytest.importorskip("ray")  # the `ray` extra; `make install` installs it
    methods = {"autobag": TREE}
    plan = {"tiers": [1], "seeds": range(3), "bags": ["train1", "test"]}
    common = {"methods": methods, "progress": None, "worker": seeded_worker, **plan}
    sweep.evaluate(BASE, out=tmp_path / "one", jobs=1, **common)
    env = {"env_vars": {"PYTHONPATH": os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")])}}
    sweep.evaluate(BASE, out=tmp_path / "ray", jobs=2, ray="local", ray_runtime_env=env, **common)
    one, ray = _by_key(tmp_path / "one"), _by_key(tmp_path / "ray")
    assert one.keys() == ray.keys() and len(one) == 6
    for k in one:
        assert Path(ray[k]["tree"]).is_absolute(), "a Ray task gets absolute paths: its node has its own directory"
        assert Path(one[k]["tree"]).resolve() == Path(ray[k]["tree"])
        assert {f: v for f, v in one[k].items() if "out" not in f and f != "tree"} == {
            f: v for f, v in ray[k].items() if "out" not in f and f != "tree"
        }, k
    assert (tmp_path / "one" / "results.csv").read_text() == (tmp_path / "ray" / "results.csv").read_text()


DRIVER = """
import sys
from pathlib import Path
from tests.trial import test_sweep_methods as t
t.install_backend()
t.sweep.evaluate(t.BASE, methods=t._methods(Path(sys.argv[2])), out=Path(sys.argv[1]), progress=None,
                 worker=t.seeded_worker, jobs=int(sys.argv[3]), **t.PLAN)
"""


def _dead(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return True
    return "\nState:\tZ" in state


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_killed_sweep_resumes_running_each_trial_exactly_once(tmp_path, seeded, jobs):
    out, pids = tmp_path / "eval", tmp_path / "pids"
    pids.mkdir()
    env = {**os.environ, "SWEEP_TEST_DELAY": "0.4", "SWEEP_TEST_PIDS": str(pids), "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-c", DRIVER, str(out), str(tmp_path), str(jobs)], cwd=REPO, env=env)
    try:
        for _ in range(600):  # until a few trials finished
            if len(list(out.glob("*/*/tier*/seed*/result.json"))) >= 4 or proc.poll() is not None:
                break
            time.sleep(0.05)
    finally:
        proc.send_signal(signal.SIGKILL)  # as the OOM killer, or a node going away: nothing is cleaned up
        proc.wait()
    # The pool's workers die with the sweep (SIGTERM from the kernel): none writes on behind a resume.
    # A worker's SIGTERM handler records its trial as interrupted first, which on a loaded machine
    # takes seconds: wait up to a minute (the loop ends as soon as they are gone).
    for _ in range(1200):
        if all(_dead(int(p.name)) for p in pids.iterdir()):
            break
        time.sleep(0.05)
    assert all(_dead(int(p.name)) for p in pids.iterdir())
    finished = {
        p.parent
        for p in out.glob("*/*/tier*/seed*/result.json")
        if json.loads(p.read_text())["status"] != "interrupted"
    }
    assert 4 <= len(finished) < TRIALS
    before = {p: (p / "result.json").stat().st_mtime_ns for p in finished}

    ran: list[str] = []

    def counting(cfg: TrialConfig) -> dict:
        ran.append(str(cfg.out))
        return seeded_worker(cfg)

    s = sweep.evaluate(
        BASE, methods=_methods(tmp_path), out=out, progress=None, worker=counting, jobs=1, resume=True, **PLAN
    )
    assert len(s.trials) == TRIALS and not s.interrupted
    assert sorted(ran) == sorted({str(t) for t in out.glob("*/*/tier*/seed*")} - {str(p) for p in finished})
    assert all((p / "result.json").stat().st_mtime_ns == m for p, m in before.items())  # kept, not rerun
    resumed = _by_key(out)
    assert len(resumed) == TRIALS
    for p in out.glob("*/*/tier*/seed*/result.json"):
        assert json.loads(p.read_text())["status"] in ("success", "gave_up", "failure")  # none corrupt or cut off
    # The same as a sweep that was never killed.
    _sweep(tmp_path / "whole", _methods(tmp_path), jobs=1)
    whole = _by_key(tmp_path / "whole")
    assert {k: v.get("initial_state") for k, v in whole.items()} == {
        k: v.get("initial_state") for k, v in resumed.items()
    }
    assert (tmp_path / "whole" / "results.csv").read_text() == (out / "results.csv").read_text()
    # A finished sweep resumed runs nothing.
    ran.clear()
    sweep.evaluate(
        BASE, methods=_methods(tmp_path), out=out, progress=None, worker=counting, jobs=1, resume=True, **PLAN
    )
    assert ran == []


def _cli(out: Path, *extra: str, trees: tuple[str, ...] = ()) -> list[str]:
    args = ["evaluate", TREE, *trees, "--backend", "seeded", "--perception", "oracle", "--tiers", "1", "--seeds", "1"]
    return [*args, "--jobs", "1", "--out", str(out), *extra]


def test_evaluate_runs_methods_over_bags_through_the_cli(tmp_path, seeded, capsys):
    variant = _methods(tmp_path)["AB-P"]
    out = tmp_path / "eval"
    assert main(_cli(out, "--bags", "train1,test", trees=(f"AB-P={variant}",))) == 0
    assert sorted(str(p.relative_to(out)) for p in out.glob("*/*/tier*/seed*")) == [
        "AB-P/test/tier1/seed000",
        "AB-P/train1/tier1/seed000",
        "autobag/test/tier1/seed000",
        "autobag/train1/tier1/seed000",
    ]
    captured = capsys.readouterr()
    assert "| method | bag | tier |" in captured.out and str(out / "table.md") in captured.out
    assert {x.split()[0] for x in captured.err.splitlines() if x.startswith("[")} == {"[1/4", "[2/4", "[3/4", "[4/4"}
    setup = json.loads((out / "summary.json").read_text())["setup"]
    assert list(setup["methods"]) == ["autobag", "AB-P"] and setup["bags"] == ["train1", "test"]
    assert main(_cli(out, "--bags", "train1,test", "--resume", trees=(f"AB-P={variant}",))) == 0  # nothing left to run
    assert "resuming" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("trees", "extra", "phrase"),
    [
        (["trees/nonexistent.yaml"], [], "trees/nonexistent.yaml: no such tree file"),
        ([], ["--bags", "train1,train9"], "train9"),
        ([], ["--bags", "train1,train1"], "a bag is given twice"),
        (["trees/../trees/autobag.yaml"], [], "method 'autobag' is given twice"),
        (["bad/name=trees/autobag.yaml"], [], "method 'bad/name'"),
        ([], ["--bag", "test", "--bags", "train1"], "--bag and --bags"),
        ([], ["--option", "bag=test", "--bags", "train1"], "--option bag: a sweep sets each trial's bag"),
    ],
)
def test_bad_input_exits_2_before_anything_runs(tmp_path, seeded, capsys, trees, extra, phrase):
    out = tmp_path / "eval"
    assert main(_cli(out, *extra, trees=tuple(trees))) == 2
    err = capsys.readouterr().err
    assert phrase in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_resume_of_what_is_not_a_sweep_or_of_another_plan_exits_2(tmp_path, seeded, capsys):
    out = tmp_path / "eval"
    assert main(_cli(out, "--resume")) == 2
    assert "not a sweep directory (it does not exist)" in capsys.readouterr().err and not out.exists()
    out.mkdir()
    (out / "notes.md").write_text("")
    assert main(_cli(out, "--resume")) == 2
    assert "holds no readable summary.json" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["notes.md"]
    (out / "notes.md").unlink()
    assert main(_cli(out)) == 0
    capsys.readouterr()
    mtime = (out / "summary.json").stat().st_mtime_ns
    assert main(_cli(out, "--resume", "--option", "friction=shared")) == 2  # the double has no friction: refused
    capsys.readouterr()
    assert main([*_cli(out, "--resume"), "--first-seed", "5"]) == 2
    assert "another plan: seeds differs" in capsys.readouterr().err
    assert main(_cli(out, "--resume", "--bags", "test")) == 2
    assert "another plan: bags differs" in capsys.readouterr().err
    assert (out / "summary.json").stat().st_mtime_ns == mtime  # nothing was written
    assert main(_cli(out)) == 2
    assert "or --resume to continue it" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(_cli(out, "--resume", "--overwrite"))
    assert exit_.value.code == 2
    # An edited tree is another method: its trials would not be comparable.
    tree = tmp_path / "mine.yaml"
    shutil.copy(TREE, tree)
    other = tmp_path / "other"
    args = ["evaluate", str(tree), "--backend", "seeded", "--perception", "oracle", "--tiers", "1", "--seeds", "1"]
    assert main([*args, "--jobs", "1", "--out", str(other)]) == 0
    tree.write_text(tree.read_text() + "\n# edited\n")
    assert main([*args, "--jobs", "1", "--out", str(other), "--resume"]) == 2
    assert "another plan: methods differs" in capsys.readouterr().err


def test_overwrite_replaces_a_sweep_of_either_layout_but_nothing_else(tmp_path, seeded, capsys):
    out = tmp_path / "eval"
    (out / "tier1" / "seed000").mkdir(parents=True)  # a sweep of the earlier layout
    (out / "tier1" / "seed000" / "result.json").write_text("{}")
    (out / "summary.json").write_text(json.dumps({"setup": {"tree": TREE}, "trials": []}))
    assert main(_cli(out, "--resume")) == 2
    assert "earlier tier<T>/seed<NNN>/ layout cannot be resumed" in capsys.readouterr().err
    assert main(_cli(out, "--overwrite")) == 0
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["autobag"]
    (out / "autobag" / "notes.md").write_text("")
    assert main(_cli(out, "--overwrite")) == 2
    assert "also holds autobag/notes.md" in capsys.readouterr().err


def test_ray_missing_or_unreachable_is_bad_input(tmp_path, seeded, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    with pytest.raises(TrialSetupError, match="ray is not installed"):
        sweep.evaluate(BASE, out=tmp_path / "eval", tiers=[1], seeds=[0], ray="auto", progress=None)
    assert not (tmp_path / "eval").exists()


def test_a_second_sweep_on_a_directory_being_written_is_refused(tmp_path: Path, seeded) -> None:
    import fcntl

    out = tmp_path / "sweep"
    _sweep(out, {"autobag": TREE})
    before = sorted(p.name for p in out.rglob("*"))
    fd = os.open(out, os.O_RDONLY)  # another sweep (a resume started twice) holds the directory
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(TrialSetupError, match="another sweep is writing it now"):
            _sweep(out, {"autobag": TREE}, resume=True)
        assert sorted(p.name for p in out.rglob("*")) == before, "the refused sweep changed the directory"
    finally:
        os.close(fd)
    _sweep(out, {"autobag": TREE}, resume=True)  # released: it runs


@pytest.mark.parametrize("name", ["tier1", "seed007"])
def test_a_method_named_like_a_layout_level_is_refused(tmp_path: Path, seeded, name: str) -> None:
    with pytest.raises(TrialSetupError, match="name the layout's own levels"):
        _sweep(tmp_path / "s", {name: TREE})


def test_a_setup_error_found_in_the_worker_is_that_trials_error(tmp_path: Path) -> None:
    cfg = dataclasses.replace(BASE, tree=str(tmp_path / "missing.yaml"), seed=0, out=tmp_path / "run")
    record = sweep._one(cfg)
    assert record["status"] == "error" and record["message"].startswith("setup: "), record


def test_the_plan_hash_covers_included_files(tmp_path: Path) -> None:
    (tmp_path / "ablations").mkdir()
    shutil.copy(TREE, tmp_path / "autobag.yaml")
    shutil.copy("trees/ablations/ab_a_ch.yaml", tmp_path / "ablations" / "ab_a_ch.yaml")  # includes ../autobag.yaml
    tree = str(tmp_path / "ablations" / "ab_a_ch.yaml")
    before = sweep._sha256(tree)
    with open(tmp_path / "autobag.yaml", "a") as f:
        f.write("# the budget or a threshold changed here\n")
    assert sweep._sha256(tree) != before, "a changed include went unnoticed"
