"""Perception model ``unet``: found by its entry point, segments observations, recorded in result.json."""

import hashlib
import json
from importlib.metadata import EntryPoint
from pathlib import Path

import numpy as np
import pytest
import torch

from autobag_bt import plugins
from autobag_bt.cli import main
from autobag_bt.perception import learned, registry
from autobag_bt.perception.learned import UNetPerception
from autobag_bt.perception.registry import load_model
from autobag_bt.perception.segmentation import SegmentationModel
from autobag_bt.perception.service import PerceptionService
from autobag_bt.perception.unet import Architecture, UNet, save_weights
from autobag_bt.robot import registry as backend_registry
from autobag_bt.trial.compose import TrialConfig, TrialSetupError, check_trial
from tests.doubles import BackendEntryPoint, TruthBackend, bag_states

tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(autouse=True)
def one_thread():
    before = torch.get_num_threads()
    yield
    torch.set_num_threads(before)


@pytest.fixture
def model_dir(tmp_path):
    torch.manual_seed(0)
    out = tmp_path / "model"
    out.mkdir()
    save_weights(out / "model.pt", UNet(Architecture(width=4, depth=2, input_size=(64, 48))))
    return out


@pytest.fixture
def registered(monkeypatch):
    """The perception entry points as pyproject.toml declares them (the venv may predate the unet line)."""
    declared = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["entry-points"][
        registry.ENTRY_POINT_GROUP
    ]
    eps = [EntryPoint(name, value, registry.ENTRY_POINT_GROUP) for name, value in declared.items()]
    monkeypatch.setattr(plugins, "entry_points", lambda group: eps if group == registry.ENTRY_POINT_GROUP else [])
    return declared


def test_unet_is_registered_by_entry_point_and_segments_an_observation(registered, model_dir):
    assert registered["unet"] == "autobag_bt.perception.learned:UNetPerception"
    model = load_model("unet", model=str(model_dir))
    assert isinstance(model, SegmentationModel) and not model.needs_ground_truth
    assert torch.get_num_threads() == 1  # the default: one core
    obs = TruthBackend(bag_states(), "upward").observe()
    seg = PerceptionService(model).segment(obs)
    assert seg.labels.shape == obs.rgb.shape[:2] and seg.labels.dtype == np.uint8


def test_describe_names_the_weights_and_their_hash(model_dir):
    d = UNetPerception(model_dir / "model.pt").describe()
    assert d["name"] == "unet" and d["weights"] == str(model_dir / "model.pt")
    assert d["sha256"] == hashlib.sha256((model_dir / "model.pt").read_bytes()).hexdigest()
    assert d["arch"]["width"] == 4


def test_without_a_shipped_model_the_error_says_what_to_do(tmp_path, monkeypatch):
    monkeypatch.setattr(learned, "DEFAULT_MODEL_DIR", tmp_path / "models" / "default")
    with pytest.raises(learned.ModelNotFoundError, match=r"no shipped model at .*default; train one with autobag-bt"):
        UNetPerception()
    with pytest.raises(learned.ModelNotFoundError, match="or pass --perception oracle"):
        UNetPerception()


def test_bad_threads_are_refused(model_dir):
    with pytest.raises(ValueError, match="threads 'x' is out of range"):
        UNetPerception(model_dir, threads="x")


def test_the_shipped_model_location_is_package_data():
    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["autobag_bt"]
    assert "perception/models/default/*" in data
    assert learned.DEFAULT_MODEL_DIR == REPO / "autobag_bt" / "perception" / "models" / "default"


@pytest.fixture
def scripted(monkeypatch):
    backend = TruthBackend(bag_states(), "upward", transitions={"Rotate": "upward", "Dilate": "ready"})
    monkeypatch.setattr(
        backend_registry, "registered_backends", lambda: {"scripted": BackendEntryPoint(lambda **o: backend)}
    )
    return backend


def test_run_with_unet_records_the_model_in_result_json(registered, model_dir, scripted, tmp_path):
    out = tmp_path / "run"
    args = ["run", "trees/autobag.yaml", "--backend", "scripted", "--perception", "unet", "--seed", "0"]
    rc = main([*args, "--perception-option", f"model={model_dir}", "--out", str(out), "--time-limit", "3"])
    assert rc in (0, 1)  # an untrained model need not open the bag; the trial ran
    result = json.loads((out / "result.json").read_text())
    assert result["perception"] == "unet"
    assert result["perception_model"]["sha256"] == hashlib.sha256((model_dir / "model.pt").read_bytes()).hexdigest()


def test_a_missing_model_is_bad_input_before_the_backend_is_built(registered, scripted, tmp_path, capsys, monkeypatch):
    cfg = TrialConfig(
        tree="trees/autobag.yaml",
        backend="scripted",
        perception="unet",
        perception_options={"model": str(tmp_path / "nomodel")},
        out=tmp_path / "run",
    )
    with pytest.raises(TrialSetupError, match="perception model 'unet': .*nomodel: no model there"):
        check_trial(cfg)
    monkeypatch.setattr(learned, "DEFAULT_MODEL_DIR", tmp_path / "default")
    args = ["run", "trees/autobag.yaml", "--backend", "scripted", "--perception", "unet"]
    assert main([*args, "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "no shipped model at" in err and len(err.strip().splitlines()) == 1
    rc = main(
        [
            "run",
            "trees/autobag.yaml",
            "--backend",
            "scripted",
            "--perception",
            "unet",
            "--perception-option",
            "colour=red",
            "--out",
            str(tmp_path / "r2"),
        ]
    )
    assert rc == 2 and "--perception-option: perception model 'unet' refused them" in capsys.readouterr().err
    assert not (tmp_path / "r").exists() and not (tmp_path / "r2").exists()
