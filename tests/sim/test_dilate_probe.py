"""benchmarks/dilate_probe.py runs a seed end to end and writes what it prints."""

import importlib.util
import json
from pathlib import Path

import pytest

from autobag_bt.params import PAPER

pytestmark = pytest.mark.sim

PROBE = Path(__file__).resolve().parents[2] / "benchmarks" / "dilate_probe.py"


def _load():
    spec = importlib.util.spec_from_file_location("dilate_probe", PROBE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_probe_reports_each_dilate_and_writes_json_and_image(tmp_path, capsys):
    assert _load().main(["--seeds", "1", "--first-seed", "5", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "seed  5: A_CH" in out and "1 Dilates: median finger travel" in out
    (rec,) = json.loads((tmp_path / "dilate_probe.json").read_text())["seeds"]
    (d,) = rec["dilates"]
    assert d["status"] == "done"
    assert all(0.0 <= m <= PAPER.dilate.distance + 1e-9 for m in d["moved_m"])
    assert set(d["stopped_on"]) <= {"torque", "distance"}
    # The ring's hull is a fraction of the bag's largest rim hull, measured three times.
    assert all(0.05 < d[k] < 1.2 for k in ("ring_before", "ring_spread", "ring_after"))
    assert isinstance(d["standing"], bool)
    assert (tmp_path / "dilate_probe.png").stat().st_size > 1000
