"""The post-buckling film (sim.physics.film): yields in compression, stays elastic in tension."""

import mujoco
import numpy as np
import pytest

from sim.physics.bag import BagSpec, get_bag
from sim.physics.film import CompressionYield
from sim.physics.scene import stretch_bend_yield

STRIP = """<mujoco><option timestep="0.002" integrator="discrete" solver="Newton" gravity="0 0 0"/>
<worldbody><flexcomp name="f" type="grid" count="4 3 1" spacing="0.04 0.04 0.04" dim="2" radius="0.001" mass="0.002">
<contact selfcollide="none" conaffinity="0" contype="0"/>
<elasticity young="2e8" poisson="0.3" thickness="5e-5" damping="1e-3" elastic2d="both" yield="{yield_}"/>
<pin id="0 1 2"/></flexcomp></worldbody></mujoco>"""
"""A 12 cm x 8 cm strip of bag film pinned along its x = -6 cm edge."""


def _strip(yield_: str = "1e-4 1e-3") -> tuple[mujoco.MjModel, mujoco.MjData]:
    m = mujoco.MjModel.from_xml_string(STRIP.format(yield_=yield_))
    return m, mujoco.MjData(m)


def _push(m: mujoco.MjModel, d: mujoco.MjData, force: float, seconds: float, film: CompressionYield | None) -> None:
    """Push the free edge (x = +6 cm) along x with ``force`` N shared by its three vertices."""
    mujoco.mj_forward(m, d)
    edge = [i for i in range(m.flex_vertnum[0]) if d.flexvert_xpos[i, 0] > 0.05]
    dofs = [m.body_dofadr[m.flex_vertbodyid[i]] for i in edge]  # each vertex's x slide
    for _ in range(round(seconds / m.opt.timestep)):
        d.qfrc_applied[:] = 0
        d.qfrc_applied[dofs] = force / len(edge)
        mujoco.mj_step(m, d)
        if film is not None:
            film.apply(m, d)


def _stretch_offsets(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    return d.plastic[: 3 * m.flex_elemnum[0]].copy()


def _lengths(m: mujoco.MjModel, d: mujoco.MjData) -> np.ndarray:
    mujoco.mj_forward(m, d)
    return d.flexedge_length / m.flexedge_length0


def test_compressed_film_yields_and_its_rest_lengths_never_exceed_the_manufactured_ones():
    m, d = _strip()
    film = CompressionYield(m, (0,))
    _push(m, d, -0.4, 0.3, film)
    p = _stretch_offsets(m, d)
    assert p.min() < -1e-7  # it gave way: gathered film has shorter rest lengths
    assert p.max() <= 0.0
    assert _lengths(m, d).min() < 0.999


def test_film_pulled_taut_goes_back_to_its_manufactured_length_and_is_then_stiff():
    m, d = _strip()
    film = CompressionYield(m, (0,))
    _push(m, d, -0.4, 0.3, film)
    gathered = _stretch_offsets(m, d) < -1e-7
    _push(m, d, +0.4, 0.5, film)
    p, ratio = _stretch_offsets(m, d), _lengths(m, d)
    edge = m.flex_elemedge[: 3 * m.flex_elemnum[0]]
    taut = ratio[edge] >= 1.0
    assert (gathered & taut).any()
    assert np.abs(p[taut]).max() < 1e-12  # every edge pulled to its length keeps no plastic shortening
    # elastic in tension: 0.4 N on an 8 cm, 50 um film of 2e8 Pa stretches it about 5e-4
    assert 1.0 < ratio.max() < 1.01


def test_without_the_update_mujocos_symmetric_yield_lets_the_film_grow_in_tension():
    m, d = _strip()
    _push(m, d, +0.4, 0.5, None)
    assert _stretch_offsets(m, d).max() > 1e-7  # rest lengths longer than manufactured


def test_crease_recovery_relaxes_the_bending_state_of_taut_edges_only():
    m, d = _strip()
    ne, nedge = int(m.flex_elemnum[0]), int(m.flex_edgenum[0])
    bend = slice(3 * ne, 3 * ne + nedge)
    mujoco.mj_forward(m, d)
    d.plastic[bend] = 0.1  # every hinge creased
    taut = d.flexedge_length >= m.flexedge_length0
    CompressionYield(m, (0,), crease_recovery=50.0).apply(m, d)
    k = 50.0 * m.opt.timestep
    np.testing.assert_allclose(d.plastic[bend][taut], 0.1 * (1 - k))
    np.testing.assert_allclose(d.plastic[bend][~taut], 0.1)
    CompressionYield(m, (0,)).apply(m, d)  # no recovery: creases stay
    np.testing.assert_allclose(d.plastic[bend][~taut], 0.1)


def test_a_flex_without_stretching_plasticity_is_left_alone():
    m, d = _strip("0 1e-3")
    assert not CompressionYield(m, (0,)).active


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"compression_yield": -1e-4}, "compression_yield must be in"),
        ({"compression_yield": 0.2}, "compression_yield must be in"),
        ({"compression_yield": 1e-4, "yield_strain": (1e-4, 1e-3)}, "not both"),
        ({"crease_recovery": -1.0}, "crease_recovery must be in"),
    ],
)
def test_bag_spec_refuses_a_film_it_cannot_build(changes, message):
    with pytest.raises(ValueError, match=message):
        get_bag("train1").with_film(**changes)


def test_the_scene_gives_mujoco_the_compression_yield_as_its_stretching_yield():
    spec = get_bag("train1")
    assert stretch_bend_yield(spec) == spec.yield_strain
    soft = spec.with_film(compression_yield=1e-4)
    assert stretch_bend_yield(soft) == (1e-4, spec.yield_strain[1])
    assert isinstance(soft, BagSpec)


def test_the_linear_film_has_no_update():
    from sim.physics.world import Physics

    assert Physics(get_bag("train1")).film is None


@pytest.mark.parametrize("handle_thickness", [None, 2e-5])
def test_the_simulated_bag_runs_the_update_on_every_flex_and_stays_within_its_manufactured_size(handle_thickness):
    from sim.physics.world import Physics

    ph = Physics(get_bag("train1").with_film(compression_yield=1e-4, handle_thickness=handle_thickness))
    assert ph.film is not None and ph.film.active
    ph.clear()
    m, d = ph.scene.model, ph.scene.data
    ph.ctl.wait(0.3)  # the standing bag settles under its own weight
    for f in ph.scene.flexes:  # the body, and the handles when they are a flex of their own
        adr = int(m.flex_plasticadr[f])
        assert d.plastic[adr : adr + 3 * int(m.flex_elemnum[f])].max() <= 0.0
