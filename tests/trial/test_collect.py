"""autobag-bt collect: the data-collection tree on a painted double, the dataset it writes, resuming, bad input."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from autobag_bt import cli
from autobag_bt.perception.dataset import Dataset
from autobag_bt.perception.registry import load_model
from autobag_bt.robot import registry as backend_registry
from autobag_bt.trial.collect import EPISODES, CollectConfig, check_collect, collect
from autobag_bt.trial.compose import TrialSetupError
from tests.doubles import PAINTED_TRANSITIONS, BackendEntryPoint, DoubleConfig, PaintedBackend, painted_states

ROOT = Path(__file__).resolve().parents[2]
TREE = str(ROOT / "trees" / "collect.yaml")


class Painted:
    """Makes the painted double for each backend configuration the collector asks for, and keeps them."""

    def __init__(self, **kw):
        self.kw = kw
        self.made: list[PaintedBackend] = []

    def __call__(self, **options):
        b = PaintedBackend(painted_states(), "flat", transitions=PAINTED_TRANSITIONS, **self.kw)
        b.options = options
        self.made.append(b)
        return b


@pytest.fixture
def painted(monkeypatch):
    factory = Painted()
    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"painted": BackendEntryPoint(factory)})
    return factory


def config(out, **kw):
    base = dict(
        out=out, tree=TREE, backend="painted", bags=("train1", "train2"), pairs_per_bag=4, parameters={"steps": 2}
    )
    return CollectConfig(**{**base, **kw})


def ledger(out):
    return [json.loads(line) for line in (out / EPISODES).read_text().splitlines()]


def test_collects_each_bag_with_uv_labels_and_ground_truth(tmp_path, painted):
    out = tmp_path / "data"
    result = collect(config(out), status=None)
    assert result.counts == {"train1": 4, "train2": 4}
    assert not result.interrupted
    data = Dataset(out)
    assert len(data) == 8 and len(data.ids()) == 8
    assert data.bags() == ["train1", "train2"]
    for sample in data:
        assert sample.rgb.shape == (256, 256, 3) and sample.uv.shape == (256, 256, 3)
        assert sample.truth is not None
        assert len(sample.history) == sample.step  # what moved the bag before this frame
    # Steps 2: up to three states an episode (before each step and after the last; a
    # refused primitive leaves the state as it was, kept once).
    lines = ledger(out)
    assert all(line["status"] == "success" and 1 <= line["states"] <= 3 for line in lines)
    assert {(line["bag"], line["seed"]) for line in lines} == {
        ("train1", 0),
        ("train1", 1),
        ("train2", 0),
        ("train2", 1),
    }
    info = json.loads((out / "dataset.json").read_text())
    assert info["collection"]["purpose"] == "training"
    assert info["collection"]["tree_sha256"]
    # Each backend was configured for its bag and the episode's tier (seed 0: tier 1, seed 1: tier 2).
    assert sorted((b.options["bag"], b.options["tier"]) for b in painted.made) == [
        ("train1", 1),
        ("train1", 2),
        ("train2", 1),
        ("train2", 2),
    ]
    assert (out / "episodes" / "train1" / "s0000" / "log.jsonl").is_file()
    # every sample records its bag's metric normalisers, so training can ask the tree's questions
    cal = painted.made[0].calibration
    assert {b: c for b, c in data.calibrations().items()} == {"train1": cal, "train2": cal}
    quality = json.loads((out / "label_quality.json").read_text())
    assert quality == result.label_quality
    assert quality["samples"] == 8 and set(quality["groups"]) == {"train1", "train2"}
    assert quality["iou"]["rim"] > 0.9 and quality["meets_target"]


def test_uv_labels_match_the_truth_on_the_painted_double(tmp_path, painted):
    out = tmp_path / "data"
    collect(config(out, bags=("train1",), pairs_per_bag=6), status=None)
    for sample in Dataset(out):
        for cls in (1, 2, 3):
            a, b = sample.labels == cls, sample.truth == cls
            union = (a | b).sum()
            if union:
                assert (a & b).sum() / union > 0.95


def test_the_random_choices_follow_the_episode_seed(tmp_path, painted):
    collect(config(tmp_path / "a", bags=("train1",), pairs_per_bag=6), status=None)
    collect(config(tmp_path / "b", bags=("train1",), pairs_per_bag=6), status=None)
    hist = [[e.history for e in Dataset(tmp_path / d).entries] for d in ("a", "b")]
    assert hist[0] == hist[1]
    kinds = {k for h in hist[0] for k in h}
    assert kinds <= {"Rotate", "Shake", "Fold", "Compress", "Flip", "Recenter"}


def test_the_stage_2_collection_works_an_upward_opening_with_stage_2s_actions(tmp_path, painted):
    tree = str(ROOT / "trees" / "collect_open.yaml")
    collect(config(tmp_path / "d", tree=tree, bags=("train1",), pairs_per_bag=30, parameters={"steps": 6}), status=None)
    hist = {e.state: e.history for e in Dataset(tmp_path / "d").entries}
    # on the painted double a Flip leaves the bag upward; the primitive after it is Stage 2's
    after_upward = [h[i + 1] for h in hist.values() for i in range(len(h) - 1) if h[i] == "Flip"]
    assert after_upward and set(after_upward) <= {"Dilate", "Rotate", "Shake", "Recenter"}
    assert "Dilate" in {k for h in hist.values() for k in h}
    # the paper's tree never dilates
    collect(config(tmp_path / "p", bags=("train1",), pairs_per_bag=30, parameters={"steps": 6}), status=None)
    assert "Dilate" not in {k for e in Dataset(tmp_path / "p").entries for k in e.history}


def test_a_finished_collection_resumes_to_nothing_and_grows_on_request(tmp_path, painted):
    out = tmp_path / "data"
    collect(config(out), status=None)
    again = collect(config(out), status=None)
    assert again.written == 0 and again.episodes == 0
    more = collect(config(out, pairs_per_bag=7), status=None)
    assert more.counts == {"train1": 7, "train2": 7}
    data = Dataset(out)
    assert len(data) == 14 and len(data.ids()) == 14
    lines = (out / "manifest.jsonl").read_text().splitlines()
    assert len(lines) == 14  # nothing written twice


@pytest.fixture
def ctrl_c_raises():
    """SIGINT raises KeyboardInterrupt, as in a terminal (a background job inherits it ignored)."""
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    yield
    signal.signal(signal.SIGINT, previous)


def test_ctrl_c_keeps_what_was_captured_and_resume_completes_without_duplicates(tmp_path, monkeypatch, ctrl_c_raises):
    made = []

    def factory(**options):
        # The first backend is interrupted at its second primitive; later ones run through.
        b = PaintedBackend(
            painted_states(), "flat", transitions=PAINTED_TRANSITIONS, interrupt_after=1 if not made else None
        )
        made.append(b)
        return b

    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"painted": BackendEntryPoint(factory)})
    out = tmp_path / "data"
    first = collect(config(out), status=None)
    assert first.interrupted
    kept = Dataset(out).ids()
    assert kept == {"train1/s0000/t000/r0", "train1/s0000/t001/r0"}
    assert made[0].stopped >= 1  # the robot was stopped
    assert not (out / EPISODES).read_text().strip()  # the cut episode is not listed: it runs again
    second = collect(config(out), status=None)
    assert not second.interrupted
    data = Dataset(out)
    assert len(data) == 8 and len(data.ids()) == 8
    assert len((out / "manifest.jsonl").read_text().splitlines()) == 8
    assert kept <= data.ids()


KILL_SCRIPT = """
import sys
from pathlib import Path
from autobag_bt.robot import registry
from autobag_bt.trial.collect import CollectConfig, collect
from tests.doubles import BackendEntryPoint, PAINTED_TRANSITIONS, PaintedBackend, painted_states
delay = float(sys.argv[3])
factory = lambda **o: PaintedBackend(painted_states(), "flat", transitions=PAINTED_TRANSITIONS, delay=delay)
registry.registered_backends = lambda: {"painted": BackendEntryPoint(factory)}
collect(CollectConfig(out=Path(sys.argv[1]), tree=sys.argv[2], backend="painted", bags=("train1", "train2"),
                      pairs_per_bag=4, parameters={"steps": 2}), status=None)
