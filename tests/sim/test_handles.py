"""Handles as a flex of their own (``BagSpec.handle_thickness``): split, ties, rendering, stiffness."""

import mujoco
import numpy as np
import pytest

from autobag_bt.perception.segmentation import SegClass
from autobag_bt.robot.registry import load_backend
from sim.physics.bag import get_bag
from sim.physics.scene import BAG_FLEX, HANDLE_FLEX, build_scene, flex_parts
from sim.render.overhead import SceneRenderer

pytestmark = pytest.mark.sim

THIN = get_bag("train1").with_film(handle_thickness=2e-5)


@pytest.fixture(scope="module")
def scenes():
    """The same bag with body-thickness handles (one flex) and real-film handles (two)."""
    return build_scene("train1"), build_scene(THIN)


def test_the_default_bag_is_one_flex_without_copies(scenes):
    one, _ = scenes
    assert one.flex_names == (BAG_FLEX,)
    assert one.copy_of.size == 0 and one.copy_qpos.shape == (0, 3)
    (part,) = flex_parts(one.mesh)
    assert len(part.vertices) == one.mesh.nvert and len(part.elements) == len(one.mesh.elements)


def test_thin_handles_are_a_second_flex_tied_to_the_rim(scenes):
    _, two = scenes
    m, mesh = two.model, two.mesh
    assert two.flex_names == (BAG_FLEX, HANDLE_FLEX)
    body, hand = flex_parts(mesh)
    assert len(body.elements) + len(hand.elements) == len(mesh.elements)
    assert not mesh.body[hand.elements].any() and mesh.body[body.elements].all()
    # The copies are exactly the rim vertices the handles rise from, one tie each.
    shared = np.intersect1d(body.vertices, hand.vertices)
    assert np.array_equal(np.sort(two.copy_of), shared)
    assert set(shared) <= set(mesh.rim_ring)
    ties = [i for i in range(m.neq) if (m.equality(i).name or "").startswith("handle_tie_")]
    assert len(ties) == len(shared) == len(hand.vertices) - len(mesh.handles[0]) - len(mesh.handles[1])
    # The film's mass is the bag's, lumped by area: each flex's vertex bodies carry a third
    # of each of that flex's triangles (a shared rim vertex's copy, its handle triangles).
    total = mesh.lumped_areas().sum()
    for f, part in zip(two.flexes, (body, hand), strict=True):
        bodies = m.flex_vertbodyid[m.flex_vertadr[f] : m.flex_vertadr[f] + m.flex_vertnum[f]]
        share = mesh.spec.mass * mesh.lumped_areas(part.elements)[part.vertices] / total
        assert np.allclose(m.body_mass[bodies], share)
    assert two.vertex_mass.sum() == pytest.approx(mesh.spec.mass)


def test_a_tied_copy_follows_set_positions_and_stays_at_its_vertex(scenes):
    _, two = scenes
    d = two.data
    moved = two.rest + np.array([0.05, -0.02, 0.0])
    two.set_positions(moved)
    copies = two.model.dof_bodyid[two.copy_dof[:, 0]]
    assert np.allclose(d.xpos[copies], moved[two.copy_of], atol=1e-9)
    for _ in range(100):  # 1 s standing
        mujoco.mj_step(two.model, d)
    gap = np.linalg.norm(d.xpos[copies] - d.xpos[two.vert_body[two.copy_of]], axis=1)
    # The seam's film-film contacts push the copies apart by about the film's 2 r = 4 mm, no more.
    assert gap.max() < 2 * two.mesh.spec.radius + 5e-4


def test_both_flexes_render_as_one_bag_with_the_same_labels(scenes):
    one, two = scenes
    for sc in scenes:
        sc.set_positions(one.rest)
    with (
        SceneRenderer(one.model, one.data, width=160, height=120, flex=one.flex_names) as a,
        SceneRenderer(two.model, two.data, width=160, height=120, flex=two.flex_names) as b,
    ):
        la, lb = a.labels(), b.labels()
        assert (lb == SegClass.HANDLE).sum() > 100
        assert (la == lb).mean() > 0.999
        assert len(b.element_classes()) == len(two.mesh.elements)
        with pytest.raises(ValueError, match="no flex named 'bag_handle'"):
            SceneRenderer(two.model, two.data, width=160, height=120, flex=("bag", "bag_handle"))


def _handle_drop(load_n: float, **film: str) -> float:
    """How far (m) the top of a standing train1 bag's handle sinks under ``load_n`` pressing down for 1 s."""
    b = load_backend("mujoco", bag="train1", video_fps="0", **film)
    try:
        b.physics.clear()
        b.ctl.wait(0.5)
        x0 = b.scene.positions
        h = b.scene.mesh.handles[0]
        top = h[x0[h, 2] > x0[h, 2].max() - 0.02]

        def press(x, v):
            f = np.zeros_like(x)
            f[top, 2] = -load_n / len(top)
            return f

        b.ctl.field = press
        b.ctl.wait(1.0)
        return float(x0[top, 2].mean() - b.scene.positions[top, 2].mean())
    finally:
        b.close()


def test_real_film_handles_give_way_where_body_film_handles_hold():
    # Measured: under 0.02 N the body-film handle sinks 6.7 cm, the 20 um one 21 cm (it folds over).
    stiff, thin = _handle_drop(0.02), _handle_drop(0.02, handle_thickness="2e-5")
    assert thin > 2 * stiff and thin > 0.15


def test_handle_thickness_is_a_backend_option_checked_before_building():
    with pytest.raises(
        ValueError, match=r"option handle_thickness: expected float or none \(> 0 to 0.001\), got 'thin'"
    ):
        load_backend("mujoco", bag="train1", handle_thickness="thin")
    with pytest.raises(ValueError, match=r"option handle_thickness: -1.0 is out of range; valid: > 0 to 0.001 m"):
        load_backend("mujoco", bag="train1", handle_thickness="-1")
    b = load_backend("mujoco", bag="train1", handle_thickness="2e-5", video_fps="0")
    try:
        assert b.spec.handle_thickness == 2e-5 and b.scene.flex_names == (BAG_FLEX, HANDLE_FLEX)
    finally:
        b.close()
