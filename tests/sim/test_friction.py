"""Film-table friction: how much the table holds a bag back."""

import numpy as np
import pytest

from sim.physics.air import FrictionParams, TableFriction

RADIUS = 0.002
VERTEX_MASS = 1e-4  # 100 vertices: a 10 g bag
G = 9.81


def _standing_bag(n: int = 100, on_table: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """``on_table`` vertices on the table top, the rest up the walls, all sliding at 1 m/s along x."""
    x = np.zeros((n, 3))
    x[:, 2] = np.linspace(0.0, 0.3, n)
    x[:on_table, 2] = RADIUS
    v = np.zeros((n, 3))
    v[:, 0] = 1.0  # fast enough that every touching vertex is at its Coulomb limit
    return x, v


def _friction(share: bool) -> TableFriction:
    return TableFriction(RADIUS, VERTEX_MASS, (0.45, 0.35), FrictionParams(share_weight=share))


def test_a_sliding_standing_bag_is_held_back_by_mu_times_its_whole_weight():
    x, v = _standing_bag()
    f = _friction(share=True).forces(x, v, G)
    assert f[:, 0].sum() == pytest.approx(-0.6 * 100 * VERTEX_MASS * G)
    assert np.all(f[10:] == 0.0)  # only vertices on the table feel it


def test_per_vertex_weight_alone_gives_a_standing_bag_a_tenth_of_that():
    x, v = _standing_bag()
    f = _friction(share=False).forces(x, v, G)
    assert f[:, 0].sum() == pytest.approx(-0.6 * 10 * VERTEX_MASS * G)


def test_what_the_grippers_carry_does_not_press_on_the_table():
    x, v = _standing_bag()
    weight = 100 * VERTEX_MASS * G
    half = _friction(share=True).forces(x, v, G, held=weight / 2)
    assert half[:, 0].sum() == pytest.approx(-0.6 * weight / 2)
    hanging = _friction(share=True).forces(x, v, G, held=weight * 1.2)  # lifted and stretched
    assert hanging[:, 0].sum() == pytest.approx(-0.6 * 10 * VERTEX_MASS * G)  # grazing: their own weight


def test_the_shared_load_brakes_the_common_motion_not_the_film_sliding_against_itself():
    x, v = _standing_bag()
    v[:10:2, 0], v[1:10:2, 0] = 1.0, -1.0  # the bottom crumpling, no net slide
    shared, own = _friction(share=True).forces(x, v, G), _friction(share=False).forces(x, v, G)
    np.testing.assert_allclose(shared, own)


def test_ties_pushing_the_film_down_never_load_the_table_with_more_than_the_bag():
    # A bag swung by its handle: the ties' pull swings with the film's inertia.
    x, v = _standing_bag()
    weight = 100 * VERTEX_MASS * G
    f = _friction(share=True).forces(x, v, G, held=-1.0)
    assert f[:, 0].sum() == pytest.approx(-0.6 * weight)


def test_a_slow_vertex_is_stopped_as_the_film_it_carries_would_be():
    x, v = _standing_bag()
    v[:, 0] = 1e-3
    f = _friction(share=True).forces(x, v, G)
    # Under the Coulomb cap each of the 10 touching vertices stops, in relax_time, the tenth
    # of the bag that rests on it; never more (an explicit force must not reverse motion).
    np.testing.assert_allclose(f[:10, 0], -(100 * VERTEX_MASS / 10) / 0.02 * 1e-3)
    own = _friction(share=False).forces(x, v, G)
    np.testing.assert_allclose(own[:10, 0], -VERTEX_MASS / 0.02 * 1e-3)


def test_each_vertex_is_held_by_its_own_weight_when_masses_differ():
    x, v = _standing_bag()
    x = x[np.r_[50:100, 0:50]]  # the ten on the table are vertices 50-59, not the first ten
    masses = np.full(100, VERTEX_MASS)
    masses[[52, 55, 80]] *= 3.0  # two heavy vertices on the table, one up the wall
    f = TableFriction(RADIUS, masses, (0.45, 0.35), FrictionParams(share_weight=False)).forces(x, v, G)
    assert f[52, 0] == pytest.approx(-0.6 * 3 * VERTEX_MASS * G)
    assert f[53, 0] == pytest.approx(-0.6 * VERTEX_MASS * G)
    assert np.all(f[:50] == 0.0) and np.all(f[60:] == 0.0)
    assert f[:, 0].sum() == pytest.approx(-0.6 * 14 * VERTEX_MASS * G)  # 8 light + 2 heavy on the table
    shared = TableFriction(RADIUS, masses, (0.45, 0.35), FrictionParams(share_weight=True)).forces(x, v, G)
    assert shared[:, 0].sum() == pytest.approx(-0.6 * masses.sum() * G)  # the whole bag's weight, as before


BOTTLE = 0.6  # N: a 61 g bottle standing on the film


def _loaded(vx: np.ndarray | float) -> np.ndarray:
    """Friction on the standing bag with a bottle's weight on four of its ten touching vertices."""
    x, v = _standing_bag()
    v[:, 0] = vx
    fr = _friction(share=False)
    fr.load = np.zeros(len(x))
    fr.load[:4] = BOTTLE / 4
    return fr.forces(x, v, G)


def test_an_object_on_the_film_is_held_back_by_mu_times_its_weight():
    f = _loaded(1.0)
    assert f[:, 0].sum() == pytest.approx(-0.6 * (10 * VERTEX_MASS * G + BOTTLE))
    np.testing.assert_allclose(f[4:10, 0], -0.6 * VERTEX_MASS * G)  # the unloaded ones: their own weight


def test_a_slow_object_on_the_film_is_stopped_as_its_mass_would_be():
    # Braked as the four vertices' own 0.4 g, a bag holding two bottles was held back by
    # 2 mN and slid 30 cm after the second dropped in (tier-1 seed 1).
    f = _loaded(1e-3)
    own = -VERTEX_MASS / 0.02 * 1e-3
    np.testing.assert_allclose(f[4:10, 0], own)
    assert f[:4, 0].sum() - 4 * own == pytest.approx(-(BOTTLE / G) / 0.02 * 1e-3)


def test_the_object_brakes_the_film_under_it_not_the_film_sliding_against_itself():
    v = np.zeros(100)
    v[:4] = [1.0, -1.0, 1.0, -1.0]  # the film under the bottle crumpling, no net slide
    x, _ = _standing_bag()
    own = _friction(share=False).forces(x, np.column_stack([v, np.zeros((100, 2))]), G)
    np.testing.assert_allclose(_loaded(v), own)


def test_an_object_not_standing_on_the_film_loads_none_of_it():
    # On the table beside the film, or falling: the contacts say it is not on the film.
    x, _ = _standing_bag()
    fr = _friction(share=False)
    centre, axis = np.array([[0.0, 0.0, 0.065]]), np.array([[0.0, 0.0, 1.0]])
    fr.object_loads(x, centre, axis, 0.13, 0.06, on_film=np.array([True]))
    assert fr.load[:10].sum() == pytest.approx(0.06 * G)  # the film under it carries it
    fr.object_loads(x, centre, axis, 0.13, 0.06, on_film=np.array([False]))
    assert not fr.load.any()