"""


def test_a_killed_collection_resumes_with_no_lost_duplicated_or_corrupt_sample(tmp_path):
    out = tmp_path / "data"
    script = tmp_path / "kill_me.py"
    script.write_text(KILL_SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, str(script), str(out), TREE, "0.15"], env=env, cwd=ROOT)
    manifest = out / "manifest.jsonl"
    deadline = time.time() + 60
    while time.time() < deadline and (not manifest.exists() or len(manifest.read_text().splitlines()) < 3):
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    before = Dataset(out).ids()
    assert 3 <= len(before) < 8
    subprocess.run([sys.executable, str(script), str(out), TREE, "0"], env=env, cwd=ROOT, check=True)
    data = Dataset(out)
    assert len(data) == 8 and before <= data.ids()
    lines = [json.loads(line) for line in manifest.read_text().splitlines() if line.strip()]
    assert len({line["id"] for line in lines}) == len(lines) == 8
    for sample in data:  # every listed file reads back whole
        assert sample.rgb.shape == (256, 256, 3) and sample.labels.shape == (256, 256)


class PaintedClass(PaintedBackend):
    """The painted double as a backend class (the capability check looks at the class)."""

    Config = DoubleConfig

    def __init__(self, config: DoubleConfig) -> None:
        super().__init__(painted_states(), "flat", transitions=PAINTED_TRANSITIONS)


class ClassEntryPoint:
    def __init__(self, cls):
        self.cls = cls

    def load(self):
        return self.cls


def test_renders_beyond_the_first_come_from_the_backend(tmp_path, monkeypatch):
    monkeypatch.setattr(backend_registry, "registered_backends", lambda: {"painted": ClassEntryPoint(PaintedClass)})
    out = tmp_path / "data"
    collect(config(out, bags=("train1",), pairs_per_bag=6, renders=2), status=None)
    data = Dataset(out)
    assert sorted({e.render for e in data.entries}) == [0, 1]
    by_state: dict[str, list] = {}
    for e in data.entries:
        by_state.setdefault(e.state, []).append(e)
    for a, b in by_state.values():
        sa, sb = data.load(a), data.load(b)
        assert np.array_equal(sa.truth, sb.truth) and not np.array_equal(sa.rgb, sb.rgb)
        assert "look" in b.extra and "look" not in a.extra  # the render's look is in the manifest
    again = tmp_path / "again"
    collect(config(again, bags=("train1",), pairs_per_bag=6, renders=2), status=None)
    assert [e.extra for e in Dataset(again).entries] == [e.extra for e in data.entries]  # looks are seeded


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"bags": ("test",)}, "held out from training"),
        ({"bags": ()}, "no bag"),
        ({"bags": ("train1", "train1")}, "named twice"),
        ({"pairs_per_bag": 0}, "--pairs-per-bag 0 is out of range"),
        ({"renders": 99}, "--renders 99 is out of range"),
        ({"jobs": 0}, "--jobs 0"),
        ({"perception": "nope"}, "nope"),
        ({"backend_options": {"seed": 3}}, "--option seed"),
        ({"tiers": (4,)}, "tier"),
    ],
)
def test_bad_input_is_refused_before_anything_is_written(tmp_path, painted, kw, match):
    out = tmp_path / "data"
    with pytest.raises(TrialSetupError, match=match):
        check_collect(config(out, **kw))
    assert not out.exists()
    assert painted.made == []


def test_renders_need_a_backend_that_can_render_again(tmp_path, painted):
    with pytest.raises(TrialSetupError, match="--renders 2: backend 'painted' cannot render"):
        check_collect(config(tmp_path / "d", renders=2))


def test_a_tree_without_capture_collects_nothing_and_is_refused(tmp_path, painted):
    tree = tmp_path / "t.yaml"
    tree.write_text("version: 1\ntree: {type: Success, name: nothing}\n")
    with pytest.raises(TrialSetupError, match="no CaptureSample"):
        check_collect(config(tmp_path / "d", tree=str(tree), parameters={}))


def test_resume_with_other_settings_is_refused_naming_the_setting(tmp_path, painted):
    out = tmp_path / "data"
    collect(config(out, bags=("train1",), pairs_per_bag=3), status=None)
    before = (out / "manifest.jsonl").read_text()
    with pytest.raises(TrialSetupError, match="parameters was"):
        check_collect(config(out, bags=("train1",), parameters={"steps": 3}))
    assert (out / "manifest.jsonl").read_text() == before


def test_an_output_directory_holding_other_files_is_refused(tmp_path, painted):
    out = tmp_path / "data"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with pytest.raises(TrialSetupError, match="not a dataset to resume"):
        check_collect(config(out))


def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys):
    out = tmp_path / "d"
    code = cli.main(["collect", TREE, "--out", str(out), "--bags", "train1,test"])
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and "held out from training" in err
    assert not out.exists()


def test_cli_collects_with_the_double(tmp_path, painted, capsys):
    out = tmp_path / "d"
    code = cli.main(
        ["collect", TREE, "--out", str(out), "--backend", "painted", "--bags", "train3", "--pairs-per-bag", "2"]
    )
    assert code == 0
    assert "train3 2" in capsys.readouterr().out
    assert len(Dataset(out)) == 2


def test_collect_train_evaluate_and_see_through_the_model(tmp_path, painted, capsys):
    """The issue's chain on a tiny dataset: collect, train an epoch, evaluate, load the model as perception."""
    data, model_dir = tmp_path / "data", tmp_path / "model"
    assert cli.main(["collect", TREE, "--out", str(data), "--backend", "painted", "--bags", "train1,train2",
                     "--pairs-per-bag", "8", "--set", "steps=3"]) == 0  # fmt: skip
    assert cli.main(["train", str(data), "--out", str(model_dir), "--epochs", "1", "--width", "4",
                     "--threads", "1", "--select", "decisions"]) == 0  # fmt: skip
    assert json.loads((model_dir / "model.json").read_text())["val_decisions"]["upward_opening"]["frames"] > 0
    report = tmp_path / "iou.json"
    assert cli.main(["eval-perception", str(model_dir), str(data), "--json", str(report)]) == 0
    measured = json.loads(report.read_text())
    assert set(measured["against_truth"]["iou"]) == {"background", "bag", "rim", "handle"}
    model = load_model("unet", model=str(model_dir))
    backend = PaintedBackend(painted_states(), "flat")
    labels = model.segment(backend.observe())
    assert labels.shape == (256, 256) and labels.dtype == np.uint8


def test_an_evaluation_set_is_never_trained_on(tmp_path, painted, capsys):
    data = tmp_path / "eval"
    assert cli.main(["collect", TREE, "--out", str(data), "--backend", "painted", "--bags", "test",
                     "--evaluation", "--pairs-per-bag", "3"]) == 0  # fmt: skip
    assert json.loads((data / "dataset.json").read_text())["collection"]["purpose"] == "evaluation"
    capsys.readouterr()
    assert cli.main(["train", str(data), "--out", str(tmp_path / "m")]) == 2
    assert "held-out bag 'test'" in capsys.readouterr().err
    train_bags = tmp_path / "eval-train"
    assert cli.main(["collect", TREE, "--out", str(train_bags), "--backend", "painted", "--bags", "train1",
                     "--evaluation", "--pairs-per-bag", "3"]) == 0  # fmt: skip
    capsys.readouterr()
    assert cli.main(["train", str(train_bags), "--out", str(tmp_path / "m")]) == 2
    assert "collected as an evaluation set" in capsys.readouterr().err
    assert not (tmp_path / "m").exists()
