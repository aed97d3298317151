"""benchmarks/dilate_probe.py runs a seed end to end and writes what it prints."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from autobag_bt.params import PAPER
from autobag_bt.perception.segmentation import SegClass

pytestmark = pytest.mark.sim

PROBE = Path(__file__).resolve().parents[2] / "benchmarks" / "dilate_probe.py"


def _load():
    spec = importlib.util.spec_from_file_location("dilate_probe", PROBE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_probe_reports_each_dilate_and_writes_json_and_image(tmp_path, capsys):
    argv = ["--seeds", "1", "--first-seed", "5", "--out", str(tmp_path)]
    assert _load().main(argv) == 0
    out = capsys.readouterr().out
    assert "seed  5: A_CH" in out and "1 Dilates done (0 failed or refused" in out
    report = json.loads((tmp_path / "dilate_probe.json").read_text())
    assert report["argv"] == argv and report["settings"]["torque_limit"] == PAPER.dilate.torque_limit
    (rec,) = report["seeds"]
    assert "error" not in rec
    (d,) = rec["dilates"]
    assert d["status"] == "done" and isinstance(d["ready_before"], bool) and isinstance(d["ready_after"], bool)
    assert all(0.0 <= m <= PAPER.dilate.distance + 1e-9 for m in d["moved_m"])
    assert set(d["stopped_on"]) <= {"torque", "distance"}
    # The ring's hull is a fraction of the bag's largest rim hull, measured three times.
    assert all(0.05 < d[k] < 1.2 for k in ("ring_before", "ring_spread", "ring_after"))
    assert isinstance(d["standing"], bool)
    assert (tmp_path / "dilate_probe.png").stat().st_size > 1000


def test_probe_inserts_where_the_tree_would_and_says_where_the_aims_lay(tmp_path, capsys):
    # Tier-1 seed 9's first Dilate leaves the opening ready (docs/evaluation.md, eleventh),
    # so the probe inserts then instead of rotating again, as the tree does.
    argv = ["--seeds", "1", "--first-seed", "9", "--insert", "--out", str(tmp_path)]
    assert _load().main(argv) == 0
    out = capsys.readouterr().out
    assert "seed  9: A_CH" in out and "1 insertions (0 ended before the last object)" in out
    (rec,) = json.loads((tmp_path / "dilate_probe.json").read_text())["seeds"]
    (d,) = rec["dilates"]
    assert not d["ready_before"] and d["ready_after"] and "error" not in rec
    ins = rec["insertion"]
    assert ins["status"] == "done" and ins["A_CH"] >= PAPER.thresholds.A2 and ins["objects"] == 2
    assert len(ins["inside_ring_cm"]) == 2 and all(abs(d) < 30 for d in ins["inside_ring_cm"])
    assert len(ins["handle_cover"]) == 2 and all(0.0 <= c <= 1.0 for c in ins["handle_cover"])
    assert len(ins["peak_push_n"]) == 2 and 0 <= ins["in_bag"] <= 2 and ins["bag_moved_cm"] >= 0
    # The first aim clears the rim's loop by more than the object's radius, and still the
    # object meets film: the handle that lies over the mouth there (95 % of its footprint).
    assert ins["inside_ring_cm"][0] > ins["object_radius_cm"] and ins["handle_cover"][0] > 0.5
    assert ins["peak_push_n"][0] > 0
    assert "image" not in ins and "after" not in ins
    assert (tmp_path / "dilate_probe.png").stat().st_size > 1000


def test_aim_geometry_inside_the_loop_and_under_the_handles():
    probe = _load()
    square = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])  # 10 cm, in plan
    assert probe.inside_cm(square, np.array([0.05, 0.05])) == pytest.approx(5.0, abs=1e-4)
    assert probe.inside_cm(square, np.array([0.12, 0.05])) == pytest.approx(-2.0, abs=1e-4)
    labels = np.zeros((20, 20), dtype=np.uint8)
    labels[:, 10:] = int(SegClass.HANDLE)  # right half is handle
    assert probe.handle_cover(labels, np.array([15.0, 10.0]), 3.0) == 1.0
    assert probe.handle_cover(labels, np.array([4.0, 10.0]), 3.0) == 0.0
    assert probe.handle_cover(labels, np.array([9.5, 10.0]), 4.0) == pytest.approx(0.5, abs=0.1)
    assert probe.handle_cover(labels, np.array([-30.0, 10.0]), 3.0) is None


@pytest.mark.parametrize("bad", [["--seeds", "0"], ["--distance", "-0.01"], ["--torque-limit", "9"], ["--option", "x"]])
def test_probe_refuses_bad_settings_before_building_anything(bad, capsys):
    with pytest.raises(SystemExit) as e:
        _load().main(bad)
    assert e.value.code == 2 and "error:" in capsys.readouterr().err
