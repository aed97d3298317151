"""Air drag on the film: the per-triangle cap follows the vertices' own masses."""

import numpy as np
import pytest

from sim.physics.air import AirModel, AirParams
from sim.physics.bag import build_mesh

pytestmark = pytest.mark.sim

DT = 0.01


def _falling(mesh, speed: float) -> tuple[np.ndarray, np.ndarray]:
    """The rest shape, every vertex moving at ``speed`` along -z (the bottom cap faces it)."""
    v = np.zeros_like(mesh.points)
    v[:, 2] = -speed
    return mesh.points.copy(), v


def test_one_mass_for_all_and_the_same_mass_each_give_the_same_drag():
    mesh = build_mesh("train1")
    x, v = _falling(mesh, 2.0)
    vm = 0.01 / mesh.nvert
    a = AirModel(mesh, vm, AirParams(ram_gain=0.0)).forces(x, v, DT)
    b = AirModel(mesh, np.full(mesh.nvert, vm), AirParams(ram_gain=0.0)).forces(x, v, DT)
    assert np.allclose(a, b, rtol=1e-12, atol=0.0) and np.abs(a).max() > 0


def test_the_drag_cap_is_what_stops_each_triangles_own_corners():
    # Fast enough that the cap binds on every triangle facing the motion: the cap is then
    # half the corners' mass times the normal speed over the step, so a triangle whose
    # corners weigh twice as much may be braked twice as hard.
    mesh = build_mesh("train1")
    x, v = _falling(mesh, 200.0)
    vm = np.full(mesh.nvert, 0.01 / mesh.nvert)
    bottom = mesh.bottom
    heavy = vm.copy()
    heavy[bottom] *= 2.0
    f1 = AirModel(mesh, vm, AirParams(ram_gain=0.0)).forces(x, v, DT)
    f2 = AirModel(mesh, heavy, AirParams(ram_gain=0.0)).forces(x, v, DT)
    inner = np.setdiff1d(bottom, mesh.elements[~np.isin(mesh.elements, bottom).all(axis=1)].ravel())
    assert len(inner) > 0  # bottom vertices whose every triangle is a bottom triangle
    assert np.allclose(f2[inner, 2], 2.0 * f1[inner, 2]) and np.all(f1[inner, 2] > 0)
