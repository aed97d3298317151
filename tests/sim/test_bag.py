"""The bag mesh generator and the named bag set (no physics)."""

import collections

import numpy as np
import pytest

from autobag_bt.perception import SegClass
from sim.bag import BAGS, HANDLE_MATERIAL, RIM_MATERIAL, BagSpec, UnknownBagError, build_mesh, get_bag
from sim.metrics import closed_surface

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("name", sorted(BAGS))
def test_mesh_is_a_closed_bag_with_an_opening(name):
    mesh = build_mesh(name)
    uses = collections.Counter()
    for t in mesh.elements:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            uses[tuple(sorted((int(a), int(b))))] += 1
    assert max(uses.values()) == 2, "every edge is shared by at most two triangles"
    boundary = {e for e, n in uses.items() if n == 1}
    boundary_verts = {v for e in boundary for v in e}
    # The only open edges are the mouth and the handles' inner edges, all at or above the rim.
    assert min(mesh.points[list(boundary_verts), 2]) >= mesh.spec.body_height - 1e-9
    assert 250 <= mesh.nvert <= 350


@pytest.mark.parametrize("name", sorted(BAGS))
def test_triangles_face_outward(name):
    mesh = build_mesh(name)
    # Consistent winding: every shared edge is walked once in each direction.
    directed = collections.Counter()
    for t in mesh.elements:
        for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            directed[(int(a), int(b))] += 1
    assert max(directed.values()) == 1
    # Outward: the body closed by a lid over the rim encloses a positive volume.
    tris = closed_surface(mesh.points, mesh)
    volume = np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum() / 6
    spec = mesh.spec
    assert volume > 0.5 * spec.body_height * 0.4 * spec.flat_width**2 / np.pi


def test_labels_and_materials_agree():
    mesh = build_mesh("train2")
    lab = mesh.labels
    assert set(np.unique(lab)) == {SegClass.BAG, SegClass.RIM, SegClass.HANDLE}
    assert (lab[mesh.rim_ring] == SegClass.RIM).all()
    for i, mat in enumerate(mesh.materials):
        corners = lab[mesh.elements[i]]
        if mat == HANDLE_MATERIAL:
            assert (corners != SegClass.BAG).all()
        elif mat == RIM_MATERIAL:
            assert (corners == SegClass.RIM).all()
    for h in mesh.handles:
        assert (mesh.points[h, 2] > mesh.spec.body_height).all()


def test_bag_set_follows_the_paper():
    sizes = {n: (s.flat_width, s.flat_length) for n, s in BAGS.items()}
    train = [sizes[f"train{i}"] for i in range(1, 5)]
    for w, length in sizes.values():
        assert 0.28 <= w <= 0.30 and 0.49 <= length <= 0.54
    largest = max(train, key=lambda s: s[0] * s[1])
    assert sizes["test"] == largest
    assert BAGS["test"].pattern not in {BAGS[f"train{i}"].pattern for i in range(1, 5)}


def test_unknown_bag_lists_the_names():
    with pytest.raises(UnknownBagError) as e:
        get_bag("trian1")
    msg = str(e.value)
    assert "train1" in msg and "test" in msg and "Did you mean 'train1'" in msg
    assert isinstance(get_bag(BAGS["train3"]), BagSpec)


@pytest.mark.parametrize("bad", [(0.0, -1e-3), (1e-3,), (-0.1, 0.0)])
def test_yield_strains_are_two_non_negative_numbers(bad):
    with pytest.raises(ValueError, match=r"bag 'train1': yield_strain must be \(stretching, bending\) >= 0"):
        get_bag("train1").with_film(yield_strain=bad)


@pytest.mark.parametrize("bad", [0.0, -5e-5, float("inf"), float("nan")])
def test_film_thickness_is_a_finite_positive_number(bad):
    with pytest.raises(ValueError, match="bag 'train1': thickness must be a finite number > 0 m"):
        get_bag("train1").with_film(thickness=bad)


def test_lumped_areas_share_each_triangle_in_thirds():
    mesh = build_mesh("train1")
    p, tri = mesh.points, mesh.elements
    area = 0.5 * np.linalg.norm(np.cross(p[tri[:, 1]] - p[tri[:, 0]], p[tri[:, 2]] - p[tri[:, 0]]), axis=1)
    lumped = mesh.lumped_areas()
    assert lumped.sum() == pytest.approx(area.sum())
    k = int(tri[0, 0])
    assert lumped[k] == pytest.approx(area[np.any(tri == k, axis=1)].sum() / 3)
    # Counted over the handles' triangles only, the body's vertices get nothing.
    hand = mesh.lumped_areas(np.flatnonzero(~mesh.body))
    assert np.all(hand[mesh.bottom] == 0.0) and np.all(hand[np.concatenate(mesh.handles)] > 0.0)


def test_mass_lumping_is_one_of_the_named_choices():
    with pytest.raises(ValueError, match=r"bag 'train1': mass_lumping must be one of \('area', 'uniform'\)"):
        get_bag("train1").with_film(mass_lumping="even")
