"""SceneRenderer on its own small scene (tests/sim/demo_scene.py): labels, UV frames, occlusion, restoring."""

import os
import re

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np
import pytest

from autobag_bt.perception.segmentation import SegClass
from autobag_bt.perception.uv_labels import DEFAULT_THRESHOLDS, LabelThresholds, bag_mask_from_rgb, labels_from_uv
from sim.physics.bag import FILM_MATERIAL, HANDLE_MATERIAL, RIM_MATERIAL
from sim.render.overhead import CLEAN_UV, SceneRenderer, UVStyle, material_class
from tests.sim.demo_scene import bag_assets, demo_scene_xml, load_demo_scene

pytestmark = pytest.mark.sim

W, H = 160, 120


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def crumple(model: mujoco.MjModel, data: mujoco.MjData, seed: int) -> None:
    """Displace every bag vertex by a smooth random field (bumps up to 12 cm, shifts up to 4 cm)."""
    rng = np.random.default_rng(seed)
    data.qpos[:] = 0
    mujoco.mj_forward(model, data)
    xyz = data.flexvert_xpos.copy()
    a, b, c = rng.uniform(10, 30, 3)
    q = np.zeros_like(xyz)
    q[:, 2] = 0.06 * np.sin(a * xyz[:, 0] + c) * np.cos(b * xyz[:, 1]) + 0.06
    q[:, 0] = 0.04 * np.sin(b * xyz[:, 1])
    q[:, 1] = 0.04 * np.sin(a * xyz[:, 0])
    data.qpos[:] = q.ravel()
    mujoco.mj_forward(model, data)


def project(model: mujoco.MjModel, data: mujoco.MjData, camera: str, points: np.ndarray) -> np.ndarray:
    """Pinhole projection of world points to (u, v) pixels of a W x H frame (MuJoCo's camera: -z forward, y up)."""
    cam = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
    rot = data.cam_xmat[cam].reshape(3, 3)
    local = (points - data.cam_xpos[cam]) @ rot
    f = (H / 2) / np.tan(np.deg2rad(model.cam_fovy[cam]) / 2)
    u = W / 2 + f * local[:, 0] / -local[:, 2]
    v = H / 2 - f * local[:, 1] / -local[:, 2]
    return np.stack([u, v], axis=1)


@pytest.fixture(scope="module")
def scene():
    model, data = load_demo_scene()
    renderer = SceneRenderer(model, data, width=W, height=H, seed=0)
    yield model, data, renderer
    renderer.close()


@pytest.fixture(autouse=True)
def _flat(scene):
    model, data, _ = scene
    data.qpos[:] = 0
    mujoco.mj_forward(model, data)


def test_labels_are_segclass_values_and_all_classes_appear(scene):
    _, _, r = scene
    labels = r.labels()
    assert labels.shape == (H, W) and labels.dtype == np.uint8
    assert set(np.unique(labels)) == {int(c) for c in SegClass}


def test_frames_have_the_contract_shapes(scene):
    _, _, r = scene
    frames = r.render_all()
    for img in (frames.rgb, frames.uv, r.rgb(), r.uv()):
        assert img.shape == (H, W, 3) and img.dtype == np.uint8


def test_element_classes_follow_the_material_names(scene):
    model, _, r = scene
    classes = r.element_classes()
    assert classes.shape == (model.flex_elemnum[r.flex_id],)
    # demo bag: 15 x 14 body cells, 2 rim rows, 2 handles of 3 x 5 cells, two layers, two triangles a cell.
    assert np.sum(classes == SegClass.RIM) == 2 * 2 * 15 * 2
    assert np.sum(classes == SegClass.HANDLE) == 2 * 2 * 3 * 5 * 2
    assert np.sum(classes == SegClass.BAG) == 2 * 2 * 15 * 12


def test_material_naming_rule():
    assert material_class(RIM_MATERIAL) == SegClass.RIM
    assert material_class(RIM_MATERIAL + "_worn") == SegClass.RIM
    assert material_class(HANDLE_MATERIAL) == SegClass.HANDLE
    assert material_class(FILM_MATERIAL) == SegClass.BAG
    assert material_class("bag_film_print") == SegClass.BAG


