"""``autobag-bt train`` and ``autobag-bt eval-perception`` on tiny synthetic datasets (seconds, no simulator)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from autobag_bt.cli import main
from autobag_bt.perception.dataset import Dataset, DatasetWriter, split
from autobag_bt.perception.evaluate import IouReport, confusion, evaluate_dataset, iou_of
from autobag_bt.perception.train import TrainConfig, TrainingError, check, train
from autobag_bt.perception.unet import load_weights, predict, sha256
from tests.perception.synthetic import CALIBRATION, write_dataset

REPO = Path(__file__).resolve().parents[2]
OUTPUTS = ("checkpoint.pt", "model.pt", "model.json", "learning_curve.png", "predictions.png")


@pytest.fixture(autouse=True)
def one_thread():
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    return write_dataset(tmp_path_factory.mktemp("syn") / "data", states=12)


@pytest.fixture(scope="module")
def trained(data, tmp_path_factory):
    """A model trained 1 epoch through the CLI, and what it printed."""
    out = tmp_path_factory.mktemp("model") / "m"
    rc = main(["train", str(data), "--out", str(out), "--epochs", "1", "--threads", "1", "--width", "4"])
    assert rc == 0
    return out


def test_train_writes_the_model_directory(trained, data):
    assert all((trained / f).is_file() for f in OUTPUTS)
    assert not list(trained.glob("*.tmp"))
    card = json.loads((trained / "model.json").read_text())
    assert card["classes"] == ["background", "bag", "rim", "handle"]
    assert card["architecture"]["width"] == 4 and card["input_size"] == [64, 48]
    assert card["best_epoch"] == 1 and card["training"]["epochs"] == 1 and len(card["history"]) == 1
    t = card["training"]
    assert (t["batch_size"], t["lr"], t["weight_decay"], t["optimizer"]) == (8, 5e-4, 1e-6, "Adam")
    n_train, n_val = (len(x) for x in split(Dataset(data).entries))
    assert (t["train_samples"], t["val_samples"], t["samples"]) == (n_train, n_val, 12)
    assert t["data"] == str(data.resolve()) and len(t["data_hash"]) == 64 and t["train_seconds"] >= 0
    assert set(card["val_iou"]) == {"background", "bag", "rim", "handle"}
    assert load_weights(trained / "model.pt").arch.width == 4


def test_eval_perception_prints_and_writes_per_class_iou(trained, data, tmp_path, capsys):
    out = tmp_path / "eval.json"
    assert main(["eval-perception", str(trained), str(data), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "split 'val'" in printed and "rim+handle mean" in printed  # DATA trained the model: its val states
    report = json.loads(out.read_text())
    assert report["split"] == "val" and report["frames"] == len(split(Dataset(data).entries)[1])
    for ref in ("against_labels", "against_truth"):
        assert set(report[ref]["iou"]) == {"background", "bag", "rim", "handle"}
        assert "rim_handle_mean" in report[ref] and np.array(report[ref]["confusion"]).shape == (4, 4)
    assert report["model"]["name"] == "unet" and len(report["model"]["sha256"]) == 64
    assert main(["eval-perception", str(trained / "model.pt"), str(data), "--split", "all", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["frames"] == 12


def test_iou_is_over_the_whole_set_not_a_mean_of_frames():
    ref = np.array([[2, 2, 0, 0]], np.uint8)
    a = iou_of([(ref.copy(), ref), (np.array([[0, 0, 0, 0]], np.uint8), np.array([[0, 0, 0, 2]], np.uint8))])
    # rim: 2 TP, 1 FN over both frames -> 2/3 (a mean of per-frame IoUs would be (1 + 0) / 2)
    assert a.iou["rim"] == pytest.approx(2 / 3) and a.iou["handle"] is None and a.rim_handle_mean is None
    assert confusion(ref, ref).trace() == 4


def test_a_perfect_model_has_iou_one(data):
    ds = Dataset(data)
    truth = {ds.load(e).rgb.tobytes(): ds.load(e).labels for e in ds.entries}
    reports = evaluate_dataset(lambda rgb: truth[rgb.tobytes()], ds, ds.entries)
    for r in reports.values():
        assert all(v == 1.0 for v in r.iou.values()) and r.rim_handle_mean == 1.0 and r.frames == 12


def test_resume_gives_the_result_of_an_uninterrupted_run(data, tmp_path):
    cfg = dict(data=data, epochs=2, width=4, depth=2, threads=1)
    whole = train(TrainConfig(out=tmp_path / "whole", **cfg), progress=None)

    def stop(epoch):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train(TrainConfig(out=tmp_path / "cut", **cfg), progress=None, on_epoch=stop)
    assert json.loads((tmp_path / "cut" / "model.json").read_text())["training"]["epochs"] == 1
    resumed = train(TrainConfig(out=tmp_path / "cut", resume=True, **cfg), progress=None)
    assert [h["epoch"] for h in resumed["history"]] == [1, 2]
    for a, b in zip(whole["history"], resumed["history"], strict=True):
        assert a["train_loss"] == b["train_loss"] and a["val_iou"] == b["val_iou"]
    wa, wb = (load_weights(tmp_path / d / "model.pt").state_dict() for d in ("whole", "cut"))
    assert all(torch.equal(wa[k], wb[k]) for k in wa)


def test_a_killed_training_resumes_with_whole_files(data, tmp_path):
    out = tmp_path / "m"
    cmd = [sys.executable, "-m", "autobag_bt.cli", "train", str(data), "--out", str(out)]
    cmd += ["--epochs", "200", "--threads", "1", "--width", "4", "--depth", "2"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        while not (out / "model.json").exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait()
    done = json.loads((out / "model.json").read_text())["training"]["epochs"]
    assert 1 <= done < 200
    rc = main(["train", str(data), "--out", str(out), "--resume", "--epochs", str(done + 1), "--threads", "1"])
    assert rc == 0
    card = json.loads((out / "model.json").read_text())
    assert [h["epoch"] for h in card["history"]] == list(range(1, done + 2))
    assert all((out / f).is_file() for f in OUTPUTS) and not list(out.glob("*.tmp"))
    load_weights(out / "model.pt")


def test_the_loss_is_a_setting_recorded_in_the_card_and_kept_on_resume(data, tmp_path):
    cfg = dict(data=data, epochs=1, width=4, depth=2, threads=1)
    dice = train(TrainConfig(out=tmp_path / "dice", **cfg), progress=None)
    both = train(TrainConfig(out=tmp_path / "both", loss="dice+ce", **cfg), progress=None)
    assert dice["training"]["loss"] == "dice" and both["training"]["loss"] == "dice+ce"
    assert "cross-entropy" in both["training"]["loss_name"] and "cross" not in dice["training"]["loss_name"]
    # the same seed and data: only the loss differs, so the first epoch's training loss does
    assert both["history"][0]["train_loss"] > dice["history"][0]["train_loss"]
    with pytest.raises(TrainingError, match=r"--loss 'dice' \(checkpoint: 'dice\+ce'\)"):
        check(TrainConfig(out=tmp_path / "both", resume=True, loss="dice", **{**cfg, "epochs": 2}))
    resumed = train(TrainConfig(out=tmp_path / "both", resume=True, **{**cfg, "epochs": 2}), progress=None)
    assert resumed["training"]["loss"] == "dice+ce"


def test_a_checkpoint_without_a_loss_setting_resumes_with_the_papers(data, tmp_path):
    cfg = dict(data=data, epochs=1, width=4, depth=2, threads=1)
    train(TrainConfig(out=tmp_path / "m", **cfg), progress=None)
    ck = torch.load(tmp_path / "m" / "checkpoint.pt", weights_only=True)
    del ck["settings"]["loss"]  # a checkpoint written before the setting existed
    torch.save(ck, tmp_path / "m" / "checkpoint.pt")
    card = train(TrainConfig(out=tmp_path / "m", resume=True, **{**cfg, "epochs": 2}), progress=None)
    assert card["training"]["loss"] == "dice" and len(card["history"]) == 2


def test_input_size_trains_at_another_resolution_and_the_model_maps_frames_of_the_data_size(data, tmp_path):
    cfg = dict(data=data, epochs=1, width=4, depth=2, threads=1, input_size=(32, 24))
    card = train(TrainConfig(out=tmp_path / "m", **cfg), progress=None)
    assert card["input_size"] == [32, 24] and card["training"]["input_size"] == [32, 24]
    net = load_weights(tmp_path / "m" / "model.pt")
    assert tuple(net.arch.input_size) == (32, 24)
    sample = Dataset(data).load(Dataset(data).entries[0])
    assert predict(net, sample.rgb).shape == sample.labels.shape == (48, 64)  # resized in, and back out
    # a resume keeps the size without being told it again
    resumed = train(
        TrainConfig(out=tmp_path / "m", resume=True, **{**cfg, "epochs": 2, "input_size": None}), progress=None
    )
    assert resumed["input_size"] == [32, 24] and len(resumed["history"]) == 2


def test_init_starts_from_a_models_weights_at_any_input_size_and_the_card_names_them(data, trained, tmp_path):
    source = load_weights(trained / "model.pt")
    # a learning rate too small to move any weight: what the run ends with is what it started from
    cfg = dict(data=data, epochs=1, lr=1e-12, threads=1, input_size=(32, 24), init=trained)
    card = train(TrainConfig(out=tmp_path / "ft", **cfg), progress=None)
    tuned = load_weights(tmp_path / "ft" / "model.pt")
    assert tuple(tuned.arch.input_size) == (32, 24) and tuned.arch.width == source.arch.width == 4
    # the parameters, not the batch-norm statistics, which training mode updates at any learning rate
    pairs = zip(tuned.parameters(), source.parameters(), strict=True)
    assert all(torch.allclose(a, b, atol=1e-6) for a, b in pairs)
    assert card["training"]["init"] == {
        "weights": str((trained / "model.pt").resolve()),
        "sha256": sha256(trained / "model.pt"),
    }
    fresh = train(TrainConfig(out=tmp_path / "fresh", **{**cfg, "init": None, "width": 4}), progress=None)
    assert fresh["training"]["init"] is None
    assert not torch.allclose(
        load_weights(tmp_path / "fresh" / "model.pt").state_dict()["head.weight"], source.state_dict()["head.weight"]
    )
    resumed = train(TrainConfig(out=tmp_path / "ft", resume=True, **{**cfg, "epochs": 2, "init": None}), progress=None)
    assert resumed["training"]["init"] == card["training"]["init"]  # the resumed run keeps the record


def test_select_decisions_keeps_the_epoch_whose_opening_answers_fare_best(tmp_path):
    data = write_dataset(tmp_path / "d", states=12, calibration=CALIBRATION)
    card = train(
        TrainConfig(data=data, out=tmp_path / "m", epochs=4, lr=3e-3, width=4, depth=2, threads=1, select="decisions"),
        progress=None,
    )
    scores = [h["val_decisions"]["score"] for h in card["history"]]
    assert all(0.0 <= x <= 1.0 for x in scores)
    assert card["best_epoch"] == 1 + scores.index(max(scores))  # the first epoch of the best score
    assert card["training"]["select"] == "decisions" and "opening questions" in card["selected_by"]
    best = card["val_decisions"]
    assert best == card["history"][card["best_epoch"] - 1]["val_decisions"]
    n_val = len(split(Dataset(data).entries)[1])
    assert best["upward_opening"]["frames"] == best["opening_ready"]["frames"] == n_val
    # the weights kept are that epoch's: the benchmark's tally of model.pt reproduces the card's
    from autobag_bt.perception.decisions import DecisionTally
    from autobag_bt.perception.unet import predict

    net, ds, t = load_weights(tmp_path / "m" / "model.pt"), Dataset(data), DecisionTally()
    for e in split(ds.entries)[1]:
        s = ds.load(e)
        t.add(predict(net, s.rgb), s.labels, e.calibration)
    assert t.score == pytest.approx(best["score"])


def test_the_decisions_are_measured_whenever_the_data_records_calibrations(tmp_path):
    data = write_dataset(tmp_path / "d", states=12, calibration=CALIBRATION)
    card = train(TrainConfig(data=data, out=tmp_path / "m", epochs=1, width=4, depth=2, threads=1), progress=None)
    assert card["training"]["select"] == "iou" and "IoU" in card["selected_by"]
    assert "score" in card["history"][0]["val_decisions"]
    plain = train(TrainConfig(data=write_dataset(tmp_path / "p"), out=tmp_path / "q", epochs=1, width=4, depth=2,
                              threads=1), progress=None)  # fmt: skip
    assert "val_decisions" not in plain["history"][0] and plain["val_decisions"] is None


def test_select_decisions_needs_recorded_calibrations_and_says_so(data, tmp_path):
    with pytest.raises(TrainingError, match=r"--select decisions: .* bag 'train1' record no calibration"):
        check(TrainConfig(data=data, out=tmp_path / "m", select="decisions"))
    with pytest.raises(TrainingError, match=r"--select 'best' is not a selection; valid: iou, decisions"):
        check(TrainConfig(data=data, out=tmp_path / "m", select="best"))


def test_an_unknown_loss_is_refused_in_words(data, tmp_path):
    with pytest.raises(TrainingError, match=r"--loss 'focal' is not a loss; valid: dice, dice\+ce"):
        check(TrainConfig(data=data, out=tmp_path / "m", loss="focal"))


def test_a_few_epochs_beat_chance(data, tmp_path):
    cfg = TrainConfig(data=data, out=tmp_path / "m", epochs=10, lr=3e-3, width=8, depth=3, threads=1)
    card = train(cfg, progress=None)
    best = card["history"][card["best_epoch"] - 1]
    assert best["val_rim_handle_mean"] > 0.1  # untrained ~0.02; seed 0 reaches ~0.3, other seeds ~0.6


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["train", "{tmp}/nothing", "--out", "{tmp}/m"], "nothing: not a dataset (no dataset.json)"),
        (["train", "{empty}", "--out", "{tmp}/m"], "the dataset has no complete sample"),
        (["train", "{data}", "--out", "{tmp}/m", "--resume"], "has no checkpoint.pt to continue from"),
        (["train", "{data}", "--out", "{trained}"], "holds a training run; pass --resume"),
        (["train", "{data}", "--out", "{trained}", "--resume", "--width", "8"], "--width 8 (checkpoint: 4)"),
        (
            ["train", "{data}", "--out", "{trained}", "--resume", "--loss", "dice+ce"],
            "--loss 'dice+ce' (checkpoint: 'dice')",
        ),
        (["train", "{data}", "--out", "{tmp}/m", "--select", "decisions"], "record no calibration"),
        (["train", "{data}", "--out", "{tmp}/m", "--input-size", "8x48"], "--input-size 8x48 is out of range; valid"),
        (["train", "{data}", "--out", "{tmp}/m", "--init", "{tmp}/nomodel"], "--init: {tmp}/nomodel: no model there"),
        (
            ["train", "{data}", "--out", "{tmp}/m", "--init", "{trained}", "--width", "8"],
            "the --init model has width 4",
        ),
        (["train", "{data}", "--out", "{trained}", "--init", "{trained}", "--resume"], "--init and --resume: give one"),
        (
            ["train", "{data}", "--out", "{trained}", "--resume", "--input-size", "32x24"],
            "--input-size [32, 24] (checkpoint: [64, 48])",
        ),
        (["eval-perception", "{tmp}/nomodel", "{data}"], "nomodel: no model there"),
        (["eval-perception", "{trained}", "{tmp}/nothing"], "not a dataset"),
        (["eval-perception", "{trained}", "{data}", "--json", "{tmp}/no/such/x.json"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, data, trained, tmp_path, capsys):
    empty = tmp_path / "empty"
    DatasetWriter(empty).close()
    fill = {"tmp": tmp_path, "data": data, "trained": trained, "empty": empty}
    before = sorted(p.name for p in trained.iterdir())
    assert main([a.format(**fill) for a in args]) == 2
    err = capsys.readouterr().err.strip()
    message = message.format(**fill)
    assert message in err and len(err.splitlines()) == 1 and err.startswith(f"autobag-bt {args[0]}: ")
    assert sorted(p.name for p in trained.iterdir()) == before and not (tmp_path / "m").exists()


@pytest.mark.parametrize("epochs", ["0", "-1", "x"])
def test_epochs_out_of_range_exit_2(epochs, data, tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main(["train", str(data), "--out", str(tmp_path / "m"), "--epochs", epochs])
    assert e.value.code == 2 and "--epochs" in capsys.readouterr().err


def test_one_state_only_is_refused_before_training(tmp_path):
    root = write_dataset(tmp_path / "d", states=12)
    ds = Dataset(root)
    val_state = split(ds.entries)[1][0].state
    lines = [e.to_json() for e in ds.entries if e.state == val_state]
    (root / "manifest.jsonl").write_text("\n".join(lines) + "\n")
    with pytest.raises(TrainingError, match="no training samples: its 1 bag states all fall on one side"):
        check(TrainConfig(data=root, out=tmp_path / "m"))


def test_the_held_out_bag_is_never_trained_on(tmp_path):
    root = write_dataset(tmp_path / "d", states=12)
    with DatasetWriter(root) as w:
        s = Dataset(root).load(Dataset(root).entries[0])
        s.bag = "test"
        w.write(s)
    with pytest.raises(TrainingError, match="held-out bag 'test', which is for eval-perception only"):
        check(TrainConfig(data=root, out=tmp_path / "m"))


def test_iou_report_score_orders_undefined_lowest():
    cm = np.zeros((4, 4), np.int64)
    cm[0, 0] = 5
    assert IouReport.from_confusion(cm, 1).score == -np.inf
