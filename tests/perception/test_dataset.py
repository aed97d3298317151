"""The dataset directory: samples written crash-safe, read back whole, split by bag state."""

import json

import numpy as np
import pytest

from autobag_bt.perception.dataset import MANIFEST, Dataset, DatasetError, DatasetWriter, Sample, split


def sample(step, render=0, seed=1, bag="train1", truth=True):
    rng = np.random.default_rng(step * 10 + render)
    labels = rng.integers(0, 4, (12, 16), dtype=np.uint8)
    return Sample(
        bag=bag,
        seed=seed,
        step=step,
        render=render,
        history=["Rotate"] * step,
        rgb=rng.integers(0, 256, (12, 16, 3), dtype=np.uint8),
        uv=rng.integers(0, 256, (12, 16, 3), dtype=np.uint8),
        labels=labels,
        truth=labels.copy() if truth else None,
        extra={"camera": "overhead"},
    )


def test_samples_are_read_back_as_written(tmp_path):
    written = [sample(0), sample(1), sample(1, render=1), sample(2, truth=False)]
    with DatasetWriter(tmp_path, {"bags": ["train1"]}) as w:
        assert all(w.write(s) for s in written)
    data = Dataset(tmp_path)
    assert data.info["format"] == 1 and data.info["bags"] == ["train1"] and data.info["classes"][2] == "rim"
    assert [e.id for e in data.entries] == [s.id for s in written] and data.bags() == ["train1"]
    for a, b in zip(written, data, strict=True):
        assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.uv, b.uv) and np.array_equal(a.labels, b.labels)
        assert (a.truth is None and b.truth is None) or np.array_equal(a.truth, b.truth)
        assert b.history == a.history and b.extra == {"camera": "overhead"} and b.state == a.state


def test_a_resumed_writer_skips_what_is_listed_and_a_torn_line_or_missing_file_is_not_a_sample(tmp_path):
    with DatasetWriter(tmp_path) as w:
        w.write(sample(0))
        w.write(sample(1))
    with open(tmp_path / MANIFEST, "a") as f:  # a crash while the third sample's line was written
        f.write('{"id": "train1/s0001/t002/r0", "bag": "tr')
    (tmp_path / Dataset(tmp_path).entries[1].files["uv"]).unlink()  # and a file lost
    data = Dataset(tmp_path)
    assert [e.step for e in data.entries] == [0]
    with DatasetWriter(tmp_path) as w:  # resumed: the listed sample is not written twice, the others are
        assert not w.write(sample(0)) and w.write(sample(1)) and w.write(sample(2))
    lines = (tmp_path / MANIFEST).read_text().splitlines()
    assert sum('"id": "train1/s0001/t000/r0"' in x for x in lines) == 1
    assert json.loads(lines[-1])["id"] == "train1/s0001/t002/r0"  # on a line of its own after the torn one
    assert [e.step for e in Dataset(tmp_path).entries] == [0, 1, 2]


def test_every_render_of_a_state_lands_on_one_side_of_the_split(tmp_path):
    with DatasetWriter(tmp_path) as w:
        for seed in range(10):
            for step in range(10):
                for render in range(2):
                    w.write(sample(step, render, seed))
    train, val = split(Dataset(tmp_path).entries)
    assert {e.state for e in train}.isdisjoint({e.state for e in val})
    assert 0.1 < len(val) / (len(train) + len(val)) < 0.3  # about a fifth of 100 states
    again_train, again_val = split(Dataset(tmp_path).entries)
    assert [e.id for e in again_val] == [e.id for e in val]


def test_a_directory_that_is_not_a_dataset_is_refused_with_how_to_make_one(tmp_path):
    with pytest.raises(DatasetError, match="not a dataset .*autobag-bt collect"):
        Dataset(tmp_path)
    (tmp_path / "dataset.json").write_text('{"format": 99}')
    with pytest.raises(DatasetError, match="format 99"):
        DatasetWriter(tmp_path)


def test_each_bags_calibration_is_read_from_its_samples_and_a_contradiction_is_refused(tmp_path):
    cal = {"max_area_px": 3000.0, "max_rim_hull_px": 1000.0}
    with DatasetWriter(tmp_path) as w:
        for step in range(2):
            s = sample(step)
            s.extra = {"calibration": cal}
            w.write(s)
        w.write(sample(0, bag="train2"))  # collected before samples recorded it
    data = Dataset(tmp_path)
    assert {b: (c.max_area_px, c.max_rim_hull_px) for b, c in data.calibrations().items()} == {"train1": (3000, 1000)}
    assert data.entries[-1].calibration is None
    with DatasetWriter(tmp_path) as w:
        s = sample(5)
        s.extra = {"calibration": {**cal, "max_rim_hull_px": 999.0}}
        w.write(s)
    with pytest.raises(DatasetError, match=r"sample train1/s0001/t005/r0 records calibration .* other samples"):
        Dataset(tmp_path).calibrations()