@pytest.mark.parametrize("seed", [None, 1, 2, 3])
def test_uv_paint_thresholds_to_the_ground_truth(scene, seed):
    model, data, r = scene
    if seed is not None:
        crumple(model, data, seed)
    frames = r.render_all()
    found = labels_from_uv(frames.uv)
    for cls in (SegClass.RIM, SegClass.HANDLE):
        truth = frames.labels == cls
        assert truth.sum() > 100, "the pose must show some paint"
        assert iou(found == cls, truth) > 0.9, cls


def test_uv_is_dark_except_the_paint(scene):
    _, _, r = scene
    frames = r.render_all()
    paint = np.isin(frames.labels, [SegClass.RIM, SegClass.HANDLE]).astype(np.uint8)
    near_paint = cv2.dilate(paint, np.ones((5, 5), np.uint8)).astype(bool)  # the glow blooms by ~1 px
    brightness = frames.uv.max(axis=2)
    assert np.percentile(brightness[~near_paint], 99.5) < DEFAULT_THRESHOLDS.min_value
    rim = frames.uv[frames.labels == SegClass.RIM].astype(int)
    handle = frames.uv[frames.labels == SegClass.HANDLE].astype(int)
    assert np.median(rim[:, 0] - rim[:, 1]) > 80, "rim glows red"
    assert np.median(handle[:, 1] - handle[:, 0]) > 80, "handles glow green"


def test_rgb_differs_from_uv(scene):
    _, _, r = scene
    frames = r.render_all()
    assert np.abs(frames.rgb.astype(int) - frames.uv.astype(int)).mean() > 30
    assert frames.uv.mean() < frames.rgb.mean() / 3


def test_occluder_hides_the_bag_in_labels_and_uv(scene):
    model, data, r = scene
    occluder = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "occluder")
    centre, half = data.geom_xpos[occluder], model.geom_size[occluder]
    top = [centre + np.array([sx * half[0], sy * half[1], half[2]]) for sx in (-1, 1) for sy in (-1, 1)]
    uv = project(model, data, "overhead", np.array(top))
    inside = np.zeros((H, W), bool)
    u0, u1 = int(np.ceil(uv[:, 0].min())) + 1, int(np.floor(uv[:, 0].max())) - 1
    v0, v1 = int(np.ceil(uv[:, 1].min())) + 1, int(np.floor(uv[:, 1].max())) - 1
    inside[v0:v1, u0:u1] = True
    assert inside.sum() > 50

    frames = r.render_all()
    assert np.all(frames.labels[inside] == SegClass.BACKGROUND)
    assert not np.any(labels_from_uv(frames.uv)[inside])

    bare_model, bare_data = load_demo_scene(occluder=False)
    with SceneRenderer(bare_model, bare_data, width=W, height=H, seed=0) as bare:
        unoccluded = bare.labels()
    # Without the box these pixels are bag, and some of them rim.
    assert np.mean(unoccluded[inside] != SegClass.BACKGROUND) > 0.95
    assert np.any(unoccluded[inside] == SegClass.RIM)


