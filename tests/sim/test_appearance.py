"""Appearance randomisation of SceneRenderer frames (sim/render/appearance.py) and its backend hook."""

import dataclasses
import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from autobag_bt.perception.label_quality import LabelQuality
from autobag_bt.perception.uv_labels import bag_mask_from_rgb, labels_from_uv
from autobag_bt.robot.capabilities import AppearanceRandomiser
from sim.backend import MujocoBackend
from sim.config import MujocoConfig
from sim.physics.scene import build_scene
from sim.render.appearance import DEFAULT_APPEARANCE, Appearance
from sim.render.overhead import SceneRenderer

pytestmark = pytest.mark.sim


@pytest.fixture(scope="module")
def cell():
    """The training cell of train1 at its rest shape, and one renderer of it."""
    scene = build_scene("train1")
    renderer = SceneRenderer(scene.model, scene.data, flex=scene.flex_names, seed=0)
    yield scene, renderer
    renderer.close()


def fresh(scene, seed=0):
    return SceneRenderer(scene.model, scene.data, flex=scene.flex_names, seed=seed)


def test_no_look_and_the_default_look_render_exactly_as_before(cell):
    scene, _ = cell
    with fresh(scene) as a, fresh(scene) as b:
        plain, default = a.render_all(), b.render_all(DEFAULT_APPEARANCE)
    for name in ("rgb", "uv", "labels"):
        assert np.array_equal(getattr(plain, name), getattr(default, name)), name


def test_a_look_changes_rgb_but_lighting_and_film_leave_truth_and_later_renders_alone(cell):
    scene, r = cell
    before = r.render_all()
    look = Appearance(
        key_intensity=1.4,
        ambient=0.7,
        light_colour=(1.0, 0.9, 0.8),
        light_dir=(0.3, 0.0, -0.95),
        film_tint=(0.8, 0.9, 1.0),
        film_alpha=0.9,
        show_print=False,
        table_tint=(1.1, 1.0, 0.9),
    )
    seen = r.render_all(look)
    assert np.abs(seen.rgb.astype(int) - before.rgb).mean() > 3
    assert np.array_equal(seen.labels, before.labels)
    assert np.array_equal(r.rgb(), before.rgb), "the model is never written"


def test_camera_jitter_moves_labels_with_the_rgb_frame(cell):
    scene, r = cell
    still = r.render_all()
    moved = r.render_all(Appearance(camera_shift=(0.004, 0.0, 0.0), camera_rotation=(0.0, 0.0, 1.5)))
    assert not np.array_equal(moved.labels, still.labels)
    # The labels of the moved render still label its own frames: UV labels agree with them.
    q = LabelQuality()
    q.add(labels_from_uv(moved.uv, bag_mask=bag_mask_from_rgb(moved.rgb)), moved.labels)
    assert min(v for v in q.report()["iou"].values() if v is not None) > 0.9
    # A few mm and a degree or two: the bag moves by a few pixels, not more.
    ys, xs = np.nonzero(still.labels)
    ym, xm = np.nonzero(moved.labels)
    assert abs(xs.mean() - xm.mean()) + abs(ys.mean() - ym.mean()) < 6


def test_sampled_looks_are_reproducible_by_seed_and_differ_between_draws(cell):
    scene, _ = cell
    a1 = Appearance.sample(np.random.default_rng(7))
    assert a1 == Appearance.sample(np.random.default_rng(7))
    assert a1 != Appearance.sample(np.random.default_rng(8))
    assert Appearance.from_dict(json.loads(json.dumps(a1.to_dict()))) == a1
    with fresh(scene, seed=0) as r0, fresh(scene, seed=0) as again:
        again.render_all()  # another history of the renderer's own stream
        f0, f1 = r0.render_all(a1), again.render_all(a1)
    for name in ("rgb", "uv", "labels"):  # the look's uv_seed, not the renderer's stream, draws the UV frame
        assert np.array_equal(getattr(f0, name), getattr(f1, name)), name


def test_unknown_look_fields_are_refused():
    with pytest.raises(ValueError, match="unknown appearance fields"):
        Appearance.from_dict({"gloss": 1.0})


def test_backend_renders_randomised_views_of_one_state_with_uv_labels_above_target():
    """Real reset states of two bags, four looks each: the UV labels reach the 0.90 target per class."""
    q = LabelQuality()
    for bag in ("train1", "train2"):
        with MujocoBackend(MujocoConfig(bag=bag)) as b:
            assert isinstance(b, AppearanceRandomiser)
            b.reset(seed=0, tier=2)
            truth = b.observe(ground_truth=True).labels
            for seed in range(4):
                obs, look = b.observe_randomised(seed)
                assert obs.uv is not None and obs.labels is not None
                assert Appearance.from_dict(look) == Appearance.sample(np.random.default_rng(seed))
                q.add(labels_from_uv(obs.uv, bag_mask=bag_mask_from_rgb(obs.rgb)), obs.labels, group=bag)
            again, _ = b.observe_randomised(0)
            first, _ = b.observe_randomised(0)
            assert np.array_equal(again.rgb, first.rgb) and np.array_equal(again.uv, first.uv)
            assert np.array_equal(b.observe(ground_truth=True).labels, truth), "a look leaves the state alone"
    report = q.report()
    assert report["meets_target"], report["iou"]


def test_appearance_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        DEFAULT_APPEARANCE.ambient = 2.0  # type: ignore[misc]
