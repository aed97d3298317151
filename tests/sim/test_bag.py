"""The bag mesh generator and the named bag set (no physics)."""

import collections

import numpy as np
import pytest

from autobag_bt.perception.segmentation import SegClass
from sim.physics.bag import (
    BAGS,
    HANDLE_MATERIAL,
    HANDLE_PROFILES,
    RIM_MATERIAL,
    BagSpec,
    UnknownBagError,
    build_mesh,
    get_bag,
)
from sim.physics.geometry import closed_surface

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("profile", HANDLE_PROFILES)
@pytest.mark.parametrize("name", sorted(BAGS))
def test_mesh_is_a_closed_bag_with_an_opening(name, profile):
    mesh = build_mesh(get_bag(name).with_film(handle_profile=profile))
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


@pytest.mark.parametrize("profile", HANDLE_PROFILES)
@pytest.mark.parametrize("name", sorted(BAGS))
def test_triangles_face_outward(name, profile):
    mesh = build_mesh(get_bag(name).with_film(handle_profile=profile))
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


@pytest.mark.parametrize("bad", [0.0, -2e8, float("inf"), float("nan")])
def test_young_modulus_is_a_finite_positive_number(bad):
    with pytest.raises(ValueError, match="bag 'train1': young must be a finite number > 0 Pa"):
        get_bag("train1").with_film(young=bad)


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


def test_flat_handles_are_two_layers_closing_to_the_seal():
    tent = build_mesh("train1")
    spec = get_bag("train1").with_film(handle_profile="flat")
    flat = build_mesh(spec)
    # The same mesh (vertex order, triangles, labels); only the handles' rest shape differs.
    assert np.array_equal(flat.elements, tent.elements) and np.array_equal(flat.labels, tent.labels)
    moved = np.flatnonzero(np.any(flat.points != tent.points, axis=1))
    assert set(moved) <= set(np.concatenate(flat.handles))
    for h in flat.handles:
        p = flat.points[h]
        assert (p[:, 1] ** 2).max() <= (spec.handle_gap / 2) ** 2 + 1e-12  # flat: within the gap
        top = p[:, 2] == p[:, 2].max()
        assert np.all(p[top, 1] == 0.0)  # sealed
        # Each vertex stays on its side (front or back layer) of the tent's: no layers crossing.
        side = ~top & (np.abs(tent.points[h, 1]) > 1e-9)
        assert np.array_equal(np.sign(p[side, 1]), np.sign(tent.points[h][side, 1]))
        # Below the seal the two layers stand apart by more than their contact distance.
        for z in np.unique(p[~top, 2]):
            row = p[p[:, 2] == z]
            front, back = row[row[:, 1] < 0], row[row[:, 1] > 0]
            assert len(front) == len(back) > 0
            assert back[:, 1].min() - front[:, 1].max() > 2 * spec.radius
        # The tent narrows evenly instead: its first row is far wider than the gap.
        assert np.abs(tent.points[h, 1]).max() > 2 * spec.handle_gap


def test_handle_profile_and_gap_are_checked():
    with pytest.raises(ValueError, match=r"bag 'train1': handle_profile must be one of \('tent', 'flat'\)"):
        get_bag("train1").with_film(handle_profile="round")
    # The row under the seal is a third of the gap on train1 (4 rows): 9 mm leaves it 3 mm.
    flat = get_bag("train1").with_film(handle_profile="flat")
    with pytest.raises(ValueError, match=r"bag 'train1': handle_gap 0.009 m .* handle_gap must exceed 0.012 m"):
        flat.with_film(handle_gap=0.009)
    assert get_bag("train1").with_film(handle_gap=0.009).handle_gap == 0.009  # tent bags do not use it