def flip_layers(model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Lift the back layer above the front one (as if the bag were turned over)."""
    data.qpos[:] = 0
    mujoco.mj_forward(model, data)
    z = data.flexvert_xpos[:, 2]
    q = np.zeros((model.nflexvert, 3))
    q[z < z.min() + 1e-4, 2] = 0.012
    data.qpos[:] = q.ravel()
    mujoco.mj_forward(model, data)


def test_paint_on_the_hidden_layer_shows_only_when_on_top():
    painted_model, painted_data = load_demo_scene(back_paint=True)
    plain_model, plain_data = load_demo_scene(back_paint=False)
    with (
        SceneRenderer(painted_model, painted_data, width=W, height=H, uv_style=CLEAN_UV) as painted,
        SceneRenderer(plain_model, plain_data, width=W, height=H, uv_style=CLEAN_UV) as plain,
    ):
        flat = painted.render_all()
        flat_plain = plain.render_all()
        # The back rim lies right under the front rim (seen from a little farther away, so
        # inside its outline): hidden. The back handles' inner edges do peek out by a pixel
        # (perspective), as they would in a photograph.
        np.testing.assert_array_equal(flat.labels == SegClass.RIM, flat_plain.labels == SegClass.RIM)
        np.testing.assert_array_equal(flat.uv[..., 0] > 128, flat_plain.uv[..., 0] > 128)
        assert np.mean(flat.labels != flat_plain.labels) < 0.005

        flip_layers(painted_model, painted_data)
        flip_layers(plain_model, plain_data)
        rim_on_top = painted.labels() == SegClass.RIM
        rim_hidden = plain.labels() == SegClass.RIM
    flat_rim = flat.labels == SegClass.RIM
    assert rim_on_top.sum() > 0.8 * flat_rim.sum()
    assert rim_hidden.sum() < 0.1 * flat_rim.sum()


def _visual_state(model: mujoco.MjModel) -> dict[str, np.ndarray]:
    names = [
        "mat_rgba",
        "mat_emission",
        "mat_specular",
        "mat_shininess",
        "mat_reflectance",
        "mat_texid",
        "geom_rgba",
        "geom_matid",
        "flex_rgba",
        "flex_matid",
        "site_rgba",
        "light_ambient",
        "light_diffuse",
        "light_specular",
    ]
    state = {n: np.array(getattr(model, n), copy=True) for n in names}
    head = model.vis.headlight
    state["headlight"] = np.concatenate([head.ambient, head.diffuse, head.specular, [head.active]])
    state["offsamples"] = np.array([model.vis.quality.offsamples])
    return state


def test_uv_and_labels_leave_the_model_and_rgb_exactly_as_they_were(scene):
    model, _, r = scene
    before = _visual_state(model)
    rgb_before = r.rgb()
    r.uv()
    r.labels()
    r.render_all()
    after = _visual_state(model)
    for name, value in before.items():
        np.testing.assert_array_equal(after[name], value, err_msg=name)
    np.testing.assert_array_equal(r.rgb(), rgb_before)


def test_render_all_equals_the_single_calls(scene):
    model, data, _ = scene
    with SceneRenderer(model, data, width=W, height=H, uv_style=CLEAN_UV) as r:
        frames = r.render_all()
        np.testing.assert_array_equal(frames.rgb, r.rgb())
        np.testing.assert_array_equal(frames.uv, r.uv())
        np.testing.assert_array_equal(frames.labels, r.labels())


def test_glow_strength_varies_between_frames_and_is_reproducible_by_seed(scene):
    model, data, _ = scene
    with (
        SceneRenderer(model, data, width=W, height=H, seed=7) as a,
        SceneRenderer(model, data, width=W, height=H, seed=7) as b,
    ):
        labels = a.labels()
        frames = [a.uv() for _ in range(6)]
        again = [b.uv() for _ in range(6)]
    for x, y in zip(frames, again, strict=True):
        np.testing.assert_array_equal(x, y)
    rim_red = [f[..., 0][labels == SegClass.RIM].mean() for f in frames]
    assert max(rim_red) - min(rim_red) > 10


def test_harsher_uv_style_still_labels_the_rim(scene):
    model, data, _ = scene
    harsh = UVStyle(glow_range=(0.35, 0.6), patchiness=0.3, noise_sigma=5.0, blur_sigma=0.8)
    with SceneRenderer(model, data, width=W, height=H, uv_style=harsh, seed=1) as r:
        frames = r.render_all()
    found = labels_from_uv(frames.uv)
    assert iou(found == SegClass.RIM, frames.labels == SegClass.RIM) > 0.85


def test_bag_mask_from_rgb_matches_the_ground_truth_bag():
    # The demo scene's blue occluder lies on the bag; the default chroma bound admits
    # tinted films as pale blue as it, so colour cannot tell them apart. The demo bag is
    # white: a neutral-film bound keeps the occluder out.
    thresholds = LabelThresholds(max_chroma=30.0)
    model, data = load_demo_scene(clutter=False)
    with SceneRenderer(model, data, width=W, height=H, seed=0) as r:
        for seed in (None, 4):
            if seed is not None:
                crumple(model, data, seed)
            frames = r.render_all()
            mask = bag_mask_from_rgb(frames.rgb, thresholds=thresholds)
            assert iou(mask, frames.labels != SegClass.BACKGROUND) > 0.9
            labels = labels_from_uv(frames.uv, bag_mask=mask)
            assert iou(labels == SegClass.BAG, frames.labels == SegClass.BAG) > 0.85


def test_video_sized_frames(scene):
    model, data, _ = scene
    with SceneRenderer(model, data, width=640, height=480) as r:
        frames = r.render_all()
    assert frames.rgb.shape == (480, 640, 3) and frames.labels.shape == (480, 640)
    small = SceneRenderer(model, data, width=W, height=H)
    small_rim = (small.labels() == SegClass.RIM).mean()
    small.close()
    assert abs((frames.labels == SegClass.RIM).mean() - small_rim) < 0.2 * small_rim


def test_closed_renderer_refuses_to_render(scene):
    model, data, _ = scene
    r = SceneRenderer(model, data, width=W, height=H)
    r.close()
    r.close()
    with pytest.raises(RuntimeError, match="closed"):
        r.rgb()


@pytest.mark.parametrize(
    ("edit", "kwargs", "message"),
    [
        (('offsamples="0"', 'offsamples="4"'), {}, "offsamples"),
        (("", ""), {"camera": "side"}, "no camera named 'side'"),
        (("", ""), {"flex": "sack"}, "no flex named 'sack'"),
        (("", ""), {"width": 1280, "height": 960}, "offwidth"),
        (('<flexcomp name="bag"', '<flexcomp name="bag" rgba="1 0 0 1"'), {}, "overrides its per-element"),
    ],
)
def test_scene_requirements_are_checked_with_a_clear_error(edit, kwargs, message):
    xml = demo_scene_xml().replace(*edit)
    model = mujoco.MjModel.from_xml_string(xml, bag_assets())
    data = mujoco.MjData(model)
    with pytest.raises(ValueError, match=message):
        SceneRenderer(model, data, **kwargs)


def test_print_texture_shows_in_rgb_but_not_in_labels_or_uv():
    printed_model, printed_data = load_demo_scene(printed=True)
    plain_model, plain_data = load_demo_scene(printed=False)
    with (
        SceneRenderer(printed_model, printed_data, width=W, height=H, uv_style=CLEAN_UV) as printed,
        SceneRenderer(plain_model, plain_data, width=W, height=H, uv_style=CLEAN_UV) as plain,
    ):
        a, b = printed.render_all(), plain.render_all()
    np.testing.assert_array_equal(a.labels, b.labels)
    np.testing.assert_array_equal(a.uv, b.uv)
    bag = a.labels == SegClass.BAG
    red_ink = (a.rgb[..., 0].astype(int) - a.rgb[..., 2]) > 40
    assert red_ink[bag].mean() > 0.02, "the red print is visible on the film"
    assert not ((b.rgb[..., 0].astype(int) - b.rgb[..., 2]) > 40)[bag].any()


@pytest.mark.parametrize("printed", [True, False])
def test_labels_do_not_depend_on_the_order_of_elements(printed):
    xml = demo_scene_xml(printed=printed)
    elements = re.search(r'element="([^"]*)"', xml).group(1)
    materials = re.search(r'material="(bag_[^"]*)"', xml).group(1)
    tris = np.array(elements.split()).reshape(-1, 3)[::-1]
    names = materials.split()[::-1]
    assert names[0] == HANDLE_MATERIAL, "reversed, the handles come first"
    reordered = xml.replace(elements, " ".join(tris.ravel())).replace(materials, " ".join(names))
    assets = bag_assets()
    model, data = load_demo_scene(printed=printed)
    other = mujoco.MjModel.from_xml_string(reordered, assets)
    other_data = mujoco.MjData(other)
    mujoco.mj_forward(other, other_data)
    with (
        SceneRenderer(model, data, width=W, height=H) as a,
        SceneRenderer(other, other_data, width=W, height=H) as b,
    ):
        np.testing.assert_array_equal(a.labels(), b.labels())
